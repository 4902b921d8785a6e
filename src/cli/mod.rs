//! The `atrs` command line: what engineers script (CONTRACT.md fixes the JSON of `locate`,
//! `track`, `montecarlo`). This is the binary's edge: errors become one clear line and a
//! non-zero exit status here, with anyhow context naming the file.

// The binary's edge: the commands print their results and errors themselves.
#![allow(clippy::print_stdout, clippy::print_stderr)]

mod bench;
mod bounds;
mod calibrate;
mod cameras;
mod campaign;
mod diagnose;
mod drift;
mod emulate;
mod merge;
mod montecarlo;
mod output;
mod render;
mod simulate;
mod template;
mod vision_cmds;

use crate::calib::Calibration;
#[cfg(feature = "gui")]
use crate::sites::{Site, engine_setup};
use crate::study::simulate::SiteLinks;
use anyhow::Context;
use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Debug, Parser)]
#[command(
    name = "atrs",
    version,
    about = "ATRS Dock: vision-guided wheelchair docking onto a vehicle lift"
)]
pub struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// The touchscreen app, on the simulated site unless given `--hardware` (the default with no
    /// subcommand).
    App(AppArgs),
    /// Initial localisation on still images: one JSON line per image.
    Locate(vision_cmds::LocateArgs),
    /// Track a 15 Hz sequence of frames (PNG files of a folder, by name): one JSON line per frame.
    Track(vision_cmds::TrackArgs),
    /// Why frames failed: `locate` / `track` with the cause, a hint and the measurements.
    Diagnose(diagnose::DiagnoseArgs),
    /// Render one camera frame of the simulated site.
    Render(render::RenderArgs),
    /// Time localisation and tracking on rendered frames.
    Bench(bench::BenchArgs),
    /// The controller-only Monte Carlo study (the paper's Figs. 9-10, and beyond).
    Montecarlo(montecarlo::MonteCarloArgs),
    /// Closed-loop dockings with vision in the loop on the simulated site.
    Simulate(simulate::SimulateArgs),
    /// Merge the shards of a `simulate` or `montecarlo` study into the unsharded document.
    Merge(merge::MergeArgs),
    /// Campaigns: grids of conditions and injected faults, run in shards (`plan`, `run`,
    /// `report`).
    Campaign(campaign::CampaignArgs),
    /// Commission a camera: intrinsics from photos of a board, extrinsics from marked points,
    /// the drift check's reference view.
    Calibrate(calibrate::CalibrateArgs),
    /// Whether the camera has moved since it was calibrated: one JSON line per image.
    Check(drift::CheckArgs),
    /// The composite template of real crops (the paper's Fig. 5): build it, or measure it.
    Template(template::TemplateArgs),
    /// Emulate the chair's firmware on a serial port (protocol in docs/protocol.md).
    EmulateChair(emulate::EmulatorArgs),
    /// Emulate the lift controller on a serial port (protocol in docs/protocol.md).
    EmulateLift(emulate::EmulateLiftArgs),
    /// List the V4L2 cameras, their modes and controls (needs `--features v4l`).
    Cameras(cameras::CamerasArgs),
}

/// `atrs app`.
#[derive(Debug, clap::Args)]
pub struct AppArgs {
    #[command(flatten)]
    calib: CalibArg,
    /// Start docking as soon as the app is up (demos, screenshots).
    #[arg(long)]
    dock: bool,
    /// On the simulated site: how the engine reaches the chair and the lift (`serial`: the real
    /// serial links over pseudo-terminals to the chair and lift emulators).
    #[arg(long, value_enum, default_value_t = SiteLinks::Simulated, conflicts_with = "hardware")]
    links: SiteLinks,
    /// The screen the app opens on.
    #[arg(long, value_enum, default_value_t = StartScreen::Dashboard)]
    screen: StartScreen,
    /// Run on the vehicle's hardware described by this file (e.g. calib/hardware.json) instead
    /// of the simulated site. The camera needs a build with `--features v4l`.
    #[arg(long)]
    hardware: Option<PathBuf>,
    /// Replay this recording (`.mcap`) as the camera, with the calibration it carries, on the
    /// simulated site's links (nothing is recorded).
    #[arg(long, value_name = "FILE", conflicts_with = "hardware")]
    replay: Option<PathBuf>,
    /// The recordings folder: every docking attempt whole, and the last minutes while idle
    /// (CONTRACT.md "Recordings").
    #[arg(long, value_name = "DIR", default_value = "recordings")]
    recordings: PathBuf,
    /// Record nothing.
    #[arg(long, conflicts_with = "replay")]
    no_recording: bool,
}

/// `atrs` with no subcommand: the app with every default.
#[derive(Debug, Parser)]
struct AppOnly {
    #[command(flatten)]
    app: AppArgs,
}

/// `atrs app --screen`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum StartScreen {
    /// The driver's dashboard.
    Dashboard,
    /// The technician's calibration screen.
    Calibration,
    /// The field engineer's diagnosis screen (with `--replay`, on the recording replayed).
    Diagnosis,
}

/// Arguments shared by the commands that read a calibration.
#[derive(Debug, clap::Args)]
pub struct CalibArg {
    /// Calibration directory holding camera.json and site.json.
    #[arg(long, default_value = "calib")]
    calib: PathBuf,
}

impl CalibArg {
    /// The calibration folder.
    pub fn dir(&self) -> &std::path::Path {
        &self.calib
    }

