//! Recovery mode: bring the chair onto the docking line (y = 0, theta = 0) before the path
//! follower takes over.
//!
//! First choice is a planned S-curve ([`super::planner`]), forwards or backwards, followed in
//! closed loop ([`super::path`]) and re-planned from the current estimate whenever the chair has
//! drifted off it (a better estimate, actuation error). The last resort, for starts no curve
//! fits (large headings, no room), is the paper's manoeuvre (PAPER_NOTES, "Control", eqs.
//! 15-17), closed loop: rotate in place to face the x-axis perpendicularly
//! (`theta_d = -sgn(y) pi/2`), drive across to y = 0, rotate to `theta_d = 0`. The paper ran each
//! step open loop after a vision fix; here every step is corrected from the current estimate.

use super::kinematics::{ChairLimits, Command};
use super::path::TrackingGains;
use super::planner::{Plan, PlanBounds, plan};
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
/// Off the planned path by more than this on `REPLAN_AFTER_ESTIMATES` estimates in a row, the
/// plan is made again from the estimate. One noisy estimate is not enough: a plan made from
/// noise starts off the chair's true pose (measured: re-planning on every estimate 6 cm off cost
/// 2 points of reliability under `--noise harsh`).
const REPLAN_LATERAL_M: f64 = 0.06;
const REPLAN_HEADING_RAD: f64 = 0.12;
const REPLAN_AFTER_ESTIMATES: usize = 5;

/// How the recovery brings the chair onto the line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecoveryConfig {
    /// Plan S-curves (`false`: always the paper's turn on the spot).
    pub plan_curves: bool,
    pub bounds: PlanBounds,
    pub tracking: TrackingGains,
}

/// The phase of the recovery manoeuvre.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum RecoveryPhase {
    /// Driving a planned S-curve forwards onto the line.
    CurveOntoAxis,
    /// Backing along a planned S-curve onto the line (no room ahead to curve).
    BackOntoAxis,
    /// Eq. 15: rotate to face the x-axis perpendicularly.
    FacePerpendicular,
    /// Eq. 16: translate |y| to reach y = 0.
    CrossToAxis,
    /// Eq. 17: rotate to theta = 0.
    FaceAlong,
}

impl RecoveryPhase {
    /// Whether the chair turns on the spot in this phase (the paper's manoeuvre).
    pub fn turns_on_the_spot(self) -> bool {
        matches!(self, Self::FacePerpendicular | Self::FaceAlong)
    }
}

/// The recovery manoeuvre in progress.
#[derive(Debug, Clone, PartialEq)]
pub enum Recovery {
    Planned(PlannedRecovery),
    OnTheSpot(SpotTurn),
}

impl Recovery {
    /// A planned curve from `estimate` if one fits (and curves are enabled), else the turn on the
    /// spot.
    pub fn start(estimate: &Pose, config: &RecoveryConfig) -> Self {
        let planned = config
            .plan_curves
            .then(|| plan(estimate, &config.bounds, None))
            .flatten();
        match planned {
            Some(plan) => Self::Planned(PlannedRecovery {
                plan,
                segment: 0,
                off_path_estimates: 0,
                config: *config,
            }),
            None => Self::OnTheSpot(SpotTurn::start(estimate, config.bounds.limits)),
        }
    }

    pub fn phase(&self) -> RecoveryPhase {
        match self {
            Self::Planned(planned) => planned.phase(),
            Self::OnTheSpot(spot) => spot.phase.into(),
        }
    }

    /// The plan being followed (none when turning on the spot).
    pub fn plan(&self) -> Option<&Plan> {
        match self {
            Self::Planned(planned) => Some(&planned.plan),
            Self::OnTheSpot(_) => None,
        }
    }

    /// One step; `None` once the chair is on the line.
    pub fn step(&mut self, estimate: &Pose) -> Option<Command> {
        match self {
            Self::Planned(planned) => planned.step(estimate),
            Self::OnTheSpot(spot) => spot.step(estimate),
        }
    }
}

/// A planned S-curve being followed.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedRecovery {
    plan: Plan,
    /// Index of the segment being driven.
    segment: usize,
    /// Consecutive estimates off the plan.
    off_path_estimates: usize,
    config: RecoveryConfig,
}

impl PlannedRecovery {
    /// The direction of the segment being driven (a backwards curve ends driving forwards along
    /// the line).
    fn direction(&self) -> f64 {
        self.plan
            .segments
            .get(self.segment)
            .map_or(1.0, |segment| segment.direction)
    }

    fn phase(&self) -> RecoveryPhase {
        if self.direction() < 0.0 {
            RecoveryPhase::BackOntoAxis
        } else {
            RecoveryPhase::CurveOntoAxis
        }
    }

