//! The engine's outside world as traits: where frames come from, how commands reach the chair
//! and the lift, and what time it is. The simulated site implements them today; the hardware
//! (V4L2 camera, RF serial link, lift controller) slots in behind the same traits.

use crate::camera::exposure::CameraSettings;
use crate::control::Command;
use crate::vision::search::WorldRect;
use image::GrayImage;
use serde::Serialize;
use std::sync::Arc;
use strum::EnumIter;

/// Errors of the links to the outside world. Device and OS messages travel as `detail`; the
/// variant gives the stable code (`engine::reasons`).
#[derive(Debug, Clone, thiserror::Error, PartialEq, Default, EnumIter)]
pub enum LinkError {
    /// No frame could be captured.
    #[error("camera {device}: {detail}")]
    Camera { device: String, detail: String },
    /// The capture thread ended (its frame source is gone).
    #[default]
    #[error("the capture thread ended")]
    CaptureEnded,
    /// The chair link could not send.
    #[error("chair link: {detail}")]
    ChairWrite { detail: String },
    /// The lift link could not send.
    #[error("lift link: {detail}")]
    LiftWrite { detail: String },
    /// The lift controller did not acknowledge a command in time.
    #[error("the lift controller did not answer {command:?} within {timeout_ms} ms")]
    LiftNoAnswer {
        command: LiftCommand,
        timeout_ms: u64,
    },
    /// The lift controller's own interlock refused a command.
    #[error("the lift controller refused {command:?}: {refusal}")]
    LiftRefused {
        command: LiftCommand,
        refusal: LiftRefusal,
    },
}

/// Why the lift controller refused a command (its own interlock, protocol codes 1 and 2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, thiserror::Error)]
pub enum LiftRefusal {
    /// Raise or stow without the chair docked and the lock confirmed.
    #[default]
    #[error("chair not docked and locked")]
    NotLocked = 1,
    /// The command makes no sense from where the platform is.
    #[error("not from where the platform is")]
    WrongPosition = 2,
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

    /// Asks for `settings` from the next frame on (the exposure loop, `camera::exposure`);
    /// gives what the camera took, or `None` when it has no such control and keeps its own.
    fn set_camera_settings(&mut self, _settings: CameraSettings) -> Option<CameraSettings> {
        None
    }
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
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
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
    #[default]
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

/// The link to the lift controller. Nothing here waits for the controller: a command's answer
/// (accepted, refused, or none in time) arrives later through [`LiftLink::poll`], so that the
/// control loop never blocks on the lift.
pub trait LiftLink: Send {
    /// Sends a command without waiting for its answer; an error only if it could not be sent.
    fn send(&mut self, command: LiftCommand) -> Result<(), LinkError>;
    /// Reads what the controller has said since the last call, without waiting; returns the
    /// commands it refused or did not answer in time.
    fn poll(&mut self) -> Vec<LinkError>;
    /// The newest status (no I/O).
    fn status(&self) -> LiftStatus;
}

/// The engine's time base: real time for the app, as fast as possible headless.
pub trait Clock: Send {
    /// Seconds since an arbitrary origin.
    fn now_s(&self) -> f64;
    /// Waits until `time_s` (returns at once if it has passed, or in simulated time).
    fn wait_until(&mut self, time_s: f64);
}

/// Measures the engine's own work for the step budget. Apart from the [`Clock`]: in simulation
/// the clock is the simulated world's, while the work still takes the host's time; tests inject
/// a timer that says how long each step took.
pub trait StepTimer: Send {
    /// Seconds since an arbitrary origin, monotonic.
    fn now_s(&self) -> f64;
}

impl StepTimer for RealClock {
    fn now_s(&self) -> f64 {
        Clock::now_s(self)
    }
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
        let remaining = time_s - Clock::now_s(self);
        if remaining > 0.0 {
            std::thread::sleep(std::time::Duration::from_secs_f64(remaining));
        }
    }
}
