//! Path following along the x-axis by input/output feedback linearisation (PAPER_NOTES,
//! "Control", eqs. 12-14): with `u = y'' = v cos(theta) omega` and the PD law
//! `u = -kd y' - kp y`, `omega = -kd tan(theta) - kp y / (v cos(theta))`.

use super::kinematics::{ChairLimits, Command};
use crate::geometry::{Pose, wrap_angle};

/// Where |cos(theta)| falls below this (theta beyond ~75 deg from the path), eq. 14 divides by
/// nearly zero: the follower then turns back towards the path at the full turn rate instead.
pub const COS_THETA_GUARD: f64 = 0.26;

/// A speed profile: slower while far from the path (tighter turns, since the turn rate is
/// limited), full speed when aligned, never below the arrival speed the dock's lock needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpeedProfile {
    /// Speed when on the path, m/s.
    pub cruise_mps: f64,
    /// Lowest speed, m/s: also the arrival speed (the plough must engage the lock).
    pub min_mps: f64,
    /// Lateral error at which the speed has fallen to `min_mps`, metres.
    pub slow_at_lateral_m: f64,
}

impl SpeedProfile {
    /// The paper's profile: constant speed.
    pub fn constant(speed_mps: f64) -> Self {
        Self {
            cruise_mps: speed_mps,
            min_mps: speed_mps,
            slow_at_lateral_m: f64::INFINITY,
        }
    }

    /// Speed for the current lateral and heading errors, interpolated between cruise and min.
    pub fn speed_mps(&self, pose: &Pose) -> f64 {
        if !self.slow_at_lateral_m.is_finite() {
            return self.cruise_mps;
        }
        let badness = (pose.y_m.abs() / self.slow_at_lateral_m)
            .max(pose.theta_rad.abs() / 0.5)
            .min(1.0);
        self.cruise_mps - (self.cruise_mps - self.min_mps) * badness
    }
}

/// The eq. 14 path follower. Positive speed docks (towards +x); negative speed reverses along
/// the same axis (undocking) — the linearisation holds for any v != 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathFollower {
    pub kp: f64,
    pub kd: f64,
    pub profile: SpeedProfile,
    /// +1 docking (forwards), -1 undocking (backwards).
    pub direction: f64,
    pub limits: ChairLimits,
}

impl PathFollower {
    /// Critically damped PD at constant speed: `kd = 2 sqrt(kp)`.
    pub fn critically_damped(kp: f64, speed_mps: f64) -> Self {
        Self::new(kp, 2.0 * kp.sqrt(), SpeedProfile::constant(speed_mps))
    }

    pub fn new(kp: f64, kd: f64, profile: SpeedProfile) -> Self {
        Self {
            kp,
            kd,
            profile,
            direction: 1.0,
            limits: ChairLimits::default(),
        }
    }

    /// The same law driven backwards.
    pub fn reversing(self) -> Self {
        Self {
            direction: -1.0,
            ..self
        }
    }

    /// One control step from the pose estimate (eq. 14, saturated to the limits).
    pub fn step(&self, estimate: &Pose) -> Command {
        self.step_with_sin_cos(estimate, estimate.theta_rad.sin_cos())
    }

    /// [`Self::step`] for loops that already hold `(sin, cos)` of the estimate's heading.
    pub fn step_with_sin_cos(
        &self,
        estimate: &Pose,
        (sin_theta, cos_theta): (f64, f64),
    ) -> Command {
        let v = self.direction * self.profile.speed_mps(estimate);
        if cos_theta < COS_THETA_GUARD {
            // Facing (nearly) across or away from the path: turn back towards heading 0.
            let back = -wrap_angle(estimate.theta_rad).signum() * self.limits.max_turn_rate_radps;
            return Command::new(v, back).limited(&self.limits);
        }
        let omega = -self.kd * sin_theta / cos_theta - self.kp * estimate.y_m / (v * cos_theta);
        Command::new(v, omega).limited(&self.limits)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::kinematics::integrate_arc;

    /// Drives from `start` to x = 0 at 15 Hz; returns the lateral positions on the way.
    fn drive(follower: &PathFollower, start: Pose) -> Vec<f64> {
        let mut pose = start;
        let mut lateral = vec![pose.y_m];
        while pose.x_m < 0.0 && lateral.len() < 10_000 {
            pose = integrate_arc(pose, follower.step(&pose), 1.0 / 15.0);
            lateral.push(pose.y_m);
        }
        lateral
    }

    #[test]
    fn pd_converges_without_overshoot_where_p_only_overshoots_and_crosses_the_axis() {
        let start = Pose::new(-6.0, 0.2, 0.0);
        let pd = drive(&PathFollower::critically_damped(1.0, 0.3), start);
        assert!(
            pd.iter().all(|y| *y > -0.002),
            "PD crossed the axis: min {}",
            pd.iter().cloned().fold(f64::INFINITY, f64::min)
        );
        assert!(pd.last().unwrap().abs() < 0.01);
        let p_only = drive(
            &PathFollower::new(1.0, 0.0, SpeedProfile::constant(0.3)),
            start,
        );
        assert!(p_only.iter().any(|y| *y < -0.05), "P-only should overshoot");
    }

    #[test]
    fn the_guard_turns_back_at_full_rate_when_facing_across_the_path() {
        let follower = PathFollower::critically_damped(0.5, 0.3);
        let command = follower.step(&Pose::new(-1.8, 0.2, 1.5));
        assert_eq!(command.turn_rate_radps, -0.25);
        let command = follower.step(&Pose::new(-1.8, 0.2, -3.0));
        assert_eq!(command.turn_rate_radps, 0.25);
        assert!(command.speed_mps.is_finite() && command.turn_rate_radps.is_finite());
    }

    #[test]
    fn commands_never_exceed_the_limits() {
        let follower = PathFollower::critically_damped(2.0, 0.3);
        for y in [-0.5, -0.1, 0.0, 0.3, 0.5] {
            for theta in [-1.2, -0.3, 0.0, 0.4, 1.3] {
                let command = follower.step(&Pose::new(-1.5, y, theta));
                assert!(command.turn_rate_radps.abs() <= 0.25 && command.speed_mps.abs() <= 0.3);
            }
        }
    }

    #[test]
    fn reversing_follows_the_axis_backwards() {
        let follower = PathFollower::critically_damped(1.0, 0.3).reversing();
        let mut pose = Pose::new(0.0, 0.03, 0.05);
        for _ in 0..150 {
            pose = integrate_arc(pose, follower.step(&pose), 1.0 / 15.0);
        }
        assert!(
            pose.x_m < -2.5 && pose.y_m.abs() < 0.01 && pose.theta_rad.abs() < 0.02,
            "{pose:?}"
        );
    }

    #[test]
    fn the_speed_profile_slows_when_far_from_the_path() {
        let profile = SpeedProfile {
            cruise_mps: 0.3,
            min_mps: 0.15,
            slow_at_lateral_m: 0.3,
        };
        assert_eq!(profile.speed_mps(&Pose::new(-1.0, 0.0, 0.0)), 0.3);
        assert_eq!(profile.speed_mps(&Pose::new(-1.0, 0.6, 0.0)), 0.15);
    }
}
