//! Tests of the hybrid supervisor: recovery, arrival, aborts, undocking.
use super::*;
use crate::calib::Calibration;
use crate::control::SpeedProfile;

const DT_S: f64 = 1.0 / 15.0;

fn supervisor() -> Supervisor {
    supervisor_with_kp(1.0)
}

/// A supervisor that steers by each estimate alone (no fusion): for tests that teleport the
/// estimate to probe a check.
fn unfused_supervisor() -> Supervisor {
    let site = Calibration::nominal().unwrap().site;
    let mut config = SupervisorConfig::for_site(
        &site,
        PathFollower::new(1.0, 2.0, SpeedProfile::constant(0.3)),
    );
    config.estimate_gain = 1.0;
    Supervisor::new(config)
}

/// A supervisor around the critically damped follower of gain `kp` at 0.3 m/s.
fn supervisor_with_kp(kp: f64) -> Supervisor {
    let site = Calibration::nominal().unwrap().site;
    Supervisor::new(SupervisorConfig::for_site(
        &site,
        PathFollower::new(kp, 2.0 * kp.sqrt(), SpeedProfile::constant(0.3)),
    ))
}

/// Runs the closed loop on perfect estimates; returns the final pose, the states visited and
/// the last command sent while moving.
fn run(
    supervisor: &mut Supervisor,
    start: Pose,
    max_steps: usize,
) -> (Pose, Vec<DockingState>, Command) {
    let mut pose = start;
    let mut states = vec![supervisor.state()];
    let mut last_moving = Command::STOP;
    for _ in 0..max_steps {
        let command = supervisor.step(Some(pose), DT_S);
        if command != Command::STOP {
            last_moving = command;
        }
        if states.last() != Some(&supervisor.state()) {
            states.push(supervisor.state());
        }
        if matches!(
            supervisor.state(),
            DockingState::Docked | DockingState::Undocked | DockingState::Aborted(_)
        ) {
            break;
        }
        pose = integrate_arc(pose, command, DT_S);
    }
    (pose, states, last_moving)
}

/// The states a docking went through turned the chair on the spot.
fn turned_on_the_spot(states: &[DockingState]) -> bool {
    states
        .iter()
        .any(|s| matches!(s, DockingState::Recovery(phase) if phase.turns_on_the_spot()))
}

fn docked_within_tolerance(pose: &Pose) -> bool {
    pose.y_m.abs() <= 0.04 && pose.theta_rad.abs() <= 0.2618
}

/// Docks `s` from `start` on perfect estimates; asserts it docked within tolerance and returns
/// the states it went through.
fn docks_from(mut s: Supervisor, start: Pose) -> Vec<DockingState> {
    s.start_docking();
    let (pose, states, _) = run(&mut s, start, 3000);
    assert_eq!(s.state(), DockingState::Docked, "{start:?}: {states:?}");
    assert!(docked_within_tolerance(&pose), "{start:?}: {pose:?}");
    states
}

/// The docking went through `phase` and never turned on the spot.
fn assert_recovered_by(states: &[DockingState], phase: RecoveryPhase) {
    assert!(
        states.contains(&DockingState::Recovery(phase)),
        "{states:?}"
    );
    assert!(!turned_on_the_spot(states), "{states:?}");
}

#[test]
fn a_start_two_decimetres_off_the_axis_docks_on_a_curve_without_turning_on_the_spot() {
    for y_m in [0.2, -0.2] {
        // The paper's gain, with which the follower alone would miss from there.
        let states = docks_from(supervisor_with_kp(0.5), Pose::new(-1.8, y_m, 0.0));
        assert_recovered_by(&states, RecoveryPhase::CurveOntoAxis);
    }
}

#[test]
fn a_start_at_sixty_degrees_still_docks() {
    for theta_deg in [60.0, -60.0] {
        docks_from(
            supervisor(),
            Pose::new(-1.8, 0.1, f64::to_radians(theta_deg)),
        );
    }
}

