//! The engine's drift checking ([`crate::drift`]): on the first frame after Dock is pressed, and
//! every few minutes while the chair is idle in the app. A camera that has moved since it was
//! calibrated refuses autonomous docking (Manual still drives); a check that cannot answer (the
//! platform covered, dusk) or a missing reference lets docking go on, said in the telemetry,
//! because the vision's own gates still stand between a wrong pose and the chair.

use crate::calib::Calibration;
use crate::drift::{DriftCheck, DriftReport, DriftVerdict};
use image::GrayImage;
use serde::Serialize;

/// While idle the app checks again after this long, seconds.
pub const IDLE_RECHECK_S: f64 = 180.0;

/// What the last check said, for the dashboard.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum DriftState {
    /// The calibration has no reference view: drift is not checked.
    NoReference,
    /// Not checked since the engine started or took this calibration.
    NotYetChecked,
    /// The last check, at `time_s` of the engine's clock.
    Checked { time_s: f64, report: DriftReport },
}

impl DriftState {
    /// The last check's verdict, if there was one.
    pub fn verdict(&self) -> Option<DriftVerdict> {
        match self {
            Self::Checked { report, .. } => Some(report.verdict),
            _ => None,
        }
    }
}

/// When to check and what the last check said.
pub struct DriftWatch {
    check: Option<DriftCheck>,
    calibration_id: u32,
    /// A check is due on the next frame (Dock was pressed).
    requested: bool,
    state: DriftState,
    last_check_s: f64,
}

impl DriftWatch {
    /// The watch of `calib`'s reference, started at `now_s`.
    pub fn new(calib: &Calibration, now_s: f64) -> Self {
        let check = calib
            .drift_reference
            .as_deref()
            .map(|reference| DriftCheck::new(calib, reference));
        Self {
            state: match check {
                Some(_) => DriftState::NotYetChecked,
                None => DriftState::NoReference,
            },
            check,
            calibration_id: calib.camera.id(),
            requested: false,
            last_check_s: now_s,
        }
    }

    /// Asks for a check on the next frame.
    pub fn request(&mut self) {
        self.requested = self.check.is_some();
    }

    pub fn state(&self) -> &DriftState {
        &self.state
    }

    /// Checks `frame` when a check was requested, or when `idle` and the last check is older
    /// than [`IDLE_RECHECK_S`]. Returns the drift when this frame showed the camera moved.
    pub fn on_frame(&mut self, frame: &GrayImage, now_s: f64, idle: bool) -> Option<f64> {
        let due = self.requested || (idle && now_s - self.last_check_s >= IDLE_RECHECK_S);
        let check = self.check.as_ref().filter(|_| due)?;
        self.requested = false;
        self.last_check_s = now_s;
        let report = match check.check(frame, self.calibration_id) {
            Ok(report) => report,
            Err(error) => {
                log::warn!("drift check skipped: {error}");
                return None;
            }
        };
        log::info!("drift check: {report}");
        let drifted = match report.verdict {
            DriftVerdict::Drifted => report.drift_px,
            _ => None,
        };
        self.state = DriftState::Checked {
            time_s: now_s,
            report,
        };
        drifted
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn checked_at(watch: &DriftWatch) -> Option<f64> {
        match watch.state() {
            DriftState::Checked { time_s, .. } => Some(*time_s),
            _ => None,
        }
    }

    #[test]
    fn a_check_runs_when_requested_and_idle_checks_wait_their_period() {
        let calib = Calibration::nominal().unwrap();
        let frame = calib.drift_reference.as_ref().unwrap().image.clone();
        let mut watch = DriftWatch::new(&calib, 0.0);
        assert_eq!(watch.on_frame(&frame, 1.0, true), None);
        assert_eq!(watch.state(), &DriftState::NotYetChecked);
        watch.request();
        watch.on_frame(&frame, 2.0, false);
        assert_eq!(checked_at(&watch), Some(2.0));
        watch.on_frame(&frame, 2.0 + IDLE_RECHECK_S - 1.0, true);
        assert_eq!(checked_at(&watch), Some(2.0), "not due yet");
        watch.on_frame(&frame, 2.0 + IDLE_RECHECK_S + 1.0, false);
        assert_eq!(checked_at(&watch), Some(2.0), "not idle: no periodic check");
        watch.on_frame(&frame, 2.0 + IDLE_RECHECK_S + 1.0, true);
        assert_eq!(checked_at(&watch), Some(2.0 + IDLE_RECHECK_S + 1.0));
    }

    #[test]
    fn a_frame_of_a_moved_camera_returns_its_drift() {
        let calib = Calibration::nominal().unwrap();
        let reference = calib.drift_reference.as_ref().unwrap().image.clone();
        // The whole image four pixels lower: the camera tipped up.
        let moved = GrayImage::from_fn(reference.width(), reference.height(), |u, v| {
            *reference.get_pixel(u, v.saturating_sub(4))
        });
        let mut watch = DriftWatch::new(&calib, 0.0);
        watch.request();
        let drift_px = watch.on_frame(&moved, 1.0, false).expect("drifted");
        assert!((drift_px - 4.0).abs() < 0.3, "{drift_px}");
        watch.request();
        assert_eq!(watch.on_frame(&reference, 2.0, false), None);
    }

    #[test]
    fn without_a_reference_nothing_is_checked() {
        let mut calib = Calibration::nominal().unwrap();
        let frame = calib.drift_reference.take().unwrap().image.clone();
        let mut watch = DriftWatch::new(&calib, 0.0);
        watch.request();
        assert_eq!(watch.on_frame(&frame, 1.0, true), None);
        assert_eq!(watch.state(), &DriftState::NoReference);
    }
}
