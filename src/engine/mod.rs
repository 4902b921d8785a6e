//! The docking engine (no egui here: it runs headless). [`Engine`] is a plain struct stepped
//! once per camera period; [`spawn`] runs it on a named thread that talks only through bounded
//! crossbeam channels (commands in, telemetry out), a latest-value slot for the newest images
//! and a waker that asks the UI to repaint.

mod core;
pub mod interlocks;
pub mod links;
pub mod messages;
mod status;
mod thread;

pub use core::{ENGINE_KP, Engine, EngineConfig, Outside, SiteControl, StepOutput};
pub use messages::{
    DriveMode, EngineCommand, LatestSlot, SimCommand, StageTimings, Telemetry, Views,
};
pub use thread::{EngineHandle, EngineSetup, Pacing, Waker, spawn};
