//! `atrs campaign plan|run|report`: a grid of conditions and injected faults, run in shards
//! (README, "Campaigns"; deploy/ runs the shards on Slurm or Kubernetes).

use super::{CalibArg, bounds};
use crate::study::campaign::{
    CampaignFile, CampaignShard, CampaignStudy, markdown, merge_campaign, run_campaign_shard,
    write_report,
};
use crate::study::shard::{Shard, ShardFile, StudyCommand, check_shards};
use crate::study::simulate::SimulationKit;
use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

/// Progress lines a shard writes to a log that is not a terminal.
const LOG_LINES: usize = 10;

#[derive(Debug, clap::Args)]
pub struct CampaignArgs {
    #[command(subcommand)]
    command: CampaignCommand,
}

#[derive(Debug, clap::Subcommand)]
enum CampaignCommand {
    /// Print the commands that run the campaign in N shards, and the one that reports it.
    Plan(PlanArgs),
    /// Run one shard of the campaign and write its document into the output folder.
    Run(RunArgs),
    /// Merge the shard documents of a folder: the table on stdout, report files beside them.
    Report(ReportArgs),
}

#[derive(Debug, clap::Args)]
struct PlanArgs {
    /// The campaign file (JSON; README, "Campaigns").
    file: PathBuf,
    /// Shards to split the campaign into, 1 to 100,000.
    #[arg(long, value_parser = bounds::shards)]
    shards: usize,
    /// Where the shards write their documents.
    #[arg(long, default_value = "campaign-results")]
    out: PathBuf,
    #[command(flatten)]
    calib: CalibArg,
}

#[derive(Debug, clap::Args)]
struct RunArgs {
    file: PathBuf,
    /// Run shard I of N (trials I, I + N, ... of the whole campaign).
    #[arg(long, value_name = "I/N", default_value = "0/1")]
    shard: Shard,
    /// The folder the shard's document goes into (made if missing).
    #[arg(long, default_value = "campaign-results")]
    out: PathBuf,
    /// Worker threads, 1 to 256 (default: all cores).
    #[arg(long, value_parser = bounds::threads)]
    threads: Option<usize>,
    #[command(flatten)]
    calib: CalibArg,
}

#[derive(Debug, clap::Args)]
struct ReportArgs {
    /// The folder holding every shard's document (`*-shard-*.json`).
    dir: PathBuf,
    /// Where the report's files go (default: DIR/report).
    #[arg(long)]
    plot: Option<PathBuf>,
}

pub fn run(args: &CampaignArgs) -> anyhow::Result<ExitCode> {
    match &args.command {
        CampaignCommand::Plan(args) => plan(args),
        CampaignCommand::Run(args) => run_shard(args),
        CampaignCommand::Report(args) => report(args),
    }
}

/// The file name of shard `shard`'s document.
fn shard_file_name(name: &str, shard: Shard) -> String {
    format!("{name}-shard-{}-of-{}.json", shard.index(), shard.count())
}

fn plan(args: &PlanArgs) -> anyhow::Result<ExitCode> {
    let file = CampaignFile::load(&args.file)?;
    let total = file.total_trials();
    eprintln!(
        "campaign `{}`: {} conditions x {} trials = {total} dockings, {} shards of about {}",
        file.name,
        file.conditions().len(),
        file.trials_per_condition,
        args.shards,
        total.div_ceil(args.shards)
    );
    let (campaign, calib, out) = (
        args.file.display(),
        args.calib.calib.display(),
        args.out.display(),
    );
    for index in 0..args.shards {
        println!(
            "atrs campaign run {campaign} --calib {calib} --shard {index}/{} --out {out}",
            args.shards
        );
    }
    println!("atrs campaign report {out}");
    Ok(ExitCode::SUCCESS)
}

fn run_shard(args: &RunArgs) -> anyhow::Result<ExitCode> {
    let file = CampaignFile::load(&args.file)?;
    let calib = args.calib.load()?;
    let mut pool = rayon::ThreadPoolBuilder::new().thread_name(|i| format!("campaign-{i}"));
    if let Some(threads) = args.threads {
        pool = pool.num_threads(threads);
    }
    let pool = pool.build().context("cannot start the worker threads")?;
    let kit = SimulationKit::new(&calib);
    let trials = args.shard.share(file.total_trials());
    let bar = ProgressBar::new(trials as u64);
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} dockings {elapsed_precise} (eta {eta})")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let start = Instant::now();
    // In a batch job's log (no terminal) the bar does not draw: a line every tenth instead.
    let done = AtomicUsize::new(0);
    let progress = || {
        bar.inc(1);
        let done = done.fetch_add(1, Ordering::Relaxed) + 1;
        if bar.is_hidden() && done.is_multiple_of(trials.div_ceil(LOG_LINES).max(1)) {
            let elapsed_s = start.elapsed().as_secs_f64();
            eprintln!("{done}/{trials} dockings, {elapsed_s:.0} s");
        }
    };
    let records = pool.install(|| run_campaign_shard(&kit, &file, args.shard, &progress));
    bar.finish_and_clear();
    let document = CampaignShard {
        campaign: file.name.clone(),
        trials: records.len(),
        elapsed_s: start.elapsed().as_secs_f64(),
        shard: args.shard,
        study: CampaignStudy::new(&file, &calib),
        records,
    };
    let path = args.out.join(shard_file_name(&file.name, args.shard));
    write_atomically(&path, &serde_json::to_string(&document)?)?;
    eprintln!(
        "{trials} dockings in {:.1} s: {}",
        document.elapsed_s,
        path.display()
    );
    Ok(ExitCode::SUCCESS)
}

/// Writes `text` to `path` through a temporary file beside it, so that a shard killed while
/// writing leaves no half a document for the report to trip on.
fn write_atomically(path: &Path, text: &str) -> anyhow::Result<()> {
    let dir = path.parent().unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let partial = path.with_extension("json.partial");
    std::fs::write(&partial, text)
        .with_context(|| format!("cannot write {}", partial.display()))?;
    std::fs::rename(&partial, path).with_context(|| format!("cannot write {}", path.display()))
}

fn report(args: &ReportArgs) -> anyhow::Result<ExitCode> {
    let entries = std::fs::read_dir(&args.dir)
        .with_context(|| format!("cannot read the folder {}", args.dir.display()))?;
    let mut paths: Vec<PathBuf> = entries
        .filter_map(Result::ok)
        .map(|entry| entry.path())
        .filter(|path| {
            let name = path
                .file_name()
                .and_then(|n| n.to_str())
                .unwrap_or_default();
            name.contains("-shard-") && name.ends_with(".json")
        })
        .collect();
    paths.sort();
    anyhow::ensure!(
        !paths.is_empty(),
        "{} holds no shard documents (*-shard-*.json)",
        args.dir.display()
    );
    let files: Vec<ShardFile> = paths
        .iter()
        .map(|path| ShardFile::read(path))
        .collect::<Result<_, _>>()?;
    let files = check_shards(files)?;
    if let Some(other) = files.iter().find(|f| f.command != StudyCommand::Campaign) {
        anyhow::bail!(
            "{} is a shard of `atrs {:?}`, not of a campaign: merge it with `atrs merge`",
            other.path.display(),
            other.command
        );
    }
    let merged = merge_campaign(&files)?;
    let out = args.plot.clone().unwrap_or_else(|| args.dir.join("report"));
    write_report(&merged, &out)
        .with_context(|| format!("cannot write the report in {}", out.display()))?;
    print!("{}", markdown(&merged));
    eprintln!("report written to {}", out.display());
    Ok(ExitCode::SUCCESS)
}
