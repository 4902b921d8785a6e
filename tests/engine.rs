//! The engine on the simulated site: a full docking through the engine thread and its messages,
//! then the lift; STOP at once; interlocks and watchdogs, each of which would fail without the
//! protection it checks.
// Test code: a broken set-up should panic with its message.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use atrs::calib::Calibration;
use atrs::control::{Command, DockingState};
use atrs::engine::links::{LiftCommand, LiftLink, LiftPosition, LiftStatus, LinkError};
use atrs::engine::reasons::{Action, LiftSensorFault};
use atrs::engine::{
    DriveMode, Engine, EngineCommand, EngineConfig, Pacing, Refusal, RefusalReason, SimCommand,
    StopReason, Telemetry, spawn,
};
use atrs::geometry::Pose;
use atrs::sim::site::SiteConfig;
use atrs::vision::TrackConfig;
use common::engine_kit::{FrameFault, Rig, SentLog, dock_for, site_outside};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// The rig's engine and its recorded chair commands.
fn engine_with(site: impl FnOnce(&mut SiteConfig)) -> (Engine, SentLog) {
    let rig = Rig::new(site);
    (rig.engine, rig.sent)
}

/// The engine on its threads, stepping as fast as frames come (15 Hz of simulated time).
fn spawn_back_to_back(engine: Engine) -> atrs::engine::EngineHandle {
    spawn(
        engine,
        Pacing::AsFastAsPossible,
        1.0 / 15.0,
        Arc::new(|| {}),
        None,
    )
    .unwrap()
}

fn last_sent(sent: &SentLog) -> Command {
    sent.lock().unwrap().last().unwrap().command
}

#[test]
fn a_full_docking_through_the_engine_thread_then_the_lift_goes_up() {
    let (engine, _) = engine_with(|_| {});
    let handle = spawn_back_to_back(engine);
    assert!(handle.send(EngineCommand::SetMode(DriveMode::Dock)));
    let timeout = Duration::from_secs(30);
    let mut docked = false;
    for _ in 0..(15 * 60) {
        let telemetry = handle.next_telemetry(timeout).expect("telemetry");
        if telemetry.docking == DockingState::Docked && telemetry.lift.lock_engaged {
            assert_eq!(
                telemetry.permissions.raise, None,
                "raising is allowed once docked and locked"
            );
            docked = true;
            break;
        }
    }
    assert!(docked, "the chair docked and locked");
    assert!(handle.send(EngineCommand::Lift(LiftCommand::Raise)));
    let reached_floor = (0..(15 * 20)).any(|_| {
        handle
            .next_telemetry(timeout)
            .is_some_and(|t| t.lift.position == LiftPosition::AtFloor)
    });
    assert!(reached_floor, "the lift reached the vehicle floor");
}

#[test]
fn stop_mid_docking_sends_a_zero_command_at_once() {
    let (mut engine, sent) = engine_with(|_| {});
    dock_for(&mut engine, 20);
    assert!(last_sent(&sent).speed_mps > 0.2, "docking at speed");
    engine.handle(EngineCommand::Stop);
    // Before any further step: the stop is already on the link.
    assert_eq!(last_sent(&sent), Command::STOP);
    assert_eq!(engine.mode(), DriveMode::Stopped);
    assert_eq!(engine.step().telemetry.command, Command::STOP);
}

#[test]
fn the_first_thing_sent_at_start_up_is_a_stop() {
    let (_engine, sent) = engine_with(|_| {});
    assert_eq!(
        sent.lock().unwrap().first().map(|c| c.command),
        Some(Command::STOP)
    );
}

#[test]
fn the_lift_is_refused_while_the_chair_is_not_docked_and_locked() {
    let (mut engine, _) = engine_with(|_| {});
    engine.handle(EngineCommand::SetMode(DriveMode::Dock));
    engine.step();
    engine.handle(EngineCommand::Lift(LiftCommand::Raise));
    let telemetry = engine.step().telemetry;
    assert_eq!(
        telemetry.refusal,
        Some(Refusal::new(
            Action::Lift(LiftCommand::Raise),
            RefusalReason::ChairMoving
        ))
    );
    assert_eq!(
        telemetry.lift.position,
        LiftPosition::AtGround,
        "the lift did not move"
    );
    assert!(telemetry.permissions.raise.is_some());
}

#[test]
fn a_silent_link_stops_the_chair_within_a_period_of_the_timeout() {
    let (mut engine, sent) = engine_with(|_| {});
    dock_for(&mut engine, 5);
    engine.handle(EngineCommand::Sim(SimCommand::DropLink(true)));
    // 0.5 s of silence is 7.5 periods; the stop must come by the 9th.
    let stopped_at = (1..=12)
        .find(|_| engine.step().telemetry.mode == DriveMode::Stopped)
        .expect("stopped");
    assert!(stopped_at <= 9, "stopped after {stopped_at} periods");
    assert_eq!(last_sent(&sent), Command::STOP);
    assert!(matches!(
        engine.step().telemetry.safe_stop,
        Some(StopReason::ChairLinkSilent { .. })
    ));
}

