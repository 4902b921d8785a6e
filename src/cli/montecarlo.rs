//! `atrs montecarlo`: the controller-only study (CONTRACT.md JSON with `--json`; the human table
//! otherwise; progress on stderr).

use super::{CalibArg, bounds};
use crate::study::montecarlo::{
    ControllerKind, Gains, NoisePreset, RecoveryKind, Row, StartBox, StudyConfig, run_document,
    write_plots,
};
use crate::study::shard::Shard;
use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

#[derive(Debug, clap::Args)]
pub struct MonteCarloArgs {
    #[command(flatten)]
    calib: CalibArg,
    /// Trials per gain set.
    #[arg(long, default_value_t = 25_000, value_parser = bounds::montecarlo_trials)]
    trials: usize,
    /// Proportional gains: a comma list or start:stop:step.
    #[arg(long, default_value = "0.1:2.0:0.1", value_parser = parse_list)]
    kp: GainList,
    /// Derivative gains, one for all or one per kp (default 2 sqrt(kp), critically damped).
    #[arg(long, value_parser = parse_list)]
    kd: Option<GainList>,
    #[arg(long, value_enum, default_value_t = ControllerKind::Pd)]
    controller: ControllerKind,
    /// The hybrid controller's recovery: a planned curve, or the paper's turn on the spot.
    #[arg(long, value_enum, default_value_t = RecoveryKind::Curve)]
    recovery: RecoveryKind,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Localisation and actuation noise level.
    #[arg(long, value_enum, default_value_t = NoisePreset::Paper)]
    noise: NoisePreset,
    /// Estimate latency in frames (overrides the preset's).
    #[arg(long, value_parser = clap::value_parser!(u8).range(0..=8))]
    latency: Option<u8>,
    /// Start box X0:X1,Y0:Y1 in metres (default the paper's -2.3:-1.3,-0.5:0.5).
    #[arg(long, value_parser = parse_start_box, allow_hyphen_values = true)]
    start_box: Option<[f64; 4]>,
    /// Worker threads, 1 to 256 (default: all cores).
    #[arg(long, value_parser = bounds::threads)]
    threads: Option<usize>,
    /// Run only shard I of N: trials I, I + N, I + 2N, ... of every gain (CONTRACT.md,
    /// "Shards"). Its JSON document carries what `atrs merge` needs.
    #[arg(long, value_name = "I/N", default_value = "0/1")]
    shard: Shard,
    /// Print the CONTRACT.md JSON document on stdout (the table goes to stderr).
    #[arg(long)]
    json: bool,
    /// Write the figures (reliability vs kp, start poses by outcome, sample paths) here.
    #[arg(long)]
    plot: Option<PathBuf>,
}

/// A parsed list of gains.
#[derive(Debug, Clone)]
pub struct GainList(Vec<f64>);

fn parse_list(text: &str) -> Result<GainList, String> {
    let number = |s: &str| s.trim().parse::<f64>().map_err(|e| format!("`{s}`: {e}"));
    let values = match text.split(':').collect::<Vec<_>>()[..] {
        [start, stop, step] => {
            let (start, stop, step) = (number(start)?, number(stop)?, number(step)?);
            if step.is_nan() || step <= 0.0 || stop < start {
                return Err(format!("`{text}`: need start <= stop and a positive step"));
            }
            let count = ((stop - start) / step + 1e-9).floor() + 1.0;
            if !count.is_finite() || count > bounds::MAX_GAINS as f64 {
                return Err(format!(
                    "`{text}` gives {count:.0} gains; at most {}",
                    bounds::MAX_GAINS
                ));
            }
            let count = count as usize;
            (0..count)
                .map(|i| ((start + i as f64 * step) * 1e9).round() / 1e9)
                .collect()
        }
        [_] if text.split(',').count() > bounds::MAX_GAINS => {
            return Err(format!("`{text}`: at most {} gains", bounds::MAX_GAINS));
        }
        [_] => text.split(',').map(number).collect::<Result<Vec<_>, _>>()?,
        _ => return Err(format!("`{text}`: a comma list or start:stop:step")),
    };
    if values.is_empty() || values.iter().any(|v| !v.is_finite() || *v < 0.0) {
        return Err(format!("`{text}`: gains must be finite and non-negative"));
    }
    Ok(GainList(values))
}

fn parse_start_box(text: &str) -> Result<[f64; 4], String> {
    let parts: Vec<&str> = text.split([',', ':']).collect();
    let values: Vec<f64> = parts
        .iter()
        .map(|s| {
            s.trim()
                .parse::<f64>()
                .map_err(|e| format!("`{text}`: {e}"))
        })
        .collect::<Result<_, _>>()?;
    match values[..] {
        [x0, x1, y0, y1] if x0 <= x1 && y0 <= y1 && x1 < 0.0 => Ok([x0, x1, y0, y1]),
        [_, _, _, _] => Err(format!("`{text}`: need X0 <= X1 < 0 and Y0 <= Y1")),
        _ => Err(format!("`{text}`: expected X0:X1,Y0:Y1")),
    }
}

