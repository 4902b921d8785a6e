//! The hybrid supervisor: an explicit state machine around the path follower and the recovery
//! mode, with the safety aborts (leaving the rail corridor, no progress) and undocking.
//!
//! Idle -> Localising -> [Recovery(phase)] -> PathFollowing -> Docked | Aborted(reason);
//! Docked -> Undocking -> Undocked. A missing estimate stops the chair for that step.

use super::follower::PathFollower;
use super::fusion::PoseFusion;
use super::kinematics::{ChairLimits, Command, integrate_arc};
use super::path::TrackingGains;
use super::planner::{Plan, PlanBounds};
use super::recovery::{Recovery, RecoveryConfig, RecoveryPhase};
use crate::calib::SiteCalib;
use crate::geometry::Pose;
use serde::Serialize;
use std::fmt;

/// Step of the forward simulation that predicts where the path follower will arrive, seconds.
const PREDICTION_STEP_S: f64 = 1.0 / 15.0;
/// The forward simulation gives up after this long (it is then a predicted miss), seconds.
const PREDICTION_HORIZON_S: f64 = 60.0;
/// While path following, the prediction is re-checked this often, seconds.
const PREDICTION_PERIOD_S: f64 = 1.0;
/// Room to back into behind the handoff box, metres (the camera still sees the chair there).
const ROOM_BEHIND_HANDOFF_M: f64 = 0.3;
/// Room either side of the handoff box, metres.
const ROOM_BESIDE_HANDOFF_M: f64 = 0.5;
/// Share of each vision estimate in the supervisor's lateral position and heading. Measured
/// (`atrs montecarlo --controller hybrid --noise harsh`, 25,000 starts, kp 0.5 / 1.0 / 2.0): 1
/// (no fusion) 99.22 / 99.30 / 98.78 %, 0.3 99.89 / 99.92 / 99.20 %; under the paper's noise
/// 100 % either way. `atrs simulate --trials 100`: 100 docked, no back-off, either way.
const ESTIMATE_GAIN: f64 = 0.3;
/// Spatial frequency of the curve's tracking law, 1/m. Measured before the estimate filter
/// (`atrs montecarlo --controller hybrid --noise harsh`, 25,000 starts, kp 0.5): 5/m 99.22 %,
/// 6/m 99.36 %, 7/m 99.40 %, each step 0.1 s slower: stiffer tracking slows the chair at the
/// turn-rate limit.
const CURVE_TRACKING_PER_M: f64 = 6.0;

/// Why the supervisor stopped the chair for good (serialised with its reason code,
/// `engine::reasons`).
#[derive(Debug, Clone, Copy, PartialEq, Default, strum::EnumIter, thiserror::Error)]
pub enum AbortReason {
    /// Outside the corridor the rails' clearance allows, at the platform edge.
    #[error("stopped: {:.0} cm off the line at the platform edge", .y_m.abs() * 100.0)]
    LeftCorridor { y_m: f64, theta_rad: f64 },
    /// No progress towards the dock for the configured time.
    #[default]
    #[error("stopped: no progress towards the lift")]
    NoProgress,
    /// The recovery manoeuvre took too long.
    #[error("stopped: recovery took too long")]
    RecoveryTimeout,
}

/// The supervisor's state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum DockingState {
    Idle,
    Localising,
    Recovery(RecoveryPhase),
    PathFollowing,
    Docked,
    /// Reversing along the docking line to the staging pose, to try the docking again.
    BackingOff,
    Undocking,
    Undocked,
    Aborted(AbortReason),
}

