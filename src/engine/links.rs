//! The engine's outside world as traits: where frames come from, how commands reach the chair
//! and the lift, and what time it is. The simulated site implements them today; the hardware
//! (V4L2 camera, RF serial link, lift controller) slots in behind the same traits.

use crate::control::Command;
use crate::vision::search::WorldRect;
use image::GrayImage;
use serde::Serialize;
use std::sync::Arc;

/// Errors of the links to the outside world.
#[derive(Debug, Clone, thiserror::Error, PartialEq)]
pub enum LinkError {
    /// No frame could be captured.
    #[error("camera: {0}")]
    Camera(String),
    /// The chair link could not send.
    #[error("chair link: {0}")]
    Chair(String),
    /// The lift controller could not be reached.
    #[error("lift: {0}")]
    Lift(String),
}

/// One captured frame and when it was exposed.
#[derive(Debug, Clone)]
pub struct Frame {
    pub image: Arc<GrayImage>,
    pub timestamp_s: f64,
}

/// A source of camera frames.
pub trait FrameSource: Send {
    /// Blocks until the next frame is available.
    fn next_frame(&mut self) -> Result<Frame, LinkError>;

    /// Tells the source which regions of the fiducial plane the next frame will be read in
    /// (`None`: all of it). A camera ignores this; the simulated camera renders only there.
    fn regions_of_interest(&mut self, _regions: Option<&[WorldRect]>) {}
}

/// What the vehicle tells the chair each control period.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ChairCommand {
    pub command: Command,
    /// The vehicle's sequence number of this command.
    pub sequence: u32,
}

/// The chair's side of the link, as last heard.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct ChairStatus {
    /// Speed and turn rate the chair is executing.
    pub executing: Command,
    /// The last command sequence number the chair acknowledged.
    pub acknowledged: u32,
}

/// Link health, for the UI and the watchdogs.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct LinkHealth {
    /// Fraction of the recent commands that were not acknowledged.
    pub loss_fraction: f64,
    /// Time since the chair was last heard, seconds.
    pub silent_s: f64,
    pub connected: bool,
}

/// The link to the chair.
pub trait ChairLink: Send {
    fn send(&mut self, command: ChairCommand) -> Result<(), LinkError>;
    /// The chair's latest status, if it has been heard since the last call.
    fn receive(&mut self) -> Option<ChairStatus>;
    fn health(&self) -> LinkHealth;
}

/// Lift platform commands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum LiftCommand {
    /// Unfold the platform and lower it to the ground (ready for docking).
    Deploy,
    /// Fold the platform into the vehicle (from the raised position).
    Stow,
    /// Lift the platform from the ground to the vehicle floor.
    Raise,
    /// Lower the platform from the vehicle floor to the ground.
    Lower,
    /// Halt the platform where it is.
    Stop,
}

/// Where the lift platform is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum LiftPosition {
    Stowed,
    Deploying,
    AtGround,
    Raising,
    AtFloor,
    Lowering,
    Stowing,
    /// Halted between positions.
    Halted,
    /// The controller has not reported (yet, or for longer than its link's timeout).
    Unknown,
}

/// The lift's sensors.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LiftStatus {
    pub position: LiftPosition,
    /// Travel between ground (0) and vehicle floor (1).
    pub height_fraction: f64,
    /// The dock lock holds the chair's plough.
    pub lock_engaged: bool,
}

impl LiftStatus {
    /// What the vehicle knows of a lift it has not heard from: nothing, and no lock.
    pub const UNKNOWN: Self = Self {
        position: LiftPosition::Unknown,
        height_fraction: 0.0,
        lock_engaged: false,
    };
}

/// The link to the lift controller.
pub trait LiftLink: Send {
    fn send(&mut self, command: LiftCommand) -> Result<(), LinkError>;
    fn status(&self) -> LiftStatus;
}

/// The engine's time base: real time for the app, as fast as possible headless.
pub trait Clock: Send {
    /// Seconds since an arbitrary origin.
    fn now_s(&self) -> f64;
    /// Waits until `time_s` (returns at once if it has passed, or in simulated time).
    fn wait_until(&mut self, time_s: f64);
}

/// Wall-clock time. Copies share their origin, so a frame source can stamp frames in the
/// engine's time.
#[derive(Debug, Clone, Copy)]
pub struct RealClock {
    origin: std::time::Instant,
}

impl Default for RealClock {
    fn default() -> Self {
        Self {
            origin: std::time::Instant::now(),
        }
    }
}

impl Clock for RealClock {
    fn now_s(&self) -> f64 {
        self.origin.elapsed().as_secs_f64()
    }

    fn wait_until(&mut self, time_s: f64) {
        let remaining = time_s - self.now_s();
        if remaining > 0.0 {
            std::thread::sleep(std::time::Duration::from_secs_f64(remaining));
        }
    }
}
