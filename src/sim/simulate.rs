//! Closed-loop dockings with vision in the loop (CONTRACT.md `atrs simulate`): the engine —
//! rendered frames, tracker, hybrid supervisor — on a simulated site, from random handoff poses,
//! at several light levels. The paper simulated its controller with Gaussian localisation noise
//! only; this runs the real pipeline.

use super::emulated::{EmulatedConfig, emulated_site};
use super::render::Renderer;
use super::sequences::random_handoff_poses;
use super::site::{SiteConfig, simulated_site};
use crate::calib::Calibration;
use crate::control::{AbortReason, DockingState};
use crate::engine::{DriveMode, Engine, EngineCommand, EngineConfig};
use crate::geometry::{Pose, wrap_angle};
use crate::vision::Mode;
use crate::vision::search::{MatchViews, ViewConfig};
use rayon::prelude::*;
use serde::Serialize;
use std::collections::BTreeMap;
use std::sync::Arc;

/// A vision pose this far from the truth is a false pose (the failure that must not happen).
pub const FALSE_POSE_M: f64 = 0.03;
pub const FALSE_POSE_RAD: f64 = 0.0524;
/// Steps to wait, at the dock, for the lift's report of the lock (over a serial link it comes
/// with the controller's next status report, 0.1 s apart).
const LOCK_REPORT_STEPS: usize = 8;
/// The failure of a docking that an engine watchdog stopped (`DockingRun::safe_stop` says why).
pub const SAFE_STOP: &str = "stopped by a watchdog";
/// Steps the engine may take before the site is ready to dock (the lift has reported).
const MAX_READY_STEPS: usize = 30;
/// A docking not finished in this much simulated time has timed out, seconds.
const MAX_DOCKING_S: f64 = 90.0;

/// How a simulated docking ended.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum DockingOutcome {
    /// At the dock with the lock engaged.
    Docked,
    /// Failed, with the reason (a key of the `failures` table).
    Failed(String),
}

/// One simulated docking.
#[derive(Debug, Clone, PartialEq, Serialize)]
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
    pub duration_s: f64,
    /// The engine's status when a watchdog stopped the docking.
    pub safe_stop: Option<String>,
}

/// Shared, read-only parts of every run: calibration, renderer and virtual views.
pub struct SimulationKit {
    pub calib: Calibration,
    pub renderer: Arc<Renderer>,
    pub views: Arc<MatchViews>,
}

impl SimulationKit {
    pub fn new(calib: &Calibration) -> Self {
        Self {
            calib: calib.clone(),
            renderer: Arc::new(Renderer::new(calib)),
            views: Arc::new(MatchViews::new(calib, ViewConfig::default())),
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
    let outside = match links {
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
                    let why = format!("emulated site did not start: {error}");
                    return DockingRun::not_started(lux_klux, start, why);
                }
            }
        }
    };
    let config = EngineConfig {
        make_views: false,
        ..EngineConfig::for_site(&kit.calib)
    };
    let engine = Engine::with_views(&kit.calib, config, outside, kit.views.clone());
    drive_docking(engine, config.period_s, lux_klux, start)
}

impl DockingRun {
    fn not_started(lux_klux: f64, start: Pose, why: String) -> Self {
        Self {
            lux_klux,
            start,
            outcome: DockingOutcome::Failed(why),
            false_poses: 0,
            frames: 0,
            track_step_ms: Vec::new(),
            locate_step_ms: Vec::new(),
            duration_s: 0.0,
            safe_stop: None,
        }
    }
}

/// Asks the engine to dock, stepping it until it accepts, at most [`MAX_READY_STEPS`] times:
/// over real links the lift reports only after the first exchange, and docking is refused (the
/// lift is not reporting) until then. True once docking has started.
pub fn start_docking(engine: &mut Engine) -> bool {
    for _ in 0..MAX_READY_STEPS {
        engine.handle(EngineCommand::SetMode(DriveMode::Dock));
        if engine.mode() == DriveMode::Dock {
            return true;
        }
        engine.step();
    }
    false
}

/// Docks from wherever the engine's site has the chair, step by step, until docked, aborted or
/// out of time, counting false poses against the site's truth.
fn drive_docking(mut engine: Engine, period_s: f64, lux_klux: f64, start: Pose) -> DockingRun {
    let mut run = DockingRun::not_started(lux_klux, start, "timeout".into());
    if !start_docking(&mut engine) {
        run.outcome = DockingOutcome::Failed("docking refused by the interlocks".into());
        return run;
    }
    let max_frames = (MAX_DOCKING_S / period_s) as usize;
    let mut waited_for_lock = 0;
    for _ in 0..max_frames {
        let telemetry = engine.step().telemetry;
        run.frames += 1;
        run.duration_s = telemetry.time_s;
        let step_ms = telemetry.timings.vision_ms + telemetry.timings.control_ms;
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
        let unlocked_at_dock =
            telemetry.docking == DockingState::Docked && !telemetry.lift.lock_engaged;
        if unlocked_at_dock && waited_for_lock < LOCK_REPORT_STEPS {
            waited_for_lock += 1;
            continue;
        }
        if let Some(outcome) = finished(telemetry.docking, telemetry.lift.lock_engaged) {
            run.outcome = outcome;
            break;
        }
        if telemetry.mode == DriveMode::Stopped && telemetry.docking != DockingState::Docked {
            // A watchdog stopped the chair (a late frame, a silent link, an overrun).
            run.outcome = DockingOutcome::Failed(SAFE_STOP.into());
            run.safe_stop = Some(telemetry.status);
            break;
        }
    }
    run
}

