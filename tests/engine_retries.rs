//! The docking's retries on the simulated site, each path end to end: fiducials lost mid-docking
//! (the camera covered), then found again, and the docking resumes; a loss that lasts, and a
//! chair never found, end in a hand-over to the driver with an instruction; an arrival whose
//! lock does not engage backs off to the staging pose and docks again, and a second such
//! arrival hands over too.
// Test code: a broken set-up should panic with its message.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use atrs::control::{Command, DockingState};
use atrs::engine::links::{LiftCommand, LiftLink, LiftStatus, LinkError};
use atrs::engine::{DriveMode, EngineCommand, EngineConfig, EngineEvent, StopReason, Telemetry};
use atrs::geometry::Pose;
use common::engine_kit::{FrameFault, Rig, dock_for};

/// Periods (15 Hz) a docking may take in these tests: two simulated minutes.
const MAX_PERIODS: usize = 15 * 120;
/// Periods the camera stays covered in the short loss: three seconds.
const SHORT_LOSS_PERIODS: usize = 45;

/// A lift whose lock sensor does not report the first `hidden` engagements of the lock (a
/// sensor that misses an arrival), though the lock holds the chair.
struct MissesLocks {
    inner: Box<dyn LiftLink>,
    hidden: u32,
    was_engaged: bool,
}

impl LiftLink for MissesLocks {
    fn send(&mut self, command: LiftCommand) -> Result<(), LinkError> {
        self.inner.send(command)
    }
    fn poll(&mut self) -> Vec<LinkError> {
        let engaged = self.inner.status().lock_engaged;
        if self.was_engaged && !engaged {
            self.hidden = self.hidden.saturating_sub(1);
        }
        self.was_engaged = engaged;
        self.inner.poll()
    }
    fn status(&self) -> LiftStatus {
        let status = self.inner.status();
        LiftStatus {
            lock_engaged: status.lock_engaged && self.hidden == 0,
            ..status
        }
    }
}

fn rig_missing_locks(hidden: u32) -> Rig {
    Rig::with(
        |_| {},
        |mut outside| {
            outside.lift = Box::new(MissesLocks {
                inner: outside.lift,
                hidden,
                was_engaged: false,
            });
            outside
        },
        EngineConfig::headless,
    )
}

/// Steps until the engine leaves its mode (docked, or stopped); every telemetry and event.
fn run_to_the_end(rig: &mut Rig) -> (Vec<Telemetry>, Vec<EngineEvent>) {
    let mut steps = Vec::new();
    let mut events = Vec::new();
    for _ in 0..MAX_PERIODS {
        let telemetry = rig.engine.step().telemetry;
        events.extend(rig.engine.take_events());
        let done = telemetry.mode == DriveMode::Stopped;
        steps.push(telemetry);
        if done {
            break;
        }
    }
    (steps, events)
}

fn docked_and_locked(last: &Telemetry) -> bool {
    last.docking == DockingState::Docked && last.lift.lock_engaged && last.safe_stop.is_none()
}

fn assert_no_false_pose(steps: &[Telemetry]) {
    for t in steps {
        if let (Some(seen), Some(truth)) = (t.estimate, t.true_pose) {
            assert!(seen.distance_m(&truth) < 0.03, "{seen:?} vs {truth:?}");
        }
    }
}

#[test]
fn fiducials_lost_mid_docking_are_relocalised_and_the_docking_resumes() {
    let mut rig = Rig::new(|_| {});
    dock_for(&mut rig.engine, 20);
    rig.set_fault(FrameFault::Blank);
    for _ in 0..SHORT_LOSS_PERIODS {
        let telemetry = rig.engine.step().telemetry;
        assert_eq!(
            telemetry.command,
            Command::STOP,
            "no command without a pose"
        );
        assert_eq!(telemetry.mode, DriveMode::Dock, "still docking");
    }
    rig.set_fault(FrameFault::None);
    let (steps, events) = run_to_the_end(&mut rig);
    let last = steps.last().unwrap();
    assert!(docked_and_locked(last), "{}", last.status);
    assert_eq!(
        last.retries.relocalisations, 1,
        "three seconds lost: one failed try"
    );
    assert!(events.iter().any(|e| matches!(e, EngineEvent::Retrying(_))));
    assert_no_false_pose(&steps);
}

