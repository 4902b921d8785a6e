//! The field engineer's diagnosis screen: the recordings folder, newest first, each with how
//! its attempt ended; a recording diagnosed frame by frame on thread `atrs-diagnosis`
//! (`diagnose::review`), its timeline with a scrubber, the frame at the cursor with what the
//! vision searched and weighed, the cause and hint in words, the histogram; a report to
//! export for the ticket. Or the live camera, with the engine's own cause.

mod frame_view;
mod listing;
mod timeline;

use super::theme;
use crate::diagnose::report::{ReportFrame, write_report};
use crate::diagnose::review::{FramePreview, ReviewEvent, ReviewHandle, ReviewedFrame, spawn};
use crate::engine::{Telemetry, Views};
use egui::{Button, RichText, Ui, Vec2};
use frame_view::{FrameKey, FrameView, Overlays};
use listing::{Listed, ended_words, list_recordings};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Width of the recordings list, points.
const LIST_WIDTH: f32 = 300.0;
/// Height of each timeline plot, points.
const PLOT_HEIGHT: f32 = 85.0;
/// The histogram, points.
const HISTOGRAM_SIZE: Vec2 = Vec2::new(300.0, 90.0);
/// The frame slider's length, points (the row also holds four buttons).
const SLIDER_WIDTH: f32 = 120.0;
/// The reports' folder inside the recordings folder.
const REPORTS_DIR: &str = "reports";

/// A recording being (or done being) diagnosed.
struct Opened {
    path: PathBuf,
    /// Dropped when the diagnosis is done (the thread has ended).
    handle: Option<ReviewHandle>,
    /// Whether the thread has opened the recording.
    opened: bool,
    total: Option<usize>,
    ended: Option<String>,
    frames: Vec<ReviewedFrame>,
    /// What the screen shows of each frame, in step with `frames`.
    previews: Vec<Arc<FramePreview>>,
    failed: Option<String>,
    cursor: usize,
}

impl Opened {
    fn take_events(&mut self) {
        let Some(handle) = &self.handle else { return };
        for event in handle.drain() {
            match event {
                ReviewEvent::Opened {
                    frames,
                    outcome,
                    unfinished,
                } => {
                    self.total = frames;
                    self.opened = true;
                    self.ended = Some(ended_words(outcome.as_deref(), unfinished));
                }
                ReviewEvent::Frame(frame, preview) => {
                    self.frames.push(*frame);
                    self.previews.push(preview);
                }
                ReviewEvent::Failed(why) => {
                    self.failed = Some(why);
                    self.handle = None;
                    return;
                }
                ReviewEvent::Finished => {
                    self.handle = None;
                    return;
                }
            }
        }
    }

    fn finished(&self) -> bool {
        self.handle.is_none()
    }

    fn progress_line(&self) -> String {
        let done = self.frames.len();
        match (self.opened, self.total) {
            (false, _) if !self.finished() => "Reading the recording…".to_owned(),
            (_, Some(total)) => format!("Diagnosed {done} of {total} frames"),
            (true, None) => format!("Diagnosed {done} frames (no summary to count them by)"),
            (false, None) => "Nothing diagnosed".to_owned(),
        }
    }
}

/// What the screen shows besides the list.
enum Showing {
    Nothing,
    Live,
    Recording(Box<Opened>),
}

/// The live engine's newest frame and telemetry.
pub struct LiveFeed<'a> {
    pub views: Option<&'a Views>,
    pub telemetry: Option<&'a Telemetry>,
    pub camera: &'a crate::camera::CameraModel,
    pub plane_z_m: f64,
}

/// The diagnosis screen's state.
pub struct DiagnosisScreen {
    dir: PathBuf,
    listing: Option<Vec<Listed>>,
    showing: Showing,
    stretch: bool,
    view: FrameView,
    /// What the last export did, in words.
    exported: Option<String>,
    /// A recording to open when the screen is first drawn.
    pending: Option<PathBuf>,
    /// The live frame's preview, by the engine's view sequence.
    live_preview: Option<(u64, Arc<FramePreview>)>,
}

impl DiagnosisScreen {
    /// A screen over the recordings folder `dir`.
    pub fn new(dir: PathBuf) -> Self {
        Self {
            dir,
            listing: None,
            showing: Showing::Nothing,
            stretch: false,
            view: FrameView::default(),
            exported: None,
            pending: None,
            live_preview: None,
        }
    }

