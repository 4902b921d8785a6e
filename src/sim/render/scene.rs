//! What a rendered frame shows: the chair (or none), the light, and what the field brings.

use super::sensor::ResponseCurve;
use crate::geometry::Pose;

/// A straight shadow edge on the site: world points with `normal . p > offset_m` are in shade.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShadowEdge {
    /// Direction (radians, world frame) of the edge's normal, pointing into the shade.
    pub normal_rad: f64,
    pub offset_m: f64,
    /// Fraction of the light that still reaches the shade (skylight).
    pub shade_fraction: f64,
    /// Width of the penumbra, metres.
    pub penumbra_m: f64,
}

/// A hand or strap lying on an armrest, over part of a fiducial.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Occluder {
    /// Which fiducial (index into `fiducials_chair_m`).
    pub fiducial: usize,
    /// Fraction of the fiducial's diameter covered, from its edge on the `from` side.
    pub covered_fraction: f64,
    /// The side of the fiducial the cover comes from, in the chair's frame.
    pub from: CoverSide,
    /// Height of the cover's top above the print, metres. A thick strap (2 cm) hides more of
    /// the print in the image than it covers, because the camera looks down at a slant; a
    /// hand or a sticker lying flat hides what it covers.
    pub top_above_print_m: f64,
}

/// Height of a strap's top above the print, metres.
pub const STRAP_TOP_M: f64 = 0.02;
/// Height of a flat cover's top (a hand, a sticker) above the print, metres.
pub const FLAT_COVER_TOP_M: f64 = 0.003;

impl Occluder {
    /// A 2 cm strap over the fiducial's front (the side towards the van).
    pub fn strap(fiducial: usize, covered_fraction: f64) -> Self {
        Self {
            fiducial,
            covered_fraction,
            from: CoverSide::Front,
            top_above_print_m: STRAP_TOP_M,
        }
    }

    /// A flat cover (a hand, a sticker) over the fiducial from `from`.
    pub fn flat(fiducial: usize, covered_fraction: f64, from: CoverSide) -> Self {
        Self {
            fiducial,
            covered_fraction,
            from,
            top_above_print_m: FLAT_COVER_TOP_M,
        }
    }
}

/// A side of a fiducial, in the chair's frame (x forward, y to the left).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, strum::EnumIter)]
pub enum CoverSide {
    Front,
    Back,
    Left,
    Right,
}

/// A printed ring (the site's design, scaled) lying on the ground: a look-alike for the matcher.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroundRing {
    pub xy_m: [f64; 2],
    pub scale: f64,
}

/// The chair's motion during the exposure, for motion blur: world-frame velocities.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Motion {
    pub speed_mps: f64,
    pub turn_rate_radps: f64,
    pub exposure_s: f64,
}

/// Everything that varies between rendered frames.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// The chair's pose, or `None` for an empty site.
    pub chair: Option<Pose>,
    /// Illuminance on the site, kilolux (5-95 daylight, below 2 dusk).
    pub lux_klux: f64,
    /// Seeds the sensor noise.
    pub seed: u64,
    pub shadow: Option<ShadowEdge>,
    pub motion: Option<Motion>,
    /// Defocus blur, the standard deviation of a Gaussian point spread, pixels (0: sharp).
    pub defocus_sigma_px: f64,
    /// Defocus blur as a round aperture makes it, the radius of the uniform disc a point is
    /// spread over, pixels (0: none; [`super::sensor::disc_blur`]).
    pub defocus_disc_radius_px: f64,
    /// How the camera encodes the linear signal (gamma, sRGB or linear).
    pub response: ResponseCurve,
    /// JPEG quality of an MJPEG camera (None: raw).
    pub jpeg_quality: Option<u8>,
    /// Vignetting strength in [0, 1]: the corner gain is `1 - s (1 - cos^4 a)`.
    pub vignetting: f64,
    /// Veiling glare in [0, 1] (haze, fog, a dirty or sunlit window in front of the lens): the
    /// share of each pixel's light that is a uniform veil instead of the scene, `(1 - h) L + h
    /// L_veil`. It lifts the blacks and flattens the print's contrast.
    pub haze: f64,
    /// Exposure relative to the camera's fixed nominal one (1): the collected light, so the
    /// signal and its shot noise, scale with it (an auto-exposure's choice, or a wrong setting).
    pub exposure_scale: f64,
    /// Analogue gain, times (1: none): it scales the signal and the sensor's noise alike.
    pub gain: f64,
    /// Share of the sensor's photosites stuck at white, the same ones in every frame
    /// ([`super::sensor::stick_pixels`]; 0: none).
    pub stuck_pixels: f64,
    pub occluder: Option<Occluder>,
    pub ground_rings: Vec<GroundRing>,
}

impl Scene {
    /// A chair at `pose` in `lux_klux` of light, with sensor noise and nothing else.
    pub fn chair_at(pose: Pose, lux_klux: f64, seed: u64) -> Self {
        Self {
            chair: Some(pose),
            lux_klux,
            seed,
            shadow: None,
            motion: None,
            defocus_sigma_px: 0.0,
            defocus_disc_radius_px: 0.0,
            response: ResponseCurve::Linear,
            jpeg_quality: None,
            vignetting: 0.0,
            haze: 0.0,
            exposure_scale: 1.0,
            gain: 1.0,
            stuck_pixels: 0.0,
            occluder: None,
            ground_rings: Vec::new(),
        }
    }

    /// The site with no chair.
    pub fn empty(lux_klux: f64, seed: u64) -> Self {
        Self {
            chair: None,
            ..Self::chair_at(Pose::default(), lux_klux, seed)
        }
    }
}
