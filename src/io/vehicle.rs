//! The engine's outside world on the vehicle, from `calib/hardware.json`: the chair's RF serial
//! link, the lift controller's serial link, the V4L2 camera (cargo feature `v4l`) and the wall
//! clock the camera stamps its frames in. The serial ports open first, so that a build without
//! the camera still checks them.

use super::hardware::{HardwareConfig, SerialDevice};
use super::serial_chair::SerialChairLink;
use super::serial_lift::SerialLiftLink;
use crate::calib::Calibration;
use crate::engine::Outside;
use crate::engine::links::{FrameSource, RealClock};
use serialport::SerialPort;
use std::time::Duration;

/// Serial reads wait at most this long (the links read what is there, then return).
const SERIAL_READ_TIMEOUT: Duration = Duration::from_millis(1);

/// Errors of opening the vehicle's hardware.
#[derive(Debug, thiserror::Error)]
pub enum VehicleError {
    /// This binary was built without V4L2 capture.
    #[error(
        "this build has no camera capture: build it with `cargo build --release --features v4l` (needs libclang, see README)"
    )]
    NoCameraSupport,
    /// The camera did not open.
    #[cfg(feature = "v4l")]
    #[error(transparent)]
    Camera(#[from] super::v4l_camera::CameraError),
    /// A serial port did not open.
    #[error("the {link} serial port {port} did not open: {reason}")]
    Serial {
        link: &'static str,
        port: String,
        reason: String,
    },
}

/// Opens the vehicle's links. No simulation controls: `site` is `None`.
pub fn vehicle_outside(
    calib: &Calibration,
    hardware: &HardwareConfig,
) -> Result<Outside, VehicleError> {
    let clock = RealClock::default();
    let chair = open_port("chair", &hardware.chair)?;
    let lift = open_port("lift", &hardware.lift)?;
    let source = open_camera(calib, hardware, clock)?;
    let lift_timeout = Duration::from_secs_f64(hardware.lift.timeout_s);
    Ok(Outside {
        source,
        chair: Box::new(SerialChairLink::new(chair)),
        lift: Box::new(SerialLiftLink::with_clock(
            lift,
            lift_timeout,
            Box::new(clock),
        )),
        clock: Box::new(clock),
        timer: Box::new(clock),
        site: None,
    })
}

fn open_port(
    link: &'static str,
    device: &SerialDevice,
) -> Result<Box<dyn SerialPort>, VehicleError> {
    serialport::new(&device.port, device.baud)
        .timeout(SERIAL_READ_TIMEOUT)
        .open()
        .map_err(|error| VehicleError::Serial {
            link,
            port: device.port.clone(),
            reason: error.description,
        })
}

#[cfg(feature = "v4l")]
fn open_camera(
    calib: &Calibration,
    hardware: &HardwareConfig,
    clock: RealClock,
) -> Result<Box<dyn FrameSource>, VehicleError> {
    use super::v4l_camera::{CameraControls, V4lCamera};
    let controls = CameraControls {
        exposure_us: hardware.camera.exposure_us,
        gain: hardware.camera.gain,
    };
    let size = (calib.camera.image_width, calib.camera.image_height);
    let camera = V4lCamera::open(
        &hardware.camera.device,
        size,
        hardware.camera.fps,
        controls,
        clock,
    )?;
    Ok(Box::new(camera))
}

#[cfg(not(feature = "v4l"))]
fn open_camera(
    _calib: &Calibration,
    _hardware: &HardwareConfig,
    _clock: RealClock,
) -> Result<Box<dyn FrameSource>, VehicleError> {
    Err(VehicleError::NoCameraSupport)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serialport::TTYPort;
    use std::path::Path;

    fn committed() -> HardwareConfig {
        HardwareConfig::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("calib/hardware.json"))
            .unwrap()
    }

    fn error_of(hardware: &HardwareConfig) -> String {
        let calib = Calibration::nominal().unwrap();
        vehicle_outside(&calib, hardware)
            .err()
            .expect("no vehicle here")
            .to_string()
    }

    #[test]
    fn a_missing_serial_port_is_named_in_the_error() {
        let mut hardware = committed();
        hardware.chair.port = "/dev/atrs-no-such-port".into();
        let error = error_of(&hardware);
        assert!(
            error.contains("the chair serial port /dev/atrs-no-such-port did not open"),
            "{error}"
        );
    }

    #[test]
    fn with_the_ports_present_the_camera_is_what_fails_here() {
        let (_chair_far, chair) = TTYPort::pair().unwrap();
        let (_lift_far, lift) = TTYPort::pair().unwrap();
        let mut hardware = committed();
        hardware.chair.port = chair.name().unwrap();
        hardware.lift.port = lift.name().unwrap();
        hardware.camera.device = "/dev/atrs-no-such-camera".into();
        let error = error_of(&hardware);
        if cfg!(feature = "v4l") {
            assert!(
                error.contains("camera /dev/atrs-no-such-camera: no such device"),
                "{error}"
            );
        } else {
            assert!(error.contains("--features v4l"), "{error}");
        }
    }
}