impl fmt::Display for DockingState {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Idle => write!(f, "idle"),
            Self::Localising => write!(f, "looking for the chair"),
            Self::Recovery(RecoveryPhase::CurveOntoAxis) => {
                write!(f, "recovering: curving onto the docking line")
            }
            Self::Recovery(RecoveryPhase::BackOntoAxis) => {
                write!(f, "recovering: backing onto the docking line")
            }
            Self::Recovery(RecoveryPhase::FacePerpendicular) => {
                write!(f, "recovering: turning to face the docking line")
            }
            Self::Recovery(RecoveryPhase::CrossToAxis) => {
                write!(f, "recovering: driving onto the docking line")
            }
            Self::Recovery(RecoveryPhase::FaceAlong) => {
                write!(f, "recovering: turning towards the lift")
            }
            Self::PathFollowing => write!(f, "docking"),
            Self::Docked => write!(f, "docked"),
            Self::Undocking => write!(f, "undocking"),
            Self::Undocked => write!(f, "undocked at the handoff site"),
            Self::BackingOff => write!(f, "backing off to try again"),
            Self::Aborted(reason) => write!(f, "{reason}"),
        }
    }
}

/// The supervisor's configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SupervisorConfig {
    pub follower: PathFollower,
    pub limits: ChairLimits,
    /// Handoff pose and tolerance box: outside it, recovery runs first.
    pub handoff_pose: Pose,
    pub handoff_tolerance: [f64; 3],
    /// Success at x = 0 (site.json `dock_tolerance`).
    pub dock_tolerance_y_m: f64,
    pub dock_tolerance_theta_rad: f64,
    /// World x where the wheels enter between the rails.
    pub platform_edge_x_m: f64,
    /// Lateral clearance between wheels and rails (the paper's 4 cm).
    pub rail_clearance_m: f64,
    /// Consecutive out-of-corridor estimates before aborting (one noisy fix is not enough).
    pub corridor_violations_to_abort: usize,
    /// Recovery also runs when the forward simulation predicts a miss (beyond the paper).
    pub predictive_recovery: bool,
    /// A predicted arrival error beyond this fraction of the dock tolerance is a predicted miss.
    pub predicted_miss_fraction: f64,
    /// Prediction is re-checked while path following until this world x (then it is too late
    /// to recover), metres.
    pub last_recovery_x_m: f64,
    /// Abort when x has advanced less than `min_progress_m` over `progress_window_s`.
    pub progress_window_s: f64,
    pub min_progress_m: f64,
    /// Abort a recovery that lasts longer than this, seconds.
    pub max_recovery_s: f64,
    /// The recovery's planner and tracking law.
    pub recovery: RecoveryConfig,
    /// Share of each vision estimate in the lateral position and heading the supervisor steers
    /// by, 0 to 1 (1: the estimate alone; [`Supervisor::fused_pose`]).
    pub estimate_gain: f64,
    /// Where a failed docking backs off to before it tries again: world x on the docking line,
    /// far enough out that the predictive recovery can still correct the approach, metres.
    pub staging_x_m: f64,
}

impl SupervisorConfig {
    pub fn for_site(site: &SiteCalib, follower: PathFollower) -> Self {
        let limits = ChairLimits::default();
        let platform_edge_x_m = -0.55;
        let [box_x_m, box_y_m, _] = site.handoff_tolerance;
        let recovery = RecoveryConfig {
            plan_curves: true,
            bounds: PlanBounds {
                join_before_x_m: platform_edge_x_m,
                room_behind_x_m: site.handoff_pose.x_m - box_x_m - ROOM_BEHIND_HANDOFF_M,
                max_lateral_m: site.handoff_pose.y_m.abs() + box_y_m + ROOM_BESIDE_HANDOFF_M,
                limits,
            },
            tracking: TrackingGains::critically_damped(CURVE_TRACKING_PER_M),
        };
        Self {
            follower,
            limits,
            handoff_pose: site.handoff_pose,
            handoff_tolerance: site.handoff_tolerance,
            dock_tolerance_y_m: site.dock_tolerance.y_m,
            dock_tolerance_theta_rad: site.dock_tolerance.theta_rad,
            platform_edge_x_m,
            rail_clearance_m: 0.04,
            corridor_violations_to_abort: 3,
            predictive_recovery: true,
            predicted_miss_fraction: 0.5,
            last_recovery_x_m: -1.0,
            progress_window_s: 10.0,
            min_progress_m: 0.05,
            max_recovery_s: 60.0,
            recovery,
            estimate_gain: ESTIMATE_GAIN,
            staging_x_m: -1.3,
        }
    }
}

