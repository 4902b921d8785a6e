//! One camera period of the [`Engine`]: the frame's checks (capture error, staleness), vision,
//! the watchdogs, the command of the mode (with the docking's retries), the step budget, and
//! the telemetry of the step. The budget covers the whole step, frame in to command out, as
//! the injected [`super::links::StepTimer`] measures it.

use super::core::{Engine, OverrunPolicy};
use super::frozen::FrameNews;
use super::interlocks::{Permissions, lift_sensor_fault};
use super::links::{Frame, LiftCommand, LiftPosition, LinkError};
use super::messages::{DriveMode, EngineEvent, StageTimings, Telemetry, Views};
use super::reasons::{Action, Refusal, RefusalReason, StopReason};
use super::retries::{Arrival, Sighting};
use super::status::status_line;
use crate::control::{Command, DockingState};
use crate::diagnose::DriftSay;
use crate::engine::DriftState;
use crate::geometry::Pose;
use crate::vision::FrameReport;
use crate::vision::search::WorldRect;
use image::GrayImage;
use std::sync::Arc;

/// Every this many predicted steps one point of the displayed path ahead.
const PATH_AHEAD_EVERY: usize = 5;
/// Spacing of the planned recovery curve's points on display, metres.
const PLAN_SHOWN_EVERY_M: f64 = 0.1;
const MS_PER_S: f64 = 1e3;
/// The lock's report confirms a docking only with the vision's chair this close to the dock,
/// metres, and at rest there (see [`seen_held_at_dock`]).
const LOCK_CONFIRMED_WITHIN_M: f64 = 0.01;
/// The chair is at rest when it moved less than this since the last frame, metres (a chair
/// driven at 0.3 m/s moves 20 mm a period; the vision's noise is about 2 mm).
const AT_REST_M: f64 = 0.005;

/// Whether the vision sees the chair held at the dock: within [`LOCK_CONFIRMED_WITHIN_M`] of it
/// and at rest since the last frame, though still driven forwards. A lock sensor that reads
/// engaged early, with the chair short of the end stop, must not end the docking unlocked: the
/// chair is then still moving, so it drives on to the end stop, where the true lock engages.
/// (A sensor that lies with the chair resting on the end stop is beyond the vision to tell:
/// the lift controller's own lock switch is the defence there.)
fn seen_held_at_dock(previous_x_m: Option<f64>, estimate: Option<Pose>) -> bool {
    match (previous_x_m, estimate) {
        (Some(previous_x_m), Some(pose)) => {
            pose.x_m >= -LOCK_CONFIRMED_WITHIN_M && (pose.x_m - previous_x_m).abs() < AT_REST_M
        }
        _ => false,
    }
}

/// What one step produced.
#[derive(Debug, Clone)]
pub struct StepOutput {
    pub telemetry: Telemetry,
    pub views: Option<Views>,
    /// The frame this step read (none when the capture failed): what a recording keeps.
    pub frame: Option<Frame>,
}

impl Engine {
    /// One camera period: waits for the frame source's next frame, then [`Self::step_with`].
    pub fn step(&mut self) -> StepOutput {
        let asked_s = self.outside.timer.now_s();
        let frame = self.outside.source.next_frame();
        let capture_ms = (self.outside.timer.now_s() - asked_s) * MS_PER_S;
        self.step_with(frame, capture_ms)
    }

