//! The docking engine (no egui here: it runs headless). [`Engine`] is a plain struct stepped
//! once per camera period; [`spawn`] runs it on a named thread that talks only through bounded
//! crossbeam channels (commands in; newest telemetry, events and images out) and a waker that
//! asks the UI to repaint, with the frame source on a capture thread of its own.

mod core;
mod drift_watch;
mod exposure;
mod frozen;
pub mod interlocks;
pub mod links;
pub mod messages;
mod motion_watch;
pub mod reasons;
pub mod retries;
mod status;
mod step;
mod thread;

pub use core::{ENGINE_KP, Engine, EngineConfig, Outside, OverrunPolicy, SiteControl};
pub use drift_watch::{DriftState, IDLE_RECHECK_S};
pub use messages::{
    DriveMode, EngineCommand, EngineEvent, LatestSlot, NewestWins, Overruns, SimCommand,
    StageTimings, Telemetry, Views,
};
pub use reasons::{Reason, Refusal, RefusalReason, StopReason};
pub use step::StepOutput;
pub use thread::{EngineHandle, EngineSetup, Pacing, StepSink, Waker, spawn};
