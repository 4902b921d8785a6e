//! A simulate study in shards (CONTRACT.md, "Shards"): what identifies the study, what a shard
//! prints, and the merge that gives back the unsharded document. Each shard keeps every
//! docking's [`TrialRecord`]; the merge tallies all of them in trial order, exactly as the
//! unsharded run does, so every field but the host's timings and `elapsed_s` is equal to the
//! last bit (the mean docking time is a float sum, and the order of a float sum matters).

use super::summary::{SimulationSummary, Tally, TrialRecord};
use super::timing::StepTimes;
use super::{ExposureMode, SiteLinks, run_simulation};
use crate::calib::Calibration;
use crate::study::shard::{
    Shard, ShardDocument, ShardError, ShardFile, StudyCommand, check_trials, parse_all,
    total_elapsed_s,
};
use serde::{Deserialize, Serialize};

/// What makes two runs the same study: shards of one study agree on all of it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimulationStudy {
    pub command: StudyCommand,
    /// Dockings in the whole study (a shard runs its share).
    pub trials: usize,
    pub seed: u64,
    /// Light levels, kilolux, taken in turn: trial k is at `lux[k % lux.len()]`.
    pub lux: Vec<f64>,
    pub links: SiteLinks,
    /// Who set the exposure (shards of older builds: the loop, which is the default).
    #[serde(default)]
    pub exposure: ExposureMode,
    /// The calibration's ids ([`crate::calib::CameraCalib::id`], [`crate::calib::SiteCalib::id`])
    /// and the template's, if any.
    pub camera_id: u32,
    pub site_id: u32,
    pub template_id: Option<u32>,
}

impl SimulationStudy {
    pub fn new(
        calib: &Calibration,
        trials: usize,
        seed: u64,
        lux: &[f64],
        links: SiteLinks,
    ) -> Self {
        Self {
            command: StudyCommand::Simulate,
            trials,
            seed,
            lux: lux.to_vec(),
            links,
            exposure: ExposureMode::default(),
            camera_id: calib.camera.id(),
            site_id: calib.site.id(),
            template_id: calib.template.as_ref().map(|template| template.id()),
        }
    }

    /// The study's document from its tally.
    pub fn summary(&self, tally: &Tally, elapsed_s: f64) -> SimulationSummary {
        tally.summary(self.links, self.seed, elapsed_s)
    }
}

/// What a simulate shard adds for merging.
#[derive(Debug, Serialize)]
pub struct SimulationShard<'a> {
    /// Every docking of the shard, in trial order.
    pub records: &'a [TrialRecord],
    /// The host's step times (merged by adding histograms).
    pub step_times: &'a StepTimes,
}

/// The part of a shard document the merge reads.
#[derive(Deserialize)]
struct ShardPart {
    study: SimulationStudy,
    records: Vec<TrialRecord>,
    step_times: StepTimes,
}

/// The unsharded document from all the shards of a simulate study, checked by
/// [`crate::study::shard::check_shards`] and in shard order.
pub fn merge_simulation(files: &[ShardFile]) -> Result<SimulationSummary, ShardError> {
    let parts: Vec<ShardPart> = parse_all(files)?;
    // `parse_all` gives at least one part.
    let study = parts[0].study.clone();
    for (file, part) in files.iter().zip(&parts) {
        check_trials(file, part.records.iter().map(|r| r.trial), study.trials)?;
    }
    let mut records: Vec<&TrialRecord> = parts.iter().flat_map(|part| &part.records).collect();
    records.sort_by_key(|record| record.trial);
    let mut tally = Tally::new(&study.lux);
    records
        .into_iter()
        .for_each(|record| tally.add_record(record));
    parts
        .iter()
        .for_each(|part| tally.add_step_times(&part.step_times));
    Ok(study.summary(&tally, total_elapsed_s(files)))
}

/// Runs shard `shard` of `study` and returns its document, shard fields included unless the
/// shard is the whole study.
pub fn run_document(
    kit: &super::SimulationKit,
    study: &SimulationStudy,
    shard: Shard,
    progress: &(dyn Fn() + Sync),
    elapsed_s: &dyn Fn() -> f64,
) -> Result<(SimulationSummary, String), serde_json::Error> {
    let tally = run_simulation(kit, study, shard, progress);
    let summary = study.summary(&tally, elapsed_s());
    let json = if shard.is_whole() {
        serde_json::to_string(&summary)?
    } else {
        serde_json::to_string(&ShardDocument {
            document: &summary,
            shard,
            study,
            merge: SimulationShard {
                records: tally.records(),
                step_times: tally.step_times(),
            },
        })?
    };
    Ok((summary, json))
}
