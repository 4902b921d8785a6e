//! The engine: one `step` per camera period — capture, vision (locate / track), supervisor or
//! joystick, chair link — and `handle` for commands. A plain struct with injected frame source,
//! links, clock and step timer, so that the app's thread, the headless simulation and the tests
//! run it alike. Every failure ends in a defined safe stop: a zero command to the chair, mode
//! Stopped and a typed [`StopReason`].

use super::drift_watch::DriftWatch;
use super::interlocks::{InterlockInputs, lift_refusal, mode_refusal};
use super::links::{ChairCommand, ChairLink, Clock, FrameSource, LiftLink, StepTimer};
use super::messages::{DriveMode, EngineCommand, EngineEvent, LatestSlot, Overruns, SimCommand};
use super::reasons::{Action, Refusal, RefusalReason, StopReason};
use super::retries::{Retries, RetryConfig};
use crate::calib::Calibration;
use crate::camera::exposure::{CameraSettings, ExposureConfig, ExposureControl};
use crate::camera::{PlaneGrid, WarpLut};
use crate::control::{
    ChairLimits, Command, DockingState, PathFollower, SpeedProfile, Supervisor, SupervisorConfig,
    chair_response,
};
use crate::geometry::Pose;
use crate::vision::search::{MatchViews, ViewConfig};
use crate::vision::{DetectConfig, TrackConfig, Tracker, Vision};
use std::sync::Arc;

/// The simulated site's own controls, present only in simulation.
pub trait SiteControl: Send {
    fn apply(&mut self, command: SimCommand);
    fn true_pose(&self) -> Option<Pose>;
    fn lux_klux(&self) -> f64;
    /// How far the simulated camera has been knocked since it was calibrated.
    fn camera_bump(&self) -> crate::sim::bump::CameraBump;
    /// Whether the dock lock truly holds the chair, where the site knows better than the lift's
    /// sensor (a study's judge of a docking); `None` where it does not.
    fn true_lock_engaged(&self) -> Option<bool> {
        None
    }
}

/// The engine's outside world.
pub struct Outside {
    pub source: Box<dyn FrameSource>,
    pub chair: Box<dyn ChairLink>,
    pub lift: Box<dyn LiftLink>,
    pub clock: Box<dyn Clock>,
    /// Measures each step's work against the budget.
    pub timer: Box<dyn StepTimer>,
    pub site: Option<Box<dyn SiteControl>>,
}

/// What a step over its budget does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OverrunPolicy {
    /// Stop the chair: its command would act on an old image (the app and the vehicle).
    StopChair,
    /// Count it and carry on (simulated studies, whose results must depend on the seed alone,
    /// not on how busy the host was; the overruns are reported).
    Count,
}

/// Engine parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EngineConfig {
    /// The camera and control period (15 Hz).
    pub period_s: f64,
    pub supervisor: SupervisorConfig,
    pub retries: RetryConfig,
    /// A joystick command older than this stops the chair (dead man), seconds.
    pub teleop_timeout_s: f64,
    /// A frame older than this many periods is stale: the chair stops.
    pub stale_frame_periods: f64,
    /// Chair not heard for this long: the chair stops, seconds.
    pub link_silent_s: f64,
    /// The whole step, frame in to command out, may take this long, seconds.
    pub max_step_s: f64,
    pub overrun: OverrunPolicy,
    /// Scale of the overhead view sent to the UI, metres per pixel.
    pub overview_metres_per_px: f64,
    /// Build the UI's images each step (off for headless runs).
    pub make_views: bool,
    /// The exposure loop aimed at the fiducials (`camera::exposure`); `None`: the camera keeps
    /// its own exposure.
    pub exposure: Option<ExposureConfig>,
    /// How long the chair takes to follow a change of command, seconds (a first-order lag,
    /// [`crate::control::chair_response`]; 0: at once). The turn told to the tracker and the
    /// travel the motion watch expects are the chair's expected motion, not the command's: a
    /// chair that ramps is otherwise looked for where it has not yet turned.
    pub chair_response_time_s: f64,
}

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
            retries: RetryConfig::default(),
            teleop_timeout_s: 0.5,
            stale_frame_periods: 2.0,
            link_silent_s: 0.5,
            max_step_s: 1.0 / 15.0,
            overrun: OverrunPolicy::StopChair,
            overview_metres_per_px: 0.01,
            make_views: true,
            exposure: Some(ExposureConfig::default()),
            chair_response_time_s: 0.0,
        }
    }

    /// The configuration of headless simulated studies: no views, overruns counted.
    pub fn headless(calib: &Calibration) -> Self {
        Self {
            make_views: false,
            overrun: OverrunPolicy::Count,
            ..Self::for_site(calib)
        }
    }
}

