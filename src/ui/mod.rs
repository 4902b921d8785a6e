//! The touchscreen app (eframe / egui) — the only module that knows egui exists. Screens are
//! modules: the driver's dashboard, the technician's calibration, the field engineer's
//! diagnosis; the engine runs on its own thread and is reached only through its handle.

mod calibration;
mod dashboard;
mod diagnosis;
mod joystick;
mod theme;
mod view;

use crate::calib::Calibration;
use crate::calibrate::{BoardCamera, CameraFrames, DEFAULT_BOARD};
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
/// The recordings folder the diagnosis screen lists, unless told (`atrs app --recordings`).
const DEFAULT_RECORDINGS_DIR: &str = "recordings";

/// How far a docking or undocking has to go.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Progress {
    mode: DriveMode,
    /// Distance to go when the chair was first seen in this mode, metres.
    start_m: f64,
    to_go_m: f64,
}

impl Progress {
    /// The share done, 0 to 1.
    fn done(&self) -> f32 {
        (1.0 - self.to_go_m / self.start_m.max(f64::EPSILON)).clamp(0.0, 1.0) as f32
    }
}

/// The screens of the navigation bar.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Screen {
    /// The driver's.
    Dashboard,
    /// The technician's.
    Calibration,
    /// The field engineer's.
    Diagnosis,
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
    /// What the calibration screen photographs, until it is made.
    board_camera: Option<Box<dyn BoardCamera>>,
    engine: EngineHandle,
    telemetry: Option<Telemetry>,
    travelled: Vec<[f64; 2]>,
    progress: Option<Progress>,
    /// The newest engine events, in words, oldest first.
    recent_events: VecDeque<String>,
    view: LiveView,
    view_choice: ViewChoice,
    light_klux: f64,
    link_dropped: bool,
    /// The simulated camera bump the slider sets, degrees of pitch.
    bump_deg: f64,
    themed: bool,
    /// The recorder's status line (none: not recording).
    recording: Option<crate::record::thread::RecorderStatus>,
    diagnosis: diagnosis::DiagnosisScreen,
}

impl DockApp {
    pub fn new(engine: EngineHandle, calib: &Calibration) -> Self {
        Self {
            screen: Screen::Dashboard,
            calib: calib.clone(),
            calib_dir: None,
            calibration: None,
            board_camera: None,
            engine,
            telemetry: None,
            travelled: Vec::new(),
            progress: None,
            recent_events: VecDeque::new(),
            view: LiveView::default(),
            view_choice: ViewChoice::Overhead,
            light_klux: 30.0,
            link_dropped: false,
            bump_deg: 1.0,
            themed: false,
            recording: None,
            diagnosis: diagnosis::DiagnosisScreen::new(DEFAULT_RECORDINGS_DIR.into()),
        }
    }

    /// Lists the recordings of `dir` on the diagnosis screen.
    pub fn with_recordings_dir(mut self, dir: std::path::PathBuf) -> Self {
        self.diagnosis = diagnosis::DiagnosisScreen::new(dir);
        self
    }

    /// Opens `recording` on the diagnosis screen at once.
    pub fn with_recording_opened(mut self, recording: std::path::PathBuf) -> Self {
        self.diagnosis.open_at_start(recording);
        self
    }

    /// Lets the calibration screen save into `dir` (the `--calib` folder the app started from).
    pub fn with_calibration_dir(mut self, dir: std::path::PathBuf) -> Self {
        self.calib_dir = Some(dir);
        self
    }

    /// Shows the recorder's status on the dashboard.
    pub fn with_recording(mut self, status: Option<crate::record::thread::RecorderStatus>) -> Self {
        self.recording = status;
        self
    }

    /// Gives the calibration screen its photos of the board.
    pub fn with_board_camera(mut self, camera: Box<dyn BoardCamera>) -> Self {
        self.board_camera = Some(camera);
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

    /// Sends the engine a command as a button would (hosts of the app: tests, demo scripts).
    pub fn send_command(&mut self, command: EngineCommand) {
        self.send(command);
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
            self.update_progress(&telemetry);
            self.telemetry = Some(telemetry);
        }
    }

    /// Along x to the dock (Dock) or back to the handoff pose (Undock), from where the chair was
    /// first seen in that mode.
    fn update_progress(&mut self, telemetry: &Telemetry) {
        let target_x_m = match telemetry.mode {
            DriveMode::Dock => 0.0,
            DriveMode::Undock => self.calib.site.handoff_pose.x_m,
            DriveMode::Manual | DriveMode::Stopped => {
                self.progress = None;
                return;
            }
        };
        let Some(pose) = telemetry.estimate else {
            return;
        };
        let to_go_m = (target_x_m - pose.x_m).abs();
        self.progress = match self.progress {
            Some(p) if p.mode == telemetry.mode => Some(Progress { to_go_m, ..p }),
            _ => Some(Progress {
                mode: telemetry.mode,
                start_m: to_go_m,
                to_go_m,
            }),
        };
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
            let (calib, dir, board_camera) = (&self.calib, &self.calib_dir, &mut self.board_camera);
            let screen = self.calibration.get_or_insert_with(|| {
                // Without the simulated board, the vehicle's own camera photographs the board.
                let camera = board_camera.take().unwrap_or_else(|| {
                    Box::new(CameraFrames::new(
                        DEFAULT_BOARD,
                        calib.camera.image_width,
                        calib.camera.image_height,
                    ))
                });
                CalibrationScreen::new(calib, dir.clone(), camera)
            });
            let views = self.engine.views();
            if let Some(new) = screen.show(ui, views.as_ref().map(|v| v.raw.as_ref()))
                && !self.engine.use_calibration(new)
            {
                log::warn!("the engine did not take the new calibration");
            }
            return;
        }
        if self.screen == Screen::Diagnosis {
            let views = self.engine.views();
            let camera = crate::camera::CameraModel::new(&self.calib.camera);
            let live = diagnosis::LiveFeed {
                views: views.as_deref(),
                telemetry: self.telemetry.as_ref(),
                camera: &camera,
                plane_z_m: self.calib.site.fiducial_height_m,
            };
            self.diagnosis.show(ui, &live);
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

/// How the app starts, besides its calibration and engine.
pub struct AppStart {
    /// The folder the calibration was read from (the calibration screen saves into it).
    pub calib_dir: std::path::PathBuf,
    /// Start docking at once.
    pub dock: bool,
    pub screen: Screen,
    /// What the calibration screen photographs (the simulated site's board), if anything.
    pub board_camera: Option<Box<dyn BoardCamera>>,
    /// The recorder's status, when recording.
    pub recording: Option<crate::record::thread::RecorderStatus>,
    /// The folder the diagnosis screen lists.
    pub recordings_dir: std::path::PathBuf,
    /// A recording the diagnosis screen opens at once (the one replayed).
    pub open_recording: Option<std::path::PathBuf>,
}

/// Runs the app until its window closes.
pub fn run(calib: &Calibration, setup: EngineSetup, start: AppStart) -> eframe::Result {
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
            let mut app = DockApp::new(handle, &calib)
                .with_calibration_dir(start.calib_dir)
                .with_recording(start.recording)
                .with_recordings_dir(start.recordings_dir);
            if let Some(recording) = start.open_recording {
                app = app.with_recording_opened(recording);
            }
            app.screen = start.screen;
            app.board_camera = start.board_camera;
            if start.dock {
                app.send(EngineCommand::SetMode(DriveMode::Dock));
            }
            Ok(Box::new(app))
        }),
    )
}