    /// Opens `path` when the screen is first drawn (it needs the UI's context for its waker).
    pub fn open_at_start(&mut self, path: PathBuf) {
        self.pending = Some(path);
    }

    pub fn show(&mut self, ui: &mut Ui, live: &LiveFeed) {
        if let Some(path) = self.pending.take() {
            self.open(ui.ctx(), path);
        }
        egui::Panel::left("diagnosis-recordings")
            .exact_size(LIST_WIDTH)
            .show(ui, |ui| self.list(ui));
        // What is left of `ui` after the list is the screen's area (as the dashboard's view).
        let area = ui.available_rect_before_wrap();
        ui.painter().rect_filled(area, 0.0, ui.visuals().panel_fill);
        egui::Frame::new().inner_margin(8.0).show(ui, |ui| {
            if matches!(self.showing, Showing::Live) {
                self.view_live(ui, live);
            } else if matches!(self.showing, Showing::Recording(_)) {
                self.view_recording(ui);
            } else {
                ui.heading("Field diagnosis");
                ui.label("Choose a recording on the left, or watch the camera live.");
            }
        });
    }

    /// The folder's recordings, newest first, and the live choice.
    fn list(&mut self, ui: &mut Ui) {
        ui.heading("Recordings");
        ui.label(RichText::new(format!("Folder: {}", self.dir.display())).small());
        ui.horizontal(|ui| {
            if ui.add(big_button("Refresh list")).clicked() {
                self.listing = None;
            }
            let live = matches!(self.showing, Showing::Live);
            let watch = big_button("Watch live").selected(live);
            if ui.add(watch).clicked() {
                self.showing = Showing::Live;
            }
        });
        let dir = self.dir.clone();
        let listing = self.listing.get_or_insert_with(|| list_recordings(&dir));
        if listing.is_empty() {
            ui.label("No recordings in this folder yet.");
        }
        let open_path = match &self.showing {
            Showing::Recording(opened) => Some(opened.path.clone()),
            _ => None,
        };
        let mut chosen = None;
        egui::ScrollArea::vertical().show(ui, |ui| {
            for listed in listing.iter() {
                let selected = open_path.as_deref() == Some(listed.path.as_path());
                let button = Button::new(listed.label())
                    .selected(selected)
                    .min_size(Vec2::new(LIST_WIDTH - 24.0, 2.0 * theme::TOUCH_TARGET_PX));
                if ui.add(button).clicked() {
                    chosen = Some(listed.path.clone());
                }
            }
        });
        if let Some(path) = chosen {
            self.open(ui.ctx(), path);
        }
    }

    /// Starts diagnosing `path` (the last recording's thread stops).
    fn open(&mut self, ctx: &egui::Context, path: PathBuf) {
        let ctx = ctx.clone();
        let waker: crate::engine::Waker = Arc::new(move || ctx.request_repaint());
        let (handle, failed) = match spawn(path.clone(), waker) {
            Ok(handle) => (Some(handle), None),
            Err(error) => (None, Some(format!("cannot start the diagnosis: {error}"))),
        };
        self.exported = None;
        self.showing = Showing::Recording(Box::new(Opened {
            path,
            handle,
            opened: false,
            total: None,
            ended: None,
            frames: Vec::new(),
            previews: Vec::new(),
            failed,
            cursor: 0,
        }));
    }

