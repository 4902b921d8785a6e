//! Measures how often the vision accepts a wrong pose on frames where it must not: an empty site
//! and a chair in deep dusk, through several response curves, with fresh sensor noise on every
//! frame. Each condition is a 15 Hz sequence through the tracker, as the engine runs it, so both
//! single-frame accepts and *confirmed* ones (what the engine would act on) are counted.
//!
//! A scene's noise-free signal is rendered once ([`Renderer::signal`]) and every frame draws
//! only its own sensor noise, exactly as a full render with that seed would: millions of frames
//! are then a matter of hours, not days.
//!
//! `cargo run --release --example false_accepts -- FRAMES_PER_CONDITION [THREADS] [FIRST_SEED]
//! [JPEG_QUALITY]` (runs with different `FIRST_SEED`s, e.g. 1, 1001, 2001, draw different noise
//! and add up). With a JPEG quality every frame is compressed as an MJPEG camera would, and the
//! scenes are the dim daylight where the codec's patterns rival the print's few gray levels.
// A measurement tool: it prints its table and stops on a broken set-up.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::print_stdout,
    clippy::print_stderr
)]

use atrs::calib::Calibration;
use atrs::geometry::{Pose, wrap_angle};
use atrs::sim::render::{Renderer, ResponseCurve, Scene, jpeg_round_trip};
use atrs::vision::search::{MatchViews, ViewConfig};
use atrs::vision::{DetectConfig, TrackConfig, Tracker, Vision};
use rayon::prelude::*;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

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

/// What every job shares: the calibration, its renderer and its vision's views.
struct Site {
    calib: Calibration,
    renderer: Renderer,
    views: Arc<MatchViews>,
}

fn run(
    site: &Site,
    chair: Option<Pose>,
    lux: f64,
    response: ResponseCurve,
    (frames, seed, jpeg_quality): (usize, u64, Option<u8>),
) -> Count {
    let vision = Vision::with_views(site.views.clone(), &site.calib, DetectConfig::default());
    let mut tracker = Tracker::new(vision, TrackConfig::default());
    let mut count = Count::default();
    let scene = Scene {
        chair,
        response,
        ..Scene::chair_at(Pose::default(), lux, 0)
    };
    let signal = site.renderer.signal(&scene);
    for k in 0..frames {
        if k % SEQUENCE_FRAMES == 0 {
            tracker.reset();
        }
        let mut frame = signal.exposed(seed * 10_000_019 + k as u64, response);
        if let Some(quality) = jpeg_quality {
            frame = jpeg_round_trip(&frame, quality).unwrap();
        }
        let report = tracker.step(&frame).unwrap();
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
    let first_seed: u64 = std::env::args().nth(3).map_or(1, |s| s.parse().unwrap());
    let jpeg_quality: Option<u8> = std::env::args().nth(4).map(|s| s.parse().unwrap());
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
    let handoff = site.calib.site.handoff_pose;
    let (empty_klux, chair_klux): (&[f64], &[f64]) = match jpeg_quality {
        None => (&[0.1, 0.2, 0.5, 1.0, 5.0], &[0.1, 0.2, 0.5]),
        Some(_) => (&[1.0, 3.0, 5.0, 8.0, 12.0], &[1.0, 2.0, 3.0]),
    };
    let mut conditions = Vec::new();
    for response in [
        ResponseCurve::Linear,
        ResponseCurve::Gamma(0.4),
        ResponseCurve::Srgb,
    ] {
        for &lux in empty_klux {
            conditions.push((None, lux, response));
        }
        for &lux in chair_klux {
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
    let (finished, wrong_so_far) = (AtomicUsize::new(0), AtomicUsize::new(0));
    let results: Vec<(usize, Count)> = jobs
        .par_iter()
        .map(|(c, j)| {
            let (chair, lux, response) = conditions[*c];
            let count = run(
                &site,
                chair,
                lux,
                response,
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
    if total.wrong == 0 {
        // With no event in n independent trials, the rate is below 3 / n at 95 % confidence.
        println!(
            "a wrong pose per frame: below {:.1e} at 95 % confidence",
            3.0 / total.frames as f64
        );
    }
}
