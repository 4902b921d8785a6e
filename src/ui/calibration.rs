//! The technician's calibration screen, intrinsics step: the camera's photo with the detected
//! board drawn on it, Capture view (only while the board is found), the captured views with
//! their errors (each removable), coverage bars saying which views are still missing,
//! Calibrate, and the results with their uncertainties, all in words as well as bars.
//!
//! Save writes camera.json (the old file backed up, the extrinsics kept) and hands the new
//! calibration to the engine; a calibration that fits the captured views worse than the one in
//! use says so and needs a second press. Revert puts the backed-up file back.
//!
//! The camera-pose step also collects the composite template (Add this frame, Build template).
//!
//! Take reference view keeps the engine's newest frame as the drift check's reference for the
//! calibration in use (a new calibration needs one).
//!
//! On the simulated site the photo comes from the site's calibration board, which "Move board"
//! puts at another pose.

mod pose;
mod reference;
mod save;
mod template;

use super::theme::{BIG_BUTTON, FOUND, TOUCH_TARGET_PX};
use crate::calib::Calibration;
use crate::calibrate::{
    BoardCamera, INTRINSIC_NAMES, IntrinsicSession, Intrinsics, MIN_VIEWS, TargetMiss,
    detect_target,
};
use egui::{
    Button, Color32, ColorImage, ProgressBar, RichText, Stroke, TextureHandle, TextureOptions, Ui,
};
use pose::PoseStep;
use std::path::PathBuf;

/// On a live camera the board is looked for in one frame of this many (5 Hz of the 15 Hz
/// camera: detection takes ~10 ms of the UI thread's time).
const LIVE_FRAMES_PER_DETECTION: u32 = 3;
/// Width of the screen's controls panel, points.
const CONTROLS_WIDTH: f32 = 470.0;
/// Height of a coverage bar (not a touch target), points.
const COVERAGE_BAR_HEIGHT: f32 = 26.0;
/// Side of the distortion picture, points (4:3 like the sensor).
const DISTORTION_PICTURE: egui::Vec2 = egui::Vec2::new(176.0, 132.0);
/// Lines of the distortion picture's grid, each way.
const DISTORTION_GRID_LINES: usize = 9;
/// Radius of a detected feature's mark on the photo, points.
const FEATURE_MARK_RADIUS: f32 = 4.0;

/// The screen's two steps.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Step {
    /// Intrinsics from photos of a board.
    Intrinsics,
    /// The camera's pose from marked landmarks.
    Pose,
}

/// The screen's state: the board, the session, the photo's texture.
pub struct CalibrationScreen {
    bench: Box<dyn BoardCamera>,
    session: IntrinsicSession,
    detection: Result<Vec<[f64; 2]>, TargetMiss>,
    texture: Option<TextureHandle>,
    photo_is_new: bool,
    /// Live frames offered since the last detection (detection runs on every few).
    frames_since_detection: u32,
    message: Option<String>,
    /// The calibration in use, and the folder its camera.json lives in (none: Save disabled).
    current: Calibration,
    dir: Option<PathBuf>,
    /// The backup the last Save made (what Revert restores).
    backup: Option<PathBuf>,
    /// Save was pressed once for a calibration worse than the current one.
    confirm_worse: bool,
    step: Step,
    pose: PoseStep,
    /// Crops for the composite template, collected this session.
    template: template::TemplateCollection,
}

impl CalibrationScreen {
    /// The screen for the calibration in use, saved in `dir`, on photos from `bench`.
    pub fn new(current: &Calibration, dir: Option<PathBuf>, bench: Box<dyn BoardCamera>) -> Self {
        let target = bench.target();
        let detection = detect_target(bench.photo(), &target);
        let (width, height) = bench.photo().dimensions();
        Self {
            session: IntrinsicSession::new(target, width, height),
            bench,
            detection,
            texture: None,
            photo_is_new: true,
            frames_since_detection: 0,
            message: None,
            current: current.clone(),
            dir,
            backup: None,
            confirm_worse: false,
            step: Step::Intrinsics,
            pose: PoseStep::new(current.site.landmarks.clone()),
            template: template::TemplateCollection::default(),
        }
    }