#[test]
fn a_docked_chair_carried_back_to_the_handoff_site_may_be_docked_again() {
    let (mut engine, _) = engine_with(|_| {});
    engine.handle(EngineCommand::SetMode(DriveMode::Dock));
    let docked = (0..15 * 60).any(|_| engine.step().telemetry.docking == DockingState::Docked);
    assert!(docked, "the chair docked");
    engine.handle(EngineCommand::SetMode(DriveMode::Stopped));
    engine.handle(EngineCommand::Sim(SimCommand::PlaceChair(Pose::new(
        -1.8, 0.2, 0.0,
    ))));
    let telemetry = engine.step().telemetry;
    assert_ne!(
        telemetry.docking,
        DockingState::Docked,
        "{}",
        telemetry.status
    );
    engine.handle(EngineCommand::SetMode(DriveMode::Dock));
    assert_eq!(
        engine.step().telemetry.mode,
        DriveMode::Dock,
        "Dock is accepted again"
    );
}

#[test]
fn losing_the_fiducials_stops_the_chair() {
    let (mut engine, sent) = engine_with(|_| {});
    dock_for(&mut engine, 5);
    // The chair vanishes from view (carried away).
    engine.handle(EngineCommand::Sim(SimCommand::PlaceChair(Pose::new(
        -6.0, 3.0, 0.0,
    ))));
    let telemetry = engine.step().telemetry;
    assert_eq!(telemetry.command, Command::STOP);
    assert_eq!(last_sent(&sent), Command::STOP);
    assert!(
        telemetry
            .status
            .starts_with("Fiducials lost: chair stopped. Not found (out of view):"),
        "the status names the cause in the diagnosis's words: {}",
        telemetry.status
    );
    let cause = telemetry.cause.expect("a cause when not found");
    assert_eq!(cause.cause, atrs::diagnose::Cause::OutOfView);
    assert!(telemetry.status.ends_with(&cause.hint));
}

#[test]
fn the_joystick_stops_the_chair_when_its_commands_stop_coming() {
    let (mut engine, _) = engine_with(|_| {});
    engine.handle(EngineCommand::SetMode(DriveMode::Manual));
    engine.handle(EngineCommand::Teleop(Command::new(0.2, 0.0)));
    assert_eq!(engine.step().telemetry.command.speed_mps, 0.2);
    // No further joystick input: dead man after 0.5 s (8 periods).
    let commands: Vec<Command> = (0..10).map(|_| engine.step().telemetry.command).collect();
    assert_eq!(commands.last(), Some(&Command::STOP));
}

#[test]
fn joystick_commands_are_limited() {
    let (mut engine, _) = engine_with(|_| {});
    engine.handle(EngineCommand::SetMode(DriveMode::Manual));
    engine.handle(EngineCommand::Teleop(Command::new(2.0, -3.0)));
    assert_eq!(engine.step().telemetry.command, Command::new(0.3, -0.25));
}

#[test]
fn a_stale_frame_stops_the_chair_in_the_same_period() {
    let mut rig = Rig::new(|_| {});
    dock_for(&mut rig.engine, 5);
    assert!(rig.last_sent().speed_mps > 0.2);
    // Frames now arrive 0.2 s old: three periods, more than the two allowed.
    rig.set_fault(FrameFault::Late);
    let telemetry = rig.engine.step().telemetry;
    assert_eq!(rig.last_sent(), Command::STOP);
    assert_eq!(telemetry.mode, DriveMode::Stopped);
    match telemetry.safe_stop {
        Some(StopReason::StaleFrame { late_ms }) => assert!((late_ms - 200.0).abs() < 1e-6),
        other => panic!("stopped for {other:?}"),
    }
}

/// A lift whose sensors can be made to contradict each other.
struct FaultyLift {
    inner: Box<dyn LiftLink>,
    fault: Arc<Mutex<Option<LiftStatus>>>,
    stops: Arc<Mutex<usize>>,
}

impl LiftLink for FaultyLift {
    fn send(&mut self, command: LiftCommand) -> Result<(), LinkError> {
        if command == LiftCommand::Stop {
            *self.stops.lock().unwrap() += 1;
        }
        self.inner.send(command)
    }
    fn poll(&mut self) -> Vec<LinkError> {
        self.inner.poll()
    }
    fn status(&self) -> LiftStatus {
        self.fault
            .lock()
            .unwrap()
            .unwrap_or_else(|| self.inner.status())
    }
}

