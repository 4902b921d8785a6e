//! Interlocks as pure functions: whether a mode or a lift command is allowed now, and if not,
//! why, as a typed [`Refusal`] (its text is what the driver reads). The engine refuses what they
//! forbid; the UI disables the button and shows the same reason.

use super::reasons::{Action, LiftSensorFault, Refusal, RefusalReason};
use crate::control::DockingState;
use crate::engine::links::{LiftCommand, LiftPosition, LiftStatus};
use crate::engine::messages::DriveMode;
use crate::geometry::Pose;
use serde::Serialize;

/// An end-position switch and the height encoder disagree beyond this height fraction.
const POSITION_SENSOR_TOLERANCE: f64 = 0.05;
/// The dock lock can only hold a chair this close to the dock (as the vision sees it), metres.
const LOCK_NEAR_DOCK_M: f64 = 0.10;

/// What the interlocks look at.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InterlockInputs {
    pub mode: DriveMode,
    pub docking: DockingState,
    pub lift: LiftStatus,
}

impl InterlockInputs {
    fn docked_and_locked(&self) -> bool {
        self.docking == DockingState::Docked && self.lift.lock_engaged
    }

    fn chair_may_be_moving(&self) -> bool {
        !matches!(self.mode, DriveMode::Stopped) && !matches!(self.docking, DockingState::Docked)
    }
}

/// Why a lift command is refused, or `None` if allowed. The lift moves only with the chair
/// docked and locked on it, or with no chair involved (deploying an empty platform).
pub fn lift_refusal(command: LiftCommand, inputs: &InterlockInputs) -> Option<Refusal> {
    use LiftPosition::*;
    use RefusalReason::*;
    let position = inputs.lift.position;
    let reason = match command {
        LiftCommand::Stop => return None,
        _ if position == Unknown => LiftNotReporting,
        _ if inputs.chair_may_be_moving() => ChairMoving,
        LiftCommand::Deploy if position != Stowed => LiftAlreadyDeployed,
        LiftCommand::Raise | LiftCommand::Stow if !inputs.docked_and_locked() => NotDockedAndLocked,
        LiftCommand::Raise if !matches!(position, AtGround | Halted) => LiftNotAtGround,
        LiftCommand::Stow if position != AtFloor => LiftNotAtFloor,
        LiftCommand::Lower if !matches!(position, AtFloor | Halted) => LiftNotRaised,
        _ => return None,
    };
    Some(Refusal::new(Action::Lift(command), reason))
}

/// Why a drive mode is refused, or `None` if allowed.
pub fn mode_refusal(mode: DriveMode, inputs: &InterlockInputs) -> Option<Refusal> {
    use RefusalReason::*;
    let at_ground = inputs.lift.position == LiftPosition::AtGround;
    let reason = match mode {
        DriveMode::Stopped => return None,
        _ if inputs.lift.position == LiftPosition::Unknown => LiftNotReporting,
        DriveMode::Dock if inputs.docking == DockingState::Docked => AlreadyDocked,
        DriveMode::Dock if !at_ground => LiftNotDeployed,
        DriveMode::Undock
            if inputs.docking != DockingState::Docked && !inputs.lift.lock_engaged =>
        {
            NotDocked
        }
        DriveMode::Undock if !at_ground => LiftNotLowered,
        DriveMode::Manual if inputs.lift.lock_engaged && !at_ground => LockedOnRaisedLift,
        _ => return None,
    };
    Some(Refusal::new(Action::Mode(mode), reason))
}

/// Lift sensors that contradict each other (or the vision), which stop everything: an
/// end-position switch against the height encoder, or the lock against where the chair is seen.
pub fn lift_sensor_fault(lift: &LiftStatus, estimate: Option<Pose>) -> Option<LiftSensorFault> {
    let height_percent = 100.0 * lift.height_fraction;
    match lift.position {
        LiftPosition::AtGround if lift.height_fraction > POSITION_SENSOR_TOLERANCE => {
            Some(LiftSensorFault::GroundSwitchRaised { height_percent })
        }
        LiftPosition::AtFloor if lift.height_fraction < 1.0 - POSITION_SENSOR_TOLERANCE => {
            Some(LiftSensorFault::FloorSwitchLow { height_percent })
        }
        _ => match estimate {
            Some(pose) if lift.lock_engaged && pose.x_m < -LOCK_NEAR_DOCK_M => {
                Some(LiftSensorFault::LockedAwayFromDock {
                    distance_m: -pose.x_m,
                })
            }
            _ => None,
        },
    }
}

/// Every button's permission, sent with the telemetry so that the UI can disable with a reason.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct Permissions {
    pub manual: Option<Refusal>,
    pub dock: Option<Refusal>,
    pub undock: Option<Refusal>,
    pub deploy: Option<Refusal>,
    pub raise: Option<Refusal>,
    pub lower: Option<Refusal>,
    pub stow: Option<Refusal>,
}

