//! Agreement with OpenCV on committed photos (tests/fixtures/opencv_calib, made by the script
//! beside them): the circle centres cv2.findCirclesGrid found, and what
//! cv2.calibrateCameraExtended made of them.
// Test code: a broken set-up should panic with its message.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use atrs::calibrate::{TargetSpec, calibrate_intrinsics, detect_target};
use atrs::io::image_file::decode_gray;
use serde_json::Value;
use std::path::PathBuf;

fn fixture_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/opencv_calib")
}

fn opencv() -> Value {
    serde_json::from_slice(&std::fs::read(fixture_dir().join("opencv.json")).unwrap()).unwrap()
}

fn centres(value: &Value) -> Vec<[f64; 2]> {
    serde_json::from_value(value.clone()).unwrap()
}

/// Our detections of the fixture's photos, in the fixture's order.
fn our_detections(spec: &TargetSpec, fixture: &Value) -> Vec<Vec<[f64; 2]>> {
    fixture["views"]
        .as_array()
        .unwrap()
        .iter()
        .map(|view| {
            let bytes = std::fs::read(fixture_dir().join(view["image"].as_str().unwrap())).unwrap();
            detect_target(&decode_gray(&bytes).unwrap(), spec).unwrap()
        })
        .collect()
}

#[test]
fn every_circle_opencv_finds_is_found_within_a_tenth_of_a_pixel() {
    let fixture = opencv();
    let spec = TargetSpec::parse(fixture["target"].as_str().unwrap()).unwrap();
    let ours = our_detections(&spec, &fixture);
    let mut worst = 0.0_f64;
    for (view, detected) in fixture["views"].as_array().unwrap().iter().zip(&ours) {
        for c in centres(&view["centres"]) {
            let nearest = detected
                .iter()
                .map(|d| (d[0] - c[0]).hypot(d[1] - c[1]))
                .fold(f64::INFINITY, f64::min);
            worst = worst.max(nearest);
        }
    }
    assert!(worst < 0.1, "a centre {worst:.3} px from OpenCV's");
}

#[test]
fn the_calibration_agrees_with_opencv_within_a_tenth_of_a_percent() {
    let fixture = opencv();
    let spec = TargetSpec::parse(fixture["target"].as_str().unwrap()).unwrap();
    let ours = our_detections(&spec, &fixture);
    let width = fixture["image_width"].as_u64().unwrap() as u32;
    let height = fixture["image_height"].as_u64().unwrap() as u32;
    let solution = calibrate_intrinsics(&spec.object_points_m(), &ours, width, height).unwrap();
    let theirs = |key: &str| fixture[key].as_f64().unwrap();
    let lens = solution.lens;
    assert!((lens.fx / theirs("fx") - 1.0).abs() < 0.001);
    assert!((lens.fy / theirs("fy") - 1.0).abs() < 0.001);
    assert!((lens.cx - theirs("cx")).abs() < 1.0 && (lens.cy - theirs("cy")).abs() < 1.0);
    // The same error for the same data: our RMS within a few hundredths of a pixel of OpenCV's.
    assert!(
        (solution.rms_px - theirs("rms_px")).abs() < 0.02,
        "RMS {}",
        solution.rms_px
    );
}
