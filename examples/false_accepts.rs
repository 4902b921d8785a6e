//! Measures how often the vision accepts a wrong pose on frames where it must not: an empty site
//! and a chair in deep dusk, through several response curves, with fresh sensor noise on every
//! frame. Each condition is a 15 Hz sequence through the tracker, as the engine runs it, so both
//! single-frame accepts and *confirmed* ones (what the engine would act on) are counted. After
//! each wrong frame, the tracker as it left it meets fresh next frames: how often it carries the
//! wrong pair on tells whether confirmation is a second test or a rubber stamp.
//!
//! A scene's noise-free signal is rendered once ([`Renderer::signal`]) and every frame draws
//! only its own sensor noise, exactly as a full render with that seed would: millions of frames
//! are then a matter of hours, not days.
//!
//! `cargo run --release --example false_accepts -- FRAMES_PER_CONDITION [THREADS] [FIRST_SEED]
//! [JPEG_QUALITY] [covered]` (`-- --help` says what each is; runs with different `FIRST_SEED`s,
//! e.g. 1, 1001, 2001, draw different noise and add up). With a JPEG quality every frame is compressed as an MJPEG camera
//! would, and the scenes are the dim daylight where the codec's patterns rival the print's few
//! gray levels. With `covered` as well, the scenes are instead a chair whose left print is
//! wholly under a flat cover, at poses across the handoff box: its visible print must never
//! pair with a cover's corner or the chair's own shapes.
// A measurement tool: it prints its table and stops on a broken set-up.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::print_stdout,
    clippy::print_stderr
)]

use atrs::calib::Calibration;
use atrs::geometry::{Pose, wrap_angle};
use atrs::sim::render::{CoverSide, Occluder, Renderer, ResponseCurve, Scene, jpeg_round_trip};
use atrs::vision::search::{MatchViews, ViewConfig};
use atrs::vision::track::MAX_JUMP_M;
use atrs::vision::{DetectConfig, Localisation, TrackConfig, Tracker, Vision};
use clap::{Parser, ValueEnum};
use image::GrayImage;
use rayon::prelude::*;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

/// A pose further than this from the truth is wrong (tests/common's bounds).
const WRONG_POSE_M: f64 = 0.03;
const WRONG_POSE_RAD: f64 = 0.0524;
/// Frames per sequence: the tracker starts afresh every this many frames.
const SEQUENCE_FRAMES: usize = 150;
/// After a wrong frame, how many fresh next frames (each from the tracker as the wrong frame
/// left it) are tried, to measure how often tracking carries a wrong pair on: a pose is
/// confirmed only after [`TrackConfig::confirm_frames`] frames in a row.
const HOLD_TRIES: u64 = 200;
/// Sets the noise seeds of the tries apart from every frame's of the sequences.
const HOLD_NOISE_BIT: u64 = 1 << 63;

#[derive(Default, Clone, Copy)]
struct Count {
    frames: usize,
    accepted: usize,
    wrong: usize,
    wrong_confirmed: usize,
    /// Of the tries after wrong frames, those where the tracker carried the wrong pair on.
    held: usize,
    hold_tries: usize,
}

impl Count {
    fn add(&mut self, other: &Count) {
        self.frames += other.frames;
        self.accepted += other.accepted;
        self.wrong += other.wrong;
        self.wrong_confirmed += other.wrong_confirmed;
        self.held += other.held;
        self.hold_tries += other.hold_tries;
    }
}

/// What every job shares: the calibration, its renderer and its vision's views.
struct Site {
    calib: Calibration,
    renderer: Renderer,
    views: Arc<MatchViews>,
}

