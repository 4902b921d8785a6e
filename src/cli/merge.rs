//! `atrs merge FILE...`: the shards of a study back into the unsharded run's document
//! (CONTRACT.md, "Shards").

use crate::study::merge_files;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Debug, clap::Args)]
pub struct MergeArgs {
    /// The JSON documents of all N shards of one study (`--shard I/N --json`), in any order.
    #[arg(required = true)]
    files: Vec<PathBuf>,
}

pub fn run(args: &MergeArgs) -> anyhow::Result<ExitCode> {
    let json = merge_files(&args.files)?;
    println!("{json}");
    Ok(ExitCode::SUCCESS)
}
