//! `atrs emulate-chair --port PATH`: the chair emulator on a serial device (or one end of a
//! pseudo-terminal pair), in real time, so the vehicle side can be run against it.

use crate::geometry::Pose;
use crate::sim::chair_emulator::{ChairEmulator, EMULATOR_RATE_HZ};
use anyhow::Context;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

#[derive(Debug, clap::Args)]
pub struct EmulateChairArgs {
    /// Serial device or pseudo-terminal to listen on.
    #[arg(long)]
    port: PathBuf,
    #[arg(long, default_value_t = 57_600)]
    baud: u32,
    /// Stop after this many seconds (default: run until killed).
    #[arg(long)]
    seconds: Option<f64>,
}

pub fn run(args: &EmulateChairArgs) -> anyhow::Result<ExitCode> {
    let path = args.port.to_string_lossy().into_owned();
    let port = serialport::new(&path, args.baud)
        .timeout(Duration::from_millis(1))
        .open()
        .with_context(|| format!("cannot open the serial port {path}"))?;
    let mut emulator = ChairEmulator::new(port, Pose::new(-1.8, 0.0, 0.0));
    eprintln!("atrs: chair emulator on {path} at {} baud", args.baud);
    let start = Instant::now();
    let period = Duration::from_secs_f64(1.0 / EMULATOR_RATE_HZ);
    let mut reported = None;
    while args
        .seconds
        .is_none_or(|limit| start.elapsed().as_secs_f64() < limit)
    {
        emulator
            .step(start.elapsed().as_secs_f64(), period.as_secs_f64())
            .with_context(|| format!("serial port {path}"))?;
        let executing = emulator.executing();
        if reported != Some(executing) {
            eprintln!(
                "atrs: chair executing {:.2} m/s, {:.2} rad/s",
                executing.speed_mps, executing.turn_rate_radps
            );
            reported = Some(executing);
        }
        std::thread::sleep(period);
    }
    Ok(ExitCode::SUCCESS)
}
