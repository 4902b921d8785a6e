//! Unicycle kinematics of the differential-drive chair (PAPER_NOTES eq. 11) and its safety
//! limits: `x' = v cos(theta)`, `y' = v sin(theta)`, `theta' = omega`.

use crate::geometry::{Pose, wrap_angle};
use serde::{Deserialize, Serialize};

/// Below this |omega dt| an arc is integrated as a straight segment (the arc formula's 0/0).
const STRAIGHT_ARC_RAD: f64 = 1e-9;

/// The speed and turn-rate limits dictated by safety (the paper's: 0.3 m/s, 0.25 rad/s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ChairLimits {
    pub max_speed_mps: f64,
    pub max_turn_rate_radps: f64,
}

impl Default for ChairLimits {
    fn default() -> Self {
        Self {
            max_speed_mps: 0.3,
            max_turn_rate_radps: 0.25,
        }
    }
}

/// A velocity command to the chair.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct Command {
    pub speed_mps: f64,
    pub turn_rate_radps: f64,
}

impl Command {
    pub const STOP: Self = Self {
        speed_mps: 0.0,
        turn_rate_radps: 0.0,
    };

    pub fn new(speed_mps: f64, turn_rate_radps: f64) -> Self {
        Self {
            speed_mps,
            turn_rate_radps,
        }
    }

    /// The command clamped to the limits; a non-finite component becomes a stop.
    pub fn limited(self, limits: &ChairLimits) -> Self {
        if !self.speed_mps.is_finite() || !self.turn_rate_radps.is_finite() {
            return Self::STOP;
        }
        Self {
            speed_mps: self
                .speed_mps
                .clamp(-limits.max_speed_mps, limits.max_speed_mps),
            turn_rate_radps: self
                .turn_rate_radps
                .clamp(-limits.max_turn_rate_radps, limits.max_turn_rate_radps),
        }
    }
}

/// Integrates eq. 11 exactly over `dt_s` under a constant command (zero-order hold): the chair
/// moves along a circular arc of radius v / omega,
/// `x += v/omega (sin(theta + omega dt) - sin(theta))`, `y -= v/omega (cos(theta + omega dt) - cos(theta))`.
pub fn integrate_arc(pose: Pose, command: Command, dt_s: f64) -> Pose {
    advance(pose, pose.theta_rad.sin_cos(), command, dt_s).0
}

/// [`integrate_arc`] for loops that already hold `(sin, cos)` of the start heading: returns the
/// end pose and `(sin, cos)` of its heading, so each step costs one `sin_cos`.
pub fn advance(
    pose: Pose,
    start_sin_cos: (f64, f64),
    command: Command,
    dt_s: f64,
) -> (Pose, (f64, f64)) {
    let (v, omega) = (command.speed_mps, command.turn_rate_radps);
    let turn = omega * dt_s;
    let theta_end = pose.theta_rad + turn;
    let (sin_start, cos_start) = start_sin_cos;
    let end_sin_cos = sin_cos_of_sum(pose.theta_rad, start_sin_cos, turn);
    let (dx, dy) = if turn.abs() < STRAIGHT_ARC_RAD {
        (v * dt_s * cos_start, v * dt_s * sin_start)
    } else {
        let radius = v / omega;
        (
            radius * (end_sin_cos.0 - sin_start),
            -radius * (end_sin_cos.1 - cos_start),
        )
    };
    (
        Pose::new(pose.x_m + dx, pose.y_m + dy, wrap_angle(theta_end)),
        end_sin_cos,
    )
}

/// Turns up to this size are applied to (sin, cos) by angle addition with Taylor series (their
/// truncation error, |turn|^7 / 5040, is below 2e-15 here: the limit is 0.0167 rad a step at
/// 15 Hz); larger ones call `sin_cos`.
const SMALL_TURN_RAD: f64 = 0.025;

/// `(sin, cos)` of `theta + turn`, given `(sin, cos)` of theta: by angle addition for a small turn
/// (no libm call), else directly.
pub fn sin_cos_of_sum(theta_rad: f64, sin_cos: (f64, f64), turn_rad: f64) -> (f64, f64) {
    rotated_sin_cos(sin_cos, turn_rad).unwrap_or_else(|| (theta_rad + turn_rad).sin_cos())
}

/// `(sin, cos)` of `theta + turn` from `(sin, cos)` of theta, for a small turn:
/// `sin(a + d) = sin a cos d + cos a sin d`, `cos(a + d) = cos a cos d - sin a sin d`.
fn rotated_sin_cos((sin_a, cos_a): (f64, f64), turn: f64) -> Option<(f64, f64)> {
    if turn.abs() > SMALL_TURN_RAD {
        return None;
    }
    let d2 = turn * turn;
    // Multiplications by the reciprocals, not divisions: this sits in the chain of dependent
    // arithmetic from one pose to the next, where a division's latency is paid in full.
    let sin_d = turn * (1.0 - d2 * (1.0 / 6.0) * (1.0 - d2 * (1.0 / 20.0)));
    let cos_d = 1.0 - d2 * 0.5 * (1.0 - d2 * (1.0 / 12.0) * (1.0 - d2 * (1.0 / 30.0)));
    Some((sin_a * cos_d + cos_a * sin_d, cos_a * cos_d - sin_a * sin_d))
}

