//! The motion-consistency watchdog end to end: a pose that is not the chair's is still, so
//! driving on it stops within about a second, with the chair hardly moved.
// Test code: a broken set-up should panic with its message.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use atrs::calib::Calibration;
use atrs::engine::reasons::StopReason;
use atrs::engine::{Engine, EngineConfig};
use atrs::geometry::Pose;
use common::engine_kit::{dock_for, site_outside};

/// Where the chair waits, out of the camera's view.
const OUT_OF_VIEW: Pose = Pose {
    x_m: -6.0,
    y_m: 3.0,
    theta_rad: 0.0,
};

/// The nominal site with its four painted squares moved to where the camera sees them on the
/// armrest plane exactly as the fiducials of a chair at the handoff, at the light ring's size
/// there: with no chair in view, the localiser cannot tell them from one (a single view cannot
/// tell a print on the ground from one at armrest height) and reports the handoff pose.
fn painted_decoy_site() -> Calibration {
    common::with_painted_marks(
        [[-2.6, 0.508], [-2.6, -0.508], [-3.3, 0.508], [-3.3, -0.508]],
        0.07,
    )
}

#[test]
fn driving_on_painted_decoys_with_the_chair_out_of_view_stops_within_a_second() {
    let calib = painted_decoy_site();
    let outside = site_outside(&calib, |site| site.chair = OUT_OF_VIEW);
    // Marks the site file does not list: the localiser passes over those it lists.
    let unaware = common::unaware_of_marks(&calib);
    let mut engine = Engine::new(&unaware, EngineConfig::headless(&unaware), outside);
    dock_for(&mut engine, 0);
    let (mut first_motion_s, mut stopped) = (None, None);
    for _ in 0..150 {
        let telemetry = engine.step().telemetry;
        if first_motion_s.is_none() && telemetry.command.speed_mps != 0.0 {
            first_motion_s = Some(telemetry.time_s);
        }
        if let Some(reason) = telemetry.safe_stop {
            stopped = Some((telemetry.time_s, reason, telemetry.true_pose.unwrap()));
            break;
        }
    }
    let first_motion_s = first_motion_s.expect("the decoys were taken for a chair and driven on");
    let (stopped_s, reason, chair) = stopped.expect("the chair was stopped");
    assert!(
        matches!(reason, StopReason::NoMotionSeen { .. }),
        "stopped for {reason:?}"
    );
    assert!(
        stopped_s - first_motion_s <= 1.0,
        "stopped {:.2} s after it began to drive",
        stopped_s - first_motion_s
    );
    let moved_m = chair.distance_m(&OUT_OF_VIEW);
    // Half a second of driving at the docking speed, and the stop (measured: 0.18 m).
    assert!(moved_m < 0.25, "the chair moved {moved_m:.3} m");
}
