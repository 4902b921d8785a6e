//! The status line in plain language: what the chair is doing and why it stopped, for the
//! driver (and for a screen reader, which reads the same text).

use crate::control::DockingState;
use crate::diagnose::FrameCause;
use crate::engine::links::{LiftPosition, LiftStatus};
use crate::engine::messages::DriveMode;
use crate::engine::reasons::StopReason;
use crate::geometry::Pose;

/// One sentence for the driver.
pub fn status_line(
    mode: DriveMode,
    docking: DockingState,
    estimate: Option<Pose>,
    safe_stop: Option<&StopReason>,
    lift: &LiftStatus,
    cause: Option<&FrameCause>,
) -> String {
    if let Some(why) = safe_stop {
        return why.to_string();
    }
    let distance = |pose: &Pose| (-pose.x_m).max(0.0);
    match (mode, docking, estimate) {
        (_, DockingState::Docked, _) if lift.lock_engaged => {
            docked_and_locked(lift.position).into()
        }
        (_, DockingState::Docked, _) => "Docked, but the lock has not engaged".into(),
        (_, DockingState::Undocked, _) => "Undocked at the handoff site".into(),
        (_, DockingState::Aborted(_), _) => capitalised(&docking.to_string()),
        (DriveMode::Dock, DockingState::BackingOff, _) => {
            "Backing off to try the docking again".into()
        }
        (DriveMode::Dock | DriveMode::Undock, _, None) => match cause {
            Some(cause) => format!("Fiducials lost: chair stopped. {}", cause.sentence()),
            None => "Fiducials lost: chair stopped".into(),
        },
        (DriveMode::Dock, DockingState::PathFollowing, Some(pose)) => format!(
            "Chair found {:.2} m behind the lift, docking",
            distance(&pose)
        ),
        (DriveMode::Dock, DockingState::Recovery(_), Some(_)) => {
            format!("Chair off the docking line, {}", docking)
        }
        (DriveMode::Undock, _, Some(pose)) => {
            format!("Undocking: {:.2} m behind the lift", distance(&pose))
        }
        (DriveMode::Dock, _, Some(_)) => "Chair found, starting to dock".into(),
        (DriveMode::Manual, _, Some(pose)) => format!(
            "Manual driving: chair {:.2} m behind the lift",
            distance(&pose)
        ),
        (DriveMode::Manual, _, None) => "Manual driving: chair not in view".into(),
        (DriveMode::Stopped, _, Some(pose)) => {
            format!("Stopped: chair {:.2} m behind the lift", distance(&pose))
        }
        (DriveMode::Stopped, _, None) => "Stopped: chair not in view".into(),
    }
}

/// What moves (or may move next) once the chair is docked and locked on the lift.
fn docked_and_locked(lift: LiftPosition) -> &'static str {
    match lift {
        LiftPosition::AtGround => "Docked and locked: the lift may be raised",
        LiftPosition::Raising => "The lift is rising with the chair locked on it",
        LiftPosition::AtFloor => "Lift at the vehicle floor with the chair: it may be stowed",
        LiftPosition::Stowing => "The lift is stowing the chair into the vehicle",
        LiftPosition::Stowed => "The chair is stowed in the vehicle",
        LiftPosition::Lowering => "The lift is lowering with the chair locked on it",
        LiftPosition::Deploying => "The lift is deploying with the chair locked on it",
        LiftPosition::Halted => "Docked and locked, but the lift has halted",
        LiftPosition::Unknown => "Docked and locked, but the lift is not reporting",
    }
}

fn capitalised(text: &str) -> String {
    let mut chars = text.chars();
    chars.next().map_or_else(String::new, |first| {
        first.to_uppercase().chain(chars).collect()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lift(position: LiftPosition, lock_engaged: bool) -> LiftStatus {
        LiftStatus {
            position,
            height_fraction: 0.0,
            lock_engaged,
        }
    }

    #[test]
    fn once_docked_the_status_says_what_the_lift_is_doing() {
        let docked = |position| {
            status_line(
                DriveMode::Stopped,
                DockingState::Docked,
                None,
                None,
                &lift(position, true),
                None,
            )
        };
        assert_eq!(
            docked(LiftPosition::AtGround),
            "Docked and locked: the lift may be raised"
        );
        assert_eq!(
            docked(LiftPosition::Raising),
            "The lift is rising with the chair locked on it"
        );
        assert!(docked(LiftPosition::AtFloor).contains("may be stowed"));
    }

    #[test]
    fn a_loss_while_docking_names_the_diagnosed_cause_and_its_hint() {
        let cause = FrameCause {
            cause: crate::diagnose::Cause::TooDark,
            hint: "The scene is too dark for the fiducials (mean 9 of 255).".to_owned(),
        };
        let status = status_line(
            DriveMode::Dock,
            DockingState::PathFollowing,
            None,
            None,
            &lift(LiftPosition::AtGround, false),
            Some(&cause),
        );
        assert_eq!(
            status,
            "Fiducials lost: chair stopped. Not found (too dark): The scene is too dark for the fiducials (mean 9 of 255)."
        );
    }

    #[test]
    fn docking_and_loss_read_as_the_driver_expects() {
        let pose = Pose::new(-1.72, 0.0, 0.0);
        assert_eq!(
            status_line(
                DriveMode::Dock,
                DockingState::PathFollowing,
                Some(pose),
                None,
                &lift(LiftPosition::AtGround, false),
                None,
            ),
            "Chair found 1.72 m behind the lift, docking"
        );
        assert_eq!(
            status_line(
                DriveMode::Dock,
                DockingState::PathFollowing,
                None,
                None,
                &lift(LiftPosition::AtGround, false),
                None,
            ),
            "Fiducials lost: chair stopped"
        );
        assert_eq!(
            status_line(
                DriveMode::Stopped,
                DockingState::Docked,
                None,
                None,
                &lift(LiftPosition::AtGround, true),
                None,
            ),
            "Docked and locked: the lift may be raised"
        );
        assert_eq!(
            status_line(
                DriveMode::Dock,
                DockingState::Idle,
                None,
                Some(&StopReason::ChairLinkSilent { silent_s: 0.6 }),
                &lift(LiftPosition::AtGround, false),
                None,
            ),
            "Chair link silent for 0.6 s: chair stopped"
        );
    }
}
