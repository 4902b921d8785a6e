//! What crosses the engine's boundary: commands in, telemetry out (bounded channels), and the
//! newest images through a latest-value slot.

use crate::camera::PlaneGrid;
use crate::control::{Command, DockingState};
use crate::engine::links::{LiftCommand, LiftStatus, LinkHealth};
use crate::engine::reasons::{Refusal, StopReason};
use crate::engine::retries::RetryCounts;
use crate::geometry::Pose;
use crate::vision::search::WorldRect;
use crate::vision::{FiducialObservation, Mode, NotFound};
use crossbeam_channel::{Receiver, Sender, TrySendError, bounded};
use image::GrayImage;
use serde::Serialize;
use std::sync::{Arc, Mutex};

/// Who drives the chair.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum DriveMode {
    /// Standing still; nothing moves until a mode is chosen.
    Stopped,
    /// The driver steers with the on-screen joystick (the paper's ATRS-Lite).
    Manual,
    /// Autonomous docking onto the lift.
    Dock,
    /// Autonomous undocking back to the handoff site.
    Undock,
}

/// Controls of the simulated site (ignored on the vehicle).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum SimCommand {
    /// Illuminance, kilolux.
    SetLight { lux_klux: f64 },
    /// Put the chair at a random pose of the handoff box (seeded).
    PlaceChairAtRandom,
    /// Put the chair at a pose.
    PlaceChair(Pose),
    /// Throw the chair off by a gross error (0.4 m sideways, 60 deg), to see recovery.
    InjectPoseError,
    /// Cut (true) or restore (false) the RF link.
    DropLink(bool),
    /// Knock the camera by this much since it was calibrated (the default puts it back).
    BumpCamera(crate::sim::bump::CameraBump),
}

/// Commands to the engine.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum EngineCommand {
    SetMode(DriveMode),
    /// Joystick: speed and turn rate in Manual mode (limited by the engine).
    Teleop(Command),
    /// Stop the chair now and hold it (any mode).
    Stop,
    Lift(LiftCommand),
    Sim(SimCommand),
    /// Use the calibration offered through [`crate::engine::EngineHandle::use_calibration`]
    /// (refused unless the chair is stopped: the vision is rebuilt from it).
    UseCalibration,
    /// End the engine thread (after stopping the chair).
    Shutdown,
}

/// Time spent per stage of one engine step, milliseconds.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct StageTimings {
    pub capture_ms: f64,
    pub vision_ms: f64,
    pub control_ms: f64,
    /// The whole step, frame in to command out: what the step budget is checked against.
    pub step_ms: f64,
}

/// Steps over the engine's budget so far (counted whether or not they stopped the chair).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct Overruns {
    pub count: u64,
    /// The slowest step so far, milliseconds.
    pub worst_step_ms: f64,
}

/// Everything the UI shows, sent once per engine step.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Telemetry {
    pub time_s: f64,
    pub mode: DriveMode,
    pub docking: DockingState,
    /// The vision's pose, when the chair was found this frame and confirmed (what the engine
    /// acts on).
    pub estimate: Option<Pose>,
    /// The pose found in this frame, confirmed or not (what a replay must reproduce).
    pub found_pose: Option<Pose>,
    /// The simulated chair's true pose (simulation only).
    pub true_pose: Option<Pose>,
    pub vision_mode: Option<Mode>,
    pub detections: Vec<FiducialObservation>,
    /// Why the chair was not found this frame.
    pub not_found: Option<NotFound>,
    /// ... and the cause the diagnosis gives, with its hint (`diagnose`).
    pub cause: Option<crate::diagnose::FrameCause>,
    /// Where the tracker searched (fiducial world positions it predicted).
    pub predicted_xy_m: Option<[[f64; 2]; 2]>,
    /// The tracker's search windows on the fiducial plane.
    pub search_windows: Vec<WorldRect>,
    /// Where the path follower would drive from here to the dock (world x, y), when docking.
    pub path_ahead: Vec<[f64; 2]>,
    /// The command sent to the chair this step.
    pub command: Command,
    pub link: LinkHealth,
    pub lift: LiftStatus,
    /// The last refused command's reason, shown until the next command.
    pub refusal: Option<Refusal>,
    /// Why the engine last stopped the chair by itself, until a mode is chosen again.
    pub safe_stop: Option<StopReason>,
    /// Retries of the current docking.
    pub retries: RetryCounts,
    pub timings: StageTimings,
    pub overruns: Overruns,
    /// The plain-language status line.
    pub status: String,
    /// The simulated light level, when simulating.
    pub lux_klux: Option<f64>,
    /// What this step's frame was taken with, as the exposure loop set it (`None`: the camera's
    /// own exposure).
    pub camera_settings: Option<crate::camera::exposure::CameraSettings>,
    /// How far the simulated camera has been knocked, when simulating.
    pub camera_bump: Option<crate::sim::bump::CameraBump>,
    /// Every button's interlock: `None` allowed, else why not.
    pub permissions: crate::engine::interlocks::Permissions,
    /// The id of the camera calibration in use ([`crate::calib::CameraCalib::id`]).
    pub calibration_id: u32,
    /// What the last drift check said.
    pub drift: crate::engine::DriftState,
    /// The id of the composite template the vision matches, when it has one.
    pub template_id: Option<u32>,
}

