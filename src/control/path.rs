//! Planned paths made of arcs and straight lines, and the closed-loop law that follows them.
//!
//! A [`Segment`] has a constant curvature `kappa = d(theta)/ds` over the arc length `s` the
//! chair travels, driven forwards or backwards at a constant speed. Along it (unicycle, eq. 11,
//! with signed speed `d * speed`):
//! `theta(s) = theta0 + kappa s`, `x(s) = x0 + d (sin theta(s) - sin theta0) / kappa`,
//! `y(s) = y0 - d (cos theta(s) - cos theta0) / kappa` (a line when `kappa = 0`).
//!
//! The follower is eq. 14 written in the segment's own (Frenet) frame, plus the curvature's
//! feedforward, and in arc length rather than time: with `e` the lateral error (left of the
//! direction of travel), `e_theta` the heading error and `'` now `d/ds`, `e' = sin(e_theta)`,
//! `e_theta' = omega / speed - kappa`, so `e'' = cos(e_theta) (omega / speed - kappa) =
//! -kd e' - kp e` gives `omega = speed (kappa - (kd sin(e_theta) + kp e) / cos(e_theta))`.
//! Gains per metre rather than per second keep the correction in proportion on a slow, tight
//! arc: a gain in time would turn the estimate's noise into full-rate turns at 0.06 m/s. At
//! constant speed on the x-axis this is [`super::PathFollower`]'s law with `kp_t = v^2 kp`,
//! `kd_t = v kd`.

use super::kinematics::{ChairLimits, Command};
use crate::geometry::{Pose, wrap_angle};

/// Below this |curvature| (1/m) a segment is a straight line.
const STRAIGHT_CURVATURE_PER_M: f64 = 1e-9;

/// One piece of a planned path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    /// The chair's pose where the segment starts (heading: where the chair faces).
    pub start: Pose,
    /// +1 driving forwards, -1 backwards.
    pub direction: f64,
    /// Change of heading per metre travelled, 1/m (positive: the heading grows).
    pub curvature_per_m: f64,
    /// Arc length travelled, metres (never negative).
    pub length_m: f64,
    /// Speed along the segment, m/s (positive; `direction` gives the sign of the command).
    pub speed_mps: f64,
}

/// Where the chair stands relative to a segment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tracking {
    /// Arc length of the closest point, metres (beyond `length_m`: past the segment's end).
    pub progress_m: f64,
    /// Distance left of the direction of travel, metres.
    pub lateral_m: f64,
    /// The chair's heading minus the path's, rad.
    pub heading_error_rad: f64,
}

impl Segment {
    /// The pose at arc length `s_m` along the segment.
    pub fn pose_at(&self, s_m: f64) -> Pose {
        let Pose {
            x_m,
            y_m,
            theta_rad,
        } = self.start;
        let d = self.direction;
        let k = self.curvature_per_m;
        if k.abs() < STRAIGHT_CURVATURE_PER_M {
            return Pose::new(
                x_m + d * s_m * theta_rad.cos(),
                y_m + d * s_m * theta_rad.sin(),
                theta_rad,
            );
        }
        let theta = theta_rad + k * s_m;
        Pose::new(
            x_m + d * (theta.sin() - theta_rad.sin()) / k,
            y_m - d * (theta.cos() - theta_rad.cos()) / k,
            theta,
        )
    }

    pub fn end(&self) -> Pose {
        self.pose_at(self.length_m)
    }

    /// The time the segment takes at its speed, seconds.
    pub fn duration_s(&self) -> f64 {
        self.length_m / self.speed_mps
    }

    /// The command that drives the segment exactly (no error).
    pub fn nominal_command(&self) -> Command {
        Command::new(
            self.direction * self.speed_mps,
            self.curvature_per_m * self.speed_mps,
        )
    }

    /// The chair's errors relative to the segment (closest point on its circle or line).
    pub fn track(&self, pose: &Pose) -> Tracking {
        let d = self.direction;
        let (sin0, cos0) = self.start.theta_rad.sin_cos();
        // Unit vector of travel at the start, and the chair relative to the start.
        let (tx, ty) = (d * cos0, d * sin0);
        let (px, py) = (pose.x_m - self.start.x_m, pose.y_m - self.start.y_m);
        let k = self.curvature_per_m;
        let (progress_m, lateral_m) = if k.abs() < STRAIGHT_CURVATURE_PER_M {
            (px * tx + py * ty, tx * py - ty * px)
        } else {
            // The centre lies 1/k along the left normal of travel (-ty, tx).
            let (cx, cy) = (-ty / k, tx / k);
            let (ax, ay) = (-cx, -cy);
            let (bx, by) = (px - cx, py - cy);
            let swept_rad = (ax * by - ay * bx).atan2(ax * bx + ay * by);
            let radius_m = bx.hypot(by);
            (swept_rad / k, 1.0 / k - k.signum() * radius_m)
        };
        let reference_heading = self.start.theta_rad + k * progress_m;
        Tracking {
            progress_m,
            lateral_m,
            heading_error_rad: wrap_angle(pose.theta_rad - reference_heading),
        }
    }

