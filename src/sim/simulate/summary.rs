//! The study's summary (CONTRACT.md `atrs simulate --json`): successes, false poses, failures
//! by reason code, successes per light level and the retries, all of which depend on the seed
//! alone; and, apart under `timing`, what the host measured (step times, steps over budget),
//! which depends on the host like `elapsed_s`. A [`Tally`] takes the dockings one by one, so a
//! study of any length holds only its counts and two fixed histograms, never all its runs.

use super::{DockingOutcome, DockingRun, SiteLinks};
use crate::engine::Reason;
use serde::Serialize;
use std::collections::BTreeMap;

/// Successes per light level.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LuxRow {
    pub lux_klux: f64,
    pub trials: usize,
    pub successes: usize,
}

/// Retries over all dockings.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct RetryTotals {
    /// Failed re-localisations (the fiducials lost, or not found at the start).
    pub relocalisations: u32,
    /// Back-offs to the staging pose after a failed arrival.
    pub back_offs: u32,
    /// Dockings that needed at least one retry.
    pub dockings_retried: usize,
    /// Of those, the ones that then docked.
    pub docked_after_retry: usize,
}

/// What the host measured: step times and the step budget.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StepTiming {
    /// Vision + control per tracked engine step, milliseconds (`null` without one).
    pub step_ms_median: Option<f64>,
    pub step_ms_p99: Option<f64>,
    /// Median of the localising steps (the first frame, and after a loss), milliseconds.
    pub locate_step_ms_median: Option<f64>,
    /// Steps over the engine's budget (counted, not stopped on: results depend on the seed).
    pub overruns: u64,
    /// The slowest step of any docking, milliseconds.
    pub worst_step_ms: f64,
}

/// The study's summary (CONTRACT.md fields first). Figures that do not exist (the mean
/// docking time of a study with no docking, the quantiles of no step) are `null`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SimulationSummary {
    pub trials: usize,
    pub seed: u64,
    pub elapsed_s: f64,
    pub successes: usize,
    pub reliability: f64,
    pub false_poses: usize,
    /// Failed dockings by reason code.
    pub failures: BTreeMap<&'static str, usize>,
    pub by_lux: Vec<LuxRow>,
    /// How the engine reached the chair and the lift.
    pub links: SiteLinks,
    /// Localising steps over all dockings.
    pub locate_steps: usize,
    /// Mean simulated docking time of the successes, seconds (`null` without one).
    pub mean_docking_s: Option<f64>,
    pub retries: RetryTotals,
    /// The text of each failure the engine stopped on, in trial order.
    pub safe_stops: Vec<String>,
    pub timing: StepTiming,
}

/// Width of a step-time histogram bin, milliseconds (quantiles are reported to this).
const HISTOGRAM_BIN_MS: f64 = 0.01;
/// Step times above this fall into the histogram's last bin, milliseconds.
const HISTOGRAM_TOP_MS: f64 = 1000.0;
/// Failure texts listed at most (the counts by code cover them all).
const MAX_LISTED_FAILURES: usize = 1000;

/// Step times in fixed bins: quantiles to [`HISTOGRAM_BIN_MS`] without keeping the samples.
#[derive(Debug, Clone)]
struct Histogram {
    counts: Vec<u64>,
    total: u64,
}

impl Histogram {
    fn new() -> Self {
        Self {
            counts: vec![0; (HISTOGRAM_TOP_MS / HISTOGRAM_BIN_MS) as usize + 1],
            total: 0,
        }
    }

    fn add(&mut self, ms: f64) {
        let bin = (ms.max(0.0) / HISTOGRAM_BIN_MS).floor() as usize;
        let last = self.counts.len() - 1;
        self.counts[bin.min(last)] += 1;
        self.total += 1;
    }

    /// The `q` quantile (nearest rank, the bin's centre); `None` when empty.
    fn quantile(&self, q: f64) -> Option<f64> {
        let last_rank = self.total.checked_sub(1)?;
        let rank = (last_rank as f64 * q).round() as u64;
        let mut seen = 0;
        let bin = self.counts.iter().position(|&count| {
            seen += count;
            seen > rank
        })?;
        Some((bin as f64 + 0.5) * HISTOGRAM_BIN_MS)
    }
}

/// The study's counts so far, one docking at a time, in trial order.
#[derive(Debug, Clone)]
pub struct Tally {
    trials: usize,
    successes: usize,
    false_poses: usize,
    failures: BTreeMap<&'static str, usize>,
    by_lux: Vec<LuxRow>,
    docked_time_s: f64,
    retries: RetryTotals,
    failure_texts: Vec<String>,
    track_ms: Histogram,
    locate_ms: Histogram,
    overruns: u64,
    worst_step_ms: f64,
}