/// What happened that the UI must hear about even if it misses a telemetry message.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum EngineEvent {
    /// A command was refused.
    Refused(Refusal),
    /// The engine stopped the chair by itself.
    Stopped(StopReason),
    /// The docking is being tried again (a re-localisation or a back-off).
    Retrying(RetryCounts),
}

/// A bounded queue whose writer never waits: when it is full, the oldest value is dropped to
/// make room. With capacity 1 it is a latest-value slot that a reader can also wait on.
#[derive(Debug, Clone)]
pub struct NewestWins<T> {
    sender: Sender<T>,
    /// The writer's own handle on the queue, to drop the oldest value when full.
    evict: Receiver<T>,
}

impl<T> NewestWins<T> {
    /// A queue of `capacity` values and its reading end.
    pub fn bounded(capacity: usize) -> (Self, Receiver<T>) {
        let (sender, receiver) = bounded(capacity.max(1));
        let queue = Self {
            sender,
            evict: receiver.clone(),
        };
        (queue, receiver)
    }

    /// Queues `value`, dropping the oldest queued values if there is no room.
    pub fn put(&self, mut value: T) {
        loop {
            match self.sender.try_send(value) {
                Ok(()) => return,
                Err(TrySendError::Full(back)) => {
                    let _ = self.evict.try_recv();
                    value = back;
                }
                // Unreachable while `evict` lives; nothing to deliver to otherwise.
                Err(TrySendError::Disconnected(_)) => return,
            }
        }
    }
}

/// The newest images: the raw camera frame and the unwarped overhead view of the handoff area.
#[derive(Debug, Clone)]
pub struct Views {
    pub raw: Arc<GrayImage>,
    pub overview: Arc<GrayImage>,
    /// The overhead view's grid (world <-> view pixels).
    pub overview_grid: PlaneGrid,
    pub sequence: u64,
}

/// A latest-value slot: the writer replaces, the reader takes the newest; neither waits on the
/// other for more than a pointer swap.
#[derive(Debug, Default)]
pub struct LatestSlot<T> {
    value: Mutex<Option<Arc<T>>>,
}

impl<T> LatestSlot<T> {
    pub fn new() -> Self {
        Self {
            value: Mutex::new(None),
        }
    }

    pub fn put(&self, value: T) {
        let value = Arc::new(value);
        match self.value.lock() {
            Ok(mut slot) => *slot = Some(value),
            Err(poisoned) => *poisoned.into_inner() = Some(value),
        }
    }

    pub fn latest(&self) -> Option<Arc<T>> {
        match self.value.lock() {
            Ok(slot) => slot.clone(),
            Err(poisoned) => poisoned.into_inner().clone(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_full_newest_wins_queue_drops_the_oldest_value() {
        let (queue, reader) = NewestWins::bounded(2);
        for value in 1..=5 {
            queue.put(value);
        }
        assert_eq!(reader.try_iter().collect::<Vec<_>>(), vec![4, 5]);
    }

    #[test]
    fn a_latest_value_slot_keeps_only_the_newest() {
        let (slot, reader) = NewestWins::bounded(1);
        slot.put("old");
        slot.put("new");
        assert_eq!(reader.try_recv(), Ok("new"));
        assert!(reader.try_recv().is_err());
    }
}
