//! `atrs render`: one frame of the simulated site to a PNG file, or to a JPEG file as an MJPEG
//! camera sends it.

use super::{CalibArg, bounds};
use crate::geometry::Pose;
use crate::sim::bump::CameraBump;
use crate::sim::render::{
    CoverSide, GroundRing, Motion, Occluder, Renderer, ResponseCurve, Scene, ShadowEdge,
};
use anyhow::Context;
use image::GrayImage;
use image::codecs::jpeg::JpegEncoder;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Exposure time assumed for motion blur, seconds.
const EXPOSURE_S: f64 = 1.0 / 60.0;

#[derive(Debug, clap::Args)]
pub struct RenderArgs {
    #[command(flatten)]
    calib: CalibArg,
    /// Chair pose X,Y,THETA (metres, radians), world frame.
    #[arg(long, value_parser = bounds::site_pose, value_name = "X,Y,THETA", allow_hyphen_values = true)]
    pose: Option<[f64; 3]>,
    /// Render the site with no chair.
    #[arg(long, conflicts_with = "pose")]
    no_chair: bool,
    /// Illuminance, kilolux (5-95 daylight, below 2 dusk; 0 to 150).
    #[arg(long, default_value_t = 30.0, value_parser = bounds::lux_klux)]
    lux: f64,
    /// Output PNG file; or a `.jpg`/`.jpeg` file, which needs `--jpeg` and holds the frame
    /// encoded once at that quality, as the camera sent it.
    #[arg(long)]
    out: PathBuf,
    /// Sensor-noise seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Chair speed during the exposure (m/s, -2 to 2), for motion blur.
    #[arg(long, default_value_t = 0.0, value_parser = bounds::speed_mps, allow_hyphen_values = true)]
    speed: f64,
    /// Defocus blur, the sigma of a Gaussian spread, pixels (0 to 20).
    #[arg(long, default_value_t = 0.0, value_parser = bounds::defocus_sigma_px)]
    defocus: f64,
    /// Defocus blur as a round aperture makes it: the radius of the disc each point is spread
    /// over, pixels (0 to 10; its sigma per axis is half the radius).
    #[arg(long, default_value_t = 0.0, value_parser = bounds::defocus_disc_radius_px)]
    defocus_disc: f64,
    /// The camera's response curve: linear, srgb or gamma:G (G 0.2 to 3).
    #[arg(long, default_value = "linear", value_parser = bounds::response_curve)]
    response: ResponseCurve,
    /// JPEG quality (an MJPEG camera's artefacts), 1 to 100.
    #[arg(long, value_parser = clap::value_parser!(u8).range(1..=100))]
    jpeg: Option<u8>,
    /// Vignetting strength, 0-1.
    #[arg(long, default_value_t = 0.0, value_parser = bounds::fraction)]
    vignetting: f64,
    /// Veiling glare, 0-1: the share of the light that is a uniform veil (haze, fog, a dirty
    /// window), which flattens the print's contrast.
    #[arg(long, default_value_t = 0.0, value_parser = bounds::fraction)]
    haze: f64,
    /// Exposure relative to the camera's nominal one (0.01 to 100): over 1 brightens the frame
    /// and clips the whites sooner.
    #[arg(long, default_value_t = 1.0, value_parser = bounds::exposure_scale)]
    exposure: f64,
    /// Share of the sensor's pixels stuck at white, 0-1 (the same ones in every frame, as a
    /// real sensor's defects).
    #[arg(long, default_value_t = 0.0, value_parser = bounds::fraction)]
    stuck_pixels: f64,
    /// Cover this fraction (0-1) of the left fiducial's diameter with a 2 cm strap (or, with
    /// --occlude-flat, a flat cover such as a hand).
    #[arg(long, value_parser = bounds::fraction)]
    occlude: Option<f64>,
    /// The side of the fiducial the cover comes from, in the chair's frame.
    #[arg(long, value_enum, default_value = "front", requires = "occlude")]
    occlude_from: CoverSide,
    /// The cover lies flat on the print (a hand, a sticker) instead of a 2 cm strap.
    #[arg(long, requires = "occlude")]
    occlude_flat: bool,
    /// A shadow edge across the site at this world x (shade towards +x), -20 to 20 m.
    #[arg(long, allow_hyphen_values = true, value_parser = bounds::site_coordinate_m)]
    shadow_x: Option<f64>,
    /// A ring look-alike on the ground at X,Y.
    #[arg(long, value_parser = bounds::site_point, value_name = "X,Y", allow_hyphen_values = true)]
    ring: Option<[f64; 2]>,
    /// Render through the camera knocked by PITCH,YAW degrees since it was calibrated (the
    /// calibration files stay as they are: what the drift check must catch).
    #[arg(long, value_parser = bounds::bump_deg, value_name = "PITCH,YAW", allow_hyphen_values = true)]
    bump: Option<[f64; 2]>,
    /// And its centre moved by X,Y,Z metres (world frame).
    #[arg(long, value_parser = bounds::bump_shift_m, value_name = "X,Y,Z", allow_hyphen_values = true)]
    bump_shift: Option<[f64; 3]>,
}

pub fn run(args: &RenderArgs) -> anyhow::Result<ExitCode> {
    let mut calib = args.calib.load()?;
    let [pitch_deg, yaw_deg] = args.bump.unwrap_or_default();
    let bump = CameraBump {
        shift_m: args.bump_shift.unwrap_or_default(),
        ..CameraBump::degrees(pitch_deg, yaw_deg)
    };
    calib.camera = bump.applied_to(&calib.camera);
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
        defocus_sigma_px: args.defocus,
        defocus_disc_radius_px: args.defocus_disc,
        response: args.response,
        jpeg_quality: args.jpeg,
        vignetting: args.vignetting,
        haze: args.haze,
        exposure_scale: args.exposure,
        stuck_pixels: args.stuck_pixels,
        occluder: args.occlude.map(|covered_fraction| {
            if args.occlude_flat {
                Occluder::flat(0, covered_fraction, args.occlude_from)
            } else {
                Occluder {
                    from: args.occlude_from,
                    ..Occluder::strap(0, covered_fraction)
                }
            }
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
    save_frame(&frame, &args.out, args.jpeg)?;
    Ok(ExitCode::SUCCESS)
}

/// Writes the frame by `out`'s extension. A JPEG file is encoded at the camera's own quality:
/// the frame has already been through the codec at it, so encoding it again at that quality
/// keeps its blocks' coefficients on the same lattice, where any other quality would compress it
/// twice, and the file would no longer show what the camera sent (the compression floor reads
/// that lattice, `vision::compression`).
fn save_frame(frame: &GrayImage, out: &Path, jpeg_quality: Option<u8>) -> anyhow::Result<()> {
    if image::ImageFormat::from_path(out).ok() != Some(image::ImageFormat::Jpeg) {
        return frame
            .save(out)
            .with_context(|| format!("cannot write {}", out.display()));
    }
    let quality = jpeg_quality.with_context(|| {
        format!(
            "--out {}: a JPEG file needs --jpeg QUALITY (the camera's), or write a PNG",
            out.display()
        )
    })?;
    let file =
        std::fs::File::create(out).with_context(|| format!("cannot write {}", out.display()))?;
    JpegEncoder::new_with_quality(std::io::BufWriter::new(file), quality)
        .encode_image(frame)
        .with_context(|| format!("cannot write {}", out.display()))
}
