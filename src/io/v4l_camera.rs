//! The vehicle's camera over V4L2 (cargo feature `v4l`; bindgen needs libclang to build it):
//! open a device, negotiate the calibrated size (or the nearest) in GREY, YUYV or MJPEG at the
//! configured rate, set manual exposure and gain (the paper regulated shutter and gain), and
//! deliver gray frames stamped in the engine's clock. `atrs cameras` lists what is there.
//!
//! Only two buffers are queued: a consumer that falls behind then gets a recent frame, not a
//! queue of old ones (the engine's stale-frame watchdog still checks the stamp).

use super::capture::{CaptureError, CaptureMode, PixelFormat, choose_mode, to_gray};
use crate::camera::exposure::{CameraSettings, ExposureConfig};
use crate::engine::links::{Clock, Frame, FrameSource, LinkError, RealClock};
use serde::Serialize;
use std::sync::Arc;
use std::time::Duration;
use v4l::buffer::{Flags, Type};
use v4l::control::{Control, Value};
use v4l::framesize::FrameSizeEnum;
use v4l::io::mmap::Stream;
use v4l::io::traits::CaptureStream;
use v4l::v4l_sys;
use v4l::video::Capture;
use v4l::video::capture::Parameters;
use v4l::{Device, Format, FourCC};

/// Buffers queued with the driver.
const BUFFERS: u32 = 2;
/// A camera that delivers nothing for this long has failed.
const FRAME_TIMEOUT: Duration = Duration::from_secs(1);
/// V4L2's absolute exposure counts in units of 100 microseconds.
const EXPOSURE_UNIT_US: f64 = 100.0;
/// `EBUSY`: another process has the device streaming.
const EBUSY: i32 = 16;

/// Errors of the V4L2 camera; each names the device.
#[derive(Debug, thiserror::Error)]
pub enum CameraError {
    /// No device at the path.
    #[error("camera {path}: no such device (`atrs cameras` lists the cameras present)")]
    Missing { path: String },
    /// The device is streaming for another program.
    #[error("camera {path} is busy: another program is using it")]
    Busy { path: String },
    /// The user may not open it.
    #[error("camera {path}: permission denied (the user needs the `video` group)")]
    NoPermission { path: String },
    /// An ioctl failed.
    #[error("camera {path}: cannot {what}: {reason}")]
    Device {
        path: String,
        what: &'static str,
        reason: std::io::Error,
    },
    /// The device offers nothing the vision can use.
    #[error("camera {path}: {reason}")]
    Format { path: String, reason: CaptureError },
}

/// Sorts an I/O error of the device at `path` into what a person can act on.
fn classify(path: &str, what: &'static str, reason: std::io::Error) -> CameraError {
    let path = path.to_owned();
    match (reason.kind(), reason.raw_os_error()) {
        (std::io::ErrorKind::NotFound, _) => CameraError::Missing { path },
        (std::io::ErrorKind::PermissionDenied, _) => CameraError::NoPermission { path },
        (_, Some(EBUSY)) => CameraError::Busy { path },
        _ => CameraError::Device { path, what, reason },
    }
}

/// Exposure and gain; `None` leaves the camera's own (automatic) setting.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CameraControls {
    pub exposure_us: Option<f64>,
    pub gain: Option<i64>,
}

/// The sizes a device offers for one format: each discrete size, and for a stepwise range the
/// size in it nearest `wanted` (width, height).
pub fn modes_of(
    format: PixelFormat,
    sizes: &[FrameSizeEnum],
    wanted: (u32, u32),
) -> Vec<CaptureMode> {
    let nearest_in = |want: u32, min: u32, max: u32, step: u32| {
        let clamped = want.clamp(min, max);
        min + (clamped - min) / step.max(1) * step.max(1)
    };
    sizes
        .iter()
        .map(|size| match size {
            FrameSizeEnum::Discrete(d) => (d.width, d.height),
            FrameSizeEnum::Stepwise(s) => (
                nearest_in(wanted.0, s.min_width, s.max_width, s.step_width),
                nearest_in(wanted.1, s.min_height, s.max_height, s.step_height),
            ),
        })
        .map(|(width, height)| CaptureMode {
            format,
            width,
            height,
        })
        .collect()
}

