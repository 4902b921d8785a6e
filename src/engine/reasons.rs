//! Reason codes (CONTRACT.md "Reason codes"): every stop, refusal and failure is a typed value
//! with a stable snake_case [`Reason::code`] next to its plain-language text (`Display`).
//! Nothing downstream matches on the words: tests match variants, JSON and telemetry carry the
//! code, and the UI shows the text. Each enum derives `EnumIter` so that a test can walk every
//! variant and check that it has a code and a sentence.

use super::links::{LiftCommand, LinkError};
use super::messages::DriveMode;
use crate::control::AbortReason;
use crate::vision::NotFound;
use serde::ser::SerializeStruct;
use serde::{Serialize, Serializer};
use std::fmt;
use strum::EnumIter;

/// A value with a stable reason code.
pub trait Reason: fmt::Display {
    /// The stable snake_case code (CONTRACT.md "Reason codes").
    fn code(&self) -> &'static str;
}

/// Serialises a reason as `{"code": ..., "text": ...}`, the shape every JSON output uses.
pub fn serialize_reason<R: Reason, S: Serializer>(
    reason: &R,
    serializer: S,
) -> Result<S::Ok, S::Error> {
    let mut object = serializer.serialize_struct("Reason", 2)?;
    object.serialize_field("code", reason.code())?;
    object.serialize_field("text", &reason.to_string())?;
    object.end()
}

/// Implements `Serialize` through [`serialize_reason`].
macro_rules! serialize_as_reason {
    ($($name:ty),*) => {$(
        impl Serialize for $name {
            fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
                serialize_reason(self, serializer)
            }
        }
    )*};
}

/// Lift sensors that contradict each other or the vision.
#[derive(Debug, Clone, Copy, PartialEq, EnumIter, thiserror::Error)]
pub enum LiftSensorFault {
    /// The at-ground end switch is on but the height encoder reads the platform raised.
    #[error("at-ground switch on, platform {height_percent:.0} % raised")]
    GroundSwitchRaised { height_percent: f64 },
    /// The at-floor end switch is on but the height encoder reads the platform low.
    #[error("at-floor switch on, platform only {height_percent:.0} % raised")]
    FloorSwitchLow { height_percent: f64 },
    /// The dock lock reports a chair that the vision sees away from the dock.
    #[error("dock lock engaged, chair seen {distance_m:.2} m from the dock")]
    LockedAwayFromDock { distance_m: f64 },
}

impl Default for LiftSensorFault {
    fn default() -> Self {
        Self::GroundSwitchRaised {
            height_percent: 0.0,
        }
    }
}

