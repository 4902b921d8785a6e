//! The `atrs` vision commands as scripts use them: CONTRACT.md's JSON lines, and one clear line
//! on stderr with a non-zero exit for bad input.
// Test code: a broken set-up should panic with its message.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use atrs::vision::compression;
use common::cli_kit::{atrs, json_lines, render};
use std::path::Path;

/// A frame of the nominal site at 40 kLux with the chair at `pose` (X,Y,THETA).
fn render_at(out: &Path, pose: &str) {
    render(
        Path::new("calib"),
        out,
        &[&format!("--pose={pose}"), "--lux", "40"],
    );
}

#[test]
fn locate_prints_the_contract_fields_for_each_image_in_order() {
    let scratch = tempfile::tempdir().unwrap();
    let dir = scratch.path();
    let (chair, empty) = (dir.join("b_chair.png"), dir.join("a_empty.png"));
    render_at(&chair, "-1.7,0.05,0.1");
    assert!(
        atrs(&["render", "--no-chair", "--out", empty.to_str().unwrap()])
            .status
            .success()
    );
    let output = atrs(&[
        "locate",
        "--calib",
        "calib",
        chair.to_str().unwrap(),
        empty.to_str().unwrap(),
    ]);
    assert!(output.status.success());
    let lines = json_lines(&output);
    assert_eq!(lines.len(), 2);
    let found = &lines[0];
    assert_eq!(found["frame"], "b_chair.png");
    assert_eq!(found["found"], true);
    assert!((found["pose"]["x_m"].as_f64().unwrap() + 1.7).abs() < 0.01);
    assert!((found["pose"]["theta_rad"].as_f64().unwrap() - 0.1).abs() < 0.01);
    for fiducial in found["fiducials"].as_array().unwrap() {
        for key in ["u_px", "v_px", "x_m", "y_m", "nid", "margin", "contrast_dn"] {
            assert!(fiducial[key].is_number(), "{key} in {fiducial}");
        }
    }
    assert!(found["ms"].is_number());
    assert_eq!(lines[1]["found"], false);
    assert!(lines[1]["reason"].as_str().unwrap().contains("candidate"));
    assert_eq!(lines[1]["code"], "no_candidate");
    assert!(
        found.get("code").is_none(),
        "a found frame has no reason code"
    );
    assert!(lines[1].get("pose").is_none());
}

#[test]
fn locate_near_a_prior_finds_the_docked_chair() {
    let scratch = tempfile::tempdir().unwrap();
    let dir = scratch.path();
    let docked = dir.join("docked.png");
    render_at(&docked, "0,0,0");
    let lines = json_lines(&atrs(&[
        "locate",
        "--near",
        "0,0",
        docked.to_str().unwrap(),
    ]));
    assert_eq!(lines[0]["found"], true);
    assert!(lines[0]["pose"]["x_m"].as_f64().unwrap().abs() < 0.01);
    // The default window is about the handoff site, 1.8 m away: not found there.
    assert_eq!(
        json_lines(&atrs(&["locate", docked.to_str().unwrap()]))[0]["found"],
        false
    );
}

#[test]
fn track_prints_a_mode_per_frame() {
    let scratch = tempfile::tempdir().unwrap();
    let dir = scratch.path();
    for (index, x) in [-1.8, -1.78, -1.76, -1.74].iter().enumerate() {
        render_at(&dir.join(format!("{index:06}.png")), &format!("{x},0,0"));
    }
    let output = atrs(&["track", "--calib", "calib", dir.to_str().unwrap()]);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let modes: Vec<String> = json_lines(&output)
        .iter()
        .map(|l| l["mode"].as_str().unwrap().to_owned())
        .collect();
    assert_eq!(modes, ["locate", "track", "track", "track"]);
}

#[test]
fn an_unreadable_image_is_named_and_the_others_still_processed() {
    let scratch = tempfile::tempdir().unwrap();
    let dir = scratch.path();
    let (good, bad) = (dir.join("good.png"), dir.join("bad.png"));
    render_at(&good, "-1.8,0,0");
    std::fs::write(&bad, b"not a png").unwrap();
    let output = atrs(&["locate", bad.to_str().unwrap(), good.to_str().unwrap()]);
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("bad.png") && !stderr.contains("panicked"),
        "{stderr}"
    );
    assert_eq!(json_lines(&output).len(), 1);
}

#[test]
fn a_wrong_size_image_and_a_missing_calibration_are_clear_errors() {
    let scratch = tempfile::tempdir().unwrap();
    let dir = scratch.path();
    let small = dir.join("small.png");
    image::GrayImage::new(320, 240).save(&small).unwrap();
    let stderr =
        String::from_utf8_lossy(&atrs(&["locate", small.to_str().unwrap()]).stderr).into_owned();
    assert!(
        stderr.contains("320x240") && stderr.contains("1024x768"),
        "{stderr}"
    );
    let output = atrs(&["locate", "--calib", "/nonexistent", small.to_str().unwrap()]);
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("/nonexistent/camera.json") && !stderr.contains("panicked"),
        "{stderr}"
    );
}

