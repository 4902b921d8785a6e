//! One Monte Carlo trial: the chair from a random start under the chosen controller, with
//! localisation noise, latency and actuation noise, to x = 0 (or a timeout or an abort).

use super::{ControllerKind, MAX_LATENCY_FRAMES, RecoveryKind, StudyConfig};
use crate::control::{
    Command, DockingState, PathFollower, SpeedProfile, Supervisor, SupervisorConfig, advance,
    sin_cos_of_sum,
};
use crate::geometry::{Pose, wrap_angle};
use rand::{Rng, SeedableRng, rngs::SmallRng};
use rand_distr::{Distribution, Normal, StandardNormal};

/// How a trial ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TrialOutcome {
    Success,
    Lateral,
    Heading,
    Timeout,
    Aborted,
}

/// A trial's result; the path only when asked for (plots).
#[derive(Debug, Clone, PartialEq)]
pub struct TrialResult {
    pub outcome: TrialOutcome,
    /// Simulated time from the start to the end of the trial, seconds.
    pub duration_s: f64,
    /// Control steps from the start to the end of the trial (`duration_s` times the rate).
    pub steps: usize,
    /// Whether the hybrid supervisor ran its recovery mode.
    pub recovered: bool,
    /// Whether it turned the chair on the spot (the paper's recovery).
    pub turned_on_the_spot: bool,
    pub start: Pose,
    pub arrival: Option<Pose>,
    pub path: Vec<Pose>,
}

