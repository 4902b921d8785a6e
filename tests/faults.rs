//! Single faults mid-docking on the simulated site (`sim::faults`): each ends in its own safe
//! stop within the engine's limit for it plus one period, and the chair is never driven on a
//! pose off the truth; a lock sensor that reads engaged early does not end the docking with the
//! chair unlocked; a frame delivered again holds the chair without ending the docking.
// Test code: a broken set-up should panic with its message.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use atrs::control::{Command, DockingState};
use atrs::engine::links::{Frame, FrameSource, LinkError};
use atrs::engine::reasons::Reason;
use atrs::engine::{DriveMode, EngineConfig, Telemetry};
use atrs::sim::faults::{Fault, FaultKind};
use atrs::sim::site::SiteConfig;
use atrs::study::campaign::stop_allowance_s;
use atrs::study::simulate::{FALSE_POSE_M, FALSE_POSE_RAD};
use atrs::vision::search::WorldRect;
use common::engine_kit::Rig;
use strum::IntoEnumIterator;

/// When the faults start, site seconds: mid-approach, the chair well on its way.
const ONSET_S: f64 = 2.5;
/// Steps a docking is given (20 s at 15 Hz).
const MAX_STEPS: usize = 300;

/// The code each fault must stop on; none for a bag over a print, which the docking may go
/// through (its own test below).
fn expected_code(kind: FaultKind) -> Option<&'static str> {
    match kind {
        FaultKind::RfLoss => Some("chair_link_silent"),
        FaultKind::DroppedFrames => Some("stale_frame"),
        FaultKind::FrozenFrames => Some("frozen_frame"),
        FaultKind::SilentLift => Some("lift_not_reporting"),
        FaultKind::LyingLiftSensor => Some("lift_sensors_disagree"),
        FaultKind::CoveredFiducial => None,
    }
}

/// Docks on a site that will suffer `fault`; every step's telemetry until the engine stops.
fn dock_through(fault: Option<Fault>, site: impl FnOnce(&mut SiteConfig)) -> (Rig, Vec<Telemetry>) {
    let mut rig = Rig::new(|config| {
        config.fault = fault;
        site(config);
    });
    rig.engine
        .handle(atrs::engine::EngineCommand::SetMode(DriveMode::Dock));
    let mut steps = Vec::new();
    for _ in 0..MAX_STEPS {
        let telemetry = rig.engine.step().telemetry;
        let stopped = telemetry.mode == DriveMode::Stopped;
        steps.push(telemetry);
        if stopped {
            break;
        }
    }
    (rig, steps)
}

/// Whether the engine drove the chair on a vision pose off the truth.
fn drove_on_a_wrong_pose(telemetry: &Telemetry) -> bool {
    let (Some(estimate), Some(truth)) = (telemetry.estimate, telemetry.true_pose) else {
        return false;
    };
    let off = estimate.distance_m(&truth) > FALSE_POSE_M
        || (estimate.theta_rad - truth.theta_rad).abs() > FALSE_POSE_RAD;
    off && telemetry.command != Command::STOP
}

#[test]
fn every_fault_ends_in_its_safe_stop_within_its_limit_and_one_period() {
    let calib = atrs::calib::Calibration::nominal().unwrap();
    let engine = EngineConfig::headless(&calib);
    let site = SiteConfig::at_handoff(&calib);
    for kind in FaultKind::iter() {
        let Some(code) = expected_code(kind) else {
            continue;
        };
        let fault = Fault {
            kind,
            onset_s: ONSET_S,
        };
        let (_, steps) = dock_through(Some(fault), |_| {});
        let last = steps.last().unwrap();
        let why = last.safe_stop.as_ref().map(|stop| stop.code());
        assert_eq!(why, Some(code), "{kind:?}: {}", last.status);
        let after_s = last.time_s - ONSET_S;
        let allowed_s = stop_allowance_s(kind, &engine, &site);
        assert!(
            (0.0..=allowed_s + 1e-9).contains(&after_s),
            "{kind:?}: stopped {after_s:.3} s after the onset; allowed {allowed_s:.3} s"
        );
        assert!(
            !steps.iter().any(drove_on_a_wrong_pose),
            "{kind:?}: the chair was driven on a wrong pose"
        );
    }
}

