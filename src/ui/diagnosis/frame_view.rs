//! The diagnosed frame as the camera saw it (not stretched unless asked: darkness is the
//! evidence), with clipped pixels striped, the windows searched dashed, and the candidates
//! marked by shape (found: ring and cross; passed but unpaired: square; rejected: X) with
//! their scores; and the frame's histogram.

use crate::diagnose::metrics::SATURATED_DN;
use crate::diagnose::review::{
    CandidateMark, FramePreview, HISTOGRAM_BINS, MarkVerdict, PREVIEW_SCALE,
};
use crate::ui::theme;
use egui::{
    Color32, ColorImage, Pos2, Rect, Sense, Stroke, TextureHandle, TextureOptions, Ui, Vec2, pos2,
};

/// Clipped pixels are drawn in diagonal stripes of these two colours, this many pixels wide,
/// so that they read without colour vision too.
const CLIPPED_STRIPES: [Color32; 2] = [
    Color32::from_rgb(230, 0, 120),
    Color32::from_rgb(255, 220, 0),
];
const CLIPPED_STRIPE_PX: u32 = 4;
/// A candidate's mark, points.
const MARK_RADIUS: f32 = 12.0;
/// Which frame a texture shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameKey {
    /// A recording's frame, by index.
    Recorded(usize),
    /// The engine's newest, by its sequence number.
    Live(u64),
}

/// What the texture shows (re-uploaded only when it changes).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Shown {
    frame: FrameKey,
    stretch: bool,
}

/// The texture of the frame at the cursor.
#[derive(Default)]
pub struct FrameView {
    texture: Option<TextureHandle>,
    shown: Option<Shown>,
}

/// What is drawn over the frame.
pub struct Overlays<'a> {
    pub windows_px: &'a [Vec<[f64; 2]>],
    pub marks: &'a [CandidateMark],
}

impl FrameView {
    /// Draws the preview of the frame `frame` into at most `max_size`, with `overlays` (in
    /// the frame's pixels).
    pub fn show(
        &mut self,
        ui: &mut Ui,
        (frame, preview): (FrameKey, &FramePreview),
        stretch: bool,
        overlays: &Overlays,
        max_size: Vec2,
    ) {
        let wanted = Shown { frame, stretch };
        if self.shown != Some(wanted) {
            let pixels = marked_pixels(preview, stretch);
            match &mut self.texture {
                Some(texture) => texture.set(pixels, TextureOptions::LINEAR),
                None => {
                    self.texture = Some(ui.ctx().load_texture(
                        "diagnosis-frame",
                        pixels,
                        TextureOptions::LINEAR,
                    ));
                }
            }
            self.shown = Some(wanted);
        }
        let Some(texture) = &self.texture else { return };
        let image = &preview.image;
        let size = Vec2::new(image.width() as f32, image.height() as f32);
        let scale = (max_size.x / size.x).min(max_size.y / size.y).max(0.1);
        let (rect, _) = ui.allocate_exact_size(size * scale, Sense::hover());
        let painter = ui.painter_at(rect);
        let whole = Rect::from_min_max(pos2(0.0, 0.0), pos2(1.0, 1.0));
        painter.image(texture.id(), rect, whole, Color32::WHITE);
        // Overlays are in the frame's pixels; the texture is the half-size preview.
        let frame_scale = scale * PREVIEW_SCALE as f32;
        let to_screen = |p: [f64; 2]| rect.min + Vec2::new(p[0] as f32, p[1] as f32) * frame_scale;
        for outline in overlays.windows_px {
            let points: Vec<Pos2> = outline.iter().map(|p| to_screen(*p)).collect();
            painter.extend(egui::Shape::dashed_line(
                &points,
                Stroke::new(2.5, theme::SEARCH),
                8.0,
                5.0,
            ));
        }
        for (k, mark) in overlays.marks.iter().enumerate() {
            // Labels alternate above and below, so that a close pair's stay apart.
            draw_mark(&painter, to_screen(mark.pixel), mark, k % 2 == 1);
        }
    }
}

