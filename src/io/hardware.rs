//! `calib/hardware.json`: where the vehicle's hardware is and how to talk to it (camera device,
//! the chair's and the lift's serial ports, baud rates, timeouts). Validated on load; errors
//! name the file and the field (the same checker as the calibration files).

use crate::calib::{CalibError, Checker, parse_json, read_json};
use crate::control::kinematics::MAX_CHAIR_RESPONSE_TIME_S;
use serde::Deserialize;
use std::path::Path;

/// Baud rates the RF modem and the lift controller support.
const STANDARD_BAUDS: [u32; 7] = [9_600, 19_200, 38_400, 57_600, 115_200, 230_400, 460_800];
/// The field names of each serial link, for errors.
const CHAIR_FIELDS: [&str; 3] = ["chair.port", "chair.baud", "chair.timeout_s"];
const LIFT_FIELDS: [&str; 3] = ["lift.port", "lift.baud", "lift.timeout_s"];
/// Timeouts above this would let the chair run blind too long, seconds.
const MAX_TIMEOUT_S: f64 = 2.0;
/// The camera's frame rate range, frames per second.
const MIN_FPS: f64 = 1.0;
const MAX_FPS: f64 = 240.0;
/// The longest manual exposure, microseconds (one second).
const MAX_EXPOSURE_US: f64 = 1e6;
/// The largest manual gain in the camera's units.
const MAX_GAIN: i64 = 1_000_000;

/// The camera's device and the mode the vision wants.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraDevice {
    pub device: String,
    pub fps: f64,
    /// Manual exposure time, microseconds (absent: the engine's exposure loop sets it, aimed at
    /// the fiducials).
    #[serde(default)]
    pub exposure_us: Option<f64>,
    /// Sensor gain in the camera's own units (absent: its default).
    #[serde(default)]
    pub gain: Option<i64>,
}

/// A serial link.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SerialDevice {
    pub port: String,
    pub baud: u32,
    /// Silence after which the link counts as lost, seconds.
    pub timeout_s: f64,
}

/// The whole file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HardwareConfig {
    pub camera: CameraDevice,
    pub chair: SerialDevice,
    pub lift: SerialDevice,
    /// How long the chair takes to follow a change of command, seconds: the time constant of
    /// its speed's first-order response, measured on the vehicle (optional; 0: at once). The
    /// engine expects the chair's motion through it ([`crate::engine::EngineConfig`]).
    #[serde(default)]
    pub chair_response_time_s: f64,
}

impl HardwareConfig {
    /// Loads and validates a `hardware.json`.
    pub fn load(path: &Path) -> Result<Self, CalibError> {
        let config: Self = read_json(path)?;
        config.validate(path)
    }

    /// Parses and validates the bytes of a `hardware.json` read from `path` (named in errors).
    pub fn parse(path: &Path, bytes: &[u8]) -> Result<Self, CalibError> {
        let config: Self = parse_json(path, bytes)?;
        config.validate(path)
    }

