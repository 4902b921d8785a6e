//! A row's counts: what a row of the study reports, as integer sums over its trials (times in
//! control steps, start distances in micrometres). Integer sums do not depend on the order they
//! are taken in, so chunks run on any thread, and shards run on any machine, add up to exactly
//! the unsharded row.

use super::{Failures, TrialOutcome, TrialResult};
use serde::{Deserialize, Serialize};

/// Micrometres a metre: the start distances' fixed point.
const UM_PER_M: f64 = 1e6;

/// One row's counts over some of its trials.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RowTally {
    pub trials: usize,
    pub successes: usize,
    pub failures: Failures,
    pub recoveries: usize,
    pub spot_turns: usize,
    /// Control steps of the successful trials, summed.
    pub success_steps_total: u64,
    /// The successful trials' start distances to x = 0, summed, micrometres.
    pub straight_distance_um: u64,
    /// Successful trials by their number of control steps (exact percentiles).
    pub success_steps: Vec<usize>,
}

impl RowTally {
    /// Counts one trial.
    pub fn add(&mut self, trial: &TrialResult) {
        self.trials += 1;
        self.recoveries += usize::from(trial.recovered);
        self.spot_turns += usize::from(trial.turned_on_the_spot);
        match trial.outcome {
            TrialOutcome::Success => self.add_success(trial),
            TrialOutcome::Lateral => self.failures.lateral += 1,
            TrialOutcome::Heading => self.failures.heading += 1,
            TrialOutcome::Timeout => self.failures.timeout += 1,
            TrialOutcome::Aborted => self.failures.aborted += 1,
        }
    }

    fn add_success(&mut self, trial: &TrialResult) {
        self.successes += 1;
        self.success_steps_total += trial.steps as u64;
        self.straight_distance_um += (-trial.start.x_m * UM_PER_M).round().max(0.0) as u64;
        if self.success_steps.len() <= trial.steps {
            self.success_steps.resize(trial.steps + 1, 0);
        }
        self.success_steps[trial.steps] += 1;
    }

    /// Adds another part of the row's trials.
    pub fn merge(mut self, other: &Self) -> Self {
        self.trials += other.trials;
        self.successes += other.successes;
        self.failures.lateral += other.failures.lateral;
        self.failures.heading += other.failures.heading;
        self.failures.timeout += other.failures.timeout;
        self.failures.aborted += other.failures.aborted;
        self.recoveries += other.recoveries;
        self.spot_turns += other.spot_turns;
        self.success_steps_total += other.success_steps_total;
        self.straight_distance_um += other.straight_distance_um;
        if self.success_steps.len() < other.success_steps.len() {
            self.success_steps.resize(other.success_steps.len(), 0);
        }
        for (mine, theirs) in self.success_steps.iter_mut().zip(&other.success_steps) {
            *mine += theirs;
        }
        self
    }

    /// The smallest time within which `fraction` of the successes docked, seconds.
    pub fn success_time_quantile_s(&self, fraction: f64, rate_hz: f64) -> Option<f64> {
        let needed = (fraction * self.successes as f64).ceil() as usize;
        let mut seen = 0;
        self.success_steps
            .iter()
            .enumerate()
            .find_map(|(steps, count)| {
                seen += count;
                (*count > 0 && seen >= needed).then(|| steps as f64 / rate_hz)
            })
    }

    /// Mean time of the successes, seconds.
    pub fn mean_time_s(&self, rate_hz: f64) -> Option<f64> {
        let steps = self.success_steps_total as f64;
        (self.successes > 0).then(|| steps / rate_hz / self.successes as f64)
    }

    /// Mean time the successes' starts take in a straight line to x = 0 at `speed_mps`.
    pub fn mean_straight_time_s(&self, speed_mps: f64) -> Option<f64> {
        let distance_m = self.straight_distance_um as f64 / UM_PER_M;
        (self.successes > 0).then(|| distance_m / speed_mps / self.successes as f64)
    }
}
