//! A high-contrast light theme readable in sunlight, large type, and touch targets of at least
//! 48 px.

use egui::{Color32, FontFamily, FontId, Stroke, TextStyle, Vec2, Visuals};

/// The smallest side of anything touchable, points.
pub const TOUCH_TARGET_PX: f32 = 48.0;
/// Size of the main buttons (modes, lift), points: three fit across the controls panel.
pub const BIG_BUTTON: Vec2 = Vec2::new(124.0, 64.0);
/// Width of the controls panel, points.
pub const CONTROLS_WIDTH: f32 = 430.0;
/// The STOP button, points.
pub const STOP_BUTTON: Vec2 = Vec2::new(220.0, 96.0);
pub const STOP_RED: Color32 = Color32::from_rgb(190, 0, 0);
/// Overlay colours (each overlay also differs in shape or line style).
pub const FOUND: Color32 = Color32::from_rgb(0, 90, 200);
pub const SEARCH: Color32 = Color32::from_rgb(200, 120, 0);
pub const PATH: Color32 = Color32::from_rgb(0, 140, 60);
pub const TRUTH: Color32 = Color32::from_rgb(160, 0, 160);

pub fn apply(ctx: &egui::Context) {
    let mut visuals = Visuals::light();
    visuals.override_text_color = Some(Color32::BLACK);
    visuals.panel_fill = Color32::WHITE;
    // The unfilled part of progress and coverage bars, visible against the white panels.
    visuals.extreme_bg_color = Color32::from_gray(220);
    visuals.window_fill = Color32::WHITE;
    visuals.widgets.inactive.bg_stroke = Stroke::new(2.0, Color32::BLACK);
    visuals.widgets.hovered.bg_stroke = Stroke::new(3.0, Color32::BLACK);
    ctx.set_visuals(visuals);
    ctx.global_style_mut(|style| {
        style.text_styles = [
            (
                TextStyle::Heading,
                FontId::new(28.0, FontFamily::Proportional),
            ),
            (TextStyle::Body, FontId::new(20.0, FontFamily::Proportional)),
            (
                TextStyle::Button,
                FontId::new(22.0, FontFamily::Proportional),
            ),
            (
                TextStyle::Small,
                FontId::new(16.0, FontFamily::Proportional),
            ),
            (
                TextStyle::Monospace,
                FontId::new(18.0, FontFamily::Monospace),
            ),
        ]
        .into();
        style.spacing.interact_size = Vec2::splat(TOUCH_TARGET_PX);
        style.spacing.item_spacing = Vec2::new(10.0, 10.0);
        style.spacing.button_padding = Vec2::new(14.0, 10.0);
        style.spacing.slider_width = 220.0;
    });
}
