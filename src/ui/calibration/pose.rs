//! The calibration screen's extrinsics step (the paper's Fig. 8): tap where a landmark of
//! site.json is in the camera's frame, place it to the pixel in the loupe, pick which landmark
//! it is; Solve gives the camera's pose, and the frame shows each marked point against its
//! reprojection, the error vectors magnified, with every error also in words.

use super::super::theme::{BIG_BUTTON, FOUND, SEARCH, TOUCH_TARGET_PX};
use crate::calib::Landmark;
use crate::calibrate::{ExtrinsicSolution, Intrinsics, MarkedPoint, solve_extrinsics};
use egui::{
    Button, Color32, ColorImage, Pos2, Rect, RichText, Sense, Stroke, TextureHandle,
    TextureOptions, Ui, Vec2,
};
use image::GrayImage;

/// The loupe's side on screen, points, and its magnification.
const LOUPE_SIDE: f32 = 180.0;
const LOUPE_ZOOM: f32 = 8.0;
/// Error vectors are drawn this many times their length (as the paper's Fig. 8).
const ERROR_MAGNIFICATION: f32 = 10.0;
/// Fewest marked landmarks Solve needs.
const MIN_MARKS: usize = 4;

/// The step's state.
pub struct PoseStep {
    landmarks: Vec<Landmark>,
    /// Per landmark, where it was marked in the frame (pixels).
    marks: Vec<Option<[f64; 2]>>,
    /// A tap not yet given a landmark.
    pending: Option<[f64; 2]>,
    /// The solution and, per point in it, the landmark it is.
    solution: Option<(ExtrinsicSolution, Vec<usize>)>,
    /// The frame marked on (held still while marking) and its texture.
    frame: Option<GrayImage>,
    texture: Option<TextureHandle>,
    message: Option<String>,
}

impl PoseStep {
    pub fn new(landmarks: Vec<Landmark>) -> Self {
        Self {
            marks: vec![None; landmarks.len()],
            landmarks,
            pending: None,
            solution: None,
            frame: None,
            texture: None,
            message: None,
        }
    }

    /// The solved pose, if Solve was pressed since the last change.
    pub fn solution(&self) -> Option<&ExtrinsicSolution> {
        self.solution.as_ref().map(|(s, _)| s)
    }