    fn validate(self, path: &Path) -> Result<Self, CalibError> {
        let config = self;
        let check = Checker { path };
        if config.camera.device.trim().is_empty() {
            return Err(check.fail("camera.device", "is empty"));
        }
        check.within("camera.fps", config.camera.fps, MIN_FPS..=MAX_FPS)?;
        if let Some(exposure_us) = config.camera.exposure_us {
            check.within("camera.exposure_us", exposure_us, 1.0..=MAX_EXPOSURE_US)?;
        }
        if config
            .camera
            .gain
            .is_some_and(|gain| !(0..=MAX_GAIN).contains(&gain))
        {
            return Err(check.fail("camera.gain", format!("must be 0 to {MAX_GAIN}")));
        }
        for ([port, baud, timeout], link) in
            [(CHAIR_FIELDS, &config.chair), (LIFT_FIELDS, &config.lift)]
        {
            if link.port.trim().is_empty() {
                return Err(check.fail(port, "is empty"));
            }
            if !STANDARD_BAUDS.contains(&link.baud) {
                return Err(check.fail(
                    baud,
                    format!("must be one of {STANDARD_BAUDS:?}, got {}", link.baud),
                ));
            }
            check.positive(timeout, link.timeout_s)?;
            if link.timeout_s > MAX_TIMEOUT_S {
                return Err(check.fail(
                    timeout,
                    format!("must be at most {MAX_TIMEOUT_S} s, got {}", link.timeout_s),
                ));
            }
        }
        if !(0.0..=MAX_CHAIR_RESPONSE_TIME_S).contains(&config.chair_response_time_s) {
            return Err(check.fail(
                "chair_response_time_s",
                format!("must be 0 to {MAX_CHAIR_RESPONSE_TIME_S} s"),
            ));
        }
        Ok(config)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn load_text(name: &str, text: &str) -> Result<HardwareConfig, CalibError> {
        let scratch = tempfile::Builder::new().prefix(name).tempdir().unwrap();
        let dir = scratch.path();
        let path = dir.join("hardware.json");
        std::fs::write(&path, text).unwrap();
        HardwareConfig::load(&path)
    }

    fn committed() -> String {
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("calib/hardware.json"))
            .unwrap()
    }

    #[test]
    fn the_committed_hardware_file_is_valid() {
        let config = HardwareConfig::load(
            &Path::new(env!("CARGO_MANIFEST_DIR")).join("calib/hardware.json"),
        )
        .unwrap();
        assert_eq!(config.camera.fps, 15.0);
        assert_eq!(config.chair.timeout_s, 0.5);
    }

    #[test]
    fn a_bad_baud_rate_names_its_field() {
        let error = load_text("baud", &committed().replacen("19200", "12345", 1)).unwrap_err();
        assert!(
            error.to_string().contains("`lift.baud` must be one of"),
            "{error}"
        );
    }

    #[test]
    fn the_chair_response_time_is_optional_and_checked() {
        assert_eq!(
            HardwareConfig::parse(Path::new("h.json"), committed().as_bytes())
                .unwrap()
                .chair_response_time_s,
            0.0
        );
        let with = |value: &str| {
            committed().replacen(
                "\"lift\":",
                &format!("\"chair_response_time_s\": {value}, \"lift\":"),
                1,
            )
        };
        let config = load_text("response", &with("0.2")).unwrap();
        assert_eq!(config.chair_response_time_s, 0.2);
        let error = load_text("slow", &with("5")).unwrap_err();
        assert!(
            error
                .to_string()
                .contains("`chair_response_time_s` must be 0 to"),
            "{error}"
        );
    }

    #[test]
    fn a_long_timeout_is_refused() {
        let error = load_text("timeout", &committed().replacen("0.5", "9.0", 1)).unwrap_err();
        assert!(
            error
                .to_string()
                .contains("`chair.timeout_s` must be at most"),
            "{error}"
        );
    }

    #[test]
    fn exposure_and_gain_are_optional_and_checked() {
        let manual = committed().replacen(
            "\"fps\": 15.0",
            "\"fps\": 15.0, \"exposure_us\": 800, \"gain\": 4",
            1,
        );
        let config = load_text("manual", &manual).unwrap();
        assert_eq!(config.camera.exposure_us, Some(800.0));
        assert_eq!(config.camera.gain, Some(4));
        let bad = committed().replacen("\"fps\": 15.0", "\"fps\": 15.0, \"exposure_us\": -1", 1);
        let error = load_text("exposure", &bad).unwrap_err();
        assert!(error.to_string().contains("camera.exposure_us"), "{error}");
    }

    #[test]
    fn unknown_fields_and_missing_ones_are_errors() {
        let error =
            load_text("unknown", &committed().replacen("\"fps\"", "\"frames\"", 1)).unwrap_err();
        assert!(error.to_string().contains("hardware.json"), "{error}");
    }
}
