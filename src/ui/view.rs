//! The live view: the unwarped overhead view of the handoff area (or the raw camera frame) with
//! overlays — detections, search windows, predicted positions, the chair's outline and pose, the
//! path travelled and the path ahead. Overlays differ in shape and line style, not only colour.

use super::theme;
use crate::engine::{Telemetry, Views};
use crate::geometry::Pose;
use egui::{
    Color32, ColorImage, Pos2, Rect, Sense, Stroke, StrokeKind, TextureHandle, TextureOptions, Ui,
    Vec2, pos2,
};

/// The chair's footprint in its own frame (x back..front, y right..left), metres, for the outline.
const CHAIR_OUTLINE_M: [[f64; 2]; 2] = [[-0.30, -0.35], [0.35, 0.35]];

/// Which image the view shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ViewChoice {
    Overhead,
    Camera,
}

/// The view's texture, updated when the engine publishes new images.
#[derive(Default)]
pub struct LiveView {
    texture: Option<TextureHandle>,
    shown: Option<(u64, ViewChoice)>,
}

impl LiveView {
    /// Draws the chosen image scaled into the available space, and the overlays.
    pub fn show(
        &mut self,
        ui: &mut Ui,
        views: Option<&Views>,
        telemetry: Option<&Telemetry>,
        travelled: &[[f64; 2]],
        choice: ViewChoice,
    ) {
        let Some(views) = views else {
            ui.label("Waiting for the camera…");
            return;
        };
        let image = match choice {
            ViewChoice::Overhead => &views.overview,
            ViewChoice::Camera => &views.raw,
        };
        if self.shown != Some((views.sequence, choice)) {
            let pixels = ColorImage::from_gray(
                [image.width() as usize, image.height() as usize],
                &stretched(image.as_raw()),
            );
            match &mut self.texture {
                Some(texture) => texture.set(pixels, TextureOptions::LINEAR),
                None => {
                    self.texture = Some(ui.ctx().load_texture(
                        "live-view",
                        pixels,
                        TextureOptions::LINEAR,
                    ))
                }
            }
            self.shown = Some((views.sequence, choice));
        }
        let Some(texture) = &self.texture else { return };
        let size = Vec2::new(image.width() as f32, image.height() as f32);
        let scale = (ui.available_width() / size.x)
            .min(ui.available_height() / size.y)
            .max(0.1);
        // Centred across the panel (the overhead view is taller than wide).
        let shown = size * scale;
        let left = ((ui.available_width() - shown.x) / 2.0).max(0.0);
        let rect = Rect::from_min_size(ui.cursor().min + Vec2::new(left, 0.0), shown);
        ui.allocate_rect(rect, Sense::hover());
        let painter = ui.painter_at(rect);
        painter.image(
            texture.id(),
            rect,
            Rect::from_min_max(pos2(0.0, 0.0), pos2(1.0, 1.0)),
            Color32::WHITE,
        );
        let Some(telemetry) = telemetry else { return };
        let overlay = Overlay {
            painter: &painter,
            rect,
            scale,
            views,
        };
        match choice {
            ViewChoice::Overhead => overlay.overhead(telemetry, travelled),
            ViewChoice::Camera => overlay.camera(telemetry),
        }
    }
}

/// A display-only contrast stretch: the 1st..99th percentile of gray levels to the full range,
/// so that the view stays readable from dusk to bright sun (vision uses the raw frame).
pub(super) fn stretched(gray: &[u8]) -> Vec<u8> {
    let mut histogram = [0usize; 256];
    for value in gray {
        histogram[usize::from(*value)] += 1;
    }
    let percentile = |fraction: f64| {
        let target = (gray.len() as f64 * fraction) as usize;
        let mut seen = 0;
        histogram.iter().position(|count| {
            seen += count;
            seen > target
        })
    };
    let (low, high) = (
        percentile(0.01).unwrap_or(0) as f32,
        percentile(0.99).unwrap_or(255) as f32,
    );
    let gain = 255.0 / (high - low).max(8.0);
    gray.iter()
        .map(|v| ((f32::from(*v) - low) * gain).clamp(0.0, 255.0) as u8)
        .collect()
}

