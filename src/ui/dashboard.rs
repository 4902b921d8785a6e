//! The driver's dashboard: the live view with overlays, big mode and lift buttons (disabled with
//! the interlock's reason), the joystick in manual mode, the simulation controls, and the status
//! line with STOP always visible at the bottom.

use super::joystick::joystick;
use super::theme::{self, BIG_BUTTON, STOP_BUTTON};
use super::view::ViewChoice;
use super::{DockApp, Screen};
use crate::control::{ChairLimits, Command};
use crate::drift::DriftVerdict;
use crate::engine::DriftState::{self, Checked};
use crate::engine::links::{LiftCommand, LiftPosition};
use crate::engine::{DriveMode, EngineCommand, Refusal, SimCommand, Telemetry};
use crate::sim::bump::CameraBump;
use egui::{Button, ProgressBar, RichText, Ui};

/// Step commands of the switch-access driving buttons: speed (m/s) and turn rate (rad/s).
const STEP_SPEED_MPS: f64 = 0.15;
const STEP_TURN_RADPS: f64 = 0.2;
/// Width of the docking progress bar, points.
const PROGRESS_WIDTH: f32 = 460.0;
/// Range of the simulated light slider, kilolux.
const LIGHT_RANGE_KLUX: std::ops::RangeInclusive<f64> = 0.5..=100.0;
/// Width kept for the calibration and template ids at the status bar's right end, points.
const STATUS_IDS_WIDTH: f32 = 270.0;
/// Range of the simulated camera bump slider, degrees of pitch.
const BUMP_RANGE_DEG: std::ops::RangeInclusive<f64> = 0.2..=3.0;

/// A big button: disabled (its reason, for screen readers, on the button too) when refused,
/// shown selected when it is the active one. Reasons are shown as text by [`refusal_lines`].
fn big_button(ui: &mut Ui, label: &str, refusal: Option<&Refusal>, active: bool) -> bool {
    let response = ui.add_enabled(
        refusal.is_none(),
        Button::new(RichText::new(label).strong())
            .selected(active)
            .min_size(BIG_BUTTON),
    );
    match refusal {
        Some(refusal) => {
            response.on_disabled_hover_text(refusal.to_string());
            false
        }
        None => response.clicked(),
    }
}

/// The refusals of a group of buttons as lines of text: one line for the group when every
/// button is refused for the same reason (touchscreens have no hover, so each reason is shown,
/// but once), otherwise one line a refused button.
pub(super) fn refusal_lines(group: &str, refusals: &[Option<&Refusal>]) -> Vec<String> {
    let first = refusals.first().copied().flatten();
    let shared = first.filter(|f| {
        refusals
            .iter()
            .all(|r| r.is_some_and(|r| r.reason == f.reason))
    });
    match shared {
        Some(refusal) if refusals.len() > 1 => vec![format!("{group}: {}", refusal.reason)],
        _ => refusals.iter().flatten().map(ToString::to_string).collect(),
    }
}

impl DockApp {
    /// The bottom bar: the plain-language status and STOP.
    pub(super) fn status_bar(&mut self, ui: &mut Ui) {
        ui.horizontal(|ui| {
            let stop = Button::new(
                RichText::new("STOP")
                    .size(40.0)
                    .strong()
                    .color(egui::Color32::WHITE),
            )
            .fill(theme::STOP_RED)
            .min_size(STOP_BUTTON);
            if ui.add(stop).clicked() {
                self.send(EngineCommand::Stop);
            }
            ui.vertical(|ui| {
                // Long status lines wrap before the ids' column instead of squeezing it.
                ui.set_max_width((ui.available_width() - STATUS_IDS_WIDTH).max(STATUS_IDS_WIDTH));
                let status = self
                    .telemetry
                    .as_ref()
                    .map_or("Starting the engine…", |t| t.status.as_str());
                ui.label(RichText::new(status).size(28.0).strong());
                if let Some(progress) = self.progress {
                    let verb = if progress.mode == DriveMode::Dock {
                        "docking"
                    } else {
                        "undocking"
                    };
                    let text = format!("{:.2} m to go, {verb}", progress.to_go_m);
                    ui.add(
                        ProgressBar::new(progress.done())
                            .text(text)
                            .desired_width(PROGRESS_WIDTH),
                    );
                }
                if let Some(refusal) = self.telemetry.as_ref().and_then(|t| t.refusal.as_ref()) {
                    ui.label(RichText::new(format!("Refused: {refusal}")).size(22.0));
                }
            });
            if let Some(t) = &self.telemetry {
                // The calibration in use, on every screen (the technician checks it after Save).
                ui.with_layout(egui::Layout::top_down(egui::Align::Max), |ui| {
                    ui.set_min_width(STATUS_IDS_WIDTH);
                    ui.label(format!("Calibration {:08x}", t.calibration_id));
                    ui.label(match t.template_id {
                        Some(id) => format!("Template {id:08x} (composite)"),
                        None => "Template: the printed design".to_owned(),
                    });
                });
            }
        });
    }

