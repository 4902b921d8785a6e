//! The status line in plain language: what the chair is doing and why it stopped, for the
//! driver (and for a screen reader, which reads the same text).

use crate::control::DockingState;
use crate::engine::messages::DriveMode;
use crate::engine::reasons::StopReason;
use crate::geometry::Pose;

/// One sentence for the driver.
pub fn status_line(
    mode: DriveMode,
    docking: DockingState,
    estimate: Option<Pose>,
    safe_stop: Option<&StopReason>,
    lock_engaged: bool,
) -> String {
    if let Some(why) = safe_stop {
        return why.to_string();
    }
    let distance = |pose: &Pose| (-pose.x_m).max(0.0);
    match (mode, docking, estimate) {
        (_, DockingState::Docked, _) if lock_engaged => {
            "Docked and locked: the lift may be raised".into()
        }
        (_, DockingState::Docked, _) => "Docked, but the lock has not engaged".into(),
        (_, DockingState::Undocked, _) => "Undocked at the handoff site".into(),
        (_, DockingState::Aborted(_), _) => capitalised(&docking.to_string()),
        (DriveMode::Dock, DockingState::BackingOff, _) => {
            "Backing off to try the docking again".into()
        }
        (DriveMode::Dock | DriveMode::Undock, _, None) => "Fiducials lost: chair stopped".into(),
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

fn capitalised(text: &str) -> String {
    let mut chars = text.chars();
    chars.next().map_or_else(String::new, |first| {
        first.to_uppercase().chain(chars).collect()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn docking_and_loss_read_as_the_driver_expects() {
        let pose = Pose::new(-1.72, 0.0, 0.0);
        assert_eq!(
            status_line(
                DriveMode::Dock,
                DockingState::PathFollowing,
                Some(pose),
                None,
                false
            ),
            "Chair found 1.72 m behind the lift, docking"
        );
        assert_eq!(
            status_line(
                DriveMode::Dock,
                DockingState::PathFollowing,
                None,
                None,
                false
            ),
            "Fiducials lost: chair stopped"
        );
        assert_eq!(
            status_line(DriveMode::Stopped, DockingState::Docked, None, None, true),
            "Docked and locked: the lift may be raised"
        );
        assert_eq!(
            status_line(
                DriveMode::Dock,
                DockingState::Idle,
                None,
                Some(&StopReason::ChairLinkSilent { silent_s: 0.6 }),
                false
            ),
            "Chair link silent for 0.6 s: chair stopped"
        );
    }
}