#[test]
fn a_start_with_no_room_to_curve_forwards_backs_onto_the_line() {
    let states = docks_from(supervisor(), Pose::new(-0.9, 0.3, 0.0));
    assert_recovered_by(&states, RecoveryPhase::BackOntoAxis);
}

#[test]
fn a_recovery_that_reaches_the_platform_edge_outside_the_corridor_aborts_and_stops() {
    let mut s = unfused_supervisor();
    s.start_docking();
    s.step(Some(Pose::new(-1.8, 0.3, 0.0)), DT_S);
    assert!(matches!(s.state(), DockingState::Recovery(_)));
    let off_line_at_the_edge = Pose::new(-0.5, 0.1, 0.0);
    for _ in 0..3 {
        s.step(Some(off_line_at_the_edge), DT_S);
    }
    assert!(
        matches!(
            s.state(),
            DockingState::Aborted(AbortReason::LeftCorridor { .. })
        ),
        "{:?}",
        s.state()
    );
    assert_eq!(s.step(Some(off_line_at_the_edge), DT_S), Command::STOP);
}

#[test]
fn recovery_docks_a_gross_error_start() {
    let mut s = supervisor();
    s.start_docking();
    let (pose, states, _) = run(&mut s, Pose::new(-1.8, 0.9, 80f64.to_radians()), 3000);
    assert_eq!(s.state(), DockingState::Docked, "{states:?}");
    assert!(matches!(states[1], DockingState::Recovery(_)), "{states:?}");
    assert!(docked_within_tolerance(&pose), "{pose:?}");
}

#[test]
fn a_start_inside_the_box_that_would_miss_is_recovered_first() {
    let mut s = supervisor();
    s.start_docking();
    // Inside the handoff box, but heading away: PD alone cannot make the corridor.
    let start = Pose::new(-1.4, 0.45, 0.45);
    assert!(s.predicts_miss(&start));
    let (_, states, _) = run(&mut s, start, 3000);
    assert!(matches!(states[1], DockingState::Recovery(_)), "{states:?}");
    assert_eq!(s.state(), DockingState::Docked);
}

#[test]
fn the_chair_arrives_at_the_dock_with_clearly_positive_speed() {
    let mut s = supervisor();
    s.start_docking();
    let (_, _, last) = run(&mut s, Pose::new(-1.8, 0.1, 0.0), 2000);
    assert_eq!(s.state(), DockingState::Docked);
    assert!(last.speed_mps >= 0.25, "arrival speed {}", last.speed_mps);
}

#[test]
fn leaving_the_corridor_at_the_platform_edge_aborts_and_stops() {
    let mut s = unfused_supervisor();
    s.start_docking();
    s.step(Some(Pose::new(-1.8, 0.0, 0.0)), DT_S);
    assert_eq!(s.state(), DockingState::PathFollowing);
    // One noisy fix outside the corridor is tolerated...
    assert_ne!(
        s.step(Some(Pose::new(-0.5, 0.08, 0.0)), DT_S),
        Command::STOP
    );
    assert_ne!(
        s.step(Some(Pose::new(-0.49, 0.0, 0.0)), DT_S),
        Command::STOP
    );
    // ...three in a row are not.
    for _ in 0..3 {
        s.step(Some(Pose::new(-0.48, 0.08, 0.0)), DT_S);
    }
    assert!(
        matches!(
            s.state(),
            DockingState::Aborted(AbortReason::LeftCorridor { .. })
        ),
        "{:?}",
        s.state()
    );
    assert_eq!(
        s.step(Some(Pose::new(-0.47, 0.0, 0.0)), DT_S),
        Command::STOP,
        "aborted stays stopped"
    );
}