    /// The closed-loop command from `pose` (the module's law, saturated to `limits`).
    pub fn follow(&self, pose: &Pose, gains: TrackingGains, limits: &ChairLimits) -> Command {
        let tracking = self.track(pose);
        let speed = self.speed_mps;
        let (sin_e, cos_e) = tracking.heading_error_rad.sin_cos();
        let correction = (gains.kd_per_m * sin_e + gains.kp_per_m2 * tracking.lateral_m)
            / cos_e.max(super::follower::COS_THETA_GUARD);
        let curvature_per_m = self.curvature_per_m - correction;
        // Past the turn-rate limit, slow down rather than leave the path: the curvature holds.
        let turn_limited_speed = limits.max_turn_rate_radps / curvature_per_m.abs();
        let speed = speed.min(turn_limited_speed);
        Command::new(self.direction * speed, speed * curvature_per_m).limited(limits)
    }
}

/// Gains of the tracking law (`e'' = -kd e' - kp e` in arc length).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackingGains {
    pub kp_per_m2: f64,
    pub kd_per_m: f64,
}

impl TrackingGains {
    /// Critically damped with spatial frequency `k` (1/m): `kp = k^2`, `kd = 2 k`; an error
    /// decays as `(1 + k s) exp(-k s)` over the distance `s` travelled.
    pub fn critically_damped(spatial_frequency_per_m: f64) -> Self {
        Self {
            kp_per_m2: spatial_frequency_per_m * spatial_frequency_per_m,
            kd_per_m: 2.0 * spatial_frequency_per_m,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::kinematics::integrate_arc;

    fn arc(direction: f64, curvature_per_m: f64) -> Segment {
        Segment {
            start: Pose::new(-2.0, 0.4, 0.3),
            direction,
            curvature_per_m,
            length_m: 0.8,
            speed_mps: 0.2,
        }
    }

    #[test]
    fn the_nominal_command_driven_for_the_duration_ends_at_the_segments_end() {
        for segment in [
            arc(1.0, 1.5),
            arc(-1.0, -2.0),
            arc(1.0, 0.0),
            arc(-1.0, 0.0),
        ] {
            let steps = 100;
            let mut pose = segment.start;
            for _ in 0..steps {
                pose = integrate_arc(
                    pose,
                    segment.nominal_command(),
                    segment.duration_s() / steps as f64,
                );
            }
            let end = segment.end();
            assert!(
                (pose.x_m - end.x_m).abs() < 1e-9
                    && (pose.y_m - end.y_m).abs() < 1e-9
                    && (pose.theta_rad - end.theta_rad).abs() < 1e-9,
                "{segment:?}: {pose:?} against {end:?}"
            );
        }
    }

    #[test]
    fn a_pose_on_the_segment_tracks_with_no_error_and_its_own_progress() {
        for segment in [arc(1.0, 1.5), arc(-1.0, -2.0), arc(1.0, 0.0)] {
            let tracking = segment.track(&segment.pose_at(0.5));
            assert!((tracking.progress_m - 0.5).abs() < 1e-9, "{tracking:?}");
            assert!(tracking.lateral_m.abs() < 1e-9 && tracking.heading_error_rad.abs() < 1e-9);
        }
    }

    #[test]
    fn lateral_error_is_positive_left_of_the_direction_of_travel() {
        let forwards = Segment {
            start: Pose::new(-2.0, 0.0, 0.0),
            direction: 1.0,
            curvature_per_m: 0.0,
            length_m: 1.0,
            speed_mps: 0.3,
        };
        assert!(forwards.track(&Pose::new(-1.5, 0.1, 0.0)).lateral_m > 0.0);
        let backwards = Segment {
            direction: -1.0,
            ..forwards
        };
        assert!(backwards.track(&Pose::new(-2.5, 0.1, 0.0)).lateral_m < 0.0);
        let left_turn = arc(1.0, 2.0);
        let inside = left_turn.pose_at(0.4);
        let towards_centre = Pose::new(
            inside.x_m - 0.05 * inside.theta_rad.sin(),
            inside.y_m + 0.05 * inside.theta_rad.cos(),
            inside.theta_rad,
        );
        assert!((left_turn.track(&towards_centre).lateral_m - 0.05).abs() < 1e-6);
    }

    #[test]
    fn following_a_segment_from_an_offset_start_converges_onto_it() {
        let gains = TrackingGains::critically_damped(4.0);
        let limits = ChairLimits::default();
        for segment in [arc(1.0, 0.8), arc(-1.0, -0.8)] {
            let segment = Segment {
                length_m: 2.0,
                ..segment
            };
            let mut pose = Pose::new(segment.start.x_m, segment.start.y_m + 0.05, 0.35);
            let mut tracking = segment.track(&pose);
            while tracking.progress_m < segment.length_m {
                pose = integrate_arc(pose, segment.follow(&pose, gains, &limits), 1.0 / 15.0);
                tracking = segment.track(&pose);
            }
            assert!(
                tracking.lateral_m.abs() < 0.005 && tracking.heading_error_rad.abs() < 0.01,
                "{segment:?}: {tracking:?}"
            );
        }
    }
}