#[test]
fn fiducials_lost_for_good_hand_the_chair_to_the_driver() {
    let mut rig = Rig::new(|_| {});
    dock_for(&mut rig.engine, 20);
    rig.set_fault(FrameFault::Blank);
    let (steps, events) = run_to_the_end(&mut rig);
    let last = steps.last().unwrap();
    assert_eq!(last.safe_stop, Some(StopReason::FiducialsLost { tries: 3 }));
    assert_eq!(rig.last_sent(), Command::STOP);
    assert!(
        last.status.contains("with Manual, then press Dock"),
        "the driver is told what to do: {}",
        last.status
    );
    // Two failed re-localisations of two seconds each, then the third: six seconds.
    assert_eq!(last.retries.relocalisations, 2);
    assert!((85..=95).contains(&steps.len()), "{} periods", steps.len());
    assert!(
        events.contains(&EngineEvent::Stopped(StopReason::FiducialsLost {
            tries: 3
        }))
    );
}

#[test]
fn a_chair_never_seen_is_handed_to_the_driver_as_not_found() {
    let mut rig = Rig::new(|site| site.chair = Pose::new(-6.0, 3.0, 0.0));
    rig.engine.handle(EngineCommand::SetMode(DriveMode::Dock));
    let (steps, _) = run_to_the_end(&mut rig);
    let last = steps.last().unwrap();
    assert_eq!(last.safe_stop, Some(StopReason::ChairNotFound { tries: 3 }));
    assert_eq!(last.mode, DriveMode::Stopped);
    assert!(
        steps.iter().all(|t| t.command == Command::STOP),
        "never moved"
    );
}

#[test]
fn an_arrival_without_the_lock_backs_off_and_docks_again() {
    let mut rig = rig_missing_locks(1);
    rig.engine.handle(EngineCommand::SetMode(DriveMode::Dock));
    let (steps, events) = run_to_the_end(&mut rig);
    let last = steps.last().unwrap();
    assert!(docked_and_locked(last), "{}", last.status);
    assert_eq!(last.retries.back_offs, 1);
    let backing_off: Vec<&Telemetry> = steps
        .iter()
        .filter(|t| t.docking == DockingState::BackingOff)
        .collect();
    assert!(!backing_off.is_empty(), "it backed off");
    assert!(
        backing_off.iter().any(|t| t.command.speed_mps < 0.0),
        "reversing"
    );
    assert!(
        backing_off
            .iter()
            .all(|t| t.status == "Backing off to try the docking again")
    );
    // It went back far enough out to dock again properly.
    let furthest_x_m = backing_off
        .iter()
        .filter_map(|t| t.true_pose)
        .map(|p| p.x_m)
        .fold(0.0, f64::min);
    assert!(furthest_x_m < -1.2, "backed off to {furthest_x_m} m");
    assert!(
        events
            .iter()
            .any(|e| matches!(e, EngineEvent::Retrying(c) if c.back_offs == 1))
    );
    assert_no_false_pose(&steps);
}

#[test]
fn a_second_arrival_without_the_lock_hands_the_chair_to_the_driver() {
    let mut rig = rig_missing_locks(u32::MAX);
    rig.engine.handle(EngineCommand::SetMode(DriveMode::Dock));
    let (steps, _) = run_to_the_end(&mut rig);
    let last = steps.last().unwrap();
    assert_eq!(
        last.safe_stop,
        Some(StopReason::LockNotEngaged { tries: 2 })
    );
    assert_eq!(last.retries.back_offs, 1, "one back-off, then the driver");
    assert_eq!(rig.last_sent(), Command::STOP);
    assert!(last.status.contains("Manual"), "{}", last.status);
}
