//! The study's figures as PNG ([`crate::plots`]): reliability against kp with 95 % intervals
//! (the paper's Fig. 10), start poses by outcome (Fig. 9) and sample trajectories. Outcomes differ by marker shape as well as colour.

use super::{ControllerKind, RecoveryKind, Row, StudyConfig, TrialOutcome, run_trial};
use crate::plots::{Area, DrawResult, PlotError, figure, prepare};
use plotters::prelude::*;
use std::path::Path;

/// Trials drawn in the start-pose figure and trajectories drawn in the paths figure.
const STARTS_SHOWN: usize = 3000;
const PATHS_SHOWN: usize = 40;
/// With curves, this many of the drawn starts that recovered are drawn again as the paper's turn
/// on the spot would drive them, so the figure compares both kinds of recovery.
const SPOT_TURN_PATHS_SHOWN: usize = 6;
/// The gain whose starts and paths are drawn is the swept one closest to the paper's.
const PAPER_KP: f64 = 0.5;
const SUCCESS_COLOUR: RGBColor = crate::plots::BLUE;
const FAILURE_COLOUR: RGBColor = crate::plots::ORANGE;
/// Okabe-Ito bluish green: distinct from both under the common colour blindnesses.
const SPOT_TURN_COLOUR: RGBColor = RGBColor(0, 158, 115);

/// Writes `reliability_vs_kp.png`, `start_poses.png` and `trajectories.png` into `dir`.
pub fn write_plots(config: &StudyConfig, rows: &[Row], dir: &Path) -> Result<(), PlotError> {
    prepare(dir)?;
    let Some(row) = (0..rows.len()).min_by(|a, b| {
        (rows[*a].kp - PAPER_KP)
            .abs()
            .total_cmp(&(rows[*b].kp - PAPER_KP).abs())
    }) else {
        return Ok(());
    };
    figure(dir, "reliability_vs_kp.png", |area| {
        reliability_figure(area, rows)
    })?;
    let trials: Vec<_> = (0..STARTS_SHOWN.min(config.trials))
        .map(|t| run_trial(config, row, t, t < PATHS_SHOWN))
        .collect();
    let title = format!(
        "{:?} kp = {:.2}, kd = {:.2}",
        rows[row].controller, rows[row].kp, rows[row].kd
    )
    .to_lowercase();
    figure(dir, "start_poses.png", |area| {
        starts_figure(area, &trials, &title)
    })?;
    let mut shown: Vec<_> = trials[..PATHS_SHOWN.min(trials.len())].to_vec();
    if config.controller == ControllerKind::Hybrid && config.recovery == RecoveryKind::Curve {
        let on_the_spot = StudyConfig {
            recovery: RecoveryKind::Spot,
            ..config.clone()
        };
        let recovered: Vec<usize> = (0..shown.len())
            .filter(|t| shown[*t].recovered)
            .take(SPOT_TURN_PATHS_SHOWN)
            .collect();
        shown.extend(
            recovered
                .into_iter()
                .map(|t| run_trial(&on_the_spot, row, t, true)),
        );
    }
    figure(dir, "trajectories.png", |area| {
        paths_figure(area, &shown, &title)
    })
}

fn reliability_figure(area: &Area, rows: &[Row]) -> DrawResult {
    let max_kp = rows.iter().map(|r| r.kp).fold(0.0, f64::max) + 0.1;
    let min_reliability = rows.iter().map(|r| r.ci95[0]).fold(1.0, f64::min);
    let floor = (min_reliability * 100.0 - 5.0).clamp(0.0, 95.0);
    let mut chart = ChartBuilder::on(area)
        .caption(
            "Docking reliability against kp (95 % Wilson intervals)",
            ("sans-serif", 24),
        )
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..max_kp, floor..100.5)?;
    chart
        .configure_mesh()
        .x_desc("kp")
        .y_desc("success (%)")
        .label_style(("sans-serif", 16))
        .draw()?;
    let points: Vec<(f64, f64)> = rows.iter().map(|r| (r.kp, 100.0 * r.reliability)).collect();
    chart
        .draw_series(LineSeries::new(
            points.clone(),
            SUCCESS_COLOUR.stroke_width(2),
        ))?
        .label(format!("{:?}", rows[0].controller).to_lowercase())
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], SUCCESS_COLOUR));
    chart.draw_series(rows.iter().map(|r| {
        ErrorBar::new_vertical(
            r.kp,
            100.0 * r.ci95[0],
            100.0 * r.reliability,
            100.0 * r.ci95[1],
            SUCCESS_COLOUR.filled(),
            8,
        )
    }))?;
    chart.draw_series(
        points
            .iter()
            .map(|p| Circle::new(*p, 4, SUCCESS_COLOUR.filled())),
    )?;
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .border_style(BLACK)
        .background_style(WHITE)
        .label_font(("sans-serif", 16))
        .draw()?;
    Ok(())
}

