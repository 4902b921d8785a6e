//! The engine: one `step` per camera period — capture, vision (locate / track), supervisor or
//! joystick, chair link — and `handle` for commands. A plain struct with injected frame source,
//! links and clock, so that the app's thread, the headless simulation and the tests run it alike.
//! Every failure ends in a defined safe stop: a zero command to the chair and a plain status.

use super::interlocks::{
    InterlockInputs, Permissions, lift_refusal, lift_sensor_fault, mode_refusal,
};
use super::links::{ChairCommand, ChairLink, Clock, FrameSource, LiftLink};
use super::links::{LiftCommand, LiftPosition};
use super::messages::{DriveMode, EngineCommand, SimCommand, StageTimings, Telemetry, Views};
use super::status::status_line;
use crate::calib::Calibration;
use crate::camera::{PlaneGrid, WarpLut};
use crate::control::{
    ChairLimits, Command, DockingState, PathFollower, SpeedProfile, Supervisor, SupervisorConfig,
};
use crate::geometry::Pose;
use crate::vision::search::{MatchViews, ViewConfig};
use crate::vision::{DetectConfig, TrackConfig, Tracker, Vision};
use std::sync::Arc;
use std::time::Instant;

/// The simulated site's own controls, present only in simulation.
pub trait SiteControl: Send {
    fn apply(&mut self, command: SimCommand);
    fn true_pose(&self) -> Option<Pose>;
    fn lux_klux(&self) -> f64;
}

/// The engine's outside world.
pub struct Outside {
    pub source: Box<dyn FrameSource>,
    pub chair: Box<dyn ChairLink>,
    pub lift: Box<dyn LiftLink>,
    pub clock: Box<dyn Clock>,
    pub site: Option<Box<dyn SiteControl>>,
}

/// Engine parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EngineConfig {
    /// The camera and control period (15 Hz).
    pub period_s: f64,
    pub supervisor: SupervisorConfig,
    /// A joystick command older than this stops the chair (dead man), seconds.
    pub teleop_timeout_s: f64,
    /// A frame older than this many periods is stale: the chair stops.
    pub stale_frame_periods: f64,
    /// Chair not heard for this long: the chair stops, seconds.
    pub link_silent_s: f64,
    /// Vision and control together may take this long; an overrun stops the chair (its command
    /// would act on an old image), seconds.
    pub max_step_s: f64,
    /// Scale of the overhead view sent to the UI, metres per pixel.
    pub overview_metres_per_px: f64,
    /// Build the UI's images each step (off for headless runs).
    pub make_views: bool,
}

/// Every this many predicted steps one point of the displayed path ahead.
const PATH_AHEAD_EVERY: usize = 5;

/// The docking controller the engine runs: the hybrid supervisor around PD kp = 2.0,
/// kd = 2 sqrt(2) at the paper's 0.3 m/s (README: 100 % in the Monte Carlo study).
pub const ENGINE_KP: f64 = 2.0;

impl EngineConfig {
    pub fn for_site(calib: &Calibration) -> Self {
        let follower = PathFollower::new(
            ENGINE_KP,
            2.0 * ENGINE_KP.sqrt(),
            SpeedProfile::constant(ChairLimits::default().max_speed_mps),
        );
        Self {
            period_s: 1.0 / 15.0,
            supervisor: SupervisorConfig::for_site(&calib.site, follower),
            teleop_timeout_s: 0.5,
            stale_frame_periods: 2.0,
            link_silent_s: 0.5,
            max_step_s: 1.0 / 15.0,
            overview_metres_per_px: 0.01,
            make_views: true,
        }
    }
}

/// What one step produced.
#[derive(Debug, Clone)]
pub struct StepOutput {
    pub telemetry: Telemetry,
    pub views: Option<Views>,
}

/// The docking engine.
pub struct Engine {
    config: EngineConfig,
    outside: Outside,
    tracker: Tracker,
    supervisor: Supervisor,
    /// The UI's overhead view (only when the engine makes views).
    overview: Option<WarpLut>,
    mode: DriveMode,
    teleop: Command,
    teleop_at_s: f64,
    sequence: u32,
    refusal: Option<String>,
    /// Why the engine last stopped the chair by itself (watchdog, failure).
    safe_stop: Option<String>,
    views_sequence: u64,
}

