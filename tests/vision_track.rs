//! Tracking a rendered 15 Hz docking approach, through a sudden change of light.
// Test code: a broken set-up should panic with its message.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use atrs::geometry::Pose;
use atrs::sim::render::ShadowEdge;
use atrs::sim::sequences::docking_sequence;
use atrs::vision::{Mode, TrackConfig, Tracker};
use common::{nominal, pose_error};

#[test]
fn docking_sequence_with_a_sudden_20_to_90_klux_step_is_tracked_without_loss() {
    let (calib, renderer, vision) = nominal();
    // 1.8 m at 0.3 m/s is 90 frames; the step comes halfway.
    let mut scenes = docking_sequence(&calib.site, 90, 20.0, 5);
    for scene in &mut scenes[45..] {
        scene.lux_klux = 90.0;
    }
    let mut tracker = Tracker::new(vision, TrackConfig::default());
    let mut worst_error_m: f64 = 0.0;
    for (index, scene) in scenes.iter().enumerate() {
        let report = tracker.step(&renderer.render(scene).unwrap()).unwrap();
        let truth = scene.chair.unwrap();
        let (metres, radians) = pose_error(&report.outcome, truth)
            .unwrap_or_else(|| panic!("frame {index} lost: {:?}", report.outcome));
        assert!(
            radians.to_degrees() < 1.0,
            "frame {index}: heading off by {radians} rad"
        );
        worst_error_m = worst_error_m.max(metres);
        let expected_mode = if index == 0 {
            Mode::Locate
        } else {
            Mode::Track
        };
        assert_eq!(report.mode, expected_mode, "frame {index}");
    }
    assert!(
        worst_error_m < 0.01,
        "worst tracking error {worst_error_m} m"
    );
}

#[test]
fn after_the_chair_leaves_the_view_the_tracker_relocalises_when_it_returns() {
    let (calib, renderer, vision) = nominal();
    let mut scenes = docking_sequence(&calib.site, 12, 40.0, 9);
    for scene in &mut scenes[4..7] {
        scene.chair = None;
    }
    let mut tracker = Tracker::new(vision, TrackConfig::default());
    let mut confirmed = Vec::new();
    let modes: Vec<(Mode, bool)> = scenes
        .iter()
        .map(|scene| {
            let report = tracker.step(&renderer.render(scene).unwrap()).unwrap();
            confirmed.push(report.confirmed);
            (report.mode, report.outcome.is_ok())
        })
        .collect();
    // Confirmed on the third found frame, and again three frames after the loss.
    let expected: Vec<bool> = (0..12).map(|k| (2..4).contains(&k) || k >= 9).collect();
    assert_eq!(confirmed, expected);
    assert!(
        modes[4..7]
            .iter()
            .all(|(mode, found)| *mode == Mode::Locate && !found),
        "{modes:?}"
    );
    assert_eq!(
        modes[7],
        (Mode::Locate, true),
        "re-localised about the last pose"
    );
    assert_eq!(modes[8], (Mode::Track, true));
}

/// What a look-alike paired after a loss looks like to the tracker: the chair found far from
/// where it was predicted. Such a pose is confirmed afresh, never acted on at once.
#[test]
fn a_pose_found_farther_from_its_prediction_than_a_chair_moves_is_confirmed_afresh() {
    let (calib, renderer, vision) = nominal();
    let mut scenes = docking_sequence(&calib.site, 8, 20.0, 4);
    let jump_m = 3.0 * atrs::vision::track::MAX_JUMP_M;
    for scene in &mut scenes[4..] {
        let pose = scene.chair.unwrap();
        scene.chair = Some(Pose::new(pose.x_m, pose.y_m + jump_m, pose.theta_rad + 0.2));
    }
    let mut tracker = Tracker::new(vision, TrackConfig::default());
    let reports: Vec<_> = scenes
        .iter()
        .map(|scene| tracker.step(&renderer.render(scene).unwrap()).unwrap())
        .collect();
    assert!(reports.iter().all(|r| r.outcome.is_ok()), "{reports:?}");
    let confirmed: Vec<bool> = reports.iter().map(|r| r.confirmed).collect();
    // Confirmed on the third found frame, then again on the third after the jump.
    assert_eq!(
        confirmed,
        [false, false, true, true, false, false, true, true]
    );
}

#[test]
fn a_shadow_sweeping_across_the_moving_chair_never_gives_a_wrong_pose() {
    let (calib, renderer, vision) = nominal();
    let mut scenes = docking_sequence(&calib.site, 40, 60.0, 13);
    for (k, scene) in scenes.iter_mut().enumerate() {
        // A cloud edge crossing the site sideways at 0.4 m/s.
        let offset_m = -0.9 + 0.4 * k as f64 / 15.0;
        scene.shadow = Some(ShadowEdge {
            normal_rad: std::f64::consts::FRAC_PI_2,
            offset_m,
            shade_fraction: 0.15,
            penumbra_m: 0.05,
        });
    }
    let mut tracker = Tracker::new(vision, TrackConfig::default());
    let mut found = 0;
    for (index, scene) in scenes.iter().enumerate() {
        let report = tracker.step(&renderer.render(scene).unwrap()).unwrap();
        if let Some((metres, radians)) = pose_error(&report.outcome, scene.chair.unwrap()) {
            assert!(
                metres < 0.03 && radians < 0.0524,
                "frame {index}: wrong pose, {metres} m off"
            );
            found += 1;
        }
    }
    assert!(
        found >= 36,
        "found {found} of 40 frames under the sweeping shadow"
    );
}
