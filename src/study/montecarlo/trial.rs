//! One Monte Carlo trial: the chair from a random start under the chosen controller, with
//! localisation noise, latency and actuation noise, to x = 0 (or a timeout or an abort).

use super::{ControllerKind, MAX_LATENCY_FRAMES, RecoveryKind, RowTally, StudyConfig};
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

/// A trial's random draws: its start pose and, per control step, the five Gaussians the step
/// uses, in the order the generator yields them. Every row of the study meets the same draws
/// (common random numbers), so they are drawn once a trial and shared by the rows: the draws
/// cost as much as the controller, and a sweep has twenty rows.
pub struct TrialDraws {
    rng: SmallRng,
    start: Pose,
    steps: Vec<StepDraws>,
}

/// One control step's standard normal draws.
#[derive(Debug, Clone, Copy)]
struct StepDraws {
    heading: f64,
    x: f64,
    y: f64,
    speed: f64,
    turn: f64,
}

impl TrialDraws {
    /// The draws of trial `trial` of the study: its start now, the steps' draws when first asked.
    pub fn new(config: &StudyConfig, trial: usize) -> Self {
        let mut rng = trial_rng(config.seed, trial);
        let start_box = &config.start_box;
        let heading = Normal::new(0.0, start_box.heading_sigma_rad.max(0.0))
            .map_or(0.0, |n| n.sample(&mut rng));
        let start = Pose::new(
            rng.random_range(start_box.x_m[0]..=start_box.x_m[1]),
            rng.random_range(start_box.y_m[0]..=start_box.y_m[1]),
            heading,
        );
        Self {
            rng,
            start,
            steps: Vec::new(),
        }
    }

    /// Step `step`'s draws, drawing every step up to it that no row has reached yet.
    fn step(&mut self, step: usize) -> StepDraws {
        while self.steps.len() <= step {
            let mut gaussian = || -> f64 { StandardNormal.sample(&mut self.rng) };
            self.steps.push(StepDraws {
                heading: gaussian(),
                x: gaussian(),
                y: gaussian(),
                speed: gaussian(),
                turn: gaussian(),
            });
        }
        self.steps[step]
    }
}

/// Runs trial `trial` of row `row` of the study.
pub fn run_trial(config: &StudyConfig, row: usize, trial: usize, record_path: bool) -> TrialResult {
    run_trial_with(
        config,
        row,
        &mut TrialDraws::new(config, trial),
        record_path,
    )
}

/// Runs row `row` of the study on a trial's `draws` (shared with the trial's other rows).
pub fn run_trial_with(
    config: &StudyConfig,
    row: usize,
    draws: &mut TrialDraws,
    record_path: bool,
) -> TrialResult {
    let mut run = TrialRun::new(config, row, draws.start, record_path);
    for step in 0..max_steps(config) {
        if let Some(result) = run.step(config, draws.step(step)) {
            return result;
        }
    }
    run.timed_out(config)
}

/// Runs a trial on every row of the study, stepping the rows in lockstep on its `draws`, and
/// counts each row's result in its tally. A chair's steps form one long chain of dependent
/// arithmetic (each pose needs the last); the rows' chains are independent, so interleaving
/// them lets the processor overlap one row's divisions with another's instead of waiting.
pub fn run_rows(config: &StudyConfig, draws: &mut TrialDraws, tallies: &mut [RowTally]) {
    let mut runs: Vec<TrialRun> = (0..tallies.len())
        .map(|row| TrialRun::new(config, row, draws.start, false))
        .collect();
    let mut running = vec![true; runs.len()];
    let mut left = runs.len();
    for step in 0..max_steps(config) {
        let drawn = draws.step(step);
        for ((run, tally), running) in runs.iter_mut().zip(tallies.iter_mut()).zip(&mut running) {
            if !*running {
                continue;
            }
            if let Some(result) = run.step(config, drawn) {
                tally.add(&result);
                *running = false;
                left -= 1;
            }
        }
        if left == 0 {
            return;
        }
    }
    let unfinished = runs.iter_mut().zip(tallies).zip(running);
    for ((run, tally), _) in unfinished.filter(|(_, running)| *running) {
        tally.add(&run.timed_out(config));
    }
}

/// Control steps before a trial times out.
fn max_steps(config: &StudyConfig) -> usize {
    (config.max_time_s * config.rate_hz).ceil() as usize
}

