//! The camera model being calibrated (camera.json's intrinsics: pinhole, OpenCV's five
//! distortion terms) with the analytic Jacobians the least-squares solvers need, and the
//! rotation-vector parameterisation of a pose.

use crate::calib::CameraCalib;
use crate::camera::CameraModel;
use crate::camera::model::{distort_normalised, distort_normalised_jacobian};
use nalgebra::{Matrix2x3, Matrix3, Rotation3, SMatrix, Vector2, Vector3};

/// Intrinsic parameters in the solvers' order: fx, fy, cx, cy, k1, k2, p1, p2, k3.
pub const INTRINSIC_PARAMETERS: usize = 9;
/// Names of the intrinsic parameters, in the solvers' order.
pub const INTRINSIC_NAMES: [&str; INTRINSIC_PARAMETERS] =
    ["fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"];
/// Points closer to the camera's plane than this (metres, in depth) do not project.
const MIN_DEPTH_M: f64 = 1e-9;

/// Intrinsics of a camera: focal lengths and principal point (pixels), distortion
/// `[k1, k2, p1, p2, k3]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    pub width_px: u32,
    pub height_px: u32,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    pub dist: [f64; 5],
}

/// Derivatives of a projected pixel (u, v).
pub struct ProjectionJacobians {
    /// With respect to the intrinsics, in [`INTRINSIC_NAMES`] order.
    pub intrinsics: SMatrix<f64, 2, INTRINSIC_PARAMETERS>,
    /// With respect to the point in the camera frame.
    pub point: Matrix2x3<f64>,
}

impl Intrinsics {
    /// The intrinsics of a calibration file's camera.
    pub fn of_camera(calib: &CameraCalib) -> Self {
        Self {
            width_px: calib.image_width,
            height_px: calib.image_height,
            fx: calib.fx,
            fy: calib.fy,
            cx: calib.cx,
            cy: calib.cy,
            dist: calib.dist,
        }
    }

    /// The camera of these intrinsics with the given `Pc = R P + t`.
    pub fn with_pose(&self, rotation: Matrix3<f64>, translation: Vector3<f64>) -> CameraCalib {
        CameraCalib {
            image_width: self.width_px,
            image_height: self.height_px,
            fx: self.fx,
            fy: self.fy,
            cx: self.cx,
            cy: self.cy,
            dist: self.dist,
            camera_from_world_rotation: rotation,
            camera_from_world_translation: translation,
        }
    }

    /// The camera model with its world frame at the camera (identity extrinsics).
    pub fn camera_model(&self) -> CameraModel {
        CameraModel::new(&self.with_pose(Matrix3::identity(), Vector3::zeros()))
    }

    /// The parameters in the solvers' order.
    pub fn to_parameters(&self) -> [f64; INTRINSIC_PARAMETERS] {
        let [k1, k2, p1, p2, k3] = self.dist;
        [self.fx, self.fy, self.cx, self.cy, k1, k2, p1, p2, k3]
    }

    /// Intrinsics of this image size from parameters in the solvers' order.
    pub fn with_parameters(&self, p: &[f64]) -> Self {
        Self {
            fx: p[0],
            fy: p[1],
            cx: p[2],
            cy: p[3],
            dist: [p[4], p[5], p[6], p[7], p[8]],
            ..*self
        }
    }

    /// Projects a point of the camera frame (PAPER_NOTES eqs. 2-6): `u = fx xd + cx`,
    /// `v = fy yd + cy`, with `(xd, yd)` the distorted `(X/Z, Y/Z)`. `None` behind the camera.
    pub fn project(&self, point_in_camera: &Vector3<f64>) -> Option<Vector2<f64>> {
        (point_in_camera.z > MIN_DEPTH_M).then(|| {
            let normalised = point_in_camera.xy() / point_in_camera.z;
            let distorted = distort_normalised(&self.dist, normalised);
            Vector2::new(
                self.fx * distorted.x + self.cx,
                self.fy * distorted.y + self.cy,
            )
        })
    }