    /// The RMS reprojection error, pixels, of `camera` over the points the solution kept (the
    /// pose in use judged on the same marks as the new one).
    pub fn rms_with(&self, camera: &crate::calib::CameraCalib) -> Option<f64> {
        let (solution, used) = self.solution.as_ref()?;
        let model = crate::camera::CameraModel::new(camera);
        let errors: Vec<f64> = solution
            .points
            .iter()
            .zip(used)
            .filter(|(report, _)| !report.outlier)
            .filter_map(|(_, &k)| {
                let marked = self.marks[k]?;
                let projected =
                    model.project(nalgebra::Vector3::from(self.landmarks[k].world_m))?;
                Some((projected[0] - marked[0]).hypot(projected[1] - marked[1]))
            })
            .collect();
        (!errors.is_empty())
            .then(|| (errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt())
    }

    /// The controls; `lens` is the calibration's intrinsics.
    pub fn controls(&mut self, ui: &mut Ui, lens: &Intrinsics) {
        ui.heading("Camera pose");
        if self.landmarks.is_empty() {
            ui.label("site.json lists no landmarks: add some to mark them here.");
            return;
        }
        ui.label("Tap a landmark in the frame, place it in the loupe, then say which it is.");
        let mut picked = None;
        for (k, landmark) in self.landmarks.iter().enumerate() {
            ui.horizontal(|ui| {
                let button = Button::new(format!("Mark {}", landmark.name))
                    .min_size(Vec2::new(0.0, TOUCH_TARGET_PX));
                if ui.add_enabled(self.pending.is_some(), button).clicked() {
                    picked = Some(k);
                }
                let state = match self.marks[k] {
                    Some([u, v]) => format!("at ({u:.1}, {v:.1})"),
                    None => "not marked".to_owned(),
                };
                ui.label(RichText::new(state).small());
            });
        }
        if let Some(k) = picked
            && let Some(pixel) = self.pending.take()
        {
            self.marks[k] = Some(pixel);
            self.solution = None;
        }
        let marked = self.marks.iter().flatten().count();
        if ui
            .add_enabled(
                marked >= MIN_MARKS,
                Button::new("Solve").min_size(BIG_BUTTON),
            )
            .clicked()
        {
            self.solve(lens);
        }
        if marked < MIN_MARKS {
            ui.label(
                RichText::new(format!(
                    "Mark at least {MIN_MARKS} landmarks ({marked} so far)"
                ))
                .small(),
            );
        }
        if let Some(message) = &self.message {
            ui.label(message);
        }
        self.results(ui);
    }

    fn solve(&mut self, lens: &Intrinsics) {
        let used: Vec<usize> = (0..self.marks.len())
            .filter(|&k| self.marks[k].is_some())
            .collect();
        let points: Vec<MarkedPoint> = used
            .iter()
            .filter_map(|&k| {
                self.marks[k].map(|pixel| MarkedPoint {
                    world_m: self.landmarks[k].world_m,
                    pixel,
                })
            })
            .collect();
        match solve_extrinsics(lens, &points) {
            Ok(solution) => {
                self.solution = Some((solution, used));
                self.message = None;
            }
            Err(error) => self.message = Some(format!("No pose: {error}")),
        }
    }

    fn results(&self, ui: &mut Ui) {
        let Some((solution, used)) = &self.solution else {
            return;
        };
        let c = solution.camera_position_m;
        ui.label(
            RichText::new(format!("Camera at ({:.3}, {:.3}, {:.3}) m", c.x, c.y, c.z)).strong(),
        );
        let inliers: Vec<_> = solution.points.iter().filter(|p| !p.outlier).collect();
        let max_px = inliers.iter().map(|p| p.error_px).fold(0.0, f64::max);
        let mm: Vec<f64> = inliers.iter().filter_map(|p| p.error_mm).collect();
        let mean_mm = mm.iter().sum::<f64>() / mm.len().max(1) as f64;
        let max_mm = mm.iter().copied().fold(0.0, f64::max);
        ui.label(format!(
            "{} of {} points: RMS {:.2} px (max {max_px:.2}), mean {mean_mm:.1} mm (max {max_mm:.1})",
            solution.inliers,
            solution.points.len(),
            solution.rms_px
        ));
        ui.spacing_mut().item_spacing.y = 2.0;
        for (report, &k) in solution.points.iter().zip(used) {
            let mm = report
                .error_mm
                .map_or("-".to_owned(), |mm| format!("{mm:.1} mm"));
            let outlier = if report.outlier {
                ", OUTLIER: left out"
            } else {
                ""
            };
            ui.label(
                RichText::new(format!(
                    "{}: {:.2} px, {mm}{outlier}",
                    self.landmarks[k].name, report.error_px
                ))
                .small(),
            );
        }
    }

    /// The frame magnified about the pending tap, over the frame's top corner away from it; a
    /// tap inside moves the mark (each screen point of it is 1/8 px).
    fn loupe(
        &mut self,
        ui: &mut Ui,
        frame_rect: Rect,
        tap_on_screen: Pos2,
        texture: egui::TextureId,
    ) {
        let (Some(frame), Some(pending)) = (&self.frame, self.pending) else {
            return;
        };
        let (w, h) = (frame.width() as f32, frame.height() as f32);
        let rect = loupe_rect(frame_rect, tap_on_screen);
        let response = ui.interact(rect, egui::Id::unique("calibration loupe"), Sense::click());
        let half_px = LOUPE_SIDE / LOUPE_ZOOM / 2.0;
        let centre = [pending[0] as f32 + 0.5, pending[1] as f32 + 0.5];
        let uv = Rect::from_min_max(
            egui::pos2((centre[0] - half_px) / w, (centre[1] - half_px) / h),
            egui::pos2((centre[0] + half_px) / w, (centre[1] + half_px) / h),
        );
        let painter = ui.painter_at(rect);
        painter.image(texture, rect, uv, Color32::WHITE);
        painter.rect_stroke(
            rect,
            0.0,
            Stroke::new(3.0, Color32::BLACK),
            egui::StrokeKind::Inside,
        );
        let mid = rect.center();
        let cross = Stroke::new(1.5, SEARCH);
        painter.line_segment([mid - Vec2::X * 12.0, mid + Vec2::X * 12.0], cross);
        painter.line_segment([mid - Vec2::Y * 12.0, mid + Vec2::Y * 12.0], cross);
        if let Some(tap) = response
            .interact_pointer_pos()
            .or(response.hover_pos())
            .filter(|_| response.clicked())
        {
            let offset = (tap - mid) / LOUPE_ZOOM;
            self.pending = Some([
                pending[0] + f64::from(offset.x),
                pending[1] + f64::from(offset.y),
            ]);
        }
        response.widget_info(|| {
            egui::WidgetInfo::labeled(
                egui::Role::Image,
                true,
                "Loupe: tap to place the mark exactly",
            )
        });
    }

    /// The frame to mark on: the newest camera frame until the first tap, then held still.
    pub fn frame_view(&mut self, ui: &mut Ui, newest: Option<&GrayImage>) {
        if self.pending.is_none()
            && self.marks.iter().all(Option::is_none)
            && let Some(newest) = newest
        {
            self.frame = Some(newest.clone());
            let image = ColorImage::from_gray(
                [newest.width() as usize, newest.height() as usize],
                // The dashboard's display stretch: dark frames stay markable (marks use pixels).
                &super::super::view::stretched(newest.as_raw()),
            );
            match &mut self.texture {
                Some(texture) => texture.set(image, TextureOptions::LINEAR),
                None => {
                    self.texture = Some(ui.ctx().load_texture(
                        "pose frame",
                        image,
                        TextureOptions::LINEAR,
                    ))
                }
            }
        }
        let (Some(frame), Some(texture)) = (&self.frame, &self.texture) else {
            ui.label("Waiting for the camera…");
            return;
        };
        let size = Vec2::new(frame.width() as f32, frame.height() as f32);
        let scale = (ui.available_width() / size.x).min(ui.available_height() / size.y);
        let response = ui.add(
            egui::Image::new((texture.id(), size * scale))
                .sense(Sense::click())
                .alt_text("Camera frame: tap a landmark"),
        );
        let origin = response.rect.min;
        let to_screen = |p: [f64; 2]| {
            origin + Vec2::new((p[0] as f32 + 0.5) * scale, (p[1] as f32 + 0.5) * scale)
        };
        let shown_loupe = self
            .pending
            .map(|p| loupe_rect(response.rect, to_screen(p)));
        if let Some(tap) = response
            .interact_pointer_pos()
            .or(response.hover_pos())
            .filter(|tap| response.clicked() && !shown_loupe.is_some_and(|r| r.contains(*tap)))
        {
            let pixel = (tap - origin) / scale - Vec2::splat(0.5);
            self.pending = Some([f64::from(pixel.x), f64::from(pixel.y)]);
        }
        let painter = ui.painter_at(response.rect);
        self.draw_marks(&painter, &to_screen);
        if let Some(pending) = self.pending {
            let texture = texture.id();
            self.loupe(ui, response.rect, to_screen(pending), texture);
        }
    }

    /// Marks (circles), the pending tap (a cross) and, once solved, the reprojections (squares)
    /// with their error vectors magnified: the paper's Fig. 8.
    fn draw_marks(&self, painter: &egui::Painter, to_screen: &dyn Fn([f64; 2]) -> Pos2) {
        for pixel in self.marks.iter().flatten() {
            painter.circle_stroke(to_screen(*pixel), 6.0, Stroke::new(2.0, FOUND));
        }
        if let Some(pending) = self.pending {
            let p = to_screen(pending);
            let cross = Stroke::new(2.0, SEARCH);
            painter.line_segment([p - Vec2::X * 10.0, p + Vec2::X * 10.0], cross);
            painter.line_segment([p - Vec2::Y * 10.0, p + Vec2::Y * 10.0], cross);
        }
        let Some((solution, used)) = &self.solution else {
            return;
        };
        for (report, &k) in solution.points.iter().zip(used) {
            let Some(marked) = self.marks[k] else {
                continue;
            };
            let (from, to) = (to_screen(marked), to_screen(report.reprojected));
            let magnified = from + (to - from) * ERROR_MAGNIFICATION;
            let colour = if report.outlier {
                Color32::RED
            } else {
                Color32::BLACK
            };
            painter.line_segment([from, magnified], Stroke::new(2.0, colour));
            painter.rect_stroke(
                Rect::from_center_size(to, Vec2::splat(8.0)),
                0.0,
                Stroke::new(2.0, colour),
                egui::StrokeKind::Middle,
            );
        }
    }
}

/// Where the loupe goes: the frame's top corner on the other side from the tap, so that it never
/// hides what is being marked.
fn loupe_rect(frame_rect: Rect, tap_on_screen: Pos2) -> Rect {
    let corner = if tap_on_screen.x < frame_rect.center().x {
        frame_rect.right_top() - Vec2::X * LOUPE_SIDE
    } else {
        frame_rect.left_top()
    };
    Rect::from_min_size(corner, Vec2::splat(LOUPE_SIDE))
}
