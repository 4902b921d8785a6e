//! The controller study in shards (CONTRACT.md, "Shards"): what identifies the study, the
//! document a run prints, what a shard adds to it, and the merge that gives back the unsharded
//! document. A shard adds each row's [`RowTally`]: every figure of a row is a function of
//! integer sums over its trials, so the merged rows equal the unsharded ones exactly.

use super::{
    ControllerKind, Gains, NoiseModel, RecoveryKind, Row, RowTally, StartBox, StudyConfig,
    run_tallies,
};
use crate::control::ChairLimits;
use crate::study::shard::{
    Shard, ShardDocument, ShardError, ShardFile, StudyCommand, parse_all, total_elapsed_s,
};
use serde::{Deserialize, Serialize};

/// What makes two runs the same study: shards of one study agree on all of it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MonteCarloStudy {
    pub command: StudyCommand,
    /// Trials per row in the whole study (a shard runs its share).
    pub trials: usize,
    pub seed: u64,
    pub controller: ControllerKind,
    pub recovery: RecoveryKind,
    pub gains: Vec<Gains>,
    pub noise: NoiseModel,
    pub start_box: StartBox,
    pub speed_mps: f64,
    pub rate_hz: f64,
    pub limits: ChairLimits,
    pub max_time_s: f64,
    /// The site's id ([`crate::calib::SiteCalib::id`]).
    pub site_id: u32,
}

impl MonteCarloStudy {
    pub fn of(config: &StudyConfig) -> Self {
        Self {
            command: StudyCommand::Montecarlo,
            trials: config.trials,
            seed: config.seed,
            controller: config.controller,
            recovery: config.recovery,
            gains: config.gains.clone(),
            noise: config.noise,
            start_box: config.start_box,
            speed_mps: config.speed_mps,
            rate_hz: config.rate_hz,
            limits: config.limits,
            max_time_s: config.max_time_s,
            site_id: config.site.id(),
        }
    }

    /// The document over the rows' tallies.
    pub fn document(&self, tallies: &[RowTally], elapsed_s: f64) -> MonteCarloDocument {
        let rows = super::rows(self, tallies);
        MonteCarloDocument {
            trials: rows.first().map_or(0, |row| row.trials),
            seed: self.seed,
            elapsed_s,
            noise: self.noise,
            recovery: self.recovery,
            rows,
        }
    }
}

/// The document `atrs montecarlo --json` prints (CONTRACT.md fields first).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MonteCarloDocument {
    /// Trials per row.
    pub trials: usize,
    pub seed: u64,
    pub elapsed_s: f64,
    pub noise: NoiseModel,
    pub recovery: RecoveryKind,
    pub rows: Vec<Row>,
}

/// What a controller-study shard adds for merging.
#[derive(Debug, Serialize)]
pub struct MonteCarloShard<'a> {
    /// Each row's counts over the shard's trials.
    pub tallies: &'a [RowTally],
}

/// The part of a shard document the merge reads.
#[derive(Deserialize)]
struct ShardPart {
    study: MonteCarloStudy,
    tallies: Vec<RowTally>,
}

/// The unsharded document from all the shards of a controller study, checked by
/// [`crate::study::shard::check_shards`].
pub fn merge_montecarlo(files: &[ShardFile]) -> Result<MonteCarloDocument, ShardError> {
    let parts: Vec<ShardPart> = parse_all(files)?;
    // `parse_all` gives at least one part.
    let study = parts[0].study.clone();
    let mut merged = vec![RowTally::default(); study.gains.len()];
    for (file, part) in files.iter().zip(&parts) {
        let shard = file.header.shard;
        let expected = shard.share(study.trials);
        let wrong = part.tallies.len() != study.gains.len()
            || part.tallies.iter().any(|tally| tally.trials != expected);
        if wrong {
            return Err(ShardError::WrongTrials {
                path: file.path.clone(),
                index: shard.index(),
                count: shard.count(),
                expected,
                found: part.tallies.iter().map(|tally| tally.trials).sum(),
            });
        }
        for (total, tally) in merged.iter_mut().zip(&part.tallies) {
            *total = std::mem::take(total).merge(tally);
        }
    }
    Ok(study.document(&merged, total_elapsed_s(files)))
}

/// Runs shard `shard` of `config` and returns its document and its JSON, shard fields included
/// unless the shard is the whole study.
pub fn run_document(
    config: &StudyConfig,
    shard: Shard,
    progress: &(dyn Fn(usize) + Sync),
    elapsed_s: &dyn Fn() -> f64,
) -> Result<(MonteCarloDocument, String), serde_json::Error> {
    let study = MonteCarloStudy::of(config);
    let tallies = run_tallies(config, shard, progress);
    let document = study.document(&tallies, elapsed_s());
    let json = if shard.is_whole() {
        serde_json::to_string(&document)?
    } else {
        serde_json::to_string(&ShardDocument {
            document: &document,
            shard,
            study: &study,
            merge: MonteCarloShard { tallies: &tallies },
        })?
    };
    Ok((document, json))
}
