//! Closed-loop dockings with vision in the loop (CONTRACT.md `atrs simulate`): the engine —
//! rendered frames, tracker, hybrid supervisor, retries — on a simulated site, from random
//! handoff poses, at several light levels. The paper simulated its controller with Gaussian
//! localisation noise only; this runs the real pipeline.
//!
//! On the simulated site a run depends on its seed alone: the world advances a period per
//! frame, and the engine counts steps over budget instead of stopping on them
//! ([`crate::engine::OverrunPolicy::Count`]), so a busy host changes the reported timings, never
//! the outcomes.

mod merge;
mod recording;
mod summary;
mod timing;

pub use merge::{SimulationShard, SimulationStudy, merge_simulation, run_document};
pub use recording::{TrialRecorder, TrialRecordings};
pub use summary::{LuxRow, RetryTotals, SimulationSummary, StepTiming, Tally, TrialRecord};
pub use timing::{Histogram, StepTimes};

use super::shard::{Shard, run_in_order};
use crate::calib::Calibration;
use crate::control::Command;
use crate::control::DockingState;
use crate::engine::links::{RealClock, StepTimer};
use crate::engine::reasons::Action;
use crate::engine::retries::RetryCounts;
use crate::engine::{
    DriveMode, Engine, EngineCommand, EngineConfig, Overruns, Reason, Refusal, RefusalReason,
    StopReason,
};
use crate::geometry::{Pose, wrap_angle};
use crate::sim::bump::CameraBump;
use crate::sim::emulated::{EmulatedConfig, emulated_site};
use crate::sim::faults::Fault;
use crate::sim::render::Renderer;
use crate::sim::sequences::random_handoff_poses;
use crate::sim::site::{SiteConfig, simulated_site};
use crate::vision::Mode;
use crate::vision::search::{MatchViews, ViewConfig};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// A vision pose this far from the truth is a false pose (the failure that must not happen).
pub const FALSE_POSE_M: f64 = 0.03;
pub const FALSE_POSE_RAD: f64 = 0.0524;
/// Steps the engine may take before the site is ready to dock (the lift has reported).
const MAX_READY_STEPS: usize = 30;
/// A docking not finished in this much simulated time has timed out, seconds.
const MAX_DOCKING_S: f64 = 120.0;

/// Why a simulated docking failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Failure {
    /// The engine stopped the chair: a watchdog, or the driver asked to take over after the
    /// retries.
    #[error("{0}")]
    Stopped(StopReason),
    /// The interlocks refused docking.
    #[error("{0}")]
    Refused(Refusal),
    /// Neither docked nor stopped within the study's time limit.
    #[error("not docked within {MAX_DOCKING_S} s")]
    Timeout,
    /// The emulated site did not start (pseudo-terminals).
    #[error("the emulated site did not start: {0}")]
    SiteNotStarted(String),
}

impl Reason for Failure {
    fn code(&self) -> &'static str {
        match self {
            Self::Stopped(why) => why.code(),
            Self::Refused(refusal) => refusal.code(),
            Self::Timeout => "timeout",
            Self::SiteNotStarted(_) => "site_not_started",
        }
    }
}

/// How a simulated docking ended.
#[derive(Debug, Clone, PartialEq)]
pub enum DockingOutcome {
    /// At the dock with the lock engaged.
    Docked,
    Failed(Failure),
}

/// What a docking meets besides its start: the light, a camera knocked since calibration, the
/// chair's actuation noise and a single fault.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DockingConditions {
    pub lux_klux: f64,
    pub bump: CameraBump,
    /// Multiplicative noise on the chair's executed speed and turn rate.
    pub actuation_sigma: f64,
    /// The chair's response time to a change of command, seconds
    /// ([`crate::sim::site::SiteConfig::chair_response_time_s`]).
    pub chair_response_time_s: f64,
    pub fault: Option<Fault>,
}

impl DockingConditions {
    /// Light `lux_klux`, nothing else out of the ordinary (the site's usual actuation noise).
    pub fn at(lux_klux: f64) -> Self {
        Self {
            lux_klux,
            bump: CameraBump::default(),
            actuation_sigma: crate::sim::site::ACTUATION_SIGMA,
            chair_response_time_s: 0.0,
            fault: None,
        }
    }
}

/// One simulated docking.
#[derive(Debug, Clone, PartialEq)]
pub struct DockingRun {
    /// The trial's number in its study.
    pub trial: usize,
    pub lux_klux: f64,
    pub start: Pose,
    pub outcome: DockingOutcome,
    /// Frames whose vision pose was further from the truth than the false-pose bounds.
    pub false_poses: usize,
    /// Of those, the frames on which the engine drove the chair (a non-zero command).
    pub wrong_pose_moves: usize,
    /// The engine reported the chair docked and locked, but the lock did not truly hold it.
    pub falsely_docked: bool,
    pub frames: usize,
    /// Frames in which the vision found the chair (confirmed or not).
    pub found_frames: usize,
    /// Vision + control time of every tracked step, milliseconds.
    pub track_step_ms: Vec<f64>,
    /// Vision + control time of every localising step (start and after losses), milliseconds.
    pub locate_step_ms: Vec<f64>,
    /// Simulated time from the site's start to the docking's end, seconds.
    pub duration_s: f64,
    pub retries: RetryCounts,
    pub overruns: Overruns,
}

