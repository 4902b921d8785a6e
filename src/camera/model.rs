//! World -> pixel projection (PAPER_NOTES eqs. 2-6, OpenCV's model) and its inverse, pixel -> ray,
//! with a Newton undistortion that converges over the whole 1024x768 image of the nominal lens.

use crate::calib::CameraCalib;
use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};

/// Newton iterations for undistortion stop when the distorted point is matched this closely
/// (normalised image units; 1e-13 is ~6e-11 px at f = 560).
const UNDISTORT_TOLERANCE: f64 = 1e-13;
/// Upper bound on Newton iterations; the nominal lens needs at most 6 at the image corners.
const UNDISTORT_MAX_ITERATIONS: usize = 30;

/// Lens distortion `[k1, k2, p1, p2, k3]` of a normalised point (eqs. 4-5, with OpenCV's k3 r^6
/// term): `pd = (1 + k1 r^2 + k2 r^4 + k3 r^6) pn + dp`,
/// `dp = (2 p1 x y + p2 (r^2 + 2 x^2), p1 (r^2 + 2 y^2) + 2 p2 x y)`.
pub fn distort_normalised(dist: &[f64; 5], normalised: Vector2<f64>) -> Vector2<f64> {
    let [k1, k2, p1, p2, k3] = *dist;
    let (x, y) = (normalised.x, normalised.y);
    let r2 = x * x + y * y;
    let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
    Vector2::new(
        x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
        y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y,
    )
}

/// Jacobian of [`distort_normalised`] with respect to the normalised point (symmetric).
pub fn distort_normalised_jacobian(dist: &[f64; 5], normalised: Vector2<f64>) -> Matrix2<f64> {
    let [k1, k2, p1, p2, k3] = *dist;
    let (x, y) = (normalised.x, normalised.y);
    let r2 = x * x + y * y;
    let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
    // d(radial)/d(r2)
    let radial_slope = k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2);
    let dxd_dx = radial + 2.0 * x * x * radial_slope + 2.0 * p1 * y + 6.0 * p2 * x;
    let cross = 2.0 * x * y * radial_slope + 2.0 * p1 * x + 2.0 * p2 * y;
    let dyd_dy = radial + 2.0 * y * y * radial_slope + 6.0 * p1 * y + 2.0 * p2 * x;
    Matrix2::new(dxd_dx, cross, cross, dyd_dy)
}

/// The calibrated real camera.
#[derive(Debug, Clone)]
pub struct CameraModel {
    pub width_px: u32,
    pub height_px: u32,
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
    /// `[k1, k2, p1, p2, k3]`
    dist: [f64; 5],
    camera_from_world: Matrix3<f64>,
    translation: Vector3<f64>,
    centre_in_world: Vector3<f64>,
}

impl CameraModel {
    pub fn new(calib: &CameraCalib) -> Self {
        let rotation = calib.camera_from_world_rotation;
        let translation = calib.camera_from_world_translation;
        Self {
            width_px: calib.image_width,
            height_px: calib.image_height,
            fx: calib.fx,
            fy: calib.fy,
            cx: calib.cx,
            cy: calib.cy,
            dist: calib.dist,
            camera_from_world: rotation,
            translation,
            centre_in_world: -rotation.transpose() * translation,
        }
    }

    /// The optical centre C0 in the world frame (`C0 = -R^T t`).
    pub fn centre_in_world(&self) -> Vector3<f64> {
        self.centre_in_world
    }

    /// Lens distortion of a normalised point ([`distort_normalised`]).
    pub fn distort(&self, normalised: Vector2<f64>) -> Vector2<f64> {
        distort_normalised(&self.dist, normalised)
    }

    fn distort_jacobian(&self, normalised: Vector2<f64>) -> Matrix2<f64> {
        distort_normalised_jacobian(&self.dist, normalised)
    }

    /// Inverts [`Self::distort`] by Newton's method started at the distorted point.
    pub fn undistort(&self, distorted: Vector2<f64>) -> Vector2<f64> {
        let mut estimate = distorted;
        for _ in 0..UNDISTORT_MAX_ITERATIONS {
            let residual = self.distort(estimate) - distorted;
            if residual.norm() < UNDISTORT_TOLERANCE {
                break;
            }
            let Some(inverse) = self.distort_jacobian(estimate).try_inverse() else {
                break;
            };
            estimate -= inverse * residual;
        }
        estimate
    }

    /// Projects a world point to pixel coordinates (eqs. 2-6); `None` behind the camera.
    /// (Inlined: the warp tables call it for every virtual pixel.)
    #[inline]
    pub fn project(&self, point_in_world: Vector3<f64>) -> Option<[f64; 2]> {
        let point_in_camera = self.camera_from_world * point_in_world + self.translation;
        if point_in_camera.z <= f64::EPSILON {
            return None;
        }
        let normalised = Vector2::new(
            point_in_camera.x / point_in_camera.z,
            point_in_camera.y / point_in_camera.z,
        );
        let distorted = self.distort(normalised);
        Some([
            self.fx * distorted.x + self.cx,
            self.fy * distorted.y + self.cy,
        ])
    }