/// The slowest response to a change of command a chair may be said to have, seconds (a chair
/// that takes longer to follow its command is broken): the bound of hardware.json's and a
/// campaign's `chair_response_time_s`.
pub const MAX_CHAIR_RESPONSE_TIME_S: f64 = 2.0;

/// The chair's speed and turn rate after one period of `period_s` commanded `command`, from
/// `velocity`: a first-order lag of time constant `response_time_s`,
/// `v_{k+1} = v_k + (1 - exp(-T / tau)) (v_c - v_k)` (at once when `tau` is 0).
pub fn chair_response(
    velocity: Command,
    command: Command,
    period_s: f64,
    response_time_s: f64,
) -> Command {
    if response_time_s <= 0.0 {
        return command;
    }
    let share = 1.0 - (-period_s / response_time_s).exp();
    let toward = |now: f64, target: f64| now + share * (target - now);
    Command::new(
        toward(velocity.speed_mps, command.speed_mps),
        toward(velocity.turn_rate_radps, command.turn_rate_radps),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn a_quarter_circle_ends_where_the_analytic_solution_says() {
        // v = 0.3, omega = 0.25: radius 1.2 m; a quarter turn takes 2 pi / 4 / 0.25 s.
        let quarter_s = PI / 2.0 / 0.25;
        let mut pose = Pose::new(0.0, 0.0, 0.0);
        let steps = 100;
        for _ in 0..steps {
            pose = integrate_arc(pose, Command::new(0.3, 0.25), quarter_s / steps as f64);
        }
        assert!(
            (pose.x_m - 1.2).abs() < 1e-12 && (pose.y_m - 1.2).abs() < 1e-12,
            "{pose:?}"
        );
        assert!((pose.theta_rad - PI / 2.0).abs() < 1e-12);
    }

    #[test]
    fn one_step_equals_many_small_steps_under_the_same_command() {
        let start = Pose::new(-1.8, 0.3, -0.4);
        let command = Command::new(0.25, -0.2);
        let once = integrate_arc(start, command, 2.0);
        let many = (0..2000).fold(start, |p, _| integrate_arc(p, command, 0.001));
        assert!(once.distance_m(&many) < 1e-12 && (once.theta_rad - many.theta_rad).abs() < 1e-12);
    }

    #[test]
    fn small_turns_rotate_sin_and_cos_to_machine_precision() {
        for (theta, turn) in [(0.3, 0.0167), (-2.9, -0.025), (1.2, 1e-6)] {
            let (s, c) = rotated_sin_cos(f64::sin_cos(theta), turn).unwrap();
            let (s_ref, c_ref) = f64::sin_cos(theta + turn);
            assert!(
                (s - s_ref).abs() < 2e-15 && (c - c_ref).abs() < 2e-15,
                "{theta} {turn}"
            );
        }
        assert!(rotated_sin_cos((0.0, 1.0), 0.05).is_none());
    }

    #[test]
    fn straight_motion_needs_no_turn_rate() {
        let end = integrate_arc(Pose::new(0.0, 0.0, PI / 4.0), Command::new(0.2, 0.0), 1.0);
        assert!((end.x_m - 0.2 / 2f64.sqrt()).abs() < 1e-12 && (end.y_m - end.x_m).abs() < 1e-12);
    }

    #[test]
    fn limits_clamp_and_reject_non_finite_commands() {
        let limits = ChairLimits::default();
        assert_eq!(
            Command::new(1.0, -3.0).limited(&limits),
            Command::new(0.3, -0.25)
        );
        assert_eq!(Command::new(f64::NAN, 0.1).limited(&limits), Command::STOP);
    }

    #[test]
    fn a_chair_with_a_response_time_reaches_63_percent_of_a_step_after_one_time_constant() {
        let (period_s, response_time_s) = (1.0 / 15.0, 0.2);
        let command = Command::new(0.3, -0.25);
        let mut velocity = Command::STOP;
        for _ in 0..3 {
            velocity = chair_response(velocity, command, period_s, response_time_s);
        }
        // Three periods are exactly one time constant: 1 - 1/e of the step.
        let reached = 1.0 - (-1.0f64).exp();
        assert!((velocity.speed_mps - 0.3 * reached).abs() < 1e-12);
        assert!((velocity.turn_rate_radps + 0.25 * reached).abs() < 1e-12);
    }

    #[test]
    fn a_chair_without_a_response_time_executes_its_command_at_once() {
        let command = Command::new(0.2, 0.1);
        assert_eq!(
            chair_response(Command::STOP, command, 1.0 / 15.0, 0.0),
            command
        );
    }
}
