//! Recovery mode (PAPER_NOTES, "Control", eqs. 15-17), closed loop: rotate in place to face the
//! x-axis perpendicularly (`theta_d = -sgn(y) pi/2`), drive across to y = 0, rotate to
//! `theta_d = 0`; the path follower then takes over. The paper ran each step open loop after a
//! vision fix; here every step is corrected from the current estimate.

use super::kinematics::{ChairLimits, Command};
use crate::geometry::{Pose, wrap_angle};
use serde::Serialize;
use std::f64::consts::FRAC_PI_2;

/// Proportional gain of the in-place rotations, (rad/s) per rad of heading error.
const ROTATE_GAIN_PER_S: f64 = 1.5;
/// A rotation is complete within this heading error, rad.
const HEADING_DONE_RAD: f64 = 0.03;
/// The crossing is complete within this lateral error, metres.
const LATERAL_DONE_M: f64 = 0.01;
/// Speed of the crossing per metre of lateral error, 1/s, and its floor, m/s.
const CROSS_GAIN_PER_S: f64 = 1.0;
const CROSS_MIN_SPEED_MPS: f64 = 0.05;

/// The phase of the recovery manoeuvre.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum RecoveryPhase {
    /// Eq. 15: rotate to face the x-axis perpendicularly.
    FacePerpendicular,
    /// Eq. 16: translate |y| to reach y = 0.
    CrossToAxis,
    /// Eq. 17: rotate to theta = 0.
    FaceAlong,
}

/// The recovery manoeuvre in progress.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Recovery {
    phase: RecoveryPhase,
    /// The perpendicular heading chosen at the start (towards y = 0).
    crossing_heading_rad: f64,
    /// The side of the axis the chair started on (+1 left, -1 right).
    start_side: f64,
    limits: ChairLimits,
}

impl Recovery {
    pub fn start(estimate: &Pose, limits: ChairLimits) -> Self {
        let start_side = if estimate.y_m >= 0.0 { 1.0 } else { -1.0 };
        let phase = if estimate.y_m.abs() <= LATERAL_DONE_M {
            RecoveryPhase::FaceAlong
        } else {
            RecoveryPhase::FacePerpendicular
        };
        Self {
            phase,
            crossing_heading_rad: -start_side * FRAC_PI_2,
            start_side,
            limits,
        }
    }

    pub fn phase(&self) -> RecoveryPhase {
        self.phase
    }

    /// One step; `None` once the manoeuvre is complete.
    pub fn step(&mut self, estimate: &Pose) -> Option<Command> {
        loop {
            let command = match self.phase {
                RecoveryPhase::FacePerpendicular => {
                    self.rotate_towards(estimate, self.crossing_heading_rad)
                }
                RecoveryPhase::CrossToAxis => self.cross(estimate),
                RecoveryPhase::FaceAlong => self.rotate_towards(estimate, 0.0),
            };
            if let Some(command) = command {
                return Some(command.limited(&self.limits));
            }
            self.phase = match self.phase {
                RecoveryPhase::FacePerpendicular => RecoveryPhase::CrossToAxis,
                RecoveryPhase::CrossToAxis => RecoveryPhase::FaceAlong,
                RecoveryPhase::FaceAlong => return None,
            };
        }
    }

    fn rotate_towards(&self, estimate: &Pose, heading_rad: f64) -> Option<Command> {
        let error = wrap_angle(heading_rad - estimate.theta_rad);
        (error.abs() > HEADING_DONE_RAD).then(|| Command::new(0.0, ROTATE_GAIN_PER_S * error))
    }

    /// Eq. 16 closed loop: forwards along the perpendicular heading, slowing as y -> 0, with the
    /// heading held; done on reaching the axis (or crossing it).
    fn cross(&self, estimate: &Pose) -> Option<Command> {
        let remaining = estimate.y_m * self.start_side;
        if remaining <= LATERAL_DONE_M {
            return None;
        }
        let speed = (CROSS_GAIN_PER_S * remaining).max(CROSS_MIN_SPEED_MPS);
        let heading_error = wrap_angle(self.crossing_heading_rad - estimate.theta_rad);
        Some(Command::new(speed, ROTATE_GAIN_PER_S * heading_error))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::kinematics::integrate_arc;

    #[test]
    fn recovery_brings_a_gross_error_onto_the_axis_facing_along_it() {
        let mut pose = Pose::new(-1.8, 0.9, 80f64.to_radians());
        let mut recovery = Recovery::start(&pose, ChairLimits::default());
        let mut phases = vec![recovery.phase()];
        let mut steps = 0;
        while let Some(command) = recovery.step(&pose) {
            assert!(command.turn_rate_radps.abs() <= 0.25 && command.speed_mps.abs() <= 0.3);
            pose = integrate_arc(pose, command, 1.0 / 15.0);
            if phases.last() != Some(&recovery.phase()) {
                phases.push(recovery.phase());
            }
            steps += 1;
            assert!(steps < 2000, "recovery did not finish");
        }
        assert_eq!(
            phases,
            [
                RecoveryPhase::FacePerpendicular,
                RecoveryPhase::CrossToAxis,
                RecoveryPhase::FaceAlong
            ]
        );
        assert!(
            pose.y_m.abs() <= 0.015 && pose.theta_rad.abs() <= 0.03,
            "{pose:?}"
        );
    }
}