    pub fn session(&self) -> &IntrinsicSession {
        &self.session
    }

    fn move_board(&mut self) {
        if !self.bench.move_board() {
            self.message = Some("Move the board by hand, then capture the view".to_owned());
        }
        self.detection = detect_target(self.bench.photo(), &self.bench.target());
        self.photo_is_new = true;
    }

    /// Draws the screen: controls on the right, the photo (or, for the pose, the camera's
    /// newest frame) in what is left. Returns a calibration for the engine to use (after Save or
    /// Revert).
    pub fn show(
        &mut self,
        ui: &mut Ui,
        newest_frame: Option<&image::GrayImage>,
    ) -> Option<Calibration> {
        if self.step == Step::Intrinsics
            && let Some(frame) = newest_frame
        {
            self.take_live_frame(frame);
        }
        let to_use = egui::Panel::right("calibration controls")
            .exact_size(CONTROLS_WIDTH)
            .show(ui, |ui| {
                egui::ScrollArea::vertical()
                    .show(ui, |ui| {
                        self.step_tabs(ui);
                        match self.step {
                            Step::Intrinsics => self.controls(ui, newest_frame),
                            Step::Pose => self.pose_controls(ui, newest_frame),
                        }
                    })
                    .inner
            })
            .inner;
        egui::Frame::new()
            .inner_margin(8.0)
            .show(ui, |ui| match self.step {
                Step::Intrinsics => self.photo(ui),
                Step::Pose => self.pose.frame_view(ui, newest_frame),
            });
        to_use
    }

    /// A live camera's newest frame becomes the photo; the board is looked for in every few.
    fn take_live_frame(&mut self, frame: &image::GrayImage) {
        if !self.bench.offer_frame(frame) {
            return;
        }
        self.photo_is_new = true;
        self.frames_since_detection += 1;
        if self.frames_since_detection >= LIVE_FRAMES_PER_DETECTION {
            self.frames_since_detection = 0;
            self.detection = detect_target(self.bench.photo(), &self.bench.target());
        }
    }

    fn step_tabs(&mut self, ui: &mut Ui) {
        ui.horizontal(|ui| {
            for (step, label) in [
                (Step::Intrinsics, "Intrinsics"),
                (Step::Pose, "Camera pose"),
            ] {
                let tab = Button::new(label)
                    .selected(self.step == step)
                    .min_size(egui::Vec2::new(0.0, TOUCH_TARGET_PX));
                if ui.add(tab).clicked() && self.step != step {
                    self.step = step;
                    self.confirm_worse = false;
                    self.message = None;
                }
            }
        });
        ui.separator();
    }

    fn pose_controls(
        &mut self,
        ui: &mut Ui,
        newest_frame: Option<&image::GrayImage>,
    ) -> Option<Calibration> {
        let lens = Intrinsics::of_camera(&self.current.camera);
        self.pose.controls(ui, &lens);
        ui.separator();
        let saved = self.save_controls(ui, newest_frame);
        ui.separator();
        let with_template = self.template_controls(ui, newest_frame);
        saved.or(with_template)
    }

    fn controls(
        &mut self,
        ui: &mut Ui,
        newest_frame: Option<&image::GrayImage>,
    ) -> Option<Calibration> {
        ui.heading("Camera intrinsics");
        let spec = self.session.spec;
        ui.label(format!("Board: {spec}"));
        ui.horizontal_top(|ui| {
            if ui
                .add(Button::new("Move board").min_size(BIG_BUTTON))
                .clicked()
            {
                self.move_board();
            }
            ui.vertical(|ui| {
                ui.set_max_width(2.0 * BIG_BUTTON.x);
                let found = self.detection.as_ref().ok().cloned();
                let capture = ui.add_enabled(
                    found.is_some(),
                    Button::new("Capture view").min_size(BIG_BUTTON),
                );
                if let (true, Some(pixels)) = (capture.clicked(), found) {
                    self.session.capture(pixels);
                    self.message = None;
                }
                let board = match &self.detection {
                    Ok(_) => "Board found".to_owned(),
                    Err(miss) => format!("Board not found: {miss}"),
                };
                ui.label(RichText::new(board).small());
            });
        });
        ui.separator();
        self.coverage_bars(ui);
        ui.separator();
        self.calibrate_button(ui);
        self.results(ui);
        let to_use = self.save_controls(ui, newest_frame);
        ui.separator();
        // Last, as it grows with every capture.
        self.views_list(ui);
        to_use
    }