    fn load(&self) -> anyhow::Result<Calibration> {
        Calibration::load(&self.calib)
            .with_context(|| format!("bad calibration in {}", self.calib.display()))
    }
}

/// Parses the arguments and runs the command; prints errors as one line on stderr.
pub fn run() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        None => run_app(&AppOnly::parse_from(["atrs"]).app),
        Some(Command::App(args)) => run_app(&args),
        Some(Command::Locate(args)) => vision_cmds::locate(&args),
        Some(Command::Track(args)) => vision_cmds::track(&args),
        Some(Command::Diagnose(args)) => diagnose::run(&args),
        Some(Command::Render(args)) => render::run(&args),
        Some(Command::Bench(args)) => bench::run(&args),
        Some(Command::Montecarlo(args)) => montecarlo::run(&args),
        Some(Command::Simulate(args)) => simulate::run(&args),
        Some(Command::Merge(args)) => merge::run(&args),
        Some(Command::Campaign(args)) => campaign::run(&args),
        Some(Command::Calibrate(args)) => calibrate::run(&args),
        Some(Command::Check(args)) => drift::check(&args),
        Some(Command::Template(args)) => template::run(&args),
        Some(Command::EmulateChair(args)) => emulate::chair(&args),
        Some(Command::EmulateLift(args)) => emulate::lift(&args),
        Some(Command::Cameras(args)) => cameras::run(&args),
    };
    result.unwrap_or_else(|error| {
        eprintln!("atrs: {error:#}");
        ExitCode::FAILURE
    })
}

/// The headless build (no `gui` feature) has no app to start.
#[cfg(not(feature = "gui"))]
fn run_app(_args: &AppArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!(
        "this atrs is the headless build (no `gui` feature): it has no app; run a subcommand \
         such as `atrs simulate` (`atrs help` lists them)"
    )
}

#[cfg(feature = "gui")]
fn run_app(args: &AppArgs) -> anyhow::Result<ExitCode> {
    let recording = args
        .replay
        .as_deref()
        .map(crate::record::Recording::read)
        .transpose()?;
    let calib = match &recording {
        Some(recording) => recording.calibration()?,
        None => args.calib.load()?,
    };
    let site = match (&args.hardware, args.links) {
        (Some(path), _) => Site::Vehicle(path.clone()),
        (None, SiteLinks::Simulated) => Site::Simulated,
        (None, SiteLinks::Serial) => Site::Emulated,
    };
    let mut setup = engine_setup(&calib, &site).context("the engine's site did not start")?;
    let mut recorder_status = None;
    match recording {
        Some(recording) => {
            crate::record::replay::replay_into(&mut setup.outside, recording.frames);
        }
        None if !args.no_recording => {
            let config = crate::record::thread::RecorderConfig::new(
                args.recordings.clone(),
                args.calib.calib.clone(),
            );
            let recorder = crate::record::thread::spawn(config, calib.clone())
                .with_context(|| format!("cannot record into {}", args.recordings.display()))?;
            recorder_status = Some(recorder.status());
            setup.sink = Some(Box::new(recorder));
        }
        None => {}
    }
    let screen = match args.screen {
        StartScreen::Dashboard => crate::ui::Screen::Dashboard,
        StartScreen::Calibration => crate::ui::Screen::Calibration,
        StartScreen::Diagnosis => crate::ui::Screen::Diagnosis,
    };
    let board_camera = match site {
        Site::Vehicle(_) => None,
        Site::Simulated | Site::Emulated => Some(crate::sites::simulated_board_camera(&calib)),
    };
    let start = crate::ui::AppStart {
        calib_dir: args.calib.calib.clone(),
        dock: args.dock,
        screen,
        board_camera,
        recording: recorder_status,
        recordings_dir: args.recordings.clone(),
        open_recording: args.replay.clone(),
    };
    crate::ui::run(&calib, setup, start)
        .map_err(|e| anyhow::anyhow!("the app could not start: {e}"))?;
    Ok(ExitCode::SUCCESS)
}

/// Parses "a,b" or "a,b,c" lists of numbers for flags such as `--pose X,Y,THETA`.
fn parse_numbers<const N: usize>(text: &str) -> Result<[f64; N], String> {
    let values: Result<Vec<f64>, _> = text.split(',').map(|s| s.trim().parse::<f64>()).collect();
    let values = values.map_err(|e| format!("`{text}`: {e}"))?;
    let count = values.len();
    let array: [f64; N] = values
        .try_into()
        .map_err(|_| format!("`{text}`: expected {N} comma-separated numbers, got {count}"))?;
    match array.iter().all(|v| v.is_finite()) {
        true => Ok(array),
        false => Err(format!("`{text}`: numbers must be finite")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn number_lists_parse_and_bad_ones_say_why() {
        assert_eq!(parse_numbers::<3>("-1.8, 0,0.1"), Ok([-1.8, 0.0, 0.1]));
        assert!(
            parse_numbers::<3>("1,2")
                .unwrap_err()
                .contains("expected 3")
        );
        assert!(parse_numbers::<2>("1,x").unwrap_err().contains("`1,x`"));
        assert!(parse_numbers::<2>("1,inf").is_err());
    }

    #[test]
    fn the_command_line_definition_is_consistent() {
        use clap::CommandFactory;
        Cli::command().debug_assert();
    }
}