fn study_config(
    args: &MonteCarloArgs,
    site: &crate::calib::SiteCalib,
) -> anyhow::Result<StudyConfig> {
    let kp = &args.kp.0;
    let kd: Vec<f64> = match (&args.kd, args.controller) {
        (_, ControllerKind::P) => vec![0.0; kp.len()],
        (None, _) => kp.iter().map(|k| 2.0 * k.sqrt()).collect(),
        (Some(GainList(list)), _) if list.len() == 1 => vec![list[0]; kp.len()],
        (Some(GainList(list)), _) if list.len() == kp.len() => list.clone(),
        (Some(GainList(list)), _) => anyhow::bail!(
            "--kd has {} values for {} kp values: give one, or one per kp",
            list.len(),
            kp.len()
        ),
    };
    let total = args.trials as f64 * kp.len() as f64;
    anyhow::ensure!(
        total <= bounds::MONTECARLO_TOTAL_TRIALS as f64,
        "--trials {} for {} gains is {total:.0} trials; at most {} in one run",
        args.trials,
        kp.len(),
        bounds::MONTECARLO_TOTAL_TRIALS
    );
    let mut config = StudyConfig::paper(site);
    config.trials = args.trials;
    config.seed = args.seed;
    config.controller = args.controller;
    config.recovery = args.recovery;
    config.gains = kp
        .iter()
        .zip(&kd)
        .map(|(&kp, &kd)| Gains { kp, kd })
        .collect();
    config.noise = args.noise.model();
    if let Some(latency) = args.latency {
        config.noise.latency_frames = usize::from(latency);
    }
    if let Some([x0, x1, y0, y1]) = args.start_box {
        config.start_box = StartBox {
            x_m: [x0, x1],
            y_m: [y0, y1],
            ..StartBox::default()
        };
    }
    Ok(config)
}

fn table(rows: &[Row]) -> String {
    let mut text = format!(
        "{:<8} {:>5} {:>6} {:>8} {:>10} {:>19} {:>8} {:>8} {:>8} {:>8} {:>9} {:>5} {:>7} {:>6} {:>8}\n",
        "control",
        "kp",
        "kd",
        "trials",
        "success",
        "95% interval",
        "lateral",
        "heading",
        "timeout",
        "aborted",
        "recovered",
        "spot",
        "time s",
        "p95 s",
        "line s"
    );
    for row in rows {
        let f = &row.failures;
        text += &format!(
            "{:<8} {:>5.2} {:>6.3} {:>8} {:>9.2}% {:>8.2}% - {:>6.2}% {:>8} {:>8} {:>8} {:>8} {:>9} {:>5} {:>7} {:>6} {:>8}\n",
            format!("{:?}", row.controller).to_lowercase(),
            row.kp,
            row.kd,
            row.trials,
            100.0 * row.reliability,
            100.0 * row.ci95[0],
            100.0 * row.ci95[1],
            f.lateral,
            f.heading,
            f.timeout,
            f.aborted,
            row.recoveries,
            row.spot_turns,
            seconds(row.mean_time_s),
            seconds(row.p95_time_s),
            seconds(row.mean_straight_time_s),
        );
    }
    text
}

/// A time for the table: one decimal, or "none".
fn seconds(time_s: Option<f64>) -> String {
    time_s.map_or_else(|| "none".into(), |t| format!("{t:.1}"))
}

pub fn run(args: &MonteCarloArgs) -> anyhow::Result<ExitCode> {
    let calib = args.calib.load()?;
    let config = study_config(args, &calib.site)?;
    let mut pool = rayon::ThreadPoolBuilder::new().thread_name(|i| format!("montecarlo-{i}"));
    if let Some(threads) = args.threads {
        pool = pool.num_threads(threads);
    }
    let pool = pool.build().context("cannot start the worker threads")?;
    let trials = args.shard.share(config.trials) * config.gains.len();
    let bar = ProgressBar::new(trials as u64);
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} trials {elapsed_precise}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let start = Instant::now();
    let elapsed_s = || start.elapsed().as_secs_f64();
    let progress = |done: usize| bar.inc(done as u64);
    let (document, json) =
        pool.install(|| run_document(&config, args.shard, &progress, &elapsed_s))?;
    bar.finish_and_clear();
    let rows = &document.rows;
    let text = table(rows);
    if args.json {
        eprint!("{text}");
        println!("{json}");
    } else {
        print!("{text}");
        println!("{trials} trials in {:.2} s", document.elapsed_s);
    }
    if let Some(dir) = &args.plot {
        write_plots(&config, rows, dir)
            .with_context(|| format!("cannot write the plots in {}", dir.display()))?;
        eprintln!("plots written to {}", dir.display());
    }
    Ok(ExitCode::SUCCESS)
}