/// Why the engine stopped the chair by itself. Each ends in the same safe state: mode Stopped
/// and a zero command on the chair link.
#[derive(Debug, Clone, PartialEq, EnumIter, thiserror::Error)]
pub enum StopReason {
    /// The camera delivered no frame (device error or the capture thread ended).
    #[error("Camera failed ({0}): chair stopped")]
    CameraFailed(LinkError),
    /// The newest frame is older than the stale-frame limit.
    #[error("Camera frames are {late_ms:.0} ms late: chair stopped")]
    StaleFrame { late_ms: f64 },
    /// The camera delivered the same picture again (a stuck sensor or driver, or a camera
    /// covered so that every pixel clips) while the chair drove itself.
    #[error("Camera picture not changing (frozen or covered): chair stopped")]
    FrozenFrame,
    /// While the chair drove itself, the vision saw it move far less than it was commanded to
    /// (a pose that is not the chair's, or a chair that does not move): `engine::motion_watch`.
    #[error(
        "The camera does not see the chair move as driven ({seen_m:.2} m seen of {commanded_m:.2} m commanded): chair stopped. Check that the chair is the one at the handoff and free to move"
    )]
    NoMotionSeen { commanded_m: f64, seen_m: f64 },
    /// The frame does not fit the calibration (size).
    #[error("Camera image unusable ({detail}): chair stopped")]
    ImageUnusable { detail: String },
    /// One step took longer than its budget: its command would act on an old image.
    #[error("Engine overran its period ({step_ms:.0} ms): chair stopped")]
    Overrun { step_ms: f64 },
    /// The chair has not been heard for longer than the link's limit.
    #[error("Chair link silent for {silent_s:.1} s: chair stopped")]
    ChairLinkSilent { silent_s: f64 },
    /// A command could not be written to the chair link.
    #[error("Chair link failed ({0}): chair stopped")]
    ChairLinkFailed(LinkError),
    /// The lift controller has not reported for longer than its timeout.
    #[error("Lift controller not reporting: chair stopped")]
    LiftNotReporting,
    /// The lift's sensors contradict each other: chair and lift stopped.
    #[error("Lift sensors disagree: {0}: everything stopped")]
    LiftSensors(LiftSensorFault),
    /// The fiducials stayed lost through every re-localisation the engine may try.
    #[error(
        "Chair lost from view after {tries} tries: drive the chair into the marked area with \
         Manual, then press Dock"
    )]
    FiducialsLost { tries: u32 },
    /// The chair was never found at the start of a docking.
    #[error(
        "Chair not found after {tries} tries: drive the chair into the marked area with \
         Manual, then press Dock"
    )]
    ChairNotFound { tries: u32 },
    /// The chair reached the dock but the lock did not engage, after backing off and trying again.
    #[error(
        "The lock did not engage after {tries} tries: drive the chair back with Manual, then \
         press Dock"
    )]
    LockNotEngaged { tries: u32 },
    /// The supervisor aborted, after backing off and trying again where that can help.
    #[error("Docking {0}: drive the chair back with Manual, then press Dock")]
    DockingAborted(AbortReason),
}

impl Reason for StopReason {
    fn code(&self) -> &'static str {
        match self {
            Self::CameraFailed(_) => "camera_failed",
            Self::StaleFrame { .. } => "stale_frame",
            Self::FrozenFrame => "frozen_frame",
            Self::NoMotionSeen { .. } => "vision_sees_no_motion",
            Self::ImageUnusable { .. } => "image_unusable",
            Self::Overrun { .. } => "overrun",
            Self::ChairLinkSilent { .. } => "chair_link_silent",
            Self::ChairLinkFailed(_) => "chair_link_failed",
            Self::LiftNotReporting => "lift_not_reporting",
            Self::LiftSensors(_) => "lift_sensors_disagree",
            Self::FiducialsLost { .. } => "fiducials_lost",
            Self::ChairNotFound { .. } => "chair_not_found",
            Self::LockNotEngaged { .. } => "lock_not_engaged",
            Self::DockingAborted(reason) => reason.code(),
        }
    }
}

impl Reason for AbortReason {
    fn code(&self) -> &'static str {
        match self {
            Self::LeftCorridor { .. } => "left_corridor",
            Self::NoProgress => "no_progress",
            Self::RecoveryTimeout => "recovery_timeout",
        }
    }
}

/// What a refused command asked for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Action {
    Mode(DriveMode),
    Lift(LiftCommand),
    /// A simulation control.
    Simulation,
    /// Switching to another calibration.
    Calibration,
}

impl fmt::Display for Action {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Mode(mode) => write!(f, "{mode:?}"),
            Self::Lift(command) => write!(f, "Lift {}", lift_verb(*command)),
            Self::Simulation => write!(f, "Simulation"),
            Self::Calibration => write!(f, "Calibration"),
        }
    }
}

fn lift_verb(command: LiftCommand) -> &'static str {
    match command {
        LiftCommand::Deploy => "deploy",
        LiftCommand::Stow => "stow",
        LiftCommand::Raise => "raise",
        LiftCommand::Lower => "lower",
        LiftCommand::Stop => "stop",
    }
}

