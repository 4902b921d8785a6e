//! Intrinsic calibration on rendered photos of boards through known lenses (the nominal lens,
//! k1 = -0.3, among them), with uneven light, defocus and a gamma response: the solved
//! intrinsics against the truth, detection against the projected truth, refusal of partial
//! boards, views with wrong points left out, and `atrs calibrate intrinsics` as scripts call it.
// Test code: a broken set-up should panic with its message.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use atrs::calib::{Calibration, CameraCalib};
use atrs::calibrate::{Intrinsics, TargetMiss, TargetSpec, calibrate_intrinsics, detect_target};
use atrs::sim::render::ResponseCurve;
use atrs::sim::render::board::{BoardShot, project_features, random_board_pose, render_board};
use image::GrayImage;
use std::process::Command;

fn nominal_lens() -> Intrinsics {
    Intrinsics::of_camera(&Calibration::nominal().unwrap().camera)
}

/// A lens unlike the nominal one: another sensor, unequal focal lengths, milder distortion.
fn other_lens() -> Intrinsics {
    Intrinsics {
        width_px: 640,
        height_px: 512,
        fx: 527.5,
        fy: 531.0,
        cx: 315.2,
        cy: 258.1,
        dist: [-0.07, 0.2, 0.002, 0.001, -0.19],
    }
}

/// An imperfect photo: light falling off by half across the image, 0.8 px of defocus, gamma 0.6.
fn imperfect(shot: BoardShot) -> BoardShot {
    BoardShot {
        light_gradient: 0.5,
        defocus_sigma_px: 0.8,
        response: ResponseCurve::Gamma(0.6),
        ..shot
    }
}

/// Photos of the board at random poses in view, with the truth: each feature's projection.
fn photos(lens: &Intrinsics, spec: &TargetSpec, count: u64) -> Vec<(GrayImage, Vec<[f64; 2]>)> {
    let camera = lens.camera_model();
    (0..count)
        .map(|seed| {
            let pose = random_board_pose(&camera, spec, seed).unwrap();
            let truth = project_features(&camera, spec, &pose)
                .into_iter()
                .map(Option::unwrap)
                .collect();
            let photo = render_board(&camera, spec, &imperfect(BoardShot::plain(pose, seed)));
            (photo, truth)
        })
        .collect()
}

fn detected_views(spec: &TargetSpec, shots: &[(GrayImage, Vec<[f64; 2]>)]) -> Vec<Vec<[f64; 2]>> {
    shots
        .iter()
        .map(|(photo, _)| detect_target(photo, spec).unwrap())
        .collect()
}

fn assert_recovers(lens: &Intrinsics, spec_text: &str, views: u64) {
    let spec = TargetSpec::parse(spec_text).unwrap();
    let shots = photos(lens, &spec, views);
    let detected = detected_views(&spec, &shots);
    let solution = calibrate_intrinsics(
        &spec.object_points_m(),
        &detected,
        lens.width_px,
        lens.height_px,
    )
    .unwrap();
    let got = solution.lens;
    let context = format!("{spec_text}: {got:?}, RMS {:.3} px", solution.rms_px);
    assert!((got.fx / lens.fx - 1.0).abs() < 0.002, "fx {context}");
    assert!((got.fy / lens.fy - 1.0).abs() < 0.002, "fy {context}");
    assert!((got.cx - lens.cx).abs() < 1.0, "cx {context}");
    assert!((got.cy - lens.cy).abs() < 1.0, "cy {context}");
    // Sensor noise and 8-bit quantisation put the features off by a few hundredths of a pixel:
    // a much smaller RMS would mean the solver fitted the noise, a larger one a wrong model.
    assert!((0.005..0.2).contains(&solution.rms_px), "RMS {context}");
    assert!(solution.rejected.is_empty(), "{context}");
    // The uncertainty is honest: the error in fx is within four of its standard deviations.
    assert!(
        (got.fx - lens.fx).abs() < 4.0 * solution.std_dev[0] + 0.05,
        "{context} std {:?}",
        solution.std_dev
    );
}

#[test]
fn an_asymmetric_circle_grid_gives_the_nominal_lens_back() {
    assert_recovers(&nominal_lens(), "acircles:4x11:0.02", 12);
}