fn run(
    site: &Site,
    scene: &Scene,
    (frames, seed, jpeg_quality): (usize, u64, Option<u8>),
) -> Count {
    let vision = Vision::with_views(site.views.clone(), &site.calib, DetectConfig::default());
    let mut tracker = Tracker::new(vision, TrackConfig::default());
    let mut count = Count::default();
    let (chair, response) = (scene.chair, scene.response);
    let signal = site.renderer.signal(scene);
    for k in 0..frames {
        if k % SEQUENCE_FRAMES == 0 {
            tracker.reset();
        }
        let noise_seed = seed * 10_000_019 + k as u64;
        let frame_of = |noise_seed: u64| {
            let frame = signal.exposed(noise_seed, response);
            match jpeg_quality {
                Some(quality) => jpeg_round_trip(&frame, quality).unwrap(),
                None => frame,
            }
        };
        let report = tracker.step(&frame_of(noise_seed)).unwrap();
        count.frames += 1;
        if let Ok(found) = &report.outcome {
            count.accepted += 1;
            let wrong = chair.is_none_or(|truth| {
                found.pose.distance_m(&truth) > WRONG_POSE_M
                    || wrap_angle(found.pose.theta_rad - truth.theta_rad).abs() > WRONG_POSE_RAD
            });
            if wrong {
                // What a wrong pose paired, to reproduce and study it.
                eprintln!("wrong at frame {k} of seed {seed}: {found:?}");
                count.hold_tries += HOLD_TRIES as usize;
                count.held += (0..HOLD_TRIES)
                    .filter(|t| {
                        let next = frame_of(HOLD_NOISE_BIT | (noise_seed * HOLD_TRIES + t));
                        carried_on(tracker.clone(), &next, found)
                    })
                    .count();
            }
            count.wrong += usize::from(wrong);
            count.wrong_confirmed += usize::from(wrong && report.confirmed);
        }
    }
    count
}

/// Whether `tracker`, as a wrong frame left it, finds the same pair in `next`: both fiducials
/// within a frame's motion ([`MAX_JUMP_M`]) of the wrong ones, so the run towards confirmation
/// goes on.
fn carried_on(mut tracker: Tracker, next: &GrayImage, wrong: &Localisation) -> bool {
    tracker.step(next).unwrap().outcome.is_ok_and(|found| {
        found
            .fiducials
            .iter()
            .zip(&wrong.fiducials)
            .all(|(a, b)| (a.x_m - b.x_m).hypot(a.y_m - b.y_m) <= MAX_JUMP_M)
    })
}

/// The run's arguments, by position as the README's commands give them.
#[derive(Parser)]
#[command(about = "How often the vision accepts a wrong pose where it must not")]
struct Args {
    /// Frames per condition.
    #[arg(default_value_t = 1000, value_parser = clap::value_parser!(u64).range(1..))]
    frames: u64,
    /// Worker threads.
    #[arg(default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..))]
    threads: u64,
    /// The first noise seed: runs from different seeds (1, 1001, 2001, ...) add up.
    #[arg(default_value_t = 1)]
    first_seed: u64,
    /// Compress every frame once at this JPEG quality, as an MJPEG camera would.
    #[arg(value_parser = clap::value_parser!(u8).range(1..=100))]
    jpeg_quality: Option<u8>,
    /// `covered`: a chair with its left print under a flat cover, instead of dusk and empty
    /// sites (needs a JPEG quality).
    #[arg(requires = "jpeg_quality")]
    scenes: Option<Scenes>,
}

#[derive(Clone, Copy, ValueEnum)]
enum Scenes {
    Covered,
}