struct Overlay<'a> {
    painter: &'a egui::Painter,
    rect: Rect,
    scale: f32,
    views: &'a Views,
}

impl Overlay<'_> {
    /// Screen position of a world point of the overhead view's plane.
    fn at(&self, xy_m: [f64; 2]) -> Pos2 {
        let [col, row] = self.views.overview_grid.pixel_of(xy_m);
        self.rect.min + Vec2::new(col as f32 + 0.5, row as f32 + 0.5) * self.scale
    }

    fn overhead(&self, telemetry: &Telemetry, travelled: &[[f64; 2]]) {
        let dashed = Stroke::new(2.0, theme::SEARCH);
        for window in &telemetry.search_windows {
            let corners = [
                window.min_xy_m,
                [window.min_xy_m[0], window.max_xy_m[1]],
                window.max_xy_m,
                [window.max_xy_m[0], window.min_xy_m[1]],
                window.min_xy_m,
            ];
            let points: Vec<Pos2> = corners.iter().map(|c| self.at(*c)).collect();
            self.painter
                .add(egui::Shape::dashed_line(&points, dashed, 6.0, 4.0));
        }
        for predicted in telemetry.predicted_xy_m.iter().flatten() {
            let p = self.at(*predicted);
            let d = Vec2::splat(6.0);
            self.painter.line_segment([p - d, p + d], dashed);
            self.painter
                .line_segment([p + Vec2::new(-d.x, d.y), p + Vec2::new(d.x, -d.y)], dashed);
        }
        if travelled.len() > 1 {
            self.painter.line(
                travelled.iter().map(|p| self.at(*p)).collect(),
                Stroke::new(3.0, theme::PATH),
            );
        }
        if telemetry.path_ahead.len() > 1 {
            let ahead: Vec<Pos2> = telemetry.path_ahead.iter().map(|p| self.at(*p)).collect();
            self.painter.add(egui::Shape::dashed_line(
                &ahead,
                Stroke::new(3.0, theme::PATH),
                10.0,
                6.0,
            ));
        }
        if let Some(truth) = telemetry.true_pose {
            self.chair_outline(&truth, Stroke::new(1.5, theme::TRUTH));
        }
        if let Some(estimate) = telemetry.estimate {
            self.chair_outline(&estimate, Stroke::new(3.0, theme::FOUND));
        }
        for fiducial in &telemetry.detections {
            self.painter.circle_stroke(
                self.at([fiducial.x_m, fiducial.y_m]),
                8.0,
                Stroke::new(3.0, theme::FOUND),
            );
        }
    }

    /// The chair's footprint and an arrow along its heading.
    fn chair_outline(&self, pose: &Pose, stroke: Stroke) {
        let [[x0, y0], [x1, y1]] = CHAIR_OUTLINE_M;
        let corners = [[x0, y0], [x0, y1], [x1, y1], [x1, y0], [x0, y0]];
        let points: Vec<Pos2> = corners
            .iter()
            .map(|c| self.at(pose.world_from_chair(*c)))
            .collect();
        self.painter.line(points, stroke);
        let nose = self.at(pose.world_from_chair([x1 + 0.15, 0.0]));
        self.painter.arrow(
            self.at([pose.x_m, pose.y_m]),
            nose - self.at([pose.x_m, pose.y_m]),
            stroke,
        );
    }

    fn camera(&self, telemetry: &Telemetry) {
        for fiducial in &telemetry.detections {
            let p = self.rect.min
                + Vec2::new(fiducial.u_px as f32 + 0.5, fiducial.v_px as f32 + 0.5) * self.scale;
            self.painter
                .circle_stroke(p, 10.0, Stroke::new(3.0, theme::FOUND));
            self.painter.rect_stroke(
                Rect::from_center_size(p, Vec2::splat(26.0)),
                0.0,
                Stroke::new(1.5, theme::FOUND),
                StrokeKind::Middle,
            );
        }
    }
}