/// The frame's exposure time in the engine's clock: the driver's monotonic stamp when it gives
/// one (`clock_offset_s` = monotonic time minus engine time), else when it was dequeued.
fn exposure_time_s(flags: Flags, stamp_s: f64, clock_offset_s: f64, dequeued_s: f64) -> f64 {
    let monotonic = (flags & Flags::TIMESTAMP_MASK) == Flags::TIMESTAMP_MONOTONIC;
    if monotonic && stamp_s > 0.0 {
        stamp_s - clock_offset_s
    } else {
        dequeued_s
    }
}

/// `CLOCK_MONOTONIC` now, the clock V4L2 stamps buffers in, seconds.
fn monotonic_now_s() -> f64 {
    let mut now = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // One of the crate's documented unsafe sites (Cargo.toml [lints]).
    // SAFETY: clock_gettime writes one timespec through a valid pointer; CLOCK_MONOTONIC always
    // exists on Linux.
    #[allow(unsafe_code)]
    unsafe {
        libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut now)
    };
    now.tv_sec as f64 + now.tv_nsec as f64 * 1e-9
}

/// An open, streaming V4L2 camera.
pub struct V4lCamera {
    stream: Stream<'static>,
    device: Device,
    mode: CaptureMode,
    path: String,
    clock: RealClock,
    clock_offset_s: f64,
    /// The device's gain control range, when it has one.
    gain_range: Option<(i64, i64)>,
    /// The exposure (driver units) and gain (device units) last set, so that an unchanged
    /// setting costs no ioctl.
    applied: Option<(i64, Option<i64>)>,
}

impl V4lCamera {
    /// Opens `path`, negotiates the mode nearest `width` x `height` at `fps`, applies `controls`
    /// and starts streaming; frames are stamped in `clock`.
    pub fn open(
        path: &str,
        (width, height): (u32, u32),
        fps: f64,
        controls: CameraControls,
        clock: RealClock,
    ) -> Result<Self, CameraError> {
        let device = Device::with_path(path).map_err(|e| classify(path, "open it", e))?;
        let offered = offered_modes(&device, path, (width, height))?;
        let mode = choose_mode(&offered, width, height).map_err(|reason| CameraError::Format {
            path: path.to_owned(),
            reason,
        })?;
        let fourcc = FourCC::new(fourcc_of(mode.format));
        let format = Format::new(mode.width, mode.height, fourcc);
        let set = device
            .set_format(&format)
            .map_err(|e| classify(path, "set the format", e))?;
        let mode = CaptureMode {
            width: set.width,
            height: set.height,
            ..mode
        };
        device
            .set_params(&Parameters::with_fps(fps.round().max(1.0) as u32))
            .map_err(|e| classify(path, "set the frame rate", e))?;
        let mut stream = Stream::with_buffers(&device, Type::VideoCapture, BUFFERS)
            .map_err(|e| classify(path, "map its buffers", e))?;
        stream.set_timeout(FRAME_TIMEOUT);
        let gain_range = device.query_controls().ok().and_then(|controls| {
            controls
                .iter()
                .find(|c| c.id == v4l_sys::V4L2_CID_GAIN)
                .map(|c| (c.minimum, c.maximum))
        });
        let camera = Self {
            stream,
            device,
            mode,
            path: path.to_owned(),
            clock,
            clock_offset_s: monotonic_now_s() - clock.now_s(),
            gain_range,
            applied: None,
        };
        camera.set_controls(controls)?;
        Ok(camera)
    }

    /// The negotiated mode.
    pub fn mode(&self) -> CaptureMode {
        self.mode
    }

    /// Manual exposure (switching automatic exposure off) and gain, where given.
    pub fn set_controls(&self, controls: CameraControls) -> Result<(), CameraError> {
        if let Some(exposure_us) = controls.exposure_us {
            let manual = i64::from(v4l_sys::v4l2_exposure_auto_type_V4L2_EXPOSURE_MANUAL);
            self.set(
                v4l_sys::V4L2_CID_EXPOSURE_AUTO,
                manual,
                "switch to manual exposure",
            )?;
            let units = (exposure_us / EXPOSURE_UNIT_US).round().max(1.0) as i64;
            self.set(
                v4l_sys::V4L2_CID_EXPOSURE_ABSOLUTE,
                units,
                "set the exposure",
            )?;
        }
        if let Some(gain) = controls.gain {
            self.set(v4l_sys::V4L2_CID_GAIN, gain, "set the gain")?;
        }
        Ok(())
    }

