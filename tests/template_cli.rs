//! `atrs template build` and `atrs template evaluate` as scripts use them: the composite kept in
//! the calibration folder, one JSON line per evaluated frame with both templates' measures, the
//! figure written, and clear errors.
// Test code: a broken set-up should panic with its message.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::cli_kit::{atrs, calib_copy, json_lines, render};

#[test]
fn a_composite_is_built_into_the_calibration_and_evaluated_against_the_design() {
    let scratch = calib_copy("build");
    let dir = scratch.path();
    let mut training = Vec::new();
    for (k, lux) in ["8", "30", "90"].iter().enumerate() {
        let path = dir.join(format!("train_{lux}klux.png"));
        let pose = format!("--pose=-1.8,{:.2},0.1", 0.1 * k as f64);
        render(dir, &path, &["--lux", lux, &pose, "--seed", &k.to_string()]);
        training.push(path);
    }
    let held = dir.join("held_20klux.png");
    render(
        dir,
        &held,
        &["--lux", "20", "--pose=-1.6,-0.2,-0.2", "--seed", "77"],
    );
    let mut args = vec!["template", "build", "--calib", dir.to_str().unwrap()];
    args.extend(training.iter().map(|p| p.to_str().unwrap()));
    let built = atrs(&args);
    assert!(
        built.status.success(),
        "{}",
        String::from_utf8_lossy(&built.stderr)
    );
    assert!(String::from_utf8_lossy(&built.stdout).contains("template.json"));
    assert!(dir.join("template.json").exists());
    let plots = dir.join("plots");
    let output = atrs(&[
        "template",
        "evaluate",
        "--calib",
        dir.to_str().unwrap(),
        "--plot",
        plots.to_str().unwrap(),
        held.to_str().unwrap(),
    ]);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let lines = json_lines(&output);
    assert_eq!(lines.len(), 1);
    let line = &lines[0];
    assert_eq!(line["frame"], "held_20klux.png");
    assert_eq!(line["found"], true);
    assert_eq!(line["lux_klux"], 20.0);
    for template in ["design", "composite"] {
        let measure = &line[template];
        let (true_nid, false_nid) = (
            measure["true_nid"].as_f64().unwrap(),
            measure["false_nid"].as_f64().unwrap(),
        );
        assert!(
            0.0 <= true_nid && true_nid < false_nid,
            "{template}: {measure}"
        );
        assert!((measure["margin_nid"].as_f64().unwrap() - (false_nid - true_nid)).abs() < 1e-6);
    }
    assert!(line["template_id"].as_str().is_some_and(|id| id.len() == 8));
    assert!(plots.join("template_margin.png").exists());
}

#[test]
fn a_template_needs_frames_with_a_chair() {
    let scratch = calib_copy("empty");
    let dir = scratch.path();
    let empty = dir.join("empty.png");
    let output = atrs(&[
        "render",
        "--calib",
        dir.to_str().unwrap(),
        "--no-chair",
        "--out",
        empty.to_str().unwrap(),
    ]);
    assert!(output.status.success());
    let output = atrs(&[
        "template",
        "build",
        "--calib",
        dir.to_str().unwrap(),
        empty.to_str().unwrap(),
    ]);
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("no chair found") && stderr.contains("no composite"),
        "{stderr}"
    );
    assert!(!dir.join("template.json").exists());
}
