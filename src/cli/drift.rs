//! `atrs calibrate reference` and `atrs check` (CONTRACT.md): keep a reference view of the
//! site's fixed parts right after calibrating, then say of later frames whether the camera has
//! moved since.

use super::CalibArg;
use super::output::{emit, file_name};
use super::vision_cmds::{each_readable_frame, read_frame};
use crate::calib::{REFERENCE_JSON, REFERENCE_PNG};
use crate::drift::{DriftCheck, DriftReport, take_reference};
use anyhow::Context;
use serde::Serialize;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Instant, SystemTime};

#[derive(Debug, clap::Args)]
pub struct ReferenceArgs {
    #[command(flatten)]
    calib: CalibArg,
    /// A frame of the site from the calibrated camera, the lift platform clear and lit.
    image: PathBuf,
}

#[derive(Debug, clap::Args)]
pub struct CheckArgs {
    #[command(flatten)]
    calib: CalibArg,
    /// Frames to check (PNG or JPEG, 8-bit gray or RGB).
    #[arg(required = true)]
    images: Vec<PathBuf>,
}

/// `atrs calibrate reference`: writes CALIB/reference.json and CALIB/reference.png.
pub fn reference(args: &ReferenceArgs) -> anyhow::Result<ExitCode> {
    let calib = args.calib.load()?;
    let (width, height) = (calib.camera.image_width, calib.camera.image_height);
    let frame = read_frame(&args.image, width, height)?;
    let reference = take_reference(&calib, &frame, SystemTime::now())
        .with_context(|| format!("no reference from {}", args.image.display()))?;
    let dir = &args.calib.calib;
    reference.save(dir, SystemTime::now())?;
    println!(
        "kept {} patches of the fixed parts in {} and {} (calibration {:08x})",
        reference.patches.len(),
        dir.join(REFERENCE_JSON).display(),
        dir.join(REFERENCE_PNG).display(),
        reference.calibration_id
    );
    Ok(ExitCode::SUCCESS)
}

/// One JSON line of `atrs check`: CONTRACT's fields, then the reason code and the counts.
#[derive(Debug, Serialize)]
struct CheckLine<'a> {
    frame: &'a str,
    drift_px: Option<f64>,
    ok: bool,
    #[serde(skip_serializing_if = "Option::is_none")]
    reason: Option<String>,
    code: &'static str,
    shift_px: Option<[f64; 2]>,
    patches_agreeing: usize,
    patches_matched: usize,
    patches_total: usize,
    ms: f64,
}

impl<'a> CheckLine<'a> {
    fn new(frame: &'a str, report: &DriftReport, ms: f64) -> Self {
        let round = |value: f64| (value * 1000.0).round() / 1000.0;
        Self {
            frame,
            drift_px: report.drift_px.map(round),
            ok: report.ok(),
            reason: (!report.ok()).then(|| report.to_string()),
            code: report.verdict.code(),
            shift_px: report.shift_px.map(|s| s.map(round)),
            patches_agreeing: report.patches_agreeing,
            patches_matched: report.patches_matched,
            patches_total: report.patches_total,
            ms: round(ms),
        }
    }
}

/// `atrs check`: one JSON line per image; exit status as `locate`'s.
pub fn check(args: &CheckArgs) -> anyhow::Result<ExitCode> {
    let calib = args.calib.load()?;
    let dir = &args.calib.calib;
    let Some(reference) = calib.drift_reference.as_deref() else {
        anyhow::bail!(
            "{} has no reference view ({REFERENCE_JSON}): take one right after calibrating, with \
             `atrs calibrate reference --calib {} IMAGE` (IMAGE: a frame of the site, the lift \
             platform clear)",
            dir.display(),
            dir.display()
        );
    };
    let drift = DriftCheck::new(&calib, reference);
    let size = (calib.camera.image_width, calib.camera.image_height);
    each_readable_frame(&args.images, size, |path, frame| {
        let start = Instant::now();
        let report = drift.check(&frame, calib.camera.id())?;
        let ms = start.elapsed().as_secs_f64() * 1e3;
        emit(&CheckLine::new(&file_name(path), &report, ms))
    })
}