fn finished(state: DockingState, lock_engaged: bool) -> Option<DockingOutcome> {
    match state {
        DockingState::Docked if lock_engaged => Some(DockingOutcome::Docked),
        DockingState::Docked => Some(DockingOutcome::Failed(
            "at the dock, lock not engaged".into(),
        )),
        DockingState::Aborted(AbortReason::LeftCorridor { .. }) => {
            Some(DockingOutcome::Failed("aborted: left the corridor".into()))
        }
        DockingState::Aborted(AbortReason::NoProgress) => {
            Some(DockingOutcome::Failed("aborted: no progress".into()))
        }
        DockingState::Aborted(AbortReason::RecoveryTimeout) => {
            Some(DockingOutcome::Failed("aborted: recovery too long".into()))
        }
        _ => None,
    }
}

/// Successes per light level.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LuxRow {
    pub lux_klux: f64,
    pub trials: usize,
    pub successes: usize,
}

/// The study's summary (CONTRACT.md fields, plus step timing).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SimulationSummary {
    /// How the engine reached the chair and the lift.
    pub links: SiteLinks,
    pub trials: usize,
    pub seed: u64,
    pub elapsed_s: f64,
    pub successes: usize,
    pub reliability: f64,
    pub false_poses: usize,
    pub failures: BTreeMap<String, usize>,
    pub by_lux: Vec<LuxRow>,
    /// Vision + control per tracked engine step, milliseconds.
    pub step_ms_median: f64,
    pub step_ms_p99: f64,
    /// Localising steps (the first frame, and after a loss): how many, and their median.
    pub locate_steps: usize,
    pub locate_step_ms_median: f64,
    /// Mean simulated docking time of the successes, seconds.
    pub mean_docking_s: f64,
    /// The engine's status of each docking a watchdog stopped.
    pub safe_stops: Vec<String>,
}

/// Runs `trials` dockings, light levels taken in turn from `lux_list`, on the current rayon pool.
pub fn run_simulation(
    kit: &SimulationKit,
    links: SiteLinks,
    trials: usize,
    seed: u64,
    lux_list: &[f64],
    progress: &(dyn Fn() + Sync),
) -> Vec<DockingRun> {
    (0..trials)
        .into_par_iter()
        .map(|index| {
            let run = run_docking(kit, links, seed, index, lux_list[index % lux_list.len()]);
            progress();
            run
        })
        .collect()
}

/// Tallies the runs.
pub fn summarise(
    runs: &[DockingRun],
    links: SiteLinks,
    seed: u64,
    lux_list: &[f64],
    elapsed_s: f64,
) -> SimulationSummary {
    let successes = runs
        .iter()
        .filter(|r| r.outcome == DockingOutcome::Docked)
        .count();
    let mut failures = BTreeMap::new();
    for run in runs {
        if let DockingOutcome::Failed(reason) = &run.outcome {
            *failures.entry(reason.clone()).or_insert(0) += 1;
        }
    }
    let by_lux = lux_list
        .iter()
        .map(|&lux| {
            let at: Vec<&DockingRun> = runs.iter().filter(|r| r.lux_klux == lux).collect();
            LuxRow {
                lux_klux: lux,
                trials: at.len(),
                successes: at
                    .iter()
                    .filter(|r| r.outcome == DockingOutcome::Docked)
                    .count(),
            }
        })
        .collect();
    let track_ms = sorted(runs.iter().flat_map(|r| r.track_step_ms.iter().copied()));
    let locate_ms = sorted(runs.iter().flat_map(|r| r.locate_step_ms.iter().copied()));
    let docked_time: f64 = runs
        .iter()
        .filter(|r| r.outcome == DockingOutcome::Docked)
        .map(|r| r.duration_s)
        .sum();
    SimulationSummary {
        links,
        trials: runs.len(),
        seed,
        elapsed_s,
        successes,
        reliability: successes as f64 / runs.len().max(1) as f64,
        false_poses: runs.iter().map(|r| r.false_poses).sum(),
        failures,
        by_lux,
        step_ms_median: quantile(&track_ms, 0.5),
        step_ms_p99: quantile(&track_ms, 0.99),
        locate_steps: locate_ms.len(),
        locate_step_ms_median: quantile(&locate_ms, 0.5),
        mean_docking_s: docked_time / successes.max(1) as f64,
        safe_stops: runs.iter().filter_map(|r| r.safe_stop.clone()).collect(),
    }
}

fn sorted(values: impl Iterator<Item = f64>) -> Vec<f64> {
    let mut values: Vec<f64> = values.collect();
    values.sort_by(f64::total_cmp);
    values
}

/// The `q` quantile of sorted values (nearest rank); NaN when empty.
fn quantile(sorted: &[f64], q: f64) -> f64 {
    sorted
        .get(((sorted.len() as f64 - 1.0) * q).round() as usize)
        .copied()
        .unwrap_or(f64::NAN)
}