/// The hybrid docking supervisor.
#[derive(Debug, Clone)]
pub struct Supervisor {
    config: SupervisorConfig,
    state: DockingState,
    recovery: Option<Recovery>,
    corridor_violations: usize,
    /// Elapsed time in the current state, seconds.
    state_time_s: f64,
    /// (time, x) at the start of the current progress window.
    progress_mark: (f64, f64),
    /// State time of the last prediction check.
    last_prediction_s: f64,
    /// The pose it steers by ([`super::fusion`]).
    fusion: PoseFusion,
    /// The dock's lock has reported engaged since the chair reached the dock.
    lock_reported: bool,
}

impl Supervisor {
    pub fn new(config: SupervisorConfig) -> Self {
        Self {
            config,
            state: DockingState::Idle,
            recovery: None,
            corridor_violations: 0,
            state_time_s: 0.0,
            progress_mark: (0.0, f64::NEG_INFINITY),
            last_prediction_s: 0.0,
            fusion: PoseFusion::new(config.estimate_gain),
            lock_reported: false,
        }
    }

    pub fn state(&self) -> DockingState {
        self.state
    }

    pub fn config(&self) -> &SupervisorConfig {
        &self.config
    }

    /// The recovery curve being driven, if any.
    pub fn recovery_plan(&self) -> Option<&Plan> {
        self.recovery.as_ref().and_then(Recovery::plan)
    }

    /// Begins a docking: the next estimate decides between recovery and path following.
    pub fn start_docking(&mut self) {
        self.fusion.reset();
        self.enter(DockingState::Localising);
    }

    /// Begins undocking from the dock: reverse along the axis to the handoff pose.
    pub fn start_undocking(&mut self) {
        self.fusion.reset();
        self.enter(DockingState::Undocking);
    }

    /// The dock's lock sensor confirms the arrival (the vision's x may read a hair short of 0):
    /// the chair is docked and held still.
    pub fn lock_confirmed(&mut self) {
        if self.state == DockingState::PathFollowing {
            self.enter(DockingState::Docked);
        }
        self.lock_reported = self.state == DockingState::Docked;
    }

    /// Backs off along the docking line to the staging pose; once there, docks again from
    /// [`DockingState::Localising`] (a failed arrival: lock not engaged, corridor, no progress).
    pub fn start_backing_off(&mut self) {
        self.enter(DockingState::BackingOff);
    }

    /// Resumes after the fiducials were lost for a while: a path follow that the pose now calls
    /// to correct (outside the handoff box, or a predicted miss) re-plans through recovery, while
    /// there is still room for it.
    pub fn resume(&mut self, pose: &Pose) {
        // Time spent lost, standing still, is not a lack of progress.
        self.progress_mark = (self.state_time_s, f64::NEG_INFINITY);
        if self.state == DockingState::PathFollowing
            && pose.x_m < self.config.last_recovery_x_m
            && self.needs_recovery(pose)
        {
            self.begin_recovery(pose);
        }
    }

    /// Stops whatever runs; the supervisor idles.
    pub fn stop(&mut self) {
        self.fusion.reset();
        self.enter(DockingState::Idle);
    }

    fn enter(&mut self, state: DockingState) {
        self.state = state;
        self.state_time_s = 0.0;
        self.progress_mark = (0.0, f64::NEG_INFINITY);
        self.corridor_violations = 0;
        self.last_prediction_s = 0.0;
        self.lock_reported = false;
        if !matches!(state, DockingState::Recovery(_)) {
            self.recovery = None;
        }
    }

