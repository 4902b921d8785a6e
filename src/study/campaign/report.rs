//! A campaign's shards and its report: what a shard document holds, the merge of all of them
//! (checked like any study's shards), the table per condition (reliability with its 95 %
//! interval, each verdict counted, failures by reason code, the slowest stop after a fault),
//! and the figures.

use super::run::{CampaignRecord, TrialVerdict};
use super::{CampaignFile, Condition};
use crate::calib::Calibration;
use crate::plots::{Area, DrawResult, PlotError, figure, prepare};
use crate::study::montecarlo::wilson_interval;
use crate::study::shard::{
    Shard, ShardError, ShardFile, StudyCommand, check_trials, parse_all, total_elapsed_s,
};
use plotters::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// What makes two campaign runs the same campaign.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CampaignStudy {
    pub command: StudyCommand,
    pub campaign: CampaignFile,
    pub camera_id: u32,
    pub site_id: u32,
    pub template_id: Option<u32>,
}

impl CampaignStudy {
    pub fn new(file: &CampaignFile, calib: &Calibration) -> Self {
        Self {
            command: StudyCommand::Campaign,
            campaign: file.clone(),
            camera_id: calib.camera.id(),
            site_id: calib.site.id(),
            template_id: calib.template.as_ref().map(|template| template.id()),
        }
    }
}

/// A campaign shard's document.
#[derive(Debug, Serialize, Deserialize)]
pub struct CampaignShard {
    pub campaign: String,
    /// Dockings in this shard.
    pub trials: usize,
    pub elapsed_s: f64,
    pub shard: Shard,
    pub study: CampaignStudy,
    /// Every docking of the shard, in trial order.
    pub records: Vec<CampaignRecord>,
}

/// One condition's results.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ConditionRow {
    pub condition: Condition,
    pub label: String,
    pub trials: usize,
    /// Docked and locked (before or after the fault).
    pub docked: usize,
    pub reliability: f64,
    pub ci95: [f64; 2],
    /// Dockings that ended as they must: docked, or stopped safely and in time.
    pub acceptable: usize,
    /// Each verdict's count.
    pub verdicts: BTreeMap<TrialVerdict, usize>,
    /// Failed dockings by reason code.
    pub failures: BTreeMap<String, usize>,
    /// The slowest stop after a fault's onset, seconds (`null` without one).
    pub worst_stop_after_fault_s: Option<f64>,
}

/// The merged campaign.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CampaignReport {
    pub campaign: String,
    pub trials: usize,
    pub seed: u64,
    /// The shards' summed host time, seconds.
    pub elapsed_s: f64,
    pub rows: Vec<ConditionRow>,
}

/// Merges all the shards of a campaign (checked by [`crate::study::shard::check_shards`]).
pub fn merge_campaign(files: &[ShardFile]) -> Result<CampaignReport, ShardError> {
    let shards: Vec<CampaignShard> = parse_all(files)?;
    // `parse_all` gives at least one shard.
    let file = &shards[0].study.campaign;
    let total = file.total_trials();
    for (file, shard) in files.iter().zip(&shards) {
        check_trials(file, shard.records.iter().map(|r| r.trial), total)?;
    }
    let mut records: Vec<&CampaignRecord> = shards.iter().flat_map(|s| &s.records).collect();
    records.sort_by_key(|record| record.trial);
    let rows = file
        .conditions()
        .iter()
        .enumerate()
        .map(|(index, condition)| {
            let mine = records.iter().filter(|record| record.condition == index);
            condition_row(condition, mine.copied())
        })
        .collect();
    Ok(CampaignReport {
        campaign: file.name.clone(),
        trials: total,
        seed: file.seed,
        elapsed_s: total_elapsed_s(files),
        rows,
    })
}

