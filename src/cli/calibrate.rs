//! `atrs calibrate intrinsics` and `atrs calibrate extrinsics` (CONTRACT.md; `reference` is in
//! [`super::drift`]): photos of a board
//! in, intrinsics out; marked points in, the camera's pose out; `--write` puts the result into
//! the calibration's camera.json after backing the old file up.

use super::output::file_name;
use crate::calib::{CameraCalib, camera_json, read_limited, replace_with_backup};
use crate::calibrate::{
    ExtrinsicSolution, INTRINSIC_NAMES, IntrinsicSolution, Intrinsics, MarkedPoint, TargetSpec,
    board_view_shape, calibrate_intrinsics, coverage_of, detect_target, solve_extrinsics,
};
use crate::io::image_file::{MAX_IMAGE_FILE_BYTES, decode_gray};
use anyhow::{Context, bail};
use rayon::prelude::*;
use serde_json::{Value, json};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::SystemTime;

#[derive(Debug, clap::Args)]
pub struct CalibrateArgs {
    #[command(subcommand)]
    step: CalibrateStep,
}

#[derive(Debug, clap::Subcommand)]
enum CalibrateStep {
    /// Intrinsics (focal lengths, principal point, distortion) from photos of a flat board.
    Intrinsics(IntrinsicsArgs),
    /// The camera's pose (extrinsics) from marked image points of known world position.
    Extrinsics(ExtrinsicsArgs),
    /// Keep, beside the calibration, the reference view the drift check (`atrs check`) needs.
    Reference(super::drift::ReferenceArgs),
}

#[derive(Debug, clap::Args)]
struct IntrinsicsArgs {
    /// The board: chessboard:COLSxROWS:SQUARE_M, circles:COLSxROWS:PITCH_M or
    /// acircles:COLSxROWS:SIZE_M (OpenCV's pattern sizes and asymmetric grid).
    #[arg(long, value_parser = TargetSpec::parse)]
    target: TargetSpec,
    /// One JSON document on stdout instead of the readable summary.
    #[arg(long)]
    json: bool,
    /// Calibration folder whose camera.json `--write` updates.
    #[arg(long, requires = "write")]
    calib: Option<PathBuf>,
    /// Replace the intrinsics in CALIB/camera.json (its extrinsics kept, the old file backed up).
    #[arg(long, requires = "calib")]
    write: bool,
    /// Photos of the board (PNG or JPEG), all of one camera and size.
    #[arg(required = true)]
    images: Vec<PathBuf>,
}

#[derive(Debug, clap::Args)]
struct ExtrinsicsArgs {
    /// Calibration folder: the intrinsics come from its camera.json.
    #[arg(long, default_value = "calib")]
    calib: PathBuf,
    /// The marked points: {"points": [{"world_m": [x, y, z], "pixel": [u, v]}, ...]}.
    #[arg(long)]
    points: PathBuf,
    /// One JSON document on stdout instead of the readable summary.
    #[arg(long)]
    json: bool,
    /// Replace the extrinsics in CALIB/camera.json (the old file backed up).
    #[arg(long)]
    write: bool,
}

pub fn run(args: &CalibrateArgs) -> anyhow::Result<ExitCode> {
    match &args.step {
        CalibrateStep::Intrinsics(args) => intrinsics(args),
        CalibrateStep::Extrinsics(args) => extrinsics(args),
        CalibrateStep::Reference(args) => super::drift::reference(args),
    }
}

/// One photo's detection: the board's pixels or why it was not found.
struct Detection {
    name: String,
    found: Result<Vec<[f64; 2]>, String>,
}

