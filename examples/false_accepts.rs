//! Measures how often the vision accepts a wrong pose on frames where it must not: an empty site
//! and a chair in deep dusk, through several response curves, with fresh sensor noise on every
//! frame. Each condition is a 15 Hz sequence through the tracker, as the engine runs it, so both
//! single-frame accepts and *confirmed* ones (what the engine would act on) are counted.
//!
//! `cargo run --release --example false_accepts -- FRAMES_PER_CONDITION [THREADS]`
// A measurement tool: it prints its table and stops on a broken set-up.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::print_stdout)]

use atrs::calib::Calibration;
use atrs::geometry::{Pose, wrap_angle};
use atrs::sim::render::{Renderer, ResponseCurve, Scene};
use atrs::vision::{TrackConfig, Tracker, Vision};
use rayon::prelude::*;

/// A pose further than this from the truth is wrong (tests/common's bounds).
const WRONG_POSE_M: f64 = 0.03;
const WRONG_POSE_RAD: f64 = 0.0524;
/// Frames per sequence: the tracker starts afresh every this many frames.
const SEQUENCE_FRAMES: usize = 150;

#[derive(Default, Clone, Copy)]
struct Count {
    frames: usize,
    accepted: usize,
    wrong: usize,
    wrong_confirmed: usize,
}

fn run(
    calib: &Calibration,
    renderer: &Renderer,
    chair: Option<Pose>,
    lux: f64,
    response: ResponseCurve,
    frames: usize,
    seed: u64,
) -> Count {
    let mut tracker = Tracker::new(Vision::new(calib), TrackConfig::default());
    let mut count = Count::default();
    for k in 0..frames {
        if k % SEQUENCE_FRAMES == 0 {
            tracker.reset();
        }
        let scene = Scene {
            chair,
            response,
            ..Scene::chair_at(Pose::default(), lux, seed * 10_000_019 + k as u64)
        };
        let report = tracker.step(&renderer.render(&scene).unwrap()).unwrap();
        count.frames += 1;
        if let Ok(found) = &report.outcome {
            count.accepted += 1;
            let wrong = chair.is_none_or(|truth| {
                found.pose.distance_m(&truth) > WRONG_POSE_M
                    || wrap_angle(found.pose.theta_rad - truth.theta_rad).abs() > WRONG_POSE_RAD
            });
            count.wrong += usize::from(wrong);
            count.wrong_confirmed += usize::from(wrong && report.confirmed);
        }
    }
    count
}

fn main() {
    let frames: usize = std::env::args().nth(1).map_or(1000, |s| s.parse().unwrap());
    let threads: usize = std::env::args().nth(2).map_or(1, |s| s.parse().unwrap());
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build_global()
        .unwrap();
    let calib = Calibration::nominal().unwrap();
    let renderer = Renderer::new(&calib);
    let handoff = calib.site.handoff_pose;
    let mut conditions = Vec::new();
    for response in [
        ResponseCurve::Linear,
        ResponseCurve::Gamma(0.4),
        ResponseCurve::Srgb,
    ] {
        for lux in [0.1, 0.2, 0.5, 1.0, 5.0] {
            conditions.push((None, lux, response));
        }
        for lux in [0.1, 0.2, 0.5] {
            conditions.push((Some(handoff), lux, response));
        }
    }
    // Chunks of a condition run in parallel, each with its own seed.
    let chunk = frames.div_ceil(threads.max(1) * 4).max(1);
    let jobs: Vec<(usize, u64)> = conditions
        .iter()
        .enumerate()
        .flat_map(|(c, _)| (0..frames.div_ceil(chunk)).map(move |j| (c, j as u64)))
        .collect();
    let results: Vec<(usize, Count)> = jobs
        .par_iter()
        .map(|(c, j)| {
            let (chair, lux, response) = conditions[*c];
            (
                *c,
                run(
                    &calib,
                    &renderer,
                    chair,
                    lux,
                    response,
                    chunk,
                    1 + *c as u64 * 1000 + j,
                ),
            )
        })
        .collect();
    println!("| scene | lux (kLux) | response | frames | accepted | wrong | wrong and confirmed |");
    println!("|---|---|---|---|---|---|---|");
    let mut total = Count::default();
    for (c, (chair, lux, response)) in conditions.iter().enumerate() {
        let mut sum = Count::default();
        for (_, count) in results.iter().filter(|(i, _)| *i == c) {
            sum.frames += count.frames;
            sum.accepted += count.accepted;
            sum.wrong += count.wrong;
            sum.wrong_confirmed += count.wrong_confirmed;
        }
        total.frames += sum.frames;
        total.wrong += sum.wrong;
        total.wrong_confirmed += sum.wrong_confirmed;
        let scene = if chair.is_some() {
            "chair at handoff"
        } else {
            "empty site"
        };
        println!(
            "| {scene} | {lux} | {response:?} | {} | {} | {} | {} |",
            sum.frames, sum.accepted, sum.wrong, sum.wrong_confirmed
        );
    }
    println!(
        "\nall: {} frames, {} wrong, {} wrong and confirmed",
        total.frames, total.wrong, total.wrong_confirmed
    );
}
