//! V4L2 capture end to end through a v4l2loopback device: rendered frames of the simulated site
//! go in one side, `V4lCamera` captures them on the other, and the vision finds the chair where
//! it was rendered. Needs the `v4l` feature and a loopback device, so it is ignored by default:
//!
//! ```text
//! sudo apt install v4l2loopback-dkms
//! sudo modprobe v4l2loopback video_nr=42 exclusive_caps=0 card_label=atrs-loopback
//! cargo test --features v4l --test v4l_loopback -- --ignored
//! ```
//!
//! `ATRS_LOOPBACK_DEVICE` names another device than `/dev/video42`.
// Test code: a broken set-up should panic with its message.
#![allow(clippy::unwrap_used, clippy::expect_used)]
#![cfg(feature = "v4l")]

use atrs::calib::Calibration;
use atrs::engine::links::{Clock, FrameSource, RealClock};
use atrs::io::capture::PixelFormat;
use atrs::io::v4l_camera::{CameraControls, V4lCamera};
use atrs::sim::render::{Renderer, Scene};
use atrs::vision::{SearchPrior, Vision};
use std::io::Write;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;
use v4l::video::Output;

fn device() -> String {
    std::env::var("ATRS_LOOPBACK_DEVICE").unwrap_or_else(|_| "/dev/video42".into())
}

#[test]
#[ignore = "needs a v4l2loopback device: see the file's header"]
fn frames_written_to_a_loopback_device_are_captured_and_located() {
    let calib = Calibration::nominal().unwrap();
    let (width, height) = (calib.camera.image_width, calib.camera.image_height);
    let truth = calib.site.handoff_pose;
    let frame = Renderer::new(&calib)
        .render(&Scene::chair_at(truth, 30.0, 1))
        .unwrap();
    // The producer side: announce GREY frames of the calibrated size, then write them at 15 Hz.
    let path = device();
    let output = v4l::Device::with_path(&path).expect("the loopback device");
    let format = v4l::Format::new(width, height, v4l::FourCC::new(b"GREY"));
    Output::set_format(&output, &format).expect("the loopback takes GREY");
    let mut writer = std::fs::OpenOptions::new().write(true).open(&path).unwrap();
    let running = Arc::new(AtomicBool::new(true));
    let producing = running.clone();
    let producer = std::thread::spawn(move || {
        while producing.load(Ordering::Relaxed) {
            writer.write_all(frame.as_raw()).unwrap();
            std::thread::sleep(Duration::from_millis(66));
        }
    });
    let clock = RealClock::default();
    let mut camera = V4lCamera::open(
        &path,
        (width, height),
        15.0,
        CameraControls::default(),
        clock,
    )
    .expect("the loopback device opens for capture");
    assert_eq!(camera.mode().format, PixelFormat::Grey);
    let mut vision = Vision::new(&calib);
    let captured = (0..5).map(|_| camera.next_frame().unwrap()).last().unwrap();
    running.store(false, Ordering::Relaxed);
    producer.join().unwrap();
    let found = vision
        .locate(&captured.image, SearchPrior::Handoff)
        .expect("a frame of the calibrated size")
        .expect("the chair is found");
    assert!(found.pose.distance_m(&truth) < 0.01, "{:?}", found.pose);
    let age_s = clock.now_s() - captured.timestamp_s;
    assert!((0.0..1.0).contains(&age_s), "stamped {age_s} s ago");
}