impl Engine {
    /// Builds the engine and, before anything else, sends the chair a stop (no motion at
    /// switch-on).
    pub fn new(calib: &Calibration, config: EngineConfig, outside: Outside) -> Self {
        let views = Arc::new(MatchViews::new(calib, ViewConfig::default()));
        Self::with_views(calib, config, outside, views)
    }

    /// [`Self::new`] sharing already built virtual views (they take ~0.1 s to build).
    pub fn with_views(
        calib: &Calibration,
        config: EngineConfig,
        mut outside: Outside,
        views: Arc<MatchViews>,
    ) -> Self {
        let stop = ChairCommand {
            command: Command::STOP,
            sequence: 0,
        };
        let first_stop = outside
            .chair
            .send(stop)
            .err()
            .map(|e| format!("Chair link failed at start ({e})"));
        let vision = Vision::with_views(views, calib, DetectConfig::default());
        let views = vision.views();
        let fine = views.fine_grid();
        let scale = config.overview_metres_per_px;
        let grid = PlaneGrid::covering(
            [fine.origin_x_m, fine.origin_y_m],
            fine.world_of(fine.width_px as f64, fine.height_px as f64),
            scale,
            fine.plane_z_m,
        );
        let overview = config
            .make_views
            .then(|| WarpLut::build(&views.camera, grid));
        Self {
            tracker: Tracker::new(vision, TrackConfig::default()),
            supervisor: Supervisor::new(config.supervisor),
            overview,
            config,
            outside,
            mode: DriveMode::Stopped,
            teleop: Command::STOP,
            teleop_at_s: f64::NEG_INFINITY,
            sequence: 0,
            refusal: None,
            safe_stop: first_stop,
            views_sequence: 0,
        }
    }

    pub fn mode(&self) -> DriveMode {
        self.mode
    }

    pub fn docking_state(&self) -> DockingState {
        self.supervisor.state()
    }

    fn interlock_inputs(&self) -> InterlockInputs {
        InterlockInputs {
            mode: self.mode,
            docking: self.supervisor.state(),
            lift: self.outside.lift.status(),
        }
    }

    /// Applies a command; returns false for `Shutdown`.
    pub fn handle(&mut self, command: EngineCommand) -> bool {
        self.refusal = None;
        match command {
            EngineCommand::SetMode(mode) => self.set_mode(mode),
            EngineCommand::Teleop(command) => {
                self.teleop = command.limited(&self.config.supervisor.limits);
                self.teleop_at_s = self.outside.clock.now_s();
            }
            EngineCommand::Stop => self.stop_now(None),
            EngineCommand::Lift(command) => match lift_refusal(command, &self.interlock_inputs()) {
                Some(reason) => self.refusal = Some(reason),
                None => {
                    if let Err(error) = self.outside.lift.send(command) {
                        self.refusal = Some(error.to_string());
                    }
                }
            },
            EngineCommand::Sim(command) => match self.outside.site.as_mut() {
                Some(site) => {
                    site.apply(command);
                    if matches!(
                        command,
                        SimCommand::PlaceChair(_) | SimCommand::PlaceChairAtRandom
                    ) {
                        self.tracker.reset();
                    }
                }
                None => self.refusal = Some("Simulation controls do nothing on the vehicle".into()),
            },
            EngineCommand::Shutdown => {
                self.stop_now(None);
                return false;
            }
        }
        true
    }

    fn set_mode(&mut self, mode: DriveMode) {
        if let Some(reason) = mode_refusal(mode, &self.interlock_inputs()) {
            self.refusal = Some(reason);
            return;
        }
        self.safe_stop = None;
        self.mode = mode;
        self.teleop = Command::STOP;
        match mode {
            DriveMode::Dock => self.supervisor.start_docking(),
            DriveMode::Undock => self.supervisor.start_undocking(),
            DriveMode::Manual => self.supervisor.stop(),
            DriveMode::Stopped => self.hold_supervisor(),
        }
    }