    /// One camera period on a frame that has arrived (or the capture's error).
    pub fn step_with(&mut self, frame: Result<Frame, LinkError>, capture_ms: f64) -> StepOutput {
        self.poll_lift();
        self.cause = None;
        let frame = match frame {
            Ok(frame) => frame,
            Err(error) => {
                self.stop_now(Some(StopReason::CameraFailed(error)));
                let timings = StageTimings {
                    capture_ms,
                    ..Default::default()
                };
                return self.output(None, None, timings, Command::STOP);
            }
        };
        let started_s = self.outside.timer.now_s();
        let age_s = self.outside.clock.now_s() - frame.timestamp_s;
        if age_s > self.config.stale_frame_periods * self.config.period_s {
            let why = StopReason::StaleFrame {
                late_ms: age_s * MS_PER_S,
            };
            return self.stopped_output(&frame, capture_ms, why);
        }
        let autonomous = matches!(self.mode, DriveMode::Dock | DriveMode::Undock);
        match self.frozen.news(&frame.image, frame.timestamp_s) {
            FrameNews::SamePicture if autonomous => {
                return self.stopped_output(&frame, capture_ms, StopReason::FrozenFrame);
            }
            FrameNews::SameFrame if autonomous => return self.held_output(&frame, capture_ms),
            _ => {}
        }
        self.check_drift(&frame.image);
        let measured = crate::diagnose::windows_to_measure(&self.tracker);
        self.tracker
            .note_commanded_turn(std::mem::take(&mut self.turn_since_frame_rad));
        let report = match self.tracker.step(&frame.image) {
            Ok(report) => report,
            Err(error) => {
                let why = StopReason::ImageUnusable {
                    detail: error.to_string(),
                };
                return self.stopped_output(&frame, capture_ms, why);
            }
        };
        self.cause = report
            .outcome
            .is_err()
            .then(|| self.cause_of(&frame.image, &measured, &report.outcome));
        self.frame_settings = self.camera_settings;
        self.camera_settings = self.steer_exposure(&frame.image, &measured);
        if !self.config.make_views {
            let windows = self.tracker.next_search_windows();
            self.outside
                .source
                .regions_of_interest(windows.as_ref().map(|w| &w[..]));
        }
        let vision_done_s = self.outside.timer.now_s();
        let estimate = report.confirmed_localisation().map(|found| found.pose);
        let mut command = self.control(estimate);
        let done_s = self.outside.timer.now_s();
        if self.over_budget(done_s - started_s) {
            command = Command::STOP;
        }
        self.send(command);
        let _ = self.outside.chair.receive();
        let timings = StageTimings {
            capture_ms,
            vision_ms: (vision_done_s - started_s) * MS_PER_S,
            control_ms: (done_s - vision_done_s) * MS_PER_S,
            step_ms: (done_s - started_s) * MS_PER_S,
        };
        self.output(Some(&frame), Some(report), timings, command)
    }

    /// Runs the drift check when it is due; a moved camera ends a docking that has just begun.
    fn check_drift(&mut self, image: &GrayImage) {
        let idle =
            self.config.make_views && matches!(self.mode, DriveMode::Stopped | DriveMode::Manual);
        let now_s = self.outside.clock.now_s();
        let Some(drift_px) = self.drift.on_frame(image, now_s, idle) else {
            return;
        };
        if self.mode == DriveMode::Dock {
            self.stop_now(None);
            self.refuse(Refusal::new(
                Action::Mode(DriveMode::Dock),
                RefusalReason::CalibrationDrift { drift_px },
            ));
        }
    }

    /// Takes in the lift controller's answers: a refused or unanswered command is a refusal.
    fn poll_lift(&mut self) {
        for answer in self.outside.lift.poll() {
            let command = match &answer {
                LinkError::LiftNoAnswer { command, .. }
                | LinkError::LiftRefused { command, .. } => *command,
                _ => LiftCommand::Stop,
            };
            self.refuse(Refusal::new(
                Action::Lift(command),
                RefusalReason::Link(answer),
            ));
        }
    }

    /// Counts a step over budget; true when the policy stops the chair for it.
    fn over_budget(&mut self, step_s: f64) -> bool {
        let step_ms = step_s * MS_PER_S;
        self.overruns.worst_step_ms = self.overruns.worst_step_ms.max(step_ms);
        if step_s <= self.config.max_step_s {
            return false;
        }
        self.overruns.count += 1;
        match self.config.overrun {
            OverrunPolicy::Count => false,
            OverrunPolicy::StopChair => {
                self.stop_now(Some(StopReason::Overrun { step_ms }));
                true
            }
        }
    }

    /// Stops the chair for `why` and reports the frame that caused it.
    fn stopped_output(&mut self, frame: &Frame, capture_ms: f64, why: StopReason) -> StepOutput {
        self.stop_now(Some(why));
        let timings = StageTimings {
            capture_ms,
            ..Default::default()
        };
        self.output(Some(frame), None, timings, Command::STOP)
    }

    /// A period with no new frame (the last one delivered again): nothing new is known of the
    /// chair, so it is held still rather than steered by an old pose; the stale-frame watchdog
    /// ends the docking if no new frame comes in time.
    fn held_output(&mut self, frame: &Frame, capture_ms: f64) -> StepOutput {
        self.send(Command::STOP);
        let timings = StageTimings {
            capture_ms,
            ..Default::default()
        };
        self.output(Some(frame), None, timings, Command::STOP)
    }

    /// Why the chair must stop now whatever the mode, if it must.
    fn watchdog(&self, estimate: Option<Pose>) -> Option<StopReason> {
        if let Some(fault) = lift_sensor_fault(&self.outside.lift.status(), estimate) {
            return Some(StopReason::LiftSensors(fault));
        }
        if self.mode == DriveMode::Stopped {
            return None;
        }
        if self.outside.lift.status().position == LiftPosition::Unknown {
            return Some(StopReason::LiftNotReporting);
        }
        let silent_s = self.outside.chair.health().silent_s;
        (silent_s > self.config.link_silent_s).then_some(StopReason::ChairLinkSilent { silent_s })
    }

