//! The engine's threads: a thin loop around [`Engine`] on `atrs-engine`, and the frame source on
//! `atrs-capture`. The engine thread waits on commands and frames together (`select!`), and
//! takes every queued command before a frame, so that a STOP reaches the chair the moment it
//! arrives, whatever the camera is doing. Out of it: the state telemetry through a latest-value
//! slot (a slow UI sees the newest state, never an old one), events that must not be lost
//! (refusals, stops, retries) through a small queue, the newest images through a
//! [`LatestSlot`], and after each step the waker asks the UI to repaint.

use super::core::Engine;
use super::core::{EngineConfig, Outside};
use super::links::{Clock, Frame, FrameSource, LinkError, RealClock};
use super::messages::{EngineCommand, EngineEvent, LatestSlot, NewestWins, Telemetry, Views};
use super::step::StepOutput;
use crate::calib::Calibration;
use crate::camera::exposure::CameraSettings;
use crossbeam_channel::{Receiver, Sender, TrySendError, bounded, never, select};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

/// Commands queued to the engine before a sender would have to wait.
const COMMAND_QUEUE: usize = 64;
/// Events kept for the UI; past this the oldest go first (the UI drains them every frame).
const EVENT_QUEUE: usize = 256;

/// Called after every engine step; the app passes `egui::Context::request_repaint`.
pub type Waker = Arc<dyn Fn() + Send + Sync>;

/// How frames reach the engine thread.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pacing {
    /// A simulated world, one frame per engine step at the period of wall-clock time (the app on
    /// the simulated site). The world advances a period per frame, so the capture thread renders
    /// the next frame only when the engine has taken the last one.
    RealTime,
    /// A simulated world, one frame per engine step, back to back (tests, headless runs).
    AsFastAsPossible,
    /// A camera that delivers frames at its own rate (the vehicle's, the emulated site's): the
    /// capture thread reads it continuously and the engine takes the newest frame.
    ByCamera,
}

/// What keeps the engine's steps (the recorder): offered each step, it must never make the
/// engine wait.
pub trait StepSink: Send {
    fn offer(&self, output: &StepOutput);
}

/// What an engine thread runs on besides the calibration: its outside world, its parameters,
/// how its steps are paced, and what records them.
pub struct EngineSetup {
    pub outside: Outside,
    pub config: EngineConfig,
    pub pacing: Pacing,
    pub sink: Option<Box<dyn StepSink>>,
}

impl EngineSetup {
    /// Builds the engine and starts it on its threads.
    pub fn start(self, calib: &Calibration, waker: Waker) -> std::io::Result<EngineHandle> {
        let period_s = self.config.period_s;
        let engine = Engine::new(calib, self.config, self.outside);
        spawn(engine, self.pacing, period_s, waker, self.sink)
    }
}

/// The UI's side of the engine thread.
#[derive(Debug)]
pub struct EngineHandle {
    commands: Sender<EngineCommand>,
    telemetry: Receiver<Telemetry>,
    events: Receiver<EngineEvent>,
    views: Arc<LatestSlot<Views>>,
    calibration: Arc<LatestSlot<Calibration>>,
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

    /// Offers the engine a new calibration (the technician saved one); it takes it when the
    /// chair is stopped and says so in its telemetry's `calibration_id`, or refuses.
    pub fn use_calibration(&self, calib: Calibration) -> bool {
        self.calibration.put(calib);
        self.send(EngineCommand::UseCalibration)
    }

    /// The newest telemetry, if there is any the UI has not taken yet.
    pub fn latest_telemetry(&self) -> Option<Telemetry> {
        self.telemetry.try_iter().last()
    }

    /// Waits up to `timeout` for telemetry newer than the last taken (tests and headless tools).
    pub fn next_telemetry(&self, timeout: Duration) -> Option<Telemetry> {
        self.telemetry.recv_timeout(timeout).ok()
    }