    fn set(&self, id: u32, value: i64, what: &'static str) -> Result<(), CameraError> {
        let control = Control {
            id,
            value: Value::Integer(value),
        };
        self.device
            .set_control(control)
            .map_err(|e| classify(&self.path, what, e))
    }
}

/// The device's gain units for the loop's gain `gain` (1 to `max_gain` times): V4L2 gain has
/// device units, taken as linear from the control's minimum (1x) to its maximum (`max_gain`).
fn device_gain(gain: f64, max_gain: f64, (minimum, maximum): (i64, i64)) -> i64 {
    let share = ((gain - 1.0) / (max_gain - 1.0).max(f64::EPSILON)).clamp(0.0, 1.0);
    minimum + (share * (maximum - minimum) as f64).round() as i64
}

impl FrameSource for V4lCamera {
    /// The loop's exposure as manual exposure in the driver's 100 us units, and its gain over
    /// the device's gain range (a device without a gain control keeps unity, and says so).
    fn set_camera_settings(&mut self, settings: CameraSettings) -> Option<CameraSettings> {
        let max_gain = ExposureConfig::default().max_gain;
        let units = (settings.exposure_s * 1e6 / EXPOSURE_UNIT_US)
            .round()
            .max(1.0) as i64;
        let gain = self
            .gain_range
            .map(|range| device_gain(settings.gain, max_gain, range));
        if self.applied != Some((units, gain)) {
            let controls = CameraControls {
                exposure_us: Some(units as f64 * EXPOSURE_UNIT_US),
                gain,
            };
            if let Err(error) = self.set_controls(controls) {
                log::warn!("the camera did not take the exposure: {error}");
                return None;
            }
            self.applied = Some((units, gain));
        }
        Some(CameraSettings {
            exposure_s: units as f64 * EXPOSURE_UNIT_US * 1e-6,
            gain: if gain.is_some() { settings.gain } else { 1.0 },
        })
    }

    fn next_frame(&mut self) -> Result<Frame, LinkError> {
        let (buffer, meta) = self.stream.next().map_err(|e| LinkError::Camera {
            device: self.path.clone(),
            detail: e.to_string(),
        })?;
        let dequeued_s = self.clock.now_s();
        let used = buffer.get(..meta.bytesused as usize).unwrap_or(buffer);
        let image = to_gray(used, self.mode).map_err(|e| LinkError::Camera {
            device: self.path.clone(),
            detail: e.to_string(),
        })?;
        let stamp_s = meta.timestamp.sec as f64 + meta.timestamp.usec as f64 * 1e-6;
        Ok(Frame {
            image: Arc::new(image),
            timestamp_s: exposure_time_s(meta.flags, stamp_s, self.clock_offset_s, dequeued_s),
        })
    }
}

const fn fourcc_of(format: PixelFormat) -> &'static [u8; 4] {
    match format {
        PixelFormat::Grey => b"GREY",
        PixelFormat::Yuyv => b"YUYV",
        PixelFormat::Mjpeg => b"MJPG",
    }
}

/// Every usable mode of a device.
fn offered_modes(
    device: &Device,
    path: &str,
    wanted: (u32, u32),
) -> Result<Vec<CaptureMode>, CameraError> {
    let formats = device
        .enum_formats()
        .map_err(|e| classify(path, "list its formats", e))?;
    let mut modes = Vec::new();
    for description in formats {
        let Some(format) = PixelFormat::from_fourcc(&description.fourcc.repr) else {
            continue;
        };
        let sizes = device
            .enum_framesizes(description.fourcc)
            .map_err(|e| classify(path, "list its frame sizes", e))?;
        let sizes: Vec<FrameSizeEnum> = sizes.into_iter().map(|s| s.size).collect();
        modes.extend(modes_of(format, &sizes, wanted));
    }
    Ok(modes)
}

/// One control of a camera, for `atrs cameras`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ControlInfo {
    pub id: u32,
    pub name: String,
    pub minimum: i64,
    pub maximum: i64,
    pub default: i64,
    /// The current value, for integer and boolean controls.
    pub value: Option<i64>,
}

/// A camera and what it offers, for `atrs cameras`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CameraInfo {
    pub path: String,
    pub name: String,
    /// Usable modes as "FORMAT WIDTHxHEIGHT".
    pub modes: Vec<String>,
    pub controls: Vec<ControlInfo>,
}