    /// Stops the supervisor but keeps a completed docking known (the lift interlock needs it).
    fn hold_supervisor(&mut self) {
        if self.supervisor.state() != DockingState::Docked {
            self.supervisor.stop();
        }
    }

    /// Stops the chair at once: mode Stopped and a zero command sent now, not at the next step.
    fn stop_now(&mut self, why: Option<String>) {
        self.mode = DriveMode::Stopped;
        self.teleop = Command::STOP;
        self.hold_supervisor();
        self.send(Command::STOP);
        if why.is_some() {
            self.safe_stop = why;
        }
    }

    fn send(&mut self, command: Command) {
        self.sequence = self.sequence.wrapping_add(1);
        if let Err(error) = self.outside.chair.send(ChairCommand {
            command,
            sequence: self.sequence,
        }) {
            self.mode = DriveMode::Stopped;
            self.safe_stop = Some(format!("Chair link failed ({error}): chair stopped"));
        }
    }

    /// One camera period.
    pub fn step(&mut self) -> StepOutput {
        let started = Instant::now();
        let frame = match self.outside.source.next_frame() {
            Ok(frame) => frame,
            Err(error) => {
                self.stop_now(Some(format!("Camera failed ({error}): chair stopped")));
                return self.output(None, None, StageTimings::default(), Command::STOP);
            }
        };
        let capture_ms = started.elapsed().as_secs_f64() * 1e3;
        let age_s = self.outside.clock.now_s() - frame.timestamp_s;
        if age_s > self.config.stale_frame_periods * self.config.period_s {
            let why = format!(
                "Camera frames are {:.0} ms late: chair stopped",
                age_s * 1e3
            );
            return self.stopped_output(&frame.image, capture_ms, why);
        }
        let vision_started = Instant::now();
        let report = match self.tracker.step(&frame.image) {
            Ok(report) => report,
            Err(error) => {
                let why = format!("Camera image unusable ({error}): chair stopped");
                return self.stopped_output(&frame.image, capture_ms, why);
            }
        };
        if !self.config.make_views {
            let windows = self.tracker.next_search_windows();
            self.outside
                .source
                .regions_of_interest(windows.as_ref().map(|w| &w[..]));
        }
        let vision_ms = vision_started.elapsed().as_secs_f64() * 1e3;
        let control_started = Instant::now();
        let estimate = report.outcome.as_ref().ok().map(|found| found.pose);
        let processing_s = vision_started.elapsed().as_secs_f64();
        let command = if processing_s > self.config.max_step_s {
            self.stop_now(Some(format!(
                "Engine overran its period ({:.0} ms): chair stopped",
                processing_s * 1e3
            )));
            Command::STOP
        } else {
            self.control(estimate)
        };
        self.send(command);
        let _ = self.outside.chair.receive();
        let timings = StageTimings {
            capture_ms,
            vision_ms,
            control_ms: control_started.elapsed().as_secs_f64() * 1e3,
        };
        self.output(Some(&frame.image), Some(report), timings, command)
    }

    /// Stops the chair for `why` and reports the frame that caused it.
    fn stopped_output(
        &mut self,
        image: &Arc<image::GrayImage>,
        capture_ms: f64,
        why: String,
    ) -> StepOutput {
        self.stop_now(Some(why));
        let timings = StageTimings {
            capture_ms,
            ..Default::default()
        };
        self.output(Some(image), None, timings, Command::STOP)
    }

