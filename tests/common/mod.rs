//! Shared set-up of the end-to-end tests: the nominal calibration, its renderer and vision.
// Test code: a broken set-up should panic with its message.
#![allow(clippy::unwrap_used, clippy::expect_used)]
#![allow(dead_code)]

pub mod cli_kit;
pub mod engine_kit;

use atrs::calib::Calibration;
use atrs::geometry::{Pose, wrap_angle};
use atrs::sim::render::Renderer;
use atrs::vision::{Outcome, Vision};

/// A found pose further than this from the truth is a wrong pose, the failure that must not happen.
pub const WRONG_POSE_M: f64 = 0.03;
pub const WRONG_POSE_RAD: f64 = 0.0524; // 3 degrees

pub fn nominal() -> (Calibration, Renderer, Vision) {
    let calib = Calibration::nominal().expect("nominal calibration");
    let renderer = Renderer::new(&calib);
    let vision = Vision::new(&calib);
    (calib, renderer, vision)
}

/// Position and heading errors of an outcome against the truth, when found.
pub fn pose_error(outcome: &Outcome, truth: Pose) -> Option<(f64, f64)> {
    outcome.as_ref().ok().map(|found| {
        (
            found.pose.distance_m(&truth),
            wrap_angle(found.pose.theta_rad - truth.theta_rad).abs(),
        )
    })
}

/// Panics if the outcome is a pose away from the truth; returns whether it was found.
pub fn assert_not_wrong(outcome: &Outcome, truth: Pose, what: &str) -> bool {
    match pose_error(outcome, truth) {
        Some((metres, radians)) => {
            assert!(
                metres <= WRONG_POSE_M && radians <= WRONG_POSE_RAD,
                "{what}: wrong pose, {metres:.3} m / {:.2} deg off ({outcome:?})",
                radians.to_degrees()
            );
            true
        }
        None => {
            let reason = outcome
                .as_ref()
                .err()
                .map(ToString::to_string)
                .unwrap_or_default();
            assert!(!reason.is_empty(), "{what}: not-found must carry a reason");
            false
        }
    }
}

/// The nominal calibration with its four painted ground squares moved to `centres_m` (x, y on
/// the ground) and made `side_m` a side: look-alikes placed where a test wants them.
pub fn with_painted_marks(centres_m: [[f64; 2]; 4], side_m: f64) -> Calibration {
    let mut calib = Calibration::nominal().expect("nominal calibration");
    let painted = calib
        .site
        .landmarks
        .iter_mut()
        .filter(|landmark| landmark.painted_side_m.is_some());
    for (landmark, [x_m, y_m]) in painted.zip(centres_m) {
        landmark.world_m = [x_m, y_m, 0.0];
        landmark.painted_side_m = Some(side_m);
    }
    calib
}

/// `calib` as seen by a vision not told of its painted marks (marks painted after the site was
/// surveyed): the same landmarks, none of them painted, so the localiser does not know to pass
/// them over.
pub fn unaware_of_marks(calib: &Calibration) -> Calibration {
    let mut unaware = calib.clone();
    for landmark in &mut unaware.site.landmarks {
        landmark.painted_side_m = None;
    }
    unaware
}

pub fn median(mut values: Vec<f64>) -> f64 {
    values.sort_by(f64::total_cmp);
    values[values.len() / 2]
}
