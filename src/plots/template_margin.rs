//! The paper's Fig. 5 for our templates: per light level, the best true NID (the fiducials)
//! against the best false NID (anywhere else in the search window), for the design template
//! and the composite. The gap between a template's two curves is its margin.

use super::{Area, BLUE, DrawResult, ORANGE, PlotError, figure, prepare};
use crate::vision::composite::NidMargin;
use plotters::prelude::*;
use std::path::Path;

/// The composite's marks are drawn this share of the x range to the right of the design's.
const SIDE_BY_SIDE_FRACTION: f64 = 0.008;
/// The file the figure is written to.
pub const FIG5_PNG: &str = "template_margin.png";

/// One frame's measures: its light (kLux, or the frame's mean gray level when unknown) and
/// each template's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MarginPoint {
    pub light: f64,
    pub design: NidMargin,
    pub composite: Option<NidMargin>,
}

/// Writes `dir/template_margin.png`; `light_label` names the x axis.
pub fn write_fig5(points: &[MarginPoint], light_label: &str, dir: &Path) -> Result<(), PlotError> {
    prepare(dir)?;
    figure(dir, FIG5_PNG, |area| fig5(area, points, light_label))
}

fn fig5(area: &Area, points: &[MarginPoint], light_label: &str) -> DrawResult {
    let max_light = points.iter().map(|p| p.light).fold(1.0, f64::max) * 1.05;
    let max_nid = points
        .iter()
        .flat_map(|p| [Some(p.design), p.composite].into_iter().flatten())
        .map(|m| m.false_nid)
        .fold(1.0, f64::max)
        * 1.1;
    let mut chart = ChartBuilder::on(area)
        .caption(
            "True against false matches (the paper's Fig. 5)",
            ("sans-serif", 24),
        )
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..max_light, 0.0..max_nid)?;
    chart
        .configure_mesh()
        .x_desc(light_label)
        .y_desc("best NID (0 is a perfect match)")
        .label_style(("sans-serif", 16))
        .draw()?;
    // The composite's marks sit a little to the right of the design's, so that both show.
    let nudge = SIDE_BY_SIDE_FRACTION * max_light;
    let series = [
        (
            "design",
            BLUE,
            0.0,
            points.iter().map(|p| Some(p.design)).collect::<Vec<_>>(),
        ),
        (
            "composite",
            ORANGE,
            nudge,
            points.iter().map(|p| p.composite).collect(),
        ),
    ];
    for (name, colour, offset, measures) in series {
        let pairs: Vec<(f64, NidMargin)> = points
            .iter()
            .zip(measures)
            .filter_map(|(p, m)| m.map(|m| (p.light + offset, m)))
            .collect();
        if pairs.is_empty() {
            continue;
        }
        chart
            .draw_series(
                pairs
                    .iter()
                    .map(|(x, m)| Circle::new((*x, m.true_nid), 5, colour.filled())),
            )?
            .label(format!("{name}: true (fiducials)"))
            .legend(move |(x, y)| Circle::new((x + 10, y), 5, colour.filled()));
        chart
            .draw_series(
                pairs
                    .iter()
                    .map(|(x, m)| Cross::new((*x, m.false_nid), 6, colour.stroke_width(2))),
            )?
            .label(format!("{name}: false (best elsewhere)"))
            .legend(move |(x, y)| Cross::new((x + 10, y), 6, colour.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .border_style(BLACK)
        .background_style(WHITE)
        .label_font(("sans-serif", 16))
        .draw()?;
    Ok(())
}
