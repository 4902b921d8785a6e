//! The study's summary (CONTRACT.md `atrs simulate --json`): successes, false poses, failures
//! by reason code, successes per light level and the retries, all of which depend on the seed
//! alone; and, apart under `timing`, what the host measured (step times, steps over budget),
//! which depends on the host like `elapsed_s`. A [`Tally`] takes the dockings one by one, so a
//! study of any length holds only its counts and two fixed histograms, never all its runs (a
//! shard keeps each docking's small [`TrialRecord`] too, for merging).

use super::timing::StepTimes;
use super::{DockingOutcome, DockingRun, SiteLinks};
use crate::engine::Reason;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Successes per light level.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LuxRow {
    pub lux_klux: f64,
    pub trials: usize,
    pub successes: usize,
    /// Camera frames of these trials, and those in which the vision found the chair.
    pub frames: usize,
    pub found_frames: usize,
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
    pub failures: BTreeMap<String, usize>,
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

/// Failure texts listed at most (the counts by code cover them all).
const MAX_LISTED_FAILURES: usize = 1000;

/// One docking as a shard keeps it for merging: everything the summary counts but the host's
/// timings. The failure is its reason code and sentence; `None` when it docked.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialRecord {
    pub trial: usize,
    pub lux_klux: f64,
    pub failure_code: Option<String>,
    pub failure: Option<String>,
    pub false_poses: usize,
    /// Simulated time from the site's start to the docking's end, seconds.
    pub duration_s: f64,
    pub relocalisations: u32,
    pub back_offs: u32,
    pub locate_steps: usize,
    /// Camera frames, and those in which the vision found the chair (shards of older builds
    /// carry none).
    #[serde(default)]
    pub frames: usize,
    #[serde(default)]
    pub found_frames: usize,
}

impl DockingRun {
    /// The run as its study counts it.
    pub fn record(&self) -> TrialRecord {
        let (failure_code, failure) = match &self.outcome {
            DockingOutcome::Docked => (None, None),
            DockingOutcome::Failed(why) => (Some(why.code().to_owned()), Some(why.to_string())),
        };
        TrialRecord {
            trial: self.trial,
            lux_klux: self.lux_klux,
            failure_code,
            failure,
            false_poses: self.false_poses,
            duration_s: self.duration_s,
            relocalisations: self.retries.relocalisations,
            back_offs: self.retries.back_offs,
            locate_steps: self.locate_step_ms.len(),
            frames: self.frames,
            found_frames: self.found_frames,
        }
    }

    /// The host's measurements of the run.
    fn step_times(&self) -> StepTimes {
        let mut times = StepTimes::default();
        self.track_step_ms
            .iter()
            .for_each(|&ms| times.track_ms.add(ms));
        self.locate_step_ms
            .iter()
            .for_each(|&ms| times.locate_ms.add(ms));
        times.overruns = self.overruns.count;
        times.worst_step_ms = self.overruns.worst_step_ms;
        times
    }
}

/// The study's counts so far, one docking at a time, in trial order (the mean docking time is
/// a float sum: summed in trial order, a merged study's equals the unsharded one's).
#[derive(Debug, Clone)]
pub struct Tally {
    trials: usize,
    successes: usize,
    false_poses: usize,
    locate_steps: usize,
    failures: BTreeMap<String, usize>,
    by_lux: Vec<LuxRow>,
    docked_time_s: f64,
    retries: RetryTotals,
    failure_texts: Vec<String>,
    step_times: StepTimes,
    /// Every docking's record, kept only for a shard's document.
    records: Option<Vec<TrialRecord>>,
}

impl Tally {
    /// An empty tally of a study at the light levels `lux_list`.
    pub fn new(lux_list: &[f64]) -> Self {
        Self {
            trials: 0,
            successes: 0,
            false_poses: 0,
            locate_steps: 0,
            failures: BTreeMap::new(),
            by_lux: lux_list
                .iter()
                .map(|&lux_klux| LuxRow {
                    lux_klux,
                    trials: 0,
                    successes: 0,
                    frames: 0,
                    found_frames: 0,
                })
                .collect(),
            docked_time_s: 0.0,
            retries: RetryTotals::default(),
            failure_texts: Vec::new(),
            step_times: StepTimes::default(),
            records: None,
        }
    }

    /// An empty tally that also keeps every docking's record (a shard's).
    pub fn keeping_records(lux_list: &[f64]) -> Self {
        Self {
            records: Some(Vec::new()),
            ..Self::new(lux_list)
        }
    }

    /// Counts one docking.
    pub fn add(&mut self, run: &DockingRun) {
        self.add_record(&run.record());
        self.step_times.merge(&run.step_times());
    }

    /// Counts one docking's record (the host's timings apart: [`Self::add_step_times`]).
    pub fn add_record(&mut self, record: &TrialRecord) {
        let docked = record.failure_code.is_none();
        self.trials += 1;
        self.successes += usize::from(docked);
        self.false_poses += record.false_poses;
        self.locate_steps += record.locate_steps;
        if let Some(row) = self
            .by_lux
            .iter_mut()
            .find(|r| r.lux_klux == record.lux_klux)
        {
            row.trials += 1;
            row.successes += usize::from(docked);
            row.frames += record.frames;
            row.found_frames += record.found_frames;
        }
        if let Some(code) = &record.failure_code {
            *self.failures.entry(code.clone()).or_insert(0) += 1;
        } else {
            self.docked_time_s += record.duration_s;
        }
        if let Some(text) = &record.failure
            && self.failure_texts.len() < MAX_LISTED_FAILURES
        {
            self.failure_texts.push(text.clone());
        }
        self.add_retries(record, docked);
        if let Some(records) = &mut self.records {
            records.push(record.clone());
        }
    }

    /// Adds measurements of the host's (a shard's).
    pub fn add_step_times(&mut self, times: &StepTimes) {
        self.step_times.merge(times);
    }

    fn add_retries(&mut self, record: &TrialRecord, docked: bool) {
        let retries = &mut self.retries;
        retries.relocalisations += record.relocalisations;
        retries.back_offs += record.back_offs;
        if record.relocalisations + record.back_offs > 0 {
            retries.dockings_retried += 1;
            retries.docked_after_retry += usize::from(docked);
        }
    }

    /// The records kept ([`Self::keeping_records`]); empty otherwise.
    pub fn records(&self) -> &[TrialRecord] {
        self.records.as_deref().unwrap_or_default()
    }

    pub fn step_times(&self) -> &StepTimes {
        &self.step_times
    }

    /// The study's document.
    pub fn summary(&self, links: SiteLinks, seed: u64, elapsed_s: f64) -> SimulationSummary {
        let times = &self.step_times;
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
            locate_steps: self.locate_steps,
            mean_docking_s: (self.successes > 0)
                .then(|| self.docked_time_s / self.successes as f64),
            retries: self.retries,
            safe_stops: self.failure_texts.clone(),
            timing: StepTiming {
                step_ms_median: times.track_ms.quantile(0.5),
                step_ms_p99: times.track_ms.quantile(0.99),
                locate_step_ms_median: times.locate_ms.quantile(0.5),
                overruns: times.overruns,
                worst_step_ms: times.worst_step_ms,
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_study_with_no_docking_reports_no_mean_time() {
        let summary = Tally::new(&[5.0]).summary(SiteLinks::Simulated, 1, 0.0);
        let json = serde_json::to_value(&summary).unwrap();
        assert!(json["mean_docking_s"].is_null());
        assert!(json["timing"]["step_ms_median"].is_null());
    }
}