/// Why a command is not allowed now (the interlocks, or the lift controller's own answer).
#[derive(Debug, Clone, PartialEq, Default, EnumIter, thiserror::Error)]
pub enum RefusalReason {
    #[default]
    #[error("the lift controller is not reporting")]
    LiftNotReporting,
    #[error("the chair is moving: stop it first")]
    ChairMoving,
    #[error("the lift is already deployed")]
    LiftAlreadyDeployed,
    #[error("the chair is not docked and locked on the lift")]
    NotDockedAndLocked,
    #[error("the lift is not at the ground")]
    LiftNotAtGround,
    #[error("raise the lift to the vehicle floor first")]
    LiftNotAtFloor,
    #[error("the lift is not raised")]
    LiftNotRaised,
    #[error("the chair is already docked")]
    AlreadyDocked,
    #[error("deploy the lift to the ground first")]
    LiftNotDeployed,
    #[error("the chair is not docked")]
    NotDocked,
    #[error("lower the lift to the ground first")]
    LiftNotLowered,
    #[error("the chair is locked on a raised lift")]
    LockedOnRaisedLift,
    #[error("simulation controls do nothing on the vehicle")]
    NotSimulated,
    /// The drift check found the camera moved since it was calibrated.
    #[error(
        "the camera has moved about {drift_px:.0} px since it was calibrated: recalibrate on \
         the Calibration screen. Manual still works"
    )]
    CalibrationDrift { drift_px: f64 },
    /// The lift link or controller answered the command with an error.
    #[error("{0}")]
    Link(LinkError),
}

impl Reason for RefusalReason {
    fn code(&self) -> &'static str {
        match self {
            Self::LiftNotReporting => "lift_not_reporting",
            Self::ChairMoving => "chair_moving",
            Self::LiftAlreadyDeployed => "lift_already_deployed",
            Self::NotDockedAndLocked => "lift_not_docked",
            Self::LiftNotAtGround => "lift_not_at_ground",
            Self::LiftNotAtFloor => "lift_not_at_floor",
            Self::LiftNotRaised => "lift_not_raised",
            Self::AlreadyDocked => "already_docked",
            Self::LiftNotDeployed => "lift_not_deployed",
            Self::NotDocked => "not_docked",
            Self::LiftNotLowered => "lift_not_lowered",
            Self::LockedOnRaisedLift => "locked_on_raised_lift",
            Self::NotSimulated => "not_simulated",
            Self::CalibrationDrift { .. } => "calibration_drift",
            Self::Link(error) => error.code(),
        }
    }
}

/// A refused command: what it asked for and why not.
#[derive(Debug, Clone, PartialEq)]
pub struct Refusal {
    pub action: Action,
    pub reason: RefusalReason,
}

impl Refusal {
    pub fn new(action: Action, reason: RefusalReason) -> Self {
        Self { action, reason }
    }
}

impl fmt::Display for Refusal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.action, self.reason)
    }
}

impl Reason for Refusal {
    fn code(&self) -> &'static str {
        self.reason.code()
    }
}

impl Reason for LinkError {
    fn code(&self) -> &'static str {
        match self {
            Self::Camera { .. } => "camera_failed",
            Self::CaptureEnded => "capture_ended",
            Self::ChairWrite { .. } => "chair_link_failed",
            Self::LiftWrite { .. } => "lift_link_failed",
            Self::LiftNoAnswer { .. } => "lift_no_answer",
            Self::LiftRefused { .. } => "lift_refused",
        }
    }
}

impl Reason for NotFound {
    fn code(&self) -> &'static str {
        match self {
            Self::NoCandidate { .. } => "no_candidate",
            Self::NoValidPair { .. } => "no_valid_pair",
            Self::TrackScoreLow { .. } => "track_score_low",
            Self::TrackWashedOut { .. } => "track_washed_out",
            Self::TrackPairDistance { .. } => "track_pair_distance",
            Self::TrackUnlike { .. } => "track_unlike",
            Self::TrackCompressed { .. } => "track_compressed",
        }
    }
}