    /// The events since the last call, oldest first.
    pub fn drain_events(&self) -> Vec<EngineEvent> {
        self.events.try_iter().collect()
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

/// Where the engine thread publishes.
struct Outlets {
    telemetry: NewestWins<Telemetry>,
    events: NewestWins<EngineEvent>,
    views: Arc<LatestSlot<Views>>,
    waker: Waker,
    sink: Option<Box<dyn StepSink>>,
}

impl Outlets {
    fn publish_events(&self, engine: &mut Engine) {
        for event in engine.take_events() {
            self.events.put(event);
        }
    }
}

/// The frame source's end of the capture thread, left in the engine once the source has moved.
/// The exposure loop's settings cross to the capture thread through a latest-value slot, which
/// it applies before its next frame.
struct OnCaptureThread {
    settings: Arc<LatestSlot<CameraSettings>>,
    /// Whether the source took the last settings it was given (it has the control).
    controllable: Arc<AtomicBool>,
}

impl FrameSource for OnCaptureThread {
    fn next_frame(&mut self) -> Result<Frame, LinkError> {
        Err(LinkError::CaptureEnded)
    }

    /// Queued for the capture thread; reported as taken when the source took the last ones.
    fn set_camera_settings(&mut self, settings: CameraSettings) -> Option<CameraSettings> {
        self.settings.put(settings);
        self.controllable
            .load(Ordering::Acquire)
            .then_some(settings)
    }
}

/// Starts the engine on the thread `atrs-engine` and its frame source on `atrs-capture`.
pub fn spawn(
    mut engine: Engine,
    pacing: Pacing,
    period_s: f64,
    waker: Waker,
    sink: Option<Box<dyn StepSink>>,
) -> std::io::Result<EngineHandle> {
    let (command_tx, command_rx) = bounded(COMMAND_QUEUE);
    let (telemetry, telemetry_rx) = NewestWins::bounded(1);
    let (events, events_rx) = NewestWins::bounded(EVENT_QUEUE);
    let views = Arc::new(LatestSlot::new());
    let on_capture = OnCaptureThread {
        settings: Arc::new(LatestSlot::new()),
        // The engine set the source's exposure when it was built, and saw whether it took it.
        controllable: Arc::new(AtomicBool::new(engine.camera_settings.is_some())),
    };
    let (settings, controllable) = (on_capture.settings.clone(), on_capture.controllable.clone());
    let source = engine.take_source(Box::new(on_capture));
    let calibration = engine.calibration_slot();
    let capture = Capture::spawn(source, pacing, period_s, (settings, controllable))?;
    let outlets = Outlets {
        telemetry,
        events,
        views: views.clone(),
        waker,
        sink,
    };
    let thread = std::thread::Builder::new()
        .name("atrs-engine".into())
        .spawn(move || run(engine, &command_rx, capture, &outlets))?;
    Ok(EngineHandle {
        commands: command_tx,
        telemetry: telemetry_rx,
        events: events_rx,
        views,
        calibration,
        thread: Some(thread),
    })
}

/// The engine thread's loop: commands first, then the next frame, until shutdown.
fn run(mut engine: Engine, commands: &Receiver<EngineCommand>, capture: Capture, out: &Outlets) {
    let mut frames = capture.frames.clone();
    loop {
        // Every queued command goes before a frame that arrived beside it.
        while let Ok(command) = commands.try_recv() {
            let running = engine.handle(command);
            out.publish_events(&mut engine);
            if !running {
                return;
            }
        }
        select! {
            recv(commands) -> command => {
                let running = command.is_ok_and(|command| engine.handle(command));
                if !running {
                    engine.handle(EngineCommand::Shutdown);
                    out.publish_events(&mut engine);
                    return;
                }
            }
            recv(frames) -> frame => {
                let frame = frame.unwrap_or(Err(LinkError::CaptureEnded));
                if matches!(frame, Err(LinkError::CaptureEnded)) {
                    // Stop once for it, then wait on commands alone.
                    frames = never();
                }
                let output = engine.step_with(frame, 0.0);
                capture.request_next();
                if let Some(sink) = &out.sink {
                    sink.offer(&output);
                }
                if let Some(images) = output.views {
                    out.views.put(images);
                }
                out.telemetry.put(output.telemetry);
                (out.waker)();
            }
        }
        out.publish_events(&mut engine);
    }
}

/// The capture thread's handles, held by the engine thread; dropping them ends the capture
/// thread at its next frame (a source blocked in the driver is not waited for).
struct Capture {
    frames: Receiver<Result<Frame, LinkError>>,
    /// One token a frame, when the world advances per frame ([`Pacing::RealTime`] and
    /// [`Pacing::AsFastAsPossible`]); `None` for a camera.
    requests: Option<Sender<()>>,
    running: Arc<AtomicBool>,
}

impl Capture {
    fn spawn(
        mut source: Box<dyn FrameSource>,
        pacing: Pacing,
        period_s: f64,
        (settings, controllable): (Arc<LatestSlot<CameraSettings>>, Arc<AtomicBool>),
    ) -> std::io::Result<Self> {
        let (frames, frames_rx) = NewestWins::bounded(1);
        let (requests, requests_rx) = match pacing {
            Pacing::ByCamera => (None, never()),
            Pacing::RealTime | Pacing::AsFastAsPossible => {
                let (tx, rx) = bounded(1);
                let _ = tx.try_send(());
                (Some(tx), rx)
            }
        };
        let running = Arc::new(AtomicBool::new(true));
        let still_running = running.clone();
        std::thread::Builder::new()
            .name("atrs-capture".into())
            .spawn(move || {
                let clock = RealClock::default();
                let mut due_s = 0.0;
                let on_request = pacing != Pacing::ByCamera;
                while still_running.load(Ordering::Acquire) {
                    if on_request && requests_rx.recv().is_err() {
                        return;
                    }
                    if pacing == Pacing::RealTime {
                        let mut clock = clock;
                        clock.wait_until(due_s);
                        // A consumer that fell behind is paced from now, not sent a burst.
                        due_s = (due_s + period_s).max(clock.now_s());
                    }
                    if let Some(wanted) = settings.latest() {
                        let took = source.set_camera_settings(*wanted).is_some();
                        controllable.store(took, Ordering::Release);
                    }
                    let frame = source.next_frame();
                    let failed = frame.is_err();
                    frames.put(frame);
                    if failed && !on_request {
                        // A failing camera is retried once a period, not in a busy loop.
                        std::thread::sleep(Duration::from_secs_f64(period_s));
                    }
                }
            })?;
        Ok(Self {
            frames: frames_rx,
            requests,
            running,
        })
    }

    /// The engine has taken a frame: the simulated world may render the next.
    fn request_next(&self) {
        if let Some(requests) = &self.requests {
            let _ = requests.try_send(());
        }
    }
}

impl Drop for Capture {
    fn drop(&mut self) {
        self.running.store(false, Ordering::Release);
        // Dropping `requests` (after this) wakes a capture thread waiting for its next token.
    }
}
