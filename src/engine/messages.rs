//! What crosses the engine's boundary: commands in, telemetry out (bounded channels), and the
//! newest images through a latest-value slot.

use crate::camera::PlaneGrid;
use crate::control::{Command, DockingState};
use crate::engine::links::{LiftCommand, LiftStatus, LinkHealth};
use crate::geometry::Pose;
use crate::vision::search::WorldRect;
use crate::vision::{FiducialObservation, Mode};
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
    /// End the engine thread (after stopping the chair).
    Shutdown,
}

/// Time spent per stage of one engine step, milliseconds.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct StageTimings {
    pub capture_ms: f64,
    pub vision_ms: f64,
    pub control_ms: f64,
}

/// Everything the UI shows, sent once per engine step.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Telemetry {
    pub time_s: f64,
    pub mode: DriveMode,
    pub docking: DockingState,
    /// The vision's pose, when the chair was found this frame.
    pub estimate: Option<Pose>,
    /// The simulated chair's true pose (simulation only).
    pub true_pose: Option<Pose>,
    pub vision_mode: Option<Mode>,
    pub detections: Vec<FiducialObservation>,
    /// Why the chair was not found this frame.
    pub not_found: Option<String>,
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
    pub refusal: Option<String>,
    pub timings: StageTimings,
    /// The plain-language status line.
    pub status: String,
    /// The simulated light level, when simulating.
    pub lux_klux: Option<f64>,
    /// Every button's interlock: `None` allowed, else why not.
    pub permissions: crate::engine::interlocks::Permissions,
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
