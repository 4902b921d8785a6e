//! `atrs template build` and `atrs template evaluate`: the composite template from frames of
//! the site across the day's light, kept beside the calibration, and the paper's Fig. 5 for it
//! against the design template.

use super::CalibArg;
use super::output::{emit, file_name};
use super::vision_cmds::{each_readable_frame, read_frame};
use crate::calib::{Calibration, TEMPLATE_JSON};
use crate::plots::template_margin::{FIG5_PNG, MarginPoint, write_fig5};
use crate::vision::composite::{CompositeBuilder, NidMargin, nid_margin};
use crate::vision::template::Template;
use crate::vision::{SearchPrior, Vision};
use anyhow::Context;
use indicatif::ProgressBar;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::SystemTime;

#[derive(Debug, clap::Args)]
pub struct TemplateArgs {
    #[command(subcommand)]
    step: TemplateStep,
}

#[derive(Debug, clap::Subcommand)]
enum TemplateStep {
    /// Build the composite template from frames of the chair at the handoff site (across the
    /// day's light) and keep it as CALIB/template.json, which the vision then matches.
    Build(FramesArgs),
    /// The paper's Fig. 5: per frame, the best true and false NID and the margin, for the design
    /// template and the calibration's composite. One JSON line per frame.
    Evaluate(EvaluateArgs),
}

#[derive(Debug, clap::Args)]
struct FramesArgs {
    #[command(flatten)]
    calib: CalibArg,
    /// Frames (PNG or JPEG); a name holding e.g. `20klux` gives the frame's light level.
    #[arg(required = true)]
    frames: Vec<PathBuf>,
}

#[derive(Debug, clap::Args)]
struct EvaluateArgs {
    #[command(flatten)]
    frames: FramesArgs,
    /// Also draw the figure into this folder (template_margin.png).
    #[arg(long)]
    plot: Option<PathBuf>,
}

pub fn run(args: &TemplateArgs) -> anyhow::Result<ExitCode> {
    match &args.step {
        TemplateStep::Build(args) => build(args),
        TemplateStep::Evaluate(args) => evaluate(args),
    }
}

/// The calibration without its composite: the design template's vision.
fn design_only(calib: &Calibration) -> Calibration {
    Calibration {
        template: None,
        ..calib.clone()
    }
}

fn build(args: &FramesArgs) -> anyhow::Result<ExitCode> {
    let calib = args.calib.load()?;
    let mut vision = Vision::new(&design_only(&calib));
    let (width, height) = (calib.camera.image_width, calib.camera.image_height);
    let mut builder = CompositeBuilder::default();
    let progress = ProgressBar::new(args.frames.len() as u64);
    for path in &args.frames {
        let frame = read_frame(path, width, height)?;
        if !builder.add_frame(&mut vision, &frame)? {
            progress.suspend(|| eprintln!("{}: no chair found, left out", path.display()));
        }
        progress.inc(1);
    }
    progress.finish_and_clear();
    let views = vision.views();
    let composite = builder
        .build(
            views.fine_grid().metres_per_px,
            views.coarse_grid().metres_per_px,
            SystemTime::now(),
        )
        .with_context(|| format!("no composite from {} frames", args.frames.len()))?;
    let dir = &args.calib.calib;
    composite.save(dir, SystemTime::now())?;
    println!(
        "template {:08x}: the sharpest {} of {} crops ({} frames without a chair) in {}",
        composite.id(),
        composite.crops,
        builder.crops(),
        builder.frames_missed,
        dir.join(TEMPLATE_JSON).display()
    );
    Ok(ExitCode::SUCCESS)
}

/// One JSON line of `atrs template evaluate`.
#[derive(Debug, Serialize)]
struct MarginLine<'a> {
    frame: &'a str,
    found: bool,
    lux_klux: Option<f64>,
    mean_dn: f64,
    design: Option<NidMargin>,
    composite: Option<NidMargin>,
    #[serde(skip_serializing_if = "Option::is_none")]
    template_id: Option<String>,
}