serialize_as_reason!(StopReason, Refusal, LinkError, AbortReason, NotFound);

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeSet;
    use strum::IntoEnumIterator;

    fn is_snake_case(code: &str) -> bool {
        !code.is_empty()
            && code
                .chars()
                .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
            && !code.starts_with('_')
            && !code.ends_with('_')
    }

    /// Every variant of every reason enum, nested enums walked too.
    fn every_reason() -> Vec<Box<dyn Reason>> {
        let mut all: Vec<Box<dyn Reason>> = Vec::new();
        for stop in StopReason::iter() {
            match stop {
                StopReason::CameraFailed(_) | StopReason::ChairLinkFailed(_) => {
                    for error in LinkError::iter() {
                        all.push(Box::new(match &stop {
                            StopReason::CameraFailed(_) => StopReason::CameraFailed(error),
                            _ => StopReason::ChairLinkFailed(error),
                        }));
                    }
                }
                StopReason::LiftSensors(_) => {
                    all.extend(
                        LiftSensorFault::iter()
                            .map(|f| Box::new(StopReason::LiftSensors(f)) as Box<dyn Reason>),
                    );
                }
                StopReason::DockingAborted(_) => {
                    all.extend(
                        AbortReason::iter()
                            .map(|a| Box::new(StopReason::DockingAborted(a)) as Box<dyn Reason>),
                    );
                }
                other => all.push(Box::new(other)),
            }
        }
        for reason in RefusalReason::iter() {
            let reasons: Vec<RefusalReason> = match reason {
                RefusalReason::Link(_) => LinkError::iter().map(RefusalReason::Link).collect(),
                other => vec![other],
            };
            for reason in reasons {
                for action in [
                    Action::Mode(DriveMode::Dock),
                    Action::Lift(LiftCommand::Raise),
                    Action::Simulation,
                ] {
                    all.push(Box::new(Refusal::new(action, reason.clone())));
                }
            }
        }
        all.extend(LinkError::iter().map(|e| Box::new(e) as Box<dyn Reason>));
        all.extend(AbortReason::iter().map(|a| Box::new(a) as Box<dyn Reason>));
        all.extend(NotFound::iter().map(|n| Box::new(n) as Box<dyn Reason>));
        all
    }

    #[test]
    fn every_reason_has_a_snake_case_code_and_a_sentence() {
        let all = every_reason();
        assert!(all.len() > 40, "walked {} reasons", all.len());
        for reason in &all {
            let code = reason.code();
            assert!(is_snake_case(code), "code {code:?}");
            let text = reason.to_string();
            assert!(
                text.split_whitespace().count() >= 2,
                "{code}: text {text:?} is not a sentence"
            );
        }
    }

    #[test]
    fn stop_and_refusal_codes_are_distinct_per_variant() {
        let stops: BTreeSet<&str> = StopReason::iter()
            .filter(|s| !matches!(s, StopReason::DockingAborted(_)))
            .map(|s| s.code())
            .collect();
        assert_eq!(stops.len(), StopReason::iter().count() - 1);
        let refusals: BTreeSet<&str> = RefusalReason::iter()
            .filter(|r| !matches!(r, RefusalReason::Link(_)))
            .map(|r| r.code())
            .collect();
        assert_eq!(refusals.len(), RefusalReason::iter().count() - 1);
    }

    #[test]
    fn reasons_serialise_as_code_and_text() {
        let refusal = Refusal::new(
            Action::Lift(LiftCommand::Raise),
            RefusalReason::NotDockedAndLocked,
        );
        let json = serde_json::to_value(&refusal).unwrap();
        assert_eq!(json["code"], "lift_not_docked");
        assert_eq!(
            json["text"],
            "Lift raise: the chair is not docked and locked on the lift"
        );
        let stop = serde_json::to_value(StopReason::StaleFrame { late_ms: 200.0 }).unwrap();
        assert_eq!(stop["code"], "stale_frame");
        assert_eq!(stop["text"], "Camera frames are 200 ms late: chair stopped");
    }
}
