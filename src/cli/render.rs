//! `atrs render`: one frame of the simulated site to a PNG file.

use super::{CalibArg, parse_numbers};
use crate::geometry::Pose;
use crate::sim::render::{GroundRing, Motion, Occluder, Renderer, Scene, ShadowEdge};
use anyhow::Context;
use std::path::PathBuf;
use std::process::ExitCode;

/// Exposure time assumed for motion blur, seconds.
const EXPOSURE_S: f64 = 1.0 / 60.0;

#[derive(Debug, clap::Args)]
pub struct RenderArgs {
    #[command(flatten)]
    calib: CalibArg,
    /// Chair pose X,Y,THETA (metres, radians), world frame.
    #[arg(long, value_parser = parse_numbers::<3>, value_name = "X,Y,THETA", allow_hyphen_values = true)]
    pose: Option<[f64; 3]>,
    /// Render the site with no chair.
    #[arg(long, conflicts_with = "pose")]
    no_chair: bool,
    /// Illuminance, kilolux (5-95 daylight, below 2 dusk).
    #[arg(long, default_value_t = 30.0)]
    lux: f64,
    /// Output PNG file.
    #[arg(long)]
    out: PathBuf,
    /// Sensor-noise seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Chair speed during the exposure (m/s), for motion blur.
    #[arg(long, default_value_t = 0.0)]
    speed: f64,
    /// Defocus blur radius, pixels.
    #[arg(long, default_value_t = 0)]
    defocus: usize,
    /// JPEG quality (an MJPEG camera's artefacts).
    #[arg(long)]
    jpeg: Option<u8>,
    /// Vignetting strength, 0-1.
    #[arg(long, default_value_t = 0.0)]
    vignetting: f64,
    /// Cover this fraction of the left fiducial with a strap.
    #[arg(long)]
    occlude: Option<f64>,
    /// A shadow edge across the site at this world x (shade towards +x).
    #[arg(long, allow_hyphen_values = true)]
    shadow_x: Option<f64>,
    /// A ring look-alike on the ground at X,Y.
    #[arg(long, value_parser = parse_numbers::<2>, value_name = "X,Y", allow_hyphen_values = true)]
    ring: Option<[f64; 2]>,
}

pub fn run(args: &RenderArgs) -> anyhow::Result<ExitCode> {
    let calib = args.calib.load()?;
    let renderer = Renderer::new(&calib);
    let chair = match (args.pose, args.no_chair) {
        (_, true) => None,
        (Some([x, y, theta]), false) => Some(Pose::new(x, y, theta)),
        (None, false) => Some(calib.site.handoff_pose),
    };
    let scene = Scene {
        chair,
        motion: (args.speed != 0.0).then_some(Motion {
            speed_mps: args.speed,
            turn_rate_radps: 0.0,
            exposure_s: EXPOSURE_S,
        }),
        defocus_px: args.defocus,
        jpeg_quality: args.jpeg,
        vignetting: args.vignetting,
        occluder: args.occlude.map(|covered_fraction| Occluder {
            fiducial: 0,
            covered_fraction,
        }),
        shadow: args.shadow_x.map(|offset_m| ShadowEdge {
            normal_rad: 0.0,
            offset_m,
            shade_fraction: 0.2,
            penumbra_m: 0.03,
        }),
        ground_rings: args
            .ring
            .map(|xy_m| GroundRing { xy_m, scale: 1.0 })
            .into_iter()
            .collect(),
        ..Scene::chair_at(Pose::default(), args.lux, args.seed)
    };
    let frame = renderer.render(&scene)?;
    frame
        .save(&args.out)
        .with_context(|| format!("cannot write {}", args.out.display()))?;
    Ok(ExitCode::SUCCESS)
}