    /// The top bar: navigation, mode, link and lift health in words.
    pub(super) fn top_bar(&mut self, ui: &mut Ui) {
        // Wrapped, so that nothing is cut at the right edge on a narrow screen.
        ui.horizontal_wrapped(|ui| {
            ui.heading("ATRS Dock");
            for (screen, label) in [
                (Screen::Dashboard, "Dashboard"),
                (Screen::Calibration, "Calibration"),
                (Screen::Diagnosis, "Diagnosis"),
            ] {
                let tab = egui::Button::selectable(self.screen == screen, label)
                    .min_size(egui::Vec2::new(0.0, theme::TOUCH_TARGET_PX));
                if ui.add(tab).clicked() {
                    self.screen = screen;
                }
            }
            ui.separator();
            let Some(t) = &self.telemetry else { return };
            ui.label(format!("Mode: {}", mode_name(t.mode)));
            ui.separator();
            ui.label(link_text(t));
            ui.separator();
            ui.label(format!(
                "Lift: {}, lock {}",
                lift_name(t.lift.position),
                if t.lift.lock_engaged {
                    "engaged"
                } else {
                    "open"
                }
            ));
        });
    }

    /// The right-hand controls.
    pub(super) fn controls(&mut self, ui: &mut Ui) {
        let Some(t) = self.telemetry.clone() else {
            ui.label("Waiting for the engine…");
            return;
        };
        ui.heading("Drive");
        let drive = [
            ("Manual", DriveMode::Manual, t.permissions.manual.as_ref()),
            ("Dock", DriveMode::Dock, t.permissions.dock.as_ref()),
            ("Undock", DriveMode::Undock, t.permissions.undock.as_ref()),
        ];
        ui.horizontal(|ui| {
            for (label, mode, refusal) in drive {
                if big_button(ui, label, refusal, t.mode == mode) {
                    self.send(EngineCommand::SetMode(mode));
                }
            }
        });
        if let Some((label, _, _)) = drive.iter().find(|(_, mode, _)| *mode == t.mode) {
            ui.label(RichText::new(format!("On now: {label}")).strong());
        }
        let refusals: Vec<Option<&Refusal>> = drive.iter().map(|(_, _, r)| *r).collect();
        for line in refusal_lines("Drive", &refusals) {
            ui.label(RichText::new(line).small());
        }
        ui.label(drift_text(&t.drift, t.time_s));
        if t.mode == DriveMode::Manual {
            self.manual_controls(ui);
        }
        ui.separator();
        ui.heading("Lift");
        let lift = &t.permissions;
        let buttons = [
            ("Deploy lift", LiftCommand::Deploy, lift.deploy.as_ref()),
            ("Raise lift", LiftCommand::Raise, lift.raise.as_ref()),
            ("Lower lift", LiftCommand::Lower, lift.lower.as_ref()),
            ("Stow lift", LiftCommand::Stow, lift.stow.as_ref()),
        ];
        for row in buttons.chunks(2) {
            ui.horizontal(|ui| {
                for (label, command, refusal) in row {
                    if big_button(ui, label, *refusal, false) {
                        self.send(EngineCommand::Lift(*command));
                    }
                }
            });
        }
        let refusals: Vec<Option<&Refusal>> = buttons.iter().map(|(_, _, r)| *r).collect();
        for line in refusal_lines("Lift", &refusals) {
            ui.label(RichText::new(line).small());
        }
        ui.separator();
        ui.heading("Chair");
        ui.label(pose_text("Seen", t.estimate.as_ref()));
        if let Some(cause) = &t.cause {
            ui.label(cause.sentence());
        }
        if let Some(reason) = &t.not_found {
            ui.label(RichText::new(format!("Vision: {reason}")).small());
        }
        ui.label(format!(
            "Command: {:.2} m/s, {:.2} rad/s",
            t.command.speed_mps, t.command.turn_rate_radps
        ));
        ui.label(
            RichText::new(format!(
                "Vision {:.2} ms, control {:.3} ms",
                t.timings.vision_ms, t.timings.control_ms
            ))
            .small(),
        );
        let recording = self
            .recording
            .as_ref()
            .map_or_else(|| "Not recording".to_owned(), |status| status.line());
        ui.label(RichText::new(recording).small());
        ui.label(RichText::new(camera_settings_line(t.camera_settings)).small());
        if t.retries.relocalisations + t.retries.back_offs > 0 {
            ui.label(format!(
                "Retries: {} re-localisations, {} back-offs",
                t.retries.relocalisations, t.retries.back_offs
            ));
        }
        for event in self.recent_events.iter().rev() {
            ui.label(RichText::new(event).small());
        }
        if t.lux_klux.is_some() {
            ui.separator();
            self.simulation_controls(ui, &t);
        }
    }