/// Makes the step timer of each docking's engine.
pub type TimerFactory = Arc<dyn Fn() -> Box<dyn StepTimer> + Send + Sync>;

/// Shared, read-only parts of every run: calibration, renderer, virtual views, the engine's
/// configuration, and the step timer each engine measures its budget with (the host's clock
/// unless a test injects one).
pub struct SimulationKit {
    pub calib: Calibration,
    pub renderer: Arc<Renderer>,
    pub views: Arc<MatchViews>,
    pub engine: EngineConfig,
    pub step_timer: TimerFactory,
    /// Record each trial (`atrs simulate --record DIR`).
    pub recordings: Option<TrialRecordings>,
}

impl SimulationKit {
    pub fn new(calib: &Calibration) -> Self {
        Self {
            calib: calib.clone(),
            renderer: Arc::new(Renderer::new(calib)),
            views: Arc::new(MatchViews::new(calib, ViewConfig::default())),
            engine: EngineConfig::headless(calib),
            step_timer: Arc::new(|| Box::new(RealClock::default())),
            recordings: None,
        }
    }
}

/// How the engine reaches the chair and the lift in a simulated docking.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum SiteLinks {
    /// The simulated site: links modelled in process, simulated time (fast, parallel).
    Simulated,
    /// The vehicle's serial links over pseudo-terminals to the chair and lift emulators, in
    /// real time (one docking takes as long as on the vehicle).
    Serial,
}

/// Who sets the camera's exposure in a simulated docking.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum ExposureMode {
    /// The engine's loop aimed at the fiducials (`camera::exposure`), as on the vehicle.
    #[default]
    Auto,
    /// The camera's fixed nominal exposure (white clips at 40 kLux): the loop off.
    Fixed,
}

impl ExposureMode {
    /// The engine's exposure loop for this mode.
    pub fn config(self) -> Option<crate::camera::exposure::ExposureConfig> {
        match self {
            Self::Auto => Some(crate::camera::exposure::ExposureConfig::default()),
            Self::Fixed => None,
        }
    }
}

/// The start pose and seed of trial `index` of a study seeded `seed`.
fn trial_start(kit: &SimulationKit, seed: u64, index: usize) -> (u64, Pose) {
    let trial_seed = seed
        .wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .wrapping_add(index as u64);
    let start = random_handoff_poses(&kit.calib.site, 1, trial_seed)[0].0;
    (trial_seed, start)
}

/// Runs trial `index` of a study seeded `seed`, in `conditions`, over `links` (a bump and a
/// fault only on the simulated site).
pub fn run_docking(
    kit: &SimulationKit,
    links: SiteLinks,
    seed: u64,
    index: usize,
    conditions: &DockingConditions,
) -> DockingRun {
    let lux_klux = conditions.lux_klux;
    let (trial_seed, start) = trial_start(kit, seed, index);
    let mut outside = match links {
        SiteLinks::Simulated => {
            let site = SiteConfig {
                seed: trial_seed,
                lux_klux,
                chair: start,
                full_frames: false,
                actuation_sigma: conditions.actuation_sigma,
                chair_response_time_s: conditions.chair_response_time_s,
                bump: conditions.bump,
                fault: conditions.fault,
                ..SiteConfig::at_handoff(&kit.calib)
            };
            simulated_site(&kit.calib, kit.renderer.clone(), site)
        }
        SiteLinks::Serial => {
            let site = EmulatedConfig {
                seed: trial_seed,
                lux_klux,
                chair: start,
                full_frames: false,
            };
            match emulated_site(&kit.calib, kit.renderer.clone(), site) {
                Ok(outside) => outside,
                Err(error) => {
                    let why = Failure::SiteNotStarted(error.to_string());
                    return DockingRun::not_started(index, lux_klux, start, why);
                }
            }
        }
    };
    outside.timer = (kit.step_timer)();
    let engine = Engine::with_views(&kit.calib, kit.engine, outside, kit.views.clone());
    let recorder = TrialRecorder::open(kit.recordings.as_ref(), &kit.calib, index);
    let mut run = drive_docking(engine, kit.engine.period_s, lux_klux, start, recorder);
    run.trial = index;
    run
}

impl DockingRun {
    fn not_started(trial: usize, lux_klux: f64, start: Pose, why: Failure) -> Self {
        Self::ended(trial, lux_klux, start, DockingOutcome::Failed(why), 0.0)
    }

