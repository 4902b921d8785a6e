//! A bumped camera: the liftgate camera knocked by a small rotation and shift after it was
//! calibrated. The simulated site renders through the bumped camera while the engine keeps the
//! calibration, which is how a real bump shows (the drift check must catch it).

use crate::calib::CameraCalib;
use nalgebra::{Rotation3, Vector3};
use serde::Serialize;

/// How far the camera was knocked.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct CameraBump {
    /// About the camera's x axis (the image moves up or down), radians.
    pub pitch_rad: f64,
    /// About the camera's y axis (the image moves sideways), radians.
    pub yaw_rad: f64,
    /// The camera's centre moved by this much, world frame, metres.
    pub shift_m: [f64; 3],
}

impl CameraBump {
    /// A rotation only, in degrees (the simulation control's unit).
    pub fn degrees(pitch_deg: f64, yaw_deg: f64) -> Self {
        Self {
            pitch_rad: pitch_deg.to_radians(),
            yaw_rad: yaw_deg.to_radians(),
            shift_m: [0.0; 3],
        }
    }

    pub fn is_none(&self) -> bool {
        *self == Self::default()
    }

    /// `camera` after the bump: `R' = R_bump R` (the rotation in the camera's own frame) and
    /// `t' = -R' (C + shift)` for the moved centre C + shift.
    pub fn applied_to(&self, camera: &CameraCalib) -> CameraCalib {
        let bump = Rotation3::from_euler_angles(self.pitch_rad, self.yaw_rad, 0.0);
        let rotation = camera.camera_from_world_rotation;
        let centre = -rotation.transpose() * camera.camera_from_world_translation;
        let moved_centre = centre + Vector3::from(self.shift_m);
        let bumped = bump.matrix() * rotation;
        CameraCalib {
            camera_from_world_rotation: bumped,
            camera_from_world_translation: -bumped * moved_centre,
            ..camera.clone()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::CameraModel;

    #[test]
    fn a_pitch_bump_moves_the_image_centre_by_about_f_tan_angle() {
        let camera = crate::calib::Calibration::nominal().unwrap().camera;
        let bumped = CameraBump::degrees(1.0, 0.0).applied_to(&camera);
        let (before, after) = (CameraModel::new(&camera), CameraModel::new(&bumped));
        let axis_point =
            before.centre_in_world() + 2.0 * before.ray_in_world([camera.cx, camera.cy]);
        let moved = after.project(axis_point).unwrap();
        let expected = camera.fy * 1f64.to_radians().tan();
        assert!((moved[0] - camera.cx).abs() < 0.5, "{moved:?}");
        assert!(
            ((moved[1] - camera.cy).abs() - expected).abs() < 0.5,
            "{moved:?}"
        );
        assert!((after.centre_in_world() - before.centre_in_world()).norm() < 1e-9);
    }

    #[test]
    fn a_shift_moves_the_centre_and_keeps_the_orientation() {
        let camera = crate::calib::Calibration::nominal().unwrap().camera;
        let bump = CameraBump {
            shift_m: [0.01, -0.02, 0.03],
            ..CameraBump::default()
        };
        let after = CameraModel::new(&bump.applied_to(&camera));
        let before = CameraModel::new(&camera);
        let moved = after.centre_in_world() - before.centre_in_world();
        assert!((moved - Vector3::new(0.01, -0.02, 0.03)).norm() < 1e-9);
    }
}