#[test]
fn no_progress_towards_the_dock_aborts() {
    let mut s = supervisor();
    s.start_docking();
    let stuck = Pose::new(-0.9, 0.0, 0.0);
    for _ in 0..(15 * 11) {
        s.step(Some(stuck), DT_S);
    }
    assert_eq!(s.state(), DockingState::Aborted(AbortReason::NoProgress));
}

#[test]
fn a_missing_estimate_stops_the_chair_for_that_step() {
    let mut s = supervisor();
    s.start_docking();
    assert_ne!(s.step(Some(Pose::new(-1.8, 0.0, 0.0)), DT_S), Command::STOP);
    assert_eq!(s.step(None, DT_S), Command::STOP);
    assert_eq!(s.state(), DockingState::PathFollowing);
}

#[test]
fn undocking_reverses_out_to_the_handoff_pose() {
    let mut s = supervisor();
    s.start_undocking();
    let (pose, _, last) = run(&mut s, Pose::new(0.0, 0.01, 0.02), 1000);
    assert_eq!(s.state(), DockingState::Undocked);
    assert!(last.speed_mps < 0.0);
    assert!(
        (pose.x_m + 1.8).abs() < 0.03 && pose.y_m.abs() < 0.01,
        "{pose:?}"
    );
}

#[test]
fn the_lock_sensor_confirms_docking_when_vision_reads_short_of_the_dock() {
    let mut s = supervisor();
    s.start_docking();
    s.step(Some(Pose::new(-0.0001, 0.0, 0.0)), DT_S);
    assert_eq!(s.state(), DockingState::PathFollowing);
    s.lock_confirmed();
    assert_eq!(s.state(), DockingState::Docked);
    assert_eq!(
        s.step(Some(Pose::new(-0.0001, 0.0, 0.0)), DT_S),
        Command::STOP
    );
}

#[test]
fn a_chair_the_vision_reads_at_the_dock_drives_on_into_the_end_stop_until_the_lock_reports() {
    let mut s = unfused_supervisor();
    s.start_docking();
    s.step(Some(Pose::new(-0.02, 0.0, 0.0)), DT_S);
    // The vision's noise reads x >= 0 a fraction of a millimetre short of the stop: stopping
    // there would leave the chair short, unlocked.
    let at_dock = Pose::new(0.00001, 0.0, 0.0);
    for _ in 0..3 {
        let command = s.step(Some(at_dock), DT_S);
        assert_eq!(s.state(), DockingState::Docked);
        assert!(
            command.speed_mps >= 0.25 && command.turn_rate_radps == 0.0,
            "{command:?}"
        );
    }
    s.lock_confirmed();
    assert_eq!(s.step(Some(at_dock), DT_S), Command::STOP);
    s.start_backing_off();
    assert_ne!(
        s.step(Some(at_dock), DT_S),
        Command::STOP,
        "a back-off moves again"
    );
}

#[test]
fn every_state_reads_as_plain_language() {
    assert_eq!(DockingState::PathFollowing.to_string(), "docking");
    let aborted = DockingState::Aborted(AbortReason::LeftCorridor {
        y_m: 0.06,
        theta_rad: 0.0,
    });
    assert_eq!(
        aborted.to_string(),
        "stopped: 6 cm off the line at the platform edge"
    );
}

#[test]
fn backing_off_reverses_along_the_line_to_the_staging_pose_then_docks_again() {
    let mut s = supervisor();
    s.start_backing_off();
    let mut pose = Pose::new(0.0, 0.02, 0.03);
    let mut reversed = false;
    for _ in 0..1000 {
        let command = s.step(Some(pose), DT_S);
        reversed |= command.speed_mps < 0.0;
        if s.state() != DockingState::BackingOff {
            break;
        }
        pose = integrate_arc(pose, command, DT_S);
    }
    assert!(reversed, "it reversed");
    assert_eq!(s.state(), DockingState::Localising, "ready to dock again");
    assert!(pose.x_m <= s.config().staging_x_m + 0.03, "{pose:?}");
    let (arrival, _, _) = run(&mut s, pose, 2000);
    assert_eq!(s.state(), DockingState::Docked, "{arrival:?}");
}