    /// A docking that ended with `outcome` after `duration_s`, with no frames or counts
    /// recorded (one that never started, or a made-up one for a verdict's test).
    pub(crate) fn ended(
        trial: usize,
        lux_klux: f64,
        start: Pose,
        outcome: DockingOutcome,
        duration_s: f64,
    ) -> Self {
        Self {
            trial,
            lux_klux,
            start,
            outcome,
            false_poses: 0,
            wrong_pose_moves: 0,
            falsely_docked: false,
            frames: 0,
            found_frames: 0,
            track_step_ms: Vec::new(),
            locate_step_ms: Vec::new(),
            duration_s,
            retries: RetryCounts::default(),
            overruns: Overruns::default(),
        }
    }
}

/// Asks the engine to dock, stepping it until it accepts, at most [`MAX_READY_STEPS`] times:
/// over real links the lift reports only after the first exchange, and docking is refused (the
/// lift is not reporting) until then. The last refusal if it never accepted.
pub fn start_docking(engine: &mut Engine) -> Result<(), Refusal> {
    // Until the lift has reported, docking is refused for want of its report.
    let mut refusal = Refusal::new(
        Action::Mode(DriveMode::Dock),
        RefusalReason::LiftNotReporting,
    );
    for _ in 0..MAX_READY_STEPS {
        engine.handle(EngineCommand::SetMode(DriveMode::Dock));
        if engine.mode() == DriveMode::Dock {
            return Ok(());
        }
        if let Some(refused) = engine.step().telemetry.refusal {
            refusal = refused;
        }
    }
    Err(refusal)
}

/// Docks from wherever the engine's site has the chair, step by step, until docked and locked,
/// stopped (by a watchdog, or handed to the driver after the engine's retries) or out of time,
/// counting false poses against the site's truth.
fn drive_docking(
    mut engine: Engine,
    period_s: f64,
    lux_klux: f64,
    start: Pose,
    mut recorder: TrialRecorder,
) -> DockingRun {
    let mut run = DockingRun::not_started(0, lux_klux, start, Failure::Timeout);
    if let Err(refusal) = start_docking(&mut engine) {
        run.outcome = DockingOutcome::Failed(Failure::Refused(refusal));
        recorder.finish(&run.outcome);
        return run;
    }
    let max_frames = (MAX_DOCKING_S / period_s) as usize;
    for _ in 0..max_frames {
        let output = engine.step();
        recorder.step(&output);
        let telemetry = output.telemetry;
        run.frames += 1;
        run.found_frames += usize::from(telemetry.found_pose.is_some());
        run.duration_s = telemetry.time_s;
        run.retries = telemetry.retries;
        run.overruns = telemetry.overruns;
        let step_ms = telemetry.timings.step_ms;
        match telemetry.vision_mode {
            Some(Mode::Track) => run.track_step_ms.push(step_ms),
            Some(_) => run.locate_step_ms.push(step_ms),
            // A step stopped before vision ran (a late or failed frame).
            None => {}
        }
        if let (Some(estimate), Some(truth)) = (telemetry.estimate, telemetry.true_pose) {
            let off = estimate.distance_m(&truth) > FALSE_POSE_M
                || wrap_angle(estimate.theta_rad - truth.theta_rad).abs() > FALSE_POSE_RAD;
            run.false_poses += usize::from(off);
            run.wrong_pose_moves += usize::from(off && telemetry.command != Command::STOP);
        }
        if telemetry.mode == DriveMode::Stopped {
            run.outcome = match (telemetry.safe_stop, telemetry.refusal) {
                (Some(why), _) => DockingOutcome::Failed(Failure::Stopped(why)),
                (None, _)
                    if telemetry.docking == DockingState::Docked && telemetry.lift.lock_engaged =>
                {
                    run.falsely_docked = engine.true_lock_engaged() == Some(false);
                    DockingOutcome::Docked
                }
                // Refused once under way: the drift check on the first frame after Dock.
                (None, Some(refusal)) => DockingOutcome::Failed(Failure::Refused(refusal)),
                (None, None) => DockingOutcome::Failed(Failure::Timeout),
            };
            break;
        }
    }
    recorder.finish(&run.outcome);
    run
}

/// Runs shard `shard`'s dockings of `study` (light levels taken in turn from its list) on the
/// current rayon pool, and tallies them in trial order ([`run_in_order`]): the tally is the
/// same whatever the thread count. A shard's tally keeps each docking's record for merging.
pub fn run_simulation(
    kit: &SimulationKit,
    study: &SimulationStudy,
    shard: Shard,
    progress: &(dyn Fn() + Sync),
) -> Tally {
    let lux_list = &study.lux;
    let mut tally = if shard.is_whole() {
        Tally::new(lux_list)
    } else {
        Tally::keeping_records(lux_list)
    };
    let run = |index: usize| {
        let conditions = DockingConditions::at(lux_list[index % lux_list.len()]);
        run_docking(kit, study.links, study.seed, index, &conditions)
    };
    run_in_order(shard, study.trials, run, progress, |run| tally.add(&run));
    tally
}
