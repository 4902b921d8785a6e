//! The driver's dashboard: the live view with overlays, big mode and lift buttons (disabled with
//! the interlock's reason), the joystick in manual mode, the simulation controls, and the status
//! line with STOP always visible at the bottom.

use super::joystick::joystick;
use super::theme::{self, BIG_BUTTON, STOP_BUTTON};
use super::view::ViewChoice;
use super::{DockApp, Screen};
use crate::control::{ChairLimits, Command};
use crate::engine::links::LiftCommand;
use crate::engine::{DriveMode, EngineCommand, Refusal, SimCommand, Telemetry};
use crate::sim::bump::CameraBump;
use egui::{Button, ProgressBar, RichText, Ui};
use words::{
    camera_settings_line, covered_lines, drift_text, lift_name, link_text, mode_name, pose_text,
};

mod words;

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
        for line in covered_lines(&t.detections) {
            ui.label(line);
        }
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

#[cfg(test)]
mod tests {
    use super::*;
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