/// Describes the camera at `path` (sizes in stepwise ranges nearest `wanted`).
pub fn describe(path: &str, wanted: (u32, u32)) -> Result<CameraInfo, CameraError> {
    let device = Device::with_path(path).map_err(|e| classify(path, "open it", e))?;
    let caps = device
        .query_caps()
        .map_err(|e| classify(path, "query it", e))?;
    let modes = offered_modes(&device, path, wanted)?
        .iter()
        .map(|m| format!("{:?} {}x{}", m.format, m.width, m.height))
        .collect();
    let descriptions = device
        .query_controls()
        .map_err(|e| classify(path, "list its controls", e))?;
    let controls = descriptions
        .into_iter()
        .map(|d| ControlInfo {
            value: match device.control(d.id).map(|c| c.value) {
                Ok(Value::Integer(v)) => Some(v),
                Ok(Value::Boolean(b)) => Some(i64::from(b)),
                _ => None,
            },
            id: d.id,
            name: d.name,
            minimum: d.minimum,
            maximum: d.maximum,
            default: d.default,
        })
        .collect();
    Ok(CameraInfo {
        path: path.to_owned(),
        name: caps.card,
        modes,
        controls,
    })
}

/// The V4L2 device nodes present (`/dev/video*`), sorted.
pub fn device_paths() -> Vec<String> {
    let mut paths: Vec<String> = v4l::context::enum_devices()
        .iter()
        .map(|node| node.path().to_string_lossy().into_owned())
        .collect();
    paths.sort();
    paths
}

#[cfg(test)]
mod tests {
    use super::*;
    use v4l::framesize::{Discrete, Stepwise};

    #[test]
    fn the_loops_gain_spans_the_devices_gain_range() {
        assert_eq!(device_gain(1.0, 16.0, (0, 255)), 0);
        assert_eq!(device_gain(16.0, 16.0, (0, 255)), 255);
        assert_eq!(device_gain(8.5, 16.0, (16, 116)), 66);
        assert_eq!(
            device_gain(40.0, 16.0, (0, 100)),
            100,
            "clamped to the range"
        );
    }

    #[test]
    fn a_missing_device_is_a_clear_error_naming_it() {
        let error = V4lCamera::open(
            "/dev/atrs-no-such-camera",
            (1024, 768),
            15.0,
            CameraControls::default(),
            RealClock::default(),
        )
        .err()
        .expect("no such device");
        assert!(matches!(error, CameraError::Missing { .. }), "{error:?}");
        assert!(error.to_string().contains("/dev/atrs-no-such-camera"));
    }

    #[test]
    fn a_busy_device_says_so() {
        let busy = classify(
            "/dev/video0",
            "open it",
            std::io::Error::from_raw_os_error(EBUSY),
        );
        assert_eq!(
            busy.to_string(),
            "camera /dev/video0 is busy: another program is using it"
        );
        let other = classify(
            "/dev/video0",
            "set the format",
            std::io::Error::other("odd"),
        );
        assert!(other.to_string().contains("cannot set the format: odd"));
    }

    #[test]
    fn stepwise_sizes_give_the_nearest_size_on_the_step_grid() {
        let sizes = [
            FrameSizeEnum::Discrete(Discrete {
                width: 640,
                height: 480,
            }),
            FrameSizeEnum::Stepwise(Stepwise {
                min_width: 16,
                max_width: 4096,
                step_width: 16,
                min_height: 16,
                max_height: 600,
                step_height: 8,
            }),
        ];
        let modes = modes_of(PixelFormat::Yuyv, &sizes, (1024, 768));
        assert_eq!(
            modes
                .iter()
                .map(|m| (m.width, m.height))
                .collect::<Vec<_>>(),
            vec![(640, 480), (1024, 600)]
        );
    }

    #[test]
    fn monotonic_driver_stamps_are_moved_into_the_engine_clock() {
        let stamped = exposure_time_s(Flags::TIMESTAMP_MONOTONIC, 1000.25, 990.0, 10.5);
        assert!((stamped - 10.25).abs() < 1e-9);
        assert_eq!(
            exposure_time_s(Flags::TIMESTAMP_COPY, 1000.25, 990.0, 10.5),
            10.5
        );
        let offset = monotonic_now_s() - RealClock::default().now_s();
        assert!(offset >= 0.0, "monotonic time counts from boot");
    }
}