#[test]
fn resuming_far_from_the_lift_replans_through_recovery_when_the_pose_needs_it() {
    let mut s = supervisor();
    s.start_docking();
    s.step(Some(Pose::new(-1.8, 0.0, 0.0)), DT_S);
    assert_eq!(s.state(), DockingState::PathFollowing);
    // Found again after a loss, well off the line: re-planned.
    s.resume(&Pose::new(-1.7, 0.45, 0.6));
    assert!(
        matches!(s.state(), DockingState::Recovery(_)),
        "{:?}",
        s.state()
    );
    // Close to the lift there is no room to recover: the follower carries on.
    let mut near = supervisor();
    near.start_docking();
    near.step(Some(Pose::new(-1.8, 0.0, 0.0)), DT_S);
    near.resume(&Pose::new(-0.8, 0.1, 0.2));
    assert_eq!(near.state(), DockingState::PathFollowing);
}

#[test]
fn the_supervisor_steers_by_the_commanded_motion_corrected_by_a_share_of_each_estimate() {
    let mut s = supervisor();
    s.start_docking();
    // On the line, estimates 2 cm either side of it by turns: the fused pose stays far closer.
    let mut truth = Pose::new(-1.8, 0.0, 0.0);
    let mut worst_fused_m: f64 = 0.0;
    for step in 0..60 {
        let side = if step % 2 == 0 { 1.0 } else { -1.0 };
        let noisy = Pose::new(truth.x_m, truth.y_m + 0.02 * side, truth.theta_rad);
        let command = s.step(Some(noisy), DT_S);
        let fused = s.fused_pose().unwrap();
        if step > 0 {
            worst_fused_m = worst_fused_m.max((fused.y_m - truth.y_m).abs());
        }
        truth = integrate_arc(truth, command, DT_S);
    }
    assert!(
        worst_fused_m < 0.012,
        "fused pose {worst_fused_m} m off the line"
    );
    // The first estimate after a loss is taken whole: nothing stale is carried over.
    s.step(None, DT_S);
    let jumped = Pose::new(-1.2, 0.05, 0.1);
    s.step(Some(jumped), DT_S);
    assert_eq!(s.fused_pose(), Some(jumped));
}

#[test]
fn a_chair_pushed_out_of_the_corridor_at_the_edge_is_stopped_within_a_few_frames() {
    let mut s = supervisor();
    s.start_docking();
    let mut truth = Pose::new(-1.0, 0.0, 0.0);
    let mut outside_for = 0;
    for _ in 0..200 {
        let command = s.step(Some(truth), DT_S);
        if matches!(s.state(), DockingState::Aborted(_)) {
            break;
        }
        truth = integrate_arc(truth, command, DT_S);
        if truth.x_m >= -0.6 {
            // A push sideways the supervisor did not command: 1 cm a frame.
            truth.y_m += 0.01;
        }
        if truth.x_m >= -0.55 && truth.y_m.abs() > 0.04 {
            outside_for += 1;
        }
    }
    assert!(
        matches!(
            s.state(),
            DockingState::Aborted(AbortReason::LeftCorridor { .. })
        ),
        "{:?}",
        s.state()
    );
    assert!(
        outside_for <= 6,
        "stopped {outside_for} frames after leaving"
    );
}

#[test]
fn with_the_whole_estimate_taken_the_supervisor_steers_by_the_estimate_alone() {
    let mut s = unfused_supervisor();
    s.start_docking();
    for y_m in [0.02, -0.02, 0.01] {
        let estimate = Pose::new(-1.8, y_m, 0.0);
        s.step(Some(estimate), DT_S);
        let fused = s.fused_pose().unwrap();
        assert!((fused.y_m - y_m).abs() < 1e-12, "{fused:?}");
    }
}
