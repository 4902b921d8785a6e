//! The dashboard's status in words: the drift check, drive mode, lift, chair link, poses, camera
//! settings and covered fiducials, each a plain sentence a screen reader can say.

use crate::drift::DriftVerdict;
use crate::engine::DriftState::{self, Checked};
use crate::engine::DriveMode;
use crate::engine::Telemetry;
use crate::engine::links::LiftPosition;

/// The drift check's state in words (the dashboard's "Camera check" line).
pub(super) fn drift_text(state: &DriftState, now_s: f64) -> String {
    let Checked { time_s, report } = state else {
        return match state {
            DriftState::NoReference => {
                "Camera check: no reference view (take one on the Calibration screen)".into()
            }
            _ => "Camera check: not yet (it runs when Dock is pressed)".into(),
        };
    };
    let ago = format!("{:.0} s ago", (now_s - time_s).max(0.0));
    let drift_px = report.drift_px.unwrap_or(0.0);
    match report.verdict {
        DriftVerdict::Steady => format!("Camera check: in place ({drift_px:.1} px, {ago})"),
        DriftVerdict::Drifted => format!(
            "Camera check: MOVED about {drift_px:.0} px ({ago}): recalibrate on the Calibration \
             screen"
        ),
        DriftVerdict::Unchecked => {
            format!("Camera check: could not tell ({ago}): lift platform hidden or too dark")
        }
        DriftVerdict::StaleReference => "Camera check: the reference view is of an older \
            calibration: take a new one on the Calibration screen"
            .into(),
    }
}

pub(super) fn mode_name(mode: DriveMode) -> &'static str {
    match mode {
        DriveMode::Stopped => "stopped",
        DriveMode::Manual => "manual",
        DriveMode::Dock => "docking",
        DriveMode::Undock => "undocking",
    }
}

pub(super) fn lift_name(position: LiftPosition) -> &'static str {
    match position {
        LiftPosition::Stowed => "stowed",
        LiftPosition::Deploying => "deploying",
        LiftPosition::AtGround => "at the ground",
        LiftPosition::Raising => "raising",
        LiftPosition::AtFloor => "at the vehicle floor",
        LiftPosition::Lowering => "lowering",
        LiftPosition::Stowing => "stowing",
        LiftPosition::Halted => "halted",
        LiftPosition::Unknown => "not reporting",
    }
}

pub(super) fn link_text(t: &Telemetry) -> String {
    match (t.link.connected, t.link.silent_s) {
        (false, _) => "Chair link: DOWN".into(),
        (true, silent) if silent > 0.3 => format!("Chair link: silent {silent:.1} s"),
        (true, _) => format!("Chair link: OK, {:.0} % lost", 100.0 * t.link.loss_fraction),
    }
}

pub(super) fn pose_text(what: &str, pose: Option<&crate::geometry::Pose>) -> String {
    match pose {
        Some(p) => format!(
            "{what}: x {:+.3} m, y {:+.3} m, heading {:+.1}°",
            p.x_m,
            p.y_m,
            p.theta_rad.to_degrees()
        ),
        None => format!("{what}: not found"),
    }
}

/// A line for each fiducial tracked on part of its print (a hand or a bag over it), so that the
/// driver knows why, should the chair stop: "Left fiducial partly covered: tracked on 50 % of
/// its print".
pub(super) fn covered_lines(detections: &[crate::vision::FiducialObservation]) -> Vec<String> {
    detections
        .iter()
        .zip(["Left", "Right"])
        .filter(|(d, _)| d.visible_fraction < 1.0)
        .map(|(d, side)| {
            format!(
                "{side} fiducial partly covered: tracked on {:.0} % of its print",
                100.0 * d.visible_fraction
            )
        })
        .collect()
}

/// "Camera: exposure 4.0 ms, gain 1.0x, set on the fiducials", or the camera's own.
pub(super) fn camera_settings_line(
    settings: Option<crate::camera::exposure::CameraSettings>,
) -> String {
    settings.map_or_else(
        || "Camera: its own exposure".to_owned(),
        |s| format!("Camera: {}, set on the fiducials", s.line()),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_camera_line_says_what_the_loop_set_or_that_the_camera_keeps_its_own() {
        let set = crate::camera::exposure::CameraSettings {
            exposure_s: 0.0025,
            gain: 2.0,
        };
        assert_eq!(
            camera_settings_line(Some(set)),
            "Camera: exposure 2.5 ms, gain 2.0x, set on the fiducials"
        );
        assert_eq!(camera_settings_line(None), "Camera: its own exposure");
    }

    #[test]
    fn a_fiducial_tracked_on_part_of_its_print_is_said_in_words() {
        let whole = crate::vision::FiducialObservation {
            u_px: 400.0,
            v_px: 500.0,
            x_m: -1.7,
            y_m: 0.3,
            nid: 40.0,
            zncc: 0.95,
            margin: 0.3,
            contrast_dn: 20.0,
            modulation: 0.6,
            contrast_ratio: 3.0,
            visible_fraction: 1.0,
        };
        let covered = crate::vision::FiducialObservation {
            visible_fraction: 0.5,
            ..whole
        };
        assert!(covered_lines(&[whole, whole]).is_empty());
        assert_eq!(
            covered_lines(&[whole, covered]),
            ["Right fiducial partly covered: tracked on 50 % of its print"]
        );
    }
}