fn starts_figure(area: &Area, trials: &[super::TrialResult], title: &str) -> DrawResult {
    let mut chart = ChartBuilder::on(area)
        .caption(
            format!("Start poses by outcome, {title}"),
            ("sans-serif", 24),
        )
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(-2.4..-1.2, -0.55..0.55)?;
    chart
        .configure_mesh()
        .x_desc("start x (m)")
        .y_desc("start y (m)")
        .label_style(("sans-serif", 16))
        .draw()?;
    let (ok, failed): (Vec<_>, Vec<_>) = trials
        .iter()
        .partition(|t| t.outcome == TrialOutcome::Success);
    chart
        .draw_series(
            ok.iter()
                .map(|t| Circle::new((t.start.x_m, t.start.y_m), 2, SUCCESS_COLOUR.filled())),
        )?
        .label(format!("docked ({})", ok.len()))
        .legend(|(x, y)| Circle::new((x + 10, y), 4, SUCCESS_COLOUR.filled()));
    chart
        .draw_series(failed.iter().map(|t| {
            Cross::new(
                (t.start.x_m, t.start.y_m),
                4,
                FAILURE_COLOUR.stroke_width(2),
            )
        }))?
        .label(format!("missed ({})", failed.len()))
        .legend(|(x, y)| Cross::new((x + 10, y), 5, FAILURE_COLOUR.stroke_width(2)));
    chart
        .configure_series_labels()
        .border_style(BLACK)
        .background_style(WHITE)
        .label_font(("sans-serif", 16))
        .draw()?;
    Ok(())
}

fn paths_figure(area: &Area, trials: &[super::TrialResult], title: &str) -> DrawResult {
    let mut chart = ChartBuilder::on(area)
        .caption(format!("Sample trajectories, {title}"), ("sans-serif", 24))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(-2.7..0.1, -1.0..1.0)?;
    chart
        .configure_mesh()
        .x_desc("x (m)")
        .y_desc("y (m)")
        .label_style(("sans-serif", 16))
        .draw()?;
    for trial in trials {
        let points: Vec<(f64, f64)> = trial.path.iter().map(|p| (p.x_m, p.y_m)).collect();
        let style = if trial.outcome != TrialOutcome::Success {
            FAILURE_COLOUR.stroke_width(3)
        } else if trial.turned_on_the_spot {
            SPOT_TURN_COLOUR.stroke_width(2)
        } else {
            SUCCESS_COLOUR.stroke_width(1)
        };
        chart.draw_series(LineSeries::new(points, style))?;
    }
    // The dock tolerance at x = 0.
    chart
        .draw_series(LineSeries::new(
            [(0.0, -0.04), (0.0, 0.04)],
            BLACK.stroke_width(4),
        ))?
        .label("dock: |y| <= 4 cm")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLACK.stroke_width(4)));
    let kinds = [
        (SUCCESS_COLOUR, 1, "docked (thin)"),
        (
            SPOT_TURN_COLOUR,
            2,
            "docked, turned on the spot (medium): with curves, 6 of the same starts",
        ),
        (FAILURE_COLOUR, 3, "missed (thick)"),
    ];
    for (colour, width, label) in kinds {
        // An empty series, drawn only for its legend entry.
        chart
            .draw_series(std::iter::empty::<PathElement<(f64, f64)>>())?
            .label(label)
            .legend(move |(x, y)| {
                PathElement::new([(x, y), (x + 20, y)], colour.stroke_width(width))
            });
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerLeft)
        .border_style(BLACK)
        .background_style(WHITE)
        .label_font(("sans-serif", 16))
        .draw()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calib::Calibration;
    use crate::study::montecarlo::{ControllerKind, Gains, run_study};

    #[test]
    fn the_three_figures_are_written_as_png() {
        let mut config = StudyConfig::paper(&Calibration::nominal().unwrap().site);
        config.trials = 200;
        config.controller = ControllerKind::Hybrid;
        config.gains = vec![Gains { kp: 0.5, kd: 1.41 }, Gains { kp: 1.0, kd: 2.0 }];
        let rows = run_study(&config, &|_| {});
        let scratch = tempfile::tempdir().unwrap();
        let dir = scratch.path();
        write_plots(&config, &rows, dir).unwrap();
        for name in [
            "reliability_vs_kp.png",
            "start_poses.png",
            "trajectories.png",
        ] {
            let image = image::open(dir.join(name)).unwrap().to_rgb8();
            assert_eq!(image.dimensions(), crate::plots::FIGURE_PX);
            assert!(
                image
                    .pixels()
                    .any(|p| p.0 == [SUCCESS_COLOUR.0, SUCCESS_COLOUR.1, SUCCESS_COLOUR.2]),
                "{name} shows data"
            );
        }
        let paths = image::open(dir.join("trajectories.png")).unwrap().to_rgb8();
        let spot = [SPOT_TURN_COLOUR.0, SPOT_TURN_COLOUR.1, SPOT_TURN_COLOUR.2];
        assert!(
            paths.pixels().filter(|p| p.0 == spot).count() > 200,
            "the curves are compared with the turn on the spot"
        );
    }
}
