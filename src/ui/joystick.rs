//! The on-screen joystick for manual driving from the car (the paper's ATRS-Lite): drag the knob
//! forwards for speed and sideways to turn; let go and the chair stops. Exposed to accessibility
//! tools as a labelled slider; the dashboard also offers step buttons for switch access.

use crate::control::{ChairLimits, Command};
use egui::{Color32, Sense, Stroke, Ui, Vec2};

/// Diameter of the joystick pad, points.
const PAD_PX: f32 = 200.0;

/// Draws the joystick; returns the command while it is held, `Some(STOP)` on release.
pub fn joystick(ui: &mut Ui, limits: &ChairLimits) -> Option<Command> {
    let (rect, response) = ui.allocate_exact_size(Vec2::splat(PAD_PX), Sense::drag());
    response.widget_info(|| {
        egui::WidgetInfo::labeled(
            egui::Role::Slider,
            true,
            "Joystick: drag to drive the chair",
        )
    });
    let centre = rect.center();
    let radius = PAD_PX / 2.0;
    let offset = match response.interact_pointer_pos() {
        Some(pointer) if response.dragged() => {
            let delta = pointer - centre;
            delta * (delta.length().min(radius) / delta.length().max(1e-3))
        }
        _ => Vec2::ZERO,
    };
    let painter = ui.painter();
    painter.circle_filled(centre, radius, Color32::from_gray(235));
    painter.circle_stroke(centre, radius, Stroke::new(2.0, Color32::BLACK));
    painter.line_segment(
        [
            centre - Vec2::new(0.0, radius),
            centre + Vec2::new(0.0, radius),
        ],
        Stroke::new(1.0, Color32::DARK_GRAY),
    );
    painter.line_segment(
        [
            centre - Vec2::new(radius, 0.0),
            centre + Vec2::new(radius, 0.0),
        ],
        Stroke::new(1.0, Color32::DARK_GRAY),
    );
    painter.circle_filled(
        centre + offset,
        radius * 0.28,
        Color32::from_rgb(0, 60, 140),
    );
    if response.dragged() {
        let forward = -f64::from(offset.y / radius);
        let left = -f64::from(offset.x / radius);
        Some(Command::new(
            forward * limits.max_speed_mps,
            left * limits.max_turn_rate_radps,
        ))
    } else if response.drag_stopped() {
        Some(Command::STOP)
    } else {
        None
    }
}