    /// The image outline of the rectangle `min_xy_m`..`max_xy_m` of the plane z = `plane_z_m`
    /// ([`crate::geometry::plane_rect_outline`], `samples_per_side` steps a side), in pixels;
    /// points behind the camera are left out.
    pub fn outline_of(
        &self,
        (min_xy_m, max_xy_m): ([f64; 2], [f64; 2]),
        plane_z_m: f64,
        samples_per_side: usize,
    ) -> Vec<[f64; 2]> {
        crate::geometry::plane_rect_outline(min_xy_m, max_xy_m, plane_z_m, samples_per_side)
            .into_iter()
            .filter_map(|point| self.project(point))
            .collect()
    }

    /// The unit ray, in world coordinates, through pixel (u, v) from the optical centre.
    pub fn ray_in_world(&self, pixel: [f64; 2]) -> Vector3<f64> {
        let distorted = Vector2::new(
            (pixel[0] - self.cx) / self.fx,
            (pixel[1] - self.cy) / self.fy,
        );
        let normalised = self.undistort(distorted);
        let ray_in_camera = Vector3::new(normalised.x, normalised.y, 1.0);
        (self.camera_from_world.transpose() * ray_in_camera).normalize()
    }

    /// Where the ray through a pixel meets the horizontal plane z = `plane_z_m`; `None` if the ray
    /// does not descend towards it.
    pub fn pixel_to_plane(&self, pixel: [f64; 2], plane_z_m: f64) -> Option<[f64; 2]> {
        let ray = self.ray_in_world(pixel);
        let distance = (plane_z_m - self.centre_in_world.z) / ray.z;
        (ray.z.abs() > f64::EPSILON && distance > 0.0).then(|| {
            let hit = self.centre_in_world + ray * distance;
            [hit.x, hit.y]
        })
    }

    /// Whether a pixel coordinate lies inside the image (pixel centres at integers).
    pub fn contains(&self, pixel: [f64; 2]) -> bool {
        pixel[0] >= -0.5
            && pixel[1] >= -0.5
            && pixel[0] <= f64::from(self.width_px) - 0.5
            && pixel[1] <= f64::from(self.height_px) - 0.5
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calib::Calibration;
    use serde::Deserialize;

    fn nominal() -> CameraModel {
        CameraModel::new(&Calibration::nominal().unwrap().camera)
    }

    #[test]
    fn pixel_to_ray_to_pixel_round_trips_below_a_micropixel_over_the_whole_image() {
        let camera = nominal();
        let mut worst_px: f64 = 0.0;
        for v in (0..768).step_by(8).chain([767]) {
            for u in (0..1024).step_by(8).chain([1023]) {
                let pixel = [f64::from(u), f64::from(v)];
                let ray = camera.ray_in_world(pixel);
                let back = camera
                    .project(camera.centre_in_world() + ray * 2.0)
                    .unwrap();
                worst_px = worst_px.max((back[0] - pixel[0]).hypot(back[1] - pixel[1]));
            }
        }
        assert!(worst_px < 1e-6, "worst round-trip error {worst_px} px");
    }

    #[test]
    fn plane_intersection_lands_on_the_projected_point() {
        let camera = nominal();
        let world = Vector3::new(-1.75, 0.31, 0.75);
        let pixel = camera.project(world).unwrap();
        let hit = camera.pixel_to_plane(pixel, 0.75).unwrap();
        assert!((hit[0] - world.x).hypot(hit[1] - world.y) < 1e-9);
    }

    #[test]
    fn points_behind_the_camera_do_not_project() {
        let camera = nominal();
        assert!(camera.project(Vector3::new(5.0, 0.0, 5.0)).is_none());
    }

    #[derive(Deserialize)]
    struct Fixture {
        world_points: Vec<[f64; 3]>,
        pixels: Vec<[f64; 2]>,
    }

    #[test]
    fn projection_agrees_with_opencv_project_points_fixture() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/tests/fixtures/opencv_project_points.json"
        );
        let fixture: Fixture =
            serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
        assert!(fixture.world_points.len() >= 100);
        let camera = nominal();
        for (world, expected) in fixture.world_points.iter().zip(&fixture.pixels) {
            let pixel = camera.project(Vector3::from(*world)).unwrap();
            let error = (pixel[0] - expected[0]).hypot(pixel[1] - expected[1]);
            assert!(error < 1e-6, "{world:?}: {pixel:?} vs OpenCV {expected:?}");
        }
    }
}
