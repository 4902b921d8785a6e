//! `atrs diagnose --plot DIR`: the timeline of a sequence's measurements (scores and margin,
//! brightness and contrast, sharpness, exposure when known) and the table of its causes.

use super::{Area, BLUE, DrawResult, ORANGE, PlotError, figure, prepare};
use crate::diagnose::{Cause, Diagnosis};
use plotters::prelude::*;
use std::path::Path;

/// The files written.
pub const TIMELINE_PNG: &str = "timeline.png";
pub const CAUSES_MD: &str = "causes.md";
/// A third colour of the colour-blind-safe set (Okabe-Ito bluish green).
const GREEN: RGBColor = RGBColor(0, 158, 115);
/// Exposure and gain share the sharpness panel's 0-0.5 axis in these units: the loop's
/// longest exposure (10 ms) and largest gain (16x) sit at its middle.
const EXPOSURE_UNIT_S: f64 = 0.02;
const GAIN_UNIT: f64 = 32.0;

/// One frame of the timeline.
#[derive(Debug, Clone, PartialEq)]
pub struct TimelineFrame {
    pub name: String,
    pub found: bool,
    pub diagnosis: Diagnosis,
}

/// Writes `dir/timeline.png` and `dir/causes.md`.
pub fn write_diagnosis(frames: &[TimelineFrame], dir: &Path) -> Result<(), PlotError> {
    prepare(dir)?;
    figure(dir, TIMELINE_PNG, |area| timeline(area, frames))?;
    let path = dir.join(CAUSES_MD);
    std::fs::write(&path, causes_table(frames)).map_err(|cause| PlotError::Folder { path, cause })
}

/// The causes, most frequent first: frames, share, the first frame with it, its hint there.
pub fn causes_table(frames: &[TimelineFrame]) -> String {
    use strum::IntoEnumIterator;
    let mut rows: Vec<(Cause, usize, &TimelineFrame)> = Cause::iter()
        .filter_map(|cause| {
            let with: Vec<&TimelineFrame> = frames
                .iter()
                .filter(|f| f.diagnosis.cause == cause)
                .collect();
            with.first().map(|first| (cause, with.len(), *first))
        })
        .collect();
    rows.sort_by_key(|(_, count, _)| std::cmp::Reverse(*count));
    let mut text = String::from(
        "| cause | frames | share | first frame | hint there |\n|---|---|---|---|---|\n",
    );
    for (cause, count, first) in rows {
        text += &format!(
            "| {} | {count} | {:.1} % | {} | {} |\n",
            cause.code(),
            100.0 * count as f64 / frames.len().max(1) as f64,
            first.name,
            first.diagnosis.hint.replace('|', "/"),
        );
    }
    text
}

/// One series: its label, colour, marker and value per frame (`None`: not measured).
type Series<'a> = (&'a str, RGBColor, fn(&TimelineFrame) -> Option<f64>);

fn timeline(area: &Area, frames: &[TimelineFrame]) -> DrawResult {
    let panels = area.split_evenly((3, 1));
    let scores: [Series; 3] = [
        ("best ZNCC", BLUE, |f| f.diagnosis.metrics.best_zncc),
        ("second ZNCC", ORANGE, |f| f.diagnosis.metrics.second_zncc),
        ("margin", GREEN, |f| f.diagnosis.metrics.margin),
    ];
    panel(
        &panels[0],
        frames,
        "Scores (found frames: filled)",
        (-0.2, 1.0),
        &scores,
    )?;
    let light: [Series; 3] = [
        ("mean gray", BLUE, |f| Some(f.diagnosis.metrics.mean_dn)),
        ("fiducial contrast", ORANGE, |f| {
            f.diagnosis.metrics.fiducial_contrast_dn
        }),
        ("spread (2-98 %)", GREEN, |f| {
            Some(f.diagnosis.metrics.spread_dn)
        }),
    ];
    panel(
        &panels[1],
        frames,
        "Brightness and contrast (gray levels)",
        (0.0, 255.0),
        &light,
    )?;
    let optics: [Series; 3] = [
        ("sharpness", BLUE, |f| f.diagnosis.metrics.sharpness),
        ("exposure / 20 ms (when known)", ORANGE, |f| {
            f.diagnosis.metrics.exposure_s.map(|s| s / EXPOSURE_UNIT_S)
        }),
        ("gain / 32 (when known)", GREEN, |f| {
            f.diagnosis.metrics.gain.map(|g| g / GAIN_UNIT)
        }),
    ];
    panel(
        &panels[2],
        frames,
        "Sharpness and exposure",
        (0.0, 0.5),
        &optics,
    )
}

fn panel(
    area: &Area,
    frames: &[TimelineFrame],
    caption: &str,
    (low, high): (f64, f64),
    series: &[Series],
) -> DrawResult {
    let last = frames.len().max(2) as f64 - 1.0;
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 18))
        .margin(8)
        .x_label_area_size(28)
        .y_label_area_size(50)
        .build_cartesian_2d(0.0..last, low..high)?;
    chart
        .configure_mesh()
        .x_desc("frame")
        .label_style(("sans-serif", 13))
        .draw()?;
    for (index, (label, colour, value)) in series.iter().enumerate() {
        let points: Vec<(f64, f64, bool)> = frames
            .iter()
            .enumerate()
            .filter_map(|(i, f)| value(f).map(|v| (i as f64, v.clamp(low, high), f.found)))
            .collect();
        if points.is_empty() {
            continue;
        }
        let colour = *colour;
        chart
            .draw_series(LineSeries::new(
                points.iter().map(|&(x, y, _)| (x, y)),
                colour,
            ))?
            .label(*label)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 16, y)], colour));
        // Markers tell the series apart without colour (circle, triangle, cross), filled when
        // the frame was found.
        for &(x, y, found) in &points {
            let style = if found {
                colour.filled()
            } else {
                colour.stroke_width(1)
            };
            match index {
                0 => chart.plotting_area().draw(&Circle::new((x, y), 3, style))?,
                1 => chart
                    .plotting_area()
                    .draw(&TriangleMarker::new((x, y), 4, style))?,
                _ => chart.plotting_area().draw(&Cross::new((x, y), 3, style))?,
            }
        }
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 13))
        .draw()?;
    Ok(())
}