    /// The command of this period, with the watchdogs applied.
    fn control(&mut self, estimate: Option<Pose>) -> Command {
        if let Some(why) = self.watchdog(estimate) {
            if matches!(why, StopReason::LiftSensors(_)) {
                // Best effort: the lift must halt too; a failed send changes nothing here.
                let _ = self.outside.lift.send(LiftCommand::Stop);
            }
            self.stop_now(Some(why));
            return Command::STOP;
        }
        if let Some(found) = self.watch_motion(estimate) {
            self.stop_now(Some(StopReason::NoMotionSeen {
                commanded_m: found.commanded_m,
                seen_m: found.seen_m,
            }));
            return Command::STOP;
        }
        self.held_at_dock = seen_held_at_dock(self.previous_x_m, estimate);
        self.previous_x_m = estimate.map(|pose| pose.x_m);
        if self.mode == DriveMode::Dock
            && self.outside.lift.status().lock_engaged
            && self.held_at_dock
        {
            self.supervisor.lock_confirmed();
        }
        let command = match self.mode {
            DriveMode::Stopped => Command::STOP,
            DriveMode::Manual
                if self.outside.clock.now_s() - self.teleop_at_s > self.config.teleop_timeout_s =>
            {
                Command::STOP
            }
            DriveMode::Manual => self.teleop,
            DriveMode::Dock | DriveMode::Undock => self.autonomous(estimate),
        };
        let command = command.limited(&self.config.supervisor.limits);
        if self.drives_itself() {
            let expected = self.expected_after(command);
            self.motion.sent(self.outside.clock.now_s(), expected);
        }
        command
    }

    /// Whether the chair is meant to be moving by itself now: docking or undocking, in a state
    /// that drives it (not localising, which holds it, nor docked, which pushes it into the end
    /// stop until the lock reports).
    fn drives_itself(&self) -> bool {
        matches!(self.mode, DriveMode::Dock | DriveMode::Undock)
            && matches!(
                self.supervisor.state(),
                DockingState::PathFollowing
                    | DockingState::Recovery(_)
                    | DockingState::BackingOff
                    | DockingState::Undocking
            )
    }

    /// The motion-consistency watchdog's finding on this period's estimate, while the chair
    /// drives itself (`engine::motion_watch`).
    fn watch_motion(
        &mut self,
        estimate: Option<Pose>,
    ) -> Option<super::motion_watch::NoMotionSeen> {
        if !self.drives_itself() {
            self.motion.reset();
            return None;
        }
        self.motion.seen(self.outside.clock.now_s(), estimate)
    }

    /// Docking or undocking: the supervisor's command, with the retries around it.
    fn autonomous(&mut self, estimate: Option<Pose>) -> Command {
        let dt_s = self.config.period_s;
        let searching = matches!(
            self.supervisor.state(),
            DockingState::Localising
                | DockingState::Recovery(_)
                | DockingState::PathFollowing
                | DockingState::BackingOff
                | DockingState::Undocking
        );
        if searching {
            match self.retries.sighting(estimate.is_some(), dt_s) {
                Sighting::Carry => {}
                Sighting::Reacquired => {
                    if let Some(pose) = estimate {
                        self.supervisor.resume(&pose);
                    }
                }
                Sighting::Relocalising => self.announce_retry(),
                Sighting::HandOver(why) => {
                    self.stop_now(Some(why));
                    return Command::STOP;
                }
            }
        }
        let command = self.supervisor.step(estimate, dt_s);
        let state = self.supervisor.state();
        let lock_engaged = self.outside.lift.status().lock_engaged;
        let finished = match state {
            // The lock counts only with the chair seen held at the dock (see
            // [`seen_held_at_dock`]): the supervisor presses on until then.
            DockingState::Docked => lock_engaged && self.held_at_dock,
            DockingState::Undocked => true,
            _ => false,
        };
        if finished {
            self.mode = DriveMode::Stopped;
            return Command::STOP;
        }
        if self.mode != DriveMode::Dock {
            return command;
        }
        match self.retries.arrival(state, lock_engaged, dt_s) {
            Arrival::Carry => command,
            Arrival::BackOff => {
                self.supervisor.start_backing_off();
                self.announce_retry();
                Command::STOP
            }
            Arrival::HandOver(why) => {
                self.stop_now(Some(why));
                Command::STOP
            }
        }
    }

    fn announce_retry(&mut self) {
        self.events
            .push(EngineEvent::Retrying(self.retries.counts()));
    }