#[test]
fn a_symmetric_circle_grid_gives_the_nominal_lens_back() {
    assert_recovers(&nominal_lens(), "circles:7x6:0.03", 12);
}

#[test]
fn a_chessboard_gives_the_nominal_lens_back() {
    assert_recovers(&nominal_lens(), "chessboard:9x6:0.025", 15);
}

#[test]
fn another_lens_is_recovered_as_well() {
    assert_recovers(&other_lens(), "acircles:4x11:0.02", 12);
}

#[test]
fn detected_circles_lie_within_a_third_of_a_pixel_of_their_projected_centres() {
    let spec = TargetSpec::parse("acircles:4x11:0.02").unwrap();
    let shots = photos(&nominal_lens(), &spec, 6);
    for (view, (detected, (_, truth))) in
        detected_views(&spec, &shots).iter().zip(&shots).enumerate()
    {
        for (k, (d, t)) in detected.iter().zip(truth).enumerate() {
            let error = (d[0] - t[0]).hypot(d[1] - t[1]);
            assert!(error < 0.35, "view {view}, circle {k}: {error:.3} px off");
        }
    }
}

/// Paints the image white right of `u_px`: the board's part there is gone.
fn cover_right_of(photo: &GrayImage, u_px: f64) -> GrayImage {
    let mut covered = photo.clone();
    for (u, _, pixel) in covered.enumerate_pixels_mut() {
        if f64::from(u) > u_px {
            pixel.0 = [200];
        }
    }
    covered
}

#[test]
fn a_partly_hidden_board_is_refused_with_a_reason_never_misordered() {
    for spec_text in [
        "acircles:4x11:0.02",
        "circles:7x6:0.03",
        "chessboard:9x6:0.025",
    ] {
        let spec = TargetSpec::parse(spec_text).unwrap();
        for (photo, truth) in photos(&nominal_lens(), &spec, 4) {
            let (min_u, max_u) = truth
                .iter()
                .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p[0]), b.max(p[0])));
            let covered = cover_right_of(&photo, 0.5 * (min_u + max_u));
            let outcome = detect_target(&covered, &spec);
            assert!(
                matches!(
                    outcome,
                    Err(TargetMiss::Partial { .. }
                        | TargetMiss::TooFewFeatures { .. }
                        | TargetMiss::NoLattice { .. })
                ),
                "{spec_text}: {outcome:?}"
            );
        }
    }
}

#[test]
fn a_view_with_wrongly_detected_points_is_left_out_and_named() {
    let lens = nominal_lens();
    let spec = TargetSpec::parse("acircles:4x11:0.02").unwrap();
    let shots = photos(&lens, &spec, 8);
    let mut views = detected_views(&spec, &shots);
    // A view whose features sit 3 px off, each its own way (a blurred, shaken photo).
    for (k, p) in views[5].iter_mut().enumerate() {
        p[0] += 3.0 * (k as f64 * 1.7).sin();
        p[1] += 3.0 * (k as f64 * 2.3).cos();
    }
    let solution = calibrate_intrinsics(
        &spec.object_points_m(),
        &views,
        lens.width_px,
        lens.height_px,
    )
    .unwrap();
    assert_eq!(solution.rejected.len(), 1);
    assert_eq!(solution.rejected[0].0, 5);
    assert_eq!(solution.view_rms_px[5], None);
    assert!((solution.lens.fx / lens.fx - 1.0).abs() < 0.002);
}

