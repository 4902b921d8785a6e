//! Criterion benches of the vision hot paths on rendered frames: the virtual-camera warp, NID
//! over a 144 x 144 window, reading a JPEG frame's quantisation step, initial localisation, one tracked frame, and the masked match of a
//! covered fiducial.
// Test code: a broken set-up should panic with its message.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use atrs::calib::{Calibration, Ring};
use atrs::camera::{CameraModel, PlaneGrid, WarpLut};
use atrs::geometry::Pose;
use atrs::sim::render::{CoverSide, Occluder, Renderer, Scene};
use atrs::sim::sequences::docking_sequence;
use atrs::vision::compression;
use atrs::vision::nid::{ScoreMap, ScoreScratch, score_map};
use atrs::vision::search::SearchScratch;
use atrs::vision::template::Template;
use atrs::vision::{SearchPrior, TrackConfig, Tracker, Vision};
use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use std::hint::black_box;

fn vision_benches(c: &mut Criterion) {
    let calib = Calibration::nominal().expect("nominal calibration");
    let renderer = Renderer::new(&calib);
    let frame = renderer
        .render(&Scene::chair_at(Pose::new(-1.75, 0.1, 0.15), 40.0, 1))
        .expect("render");
    let camera = CameraModel::new(&calib.camera);

    let grid = PlaneGrid::covering(
        [-2.0, -0.2],
        [-2.0 + 143.0 * 0.0025, -0.2 + 143.0 * 0.0025],
        0.0025,
        0.75,
    );
    let lut = WarpLut::build(&camera, grid);
    let mut window = Vec::new();
    c.bench_function("warp 144x144 window", |b| {
        b.iter(|| lut.warp(black_box(&frame), &mut window))
    });

    let rings: Vec<Ring> = calib.site.fiducial_rings.clone();
    let template = Template::from_rings(&rings, 0.0025);
    lut.warp(&frame, &mut window);
    let (mut scratch, mut map) = (ScoreScratch::default(), ScoreMap::default());
    c.bench_function("NID 29x29 template over a 144x144 window", |b| {
        b.iter(|| {
            score_map(
                &template,
                black_box(&window),
                144,
                144,
                &mut scratch,
                &mut map,
            )
        })
    });

    let jpeg = renderer
        .render(&Scene {
            jpeg_quality: Some(60),
            ..Scene::chair_at(Pose::new(-1.75, 0.1, 0.15), 5.0, 1)
        })
        .expect("render");
    c.bench_function("JPEG step of a 1024x768 q60 frame", |b| {
        b.iter(|| compression::step_sigma_dn(black_box(&jpeg)))
    });

    let mut vision = Vision::new(&calib);
    c.bench_function("locate (handoff window)", |b| {
        b.iter(|| vision.locate(black_box(&frame), SearchPrior::Handoff))
    });

    let frames: Vec<_> = docking_sequence(&calib.site, 3, 40.0, 2)
        .iter()
        .map(|s| renderer.render(s).expect("render"))
        .collect();
    let mut tracker = Tracker::new(
        Vision::with_views(vision.views().clone(), &calib, Default::default()),
        TrackConfig::default(),
    );
    tracker.step(&frames[0]).expect("frame");
    tracker.step(&frames[1]).expect("frame");
    c.bench_function("track one frame", |b| {
        // Each iteration tracks the same frame from the same two-frame history.
        b.iter_batched(
            || tracker.clone(),
            |mut primed| primed.step(black_box(&frames[2])),
            BatchSize::SmallInput,
        )
    });
    let handoff = Pose::new(-1.8, 0.0, 0.0);
    let left_print_xy_m = handoff.world_from_chair(calib.site.fiducials_chair_m[0]);
    let covered = renderer
        .render(&Scene {
            occluder: Some(Occluder::flat(0, 0.4, CoverSide::Right)),
            ..Scene::chair_at(handoff, 40.0, 4)
        })
        .expect("render");
    let views = vision.views().clone();
    let mut search_scratch = SearchScratch::default();
    c.bench_function(
        "covered fiducial: masked templates about its prediction",
        |b| {
            b.iter(|| {
                views.match_covered(
                    black_box(&covered),
                    left_print_xy_m,
                    1.0,
                    &mut search_scratch,
                )
            })
        },
    );
    c.bench_function("render one 1024x768 frame", |b| {
        b.iter(|| {
            renderer.render(black_box(&Scene::chair_at(
                Pose::new(-1.8, 0.0, 0.0),
                40.0,
                3,
            )))
        })
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30);
    targets = vision_benches
}
criterion_main!(benches);
