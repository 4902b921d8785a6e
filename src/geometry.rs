//! Planar geometry shared by vision and control: the chair pose in the world frame
//! (CONTRACT.md, "Frames and units") and angle arithmetic.

use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// A chair pose on the ground plane: drive-axle centre (x, y) and heading of the forward axis.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Pose {
    pub x_m: f64,
    pub y_m: f64,
    pub theta_rad: f64,
}

impl Pose {
    pub const fn new(x_m: f64, y_m: f64, theta_rad: f64) -> Self {
        Self {
            x_m,
            y_m,
            theta_rad,
        }
    }

    /// Maps a point given in the chair frame to the world frame: `p_w = t + R(theta) p_c`.
    pub fn world_from_chair(&self, chair_point: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.theta_rad.sin_cos();
        [
            self.x_m + c * chair_point[0] - s * chair_point[1],
            self.y_m + s * chair_point[0] + c * chair_point[1],
        ]
    }

    /// Maps a world point into the chair frame: `p_c = R(theta)^T (p_w - t)`.
    pub fn chair_from_world(&self, world_point: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.theta_rad.sin_cos();
        let dx = world_point[0] - self.x_m;
        let dy = world_point[1] - self.y_m;
        [c * dx + s * dy, -s * dx + c * dy]
    }

    /// Euclidean distance between the axle centres of two poses.
    pub fn distance_m(&self, other: &Pose) -> f64 {
        (self.x_m - other.x_m).hypot(self.y_m - other.y_m)
    }
}

/// Wraps an angle into [-pi, pi). Angles already there (nearly all, in control loops) return
/// unchanged without the division.
pub fn wrap_angle(angle_rad: f64) -> f64 {
    if (-PI..PI).contains(&angle_rad) {
        return angle_rad;
    }
    (angle_rad + PI).rem_euclid(2.0 * PI) - PI
}

/// The rigid planar pose of a body whose two marker points, known in the body frame as
/// `first_in_body` and `second_in_body`, are observed at `first_in_world` and `second_in_world`.
///
/// Two-point rigid fit: the heading is the angle between the observed and the known baseline,
/// the translation maps the known midpoint onto the observed midpoint (PAPER_NOTES, "Initial
/// localisation": pose from the pair and their chair-frame coordinates).
pub fn pose_from_point_pair(
    first_in_body: [f64; 2],
    second_in_body: [f64; 2],
    first_in_world: [f64; 2],
    second_in_world: [f64; 2],
) -> Pose {
    let body_angle =
        (second_in_body[1] - first_in_body[1]).atan2(second_in_body[0] - first_in_body[0]);
    let world_angle =
        (second_in_world[1] - first_in_world[1]).atan2(second_in_world[0] - first_in_world[0]);
    let theta_rad = wrap_angle(world_angle - body_angle);
    let mid_body = [
        0.5 * (first_in_body[0] + second_in_body[0]),
        0.5 * (first_in_body[1] + second_in_body[1]),
    ];
    let mid_world = [
        0.5 * (first_in_world[0] + second_in_world[0]),
        0.5 * (first_in_world[1] + second_in_world[1]),
    ];
    let rotated = Pose::new(0.0, 0.0, theta_rad).world_from_chair(mid_body);
    Pose::new(
        mid_world[0] - rotated[0],
        mid_world[1] - rotated[1],
        theta_rad,
    )
}

/// Points along the outline of the rectangle `min_xy_m`..`max_xy_m` of the horizontal plane
/// z = `plane_z_m`, in order around it, `samples_per_side` steps a side (a lens bows straight
/// sides, so a projected outline needs more than its corners). The first point closes the loop.
pub fn plane_rect_outline(
    min_xy_m: [f64; 2],
    max_xy_m: [f64; 2],
    plane_z_m: f64,
    samples_per_side: usize,
) -> Vec<nalgebra::Vector3<f64>> {
    let corners = [
        [min_xy_m[0], min_xy_m[1]],
        [max_xy_m[0], min_xy_m[1]],
        [max_xy_m[0], max_xy_m[1]],
        [min_xy_m[0], max_xy_m[1]],
    ];
    let steps = samples_per_side.max(1);
    let mut outline: Vec<nalgebra::Vector3<f64>> = (0..4)
        .flat_map(|side| {
            let (from, to) = (corners[side], corners[(side + 1) % 4]);
            (0..steps).map(move |k| {
                let f = k as f64 / steps as f64;
                nalgebra::Vector3::new(
                    from[0] + f * (to[0] - from[0]),
                    from[1] + f * (to[1] - from[1]),
                    plane_z_m,
                )
            })
        })
        .collect();
    outline.push(outline[0]);
    outline
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_rectangle_outline_goes_round_its_sides_and_closes() {
        let outline = plane_rect_outline([0.0, 0.0], [2.0, 1.0], 0.5, 4);
        assert_eq!(outline.len(), 17);
        assert_eq!(outline.first(), outline.last());
        assert!(outline.iter().all(|p| p.z == 0.5));
        let on_a_side =
            |p: &nalgebra::Vector3<f64>| p.x == 0.0 || p.x == 2.0 || p.y == 0.0 || p.y == 1.0;
        assert!(outline.iter().all(on_a_side));
        assert_eq!(outline[4], nalgebra::Vector3::new(2.0, 0.0, 0.5));
        assert_eq!(outline[8], nalgebra::Vector3::new(2.0, 1.0, 0.5));
    }

    #[test]
    fn wrap_angle_maps_into_half_open_interval() {
        assert!((wrap_angle(3.0 * PI) + PI).abs() < 1e-12);
        assert!((wrap_angle(-0.5) + 0.5).abs() < 1e-12);
        assert!((wrap_angle(2.0 * PI + 0.25) - 0.25).abs() < 1e-12);
    }

    #[test]
    fn chair_and_world_transforms_are_inverse() {
        let pose = Pose::new(-1.7, 0.2, 0.4);
        let p = pose.chair_from_world(pose.world_from_chair([0.1, -0.3]));
        assert!((p[0] - 0.1).abs() < 1e-12 && (p[1] + 0.3).abs() < 1e-12);
    }

    #[test]
    fn point_pair_fit_recovers_the_pose_that_placed_the_points() {
        let truth = Pose::new(-1.62, -0.31, -0.47);
        let a = [0.1, 0.3];
        let b = [0.1, -0.3];
        let fit = pose_from_point_pair(a, b, truth.world_from_chair(a), truth.world_from_chair(b));
        assert!(fit.distance_m(&truth) < 1e-12);
        assert!((fit.theta_rad - truth.theta_rad).abs() < 1e-12);
    }
}
