//! The touchscreen app (eframe / egui) — the only module that knows egui exists. Screens are
//! modules (the dashboard today; the technician's calibration and the field diagnosis screens
//! slot in beside it); the engine runs on its own thread and is reached only through its handle.

mod calibration;
mod dashboard;
mod joystick;
mod theme;
mod view;

use crate::calib::Calibration;
use crate::calibrate::Intrinsics;
use crate::engine::{DriveMode, EngineCommand, EngineEvent, EngineHandle, EngineSetup, Telemetry};
use calibration::CalibrationScreen;
use std::collections::VecDeque;
use std::sync::Arc;
use view::{LiveView, ViewChoice};

/// Points of the travelled path kept for the overlay.
const TRAVELLED_POINTS: usize = 3000;
/// A new travelled point is kept once the chair has moved this far, metres.
const TRAVELLED_STEP_M: f64 = 0.01;
/// Engine events (refusals, stops, retries) listed on the dashboard.
const RECENT_EVENTS: usize = 3;

/// The screens of the navigation bar.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Screen {
    /// The driver's.
    Dashboard,
    /// The technician's.
    Calibration,
}

/// The app: the engine's handle and what the screens show.
pub struct DockApp {
    screen: Screen,
    /// The calibration the app started with: on the simulated site, the site's truth.
    calib: Calibration,
    /// The folder whose camera.json the calibration screen saves (none: it cannot save).
    calib_dir: Option<std::path::PathBuf>,
    /// Made when the technician first opens it (it photographs the board).
    calibration: Option<CalibrationScreen>,
    engine: EngineHandle,
    telemetry: Option<Telemetry>,
    travelled: Vec<[f64; 2]>,
    /// The newest engine events, in words, oldest first.
    recent_events: VecDeque<String>,
    view: LiveView,
    view_choice: ViewChoice,
    light_klux: f64,
    link_dropped: bool,
    themed: bool,
}

impl DockApp {
    pub fn new(engine: EngineHandle, calib: &Calibration) -> Self {
        Self {
            screen: Screen::Dashboard,
            calib: calib.clone(),
            calib_dir: None,
            calibration: None,
            engine,
            telemetry: None,
            travelled: Vec::new(),
            recent_events: VecDeque::new(),
            view: LiveView::default(),
            view_choice: ViewChoice::Overhead,
            light_klux: 30.0,
            link_dropped: false,
            themed: false,
        }
    }

    /// Lets the calibration screen save into `dir` (the `--calib` folder the app started from).
    pub fn with_calibration_dir(mut self, dir: std::path::PathBuf) -> Self {
        self.calib_dir = Some(dir);
        self
    }

    /// The screen shown.
    pub fn screen(&self) -> Screen {
        self.screen
    }

    /// The calibration screen's views captured so far (0 before it was opened).
    pub fn captured_views(&self) -> usize {
        self.calibration
            .as_ref()
            .map_or(0, |c| c.session().views().len())
    }

    /// The newest telemetry shown.
    pub fn telemetry(&self) -> Option<&Telemetry> {
        self.telemetry.as_ref()
    }

    fn send(&mut self, command: EngineCommand) {
        if let EngineCommand::SetMode(DriveMode::Dock | DriveMode::Undock) = command {
            self.travelled.clear();
        }
        if !self.engine.send(command) {
            log_dropped(command);
        }
    }

    /// Takes in the newest telemetry and the events since the last frame (the engine never
    /// waits for the UI).
    fn receive(&mut self) {
        for event in self.engine.drain_events() {
            if self.recent_events.len() == RECENT_EVENTS {
                self.recent_events.pop_front();
            }
            self.recent_events.push_back(event_text(&event));
        }
        if let Some(telemetry) = self.engine.latest_telemetry() {
            if let Some(pose) = telemetry.estimate {
                let far = self.travelled.last().is_none_or(|last| {
                    (last[0] - pose.x_m).hypot(last[1] - pose.y_m) > TRAVELLED_STEP_M
                });
                if far {
                    if self.travelled.len() == TRAVELLED_POINTS {
                        self.travelled.remove(0);
                    }
                    self.travelled.push([pose.x_m, pose.y_m]);
                }
            }
            self.telemetry = Some(telemetry);
        }
    }

    /// Draws the app into `ui` (eframe's `App::ui` and the UI tests both call this).
    pub fn show(&mut self, ui: &mut egui::Ui) {
        if !self.themed {
            theme::apply(ui.ctx());
            self.themed = true;
        }
        self.receive();
        egui::Panel::top("navigation").show(ui, |ui| self.top_bar(ui));
        egui::Panel::bottom("status").show(ui, |ui| self.status_bar(ui));
        if self.screen == Screen::Calibration {
            let (calib, dir) = (&self.calib, &self.calib_dir);
            let screen = self.calibration.get_or_insert_with(|| {
                CalibrationScreen::new(calib, dir.clone(), &Intrinsics::of_camera(&calib.camera))
            });
            if let Some(new) = screen.show(ui)
                && !self.engine.use_calibration(new)
            {
                log::warn!("the engine did not take the new calibration");
            }
            return;
        }
        egui::Panel::right("controls")
            .exact_size(theme::CONTROLS_WIDTH)
            .show(ui, |ui| {
                egui::ScrollArea::vertical().show(ui, |ui| self.controls(ui));
            });
        // What is left of `ui` after the panels is the view's area.
        let area = ui.available_rect_before_wrap();
        ui.painter().rect_filled(area, 0.0, ui.visuals().panel_fill);
        egui::Frame::new()
            .inner_margin(8.0)
            .show(ui, |ui| self.live_view(ui));
    }
}

fn log_dropped(command: EngineCommand) {
    log::warn!("the engine did not take {command:?} (queue full or engine stopped)");
}

fn event_text(event: &EngineEvent) -> String {
    match event {
        EngineEvent::Refused(refusal) => format!("Refused: {refusal}"),
        EngineEvent::Stopped(why) => format!("Stopped: {why}"),
        EngineEvent::Retrying(counts) => format!(
            "Trying again ({} re-localisations, {} back-offs so far)",
            counts.relocalisations, counts.back_offs
        ),
    }
}

impl eframe::App for DockApp {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        self.show(ui);
    }
}

/// Runs the app until its window closes, on `screen`; `dock` starts docking at once.
pub fn run(
    calib: &Calibration,
    calib_dir: std::path::PathBuf,
    setup: EngineSetup,
    dock: bool,
    screen: Screen,
) -> eframe::Result {
    let options = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_title("ATRS Dock")
            .with_inner_size([1280.0, 800.0])
            .with_min_inner_size([1024.0, 700.0]),
        renderer: eframe::Renderer::Glow,
        ..Default::default()
    };
    let calib = calib.clone();
    eframe::run_native(
        "ATRS Dock",
        options,
        Box::new(move |cc| {
            let ctx = cc.egui_ctx.clone();
            let handle = setup.start(&calib, Arc::new(move || ctx.request_repaint()))?;
            let mut app = DockApp::new(handle, &calib).with_calibration_dir(calib_dir);
            app.screen = screen;
            if dock {
                app.send(EngineCommand::SetMode(DriveMode::Dock));
            }
            Ok(Box::new(app))
        }),
    )
}