    fn view_recording(&mut self, ui: &mut Ui) {
        let Showing::Recording(opened) = &mut self.showing else {
            return;
        };
        opened.take_events();
        let (stretch, view, exported) = (&mut self.stretch, &mut self.view, &mut self.exported);
        ui.horizontal_wrapped(|ui| {
            ui.heading(file_stem(&opened.path));
            if let Some(ended) = &opened.ended {
                ui.label(format!("Ended: {ended}"));
            }
            ui.separator();
            ui.label(opened.progress_line());
            ui.separator();
            ui.checkbox(stretch, "Stretch contrast");
        });
        if let Some(line) = exported {
            ui.label(RichText::new(line.as_str()).small());
        }
        if let Some(why) = &opened.failed {
            ui.label(RichText::new(format!("Diagnosis stopped: {why}")).strong());
        }
        if let Some(total) = opened.total.filter(|_| !opened.finished()) {
            let done = opened.frames.len() as f32 / total.max(1) as f32;
            ui.add(egui::ProgressBar::new(done).desired_height(theme::TOUCH_TARGET_PX / 2.0));
        }
        if opened.frames.is_empty() {
            return;
        }
        opened.cursor = opened.cursor.min(opened.frames.len() - 1);
        if let Some(moved) = timeline::show(ui, &opened.frames, opened.cursor, PLOT_HEIGHT) {
            opened.cursor = moved;
        }
        ui.horizontal(|ui| {
            scrubber(ui, opened);
            export_button(ui, opened, exported);
        });
        let (frame, preview) = (
            &opened.frames[opened.cursor],
            &opened.previews[opened.cursor],
        );
        ui.horizontal_top(|ui| {
            let room = Vec2::new(
                (ui.available_width() - HISTOGRAM_SIZE.x - 24.0).max(200.0),
                ui.available_height().max(200.0),
            );
            let overlays = Overlays {
                windows_px: &frame.windows_px,
                marks: &frame.marks,
            };
            let key = FrameKey::Recorded(frame.index);
            view.show(ui, (key, preview), *stretch, &overlays, room);
            ui.vertical(|ui| {
                egui::ScrollArea::vertical().show(ui, |ui| {
                    frame_details(ui, frame, opened.frames.len());
                    frame_view::show_histogram(ui, preview, HISTOGRAM_SIZE);
                });
            });
        });
    }

    fn view_live(&mut self, ui: &mut Ui, live: &LiveFeed) {
        ui.heading("Live camera");
        let Some(views) = live.views else {
            ui.label("Waiting for the camera…");
            return;
        };
        let said = live.telemetry.map_or_else(
            || "Waiting for the engine…".to_owned(),
            |t| match (&t.cause, &t.not_found) {
                (Some(cause), _) => cause.sentence(),
                (None, Some(reason)) => format!("Not found: {reason}"),
                (None, None) => "Found: both fiducials".to_owned(),
            },
        );
        ui.label(RichText::new(said).strong());
        if let Some(reason) = live.telemetry.and_then(|t| t.not_found.as_ref()) {
            ui.label(RichText::new(format!("Vision: {reason}")).small());
        }
        let windows_px: Vec<Vec<[f64; 2]>> = live.telemetry.map_or_else(Vec::new, |t| {
            t.search_windows
                .iter()
                .map(|w| crate::diagnose::review::outline_px(live.camera, w, live.plane_z_m))
                .collect()
        });
        let marks = live.telemetry.map_or_else(Vec::new, |t| {
            t.detections
                .iter()
                .map(crate::diagnose::review::CandidateMark::found)
                .collect()
        });
        let overlays = Overlays {
            windows_px: &windows_px,
            marks: &marks,
        };
        ui.checkbox(&mut self.stretch, "Stretch contrast");
        ui.horizontal_top(|ui| {
            let room = Vec2::new(
                (ui.available_width() - HISTOGRAM_SIZE.x - 24.0).max(200.0),
                ui.available_height().max(200.0),
            );
            let preview = match &self.live_preview {
                Some((sequence, preview)) if *sequence == views.sequence => preview.clone(),
                _ => {
                    let preview = Arc::new(FramePreview::of(&views.raw));
                    self.live_preview = Some((views.sequence, preview.clone()));
                    preview
                }
            };
            let key = FrameKey::Live(views.sequence);
            self.view
                .show(ui, (key, &preview), self.stretch, &overlays, room);
            frame_view::show_histogram(ui, &preview, HISTOGRAM_SIZE);
        });
    }
}