fn evaluate(args: &EvaluateArgs) -> anyhow::Result<ExitCode> {
    let calib = args.frames.calib.load()?;
    let mut vision = Vision::new(&design_only(&calib));
    let views = vision.views().clone();
    let composite = calib
        .template
        .as_deref()
        .map(|t| Template::from_gray(t.fine.side_px, t.fine.values.clone()))
        .transpose()
        .context("the calibration's composite template")?;
    if composite.is_none() {
        eprintln!("no {TEMPLATE_JSON} in the calibration: only the design template is measured");
    }
    let window = vision.search_window(SearchPrior::Handoff);
    let radius_m = calib.site.fiducial_radius_m();
    let (width, height) = (calib.camera.image_width, calib.camera.image_height);
    let mut points = Vec::new();
    let status = each_readable_frame(&args.frames.frames, (width, height), |path, frame| {
        let name = file_name(path);
        let mean_dn = frame.iter().map(|v| f64::from(*v)).sum::<f64>() / frame.len().max(1) as f64;
        let mut line = MarginLine {
            frame: &name,
            found: false,
            lux_klux: lux_in_name(path),
            mean_dn: (mean_dn * 10.0).round() / 10.0,
            design: None,
            composite: None,
            template_id: calib.template.as_ref().map(|t| format!("{:08x}", t.id())),
        };
        if let Ok(found) = vision.locate(&frame, SearchPrior::Handoff)? {
            let fiducials = found.fiducials.map(|f| [f.x_m, f.y_m]);
            let measure = |t: &Template| nid_margin(&views, &frame, t, window, fiducials, radius_m);
            let design = measure(&views.fine_template);
            line.found = true;
            line.design = Some(design);
            line.composite = composite.as_ref().map(measure);
            points.push(MarginPoint {
                light: line.lux_klux.unwrap_or(mean_dn),
                design,
                composite: line.composite,
            });
        }
        emit(&line)
    })?;
    print_summary(&points);
    if let Some(dir) = &args.plot {
        let all_named = args.frames.frames.iter().all(|p| lux_in_name(p).is_some());
        let label = if all_named {
            "light (kLux)"
        } else {
            "frame brightness (mean gray level)"
        };
        write_fig5(&points, label, dir)?;
        eprintln!("wrote {}", dir.join(FIG5_PNG).display());
    }
    Ok(status)
}

/// The mean margins per light level, on stderr (stdout holds the JSON lines).
fn print_summary(points: &[MarginPoint]) {
    let mut lights: Vec<f64> = points.iter().map(|p| p.light).collect();
    lights.sort_by(f64::total_cmp);
    lights.dedup();
    for light in lights {
        let at: Vec<&MarginPoint> = points.iter().filter(|p| p.light == light).collect();
        let mean = |margins: Vec<f64>| margins.iter().sum::<f64>() / margins.len().max(1) as f64;
        let design = mean(at.iter().map(|p| p.design.margin_nid).collect());
        let composite: Vec<f64> = at
            .iter()
            .filter_map(|p| p.composite)
            .map(|m| m.margin_nid)
            .collect();
        let composite = match composite.is_empty() {
            true => "no composite".to_owned(),
            false => format!("composite {:.0}", mean(composite)),
        };
        eprintln!(
            "light {light}: mean margin (NID) design {design:.0}, {composite} over {} frames",
            at.len()
        );
    }
}

/// The light level a file name states, as in `frame_20klux_3.png` or `0.5kLux.png`.
fn lux_in_name(path: &Path) -> Option<f64> {
    let name = file_name(path).to_ascii_lowercase();
    let end = name.find("klux")?;
    let digits = name[..end]
        .char_indices()
        .rev()
        .take_while(|(_, c)| c.is_ascii_digit() || *c == '.')
        .last()
        .map(|(i, _)| i)?;
    name[digits..end].parse().ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_light_level_is_read_from_a_file_name() {
        assert_eq!(lux_in_name(Path::new("a/frame_20klux_3.png")), Some(20.0));
        assert_eq!(lux_in_name(Path::new("0.5kLux.png")), Some(0.5));
        assert_eq!(lux_in_name(Path::new("frame.png")), None);
        assert_eq!(lux_in_name(Path::new("klux.png")), None);
    }
}
