//! Where the engine runs, built in one place for the app, the CLI and the tests: the simulated
//! site (the default: links modelled in process), the emulated site (the vehicle's real serial
//! links over pseudo-terminals to the chair and lift emulators, in real time) and the vehicle
//! (`calib/hardware.json`). Each gives an [`EngineSetup`]: the engine's outside world, its
//! configuration and how its frames are paced.

use crate::calib::{CalibError, Calibration};
use crate::engine::{EngineConfig, EngineSetup, Pacing};
use crate::io::hardware::HardwareConfig;
use crate::io::vehicle::{VehicleError, vehicle_outside};
use crate::sim::emulated::{EmulatedConfig, emulated_site};
use crate::sim::render::Renderer;
use crate::sim::site::{SiteConfig, simulated_site};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The seed of the app's simulated and emulated sites (their noise and random placements).
const APP_SITE_SEED: u64 = 1;
/// The light the app's sites start in, kilolux (overcast daylight).
const APP_SITE_LUX_KLUX: f64 = 30.0;

/// Where the engine runs.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Site {
    /// The simulated site, its world advancing one period per frame.
    Simulated,
    /// The simulated site behind the real serial links and both emulators, in real time.
    Emulated,
    /// The vehicle's hardware, described by this file.
    Vehicle(PathBuf),
}

/// Errors of building a site.
#[derive(Debug, thiserror::Error)]
pub enum SiteError {
    /// The hardware file is unreadable or invalid (the error names the field).
    #[error(transparent)]
    Hardware(#[from] CalibError),
    /// A port or the camera of the hardware file did not open.
    #[error("cannot open the hardware of {}", path.display())]
    Vehicle {
        path: PathBuf,
        #[source]
        source: VehicleError,
    },
    /// The pseudo-terminals of the emulated site could not be made.
    #[error("cannot start the emulated site")]
    Emulated(#[source] std::io::Error),
}

/// The engine's set-up on `site`.
pub fn engine_setup(calib: &Calibration, site: &Site) -> Result<EngineSetup, SiteError> {
    match site {
        Site::Simulated => Ok(simulated_engine(calib)),
        Site::Emulated => emulated_engine(calib),
        Site::Vehicle(path) => vehicle_engine(calib, path),
    }
}

/// The simulated site's calibration board, seen through the site's camera (its true lens).
pub fn simulated_board_camera(calib: &Calibration) -> Box<dyn crate::calibrate::BoardCamera> {
    let lens = crate::calibrate::Intrinsics::of_camera(&calib.camera);
    Box::new(crate::sim::board_bench::BoardBench::new(
        &lens,
        crate::sim::board_bench::SIMULATED_BOARD,
    ))
}

/// The simulated site, whole frames (the app shows them), at 15 Hz of wall-clock time.
pub fn simulated_engine(calib: &Calibration) -> EngineSetup {
    let site = SiteConfig {
        seed: APP_SITE_SEED,
        lux_klux: APP_SITE_LUX_KLUX,
        ..SiteConfig::at_handoff(calib)
    };
    EngineSetup {
        outside: simulated_site(calib, Arc::new(Renderer::new(calib)), site),
        config: EngineConfig::for_site(calib),
        pacing: Pacing::RealTime,
        sink: None,
    }
}

/// The simulated site behind the real serial links; its camera paces the engine.
fn emulated_engine(calib: &Calibration) -> Result<EngineSetup, SiteError> {
    let site = EmulatedConfig {
        seed: APP_SITE_SEED,
        lux_klux: APP_SITE_LUX_KLUX,
        chair: calib.site.handoff_pose,
        full_frames: true,
    };
    let renderer = Arc::new(Renderer::new(calib));
    let outside = emulated_site(calib, renderer, site).map_err(SiteError::Emulated)?;
    Ok(EngineSetup {
        outside,
        config: EngineConfig::for_site(calib),
        pacing: Pacing::ByCamera,
        sink: None,
    })
}

/// The vehicle: its links from the hardware file, the chair's silence timeout and response time
/// from there too, and the camera pacing the engine.
fn vehicle_engine(calib: &Calibration, path: &Path) -> Result<EngineSetup, SiteError> {
    let hardware = HardwareConfig::load(path)?;
    let outside = vehicle_outside(calib, &hardware).map_err(|source| SiteError::Vehicle {
        path: path.to_owned(),
        source,
    })?;
    Ok(EngineSetup {
        outside,
        config: EngineConfig {
            link_silent_s: hardware.chair.timeout_s,
            chair_response_time_s: hardware.chair_response_time_s,
            // A manual exposure in hardware.json is the technician's choice: the loop stays off.
            exposure: match hardware.camera.exposure_us {
                Some(_) => None,
                None => EngineConfig::for_site(calib).exposure,
            },
            ..EngineConfig::for_site(calib)
        },
        pacing: Pacing::ByCamera,
        sink: None,
    })
}
