//! The engine thread: a thin loop around [`Engine`]. Between steps it waits on the command
//! channel, so that a STOP reaches the chair at once, not at the next period. Telemetry goes out
//! through a bounded channel with `try_send` (a slow UI loses old telemetry, never stalls the
//! engine); images through a latest-value slot; after each step the waker asks the UI to repaint.

use super::core::{Engine, EngineConfig, Outside};
use super::messages::{EngineCommand, LatestSlot, Telemetry, Views};
use crate::calib::Calibration;
use crossbeam_channel::{Receiver, RecvTimeoutError, Sender, TrySendError, bounded};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Commands queued to the engine before a sender would have to wait.
const COMMAND_QUEUE: usize = 64;
/// Telemetry messages buffered for the UI (four seconds at 15 Hz).
const TELEMETRY_QUEUE: usize = 60;

/// Called after every engine step; the app passes `egui::Context::request_repaint`.
pub type Waker = Arc<dyn Fn() + Send + Sync>;

/// How the thread paces the steps.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pacing {
    /// One step per period of wall-clock time (the app).
    RealTime,
    /// Steps back to back: headless simulation and tests, or a frame source that blocks until
    /// its next frame (a camera, the emulated site), which then paces the engine.
    AsFastAsPossible,
}

/// What an engine thread runs on besides the calibration: its outside world, its parameters and
/// how its steps are paced.
pub struct EngineSetup {
    pub outside: Outside,
    pub config: EngineConfig,
    pub pacing: Pacing,
}

impl EngineSetup {
    /// Builds the engine and starts it on its thread.
    pub fn start(self, calib: &Calibration, waker: Waker) -> std::io::Result<EngineHandle> {
        let period_s = self.config.period_s;
        let engine = Engine::new(calib, self.config, self.outside);
        spawn(engine, self.pacing, period_s, waker)
    }
}

/// The UI's side of the engine thread.
#[derive(Debug)]
pub struct EngineHandle {
    commands: Sender<EngineCommand>,
    telemetry: Receiver<Telemetry>,
    views: Arc<LatestSlot<Views>>,
    thread: Option<JoinHandle<()>>,
}

impl EngineHandle {
    /// Queues a command without waiting; false if the engine is gone or its queue is full.
    pub fn send(&self, command: EngineCommand) -> bool {
        match self.commands.try_send(command) {
            Ok(()) => true,
            Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) => false,
        }
    }

    /// All telemetry received since the last call, oldest first.
    pub fn drain_telemetry(&self) -> Vec<Telemetry> {
        self.telemetry.try_iter().collect()
    }

    /// Waits up to `timeout` for the next telemetry message (tests and headless tools).
    pub fn next_telemetry(&self, timeout: Duration) -> Option<Telemetry> {
        self.telemetry.recv_timeout(timeout).ok()
    }

    /// The newest images.
    pub fn views(&self) -> Option<Arc<Views>> {
        self.views.latest()
    }

    /// Whether the engine thread is still running.
    pub fn is_running(&self) -> bool {
        self.thread.as_ref().is_some_and(|t| !t.is_finished())
    }
}

impl Drop for EngineHandle {
    fn drop(&mut self) {
        // A full queue still ends the thread: dropping the sender disconnects it.
        let _ = self.commands.try_send(EngineCommand::Shutdown);
        let (closed, _) = bounded(1);
        drop(std::mem::replace(&mut self.commands, closed));
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

/// Starts the engine on the thread `atrs-engine`.
pub fn spawn(
    mut engine: Engine,
    pacing: Pacing,
    period_s: f64,
    waker: Waker,
) -> std::io::Result<EngineHandle> {
    let (command_tx, command_rx) = bounded(COMMAND_QUEUE);
    let (telemetry_tx, telemetry_rx) = bounded(TELEMETRY_QUEUE);
    let views = Arc::new(LatestSlot::new());
    let slot = views.clone();
    let thread = std::thread::Builder::new()
        .name("atrs-engine".into())
        .spawn(move || {
            let period = Duration::from_secs_f64(period_s);
            let mut next_step = Instant::now();
            loop {
                let output = engine.step();
                if let Some(images) = output.views {
                    slot.put(images);
                }
                if let Err(TrySendError::Disconnected(_)) = telemetry_tx.try_send(output.telemetry)
                {
                    engine.handle(EngineCommand::Shutdown);
                    return;
                }
                waker();
                next_step += period;
                if !wait_for_next_step(&mut engine, &command_rx, pacing, next_step) {
                    return;
                }
            }
        })?;
    Ok(EngineHandle {
        commands: command_tx,
        telemetry: telemetry_rx,
        views,
        thread: Some(thread),
    })
}

/// Handles commands until the next step is due; false when the engine must end.
fn wait_for_next_step(
    engine: &mut Engine,
    commands: &Receiver<EngineCommand>,
    pacing: Pacing,
    due: Instant,
) -> bool {
    loop {
        let timeout = match pacing {
            Pacing::RealTime => due.saturating_duration_since(Instant::now()),
            Pacing::AsFastAsPossible => Duration::ZERO,
        };
        match commands.recv_timeout(timeout) {
            Ok(command) => {
                if !engine.handle(command) {
                    return false;
                }
            }
            Err(RecvTimeoutError::Timeout) => return true,
            Err(RecvTimeoutError::Disconnected) => {
                engine.handle(EngineCommand::Shutdown);
                return false;
            }
        }
    }
}
