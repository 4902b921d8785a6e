//! `atrs emulate-chair --port PATH` and `atrs emulate-lift --port PATH`: the chair's firmware or
//! the lift controller on a serial device (or one end of a pseudo-terminal pair), in real time,
//! so that the vehicle side can be run against them. Each prints what it is doing whenever that
//! changes.

use super::bounds;
use crate::engine::links::LiftStatus;
use crate::geometry::Pose;
use crate::sim::chair_emulator::{ChairEmulator, EMULATOR_RATE_HZ};
use crate::sim::lift::SimLift;
use crate::sim::lift_emulator::LiftEmulator;
use anyhow::Context;
use serialport::SerialPort;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// Where the emulated chair starts, in the world frame: behind the lift, facing it.
const CHAIR_START: Pose = Pose {
    x_m: -1.8,
    y_m: 0.0,
    theta_rad: 0.0,
};

/// The serial port and run time of an emulator.
#[derive(Debug, clap::Args)]
pub struct EmulatorArgs {
    /// Serial device or pseudo-terminal to listen on.
    #[arg(long)]
    port: PathBuf,
    /// Baud rate (calib/hardware.json: 57600 for the chair's RF modem, 19200 for the lift).
    #[arg(long)]
    baud: Option<u32>,
    /// Stop after this many seconds, 0 to 604800 (default: run until killed).
    #[arg(long, value_parser = bounds::emulator_seconds)]
    seconds: Option<f64>,
}

#[derive(Debug, clap::Args)]
pub struct EmulateLiftArgs {
    #[command(flatten)]
    port: EmulatorArgs,
    /// Start with the chair docked and the lock engaged (to try raising and stowing).
    #[arg(long)]
    locked: bool,
}

/// The default baud rates of the committed `calib/hardware.json`.
const CHAIR_BAUD: u32 = 57_600;
const LIFT_BAUD: u32 = 19_200;

pub fn chair(args: &EmulatorArgs) -> anyhow::Result<ExitCode> {
    let port = open(args, CHAIR_BAUD, "chair emulator")?;
    let mut emulator = ChairEmulator::new(port, CHAIR_START);
    run_loop(args, |now_s, dt_s| {
        emulator.step(now_s, dt_s)?;
        let executing = emulator.executing();
        Ok(format!(
            "chair executing {:.2} m/s, {:.2} rad/s",
            executing.speed_mps, executing.turn_rate_radps
        ))
    })
}

pub fn lift(args: &EmulateLiftArgs) -> anyhow::Result<ExitCode> {
    let port = open(&args.port, LIFT_BAUD, "lift emulator")?;
    let mut lift = SimLift::at_ground();
    lift.lock_engaged = args.locked;
    let mut emulator = LiftEmulator::new(port, lift);
    run_loop(&args.port, |_, dt_s| {
        emulator.step(dt_s)?;
        Ok(describe(&emulator.lift.status()))
    })
}

fn describe(status: &LiftStatus) -> String {
    let lock = if status.lock_engaged {
        "engaged"
    } else {
        "open"
    };
    format!(
        "lift {:?} at {:.0} % height, lock {lock}",
        status.position,
        100.0 * status.height_fraction
    )
}

fn open(args: &EmulatorArgs, default_baud: u32, what: &str) -> anyhow::Result<Box<dyn SerialPort>> {
    let path = args.port.to_string_lossy().into_owned();
    let baud = args.baud.unwrap_or(default_baud);
    let port = serialport::new(&path, baud)
        .timeout(Duration::from_millis(1))
        .open()
        .with_context(|| format!("cannot open the serial port {path}"))?;
    eprintln!("atrs: {what} on {path} at {baud} baud");
    Ok(port)
}

/// Steps an emulator at [`EMULATOR_RATE_HZ`] on measured time until `--seconds` have passed,
/// printing its one-line state whenever it changes.
fn run_loop(
    args: &EmulatorArgs,
    mut step: impl FnMut(f64, f64) -> std::io::Result<String>,
) -> anyhow::Result<ExitCode> {
    let start = Instant::now();
    let period = Duration::from_secs_f64(1.0 / EMULATOR_RATE_HZ);
    let mut last_s = 0.0;
    let mut reported = String::new();
    while args.seconds.is_none_or(|limit| last_s < limit) {
        let now_s = start.elapsed().as_secs_f64();
        let state = step(now_s, now_s - last_s)
            .with_context(|| format!("serial port {}", args.port.display()))?;
        if state != reported {
            eprintln!("atrs: {state}");
            reported = state;
        }
        last_s = now_s;
        std::thread::sleep(period);
    }
    Ok(ExitCode::SUCCESS)
}
