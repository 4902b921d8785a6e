//! Closed-loop dockings with vision in the loop (CONTRACT.md `atrs simulate`): the engine —
//! rendered frames, tracker, hybrid supervisor, retries — on a simulated site, from random
//! handoff poses, at several light levels. The paper simulated its controller with Gaussian
//! localisation noise only; this runs the real pipeline.
//!
//! On the simulated site a run depends on its seed alone: the world advances a period per
//! frame, and the engine counts steps over budget instead of stopping on them
//! ([`crate::engine::OverrunPolicy::Count`]), so a busy host changes the reported timings, never
//! the outcomes.

mod summary;

pub use summary::{LuxRow, RetryTotals, SimulationSummary, StepTiming, Tally, summarise};

use super::emulated::{EmulatedConfig, emulated_site};
use super::render::Renderer;
use super::sequences::random_handoff_poses;
use super::site::{SiteConfig, simulated_site};
use crate::calib::Calibration;
use crate::control::DockingState;
use crate::engine::links::{RealClock, StepTimer};
use crate::engine::reasons::Action;
use crate::engine::retries::RetryCounts;
use crate::engine::{
    DriveMode, Engine, EngineCommand, EngineConfig, Overruns, Reason, Refusal, RefusalReason,
    StopReason,
};
use crate::geometry::{Pose, wrap_angle};
use crate::vision::Mode;
use crate::vision::search::{MatchViews, ViewConfig};
use rayon::prelude::*;
use serde::Serialize;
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

/// One simulated docking.
#[derive(Debug, Clone, PartialEq)]
pub struct DockingRun {
    pub lux_klux: f64,
    pub start: Pose,
    pub outcome: DockingOutcome,
    /// Frames whose vision pose was further from the truth than the false-pose bounds.
    pub false_poses: usize,
    pub frames: usize,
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
}

impl SimulationKit {
    pub fn new(calib: &Calibration) -> Self {
        Self {
            calib: calib.clone(),
            renderer: Arc::new(Renderer::new(calib)),
            views: Arc::new(MatchViews::new(calib, ViewConfig::default())),
            engine: EngineConfig::headless(calib),
            step_timer: Arc::new(|| Box::new(RealClock::default())),
        }
    }
}

/// How the engine reaches the chair and the lift in a simulated docking.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum SiteLinks {
    /// The simulated site: links modelled in process, simulated time (fast, parallel).
    Simulated,
    /// The vehicle's serial links over pseudo-terminals to the chair and lift emulators, in
    /// real time (one docking takes as long as on the vehicle).
    Serial,
}

/// The start pose and seed of trial `index` of a study seeded `seed`.
fn trial_start(kit: &SimulationKit, seed: u64, index: usize) -> (u64, Pose) {
    let trial_seed = seed
        .wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .wrapping_add(index as u64);
    let start = random_handoff_poses(&kit.calib.site, 1, trial_seed)[0].0;
    (trial_seed, start)
}

/// Runs trial `index` of a study seeded `seed`, at `lux_klux`, over `links`.
pub fn run_docking(
    kit: &SimulationKit,
    links: SiteLinks,
    seed: u64,
    index: usize,
    lux_klux: f64,
) -> DockingRun {
    let (trial_seed, start) = trial_start(kit, seed, index);
    let mut outside = match links {
        SiteLinks::Simulated => {
            let site = SiteConfig {
                seed: trial_seed,
                lux_klux,
                chair: start,
                full_frames: false,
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
                    return DockingRun::not_started(lux_klux, start, why);
                }
            }
        }
    };
    outside.timer = (kit.step_timer)();
    let engine = Engine::with_views(&kit.calib, kit.engine, outside, kit.views.clone());
    drive_docking(engine, kit.engine.period_s, lux_klux, start)
}

impl DockingRun {
    fn not_started(lux_klux: f64, start: Pose, why: Failure) -> Self {
        Self {
            lux_klux,
            start,
            outcome: DockingOutcome::Failed(why),
            false_poses: 0,
            frames: 0,
            track_step_ms: Vec::new(),
            locate_step_ms: Vec::new(),
            duration_s: 0.0,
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
fn drive_docking(mut engine: Engine, period_s: f64, lux_klux: f64, start: Pose) -> DockingRun {
    let mut run = DockingRun::not_started(lux_klux, start, Failure::Timeout);
    if let Err(refusal) = start_docking(&mut engine) {
        run.outcome = DockingOutcome::Failed(Failure::Refused(refusal));
        return run;
    }
    let max_frames = (MAX_DOCKING_S / period_s) as usize;
    for _ in 0..max_frames {
        let telemetry = engine.step().telemetry;
        run.frames += 1;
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
        }
        if telemetry.mode == DriveMode::Stopped {
            run.outcome = match telemetry.safe_stop {
                Some(why) => DockingOutcome::Failed(Failure::Stopped(why)),
                None if telemetry.docking == DockingState::Docked
                    && telemetry.lift.lock_engaged =>
                {
                    DockingOutcome::Docked
                }
                None => DockingOutcome::Failed(Failure::Timeout),
            };
            break;
        }
    }
    run
}

/// Dockings run in parallel before they are tallied: what a study holds at once.
const TRIALS_PER_BATCH: usize = 256;

/// Runs `trials` dockings, light levels taken in turn from `lux_list`, on the current rayon
/// pool, and tallies them in trial order, a batch at a time (the tally is the same whatever the
/// thread count, and a long study holds one batch of runs at most).
pub fn run_simulation(
    kit: &SimulationKit,
    links: SiteLinks,
    trials: usize,
    seed: u64,
    lux_list: &[f64],
    progress: &(dyn Fn() + Sync),
) -> Tally {
    let mut tally = Tally::new(lux_list);
    for start in (0..trials).step_by(TRIALS_PER_BATCH) {
        let batch: Vec<DockingRun> = (start..trials.min(start + TRIALS_PER_BATCH))
            .into_par_iter()
            .map(|index| {
                let lux_klux = lux_list[index % lux_list.len()];
                let run = run_docking(kit, links, seed, index, lux_klux);
                progress();
                run
            })
            .collect();
        batch.iter().for_each(|run| tally.add(run));
    }
    tally
}
