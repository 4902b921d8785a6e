//! `atrs diagnose` (CONTRACT.md): the fields of `locate` / `track` for each frame, plus the
//! cause of a failure, its hint and the measurements behind it.

use super::CalibArg;
use super::output::{emit, file_name};
use super::vision_cmds::{is_recording, png_frames, read_frame};
use crate::calib::Calibration;
use crate::diagnose::Diagnoser;
use crate::diagnose::report::ReportFrame;
use crate::plots::diagnosis::{TimelineFrame, write_diagnosis};
use crate::vision::{TrackConfig, Tracker, Vision};
use anyhow::Context;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

#[derive(Debug, clap::Args)]
pub struct DiagnoseArgs {
    #[command(flatten)]
    calib: CalibArg,
    /// Images (each a still, localised afresh), folders of PNG frames (each a 15 Hz sequence
    /// in file-name order, as `atrs track`) or recordings (`.mcap`, diagnosed with the
    /// calibration each carries).
    #[arg(required = true)]
    inputs: Vec<PathBuf>,
    /// Also write the timeline (timeline.png: scores, margin, brightness, contrast,
    /// sharpness, exposure) and the table of causes (causes.md) into this folder.
    #[arg(long, value_name = "DIR")]
    plot: Option<PathBuf>,
}

/// The frames diagnosed so far, for `--plot` (none kept without it).
struct Timeline(Option<Vec<TimelineFrame>>);

pub fn run(args: &DiagnoseArgs) -> anyhow::Result<ExitCode> {
    // Loaded for the first image or folder: recordings carry their own.
    let mut with_calib: Option<((u32, u32), Diagnoser)> = None;
    let mut timeline = Timeline(args.plot.as_ref().map(|_| Vec::new()));
    let mut unreadable = 0;
    for input in &args.inputs {
        if is_recording(input) {
            diagnose_recording(input, &mut timeline)?;
            continue;
        }
        let (size, diagnoser) = match with_calib.as_mut() {
            Some(loaded) => loaded,
            None => with_calib.insert(diagnoser_of(&args.calib.load()?)),
        };
        let size = *size;
        diagnoser.reset();
        let frames = match input.is_dir() {
            true => png_frames(input)?,
            false => vec![input.clone()],
        };
        for path in &frames {
            match read_frame(path, size.0, size.1) {
                Ok(frame) => diagnose_one(diagnoser, &file_name(path), &frame, &mut timeline)?,
                Err(error) => {
                    eprintln!("atrs: {error:#}");
                    unreadable += 1;
                    diagnoser.tracker_mut().forget_motion();
                }
            }
        }
    }
    if let (Some(dir), Timeline(Some(frames))) = (&args.plot, &timeline) {
        write_diagnosis(frames, dir)
            .with_context(|| format!("cannot write the diagnosis plots into {}", dir.display()))?;
    }
    Ok(if unreadable == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

/// The frame size a calibration expects, and a diagnoser with it.
fn diagnoser_of(calib: &Calibration) -> ((u32, u32), Diagnoser) {
    let tracker = Tracker::new(Vision::new(calib), TrackConfig::default());
    let size = (calib.camera.image_width, calib.camera.image_height);
    (size, Diagnoser::new(tracker, calib))
}

/// A recording, frame by frame, with its own calibration (and its drift reference).
fn diagnose_recording(path: &Path, timeline: &mut Timeline) -> anyhow::Result<()> {
    let mut review = crate::diagnose::review::Review::open(path)?;
    while let Some(frame) = review.step() {
        let (frame, _) = frame?;
        let report = ReportFrame {
            name: &frame.name,
            outcome: &frame.outcome,
            mode: frame.mode,
            diagnosis: &frame.diagnosis,
            ms: frame.ms,
        };
        emit_frame(&report, timeline)?;
    }
    Ok(())
}

fn diagnose_one(
    diagnoser: &mut Diagnoser,
    name: &str,
    frame: &image::GrayImage,
    timeline: &mut Timeline,
) -> anyhow::Result<()> {
    let start = Instant::now();
    let (report, diagnosis) = diagnoser.step(frame)?;
    let ms = start.elapsed().as_secs_f64() * 1e3;
    let report = ReportFrame {
        name,
        outcome: &report.outcome,
        mode: report.mode,
        diagnosis: &diagnosis,
        ms,
    };
    emit_frame(&report, timeline)
}

/// Prints a frame's line, and keeps it for `--plot`.
fn emit_frame(frame: &ReportFrame, timeline: &mut Timeline) -> anyhow::Result<()> {
    emit(&frame.line())?;
    if let Timeline(Some(frames)) = timeline {
        frames.push(frame.timeline_frame());
    }
    Ok(())
}
