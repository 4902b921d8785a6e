//! `atrs cameras`: the V4L2 cameras present, with the modes the vision could use and their
//! controls (exposure, gain, ...) with current values; one JSON line per camera with `--json`.
//! Needs a build with `--features v4l`; without it, says so.

use std::process::ExitCode;

/// The size asked of stepwise cameras when listing their modes (the calibrated camera's).
#[cfg(feature = "v4l")]
const LISTING_SIZE: (u32, u32) = (1024, 768);

#[derive(Debug, clap::Args)]
pub struct CamerasArgs {
    /// Describe only this device (an error if it is missing or busy).
    #[arg(long)]
    device: Option<String>,
    /// One JSON line per camera instead of text.
    #[arg(long)]
    json: bool,
}

#[cfg(not(feature = "v4l"))]
pub fn run(_args: &CamerasArgs) -> anyhow::Result<ExitCode> {
    Err(crate::io::vehicle::VehicleError::NoCameraSupport.into())
}

#[cfg(feature = "v4l")]
pub fn run(args: &CamerasArgs) -> anyhow::Result<ExitCode> {
    use crate::io::v4l_camera::{describe, device_paths};
    let Some(device) = &args.device else {
        let paths = device_paths();
        if paths.is_empty() {
            eprintln!("atrs: no V4L2 cameras (/dev/video*) on this machine");
        }
        for path in paths {
            // One unusable device (busy, not a capture device) does not hide the others.
            match describe(&path, LISTING_SIZE) {
                Ok(info) => print_camera(&info, args.json)?,
                Err(error) => eprintln!("atrs: {error}"),
            }
        }
        return Ok(ExitCode::SUCCESS);
    };
    print_camera(&describe(device, LISTING_SIZE)?, args.json)?;
    Ok(ExitCode::SUCCESS)
}

#[cfg(feature = "v4l")]
fn print_camera(info: &crate::io::v4l_camera::CameraInfo, json: bool) -> anyhow::Result<()> {
    if json {
        println!("{}", serde_json::to_string(info)?);
        return Ok(());
    }
    println!("{} ({})", info.path, info.name);
    println!("  modes: {}", info.modes.join(", "));
    for control in &info.controls {
        let value = control.value.map_or("-".into(), |v| v.to_string());
        println!(
            "  {:<32} {value:>8}  (range {}..{}, default {})",
            control.name, control.minimum, control.maximum, control.default
        );
    }
    Ok(())
}