impl Tally {
    /// An empty tally of a study at the light levels `lux_list`.
    pub fn new(lux_list: &[f64]) -> Self {
        Self {
            trials: 0,
            successes: 0,
            false_poses: 0,
            failures: BTreeMap::new(),
            by_lux: lux_list
                .iter()
                .map(|&lux_klux| LuxRow {
                    lux_klux,
                    trials: 0,
                    successes: 0,
                })
                .collect(),
            docked_time_s: 0.0,
            retries: RetryTotals::default(),
            failure_texts: Vec::new(),
            track_ms: Histogram::new(),
            locate_ms: Histogram::new(),
            overruns: 0,
            worst_step_ms: 0.0,
        }
    }

    /// Counts one docking.
    pub fn add(&mut self, run: &DockingRun) {
        let docked = run.outcome == DockingOutcome::Docked;
        self.trials += 1;
        self.successes += usize::from(docked);
        self.false_poses += run.false_poses;
        if let Some(row) = self.by_lux.iter_mut().find(|r| r.lux_klux == run.lux_klux) {
            row.trials += 1;
            row.successes += usize::from(docked);
        }
        match &run.outcome {
            DockingOutcome::Docked => self.docked_time_s += run.duration_s,
            DockingOutcome::Failed(failure) => {
                *self.failures.entry(failure.code()).or_insert(0) += 1;
                if self.failure_texts.len() < MAX_LISTED_FAILURES {
                    self.failure_texts.push(failure.to_string());
                }
            }
        }
        self.add_retries(run, docked);
        run.track_step_ms
            .iter()
            .for_each(|&ms| self.track_ms.add(ms));
        run.locate_step_ms
            .iter()
            .for_each(|&ms| self.locate_ms.add(ms));
        self.overruns += run.overruns.count;
        self.worst_step_ms = self.worst_step_ms.max(run.overruns.worst_step_ms);
    }

    fn add_retries(&mut self, run: &DockingRun, docked: bool) {
        let retries = &mut self.retries;
        retries.relocalisations += run.retries.relocalisations;
        retries.back_offs += run.retries.back_offs;
        if run.retries.relocalisations + run.retries.back_offs > 0 {
            retries.dockings_retried += 1;
            retries.docked_after_retry += usize::from(docked);
        }
    }

    /// The study's document.
    pub fn summary(&self, links: SiteLinks, seed: u64, elapsed_s: f64) -> SimulationSummary {
        SimulationSummary {
            trials: self.trials,
            seed,
            elapsed_s,
            successes: self.successes,
            reliability: self.successes as f64 / self.trials.max(1) as f64,
            false_poses: self.false_poses,
            failures: self.failures.clone(),
            by_lux: self.by_lux.clone(),
            links,
            locate_steps: self.locate_ms.total as usize,
            mean_docking_s: (self.successes > 0)
                .then(|| self.docked_time_s / self.successes as f64),
            retries: self.retries,
            safe_stops: self.failure_texts.clone(),
            timing: StepTiming {
                step_ms_median: self.track_ms.quantile(0.5),
                step_ms_p99: self.track_ms.quantile(0.99),
                locate_step_ms_median: self.locate_ms.quantile(0.5),
                overruns: self.overruns,
                worst_step_ms: self.worst_step_ms,
            },
        }
    }
}

/// Tallies the runs, in order.
pub fn summarise(
    runs: &[DockingRun],
    links: SiteLinks,
    seed: u64,
    lux_list: &[f64],
    elapsed_s: f64,
) -> SimulationSummary {
    let mut tally = Tally::new(lux_list);
    runs.iter().for_each(|run| tally.add(run));
    tally.summary(links, seed, elapsed_s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_of_nothing_are_absent_not_nan() {
        let mut histogram = Histogram::new();
        assert_eq!(histogram.quantile(0.5), None);
        for ms in [1.0, 2.0, 3.0] {
            histogram.add(ms);
        }
        let near = |value: Option<f64>, expected: f64| {
            value.is_some_and(|v| (v - expected).abs() <= HISTOGRAM_BIN_MS)
        };
        assert!(near(histogram.quantile(0.5), 2.0));
        assert!(near(histogram.quantile(0.99), 3.0));
    }

    #[test]
    fn a_study_with_no_docking_reports_no_mean_time() {
        let summary = summarise(&[], SiteLinks::Simulated, 1, &[5.0], 0.0);
        let json = serde_json::to_value(&summary).unwrap();
        assert!(json["mean_docking_s"].is_null());
        assert!(json["timing"]["step_ms_median"].is_null());
    }
}
