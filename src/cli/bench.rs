//! `atrs bench`: milliseconds per located, drift-checked and tracked frame, on frames rendered here
//! (timing lives here and in the criterion benches, never in tests).

use super::CalibArg;
use crate::sim::render::{Renderer, Scene};
use crate::sim::sequences::{docking_sequence, random_handoff_poses};
use crate::vision::{Mode, SearchPrior, TrackConfig, Tracker, Vision};
use std::process::ExitCode;
use std::time::Instant;

#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    #[command(flatten)]
    calib: CalibArg,
    /// Frames to render and localise (random handoff poses, 5-95 kLux).
    #[arg(long, default_value_t = 20, value_parser = super::bounds::bench_frames)]
    frames: usize,
    /// Times each frame is processed; the least time is kept (a busy machine only adds time).
    #[arg(long, default_value_t = 5, value_parser = super::bounds::bench_repeats)]
    repeat: usize,
    /// Seed of the poses and the noise.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Also write the rendered frames into this folder (locate_NNN.png, track/NNNNNN.png), to
    /// time other implementations on the very same frames.
    #[arg(long)]
    save: Option<std::path::PathBuf>,
}

/// Median and worst of a set of timings, as text ("none" when there are none), milliseconds.
fn summary(mut ms: Vec<f64>) -> (String, String) {
    ms.sort_by(f64::total_cmp);
    let text = |value: Option<&f64>| value.map_or_else(|| "none".into(), |v| format!("{v:.3}"));
    (text(ms.get(ms.len() / 2)), text(ms.last()))
}

/// The least time of each frame over the runs, for the frames tracked in at least one run;
/// `runs[r][i]` is `None` where run `r` localised frame `i` instead of tracking it.
fn least_tracked_ms(runs: &[Vec<Option<f64>>]) -> Vec<f64> {
    let frames = runs.iter().map(Vec::len).max().unwrap_or(0);
    (0..frames)
        .filter_map(|index| {
            runs.iter()
                .filter_map(|run| run.get(index).copied().flatten())
                .reduce(f64::min)
        })
        .collect()
}

fn least_ms(repeat: usize, mut work: impl FnMut()) -> f64 {
    (0..repeat.max(1))
        .map(|_| {
            let start = Instant::now();
            work();
            start.elapsed().as_secs_f64() * 1e3
        })
        .fold(f64::INFINITY, f64::min)
}

pub fn run(args: &BenchArgs) -> anyhow::Result<ExitCode> {
    use anyhow::Context;
    let calib = args.calib.load()?;
    let renderer = Renderer::new(&calib);
    let start = Instant::now();
    let mut vision = Vision::new(&calib);
    eprintln!(
        "views built in {:.1} ms",
        start.elapsed().as_secs_f64() * 1e3
    );
    if let Some(dir) = &args.save {
        std::fs::create_dir_all(dir.join("track"))
            .with_context(|| format!("cannot create {}", dir.display()))?;
    }
    let drift = calib
        .drift_reference
        .as_deref()
        .map(|reference| crate::drift::DriftCheck::new(&calib, reference));
    let mut locate_ms = Vec::new();
    let mut check_ms = Vec::new();
    let mut found = 0;
    for (index, (pose, lux)) in random_handoff_poses(&calib.site, args.frames, args.seed)
        .into_iter()
        .enumerate()
    {
        let frame = renderer.render(&Scene::chair_at(pose, lux, args.seed + index as u64))?;
        if let Some(dir) = &args.save {
            frame.save(dir.join(format!("locate_{index:03}.png")))?;
        }
        let mut outcome = None;
        locate_ms.push(least_ms(args.repeat, || {
            outcome = Some(vision.locate(&frame, SearchPrior::Handoff))
        }));
        found += usize::from(matches!(outcome, Some(Ok(Ok(_)))));
        if let Some(drift) = &drift {
            check_ms.push(least_ms(args.repeat, || {
                let _ = drift.check(&frame, calib.camera.id());
            }));
        }
    }
    let sequence = docking_sequence(&calib.site, args.frames.max(3), 30.0, args.seed);
    let frames: Vec<_> = sequence
        .iter()
        .map(|scene| renderer.render(scene))
        .collect::<Result<_, _>>()?;
    if let Some(dir) = &args.save {
        for (index, frame) in frames.iter().enumerate() {
            frame.save(dir.join("track").join(format!("{index:06}.png")))?;
        }
    }
    let mut runs = Vec::new();
    for _ in 0..args.repeat.max(1) {
        let mut tracker = Tracker::new(
            Vision::with_views(vision.views().clone(), &calib, Default::default()),
            TrackConfig::default(),
        );
        let mut run = Vec::with_capacity(frames.len());
        for frame in &frames {
            let start = Instant::now();
            let report = tracker.step(frame)?;
            let ms = start.elapsed().as_secs_f64() * 1e3;
            run.push((report.mode == Mode::Track).then_some(ms));
        }
        runs.push(run);
    }
    let tracked = runs.iter().flatten().flatten().count();
    let (locate_median, locate_worst) = summary(locate_ms);
    let (track_median, track_worst) = summary(least_tracked_ms(&runs));
    println!(
        "frame 1024x768, one thread, least of {} runs per frame",
        args.repeat.max(1)
    );
    println!(
        "locate: {locate_median} ms median, {locate_worst} ms worst over {} frames ({found} found)",
        args.frames
    );
    match drift {
        Some(_) => {
            let (check_median, check_worst) = summary(check_ms);
            println!(
                "check:  {check_median} ms median, {check_worst} ms worst over {} frames (drift \
                 check against the calibration's reference view)",
                args.frames
            );
        }
        None => println!("check:  no reference view in the calibration (atrs calibrate reference)"),
    }
    println!(
        "track:  {track_median} ms median, {track_worst} ms worst per tracked frame ({} tracked of {})",
        tracked / args.repeat.max(1),
        frames.len()
    );
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn untracked_frames_add_no_time_and_each_frame_keeps_its_least() {
        let runs = vec![
            vec![None, Some(0.5), None, Some(0.3)],
            vec![None, Some(0.4), None, Some(0.6)],
        ];
        assert_eq!(least_tracked_ms(&runs), vec![0.4, 0.3]);
    }
}