/// One row's trial in progress: the chair's true pose, the estimates on their way to the
/// controller, and the controller; [`TrialRun::step`] advances it one control step.
struct TrialRun {
    start: Pose,
    pose: Pose,
    /// (sin, cos) of the true heading, carried along instead of recomputed.
    sin_cos: (f64, f64),
    /// Ring of the last latency + 1 estimates with (sin, cos) of their heading: written at
    /// `newest`, read one slot later.
    delayed: [(Pose, (f64, f64)); MAX_LATENCY_FRAMES + 1],
    newest: usize,
    latency: usize,
    controller: Controller,
    steps_done: usize,
    recovered: bool,
    turned_on_the_spot: bool,
    path: Option<Vec<Pose>>,
}

impl TrialRun {
    fn new(config: &StudyConfig, row: usize, start: Pose, record_path: bool) -> Self {
        let sin_cos = start.theta_rad.sin_cos();
        Self {
            start,
            pose: start,
            sin_cos,
            delayed: [(start, sin_cos); MAX_LATENCY_FRAMES + 1],
            newest: 0,
            latency: config.noise.latency_frames.min(MAX_LATENCY_FRAMES),
            controller: Controller::new(config, row),
            steps_done: 0,
            recovered: false,
            turned_on_the_spot: false,
            path: record_path.then(Vec::new),
        }
    }

    /// One control step on its draws; the result once the trial has ended.
    fn step(&mut self, config: &StudyConfig, drawn: StepDraws) -> Option<TrialResult> {
        let (noise, dt_s, pose) = (config.noise, 1.0 / config.rate_hz, self.pose);
        if let Some(path) = &mut self.path {
            path.push(pose);
        }
        let heading_error = noise.heading_sigma_rad * drawn.heading;
        let estimate = Pose::new(
            pose.x_m + noise.position_sigma_m * drawn.x,
            pose.y_m + noise.position_sigma_m * drawn.y,
            pose.theta_rad + heading_error,
        );
        self.delayed[self.newest] = (
            estimate,
            sin_cos_of_sum(pose.theta_rad, self.sin_cos, heading_error),
        );
        self.newest = if self.newest == self.latency {
            0
        } else {
            self.newest + 1
        };
        // Before `latency` frames have passed, the slot still holds the start pose.
        let (used, used_sin_cos) = self.delayed[self.newest];
        let command = self.controller.step(&used, used_sin_cos, dt_s);
        match self.controller.state() {
            Some(DockingState::Aborted(_)) => {
                return Some(self.finish(config, TrialOutcome::Aborted, None));
            }
            Some(DockingState::Docked) => {
                return Some(self.finish(config, judge(config, &pose), Some(pose)));
            }
            Some(DockingState::Recovery(phase)) => {
                self.recovered = true;
                self.turned_on_the_spot |= phase.turns_on_the_spot();
            }
            _ => {}
        }
        let executed = Command::new(
            command.speed_mps * (1.0 + noise.actuation_sigma * drawn.speed),
            command.turn_rate_radps * (1.0 + noise.actuation_sigma * drawn.turn),
        );
        let (next, next_sin_cos) = advance(pose, self.sin_cos, executed, dt_s);
        self.steps_done += 1;
        if next.x_m >= 0.0 {
            let arrival = crossing(&pose, &next);
            if let Some(path) = &mut self.path {
                path.push(arrival);
            }
            return Some(self.finish(config, judge(config, &arrival), Some(arrival)));
        }
        self.pose = next;
        self.sin_cos = next_sin_cos;
        None
    }

    /// The result of a trial that ran out of time.
    fn timed_out(&mut self, config: &StudyConfig) -> TrialResult {
        self.finish(config, TrialOutcome::Timeout, None)
    }

    fn finish(
        &mut self,
        config: &StudyConfig,
        outcome: TrialOutcome,
        arrival: Option<Pose>,
    ) -> TrialResult {
        TrialResult {
            outcome,
            duration_s: self.steps_done as f64 * (1.0 / config.rate_hz),
            steps: self.steps_done,
            recovered: self.recovered,
            turned_on_the_spot: self.turned_on_the_spot,
            start: self.start,
            arrival,
            path: self.path.take().unwrap_or_default(),
        }
    }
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
