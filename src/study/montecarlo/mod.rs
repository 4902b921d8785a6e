//! The controller-only Monte Carlo study (PAPER_NOTES, "Results to reproduce", Figs. 9-10):
//! kinematics, noise and limits, no images. Each trial draws from its own generator, seeded from
//! (study seed, trial), so results are identical whatever the thread count.

mod merge;
mod plots;
mod tally;
mod trial;

use super::shard::Shard;
use crate::calib::SiteCalib;
use crate::control::ChairLimits;
pub use crate::plots::PlotError;
pub use merge::{
    MonteCarloDocument, MonteCarloShard, MonteCarloStudy, merge_montecarlo, run_document,
};
pub use plots::write_plots;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
pub use tally::RowTally;
pub use trial::{TrialDraws, TrialOutcome, TrialResult, run_rows, run_trial, run_trial_with};

/// Trials per unit of parallel work (and per progress tick), each run on every row.
const TRIALS_PER_CHUNK: usize = 100;
/// Two-sided 95 % normal quantile for the Wilson interval.
const Z_95: f64 = 1.959_963_984_540_054;
/// The docking-time percentile reported.
const P95: f64 = 0.95;
/// Deepest estimate latency the study simulates, frames.
pub const MAX_LATENCY_FRAMES: usize = 8;

/// Which controller a row runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum ControllerKind {
    /// Proportional only (kd = 0): oscillates about the axis, as the paper says.
    P,
    /// The paper's critically damped PD path follower at constant speed.
    Pd,
    /// The hybrid supervisor: PD with a speed profile, predictive recovery and aborts.
    Hybrid,
}

/// How the hybrid supervisor's recovery brings a chair onto the docking line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum RecoveryKind {
    /// A planned S-curve, forwards or backwards; on the spot only when none fits.
    Curve,
    /// Always the paper's turn on the spot, drive across, turn back.
    Spot,
}

/// Zero-mean Gaussian noise on the localisation estimate and on the executed command.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NoiseModel {
    pub position_sigma_m: f64,
    pub heading_sigma_rad: f64,
    /// Multiplicative: the chair executes `command * (1 + N(0, sigma))`, per component.
    pub actuation_sigma: f64,
    /// Frames between the image and the command that uses its estimate.
    pub latency_frames: usize,
}

/// Named noise levels (the paper gives no sigmas).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum NoisePreset {
    /// No noise at all: the deterministic dynamics.
    None,
    /// The default: 1 cm and 1 deg of localisation noise, 5 % actuation noise.
    Paper,
    /// This project's measured vision (tests/: median 1-2 mm), with a frame of latency.
    Vision,
    /// A bad day: 2 cm, 3 deg, 10 % actuation, two frames late.
    Harsh,
}

impl NoisePreset {
    pub fn model(self) -> NoiseModel {
        let (position_sigma_m, heading_deg, actuation_sigma, latency_frames) = match self {
            Self::None => (0.0, 0.0, 0.0, 0),
            Self::Paper => (0.01, 1.0, 0.05, 0),
            Self::Vision => (0.003, 0.3, 0.05, 1),
            Self::Harsh => (0.02, 3.0, 0.10, 2),
        };
        NoiseModel {
            position_sigma_m,
            heading_sigma_rad: f64::to_radians(heading_deg),
            actuation_sigma,
            latency_frames,
        }
    }
}

/// Where trials start: x and y uniform in the box, heading Gaussian about 0.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StartBox {
    pub x_m: [f64; 2],
    pub y_m: [f64; 2],
    pub heading_sigma_rad: f64,
}

impl Default for StartBox {
    /// The paper's: the 1 m square about the handoff pose, heading ~ N(0, 0.1 rad).
    fn default() -> Self {
        Self {
            x_m: [-2.3, -1.3],
            y_m: [-0.5, 0.5],
            heading_sigma_rad: 0.1,
        }
    }
}

/// One gain set of the sweep.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Gains {
    pub kp: f64,
    pub kd: f64,
}

/// The study's configuration; defaults are the paper's.
#[derive(Debug, Clone, PartialEq)]
pub struct StudyConfig {
    pub trials: usize,
    pub seed: u64,
    pub controller: ControllerKind,
    /// The hybrid controller's recovery (ignored by the others).
    pub recovery: RecoveryKind,
    pub gains: Vec<Gains>,
    pub noise: NoiseModel,
    pub start_box: StartBox,
    pub speed_mps: f64,
    pub rate_hz: f64,
    pub limits: ChairLimits,
    /// A trial that has not reached x = 0 by then has timed out, seconds.
    pub max_time_s: f64,
    pub site: SiteCalib,
}

impl StudyConfig {
    /// The paper's study: 25,000 trials per gain, kp 0.1:2.0:0.1 with kd = 2 sqrt(kp).
    pub fn paper(site: &SiteCalib) -> Self {
        let gains = (1..=20)
            .map(|i| i as f64 / 10.0)
            .map(|kp| Gains {
                kp,
                kd: 2.0 * f64::sqrt(kp),
            })
            .collect();
        Self {
            trials: 25_000,
            seed: 1,
            controller: ControllerKind::Pd,
            recovery: RecoveryKind::Curve,
            gains,
            noise: NoisePreset::Paper.model(),
            start_box: StartBox::default(),
            speed_mps: 0.3,
            rate_hz: 15.0,
            limits: ChairLimits::default(),
            max_time_s: 60.0,
            site: site.clone(),
        }
    }
}

