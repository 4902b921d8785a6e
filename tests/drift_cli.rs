//! `atrs calibrate reference` and `atrs check` as scripts use them (CONTRACT.md): a reference
//! kept beside the calibration, one JSON line per checked frame, "not ok" for a bumped camera,
//! and clear errors without a reference or with an unreadable frame.
// Test code: a broken set-up should panic with its message.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::cli_kit::{atrs, calib_copy, json_lines, render, succeeded};

#[test]
fn a_reference_then_checks_say_ok_for_a_steady_camera_and_not_ok_for_a_bumped_one() {
    let scratch = calib_copy("story");
    let dir = scratch.path();
    let (reference, steady, bumped) = (dir.join("ref.png"), dir.join("a.png"), dir.join("b.png"));
    render(dir, &reference, &["--lux", "30"]);
    render(
        dir,
        &steady,
        &["--lux", "8", "--pose=-1.5,0.2,0.3", "--seed", "5"],
    );
    render(
        dir,
        &bumped,
        &["--lux", "60", "--bump=0.6,0", "--seed", "6"],
    );
    let kept = succeeded(&atrs(&[
        "calibrate",
        "reference",
        "--calib",
        dir.to_str().unwrap(),
        reference.to_str().unwrap(),
    ]))
    .clone();
    assert!(String::from_utf8_lossy(&kept.stdout).contains("reference.json"));
    assert!(dir.join("reference.json").exists() && dir.join("reference.png").exists());
    let output = atrs(&[
        "check",
        "--calib",
        dir.to_str().unwrap(),
        steady.to_str().unwrap(),
        bumped.to_str().unwrap(),
    ]);
    let lines = json_lines(succeeded(&output));
    assert_eq!(lines.len(), 2);
    assert_eq!(lines[0]["frame"], "a.png");
    assert_eq!(lines[0]["ok"], true);
    assert!(lines[0]["drift_px"].as_f64().unwrap() < 1.0, "{}", lines[0]);
    assert!(lines[0].get("reason").is_none());
    assert_eq!(lines[1]["frame"], "b.png");
    assert_eq!(lines[1]["ok"], false);
    assert_eq!(lines[1]["code"], "calibration_drift");
    // 0.6 deg of pitch at f = 560 px: about 5.9 px at the image centre.
    let drift_px = lines[1]["drift_px"].as_f64().unwrap();
    assert!((4.5..7.0).contains(&drift_px), "{}", lines[1]);
    let reason = lines[1]["reason"].as_str().unwrap();
    assert!(
        reason.contains("has moved about") && reason.contains("recalibrate"),
        "{reason}"
    );
    assert!(lines[1]["ms"].as_f64().unwrap() > 0.0);
}

#[test]
fn check_without_a_reference_says_how_to_make_one() {
    let scratch = calib_copy("no-reference");
    let dir = scratch.path();
    let frame = dir.join("a.png");
    render(dir, &frame, &[]);
    let output = atrs(&[
        "check",
        "--calib",
        dir.to_str().unwrap(),
        frame.to_str().unwrap(),
    ]);
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("atrs calibrate reference"), "{stderr}");
    assert!(output.stdout.is_empty());
}

#[test]
fn an_unreadable_frame_is_named_and_the_others_are_still_checked() {
    let scratch = calib_copy("unreadable");
    let dir = scratch.path();
    let frame = dir.join("a.png");
    render(dir, &frame, &[]);
    succeeded(&atrs(&[
        "calibrate",
        "reference",
        "--calib",
        dir.to_str().unwrap(),
        frame.to_str().unwrap(),
    ]));
    let missing = dir.join("missing.png");
    let output = atrs(&[
        "check",
        "--calib",
        dir.to_str().unwrap(),
        missing.to_str().unwrap(),
        frame.to_str().unwrap(),
    ]);
    assert!(!output.status.success());
    assert!(String::from_utf8_lossy(&output.stderr).contains("missing.png"));
    let lines = json_lines(&output);
    assert_eq!(lines.len(), 1);
    assert_eq!(lines[0]["ok"], true);
}

#[test]
fn a_reference_of_an_empty_view_is_refused_with_what_to_do() {
    let scratch = calib_copy("dark-reference");
    let dir = scratch.path();
    let frame = dir.join("dark.png");
    render(dir, &frame, &["--lux", "0"]);
    let output = atrs(&[
        "calibrate",
        "reference",
        "--calib",
        dir.to_str().unwrap(),
        frame.to_str().unwrap(),
    ]);
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("dark.png") && stderr.contains("patches"),
        "{stderr}"
    );
    assert!(!dir.join("reference.json").exists());
}
