//! `atrs locate` and `atrs track`.

use super::CalibArg;
use super::output::{FrameLine, emit, file_name, recorded_frame_name};
use crate::geometry::Pose;
use crate::vision::{SearchPrior, TrackConfig, Tracker, Vision};
use anyhow::Context;
use image::GrayImage;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

#[derive(Debug, clap::Args)]
pub struct LocateArgs {
    #[command(flatten)]
    calib: CalibArg,
    /// Centre the search window about this world point (X,Y, metres) instead of the handoff site,
    /// e.g. the docked pose when undocking starts.
    #[arg(long, value_parser = super::bounds::site_point, value_name = "X,Y", allow_hyphen_values = true)]
    near: Option<[f64; 2]>,
    /// Images to localise (PNG or JPEG, 8-bit gray or RGB).
    #[arg(required = true)]
    images: Vec<PathBuf>,
}

#[derive(Debug, clap::Args)]
pub struct TrackArgs {
    #[command(flatten)]
    calib: CalibArg,
    /// Folder of PNG frames, one 15 Hz sequence in file-name order, or a recording (`.mcap`,
    /// tracked with the calibration it carries).
    frames_dir: PathBuf,
}

/// A recording's path (`.mcap`).
pub fn is_recording(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case(crate::record::thread::EXTENSION))
}

/// Reads an image as 8-bit gray and checks its size against the calibration.
pub fn read_frame(path: &Path, width: u32, height: u32) -> anyhow::Result<GrayImage> {
    Ok(crate::io::image_file::read_gray(path, width, height)?)
}

pub fn locate(args: &LocateArgs) -> anyhow::Result<ExitCode> {
    let calib = args.calib.load()?;
    let mut vision = Vision::new(&calib);
    let prior = match args.near {
        Some([x, y]) => SearchPrior::Near(Pose::new(x, y, calib.site.handoff_pose.theta_rad)),
        None => SearchPrior::Handoff,
    };
    let size = (calib.camera.image_width, calib.camera.image_height);
    each_readable_frame(&args.images, size, |path, frame| {
        let start = Instant::now();
        let outcome = vision.locate(&frame, prior)?;
        let ms = start.elapsed().as_secs_f64() * 1e3;
        emit(&FrameLine::new(&file_name(path), &outcome, None, ms))
    })
}

/// Runs `each` on every image that reads as a frame of `size`; an unreadable one is named on
/// stderr and skipped, and makes the exit status a failure (CONTRACT `locate`).
pub fn each_readable_frame(
    paths: &[PathBuf],
    (width, height): (u32, u32),
    mut each: impl FnMut(&Path, GrayImage) -> anyhow::Result<()>,
) -> anyhow::Result<ExitCode> {
    let mut unreadable = 0;
    for path in paths {
        match read_frame(path, width, height) {
            Ok(frame) => each(path, frame)?,
            Err(error) => {
                eprintln!("atrs: {error:#}");
                unreadable += 1;
            }
        }
    }
    Ok(if unreadable == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

/// The PNG files of a folder, sorted by name.
pub fn png_frames(dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let entries = std::fs::read_dir(dir)
        .with_context(|| format!("cannot read frames folder {}", dir.display()))?;
    let mut frames: Vec<PathBuf> = entries
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e.eq_ignore_ascii_case("png")))
        .collect();
    frames.sort();
    anyhow::ensure!(!frames.is_empty(), "no PNG frames in {}", dir.display());
    Ok(frames)
}

pub fn track(args: &TrackArgs) -> anyhow::Result<ExitCode> {
    if is_recording(&args.frames_dir) {
        return track_recording(&args.frames_dir);
    }
    let calib = args.calib.load()?;
    let frames = png_frames(&args.frames_dir)?;
    let mut tracker = Tracker::new(Vision::new(&calib), TrackConfig::default());
    let mut unreadable = 0;
    for path in &frames {
        let frame = match read_frame(path, calib.camera.image_width, calib.camera.image_height) {
            Ok(frame) => frame,
            Err(error) => {
                eprintln!("atrs: {error:#}");
                unreadable += 1;
                // A missing frame breaks the constant-velocity history.
                tracker.forget_motion();
                continue;
            }
        };
        let start = Instant::now();
        let report = tracker.step(&frame)?;
        let ms = start.elapsed().as_secs_f64() * 1e3;
        emit(&FrameLine::new(
            &file_name(path),
            &report.outcome,
            Some(report.mode),
            ms,
        ))?;
    }
    Ok(if unreadable == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

/// `atrs track FILE.mcap`: the recorded frames with the recorded calibration, read a frame at
/// a time.
fn track_recording(path: &Path) -> anyhow::Result<ExitCode> {
    let mut frames = crate::record::RecordingStream::open(path)?;
    let mut tracker = Tracker::new(Vision::new(frames.calibration()), TrackConfig::default());
    let mut index = 0;
    while let Some(frame) = frames.next_frame() {
        let frame = frame?;
        let start = Instant::now();
        let report = tracker.step(&frame.image)?;
        let ms = start.elapsed().as_secs_f64() * 1e3;
        let name = recorded_frame_name(path, index);
        emit(&FrameLine::new(
            &name,
            &report.outcome,
            Some(report.mode),
            ms,
        ))?;
        index += 1;
    }
    if frames.truncated() {
        eprintln!(
            "atrs: {} was cut short: read its {index} complete frames",
            path.display()
        );
    }
    Ok(ExitCode::SUCCESS)
}