    /// One control step from the current estimate (`None`: no fix this frame, which stops the
    /// chair for this step).
    pub fn step(&mut self, estimate: Option<Pose>, dt_s: f64) -> Command {
        self.state_time_s += dt_s;
        let Some(measured) = estimate else {
            self.fusion.reset();
            return Command::STOP;
        };
        let pose = self.fusion.fuse(&measured, dt_s);
        let command = match self.state {
            DockingState::Idle | DockingState::Undocked | DockingState::Aborted(_) => Command::STOP,
            DockingState::Docked if self.lock_reported => Command::STOP,
            DockingState::Docked => self.press_home(&pose),
            DockingState::Localising => self.choose_approach(&pose),
            DockingState::Recovery(_) => self.recover(&pose),
            DockingState::PathFollowing => self.follow(&pose),
            DockingState::Undocking => self.undock(&pose),
            DockingState::BackingOff => self.back_off(&pose),
        };
        let command = command.limited(&self.config.limits);
        self.fusion.sent(pose, command);
        command
    }

    /// The pose the supervisor last steered by ([`Self::step`]'s fused pose).
    pub fn fused_pose(&self) -> Option<Pose> {
        self.fusion.pose()
    }

    fn choose_approach(&mut self, pose: &Pose) -> Command {
        if self.needs_recovery(pose) {
            self.begin_recovery(pose);
            self.recover(pose)
        } else {
            self.enter(DockingState::PathFollowing);
            self.follow(pose)
        }
    }

    fn begin_recovery(&mut self, pose: &Pose) {
        let recovery = Recovery::start(pose, &self.config.recovery);
        self.enter(DockingState::Recovery(recovery.phase()));
        self.recovery = Some(recovery);
    }

    /// Outside the handoff box (the paper's trigger), or a predicted miss (beyond it).
    fn needs_recovery(&self, pose: &Pose) -> bool {
        let h = self.config.handoff_pose;
        let [tx, ty, tt] = self.config.handoff_tolerance;
        let outside = (pose.x_m - h.x_m).abs() > tx
            || (pose.y_m - h.y_m).abs() > ty
            || (pose.theta_rad - h.theta_rad).abs() > tt;
        outside || (self.config.predictive_recovery && self.predicts_miss(pose))
    }

    /// Forward-simulates the noise-free path follower from `pose` to x = 0, showing each pose to
    /// `visit`; the arrival, or `None` if it does not arrive within the horizon.
    fn forward_simulation(&self, pose: &Pose, mut visit: impl FnMut(&Pose)) -> Option<Pose> {
        let mut simulated = *pose;
        let mut elapsed_s = 0.0;
        while simulated.x_m < 0.0 {
            simulated = integrate_arc(
                simulated,
                self.config.follower.step(&simulated),
                PREDICTION_STEP_S,
            );
            visit(&simulated);
            elapsed_s += PREDICTION_STEP_S;
            if elapsed_s > PREDICTION_HORIZON_S {
                return None;
            }
        }
        Some(simulated)
    }

    /// The poses where the noise-free path follower from `pose` reaches the platform edge and
    /// x = 0 (`None` if it does not arrive).
    pub fn predicted_arrival(&self, pose: &Pose) -> Option<(Pose, Pose)> {
        let edge_x = self.config.platform_edge_x_m;
        let mut at_edge = (pose.x_m >= edge_x).then_some(*pose);
        let arrival = self.forward_simulation(pose, |p| {
            if at_edge.is_none() && p.x_m >= edge_x {
                at_edge = Some(*p);
            }
        })?;
        at_edge.map(|edge| (edge, arrival))
    }

    /// The path the follower would drive from `pose` to the dock, for display.
    pub fn predicted_path(&self, pose: &Pose) -> Vec<Pose> {
        let mut path = vec![*pose];
        let _ = self.forward_simulation(pose, |p| path.push(*p));
        path
    }

    /// A miss: predicted outside a fraction of the rail corridor at the platform edge, or of the
    /// dock tolerance at x = 0.
    fn predicts_miss(&self, pose: &Pose) -> bool {
        let fraction = self.config.predicted_miss_fraction;
        let outside = |p: &Pose, y_m: f64| {
            p.y_m.abs() > fraction * y_m
                || p.theta_rad.abs() > fraction * self.config.dock_tolerance_theta_rad
        };
        self.predicted_arrival(pose).is_none_or(|(edge, dock)| {
            outside(&edge, self.config.rail_clearance_m)
                || outside(&dock, self.config.dock_tolerance_y_m)
        })
    }

