//! Writes rendered photos of a calibration board through a lens, as a technician would take
//! them (random poses in view, uneven light, 0.8 px defocus, gamma 0.6): the input of
//! `atrs calibrate intrinsics` without a camera, of its timing against OpenCV, and of the OpenCV
//! fixture in tests/fixtures/opencv_calib.
//!
//! `cargo run --release --example board_photos -- SPEC COUNT DIR [nominal|small] [png|jpg]`
// A tool: it stops with its message on a broken set-up.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::print_stdout)]

use atrs::calib::Calibration;
use atrs::calibrate::{Intrinsics, TargetSpec};
use atrs::sim::render::ResponseCurve;
use atrs::sim::render::board::{BoardShot, random_board_pose, render_board};
use std::path::PathBuf;

/// A 640 x 512 lens with OpenCV's sample-like distortion (the fixture's).
fn small_lens() -> Intrinsics {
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

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let usage = "usage: board_photos SPEC COUNT DIR [nominal|small] [png|jpg]";
    let spec = TargetSpec::parse(args.get(1).expect(usage)).unwrap();
    let count: u64 = args.get(2).expect(usage).parse().unwrap();
    let dir = PathBuf::from(args.get(3).expect(usage));
    let lens = match args.get(4).map(String::as_str) {
        Some("small") => small_lens(),
        _ => Intrinsics::of_camera(&Calibration::nominal().unwrap().camera),
    };
    let extension = args.get(5).map_or("png", String::as_str);
    std::fs::create_dir_all(&dir).unwrap();
    let camera = lens.camera_model();
    for seed in 0..count {
        let pose = random_board_pose(&camera, &spec, seed).expect("the board fits the view");
        let shot = BoardShot {
            light_gradient: 0.5,
            defocus_sigma_px: 0.8,
            response: ResponseCurve::Gamma(0.6),
            ..BoardShot::plain(pose, seed)
        };
        let path = dir.join(format!("board{seed:02}.{extension}"));
        render_board(&camera, &spec, &shot).save(&path).unwrap();
        println!("{}", path.display());
    }
    println!("truth: {lens:?}");
}