    /// The command of this period, with the watchdogs applied.
    fn control(&mut self, estimate: Option<Pose>) -> Command {
        if let Some(fault) = lift_sensor_fault(&self.outside.lift.status(), estimate) {
            let _ = self.outside.lift.send(LiftCommand::Stop);
            self.stop_now(Some(format!("{fault}: everything stopped")));
            return Command::STOP;
        }
        if self.mode != DriveMode::Stopped
            && self.outside.lift.status().position == LiftPosition::Unknown
        {
            self.stop_now(Some("Lift controller not reporting: chair stopped".into()));
            return Command::STOP;
        }
        let silent_s = self.outside.chair.health().silent_s;
        if self.mode != DriveMode::Stopped && silent_s > self.config.link_silent_s {
            self.stop_now(Some(format!(
                "Chair link silent for {silent_s:.1} s: chair stopped"
            )));
            return Command::STOP;
        }
        if self.mode == DriveMode::Dock && self.outside.lift.status().lock_engaged {
            self.supervisor.lock_confirmed();
        }
        let command = match self.mode {
            DriveMode::Stopped => Command::STOP,
            DriveMode::Manual
                if self.outside.clock.now_s() - self.teleop_at_s > self.config.teleop_timeout_s =>
            {
                Command::STOP
            }
            DriveMode::Manual => self.teleop,
            DriveMode::Dock | DriveMode::Undock => {
                self.supervisor.step(estimate, self.config.period_s)
            }
        };
        if matches!(
            self.supervisor.state(),
            DockingState::Docked | DockingState::Undocked | DockingState::Aborted(_)
        ) && matches!(self.mode, DriveMode::Dock | DriveMode::Undock)
        {
            self.mode = DriveMode::Stopped;
        }
        command.limited(&self.config.supervisor.limits)
    }

    /// The follower's predicted path while docking, thinned for display.
    fn path_ahead(&self, estimate: Option<Pose>) -> Vec<[f64; 2]> {
        match (self.mode, self.supervisor.state(), estimate) {
            (DriveMode::Dock, DockingState::PathFollowing, Some(pose))
                if self.config.make_views =>
            {
                self.supervisor
                    .predicted_path(&pose)
                    .iter()
                    .step_by(PATH_AHEAD_EVERY)
                    .map(|p| [p.x_m, p.y_m])
                    .collect()
            }
            _ => Vec::new(),
        }
    }

    fn output(
        &mut self,
        image: Option<&Arc<image::GrayImage>>,
        report: Option<crate::vision::FrameReport>,
        timings: StageTimings,
        command: Command,
    ) -> StepOutput {
        let inputs = self.interlock_inputs();
        let permissions = Permissions::evaluate(&inputs);
        let found = report
            .as_ref()
            .and_then(|r| r.outcome.as_ref().ok().copied());
        let telemetry = Telemetry {
            time_s: self.outside.clock.now_s(),
            mode: self.mode,
            docking: self.supervisor.state(),
            estimate: found.map(|f| f.pose),
            true_pose: self.outside.site.as_ref().and_then(|s| s.true_pose()),
            vision_mode: report.as_ref().map(|r| r.mode),
            detections: found.map(|f| f.fiducials.to_vec()).unwrap_or_default(),
            not_found: report
                .as_ref()
                .and_then(|r| r.outcome.as_ref().err().map(ToString::to_string)),
            predicted_xy_m: report.as_ref().and_then(|r| r.predicted_xy_m),
            search_windows: self
                .tracker
                .next_search_windows()
                .map(|w| w.to_vec())
                .unwrap_or_default(),
            path_ahead: self.path_ahead(found.map(|f| f.pose)),
            command,
            link: self.outside.chair.health(),
            lift: inputs.lift,
            refusal: self.refusal.clone(),
            timings,
            status: status_line(
                self.mode,
                self.supervisor.state(),
                found.map(|f| f.pose),
                self.safe_stop.as_deref(),
                inputs.lift.lock_engaged,
            ),
            lux_klux: self.outside.site.as_ref().map(|s| s.lux_klux()),
            permissions,
        };
        let views = match (&self.overview, image) {
            (Some(overview), Some(raw)) => {
                self.views_sequence += 1;
                Some(Views {
                    raw: raw.clone(),
                    overview: Arc::new(overview.warp_to_image(raw)),
                    overview_grid: *overview.grid(),
                    sequence: self.views_sequence,
                })
            }
            _ => None,
        };
        StepOutput { telemetry, views }
    }
}