fn intrinsics(args: &IntrinsicsArgs) -> anyhow::Result<ExitCode> {
    let images = args
        .images
        .par_iter()
        .map(|path| {
            let bytes = read_limited(path, MAX_IMAGE_FILE_BYTES)
                .with_context(|| format!("cannot read image {}", path.display()))?;
            decode_gray(&bytes).with_context(|| format!("cannot read image {}", path.display()))
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    let (width, height) = images[0].dimensions();
    if let Some((path, image)) = args
        .images
        .iter()
        .zip(&images)
        .find(|(_, i)| i.dimensions() != (width, height))
    {
        bail!(
            "{} is {}x{}, but {} is {width}x{height}: one calibration is for one camera mode",
            path.display(),
            image.width(),
            image.height(),
            args.images[0].display()
        );
    }
    let detections: Vec<Detection> = args
        .images
        .par_iter()
        .zip(&images)
        .map(|(path, image)| Detection {
            name: file_name(path),
            found: detect_target(image, &args.target).map_err(|miss| miss.to_string()),
        })
        .collect();
    let found: Vec<Vec<[f64; 2]>> = detections
        .iter()
        .filter_map(|d| d.found.clone().ok())
        .collect();
    let solution = calibrate_intrinsics(&args.target.object_points_m(), &found, width, height)
        .with_context(|| {
            format!(
                "{} of {} photos show the whole board",
                found.len(),
                images.len()
            )
        })?;
    let document = intrinsics_document(&args.target, &detections, &solution);
    if args.json {
        println!("{document}");
    } else {
        print_intrinsics(&document);
    }
    if let Some(dir) = &args.calib {
        write_intrinsics(dir, &solution.lens)?;
    }
    Ok(ExitCode::SUCCESS)
}

/// CONTRACT's document, plus the standard deviations, the views left out and the coverage.
fn intrinsics_document(
    spec: &TargetSpec,
    detections: &[Detection],
    solution: &IntrinsicSolution,
) -> Value {
    let lens = &solution.lens;
    let mut used = solution.view_rms_px.iter();
    let mut shapes = Vec::new();
    let views: Vec<Value> = detections
        .iter()
        .map(|d| match &d.found {
            Err(reason) => json!({"image": d.name, "found": false, "reason": reason}),
            Ok(pixels) => {
                shapes.push(board_view_shape(spec, pixels, lens.width_px, lens.height_px));
                match used.next().copied().flatten() {
                    Some(rms) => json!({"image": d.name, "found": true, "rms_px": rms}),
                    None => json!({"image": d.name, "found": true, "used": false,
                        "reason": "left out: its reprojection error is far above the other views'"}),
                }
            }
        })
        .collect();
    let coverage = coverage_of(&shapes);
    let std_dev: serde_json::Map<String, Value> = INTRINSIC_NAMES
        .iter()
        .zip(solution.std_dev)
        .map(|(name, s)| ((*name).to_owned(), json!(s.is_finite().then_some(s))))
        .collect();
    json!({
        "image_width": lens.width_px, "image_height": lens.height_px,
        "images": detections.len(),
        "used": solution.view_rms_px.iter().flatten().count(),
        "rms_px": solution.rms_px,
        "fx": lens.fx, "fy": lens.fy, "cx": lens.cx, "cy": lens.cy,
        "dist": lens.dist,
        "std_dev": std_dev,
        "coverage": {"x": coverage.x, "y": coverage.y, "size": coverage.size, "skew": coverage.skew},
        "views": views,
    })
}

fn print_intrinsics(document: &Value) {
    let number = |key: &str| document[key].as_f64().unwrap_or(f64::NAN);
    let spread = |key: &str| document["std_dev"][key].as_f64().unwrap_or(f64::NAN);
    println!(
        "{} of {} photos used, RMS {:.3} px",
        document["used"],
        document["images"],
        number("rms_px")
    );
    for key in ["fx", "fy", "cx", "cy"] {
        println!("{key} = {:.3} +- {:.3} px", number(key), spread(key));
    }
    println!("dist [k1, k2, p1, p2, k3] = {}", document["dist"]);
    for view in document["views"].as_array().into_iter().flatten() {
        let status = match (view["rms_px"].as_f64(), view["reason"].as_str()) {
            (Some(rms), _) => format!("RMS {rms:.3} px"),
            (None, Some(reason)) => reason.to_owned(),
            (None, None) => String::new(),
        };
        println!("  {}: {status}", view["image"].as_str().unwrap_or_default());
    }
    let coverage = &document["coverage"];
    println!(
        "coverage: X {:.0} %, Y {:.0} %, size {:.0} %, skew {:.0} %",
        100.0 * coverage["x"].as_f64().unwrap_or(0.0),
        100.0 * coverage["y"].as_f64().unwrap_or(0.0),
        100.0 * coverage["size"].as_f64().unwrap_or(0.0),
        100.0 * coverage["skew"].as_f64().unwrap_or(0.0)
    );
}

/// Replaces the intrinsics (and image size) of DIR/camera.json, its extrinsics kept.
fn write_intrinsics(dir: &Path, lens: &Intrinsics) -> anyhow::Result<()> {
    let path = dir.join("camera.json");
    let old = CameraCalib::load(&path)?;
    let new = lens.with_pose(
        old.camera_from_world_rotation,
        old.camera_from_world_translation,
    );
    write_camera(&path, &new)
}

fn write_camera(path: &Path, calib: &CameraCalib) -> anyhow::Result<()> {
    let backup = replace_with_backup(path, camera_json(calib), SystemTime::now())?;
    match backup {
        Some(backup) => eprintln!(
            "wrote {} (the old file is {})",
            path.display(),
            backup.display()
        ),
        None => eprintln!("wrote {}", path.display()),
    }
    Ok(())
}

/// The marked-points file, with every value checked.
fn read_points(path: &Path) -> anyhow::Result<Vec<MarkedPoint>> {
    #[derive(serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    struct RawPoint {
        world_m: [f64; 3],
        pixel: [f64; 2],
        #[serde(default)]
        #[allow(dead_code, reason = "a landmark's name, kept in the file for people")]
        name: Option<String>,
    }
    #[derive(serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    struct RawPoints {
        points: Vec<RawPoint>,
    }
    let bytes = read_limited(path, crate::calib::MAX_FILE_BYTES)
        .with_context(|| format!("cannot read {}", path.display()))?;
    let raw: RawPoints =
        serde_json::from_slice(&bytes).with_context(|| format!("{}", path.display()))?;
    for (k, point) in raw.points.iter().enumerate() {
        if point
            .world_m
            .iter()
            .chain(&point.pixel)
            .any(|v| !v.is_finite())
        {
            bail!(
                "{}: field `points[{k}]` holds a value that is not a finite number",
                path.display()
            );
        }
    }
    Ok(raw
        .points
        .into_iter()
        .map(|p| MarkedPoint {
            world_m: p.world_m,
            pixel: p.pixel,
        })
        .collect())
}