#[test]
fn bad_flags_are_reported_not_panicked() {
    let output = atrs(&["render", "--pose=1,2", "--out", "/tmp/x.png"]);
    assert!(!output.status.success());
    assert!(String::from_utf8_lossy(&output.stderr).contains("expected 3"));
}

#[test]
fn help_lists_the_commands() {
    let output = atrs(&["--help"]);
    assert!(output.status.success());
    let help = String::from_utf8_lossy(&output.stdout);
    for command in [
        "app",
        "locate",
        "track",
        "render",
        "bench",
        "montecarlo",
        "simulate",
    ] {
        assert!(help.contains(command), "{command} missing from the help");
    }
}

#[test]
fn a_cover_is_rendered_from_the_side_asked_and_a_side_without_a_cover_is_refused() {
    let scratch = tempfile::tempdir().unwrap();
    let dir = scratch.path();
    let frame = |name: &str, extra: &[&str]| {
        let out = dir.join(name);
        render(Path::new("calib"), &out, extra);
        image::open(&out).unwrap().to_luma8()
    };
    let plain = frame("plain.png", &[]);
    let cover = ["--occlude", "0.5", "--occlude-flat", "--occlude-from"];
    let left = frame("left.png", &[&cover[..], &["left"]].concat());
    let right = frame("right.png", &[&cover[..], &["right"]].concat());
    let strap = frame("strap.png", &["--occlude", "0.5"]);
    assert_ne!(plain, left);
    assert_ne!(left, right);
    assert_ne!(left, strap);
    let output = atrs(&[
        "render",
        "--occlude-from",
        "left",
        "--out",
        dir.join("refused.png").to_str().unwrap(),
    ]);
    assert!(!output.status.success());
    assert!(String::from_utf8_lossy(&output.stderr).contains("--occlude"));
}

#[test]
fn a_jpeg_file_holds_the_frame_as_the_camera_compressed_it_once() {
    let scratch = tempfile::tempdir().unwrap();
    let dir = scratch.path();
    let camera = ["--lux", "5", "--jpeg", "60", "--pose=-1.8,0,0"];
    let (png, jpeg) = (dir.join("frame.png"), dir.join("frame.jpg"));
    render(Path::new("calib"), &png, &camera);
    render(Path::new("calib"), &jpeg, &camera);
    let read = |path: &Path| image::open(path).unwrap().to_luma8();
    let (sent, saved) = (read(&png), read(&jpeg));
    // Saved at any other quality (the image library's own is 75) the frame would be compressed
    // twice: its lowest coefficients would leave q60's lattice, and the step read from the file
    // would not be the camera's.
    let step = compression::step_sigma_dn(&sent);
    assert!(step.is_some());
    assert_eq!(compression::step_sigma_dn(&saved), step);
    let worst_dn = sent
        .pixels()
        .zip(saved.pixels())
        .map(|(a, b)| a.0[0].abs_diff(b.0[0]))
        .max();
    assert!(worst_dn <= Some(2), "{worst_dn:?}");
    let output = atrs(&["render", "--out", dir.join("plain.jpg").to_str().unwrap()]);
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("plain.jpg") && stderr.contains("--jpeg"),
        "{stderr}"
    );
}

#[test]
fn a_still_from_a_sensor_with_stuck_pixels_is_rendered_with_them_and_located() {
    let scratch = tempfile::tempdir().unwrap();
    let dir = scratch.path();
    let still = dir.join("stuck.png");
    render(
        Path::new("calib"),
        &still,
        &[
            "--lux",
            "5",
            "--pose=-1.8,0.1,0.2",
            "--stuck-pixels",
            "0.01",
        ],
    );
    let frame = image::open(&still).unwrap().to_luma8();
    let stuck = frame.pixels().filter(|p| p.0[0] == u8::MAX).count();
    // 1 % of 1024 x 768 is 7,864; nothing else in a 5 kLux frame is white.
    assert_eq!(stuck, 7_864);
    let output = atrs(&["locate", still.to_str().unwrap()]);
    let found = &json_lines(&output)[0];
    assert_eq!(found["found"], true, "{found}");
    assert!((found["pose"]["y_m"].as_f64().unwrap() - 0.1).abs() < 0.01);
    let refused = atrs(&["render", "--stuck-pixels", "2", "--out", "x.png"]);
    assert!(!refused.status.success());
    assert!(String::from_utf8_lossy(&refused.stderr).contains("--stuck-pixels"));
}