    fn recover(&mut self, pose: &Pose) -> Command {
        if self.state_time_s > self.config.max_recovery_s {
            self.enter(DockingState::Aborted(AbortReason::RecoveryTimeout));
            return Command::STOP;
        }
        if let Some(reason) = self.corridor_abort(pose) {
            self.enter(DockingState::Aborted(reason));
            return Command::STOP;
        }
        let Some(recovery) = self.recovery.as_mut() else {
            self.begin_recovery(pose);
            return Command::STOP;
        };
        match recovery.step(pose) {
            Some(command) => {
                self.state = DockingState::Recovery(recovery.phase());
                command
            }
            None => {
                self.enter(DockingState::PathFollowing);
                self.follow(pose)
            }
        }
    }

    /// At the dock, until its lock reports: drive straight on at the docking speed. The vision
    /// reads x >= 0 with the chair as much as its noise short of the end stop (a fraction of a
    /// millimetre); a chair stopped there never touches the stop, and the lock engages only on an
    /// arrival with momentum. The end stop holds a chair that is there; the engine stops the
    /// chair once the lock reports with the chair seen held at the dock, or backs off when it
    /// does not report.
    fn press_home(&self, pose: &Pose) -> Command {
        Command::new(self.config.follower.profile.speed_mps(pose), 0.0)
    }

    fn follow(&mut self, pose: &Pose) -> Command {
        if pose.x_m >= 0.0 {
            self.enter(DockingState::Docked);
            return self.press_home(pose);
        }
        if let Some(reason) = self.safety_abort(pose) {
            self.enter(DockingState::Aborted(reason));
            return Command::STOP;
        }
        let check_due = self.state_time_s - self.last_prediction_s >= PREDICTION_PERIOD_S;
        if self.config.predictive_recovery && check_due && pose.x_m < self.config.last_recovery_x_m
        {
            self.last_prediction_s = self.state_time_s;
            if self.predicts_miss(pose) {
                self.begin_recovery(pose);
                return self.recover(pose);
            }
        }
        self.config.follower.step(pose)
    }

    /// The corridor check at the platform edge: between the rails, whatever drives the chair.
    fn corridor_abort(&mut self, pose: &Pose) -> Option<AbortReason> {
        let in_corridor = pose.y_m.abs() <= self.config.rail_clearance_m
            && pose.theta_rad.abs() <= self.config.dock_tolerance_theta_rad;
        if pose.x_m >= self.config.platform_edge_x_m && !in_corridor {
            self.corridor_violations += 1;
            if self.corridor_violations >= self.config.corridor_violations_to_abort {
                return Some(AbortReason::LeftCorridor {
                    y_m: pose.y_m,
                    theta_rad: pose.theta_rad,
                });
            }
        } else {
            self.corridor_violations = 0;
        }
        None
    }

    /// The corridor check and the progress check.
    fn safety_abort(&mut self, pose: &Pose) -> Option<AbortReason> {
        if let Some(reason) = self.corridor_abort(pose) {
            return Some(reason);
        }
        if pose.x_m > self.progress_mark.1 + self.config.min_progress_m {
            self.progress_mark = (self.state_time_s, pose.x_m);
        } else if self.state_time_s - self.progress_mark.0 > self.config.progress_window_s {
            return Some(AbortReason::NoProgress);
        }
        None
    }

    /// Reverses along the docking line (the undocking follower) to the staging pose, then docks
    /// again.
    fn back_off(&mut self, pose: &Pose) -> Command {
        if pose.x_m <= self.config.staging_x_m {
            self.enter(DockingState::Localising);
            return Command::STOP;
        }
        self.config.follower.reversing().step(pose)
    }

    fn undock(&mut self, pose: &Pose) -> Command {
        if pose.x_m <= self.config.handoff_pose.x_m {
            self.enter(DockingState::Undocked);
            return Command::STOP;
        }
        self.config.follower.reversing().step(pose)
    }
}

#[cfg(test)]
#[path = "supervisor_tests.rs"]
mod tests;