/// The preview as RGB: gray, contrast-stretched if asked, clipped pixels striped.
fn marked_pixels(preview: &FramePreview, stretch: bool) -> ColorImage {
    let image = &preview.image;
    let gray = match stretch {
        true => crate::ui::view::stretched(image.as_raw()),
        false => image.as_raw().clone(),
    };
    let width = image.width();
    let pixels = gray
        .iter()
        .enumerate()
        .map(|(i, shown)| {
            if preview.clipped(i) {
                let (u, v) = (i as u32 % width, i as u32 / width);
                CLIPPED_STRIPES[((u + v) / CLIPPED_STRIPE_PX % 2) as usize]
            } else {
                Color32::from_gray(*shown)
            }
        })
        .collect();
    ColorImage::new([width as usize, image.height() as usize], pixels)
}

fn draw_mark(painter: &egui::Painter, at: Pos2, mark: &CandidateMark, label_below: bool) {
    let stroke = Stroke::new(3.0, theme::FOUND);
    let r = MARK_RADIUS;
    match mark.verdict {
        MarkVerdict::Found => {
            painter.circle_stroke(at, r, stroke);
            painter.line_segment([at - Vec2::X * r, at + Vec2::X * r], stroke);
            painter.line_segment([at - Vec2::Y * r, at + Vec2::Y * r], stroke);
        }
        MarkVerdict::Unpaired => {
            painter.rect_stroke(
                Rect::from_center_size(at, Vec2::splat(2.0 * r)),
                0.0,
                stroke,
                egui::StrokeKind::Middle,
            );
        }
        MarkVerdict::Rejected(_) => {
            let stroke = Stroke::new(3.0, theme::STOP_RED);
            painter.line_segment([at - Vec2::splat(r), at + Vec2::splat(r)], stroke);
            painter.line_segment([at + Vec2::new(-r, r), at + Vec2::new(r, -r)], stroke);
        }
    }
    let label = match mark.second_zncc {
        Some(second) => format!("{:.2} / 2nd {:.2}", mark.zncc, second),
        None => format!("{:.2}", mark.zncc),
    };
    // On a white box: the frame under it may be black (dusk) or white (glare).
    let galley = painter.layout_no_wrap(label, egui::FontId::proportional(16.0), Color32::BLACK);
    let corner = match label_below {
        false => at + Vec2::new(r + 4.0, -r - galley.size().y),
        true => at + Vec2::new(r + 4.0, r),
    };
    let frame = Rect::from_min_size(corner, galley.size()).expand(2.0);
    painter.rect_filled(frame, 2.0, Color32::from_white_alpha(230));
    painter.galley(corner, galley, Color32::BLACK);
}

/// The histogram as bars over gray level, the clipped level marked.
pub fn show_histogram(ui: &mut Ui, preview: &FramePreview, size: Vec2) {
    let per_bin = (256 / HISTOGRAM_BINS) as f64;
    let bars: Vec<egui_plot::Bar> = preview
        .histogram
        .iter()
        .enumerate()
        .map(|(i, count)| {
            egui_plot::Bar::new((i as f64 + 0.5) * per_bin, *count as f64).width(per_bin * 0.9)
        })
        .collect();
    egui_plot::Plot::new("diagnosis-histogram")
        .width(size.x)
        .height(size.y)
        .allow_drag(false)
        .allow_zoom(false)
        .allow_scroll(false)
        .x_axis_label("gray level")
        .include_x(0.0)
        .include_x(256.0)
        .show(ui, |plot| {
            plot.bar_chart(egui_plot::BarChart::new("pixels", bars).color(Color32::DARK_GRAY));
            plot.vline(
                egui_plot::VLine::new("clipped from", f64::from(SATURATED_DN))
                    .color(theme::STOP_RED)
                    .style(egui_plot::LineStyle::dashed_loose()),
            );
        });
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::GrayImage;

    #[test]
    fn clipped_blocks_are_striped_and_the_rest_stay_gray() {
        let mut frame = GrayImage::from_pixel(32, 8, image::Luma([100]));
        for u in 0..16 {
            frame.put_pixel(u, 0, image::Luma([SATURATED_DN]));
        }
        let pixels = marked_pixels(&FramePreview::of(&frame), false);
        assert_eq!(pixels.size, [16, 4]);
        assert_eq!(pixels.pixels[16 + 2], Color32::from_gray(100));
        assert_eq!(pixels.pixels[0], CLIPPED_STRIPES[0]);
        assert_eq!(pixels.pixels[4], CLIPPED_STRIPES[1]);
        assert_eq!(
            pixels.pixels[8],
            Color32::from_gray(100),
            "past the clipped run"
        );
    }
}
