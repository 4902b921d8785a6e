//! End-to-end localisation on rendered frames: accuracy over the handoff box and daylight, the
//! docked pose, and frames where the right answer is "not found".
// Test code: a broken set-up should panic with its message.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use atrs::geometry::Pose;
use atrs::sim::render::Scene;
use atrs::sim::sequences::random_handoff_poses;
use atrs::vision::SearchPrior;
use common::{assert_not_wrong, median, nominal, pose_error};

#[test]
fn handoff_poses_in_daylight_are_found_accurately() {
    let (calib, renderer, mut vision) = nominal();
    let cases = random_handoff_poses(&calib.site, 120, 2026);
    let (mut position_errors, mut heading_errors) = (Vec::new(), Vec::new());
    for (index, (pose, lux)) in cases.iter().enumerate() {
        let frame = renderer
            .render(&Scene::chair_at(*pose, *lux, index as u64))
            .unwrap();
        let outcome = vision.locate(&frame, SearchPrior::Handoff).unwrap();
        assert_not_wrong(&outcome, *pose, &format!("{pose:?} at {lux:.0} kLux"));
        if let Some((metres, radians)) = pose_error(&outcome, *pose) {
            position_errors.push(metres);
            heading_errors.push(radians);
        }
    }
    let found_fraction = position_errors.len() as f64 / cases.len() as f64;
    assert!(found_fraction >= 0.99, "found {found_fraction:.3}");
    assert!(median(position_errors) <= 0.005);
    assert!(median(heading_errors).to_degrees() <= 0.5);
}

#[test]
fn the_docked_pose_is_found_from_a_docked_prior() {
    let (_, renderer, mut vision) = nominal();
    let docked = Pose::new(0.0, 0.0, 0.0);
    for lux in [5.0, 40.0, 95.0] {
        let frame = renderer.render(&Scene::chair_at(docked, lux, 4)).unwrap();
        let outcome = vision.locate(&frame, SearchPrior::Near(docked)).unwrap();
        let (metres, radians) = pose_error(&outcome, docked).expect("docked chair found");
        assert!(
            metres < 0.005 && radians.to_degrees() < 0.5,
            "{lux} kLux: {metres} m, {radians} rad"
        );
    }
}

#[test]
fn a_site_without_a_chair_is_not_found_with_a_reason() {
    let (_, renderer, mut vision) = nominal();
    for (seed, lux) in [(1, 5.0), (2, 30.0), (3, 95.0), (4, 1.0)] {
        let frame = renderer.render(&Scene::empty(lux, seed)).unwrap();
        let outcome = vision.locate(&frame, SearchPrior::Handoff).unwrap();
        let reason = outcome.expect_err("no chair, no pose").to_string();
        assert!(reason.contains("after 2 window expansions"), "{reason}");
    }
}

#[test]
fn dusk_frames_are_not_found_or_accurate_never_wrong() {
    let (calib, renderer, mut vision) = nominal();
    for (index, (pose, _)) in random_handoff_poses(&calib.site, 12, 77)
        .into_iter()
        .enumerate()
    {
        for lux in [0.3, 1.0, 1.9] {
            let frame = renderer
                .render(&Scene::chair_at(pose, lux, index as u64))
                .unwrap();
            let outcome = vision.locate(&frame, SearchPrior::Handoff).unwrap();
            assert_not_wrong(&outcome, pose, &format!("dusk {lux} kLux"));
        }
    }
}

#[test]
fn frames_of_the_wrong_size_are_an_error_not_a_panic() {
    let (_, _, mut vision) = nominal();
    let error = vision
        .locate(&image::GrayImage::new(640, 480), SearchPrior::Handoff)
        .unwrap_err();
    assert!(error.to_string().contains("640x480"));
}