/// The generator of trial `trial`: a SplitMix64-style mix of the seed and the trial number, so
/// that neighbouring seeds give unrelated streams. It does not depend on the row: every gain
/// set meets the same starts and the same noise (common random numbers), which sharpens the
/// comparison between gains, and a gain's result does not depend on where it sits in the list.
fn trial_rng(seed: u64, trial: usize) -> SmallRng {
    let mut h = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (trial as u64).wrapping_mul(0xD1B5_4A32_D192_ED03);
    h = (h ^ (h >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    h = (h ^ (h >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    SmallRng::seed_from_u64(h ^ (h >> 31))
}

enum Controller {
    Follower(PathFollower),
    Hybrid(Box<Supervisor>),
}

impl Controller {
    fn new(config: &StudyConfig, row: usize) -> Self {
        let gains = config.gains[row];
        match config.controller {
            ControllerKind::P => Self::Follower(PathFollower::new(
                gains.kp,
                0.0,
                SpeedProfile::constant(config.speed_mps),
            )),
            ControllerKind::Pd => Self::Follower(PathFollower::new(
                gains.kp,
                gains.kd,
                SpeedProfile::constant(config.speed_mps),
            )),
            ControllerKind::Hybrid => {
                let follower =
                    PathFollower::new(gains.kp, gains.kd, SpeedProfile::constant(config.speed_mps));
                let mut supervisor_config = SupervisorConfig::for_site(&config.site, follower);
                supervisor_config.recovery.plan_curves = config.recovery == RecoveryKind::Curve;
                let mut supervisor = Supervisor::new(supervisor_config);
                supervisor.start_docking();
                Self::Hybrid(Box::new(supervisor))
            }
        }
    }

    fn step(&mut self, estimate: &Pose, estimate_sin_cos: (f64, f64), dt_s: f64) -> Command {
        match self {
            Self::Follower(follower) => follower.step_with_sin_cos(estimate, estimate_sin_cos),
            Self::Hybrid(supervisor) => supervisor.step(Some(*estimate), dt_s),
        }
    }

    fn state(&self) -> Option<DockingState> {
        match self {
            Self::Follower(_) => None,
            Self::Hybrid(supervisor) => Some(supervisor.state()),
        }
    }
}

/// Runs trial `trial` of row `row` of the study.
pub fn run_trial(config: &StudyConfig, row: usize, trial: usize, record_path: bool) -> TrialResult {
    let mut rng = trial_rng(config.seed, trial);
    let start_box = &config.start_box;
    let heading =
        Normal::new(0.0, start_box.heading_sigma_rad.max(0.0)).map_or(0.0, |n| n.sample(&mut rng));
    let start = Pose::new(
        rng.random_range(start_box.x_m[0]..=start_box.x_m[1]),
        rng.random_range(start_box.y_m[0]..=start_box.y_m[1]),
        heading,
    );
    let dt_s = 1.0 / config.rate_hz;
    let noise = config.noise;
    let mut sin_cos = start.theta_rad.sin_cos();
    let latency = noise.latency_frames.min(MAX_LATENCY_FRAMES);
    // Estimates with (sin, cos) of their heading.
    let mut delayed = [(start, sin_cos); MAX_LATENCY_FRAMES + 1];
    let mut controller = Controller::new(config, row);
    let mut pose = start;
    // Ring of the last latency + 1 estimates: written at `newest`, read one slot later.
    let mut newest = 0;
    let mut path = Vec::new();
    let steps = (config.max_time_s * config.rate_hz).ceil() as usize;
    let mut recovered = false;
    let mut turned_on_the_spot = false;
    let result =
        |outcome, arrival, path, step: usize, (recovered, turned_on_the_spot)| TrialResult {
            outcome,
            duration_s: step as f64 * dt_s,
            steps: step,
            recovered,
            turned_on_the_spot,
            start,
            arrival,
            path,
        };
    for step in 0..steps {
        if record_path {
            path.push(pose);
        }
        let mut gaussian = || -> f64 { StandardNormal.sample(&mut rng) };
        let heading_error = noise.heading_sigma_rad * gaussian();
        let estimate = Pose::new(
            pose.x_m + noise.position_sigma_m * gaussian(),
            pose.y_m + noise.position_sigma_m * gaussian(),
            pose.theta_rad + heading_error,
        );
        delayed[newest] = (
            estimate,
            sin_cos_of_sum(pose.theta_rad, sin_cos, heading_error),
        );
        newest = if newest == latency { 0 } else { newest + 1 };
        // Before `latency` frames have passed, the slot still holds the start pose.
        let (used, used_sin_cos) = delayed[newest];
        let command = controller.step(&used, used_sin_cos, dt_s);
        match controller.state() {
            Some(DockingState::Aborted(_)) => {
                return result(
                    TrialOutcome::Aborted,
                    None,
                    path,
                    step,
                    (recovered, turned_on_the_spot),
                );
            }
            Some(DockingState::Docked) => {
                return result(
                    judge(config, &pose),
                    Some(pose),
                    path,
                    step,
                    (recovered, turned_on_the_spot),
                );
            }
            Some(DockingState::Recovery(phase)) => {
                recovered = true;
                turned_on_the_spot |= phase.turns_on_the_spot();
            }
            _ => {}
        }
        let executed = Command::new(
            command.speed_mps * (1.0 + noise.actuation_sigma * gaussian()),
            command.turn_rate_radps * (1.0 + noise.actuation_sigma * gaussian()),
        );
        let (next, next_sin_cos) = advance(pose, sin_cos, executed, dt_s);
        if next.x_m >= 0.0 {
            let arrival = crossing(&pose, &next);
            if record_path {
                path.push(arrival);
            }
            return result(
                judge(config, &arrival),
                Some(arrival),
                path,
                step + 1,
                (recovered, turned_on_the_spot),
            );
        }
        pose = next;
        sin_cos = next_sin_cos;
    }
    result(
        TrialOutcome::Timeout,
        None,
        path,
        steps,
        (recovered, turned_on_the_spot),
    )
}

/// The pose where the step from `before` to `after` crosses x = 0 (linear within the step).
fn crossing(before: &Pose, after: &Pose) -> Pose {
    let fraction = (0.0 - before.x_m) / (after.x_m - before.x_m);
    Pose::new(
        0.0,
        before.y_m + fraction * (after.y_m - before.y_m),
        before.theta_rad + fraction * wrap_angle(after.theta_rad - before.theta_rad),
    )
}

/// Success per `dock_tolerance`: |y| and |theta| within it at x = 0.
fn judge(config: &StudyConfig, arrival: &Pose) -> TrialOutcome {
    let tolerance = &config.site.dock_tolerance;
    if arrival.y_m.abs() > tolerance.y_m {
        TrialOutcome::Lateral
    } else if wrap_angle(arrival.theta_rad).abs() > tolerance.theta_rad {
        TrialOutcome::Heading
    } else {
        TrialOutcome::Success
    }
}
