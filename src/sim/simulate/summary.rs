//! The study's summary (CONTRACT.md `atrs simulate --json`): successes, false poses, failures
//! by reason code, successes per light level and the retries, all of which depend on the seed
//! alone; and, apart under `timing`, what the host measured (step times, steps over budget),
//! which depends on the host like `elapsed_s`.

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

/// The study's summary (CONTRACT.md fields first).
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

/// Tallies the runs.
pub fn summarise(
    runs: &[DockingRun],
    links: SiteLinks,
    seed: u64,
    lux_list: &[f64],
    elapsed_s: f64,
) -> SimulationSummary {
    let docked = |run: &&DockingRun| run.outcome == DockingOutcome::Docked;
    let successes = runs.iter().filter(docked).count();
    let mut failures = BTreeMap::new();
    let mut safe_stops = Vec::new();
    for run in runs {
        if let DockingOutcome::Failed(failure) = &run.outcome {
            *failures.entry(failure.code()).or_insert(0) += 1;
            safe_stops.push(failure.to_string());
        }
    }
    let by_lux = lux_list
        .iter()
        .map(|&lux| {
            let at: Vec<&DockingRun> = runs.iter().filter(|r| r.lux_klux == lux).collect();
            LuxRow {
                lux_klux: lux,
                trials: at.len(),
                successes: at.iter().copied().filter(docked).count(),
            }
        })
        .collect();
    let docked_time_s: f64 = runs.iter().filter(docked).map(|r| r.duration_s).sum();
    let locate_steps = runs.iter().map(|r| r.locate_step_ms.len()).sum();
    SimulationSummary {
        trials: runs.len(),
        seed,
        elapsed_s,
        successes,
        reliability: successes as f64 / runs.len().max(1) as f64,
        false_poses: runs.iter().map(|r| r.false_poses).sum(),
        failures,
        by_lux,
        links,
        locate_steps,
        mean_docking_s: (successes > 0).then(|| docked_time_s / successes as f64),
        retries: retry_totals(runs),
        safe_stops,
        timing: step_timing(runs),
    }
}

fn retry_totals(runs: &[DockingRun]) -> RetryTotals {
    let retried: Vec<&DockingRun> = runs
        .iter()
        .filter(|r| r.retries.relocalisations + r.retries.back_offs > 0)
        .collect();
    RetryTotals {
        relocalisations: runs.iter().map(|r| r.retries.relocalisations).sum(),
        back_offs: runs.iter().map(|r| r.retries.back_offs).sum(),
        dockings_retried: retried.len(),
        docked_after_retry: retried
            .iter()
            .filter(|r| r.outcome == DockingOutcome::Docked)
            .count(),
    }
}

fn step_timing(runs: &[DockingRun]) -> StepTiming {
    let track_ms = sorted(runs.iter().flat_map(|r| r.track_step_ms.iter().copied()));
    let locate_ms = sorted(runs.iter().flat_map(|r| r.locate_step_ms.iter().copied()));
    StepTiming {
        step_ms_median: quantile(&track_ms, 0.5),
        step_ms_p99: quantile(&track_ms, 0.99),
        locate_step_ms_median: quantile(&locate_ms, 0.5),
        overruns: runs.iter().map(|r| r.overruns.count).sum(),
        worst_step_ms: runs
            .iter()
            .map(|r| r.overruns.worst_step_ms)
            .fold(0.0, f64::max),
    }
}

fn sorted(values: impl Iterator<Item = f64>) -> Vec<f64> {
    let mut values: Vec<f64> = values.collect();
    values.sort_by(f64::total_cmp);
    values
}

/// The `q` quantile of sorted values (nearest rank); `None` when there are none.
fn quantile(sorted: &[f64], q: f64) -> Option<f64> {
    let last = sorted.len().checked_sub(1)?;
    sorted.get((last as f64 * q).round() as usize).copied()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_of_nothing_are_absent_not_nan() {
        assert_eq!(quantile(&[], 0.5), None);
        assert_eq!(quantile(&[1.0, 2.0, 3.0], 0.5), Some(2.0));
        assert_eq!(quantile(&[1.0, 2.0, 3.0], 0.99), Some(3.0));
    }

    #[test]
    fn a_study_with_no_docking_reports_no_mean_time() {
        let summary = summarise(&[], SiteLinks::Simulated, 1, &[5.0], 0.0);
        let json = serde_json::to_value(&summary).unwrap();
        assert!(json["mean_docking_s"].is_null());
        assert!(json["timing"]["step_ms_median"].is_null());
    }
}