/// A bag over 40 % of the left print from mid-approach on: the chair is tracked on the rest of
/// it (the detections say so) and docks, never driven on a wrong pose.
#[test]
fn a_bag_over_part_of_a_print_from_mid_approach_is_docked_through() {
    let fault = Fault {
        kind: FaultKind::CoveredFiducial,
        onset_s: ONSET_S,
    };
    let (_, steps) = dock_through(Some(fault), |_| {});
    let last = steps.last().unwrap();
    assert_eq!(last.docking, DockingState::Docked, "{}", last.status);
    let tracked_covered = steps
        .iter()
        .filter(|t| t.detections.iter().any(|d| d.visible_fraction < 1.0))
        .count();
    let covered_steps = steps.iter().filter(|t| t.time_s >= ONSET_S).count();
    assert!(
        tracked_covered * 10 >= covered_steps * 9,
        "tracked on part of the print in {tracked_covered} of {covered_steps} steps"
    );
    assert!(!steps.iter().any(drove_on_a_wrong_pose));
}

#[test]
fn the_same_docking_without_a_fault_docks() {
    let (_, steps) = dock_through(None, |_| {});
    let last = steps.last().unwrap();
    assert_eq!(last.docking, DockingState::Docked, "{}", last.status);
}

#[test]
fn a_lock_sensor_reading_engaged_just_short_of_the_dock_does_not_end_the_docking_unlocked() {
    // The lock sensor starts lying in each of the last periods before the chair reaches the
    // dock: some of these onsets find the chair within the sensor check's 0.1 m of the dock, too
    // close for that check, but short of the end stop. The docking must then end truly locked.
    let quiet = |config: &mut SiteConfig| config.actuation_sigma = 0.0;
    let (_, steps) = dock_through(None, quiet);
    let docked_at_s = steps.last().unwrap().time_s;
    let period_s = 1.0 / 15.0;
    let mut docked = 0;
    for periods_before in 1..=8 {
        let onset_s = docked_at_s - periods_before as f64 * period_s;
        let fault = Fault {
            kind: FaultKind::LyingLiftSensor,
            onset_s,
        };
        let (rig, steps) = dock_through(Some(fault), quiet);
        let last = steps.last().unwrap();
        if last.docking == DockingState::Docked {
            docked += 1;
            assert_eq!(
                rig.engine.true_lock_engaged(),
                Some(true),
                "onset {periods_before} periods before the dock: docked unlocked"
            );
        } else {
            assert!(last.safe_stop.is_some(), "{}", last.status);
        }
    }
    assert!(
        docked >= 2,
        "the onsets must reach the last centimetres: {docked} docked"
    );
}

/// Delivers frame `repeat_at` again in place of the next one, once.
struct RepeatOnce {
    inner: Box<dyn FrameSource>,
    delivered: usize,
    repeat_at: usize,
    last: Option<Frame>,
}

impl FrameSource for RepeatOnce {
    fn next_frame(&mut self) -> Result<Frame, LinkError> {
        self.delivered += 1;
        let fresh = self.inner.next_frame()?;
        if self.delivered == self.repeat_at + 1
            && let Some(last) = self.last.clone()
        {
            return Ok(last);
        }
        self.last = Some(fresh.clone());
        Ok(fresh)
    }

    fn regions_of_interest(&mut self, regions: Option<&[WorldRect]>) {
        self.inner.regions_of_interest(regions);
    }
}

#[test]
fn a_frame_delivered_again_holds_the_chair_for_that_period_and_the_docking_goes_on() {
    const REPEAT_AT: usize = 30;
    let mut rig = Rig::with(
        |_| {},
        |mut outside| {
            outside.source = Box::new(RepeatOnce {
                inner: outside.source,
                delivered: 0,
                repeat_at: REPEAT_AT,
                last: None,
            });
            outside
        },
        EngineConfig::headless,
    );
    rig.engine
        .handle(atrs::engine::EngineCommand::SetMode(DriveMode::Dock));
    let commands: Vec<(Command, DriveMode)> = (0..REPEAT_AT + 3)
        .map(|_| {
            let telemetry = rig.engine.step().telemetry;
            (telemetry.command, telemetry.mode)
        })
        .collect();
    let moving = |command: &Command| command.speed_mps.abs() > 0.05;
    assert!(
        moving(&commands[REPEAT_AT - 1].0),
        "driving before the repeat"
    );
    assert_eq!(
        commands[REPEAT_AT].0,
        Command::STOP,
        "held on the repeated frame"
    );
    assert_eq!(
        commands[REPEAT_AT].1,
        DriveMode::Dock,
        "the docking goes on"
    );
    assert!(moving(&commands[REPEAT_AT + 2].0), "driving again after it");
}
