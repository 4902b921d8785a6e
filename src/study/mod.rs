//! The studies run on the simulated world: dockings with the vision in the loop (`simulate`),
//! the controller-only Monte Carlo sweep (`montecarlo`), grids of conditions and injected faults
//! (`campaign`), and the shards they all split into and merge back from (`shard`).

pub mod campaign;
pub mod montecarlo;
pub mod shard;
pub mod simulate;

use shard::{ShardError, ShardFile, StudyCommand, check_shards};
use std::path::PathBuf;

/// Merges the documents of all N shards of one study (files in any order) into the document
/// the unsharded run prints, as JSON text (its fields in the same order); a campaign's into its
/// report.
pub fn merge_files(paths: &[PathBuf]) -> Result<String, ShardError> {
    let files: Vec<ShardFile> = paths
        .iter()
        .map(|path| ShardFile::read(path))
        .collect::<Result<_, _>>()?;
    merge_shards(&check_shards(files)?)
}

/// The merged document of shards checked by [`check_shards`], as JSON text.
pub fn merge_shards(files: &[ShardFile]) -> Result<String, ShardError> {
    let text = match files.first().map(|file| file.command) {
        None => return Err(ShardError::Nothing),
        Some(StudyCommand::Simulate) => serde_json::to_string(&simulate::merge_simulation(files)?),
        Some(StudyCommand::Montecarlo) => {
            serde_json::to_string(&montecarlo::merge_montecarlo(files)?)
        }
        Some(StudyCommand::Campaign) => serde_json::to_string(&campaign::merge_campaign(files)?),
    };
    // The merged documents are plain structs of numbers, strings and maps with string keys:
    // serialising one cannot fail.
    Ok(text.unwrap_or_default())
}