/// The overhead view reaches this far past the docked axle (+x), metres: the docked chair's
/// front and the lift platform's far edge.
const OVERVIEW_REACH_PAST_DOCK_M: f64 = 0.8;

/// The docking engine.
pub struct Engine {
    pub(super) config: EngineConfig,
    pub(super) outside: Outside,
    pub(super) tracker: Tracker,
    pub(super) supervisor: Supervisor,
    pub(super) retries: Retries,
    /// The UI's overhead view (only when the engine makes views).
    pub(super) overview: Option<WarpLut>,
    pub(super) mode: DriveMode,
    pub(super) teleop: Command,
    pub(super) teleop_at_s: f64,
    pub(super) sequence: u32,
    /// The turn commanded to the chair since the last frame the tracker stepped, radians (the
    /// covered fiducial's heading anchor follows it).
    pub(super) turn_since_frame_rad: f64,
    /// The speed and turn rate the chair is expected to have reached under the commands sent
    /// ([`EngineConfig::chair_response_time_s`]).
    pub(super) expected_velocity: Command,
    pub(super) refusal: Option<Refusal>,
    /// Why the engine last stopped the chair by itself (watchdog, failure, hand-over).
    pub(super) safe_stop: Option<StopReason>,
    pub(super) overruns: Overruns,
    /// Events since the last [`Engine::take_events`].
    pub(super) events: Vec<EngineEvent>,
    pub(super) views_sequence: u64,
    /// The id of the camera calibration the vision was built from.
    pub(super) calibration_id: u32,
    /// Where the UI offers a new calibration ([`EngineCommand::UseCalibration`]).
    pub(super) offered_calibration: Arc<LatestSlot<Calibration>>,
    /// The drift check against the calibration's reference view.
    pub(super) drift: DriftWatch,
    /// The frozen-camera watchdog.
    pub(super) frozen: super::frozen::FrozenWatch,
    /// The motion-consistency watchdog (a still pose while the chair is driven).
    pub(super) motion: super::motion_watch::MotionWatch,
    /// The vision's chair x on the last step that had an estimate, metres (the lock check).
    pub(super) previous_x_m: Option<f64>,
    /// Whether this period's estimate shows the chair held at the dock (at rest within a
    /// centimetre of it, though driven on).
    pub(super) held_at_dock: bool,
    /// Why this period's frame showed no chair, in the diagnosis's words (`diagnose`).
    pub(super) cause: Option<crate::diagnose::FrameCause>,
    pub(super) diagnosis_scratch: crate::diagnose::metrics::Scratch,
    pub(super) exposure: Option<ExposureControl>,
    /// What the camera was last set to, for the next frame (`None`: its own exposure).
    pub(super) camera_settings: Option<CameraSettings>,
    /// What the frame in hand was taken with (what telemetry and recordings report).
    pub(super) frame_settings: Option<CameraSettings>,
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
        outside: Outside,
        views: Arc<MatchViews>,
    ) -> Self {
        let vision = Vision::with_views(views, calib, DetectConfig::default());
        let overview = config
            .make_views
            .then(|| WarpLut::build(&vision.views().camera, overview_grid(&vision, &config)));
        let drift = DriftWatch::new(calib, outside.clock.now_s());
        let mut engine = Self {
            drift,
            tracker: Tracker::new(vision, TrackConfig::default()),
            supervisor: Supervisor::new(config.supervisor),
            retries: Retries::new(config.retries),
            overview,
            config,
            outside,
            mode: DriveMode::Stopped,
            teleop: Command::STOP,
            teleop_at_s: f64::NEG_INFINITY,
            sequence: 0,
            turn_since_frame_rad: 0.0,
            expected_velocity: Command::STOP,
            refusal: None,
            safe_stop: None,
            overruns: Overruns::default(),
            events: Vec::new(),
            views_sequence: 0,
            calibration_id: calib.camera.id(),
            frozen: Default::default(),
            motion: Default::default(),
            previous_x_m: None,
            held_at_dock: false,
            cause: None,
            diagnosis_scratch: crate::diagnose::metrics::Scratch::default(),
            exposure: config.exposure.map(ExposureControl::new),
            camera_settings: None,
            frame_settings: None,
            offered_calibration: Arc::new(LatestSlot::new()),
        };
        if let Err(error) = engine.outside.chair.send(ChairCommand {
            command: Command::STOP,
            sequence: 0,
        }) {
            engine.record_stop(StopReason::ChairLinkFailed(error));
        }
        // The first frame is taken with the loop's start, not whatever the camera last had.
        if let Some(start) = engine.exposure.as_ref().map(ExposureControl::settings) {
            engine.camera_settings = engine.outside.source.set_camera_settings(start);
        }
        engine
    }

    pub fn mode(&self) -> DriveMode {
        self.mode
    }

    /// Whether the dock lock truly holds the chair, on a site that knows
    /// ([`SiteControl::true_lock_engaged`]).
    pub fn true_lock_engaged(&self) -> Option<bool> {
        self.outside.site.as_ref()?.true_lock_engaged()
    }

    pub fn docking_state(&self) -> DockingState {
        self.supervisor.state()
    }

    /// Why the engine last stopped the chair by itself, if it did.
    pub fn safe_stop(&self) -> Option<&StopReason> {
        self.safe_stop.as_ref()
    }

    /// The events since the last call, oldest first.
    pub fn take_events(&mut self) -> Vec<EngineEvent> {
        std::mem::take(&mut self.events)
    }

    /// Replaces the frame source (the engine thread moves it onto the capture thread).
    pub fn take_source(&mut self, replacement: Box<dyn FrameSource>) -> Box<dyn FrameSource> {
        std::mem::replace(&mut self.outside.source, replacement)
    }

    pub(super) fn interlock_inputs(&self) -> InterlockInputs {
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
                Some(refusal) => self.refuse(refusal),
                None => {
                    if let Err(error) = self.outside.lift.send(command) {
                        let refusal =
                            Refusal::new(Action::Lift(command), RefusalReason::Link(error));
                        self.refuse(refusal);
                    }
                }
            },
            EngineCommand::Sim(command) => self.simulate(command),
            EngineCommand::UseCalibration => {
                if let Some(calib) = self.offered_calibration.latest() {
                    self.use_calibration(&calib);
                }
            }
            EngineCommand::Shutdown => {
                self.stop_now(None);
                return false;
            }
        }
        true
    }

    /// Rebuilds the vision from `calib` (a technician's new calibration), only while the chair
    /// is stopped: a docking never changes its camera model half way.
    pub fn use_calibration(&mut self, calib: &Calibration) {
        if self.mode != DriveMode::Stopped {
            self.refuse(Refusal::new(
                Action::Calibration,
                RefusalReason::ChairMoving,
            ));
            return;
        }
        let views = Arc::new(MatchViews::new(calib, ViewConfig::default()));
        let vision = Vision::with_views(views, calib, DetectConfig::default());
        self.overview = self
            .config
            .make_views
            .then(|| WarpLut::build(&vision.views().camera, overview_grid(&vision, &self.config)));
        self.tracker = Tracker::new(vision, TrackConfig::default());
        self.calibration_id = calib.camera.id();
        self.drift = DriftWatch::new(calib, self.outside.clock.now_s());
        log::info!("now using calibration {:08x}", self.calibration_id);
    }

    /// The slot through which a new calibration is offered (the engine's handle writes it).
    pub fn calibration_slot(&self) -> Arc<LatestSlot<Calibration>> {
        self.offered_calibration.clone()
    }

    fn simulate(&mut self, command: SimCommand) {
        let Some(site) = self.outside.site.as_mut() else {
            self.refuse(Refusal::new(
                Action::Simulation,
                RefusalReason::NotSimulated,
            ));
            return;
        };
        site.apply(command);
        if matches!(
            command,
            SimCommand::PlaceChair(_) | SimCommand::PlaceChairAtRandom
        ) {
            self.tracker.reset();
            // A chair carried off the dock is docked no more: Dock must be allowed again, and the
            // status must not say it is on the lift.
            if self.supervisor.state() == DockingState::Docked {
                self.supervisor.stop();
            }
        }
    }

    pub(super) fn refuse(&mut self, refusal: Refusal) {
        self.events.push(EngineEvent::Refused(refusal.clone()));
        self.refusal = Some(refusal);
    }

    fn set_mode(&mut self, mode: DriveMode) {
        if let Some(refusal) = mode_refusal(mode, &self.interlock_inputs()) {
            self.refuse(refusal);
            return;
        }
        self.safe_stop = None;
        self.mode = mode;
        self.teleop = Command::STOP;
        match mode {
            DriveMode::Dock => {
                self.retries.start();
                self.supervisor.start_docking();
                self.request_drift_check();
            }
            DriveMode::Undock => {
                self.retries.start();
                self.supervisor.start_undocking();
            }
            DriveMode::Manual => self.supervisor.stop(),
            DriveMode::Stopped => self.hold_supervisor(),
        }
    }

    /// Asks for the drift check on the next frame, which must then be whole (headless runs
    /// otherwise read only the tracker's windows).
    fn request_drift_check(&mut self) {
        self.drift.request();
        if !self.config.make_views {
            self.outside.source.regions_of_interest(None);
        }
    }

    /// Stops the supervisor but keeps a completed docking known (the lift interlock needs it).
    fn hold_supervisor(&mut self) {
        if self.supervisor.state() != DockingState::Docked {
            self.supervisor.stop();
        }
    }

    /// Stops the chair at once: mode Stopped and a zero command sent now, not at the next step.
    pub(super) fn stop_now(&mut self, why: Option<StopReason>) {
        self.mode = DriveMode::Stopped;
        self.teleop = Command::STOP;
        self.hold_supervisor();
        self.send(Command::STOP);
        if let Some(why) = why {
            self.record_stop(why);
        }
    }

    fn record_stop(&mut self, why: StopReason) {
        self.events.push(EngineEvent::Stopped(why.clone()));
        self.safe_stop = Some(why);
    }

    /// The chair's expected speed and turn rate over the period after `command` is sent.
    pub(super) fn expected_after(&self, command: Command) -> Command {
        chair_response(
            self.expected_velocity,
            command,
            self.config.period_s,
            self.config.chair_response_time_s,
        )
    }

    pub(super) fn send(&mut self, command: Command) {
        self.sequence = self.sequence.wrapping_add(1);
        self.expected_velocity = self.expected_after(command);
        self.turn_since_frame_rad += self.expected_velocity.turn_rate_radps * self.config.period_s;
        if let Err(error) = self.outside.chair.send(ChairCommand {
            command,
            sequence: self.sequence,
        }) {
            self.mode = DriveMode::Stopped;
            self.record_stop(StopReason::ChairLinkFailed(error));
        }
    }
}

/// The overhead view's grid: the fine matching view's extent at the configured scale.
fn overview_grid(vision: &Vision, config: &EngineConfig) -> PlaneGrid {
    let fine = vision.views().fine_grid();
    let far = fine.world_of(fine.width_px as f64, fine.height_px as f64);
    PlaneGrid::covering(
        [fine.origin_x_m.min(far[0]), fine.origin_y_m.min(far[1])],
        // On to the platform's far end, so that a docked chair shows whole.
        [
            far[0].max(fine.origin_x_m).max(OVERVIEW_REACH_PAST_DOCK_M),
            far[1].max(fine.origin_y_m),
        ],
        config.overview_metres_per_px,
        fine.plane_z_m,
    )
}