/// Previous / next frame, the next failure, and the slider (in a horizontal row).
fn scrubber(ui: &mut Ui, opened: &mut Opened) {
    let last = opened.frames.len() - 1;
    if ui.add(big_button("Previous frame")).clicked() {
        opened.cursor = opened.cursor.saturating_sub(1);
    }
    if ui.add(big_button("Next frame")).clicked() {
        opened.cursor = (opened.cursor + 1).min(last);
    }
    if ui.add(big_button("Next failed frame")).clicked()
        && let Some(next) = opened.frames[opened.cursor + 1..]
            .iter()
            .position(|f| f.outcome.is_err())
    {
        opened.cursor += 1 + next;
    }
    // Numbered from 1, as the frame's line says.
    ui.spacing_mut().slider_width = SLIDER_WIDTH;
    let mut number = opened.cursor + 1;
    if ui
        .add(egui::Slider::new(&mut number, 1..=last + 1).text("Frame"))
        .changed()
    {
        opened.cursor = number - 1;
    }
}

/// The frame's cause and hint in words, and the numbers behind them.
fn frame_details(ui: &mut Ui, frame: &ReviewedFrame, frames: usize) {
    let diagnosis = &frame.diagnosis;
    ui.label(format!(
        "Frame {} of {frames}, at {:.2} s",
        frame.index + 1,
        frame.time_s
    ));
    let verdict = match &frame.outcome {
        Ok(_) => format!("Found ({})", diagnosis.cause.code().replace('_', " ")),
        Err(_) => format!("Not found ({})", diagnosis.cause.code().replace('_', " ")),
    };
    ui.label(RichText::new(verdict).heading());
    ui.label(&diagnosis.hint);
    if let Err(reason) = &frame.outcome {
        ui.label(RichText::new(format!("Vision: {reason}")).small());
    }
    let m = &diagnosis.metrics;
    let score = |v: Option<f64>| v.map_or_else(|| "not measured".to_owned(), |v| format!("{v:.2}"));
    for line in [
        match (m.exposure_s, m.gain) {
            (Some(exposure_s), Some(gain)) => {
                let settings = crate::camera::exposure::CameraSettings { exposure_s, gain };
                format!("Camera: {}", settings.line())
            }
            _ => "Exposure and gain not recorded".to_owned(),
        },
        format!(
            "Best ZNCC {}, second {}, margin {}",
            score(m.best_zncc),
            score(m.second_zncc),
            score(m.margin)
        ),
        format!(
            "Mean {:.0}, spread {:.0}, noise {:.1} gray levels; fiducial contrast {}",
            m.mean_dn,
            m.spread_dn,
            m.noise_dn,
            score(m.fiducial_contrast_dn)
        ),
        format!(
            "Clipped {:.1} %, sharpness {}",
            100.0 * m.saturated_fraction,
            score(m.sharpness)
        ),
    ] {
        ui.label(RichText::new(line).small());
    }
}

/// The export button (once every frame is diagnosed); `exported` says what it did.
fn export_button(ui: &mut Ui, opened: &Opened, exported: &mut Option<String>) {
    let ready = opened.finished() && !opened.frames.is_empty();
    let button = ui
        .add_enabled(ready, big_button("Export report"))
        .on_disabled_hover_text("Once every frame is diagnosed");
    if button.clicked() {
        let dir = report_dir(&opened.path);
        *exported = Some(match export(&dir, &opened.frames) {
            Ok(()) => format!(
                "Report written to {}: diagnosis.jsonl, timeline.png, causes.md",
                dir.display()
            ),
            Err(error) => format!("Report not written: {error}"),
        });
    }
}

fn export(
    dir: &Path,
    frames: &[ReviewedFrame],
) -> Result<(), crate::diagnose::report::ReportError> {
    let report: Vec<ReportFrame> = frames
        .iter()
        .map(|f| ReportFrame {
            name: &f.name,
            outcome: &f.outcome,
            mode: f.mode,
            diagnosis: &f.diagnosis,
            ms: f.ms,
        })
        .collect();
    write_report(dir, &report)
}

/// `DIR/reports/STEM/` for the recording `DIR/STEM.mcap`.
pub fn report_dir(recording: &Path) -> PathBuf {
    recording
        .parent()
        .unwrap_or(Path::new("."))
        .join(REPORTS_DIR)
        .join(file_stem(recording))
}

fn file_stem(path: &Path) -> String {
    path.file_stem().map_or_else(
        || path.display().to_string(),
        |s| s.to_string_lossy().into_owned(),
    )
}

fn big_button(label: &str) -> Button<'_> {
    // Framed whether selected or not: a target must look touchable.
    Button::new(label).min_size(Vec2::new(0.0, theme::TOUCH_TARGET_PX))
}