    fn manual_controls(&mut self, ui: &mut Ui) {
        let limits = ChairLimits::default();
        if let Some(command) = joystick(ui, &limits) {
            self.send(EngineCommand::Teleop(command));
        }
        if ui.ctx().egui_is_using_pointer() {
            ui.ctx().request_repaint();
        }
        ui.horizontal_wrapped(|ui| {
            for (label, command) in [
                ("Forward", Command::new(STEP_SPEED_MPS, 0.0)),
                ("Back", Command::new(-STEP_SPEED_MPS, 0.0)),
                ("Turn left", Command::new(0.0, STEP_TURN_RADPS)),
                ("Turn right", Command::new(0.0, -STEP_TURN_RADPS)),
            ] {
                if ui
                    .add(Button::new(label).min_size(egui::Vec2::splat(theme::TOUCH_TARGET_PX)))
                    .clicked()
                {
                    // One press drives for the dead-man time (0.5 s), then the chair stops.
                    self.send(EngineCommand::Teleop(command));
                }
            }
        });
    }

    fn simulation_controls(&mut self, ui: &mut Ui, t: &Telemetry) {
        ui.heading("Simulation");
        ui.label(pose_text("True", t.true_pose.as_ref()));
        let slider = egui::Slider::new(&mut self.light_klux, LIGHT_RANGE_KLUX)
            .logarithmic(true)
            .text("Light, kLux");
        if ui.add(slider).changed() {
            self.send(EngineCommand::Sim(SimCommand::SetLight {
                lux_klux: self.light_klux,
            }));
        }
        ui.horizontal_wrapped(|ui| {
            if ui
                .add(Button::new("Place chair at random").min_size(BIG_BUTTON))
                .clicked()
            {
                self.travelled.clear();
                self.send(EngineCommand::Sim(SimCommand::PlaceChairAtRandom));
            }
            if ui
                .add(Button::new("Inject pose error").min_size(BIG_BUTTON))
                .clicked()
            {
                self.send(EngineCommand::Sim(SimCommand::InjectPoseError));
            }
            if ui
                .toggle_value(&mut self.link_dropped, "Drop link")
                .changed()
            {
                self.send(EngineCommand::Sim(SimCommand::DropLink(self.link_dropped)));
            }
        });
        ui.label(match t.camera_bump {
            Some(bump) if !bump.is_none() => format!(
                "Camera knocked {:.1}° (pitch), {:.1}° (yaw) since calibrated",
                bump.pitch_rad.to_degrees(),
                bump.yaw_rad.to_degrees()
            ),
            _ => "Camera where it was calibrated".to_owned(),
        });
        // A short label: one wide row would widen the whole panel over the view.
        ui.add(egui::Slider::new(&mut self.bump_deg, BUMP_RANGE_DEG).text("Bump, deg"));
        ui.horizontal_wrapped(|ui| {
            if ui
                .add(Button::new("Bump camera").min_size(BIG_BUTTON))
                .clicked()
            {
                let bump = CameraBump::degrees(self.bump_deg, 0.0);
                self.send(EngineCommand::Sim(SimCommand::BumpCamera(bump)));
            }
            if ui
                .add(Button::new("Put camera back").min_size(BIG_BUTTON))
                .clicked()
            {
                self.send(EngineCommand::Sim(SimCommand::BumpCamera(
                    CameraBump::default(),
                )));
            }
        });
    }

    /// The view choice and the live view.
    pub(super) fn live_view(&mut self, ui: &mut Ui) {
        ui.horizontal(|ui| {
            ui.selectable_value(&mut self.view_choice, ViewChoice::Overhead, "Overhead view");
            ui.selectable_value(&mut self.view_choice, ViewChoice::Camera, "Camera view");
        });
        let views = self.engine.views();
        self.view.show(
            ui,
            views.as_deref(),
            self.telemetry.as_ref(),
            &self.travelled,
            self.view_choice,
        );
    }
}