fn condition_row<'a>(
    condition: &Condition,
    records: impl Iterator<Item = &'a CampaignRecord>,
) -> ConditionRow {
    let mut row = ConditionRow {
        condition: *condition,
        label: condition.label(),
        trials: 0,
        docked: 0,
        reliability: 0.0,
        ci95: [0.0, 1.0],
        acceptable: 0,
        verdicts: BTreeMap::new(),
        failures: BTreeMap::new(),
        worst_stop_after_fault_s: None,
    };
    for record in records {
        row.trials += 1;
        row.docked += usize::from(record.verdict.is_docked());
        row.acceptable += usize::from(record.verdict.is_acceptable());
        *row.verdicts.entry(record.verdict).or_insert(0) += 1;
        if let Some(code) = &record.code {
            *row.failures.entry(code.clone()).or_insert(0) += 1;
        }
        if let Some(after_s) = record.stop_after_fault_s {
            let worst = row.worst_stop_after_fault_s.get_or_insert(after_s);
            *worst = worst.max(after_s);
        }
    }
    row.reliability = row.docked as f64 / row.trials.max(1) as f64;
    row.ci95 = wilson_interval(row.docked, row.trials);
    row
}

/// The report as a Markdown table (README, "Campaigns").
pub fn markdown(report: &CampaignReport) -> String {
    let mut text = format!(
        "Campaign `{}`: {} dockings, seed {}, {:.0} s of host time over its shards.\n\n",
        report.campaign, report.trials, report.seed, report.elapsed_s
    );
    text += "| # | condition | trials | docked | 95 % interval | safe stop in time | late stop | wrong-pose move | false dock | timeout | worst stop after fault | failures by code |\n";
    text += "|---|---|---|---|---|---|---|---|---|---|---|---|\n";
    for (index, row) in report.rows.iter().enumerate() {
        let count = |verdict| row.verdicts.get(&verdict).copied().unwrap_or(0);
        let failures: Vec<String> = row
            .failures
            .iter()
            .map(|(c, n)| format!("{c} {n}"))
            .collect();
        text += &format!(
            "| {index} | {} | {} | {:.1} % | {:.1}-{:.1} % | {} | {} | {} | {} | {} | {} | {} |\n",
            row.label,
            row.trials,
            100.0 * row.reliability,
            100.0 * row.ci95[0],
            100.0 * row.ci95[1],
            count(TrialVerdict::SafeStop),
            count(TrialVerdict::SafeStopLate),
            count(TrialVerdict::MovedOnWrongPose),
            count(TrialVerdict::FalselyDocked),
            count(TrialVerdict::Timeout),
            row.worst_stop_after_fault_s
                .map_or_else(|| "-".into(), |s| format!("{s:.2} s")),
            if failures.is_empty() {
                "-".into()
            } else {
                failures.join(", ")
            },
        );
    }
    text
}

/// Writes `report.json`, `report.md`, `reliability.png` and `outcomes.png` into `dir`.
pub fn write_report(report: &CampaignReport, dir: &Path) -> Result<(), PlotError> {
    prepare(dir)?;
    let save = |name: &str, text: String| {
        let path = dir.join(name);
        std::fs::write(&path, text).map_err(|cause| PlotError::Folder { path, cause })
    };
    save(
        "report.json",
        serde_json::to_string_pretty(report).unwrap_or_default(),
    )?;
    save("report.md", markdown(report))?;
    figure(dir, "reliability.png", |area| {
        reliability_figure(area, report)
    })?;
    figure(dir, "outcomes.png", |area| outcomes_figure(area, report))
}

type ConditionChart<'a, 'b> = ChartContext<
    'a,
    BitMapBackend<'b>,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// A chart with the conditions along x (by number, as report.md lists them) and a percentage
/// in `y_range` along y.
fn condition_chart<'a, 'b>(
    area: &'a Area<'b>,
    caption: &str,
    y_desc: &str,
    count: usize,
    y_range: std::ops::Range<f64>,
) -> Result<ConditionChart<'a, 'b>, Box<dyn std::error::Error + 'static>> {
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 24))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(-0.5..count as f64 - 0.5, y_range)?;
    chart
        .configure_mesh()
        .x_desc("condition (report.md lists them in order, from 0)")
        .y_desc(y_desc)
        .x_labels(count.min(20))
        .x_label_formatter(&|x| format!("{x:.0}"))
        .label_style(("sans-serif", 16))
        .draw()?;
    Ok(chart)
}