impl Permissions {
    pub fn evaluate(inputs: &InterlockInputs) -> Self {
        Self {
            manual: mode_refusal(DriveMode::Manual, inputs),
            dock: mode_refusal(DriveMode::Dock, inputs),
            undock: mode_refusal(DriveMode::Undock, inputs),
            deploy: lift_refusal(LiftCommand::Deploy, inputs),
            raise: lift_refusal(LiftCommand::Raise, inputs),
            lower: lift_refusal(LiftCommand::Lower, inputs),
            stow: lift_refusal(LiftCommand::Stow, inputs),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn inputs(
        mode: DriveMode,
        docking: DockingState,
        position: LiftPosition,
        lock_engaged: bool,
    ) -> InterlockInputs {
        InterlockInputs {
            mode,
            docking,
            lift: LiftStatus {
                position,
                height_fraction: 0.0,
                lock_engaged,
            },
        }
    }

    #[test]
    fn the_lift_raises_only_with_the_chair_docked_and_locked() {
        let docked_locked = inputs(
            DriveMode::Dock,
            DockingState::Docked,
            LiftPosition::AtGround,
            true,
        );
        assert_eq!(lift_refusal(LiftCommand::Raise, &docked_locked), None);
        let docked_unlocked = inputs(
            DriveMode::Dock,
            DockingState::Docked,
            LiftPosition::AtGround,
            false,
        );
        assert!(
            lift_refusal(LiftCommand::Raise, &docked_unlocked).map(|r| r.reason)
                == Some(RefusalReason::NotDockedAndLocked)
        );
        let docking = inputs(
            DriveMode::Dock,
            DockingState::PathFollowing,
            LiftPosition::AtGround,
            false,
        );
        assert!(
            lift_refusal(LiftCommand::Raise, &docking).map(|r| r.reason)
                == Some(RefusalReason::ChairMoving)
        );
    }

    #[test]
    fn the_lift_stows_only_from_the_floor_with_the_chair_locked() {
        let raised = inputs(
            DriveMode::Stopped,
            DockingState::Docked,
            LiftPosition::AtFloor,
            true,
        );
        assert_eq!(lift_refusal(LiftCommand::Stow, &raised), None);
        let raised_unlocked = inputs(
            DriveMode::Stopped,
            DockingState::Docked,
            LiftPosition::AtFloor,
            false,
        );
        assert!(lift_refusal(LiftCommand::Stow, &raised_unlocked).is_some());
        let ground = inputs(
            DriveMode::Stopped,
            DockingState::Docked,
            LiftPosition::AtGround,
            true,
        );
        assert!(
            lift_refusal(LiftCommand::Stow, &ground).map(|r| r.reason)
                == Some(RefusalReason::LiftNotAtFloor)
        );
    }

    #[test]
    fn contradicting_lift_sensors_are_a_fault() {
        let status = |position, height_fraction, lock_engaged| LiftStatus {
            position,
            height_fraction,
            lock_engaged,
        };
        assert!(matches!(
            lift_sensor_fault(&status(LiftPosition::AtGround, 0.5, false), None),
            Some(LiftSensorFault::GroundSwitchRaised { .. })
        ));
        assert!(matches!(
            lift_sensor_fault(&status(LiftPosition::AtFloor, 0.4, true), None),
            Some(LiftSensorFault::FloorSwitchLow { .. })
        ));
        let far = Some(Pose::new(-1.2, 0.0, 0.0));
        assert!(matches!(
            lift_sensor_fault(&status(LiftPosition::AtGround, 0.0, true), far),
            Some(LiftSensorFault::LockedAwayFromDock { .. })
        ));
        assert_eq!(
            lift_sensor_fault(
                &status(LiftPosition::AtGround, 0.0, true),
                Some(Pose::new(-0.01, 0.0, 0.0))
            ),
            None
        );
        assert_eq!(
            lift_sensor_fault(&status(LiftPosition::Raising, 0.5, true), None),
            None
        );
    }

    #[test]
    fn stop_is_never_refused() {
        let moving = inputs(
            DriveMode::Manual,
            DockingState::Idle,
            LiftPosition::Raising,
            false,
        );
        assert_eq!(lift_refusal(LiftCommand::Stop, &moving), None);
    }

    #[test]
    fn docking_needs_the_lift_at_the_ground() {
        let stowed = inputs(
            DriveMode::Stopped,
            DockingState::Idle,
            LiftPosition::Stowed,
            false,
        );
        assert!(
            mode_refusal(DriveMode::Dock, &stowed).map(|r| r.reason)
                == Some(RefusalReason::LiftNotDeployed)
        );
        let ready = inputs(
            DriveMode::Stopped,
            DockingState::Idle,
            LiftPosition::AtGround,
            false,
        );
        assert_eq!(mode_refusal(DriveMode::Dock, &ready), None);
        assert!(
            mode_refusal(DriveMode::Undock, &ready).map(|r| r.reason)
                == Some(RefusalReason::NotDocked)
        );
    }

    #[test]
    fn nothing_moves_while_the_lift_is_not_reporting() {
        let silent = InterlockInputs {
            mode: DriveMode::Stopped,
            docking: DockingState::Docked,
            lift: LiftStatus::UNKNOWN,
        };
        for mode in [DriveMode::Dock, DriveMode::Undock, DriveMode::Manual] {
            let refusal = mode_refusal(mode, &silent).expect("refused");
            assert_eq!(refusal.reason, RefusalReason::LiftNotReporting, "{refusal}");
        }
        for command in [LiftCommand::Raise, LiftCommand::Lower, LiftCommand::Deploy] {
            assert!(lift_refusal(command, &silent).is_some(), "{command:?}");
        }
        assert_eq!(lift_refusal(LiftCommand::Stop, &silent), None);
    }
}