/// Failure counts by cause.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Failures {
    /// Reached x = 0 outside the lateral tolerance.
    pub lateral: usize,
    /// Reached x = 0 laterally fine but with too large a heading error.
    pub heading: usize,
    /// Did not reach x = 0 in time.
    pub timeout: usize,
    /// Stopped by the hybrid supervisor (corridor, progress, recovery timeout).
    pub aborted: usize,
}

/// One row of the results (CONTRACT.md `rows` entries).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Row {
    pub controller: ControllerKind,
    pub kp: f64,
    pub kd: f64,
    pub trials: usize,
    pub successes: usize,
    pub reliability: f64,
    pub ci95: [f64; 2],
    pub failures: Failures,
    /// Trials in which the hybrid supervisor ran its recovery mode.
    pub recoveries: usize,
    /// Trials in which the chair turned on the spot (the paper's recovery).
    pub spot_turns: usize,
    /// Mean simulated time of the successful trials, seconds (`null` without one).
    pub mean_time_s: Option<f64>,
    /// 95th percentile of the successful trials' times, seconds (`null` without one).
    pub p95_time_s: Option<f64>,
    /// Mean time the successful trials' starts would take in a straight line to x = 0 at the
    /// study's speed, seconds: the yardstick for `mean_time_s`.
    pub mean_straight_time_s: Option<f64>,
}

/// The Wilson score interval at 95 % for `successes` of `trials`.
pub fn wilson_interval(successes: usize, trials: usize) -> [f64; 2] {
    if trials == 0 {
        return [0.0, 1.0];
    }
    let n = trials as f64;
    let p = successes as f64 / n;
    let z2 = Z_95 * Z_95;
    let denominator = 1.0 + z2 / n;
    let centre = (p + z2 / (2.0 * n)) / denominator;
    let half = Z_95 * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt() / denominator;
    [(centre - half).max(0.0), (centre + half).min(1.0)]
}

/// Runs every row on the current rayon pool; `progress(trials_done)` is called per chunk.
pub fn run_study(config: &StudyConfig, progress: &(dyn Fn(usize) + Sync)) -> Vec<Row> {
    let tallies = run_tallies(config, Shard::WHOLE, progress);
    rows(&MonteCarloStudy::of(config), &tallies)
}

/// Runs shard `shard`'s trials of every row on the current rayon pool, and tallies each row;
/// `progress(trials_done)` is called per chunk. A unit of work is a chunk of trials, each run
/// on every row in lockstep, so a trial's draws are made once (see [`TrialDraws`], [`run_rows`]).
pub fn run_tallies(
    config: &StudyConfig,
    shard: Shard,
    progress: &(dyn Fn(usize) + Sync),
) -> Vec<RowTally> {
    let rows = config.gains.len();
    let mine: Vec<usize> = shard.trials(config.trials).collect();
    let chunks: Vec<Vec<RowTally>> = mine
        .par_chunks(TRIALS_PER_CHUNK)
        .map(|chunk| {
            let mut tallies = vec![RowTally::default(); rows];
            for &trial in chunk {
                run_rows(config, &mut TrialDraws::new(config, trial), &mut tallies);
            }
            progress(chunk.len() * rows);
            tallies
        })
        .collect();
    (0..rows)
        .map(|row| {
            let parts = chunks.iter().map(|tallies| &tallies[row]);
            parts.fold(RowTally::default(), |acc, t| acc.merge(t))
        })
        .collect()
}

/// The study's rows from each row's tally.
pub fn rows(config: &MonteCarloStudy, tallies: &[RowTally]) -> Vec<Row> {
    let gains = config.gains.iter().zip(tallies);
    gains
        .map(|(gains, tally)| Row {
            controller: config.controller,
            kp: gains.kp,
            kd: gains.kd,
            trials: tally.trials,
            successes: tally.successes,
            reliability: tally.successes as f64 / tally.trials.max(1) as f64,
            ci95: wilson_interval(tally.successes, tally.trials),
            failures: tally.failures,
            recoveries: tally.recoveries,
            spot_turns: tally.spot_turns,
            mean_time_s: tally.mean_time_s(config.rate_hz),
            p95_time_s: tally.success_time_quantile_s(P95, config.rate_hz),
            mean_straight_time_s: tally.mean_straight_time_s(config.speed_mps),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_interval_matches_known_values() {
        let [lo, hi] = wilson_interval(20_213, 25_000);
        assert!(
            (lo - 0.8036).abs() < 1e-3 && (hi - 0.8134).abs() < 1e-3,
            "{lo} {hi}"
        );
        let [lo, hi] = wilson_interval(10, 10);
        assert!((hi - 1.0).abs() < 1e-12 && lo > 0.69 && lo < 0.73);
    }
}
