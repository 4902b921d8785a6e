//! `atrs simulate`: closed-loop dockings with vision in the loop (CONTRACT.md JSON with
//! `--json`; a table by light level otherwise; progress on stderr).

use super::{CalibArg, bounds};
use crate::record::FrameFormat;
use crate::study::shard::Shard;
use crate::study::simulate::{
    ExposureMode, SimulationKit, SimulationStudy, SimulationSummary, SiteLinks, TrialRecordings,
    run_document,
};
use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

#[derive(Debug, clap::Args)]
pub struct SimulateArgs {
    #[command(flatten)]
    calib: CalibArg,
    /// Dockings to simulate, 1 to 1,000,000.
    #[arg(long, default_value_t = 100, value_parser = bounds::simulate_trials)]
    trials: usize,
    /// Light levels in kilolux (0 to 150), used in turn.
    #[arg(long, default_value = "5,20,50,95", value_delimiter = ',', value_parser = bounds::lux_klux)]
    lux: Vec<f64>,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Worker threads, 1 to 256 (default: all cores).
    #[arg(long, value_parser = bounds::threads)]
    threads: Option<usize>,
    /// How the engine reaches the chair and the lift: the simulated site's in-process links, or
    /// the real serial links over pseudo-terminals to the chair and lift emulators (real time:
    /// each docking takes as long as on the vehicle).
    #[arg(long, value_enum, default_value_t = SiteLinks::Simulated)]
    links: SiteLinks,
    /// Run only shard I of N: trials I, I + N, I + 2N, ... (CONTRACT.md, "Shards"). Its JSON
    /// document carries what `atrs merge` needs.
    #[arg(long, value_name = "I/N", default_value = "0/1")]
    shard: Shard,
    /// Print the CONTRACT.md JSON document on stdout (the table goes to stderr).
    #[arg(long)]
    json: bool,
    /// Record each trial into this folder (created): `trial-NNNNNN.mcap`, one a trial
    /// (CONTRACT.md "Recordings").
    #[arg(long, value_name = "DIR")]
    record: Option<PathBuf>,
    /// How recorded frames are stored: png (exact, smaller) or raw mono8.
    #[arg(long, value_enum, default_value_t = FrameFormat::Png, requires = "record")]
    record_format: FrameFormat,
    /// Who sets the camera's exposure: the engine's loop aimed at the fiducials (auto), or
    /// the camera's fixed nominal exposure (fixed).
    #[arg(long, value_enum, default_value_t = ExposureMode::Auto)]
    exposure: ExposureMode,
}

/// A figure that may be absent, for the table.
fn or_none(value: Option<f64>, decimals: usize) -> String {
    value.map_or_else(|| "none".into(), |v| format!("{v:.decimals$}"))
}

fn table(summary: &SimulationSummary) -> String {
    let mut text = format!(
        "{:>8} {:>8} {:>10} {:>9} {:>9}\n",
        "kLux", "trials", "successes", "success", "found"
    );
    for row in &summary.by_lux {
        text += &format!(
            "{:>8.1} {:>8} {:>10} {:>8.1}% {:>8.1}%\n",
            row.lux_klux,
            row.trials,
            row.successes,
            100.0 * row.successes as f64 / row.trials.max(1) as f64,
            100.0 * row.found_frames as f64 / row.frames.max(1) as f64
        );
    }
    let timing = &summary.timing;
    text += &format!(
        "all: {}/{} docked ({:.1} %), {} false poses, mean docking {} s\n",
        summary.successes,
        summary.trials,
        100.0 * summary.reliability,
        summary.false_poses,
        or_none(summary.mean_docking_s, 1),
    );
    text += &format!(
        "retries: {} re-localisations, {} back-offs; {} dockings retried, {} of them docked\n",
        summary.retries.relocalisations,
        summary.retries.back_offs,
        summary.retries.dockings_retried,
        summary.retries.docked_after_retry
    );
    text += &format!(
        "host: tracked step median {} ms, p99 {} ms; {} localising steps, median {} ms; {} steps over budget (worst {:.1} ms); {:.1} s\n",
        or_none(timing.step_ms_median, 3),
        or_none(timing.step_ms_p99, 3),
        summary.locate_steps,
        or_none(timing.locate_step_ms_median, 2),
        timing.overruns,
        timing.worst_step_ms,
        summary.elapsed_s
    );
    for (code, count) in &summary.failures {
        text += &format!("  failed, {code}: {count}\n");
    }
    for stop in &summary.safe_stops {
        text += &format!("  {stop}\n");
    }
    text
}

pub fn run(args: &SimulateArgs) -> anyhow::Result<ExitCode> {
    anyhow::ensure!(!args.lux.is_empty(), "--lux needs at least one light level");
    let calib = args.calib.load()?;
    let mut pool = rayon::ThreadPoolBuilder::new().thread_name(|i| format!("simulate-{i}"));
    if let Some(threads) = args.threads {
        pool = pool.num_threads(threads);
    }
    let pool = pool.build().context("cannot start the worker threads")?;
    let start = Instant::now();
    let mut kit = SimulationKit::new(&calib);
    kit.engine.exposure = args.exposure.config();
    if let Some(dir) = &args.record {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create the recordings folder {}", dir.display()))?;
        kit.recordings = Some(TrialRecordings {
            dir: dir.clone(),
            calib_dir: args.calib.dir().to_path_buf(),
            format: args.record_format,
        });
    }
    let bar = ProgressBar::new(args.shard.share(args.trials) as u64);
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} dockings {elapsed_precise}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let study = SimulationStudy {
        exposure: args.exposure,
        ..SimulationStudy::new(&calib, args.trials, args.seed, &args.lux, args.links)
    };
    let elapsed_s = || start.elapsed().as_secs_f64();
    let (summary, json) =
        pool.install(|| run_document(&kit, &study, args.shard, &|| bar.inc(1), &elapsed_s))?;
    bar.finish_and_clear();
    if args.json {
        eprint!("{}", table(&summary));
        println!("{json}");
    } else {
        print!("{}", table(&summary));
    }
    Ok(ExitCode::SUCCESS)
}