    /// The follower's predicted path while docking, or the recovery's planned curve, thinned for
    /// display.
    fn path_ahead(&self, estimate: Option<Pose>) -> Vec<[f64; 2]> {
        match (self.mode, self.supervisor.state(), estimate) {
            (DriveMode::Dock, DockingState::PathFollowing, Some(pose))
                if self.config.make_views =>
            {
                self.supervisor
                    .predicted_path(&pose)
                    .iter()
                    .step_by(PATH_AHEAD_EVERY)
                    .map(|p| [p.x_m, p.y_m])
                    .collect()
            }
            (DriveMode::Dock, DockingState::Recovery(_), Some(_)) if self.config.make_views => self
                .supervisor
                .recovery_plan()
                .map(|plan| plan.sampled(PLAN_SHOWN_EVERY_M))
                .unwrap_or_default()
                .iter()
                .map(|p| [p.x_m, p.y_m])
                .collect(),
            _ => Vec::new(),
        }
    }

    fn output(
        &mut self,
        frame: Option<&Frame>,
        report: Option<FrameReport>,
        timings: StageTimings,
        command: Command,
    ) -> StepOutput {
        let inputs = self.interlock_inputs();
        let found = report
            .as_ref()
            .and_then(|r| r.outcome.as_ref().ok().copied());
        // The pose the engine acts on: a confirmed one (the overlays show every detection).
        let estimate = report
            .as_ref()
            .and_then(FrameReport::confirmed_localisation)
            .map(|f| f.pose);
        let telemetry = Telemetry {
            calibration_id: self.calibration_id,
            drift: self.drift.state().clone(),
            template_id: self.tracker.vision().views().template_id,
            time_s: self.outside.clock.now_s(),
            mode: self.mode,
            docking: self.supervisor.state(),
            estimate,
            found_pose: found.map(|f| f.pose),
            true_pose: self.outside.site.as_ref().and_then(|s| s.true_pose()),
            vision_mode: report.as_ref().map(|r| r.mode),
            detections: found.map(|f| f.fiducials.to_vec()).unwrap_or_default(),
            not_found: report
                .as_ref()
                .and_then(|r| r.outcome.as_ref().err().cloned()),
            predicted_xy_m: report.as_ref().and_then(|r| r.predicted_xy_m),
            search_windows: self
                .tracker
                .next_search_windows()
                .map(|w| w.to_vec())
                .unwrap_or_default(),
            path_ahead: self.path_ahead(estimate),
            command,
            link: self.outside.chair.health(),
            lift: inputs.lift,
            refusal: self.refusal.clone(),
            safe_stop: self.safe_stop.clone(),
            retries: self.retries.counts(),
            timings,
            overruns: self.overruns,
            status: status_line(
                self.mode,
                self.supervisor.state(),
                estimate,
                self.safe_stop.as_ref(),
                &inputs.lift,
                self.cause.as_ref(),
            ),
            cause: self.cause.clone(),
            lux_klux: self.outside.site.as_ref().map(|s| s.lux_klux()),
            camera_settings: self.frame_settings,
            camera_bump: self.outside.site.as_ref().map(|s| s.camera_bump()),
            permissions: Permissions::evaluate(&inputs),
        };
        StepOutput {
            telemetry,
            views: self.views_of(frame.map(|f| &f.image)),
            frame: frame.cloned(),
        }
    }

    /// Why `outcome` found no chair, measured in the windows searched (`diagnose`), with the
    /// last drift check's say.
    fn cause_of(
        &mut self,
        image: &GrayImage,
        windows: &[WorldRect],
        outcome: &crate::vision::Outcome,
    ) -> crate::diagnose::FrameCause {
        let drift = match self.drift.state() {
            DriftState::Checked { report, .. } => DriftSay::of(report),
            _ => DriftSay::CannotTell,
        };
        let seen = crate::diagnose::Seen {
            camera: &self.tracker.vision().views().camera,
            plane_z_m: self.tracker.vision().site().fiducial_height_m,
            frame: image,
            windows,
        };
        let diagnosis =
            crate::diagnose::diagnose_frame(&seen, outcome, drift, &mut self.diagnosis_scratch);
        crate::diagnose::FrameCause {
            cause: diagnosis.cause,
            hint: diagnosis.hint,
        }
    }

    fn views_of(&mut self, image: Option<&Arc<GrayImage>>) -> Option<Views> {
        let (overview, raw) = (self.overview.as_ref()?, image?);
        self.views_sequence += 1;
        Some(Views {
            raw: raw.clone(),
            overview: Arc::new(overview.warp_to_image(raw)),
            overview_grid: *overview.grid(),
            sequence: self.views_sequence,
        })
    }
}