fn extrinsics(args: &ExtrinsicsArgs) -> anyhow::Result<ExitCode> {
    let camera_path = args.calib.join("camera.json");
    let camera = CameraCalib::load(&camera_path)?;
    let points = read_points(&args.points)?;
    let lens = Intrinsics::of_camera(&camera);
    let solution =
        solve_extrinsics(&lens, &points).with_context(|| format!("{}", args.points.display()))?;
    let document = extrinsics_document(&points, &solution);
    if args.json {
        println!("{document}");
    } else {
        print_extrinsics(&document);
    }
    if args.write {
        write_camera(
            &camera_path,
            &lens.with_pose(solution.rotation, solution.translation),
        )?;
    }
    Ok(ExitCode::SUCCESS)
}

fn extrinsics_document(points: &[MarkedPoint], solution: &ExtrinsicSolution) -> Value {
    let r = &solution.rotation;
    let t = &solution.translation;
    let c = &solution.camera_position_m;
    let rows: Vec<Value> = points
        .iter()
        .zip(&solution.points)
        .map(|(p, report)| {
            json!({"world_m": p.world_m, "pixel": p.pixel, "reprojected": report.reprojected,
                   "error_px": report.error_px, "error_mm": report.error_mm,
                   "outlier": report.outlier})
        })
        .collect();
    json!({
        "world_to_camera": {
            "rotation": (0..3).map(|i| [r[(i, 0)], r[(i, 1)], r[(i, 2)]]).collect::<Vec<_>>(),
            "translation": [t.x, t.y, t.z],
        },
        "camera_position_m": [c.x, c.y, c.z],
        "rms_px": solution.rms_px,
        "inliers": solution.inliers,
        "points": rows,
    })
}

fn print_extrinsics(document: &Value) {
    let position: Vec<String> = document["camera_position_m"]
        .as_array()
        .into_iter()
        .flatten()
        .map(|c| format!("{:.3}", c.as_f64().unwrap_or(f64::NAN)))
        .collect();
    println!(
        "camera at ({}) m, RMS {:.3} px over {} points",
        position.join(", "),
        document["rms_px"].as_f64().unwrap_or(f64::NAN),
        document["inliers"]
    );
    for point in document["points"].as_array().into_iter().flatten() {
        println!(
            "  {} at {}: {:.2} px, {} mm{}",
            point["world_m"],
            point["pixel"],
            point["error_px"].as_f64().unwrap_or(f64::NAN),
            point["error_mm"]
                .as_f64()
                .map_or("-".to_owned(), |mm| format!("{mm:.1}")),
            if point["outlier"].as_bool().unwrap_or(false) {
                "  OUTLIER: left out"
            } else {
                ""
            }
        );
    }
}