    /// Follows the current segment; moves to the next past its end, and re-plans (in the current
    /// direction: no reversal mid-segment) when the chair is too far off it.
    fn step(&mut self, estimate: &Pose) -> Option<Command> {
        let mut replanned = false;
        loop {
            let segment = self.plan.segments.get(self.segment)?;
            let tracking = segment.track(estimate);
            if tracking.progress_m >= segment.length_m {
                self.segment += 1;
                self.off_path_estimates = 0;
                continue;
            }
            let off_path = tracking.lateral_m.abs() > REPLAN_LATERAL_M
                || tracking.heading_error_rad.abs() > REPLAN_HEADING_RAD;
            self.off_path_estimates = if off_path {
                self.off_path_estimates + 1
            } else {
                0
            };
            if self.off_path_estimates >= REPLAN_AFTER_ESTIMATES && !replanned {
                replanned = true;
                if let Some(plan) = plan(estimate, &self.config.bounds, Some(self.direction())) {
                    self.plan = plan;
                    self.segment = 0;
                    self.off_path_estimates = 0;
                    continue;
                }
            }
            return Some(segment.follow(
                estimate,
                self.config.tracking,
                &self.config.bounds.limits,
            ));
        }
    }
}

/// The steps of the turn on the spot (eqs. 15-17).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum SpotPhase {
    FacePerpendicular,
    CrossToAxis,
    FaceAlong,
}

impl From<SpotPhase> for RecoveryPhase {
    fn from(phase: SpotPhase) -> Self {
        match phase {
            SpotPhase::FacePerpendicular => Self::FacePerpendicular,
            SpotPhase::CrossToAxis => Self::CrossToAxis,
            SpotPhase::FaceAlong => Self::FaceAlong,
        }
    }
}

/// The paper's rotate-cross-rotate manoeuvre in progress.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpotTurn {
    phase: SpotPhase,
    /// The perpendicular heading chosen at the start (towards y = 0).
    crossing_heading_rad: f64,
    /// The side of the axis the chair started on (+1 left, -1 right).
    start_side: f64,
    limits: ChairLimits,
}

impl SpotTurn {
    fn start(estimate: &Pose, limits: ChairLimits) -> Self {
        let start_side = if estimate.y_m >= 0.0 { 1.0 } else { -1.0 };
        let phase = if estimate.y_m.abs() <= LATERAL_DONE_M {
            SpotPhase::FaceAlong
        } else {
            SpotPhase::FacePerpendicular
        };
        Self {
            phase,
            crossing_heading_rad: -start_side * FRAC_PI_2,
            start_side,
            limits,
        }
    }

    fn step(&mut self, estimate: &Pose) -> Option<Command> {
        loop {
            let command = match self.phase {
                SpotPhase::FacePerpendicular => {
                    self.rotate_towards(estimate, self.crossing_heading_rad)
                }
                SpotPhase::CrossToAxis => self.cross(estimate),
                SpotPhase::FaceAlong => self.rotate_towards(estimate, 0.0),
            };
            if let Some(command) = command {
                return Some(command.limited(&self.limits));
            }
            self.phase = match self.phase {
                SpotPhase::FacePerpendicular => SpotPhase::CrossToAxis,
                SpotPhase::CrossToAxis => SpotPhase::FaceAlong,
                SpotPhase::FaceAlong => return None,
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
    use crate::control::path::TrackingGains;

    fn config(plan_curves: bool) -> RecoveryConfig {
        RecoveryConfig {
            plan_curves,
            bounds: PlanBounds {
                join_before_x_m: -1.3,
                room_behind_x_m: -2.6,
                max_lateral_m: 1.0,
                limits: ChairLimits::default(),
            },
            tracking: TrackingGains::critically_damped(3.0),
        }
    }

    /// Runs a recovery on perfect estimates; the end pose and the phases it went through.
    fn recover(start: Pose, config: &RecoveryConfig) -> (Pose, Vec<RecoveryPhase>) {
        let mut pose = start;
        let mut recovery = Recovery::start(&pose, config);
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
        (pose, phases)
    }

    #[test]
    fn the_turn_on_the_spot_brings_a_gross_error_onto_the_axis_facing_along_it() {
        let (pose, phases) = recover(Pose::new(-1.8, 0.9, 80f64.to_radians()), &config(false));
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

    #[test]
    fn a_planned_curve_ends_on_the_axis_facing_along_it_without_turning_on_the_spot() {
        for start in [Pose::new(-2.2, 0.3, 0.0), Pose::new(-1.4, -0.45, 0.1)] {
            let (pose, phases) = recover(start, &config(true));
            assert!(
                phases.iter().all(|phase| !phase.turns_on_the_spot()),
                "{start:?}: {phases:?}"
            );
            assert!(
                pose.y_m.abs() <= 0.01
                    && pose.theta_rad.abs() <= 0.02
                    && (pose.x_m - -1.3).abs() < 0.03,
                "{start:?}: {pose:?}"
            );
        }
    }

    #[test]
    fn with_no_curve_that_fits_the_chair_turns_on_the_spot() {
        let facing_away = Pose::new(-1.4, 0.5, 3.0);
        let recovery = Recovery::start(&facing_away, &config(true));
        assert!(recovery.plan().is_none());
        assert!(recovery.phase().turns_on_the_spot());
    }
}