    fn views_list(&mut self, ui: &mut Ui) {
        let rms = self.session.solution().map(|s| s.view_rms_px.clone());
        let mut removed = None;
        for index in 0..self.session.views().len() {
            ui.horizontal(|ui| {
                let error = match rms.as_ref().map(|r| r[index]) {
                    Some(Some(rms)) => format!("RMS {rms:.3} px"),
                    Some(None) => "left out: its error is far above the others'".to_owned(),
                    None => "not calibrated yet".to_owned(),
                };
                ui.label(format!("View {}: {error}", index + 1));
                let remove = Button::new(format!("Remove view {}", index + 1))
                    .min_size(egui::Vec2::new(0.0, TOUCH_TARGET_PX));
                if ui.add(remove).clicked() {
                    removed = Some(index);
                }
            });
        }
        if let Some(index) = removed {
            self.session.remove(index);
        }
    }

    fn coverage_bars(&self, ui: &mut Ui) {
        ui.label("Coverage (capture views until every bar is full)");
        let coverage = self.session.coverage();
        for (name, value) in [
            ("Across (X)", coverage.x),
            ("Up and down (Y)", coverage.y),
            ("Near and far (size)", coverage.size),
            ("Tilted (skew)", coverage.skew),
        ] {
            let text = format!("{name}: {:.0} %", 100.0 * value);
            ui.add(
                ProgressBar::new(value as f32)
                    .text(text)
                    .desired_height(COVERAGE_BAR_HEIGHT),
            );
        }
    }

    fn calibrate_button(&mut self, ui: &mut Ui) {
        let views = self.session.views().len();
        let enough = views >= MIN_VIEWS;
        ui.horizontal_top(|ui| {
            if ui
                .add_enabled(enough, Button::new("Calibrate").min_size(BIG_BUTTON))
                .clicked()
            {
                self.message = self
                    .session
                    .calibrate()
                    .err()
                    .map(|e| format!("Calibration failed: {e}"));
            }
            ui.vertical(|ui| {
                ui.label(format!("Captured views: {views}"));
                if !enough {
                    ui.label(
                        RichText::new(format!("Capture at least {MIN_VIEWS} views first")).small(),
                    );
                }
            });
        });
    }

    fn results(&self, ui: &mut Ui) {
        let Some(solution) = self.session.solution() else {
            return;
        };
        let lens = &solution.lens;
        let used = solution.view_rms_px.iter().flatten().count();
        ui.label(
            RichText::new(format!(
                "Calibrated on {used} views: RMS {:.3} px",
                solution.rms_px
            ))
            .strong(),
        );
        ui.horizontal_top(|ui| {
            ui.vertical(|ui| {
                // Text, not touch targets: packed as tightly as reading allows.
                ui.spacing_mut().item_spacing.y = 2.0;
                let values = lens.to_parameters();
                for (k, name) in INTRINSIC_NAMES.iter().enumerate() {
                    let unit = if k < 4 { " px" } else { "" };
                    ui.label(format!(
                        "{name} = {:.4}{unit} ± {:.4}",
                        values[k], solution.std_dev[k]
                    ));
                }
            });
            ui.vertical(|ui| {
                distortion_picture(ui, lens);
                let kind = if lens.dist[0] < 0.0 {
                    "barrel"
                } else {
                    "pincushion"
                };
                ui.label(RichText::new(format!("The lens's distortion ({kind})")).small());
            });
        });
        for (view, rms) in &solution.rejected {
            ui.label(format!(
                "View {} left out: RMS {rms:.2} px, far above the others",
                view + 1
            ));
        }
    }