/// Docking reliability per condition with its 95 % interval (conditions along x, by number).
fn reliability_figure(area: &Area, report: &CampaignReport) -> DrawResult {
    let count = report.rows.len();
    let floor = report.rows.iter().map(|r| r.ci95[0]).fold(1.0, f64::min);
    let floor = (floor * 100.0 - 5.0).clamp(0.0, 95.0);
    let caption = "Docked per condition (95 % Wilson intervals)";
    let mut chart = condition_chart(area, caption, "docked (%)", count, floor..100.5)?;
    let colour = crate::plots::BLUE;
    chart.draw_series(report.rows.iter().enumerate().map(|(i, row)| {
        ErrorBar::new_vertical(
            i as f64,
            100.0 * row.ci95[0],
            100.0 * row.reliability,
            100.0 * row.ci95[1],
            colour.filled(),
            10,
        )
    }))?;
    chart.draw_series(
        report
            .rows
            .iter()
            .enumerate()
            .map(|(i, row)| Circle::new((i as f64, 100.0 * row.reliability), 5, colour.filled())),
    )?;
    Ok(())
}

/// Where the outcome figure's legend panel starts, and its lines, pixels.
const LEGEND_LEFT_PX: u32 = 700;
const LEGEND_TOP_PX: i32 = 60;
const LEGEND_LINE_PX: i32 = 24;

/// The verdicts per condition as stacked bars, each verdict its own colour and hatching-free
/// label in the legend (the table gives the same counts in words).
fn outcomes_figure(area: &Area, report: &CampaignReport) -> DrawResult {
    const VERDICTS: [(TrialVerdict, &str, RGBColor); 8] = [
        (TrialVerdict::Docked, "docked", RGBColor(0, 114, 178)),
        (
            TrialVerdict::DockedBeforeFault,
            "docked before the fault",
            RGBColor(86, 180, 233),
        ),
        (
            TrialVerdict::SafeStop,
            "safe stop in time",
            RGBColor(0, 158, 115),
        ),
        (
            TrialVerdict::Refused,
            "refused at the start",
            RGBColor(153, 153, 153),
        ),
        (
            TrialVerdict::SafeStopLate,
            "late stop",
            RGBColor(240, 228, 66),
        ),
        (TrialVerdict::Timeout, "timeout", RGBColor(230, 159, 0)),
        (
            TrialVerdict::FalselyDocked,
            "false dock",
            RGBColor(204, 121, 167),
        ),
        (
            TrialVerdict::MovedOnWrongPose,
            "moved on a wrong pose",
            RGBColor(213, 94, 0),
        ),
    ];
    let count = report.rows.len();
    let caption = "How each docking ended, per condition";
    // The bars fill their column to 100 %: the legend gets its own panel on the right.
    let (plot, legend) = area.split_horizontally(LEGEND_LEFT_PX);
    let mut chart = condition_chart(&plot, caption, "dockings (%)", count, 0.0..100.0)?;
    let mut base = vec![0.0; count];
    for (verdict, _, colour) in VERDICTS {
        let bars: Vec<_> = report
            .rows
            .iter()
            .enumerate()
            .map(|(i, row)| {
                let share = 100.0 * row.verdicts.get(&verdict).copied().unwrap_or(0) as f64
                    / row.trials.max(1) as f64;
                let bottom = base[i];
                base[i] += share;
                Rectangle::new(
                    [(i as f64 - 0.35, bottom), (i as f64 + 0.35, bottom + share)],
                    colour.filled(),
                )
            })
            .collect();
        chart.draw_series(bars)?;
    }
    for (line, (_, name, colour)) in VERDICTS.iter().rev().enumerate() {
        let y = LEGEND_TOP_PX + LEGEND_LINE_PX * line as i32;
        legend.draw(&Rectangle::new([(10, y), (26, y + 16)], colour.filled()))?;
        legend.draw(&Text::new(*name, (34, y), ("sans-serif", 15)))?;
    }
    Ok(())
}