/// The drift check's state in words (the dashboard's "Camera check" line).
fn drift_text(state: &DriftState, now_s: f64) -> String {
    let Checked { time_s, report } = state else {
        return match state {
            DriftState::NoReference => {
                "Camera check: no reference view (take one on the Calibration screen)".into()
            }
            _ => "Camera check: not yet (it runs when Dock is pressed)".into(),
        };
    };
    let ago = format!("{:.0} s ago", (now_s - time_s).max(0.0));
    let drift_px = report.drift_px.unwrap_or(0.0);
    match report.verdict {
        DriftVerdict::Steady => format!("Camera check: in place ({drift_px:.1} px, {ago})"),
        DriftVerdict::Drifted => format!(
            "Camera check: MOVED about {drift_px:.0} px ({ago}): recalibrate on the Calibration \
             screen"
        ),
        DriftVerdict::Unchecked => {
            format!("Camera check: could not tell ({ago}): lift platform hidden or too dark")
        }
        DriftVerdict::StaleReference => "Camera check: the reference view is of an older \
            calibration: take a new one on the Calibration screen"
            .into(),
    }
}

fn mode_name(mode: DriveMode) -> &'static str {
    match mode {
        DriveMode::Stopped => "stopped",
        DriveMode::Manual => "manual",
        DriveMode::Dock => "docking",
        DriveMode::Undock => "undocking",
    }
}

fn lift_name(position: LiftPosition) -> &'static str {
    match position {
        LiftPosition::Stowed => "stowed",
        LiftPosition::Deploying => "deploying",
        LiftPosition::AtGround => "at the ground",
        LiftPosition::Raising => "raising",
        LiftPosition::AtFloor => "at the vehicle floor",
        LiftPosition::Lowering => "lowering",
        LiftPosition::Stowing => "stowing",
        LiftPosition::Halted => "halted",
        LiftPosition::Unknown => "not reporting",
    }
}

fn link_text(t: &Telemetry) -> String {
    match (t.link.connected, t.link.silent_s) {
        (false, _) => "Chair link: DOWN".into(),
        (true, silent) if silent > 0.3 => format!("Chair link: silent {silent:.1} s"),
        (true, _) => format!("Chair link: OK, {:.0} % lost", 100.0 * t.link.loss_fraction),
    }
}

fn pose_text(what: &str, pose: Option<&crate::geometry::Pose>) -> String {
    match pose {
        Some(p) => format!(
            "{what}: x {:+.3} m, y {:+.3} m, heading {:+.1}°",
            p.x_m,
            p.y_m,
            p.theta_rad.to_degrees()
        ),
        None => format!("{what}: not found"),
    }
}

/// "Camera: exposure 4.0 ms, gain 1.0x, set on the fiducials", or the camera's own.
pub(super) fn camera_settings_line(
    settings: Option<crate::camera::exposure::CameraSettings>,
) -> String {
    settings.map_or_else(
        || "Camera: its own exposure".to_owned(),
        |s| format!("Camera: {}, set on the fiducials", s.line()),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_camera_line_says_what_the_loop_set_or_that_the_camera_keeps_its_own() {
        let set = crate::camera::exposure::CameraSettings {
            exposure_s: 0.0025,
            gain: 2.0,
        };
        assert_eq!(
            camera_settings_line(Some(set)),
            "Camera: exposure 2.5 ms, gain 2.0x, set on the fiducials"
        );
        assert_eq!(camera_settings_line(None), "Camera: its own exposure");
    }
    use crate::engine::reasons::{Action, RefusalReason};

    #[test]
    fn a_reason_shared_by_the_whole_group_is_said_once() {
        let moving = |command| Refusal::new(Action::Lift(command), RefusalReason::ChairMoving);
        let all = [moving(LiftCommand::Deploy), moving(LiftCommand::Raise)];
        let lines = refusal_lines("Lift", &[Some(&all[0]), Some(&all[1])]);
        assert_eq!(
            lines,
            vec!["Lift: the chair is moving: stop it first".to_owned()]
        );
    }

    #[test]
    fn different_reasons_are_each_said_with_their_button() {
        let raise = Refusal::new(
            Action::Lift(LiftCommand::Raise),
            RefusalReason::NotDockedAndLocked,
        );
        let stow = Refusal::new(
            Action::Lift(LiftCommand::Stow),
            RefusalReason::LiftNotAtFloor,
        );
        let lines = refusal_lines("Lift", &[None, Some(&raise), Some(&stow)]);
        assert_eq!(lines.len(), 2);
        assert_eq!(
            lines[0],
            "Lift raise: the chair is not docked and locked on the lift"
        );
        assert_eq!(refusal_lines("Lift", &[None, None]), Vec::<String>::new());
    }
}