    /// [`Self::project`] with its derivatives with respect to the intrinsics and to the point.
    pub fn project_with_jacobians(
        &self,
        point_in_camera: &Vector3<f64>,
    ) -> Option<(Vector2<f64>, ProjectionJacobians)> {
        let pixel = self.project(point_in_camera)?;
        let z = point_in_camera.z;
        let n = point_in_camera.xy() / z;
        let (x, y) = (n.x, n.y);
        let r2 = x * x + y * y;
        let distorted = distort_normalised(&self.dist, n);
        let mut intrinsics = SMatrix::<f64, 2, INTRINSIC_PARAMETERS>::zeros();
        intrinsics[(0, 0)] = distorted.x;
        intrinsics[(1, 1)] = distorted.y;
        intrinsics[(0, 2)] = 1.0;
        intrinsics[(1, 3)] = 1.0;
        // k1, k2, k3 scale the radial factor by r^2, r^4, r^6.
        for (column, power) in [(4, r2), (5, r2 * r2), (8, r2 * r2 * r2)] {
            intrinsics[(0, column)] = self.fx * x * power;
            intrinsics[(1, column)] = self.fy * y * power;
        }
        intrinsics[(0, 6)] = self.fx * 2.0 * x * y;
        intrinsics[(1, 6)] = self.fy * (r2 + 2.0 * y * y);
        intrinsics[(0, 7)] = self.fx * (r2 + 2.0 * x * x);
        intrinsics[(1, 7)] = self.fy * 2.0 * x * y;
        let lens = distort_normalised_jacobian(&self.dist, n);
        let focal = nalgebra::Matrix2::new(self.fx, 0.0, 0.0, self.fy);
        let perspective = Matrix2x3::new(1.0 / z, 0.0, -x / z, 0.0, 1.0 / z, -y / z);
        let point = focal * lens * perspective;
        Some((pixel, ProjectionJacobians { intrinsics, point }))
    }
}

/// The rotation of a rotation vector (axis times angle).
pub fn rotation_from_vector(rotation_vector: &Vector3<f64>) -> Rotation3<f64> {
    Rotation3::new(*rotation_vector)
}

/// The rotation vector of a rotation.
pub fn vector_from_rotation(rotation: &Rotation3<f64>) -> Vector3<f64> {
    rotation.scaled_axis()
}

/// Derivative of `R(r) P` with respect to the rotation vector r: `-R [P]x J_r(r)`, with the
/// right Jacobian of SO(3) `J_r = I - (1 - cos t)/t^2 [r]x + (t - sin t)/t^3 [r]x^2`, t = |r|.
pub fn rotated_point_jacobian(
    rotation_vector: &Vector3<f64>,
    point: &Vector3<f64>,
) -> Matrix3<f64> {
    let rotation = rotation_from_vector(rotation_vector);
    let angle = rotation_vector.norm();
    let skew_r = rotation_vector.cross_matrix();
    let right_jacobian = if angle < 1e-8 {
        Matrix3::identity() - 0.5 * skew_r
    } else {
        let a = (1.0 - angle.cos()) / (angle * angle);
        let b = (angle - angle.sin()) / (angle * angle * angle);
        Matrix3::identity() - a * skew_r + b * skew_r * skew_r
    };
    -(rotation.matrix() * point.cross_matrix() * right_jacobian)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn nominal() -> Intrinsics {
        Intrinsics {
            width_px: 1024,
            height_px: 768,
            fx: 560.0,
            fy: 565.0,
            cx: 511.5,
            cy: 383.5,
            dist: [-0.3, 0.09, 0.0005, -0.0003, -0.01],
        }
    }

    #[test]
    fn analytic_jacobians_match_finite_differences() {
        let lens = nominal();
        let point = Vector3::new(0.31, -0.22, 0.9);
        let (_, jacobians) = lens.project_with_jacobians(&point).unwrap();
        let step = 1e-6;
        let base = lens.to_parameters();
        for k in 0..INTRINSIC_PARAMETERS {
            let mut plus = base;
            plus[k] += step;
            let mut minus = base;
            minus[k] -= step;
            let numeric = (lens.with_parameters(&plus).project(&point).unwrap()
                - lens.with_parameters(&minus).project(&point).unwrap())
                / (2.0 * step);
            let analytic = jacobians.intrinsics.column(k);
            assert!((numeric - analytic).norm() < 1e-4, "{}", INTRINSIC_NAMES[k]);
        }
        for k in 0..3 {
            let offset = Vector3::ith(k, step);
            let numeric = (lens.project(&(point + offset)).unwrap()
                - lens.project(&(point - offset)).unwrap())
                / (2.0 * step);
            assert!((numeric - jacobians.point.column(k)).norm() < 1e-3);
        }
    }

    #[test]
    fn the_rotation_jacobian_matches_finite_differences_away_from_zero() {
        let r = Vector3::new(0.4, -1.1, 0.7);
        let point = Vector3::new(0.2, 0.5, -0.3);
        let analytic = rotated_point_jacobian(&r, &point);
        let step = 1e-6;
        for k in 0..3 {
            let offset = Vector3::ith(k, step);
            let numeric = (rotation_from_vector(&(r + offset)) * point
                - rotation_from_vector(&(r - offset)) * point)
                / (2.0 * step);
            assert!((numeric - analytic.column(k)).norm() < 1e-6);
        }
    }
}