fn main() {
    let args = Args::parse();
    let (frames, threads) = (args.frames as usize, args.threads as usize);
    let (first_seed, jpeg_quality) = (args.first_seed, args.jpeg_quality);
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build_global()
        .unwrap();
    let calib = Calibration::nominal().unwrap();
    let site = Site {
        renderer: Renderer::new(&calib),
        views: Arc::new(MatchViews::new(&calib, ViewConfig::default())),
        calib,
    };
    let conditions = match args.scenes {
        Some(Scenes::Covered) => covered_conditions(site.calib.site.handoff_pose),
        None => plain_conditions(site.calib.site.handoff_pose, jpeg_quality.is_some()),
    };
    // Chunks of a condition run in parallel, each with its own seed.
    let chunk = frames.div_ceil(threads * 4);
    let jobs: Vec<(usize, u64)> = conditions
        .iter()
        .enumerate()
        .flat_map(|(c, _)| (0..frames.div_ceil(chunk)).map(move |j| (c, j as u64)))
        .collect();
    let (finished, wrong_so_far) = (AtomicUsize::new(0), AtomicUsize::new(0));
    let results: Vec<(usize, Count)> = jobs
        .par_iter()
        .map(|(c, j)| {
            let count = run(
                &site,
                &conditions[*c],
                (chunk, first_seed + *c as u64 * 1_000_000 + j, jpeg_quality),
            );
            // Progress, and what a run cut short has already shown.
            let done = finished.fetch_add(1, Ordering::Relaxed) + 1;
            let wrong = wrong_so_far.fetch_add(count.wrong, Ordering::Relaxed) + count.wrong;
            eprintln!(
                "{done}/{} jobs, {} frames, {wrong} wrong so far",
                jobs.len(),
                done * chunk
            );
            (*c, count)
        })
        .collect();
    println!(
        "| scene | lux (kLux) | response | vignetting | frames | accepted | wrong | wrong and confirmed | a wrong pair carried on a fresh frame |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    let mut total = Count::default();
    for (c, scene) in conditions.iter().enumerate() {
        let mut sum = Count::default();
        for (_, count) in results.iter().filter(|(i, _)| *i == c) {
            sum.add(count);
        }
        total.add(&sum);
        let what = match (scene.chair, scene.occluder) {
            (None, _) => "empty site".to_string(),
            (Some(pose), None) => format!(
                "chair at {:.2}, {:.2}, {:.2}",
                pose.x_m, pose.y_m, pose.theta_rad
            ),
            (Some(pose), Some(cover)) => format!(
                "chair at {:.2}, {:.2}, {:.2}, left print covered from the {:?}",
                pose.x_m, pose.y_m, pose.theta_rad, cover.from
            ),
        };
        println!(
            "| {what} | {} | {:?} | {} | {} | {} | {} | {} | {} of {} |",
            scene.lux_klux,
            scene.response,
            scene.vignetting,
            sum.frames,
            sum.accepted,
            sum.wrong,
            sum.wrong_confirmed,
            sum.held,
            sum.hold_tries
        );
    }
    println!(
        "\nall: {} frames, {} wrong, {} wrong and confirmed; a wrong pair carried on {} of {} fresh next frames",
        total.frames, total.wrong, total.wrong_confirmed, total.held, total.hold_tries
    );
    if total.wrong == 0 {
        // With no event in n independent trials, the rate is below 3 / n at 95 % confidence.
        println!(
            "a wrong pose per frame: below {:.1e} at 95 % confidence",
            3.0 / total.frames as f64
        );
    }
}

/// An empty site and a chair at the handoff in dusk (or, through the codec, dim daylight),
/// through three response curves.
fn plain_conditions(handoff: Pose, compressed: bool) -> Vec<Scene> {
    let (empty_klux, chair_klux): (&[f64], &[f64]) = if compressed {
        (&[1.0, 3.0, 5.0, 8.0, 12.0], &[1.0, 2.0, 3.0])
    } else {
        (&[0.1, 0.2, 0.5, 1.0, 5.0], &[0.1, 0.2, 0.5])
    };
    let mut conditions = Vec::new();
    for response in [
        ResponseCurve::Linear,
        ResponseCurve::Gamma(0.4),
        ResponseCurve::Srgb,
    ] {
        let scene = |chair: Option<Pose>, lux: f64| Scene {
            chair,
            response,
            ..Scene::chair_at(Pose::default(), lux, 0)
        };
        conditions.extend(empty_klux.iter().map(|&lux| scene(None, lux)));
        conditions.extend(chair_klux.iter().map(|&lux| scene(Some(handoff), lux)));
    }
    conditions
}

/// A chair with its left print wholly under a flat cover, in dim daylight with and without
/// vignetting: at the handoff, and at the poses of the box where such covers once paired
/// wrongly in single stills (README, "Known wrong poses").
fn covered_conditions(handoff: Pose) -> Vec<Scene> {
    let poses = [
        handoff,
        Pose::new(-2.2842, 0.3215, -0.1387),
        Pose::new(-1.7674, -0.3520, 0.4561),
    ];
    let mut conditions = Vec::new();
    for pose in poses {
        for from in [CoverSide::Back, CoverSide::Front] {
            for (lux, vignetting) in [(5.0, 0.0), (8.0, 0.0), (12.0, 0.6)] {
                conditions.push(Scene {
                    occluder: Some(Occluder::flat(0, 1.0, from)),
                    vignetting,
                    ..Scene::chair_at(pose, lux, 0)
                });
            }
        }
    }
    conditions
}
