//! Bad input, as a tester who did not write `atrs` would give it: every row of the table of
//! issue 11 (inputs that crashed it, hung it, or exited 0 with a wrong result) now ends in a
//! clear error naming the value, at once, with no panic; and a study that docks nothing says so
//! with `null`, not NaN or -0.0.
// Test code: a broken set-up should panic with its message.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use serde_json::{Value, json};
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// A bad input must be refused well within this (a limit against hangs, not a timing test).
const PATIENCE: Duration = Duration::from_secs(60);

/// Runs `atrs` with `args`; kills it and fails the test if it does not end.
fn atrs(args: &[&str]) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_atrs"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run atrs");
    let deadline = Instant::now() + PATIENCE;
    while child.try_wait().unwrap().is_none() {
        if Instant::now() > deadline {
            let _ = child.kill();
            panic!("atrs {args:?} hung");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().unwrap()
}

/// Fails unless `atrs args` exits non-zero with one clear line naming each of `names`.
fn refused(args: &[&str], names: &[&str]) {
    let output = atrs(args);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success(), "{args:?} succeeded");
    assert!(!stderr.contains("panicked"), "{args:?} panicked: {stderr}");
    assert!(output.stdout.is_empty(), "{args:?} printed a result");
    for name in names {
        assert!(
            stderr.contains(name),
            "{args:?}: {name} not named in: {stderr}"
        );
    }
}

/// A calibration folder: the nominal files with `edit` applied.
fn calib_with(name: &str, edit: impl FnOnce(&mut Value, &mut Value)) -> tempfile::TempDir {
    let nominal = Path::new(env!("CARGO_MANIFEST_DIR")).join("calib");
    let read = |file: &str| -> Value {
        serde_json::from_str(&std::fs::read_to_string(nominal.join(file)).unwrap()).unwrap()
    };
    let (mut camera, mut site) = (read("camera.json"), read("site.json"));
    edit(&mut camera, &mut site);
    let scratch = tempfile::Builder::new().prefix(name).tempdir().unwrap();
    let dir = scratch.path();
    std::fs::write(dir.join("camera.json"), camera.to_string()).unwrap();
    std::fs::write(dir.join("site.json"), site.to_string()).unwrap();
    scratch
}

/// Fails unless `locate`, `render` and `simulate` all refuse the calibration, naming `field`.
fn every_command_refuses(dir: &Path, field: &str) {
    let dir = dir.to_str().unwrap();
    let frame = "tests/fixtures/does-not-matter.png";
    let scratch = tempfile::tempdir().unwrap();
    let out = scratch.path().join("refused.png");
    let out = out.to_str().unwrap();
    refused(&["locate", "--calib", dir, frame], &[field]);
    refused(&["render", "--calib", dir, "--out", out], &[field]);
    refused(&["simulate", "--calib", dir, "--trials", "1"], &[field]);
}

#[test]
fn fiducials_far_apart_are_refused_before_any_table_is_sized() {
    for (name, half_spacing_m) in [("100m", 50.0), ("1e6m", 5e5)] {
        let dir = calib_with(name, |_, site| {
            site["fiducials_chair_m"] = json!([[0.1, half_spacing_m], [0.1, -half_spacing_m]]);
        });
        every_command_refuses(dir.path(), "fiducials_chair_m");
    }
}

#[test]
fn a_huge_handoff_box_is_refused() {
    let dir = calib_with("tolerance", |_, site| {
        site["handoff_tolerance"] = json!([1e9, 1e9, 0.52]);
    });
    every_command_refuses(dir.path(), "handoff_tolerance");
}

#[test]
fn rings_metres_wide_are_refused_not_templated_for_minutes() {
    let dir = calib_with("rings", |_, site| {
        site["fiducial_rings"] = json!([
            {"radius_m": 10.0, "gray": 0.0}, {"radius_m": 5.0, "gray": 0.6}
        ]);
    });
    every_command_refuses(dir.path(), "fiducial_rings");
}

#[test]
fn absurd_image_sizes_are_refused() {
    for (name, side) in [("u32max", 4_294_967_295u64), ("20000", 20_000)] {
        let dir = calib_with(name, |camera, _| {
            camera["image_width"] = side.into();
            camera["image_height"] = side.into();
        });
        every_command_refuses(dir.path(), "image_width");
    }
}

#[test]
fn impossible_calibrations_are_refused_in_the_sites_terms() {
    let dir = calib_with("above", |_, site| site["fiducial_height_m"] = 2.0.into());
    every_command_refuses(dir.path(), "not above the fiducials");
    let dir = calib_with("fx", |camera, _| camera["fx"] = 1e308.into());
    every_command_refuses(dir.path(), "`fx`");
    let dir = calib_with("cx", |camera, _| camera["cx"] = 1e9.into());
    every_command_refuses(dir.path(), "`cx`");
}

#[test]
fn montecarlo_flags_that_would_size_work_beyond_reason_are_refused() {
    refused(
        &["montecarlo", "--kp", "0:1e9:1e-9"],
        &["--kp", "at most 1000"],
    );
    refused(
        &["montecarlo", "--threads", "10000"],
        &["--threads", "1 to 256"],
    );
    refused(
        &["montecarlo", "--trials", "18446744073709551615"],
        &["--trials"],
    );
    refused(
        &["montecarlo", "--trials", "10000000", "--kp", "0:2:0.01"],
        &["trials; at most"],
    );
}

#[test]
fn simulate_trials_beyond_reason_are_refused() {
    refused(
        &["simulate", "--trials", "1000000000"],
        &["--trials", "1 to 1000000"],
    );
    refused(&["simulate", "--lux", "nan"], &["--lux"]);
}

#[test]
fn render_flags_that_are_not_numbers_are_refused() {
    let scratch = tempfile::tempdir().unwrap();
    let out = scratch.path().join("nan.png");
    let out = out.to_str().unwrap();
    for flag in [
        "--lux",
        "--speed",
        "--shadow-x",
        "--vignetting",
        "--defocus-disc",
    ] {
        refused(&["render", "--out", out, flag, "nan"], &[flag]);
    }
    assert!(!Path::new(out).exists(), "no image was written");
}

#[test]
fn emulators_refuse_a_duration_that_is_not_a_number() {
    for command in ["emulate-chair", "emulate-lift"] {
        refused(
            &[command, "--port", "/dev/null", "--seconds", "nan"],
            &["--seconds"],
        );
    }
}

#[test]
fn locating_an_endless_device_is_refused_not_read_on() {
    let output = atrs(&["locate", "--calib", "calib", "/dev/zero"]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success());
    assert!(
        stderr.contains("/dev/zero") && stderr.contains("larger than"),
        "{stderr}"
    );
}

#[test]
fn a_study_that_docks_nothing_reports_null_not_nan() {
    let output = atrs(&["simulate", "--trials", "2", "--lux", "0", "--json"]);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let text = String::from_utf8_lossy(&output.stdout);
    assert!(!text.contains("NaN") && !text.contains("-0.0"), "{text}");
    let json: Value = serde_json::from_str(&text).unwrap();
    assert_eq!(json["successes"], 0);
    assert!(json["mean_docking_s"].is_null(), "{json}");
    assert!(json["timing"]["step_ms_median"].is_null(), "{json}");
    let table = String::from_utf8_lossy(&output.stderr);
    assert!(!table.contains("NaN"), "{table}");
}

#[test]
fn a_file_error_is_said_once() {
    let output = atrs(&["locate", "--calib", "/nonexistent/calib", "frame.png"]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success());
    assert_eq!(
        stderr.matches("No such file or directory").count(),
        1,
        "{stderr}"
    );
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
}