#[test]
fn atrs_calibrate_intrinsics_prints_the_contract_json_and_writes_camera_json_with_a_backup() {
    let scratch = tempfile::tempdir().unwrap();
    let dir = scratch.path();
    let lens = nominal_lens();
    let spec = TargetSpec::parse("acircles:4x11:0.02").unwrap();
    let mut paths = Vec::new();
    for (k, (photo, _)) in photos(&lens, &spec, 10).iter().enumerate() {
        let path = dir.join(format!("board{k:02}.png"));
        photo.save(&path).unwrap();
        paths.push(path.to_str().unwrap().to_owned());
    }
    // One photo without the board.
    let empty = dir.join("empty.png");
    GrayImage::from_pixel(lens.width_px, lens.height_px, image::Luma([128]))
        .save(&empty)
        .unwrap();
    paths.push(empty.to_str().unwrap().to_owned());
    let calib_dir = dir.join("calib");
    std::fs::create_dir_all(&calib_dir).unwrap();
    let manifest = env!("CARGO_MANIFEST_DIR");
    std::fs::copy(
        format!("{manifest}/calib/camera.json"),
        calib_dir.join("camera.json"),
    )
    .unwrap();
    let mut args = vec![
        "calibrate",
        "intrinsics",
        "--target",
        "acircles:4x11:0.02",
        "--json",
        "--write",
        "--calib",
    ];
    args.push(calib_dir.to_str().unwrap());
    args.extend(paths.iter().map(String::as_str));
    let output = Command::new(env!("CARGO_BIN_EXE_atrs"))
        .args(&args)
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let document: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    assert_eq!(document["images"], 11);
    assert_eq!(document["used"], 10);
    assert_eq!(document["image_width"], 1024);
    assert!((document["fx"].as_f64().unwrap() / lens.fx - 1.0).abs() < 0.002);
    assert_eq!(document["dist"].as_array().unwrap().len(), 5);
    assert!(document["rms_px"].as_f64().unwrap() < 0.2);
    let views = document["views"].as_array().unwrap();
    assert_eq!(views[10]["found"], false);
    assert!(
        views[10]["reason"]
            .as_str()
            .unwrap()
            .contains("candidate circles")
    );
    assert!(views[0]["rms_px"].as_f64().unwrap() < 0.2);
    // camera.json now holds the new intrinsics, its extrinsics kept; the old file is backed up.
    let written = CameraCalib::load(&calib_dir.join("camera.json")).unwrap();
    let nominal = Calibration::nominal().unwrap().camera;
    assert_eq!(
        written.camera_from_world_rotation,
        nominal.camera_from_world_rotation
    );
    assert!((written.fx - document["fx"].as_f64().unwrap()).abs() < 1e-9);
    let backups = std::fs::read_dir(&calib_dir)
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .unwrap()
                .file_name()
                .to_string_lossy()
                .ends_with(".bak")
        })
        .count();
    assert_eq!(backups, 1);
}

#[test]
fn bad_input_to_atrs_calibrate_is_refused_with_the_file_or_flag_named() {
    let run = |args: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_atrs"))
            .args(args)
            .output()
            .unwrap()
    };
    let missing = run(&[
        "calibrate",
        "intrinsics",
        "--target",
        "acircles:4x11:0.02",
        "/nonexistent/board.png",
    ]);
    assert!(!missing.status.success());
    assert!(String::from_utf8_lossy(&missing.stderr).contains("/nonexistent/board.png"));
    let bad_target = run(&[
        "calibrate",
        "intrinsics",
        "--target",
        "hexagons:4x4:0.02",
        "x.png",
    ]);
    assert!(!bad_target.status.success());
    assert!(String::from_utf8_lossy(&bad_target.stderr).contains("unknown target kind"));
    let write_without_dir = run(&[
        "calibrate",
        "intrinsics",
        "--target",
        "circles:4x4:0.02",
        "--write",
        "x.png",
    ]);
    assert!(!write_without_dir.status.success());
    assert!(String::from_utf8_lossy(&write_without_dir.stderr).contains("--calib"));
    // Photos that never show the board: too few views, said with the count.
    let scratch = tempfile::tempdir().unwrap();
    let dir = scratch.path();
    let blank = dir.join("blank.png");
    GrayImage::from_pixel(64, 48, image::Luma([90]))
        .save(&blank)
        .unwrap();
    let blank = blank.to_str().unwrap();
    let none = run(&[
        "calibrate",
        "intrinsics",
        "--target",
        "circles:4x4:0.02",
        blank,
        blank,
        blank,
    ]);
    let stderr = String::from_utf8_lossy(&none.stderr);
    assert!(!none.status.success());
    assert!(
        stderr.contains("0 of 3 photos show the whole board"),
        "{stderr}"
    );
}
