//! The timeline of a diagnosed recording (egui_plot): the scores (best and second ZNCC,
//! margin; found and not-found frames as a row of circles and crosses) over the picture (mean,
//! fiducial contrast, spread, clipped share), sharing one time axis, the cursor a vertical
//! line. Series differ by line style and marker as well as colour, and each plot's key is a
//! line of text above it. A tap or a drag on either
//! plot moves the cursor to the nearest frame.

use crate::diagnose::review::ReviewedFrame;
use crate::ui::theme;
use egui::{Color32, Ui};
use egui_plot::{Line, LineStyle, MarkerShape, Plot, PlotUi, Points, VLine};

/// Where the found / not-found row sits above the scores.
const FOUND_ROW: f64 = 1.08;
/// The Okabe-Ito bluish green (colour-blind safe beside the theme's blue and orange).
const GREEN: Color32 = Color32::from_rgb(0, 158, 115);

/// One plotted measure of a frame.
struct Series {
    name: &'static str,
    color: Color32,
    style: LineStyle,
    value: fn(&ReviewedFrame) -> Option<f64>,
}

const SCORES: [Series; 3] = [
    Series {
        name: "best ZNCC",
        color: theme::FOUND,
        style: LineStyle::Solid,
        value: |f| f.diagnosis.metrics.best_zncc,
    },
    Series {
        name: "second ZNCC",
        color: theme::SEARCH,
        style: LineStyle::Dashed { length: 10.0 },
        value: |f| f.diagnosis.metrics.second_zncc,
    },
    Series {
        name: "margin",
        color: GREEN,
        style: LineStyle::Dotted { spacing: 6.0 },
        value: |f| f.diagnosis.metrics.margin,
    },
];

const PICTURE: [Series; 4] = [
    Series {
        name: "mean (gray level)",
        color: Color32::BLACK,
        style: LineStyle::Solid,
        value: |f| Some(f.diagnosis.metrics.mean_dn),
    },
    Series {
        name: "fiducial contrast",
        color: theme::FOUND,
        style: LineStyle::Dashed { length: 10.0 },
        value: |f| f.diagnosis.metrics.fiducial_contrast_dn,
    },
    Series {
        name: "spread 2-98 %",
        color: GREEN,
        style: LineStyle::Dotted { spacing: 6.0 },
        value: |f| Some(f.diagnosis.metrics.spread_dn),
    },
    Series {
        name: "clipped (%)",
        color: theme::STOP_RED,
        style: LineStyle::Dashed { length: 4.0 },
        value: |f| Some(100.0 * f.diagnosis.metrics.saturated_fraction),
    },
];

/// Draws both plots, `height` points each; returns the frame the engineer moved the cursor to.
pub fn show(ui: &mut Ui, frames: &[ReviewedFrame], cursor: usize, height: f32) -> Option<usize> {
    let cursor_s = frames.get(cursor).map(|f| f.time_s);
    let axis = egui::Id::unique("diagnosis-time");
    let mut moved = None;
    let plots: [(&str, &str, &[Series], bool); 2] = [
        ("diagnosis-scores", "Scores", &SCORES, true),
        ("diagnosis-picture", "Picture", &PICTURE, false),
    ];
    for (id, title, series, with_found_row) in plots {
        // The key in words (no legend over the data; a screen reader reads it).
        ui.label(egui::RichText::new(key(title, series, with_found_row)).small());
        let response = Plot::new(id)
            .height(height)
            .link_axis(axis, [true, false])
            .allow_drag(false)
            .allow_zoom(false)
            .allow_scroll(false)
            .allow_boxed_zoom(false)
            .y_axis_min_width(48.0)
            .show(ui, |plot| {
                for s in series {
                    draw_series(plot, frames, s);
                }
                if with_found_row {
                    draw_found_row(plot, frames);
                }
                if let Some(x) = cursor_s {
                    // Unnamed: the cursor is not a series, so it stays out of the legend.
                    plot.vline(VLine::new("", x).color(Color32::BLACK).width(2.0));
                }
                let touched = plot.response().clicked() || plot.response().dragged();
                plot.pointer_coordinate().filter(|_| touched).map(|p| p.x)
            });
        if let Some(x_s) = response.inner {
            moved = nearest_frame(frames, x_s);
        }
    }
    moved
}

/// "Scores: best ZNCC (solid), second ZNCC (dashed), ..."
fn key(title: &str, series: &[Series], with_found_row: bool) -> String {
    let mut parts: Vec<String> = series
        .iter()
        .map(|s| format!("{} ({})", s.name, style_name(s.style)))
        .collect();
    if with_found_row {
        parts.push("found: dots, not found: crosses, along the top".to_owned());
    }
    format!("{title}: {}", parts.join(", "))
}

fn style_name(style: LineStyle) -> &'static str {
    match style {
        LineStyle::Solid => "solid",
        LineStyle::Dashed { length } if length < 6.0 => "short dashes",
        LineStyle::Dashed { .. } => "dashed",
        LineStyle::Dotted { .. } => "dotted",
    }
}

/// The series as lines over its runs of measured frames (a gap where it was not measured).
fn draw_series(plot: &mut PlotUi, frames: &[ReviewedFrame], series: &Series) {
    let mut runs: Vec<Vec<[f64; 2]>> = vec![Vec::new()];
    for frame in frames {
        match (series.value)(frame) {
            Some(y) if y.is_finite() => {
                if let Some(run) = runs.last_mut() {
                    run.push([frame.time_s, y]);
                }
            }
            _ => runs.push(Vec::new()),
        }
    }
    for (k, run) in runs.into_iter().filter(|r| !r.is_empty()).enumerate() {
        plot.line(
            Line::new(series.name, run)
                .id((series.name, k))
                .color(series.color)
                .style(series.style)
                .width(2.0),
        );
    }
}

/// Found frames as filled circles, not-found ones as crosses, in a row above the scores.
fn draw_found_row(plot: &mut PlotUi, frames: &[ReviewedFrame]) {
    let row = |found: bool| -> Vec<[f64; 2]> {
        frames
            .iter()
            .filter(|f| f.outcome.is_ok() == found)
            .map(|f| [f.time_s, FOUND_ROW])
            .collect()
    };
    plot.points(
        Points::new("found", row(true))
            .shape(MarkerShape::Circle)
            .filled(true)
            .radius(3.0)
            .color(theme::FOUND),
    );
    plot.points(
        Points::new("not found", row(false))
            .shape(MarkerShape::Cross)
            .radius(4.0)
            .color(theme::STOP_RED),
    );
}

/// The frame whose time is nearest `time_s`.
pub fn nearest_frame(frames: &[ReviewedFrame], time_s: f64) -> Option<usize> {
    frames
        .iter()
        .enumerate()
        .min_by(|(_, a), (_, b)| {
            (a.time_s - time_s)
                .abs()
                .total_cmp(&(b.time_s - time_s).abs())
        })
        .map(|(i, _)| i)
}