    fn photo(&mut self, ui: &mut Ui) {
        let photo = self.bench.photo();
        if self.photo_is_new || self.texture.is_none() {
            let image = ColorImage::from_gray(
                [photo.width() as usize, photo.height() as usize],
                photo.as_raw(),
            );
            match &mut self.texture {
                Some(texture) => texture.set(image, TextureOptions::LINEAR),
                None => {
                    self.texture = Some(ui.ctx().load_texture(
                        "calibration photo",
                        image,
                        TextureOptions::LINEAR,
                    ))
                }
            }
            self.photo_is_new = false;
        }
        let Some(texture) = &self.texture else { return };
        let available = ui.available_size();
        let scale = (available.x / photo.width() as f32).min(available.y / photo.height() as f32);
        let size = egui::Vec2::new(photo.width() as f32, photo.height() as f32) * scale;
        let response = ui.add(
            egui::Image::new((texture.id(), size))
                .alt_text("Camera photo of the calibration board"),
        );
        let origin = response.rect.min;
        let to_screen = |p: [f64; 2]| {
            origin + egui::Vec2::new((p[0] as f32 + 0.5) * scale, (p[1] as f32 + 0.5) * scale)
        };
        if let Ok(pixels) = &self.detection {
            let painter = ui.painter_at(response.rect);
            let stroke = Stroke::new(2.0, FOUND);
            for pair in pixels.windows(2) {
                painter.line_segment(
                    [to_screen(pair[0]), to_screen(pair[1])],
                    Stroke::new(1.0, FOUND),
                );
            }
            for p in pixels {
                painter.circle_stroke(to_screen(*p), FEATURE_MARK_RADIUS, stroke);
            }
            // The first feature is a square, so the board's orientation shows without colour.
            let first = egui::Rect::from_center_size(
                to_screen(pixels[0]),
                egui::Vec2::splat(4.0 * FEATURE_MARK_RADIUS),
            );
            painter.rect_stroke(
                first,
                0.0,
                Stroke::new(3.0, Color32::BLACK),
                egui::StrokeKind::Middle,
            );
        }
    }
}

/// A square grid on the ideal (undistorted) image, drawn where the lens puts it: barrel
/// distortion bows its lines outwards from the centre, pincushion inwards.
fn distortion_picture(ui: &mut Ui, lens: &Intrinsics) {
    let (response, painter) = ui.allocate_painter(DISTORTION_PICTURE, egui::Sense::hover());
    let rect = response.rect;
    painter.rect_stroke(
        rect,
        0.0,
        Stroke::new(1.0, Color32::GRAY),
        egui::StrokeKind::Inside,
    );
    let (w, h) = (f64::from(lens.width_px), f64::from(lens.height_px));
    let to_screen = |u: f64, v: f64| {
        egui::pos2(
            rect.min.x + (u / w) as f32 * rect.width(),
            rect.min.y + (v / h) as f32 * rect.height(),
        )
    };
    // A point of the ideal image, through the lens: normalise, distort, back to pixels.
    let distorted = |u: f64, v: f64| {
        let normalised =
            nalgebra::Vector3::new((u - lens.cx) / lens.fx, (v - lens.cy) / lens.fy, 1.0);
        lens.project(&normalised).map(|p| to_screen(p.x, p.y))
    };
    let steps = 24;
    let line_stroke = Stroke::new(1.5, FOUND);
    for k in 0..DISTORTION_GRID_LINES {
        let share = k as f64 / (DISTORTION_GRID_LINES - 1) as f64;
        let across: Vec<egui::Pos2> = (0..=steps)
            .filter_map(|s| distorted(w * s as f64 / steps as f64, h * share))
            .collect();
        let down: Vec<egui::Pos2> = (0..=steps)
            .filter_map(|s| distorted(w * share, h * s as f64 / steps as f64))
            .collect();
        painter.add(egui::Shape::line(across, line_stroke));
        painter.add(egui::Shape::line(down, line_stroke));
    }
    response.on_hover_text("The lens's distortion: a square grid as the camera sees it");
}