/// Docks for a few steps, then makes the lift read `fault`; returns the next step's telemetry
/// and how many stops the lift was sent.
fn docking_until_the_lift_reads(fault: LiftStatus) -> (Telemetry, usize) {
    let calib = Calibration::nominal().unwrap();
    let mut outside = site_outside(&calib, |_| {});
    let (faulty, stops) = (Arc::new(Mutex::new(None)), Arc::new(Mutex::new(0)));
    outside.lift = Box::new(FaultyLift {
        inner: outside.lift,
        fault: faulty.clone(),
        stops: stops.clone(),
    });
    let config = EngineConfig::headless(&calib);
    let mut engine = Engine::new(&calib, config, outside);
    engine.handle(EngineCommand::SetMode(DriveMode::Dock));
    // The chair waits for its pose to be confirmed, then drives.
    for _ in 1..TrackConfig::default().confirm_frames {
        assert_eq!(engine.step().telemetry.command, Command::STOP);
    }
    for _ in 0..5 {
        assert_ne!(engine.step().telemetry.command, Command::STOP);
    }
    *faulty.lock().unwrap() = Some(fault);
    let telemetry = engine.step().telemetry;
    let stops = *stops.lock().unwrap();
    (telemetry, stops)
}

#[test]
fn lift_sensors_that_disagree_stop_the_chair_and_the_lift() {
    // The at-ground switch is on but the encoder says half way up.
    let (telemetry, stops) = docking_until_the_lift_reads(LiftStatus {
        position: LiftPosition::AtGround,
        height_fraction: 0.5,
        lock_engaged: false,
    });
    assert_eq!(telemetry.command, Command::STOP);
    assert_eq!(telemetry.mode, DriveMode::Stopped);
    assert!(
        matches!(
            telemetry.safe_stop,
            Some(StopReason::LiftSensors(
                LiftSensorFault::GroundSwitchRaised { .. }
            ))
        ),
        "{:?}",
        telemetry.safe_stop
    );
    assert!(stops >= 1, "the lift was told to stop too");
}

#[test]
fn a_lift_controller_that_stops_reporting_stops_the_chair() {
    let (telemetry, _) = docking_until_the_lift_reads(LiftStatus::UNKNOWN);
    assert_eq!(telemetry.command, Command::STOP);
    assert_eq!(telemetry.mode, DriveMode::Stopped);
    assert_eq!(telemetry.safe_stop, Some(StopReason::LiftNotReporting));
}

#[test]
fn an_engine_overrun_stops_the_chair() {
    let calib = Calibration::nominal().unwrap();
    let outside = site_outside(&calib, |_| {});
    // A budget no step can meet stands in for a slow machine.
    let config = EngineConfig {
        make_views: false,
        max_step_s: 1e-9,
        ..EngineConfig::for_site(&calib)
    };
    let mut engine = Engine::new(&calib, config, outside);
    engine.handle(EngineCommand::SetMode(DriveMode::Dock));
    let telemetry = engine.step().telemetry;
    assert_eq!(telemetry.command, Command::STOP);
    assert!(
        matches!(telemetry.safe_stop, Some(StopReason::Overrun { .. })),
        "{:?}",
        telemetry.safe_stop
    );
}

/// The nominal calibration with the focal lengths changed by `factor` (a recalibrated camera).
fn recalibrated(factor: f64) -> Calibration {
    let mut calib = Calibration::nominal().unwrap();
    calib.camera.fx *= factor;
    calib.camera.fy *= factor;
    calib
}

#[test]
fn a_new_calibration_is_refused_while_docking_and_taken_once_stopped() {
    let (mut engine, _) = engine_with(|_| {});
    let nominal_id = engine.step().telemetry.calibration_id;
    assert_eq!(nominal_id, Calibration::nominal().unwrap().camera.id());
    let new = recalibrated(1.001);
    dock_for(&mut engine, 5);
    engine.use_calibration(&new);
    let telemetry = engine.step().telemetry;
    assert_eq!(
        telemetry.refusal,
        Some(Refusal::new(
            Action::Calibration,
            RefusalReason::ChairMoving
        ))
    );
    assert_eq!(
        telemetry.calibration_id, nominal_id,
        "the docking keeps its camera model"
    );
    engine.handle(EngineCommand::Stop);
    engine.use_calibration(&new);
    let telemetry = engine.step().telemetry;
    assert_eq!(telemetry.calibration_id, new.camera.id());
    assert_ne!(telemetry.calibration_id, nominal_id);
}

#[test]
fn the_engine_thread_takes_a_calibration_offered_through_its_handle() {
    let (engine, _) = engine_with(|_| {});
    let handle = spawn_back_to_back(engine);
    let new = recalibrated(0.999);
    let id = new.camera.id();
    assert!(handle.use_calibration(new));
    let taken = (0..300).any(|_| {
        handle
            .next_telemetry(Duration::from_secs(30))
            .is_some_and(|t| t.calibration_id == id)
    });
    assert!(taken, "the engine reports the new calibration's id");
}
