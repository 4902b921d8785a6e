//! What a frame looks like where the vision searched: brightness, clipping, spread, noise and
//! edge sharpness, measured on the image pixels that see the search window (the rest of the
//! frame, sky and vehicle, says nothing about the fiducials).

use crate::camera::CameraModel;
use crate::vision::search::WorldRect;
use image::GrayImage;
use serde::Serialize;

/// Gray level from which a pixel counts as clipped (a saturated sensor reads 255; JPEG rounding
/// and a response curve's knee leave it a few levels under).
pub const SATURATED_DN: u8 = 250;
/// The low and high percentiles of the spread: robust to a few hot or dead pixels.
const SPREAD_PERCENTILES: [f64; 2] = [0.02, 0.98];
/// Points projected along each side of the window's outline (lens distortion bows them).
const OUTLINE_SAMPLES: usize = 8;
/// Half the run of pixels across an edge over which its height is measured: 6 covers 2 sigma
/// of a 3 px blur on each side.
const EDGE_HALF_RUN_PX: usize = 6;
/// An edge counts for sharpness when its height is this many noise sigmas (weaker ones are
/// mostly noise, whose steps look sharp).
const EDGE_MIN_NOISE_SIGMAS: f64 = 8.0;
/// ... and at least this many gray levels.
const EDGE_MIN_HEIGHT_DN: f64 = 6.0;
/// The sharpness is this percentile of the edges' ratios: the sharpest edges in view show the
/// optics, the median shows how smooth the scene's texture happens to be.
const SHARPEST_EDGES_PERCENTILE: f64 = 0.9;
/// Edges whose steepest step is under this share of their height are not counted: blurs beyond
/// 6 px (ratio 0.065), and the noise bumps on the flanks of strong edges.
const MIN_EDGE_RATIO: f32 = 0.06;
/// Edge pixels are looked for on every this many rows and columns: the percentile of a quarter
/// of them is the same statistic at a quarter of the cost (`atrs diagnose` must cost little
/// more than `atrs track`).
const EDGE_SAMPLE_STRIDE_PX: usize = 2;
/// Under this many edge pixels the sharpness is not measured.
const MIN_EDGE_PIXELS: usize = 12;
/// The median absolute difference of neighbours is 0.6745 sqrt(2) sigma for Gaussian noise.
const MAD_TO_SIGMA: f64 = 1.0 / (0.674_5 * std::f64::consts::SQRT_2);

/// A pixel rectangle `[u0, u1) x [v0, v1)` of a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Region {
    pub u0: u32,
    pub v0: u32,
    pub u1: u32,
    pub v1: u32,
}

impl Region {
    /// The whole frame.
    pub fn whole(frame: &GrayImage) -> Self {
        Self {
            u0: 0,
            v0: 0,
            u1: frame.width(),
            v1: frame.height(),
        }
    }

    /// The pixels that see `window` on the plane z = `plane_z_m`, clipped to the image (`None`
    /// when none of it is in view).
    pub fn seeing(camera: &CameraModel, window: &WorldRect, plane_z_m: f64) -> Option<Self> {
        let pixels = camera.outline_of(
            (window.min_xy_m, window.max_xy_m),
            plane_z_m,
            OUTLINE_SAMPLES,
        );
        let bound = |axis: usize, pick: fn(f64, f64) -> f64, start: f64| {
            pixels.iter().map(|p| p[axis]).fold(start, pick)
        };
        let clip = |value: f64, size: u32| value.clamp(0.0, f64::from(size)) as u32;
        let (width, height) = (camera.width_px, camera.height_px);
        let region = Self {
            u0: clip(bound(0, f64::min, f64::INFINITY).floor(), width),
            v0: clip(bound(1, f64::min, f64::INFINITY).floor(), height),
            u1: clip(bound(0, f64::max, f64::NEG_INFINITY).ceil() + 1.0, width),
            v1: clip(bound(1, f64::max, f64::NEG_INFINITY).ceil() + 1.0, height),
        };
        (region.u0 + 2 * EDGE_HALF_RUN_PX as u32 <= region.u1
            && region.v0 + 2 * EDGE_HALF_RUN_PX as u32 <= region.v1)
            .then_some(region)
    }
}

/// The picture's measurements in a region.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PictureMetrics {
    /// Mean gray level.
    pub mean_dn: f64,
    /// Share of pixels at or above [`SATURATED_DN`].
    pub saturated_fraction: f64,
    /// The 98th minus the 2nd percentile gray level: how much the scene varies at all.
    pub spread_dn: f64,
    /// Sensor noise, one sigma, gray levels (from the median neighbour difference: flat areas
    /// dominate it, so edges barely bias it).
    pub noise_dn: f64,
    /// The 98th percentile gray level: how bright the brightest things in view are.
    pub bright_dn: f64,
    /// Edge sharpness, whatever the contrast: on the frame smoothed over 3 x 3 pixels, the
    /// steepest step of an edge (half the central difference) over the edge's height across
    /// [`EDGE_HALF_RUN_PX`] each side, the 90th percentile over the region's strong edges. A
    /// sharp step gives 1/3, a Gaussian blur of sigma px about `0.4 / sqrt(sigma^2 + 0.67)`
    /// (the box's own variance is 0.67 px^2). `None`: too few strong edges to tell.
    pub sharpness: Option<f64>,
}

/// Buffers reused from frame to frame (a sequence measures without allocating).
#[derive(Debug, Default, Clone)]
pub struct Scratch {
    across: Vec<f32>,
    smooth: Vec<f32>,
    ratios: Vec<f64>,
}

/// Measures the picture in `regions` of `frame` (each pixel once: the regions are disjoint or
/// the caller accepts the overlap counted twice).
pub fn measure(frame: &GrayImage, regions: &[Region]) -> PictureMetrics {
    measure_with(frame, regions, &mut Scratch::default())
}

/// [`measure`] with the caller's buffers.
pub fn measure_with(
    frame: &GrayImage,
    regions: &[Region],
    scratch: &mut Scratch,
) -> PictureMetrics {
    let mut levels = [0usize; 256];
    let mut neighbour_steps = [0usize; 256];
    for region in regions {
        for row in rows(frame, *region) {
            for &level in row {
                levels[usize::from(level)] += 1;
            }
            for pair in row.windows(2) {
                neighbour_steps[usize::from(pair[0].abs_diff(pair[1]))] += 1;
            }
        }
    }
    let count = levels.iter().sum::<usize>().max(1);
    let mean_dn = levels
        .iter()
        .enumerate()
        .map(|(level, n)| level as f64 * *n as f64)
        .sum::<f64>()
        / count as f64;
    let saturated = levels[usize::from(SATURATED_DN)..].iter().sum::<usize>();
    let [low, high] = SPREAD_PERCENTILES.map(|p| percentile(&levels, count, p));
    // Quantisation alone leaves a median of 0 in a noiseless flat area: half a level is the
    // smallest noise 8 bits can tell.
    let steps_counted = neighbour_steps.iter().sum::<usize>().max(1);
    let noise_dn = (percentile(&neighbour_steps, steps_counted, 0.5) * MAD_TO_SIGMA).max(0.5);
    scratch.ratios.clear();
    for region in regions {
        smooth_box(frame, *region, scratch);
        let width = (region.u1 - region.u0) as usize;
        edge_ratios(&scratch.smooth, width, noise_dn, &mut scratch.ratios);
    }
    PictureMetrics {
        mean_dn,
        saturated_fraction: saturated as f64 / count as f64,
        spread_dn: high - low,
        bright_dn: high,
        noise_dn,
        sharpness: sharpest(&mut scratch.ratios),
    }
}

/// The exposure loop's brightest level: the 99.5th percentile. The white of the print covers
/// only 1-4 % of the square measured about a fiducial, so the 98th percentile of
/// [`PictureMetrics::bright_dn`] lands on the armrest's grays, and a loop that brought it to
/// its target clipped the ring (1.5 % clipped at 20 kLux, measured) and the site's white marks
/// with it.
const LIGHT_PERCENTILE: f64 = 0.995;

/// The brightest level ([`LIGHT_PERCENTILE`]) and the clipped share in `regions`: what the
/// exposure loop needs, without the rest of [`measure`].
pub fn light_in(frame: &GrayImage, regions: &[Region]) -> crate::camera::exposure::LightSeen {
    let mut levels = [0usize; 256];
    for region in regions {
        for row in rows(frame, *region) {
            for &level in row {
                levels[usize::from(level)] += 1;
            }
        }
    }
    let count = levels.iter().sum::<usize>().max(1);
    let saturated = levels[usize::from(SATURATED_DN)..].iter().sum::<usize>();
    crate::camera::exposure::LightSeen {
        bright_dn: percentile(&levels, count, LIGHT_PERCENTILE),
        saturated_fraction: saturated as f64 / count as f64,
    }
}

/// The rows of `region`, each its slice of pixels.
fn rows(frame: &GrayImage, region: Region) -> impl Iterator<Item = &[u8]> {
    let width = frame.width() as usize;
    let (u0, u1) = (region.u0 as usize, region.u1 as usize);
    frame
        .as_raw()
        .chunks_exact(width.max(1))
        .skip(region.v0 as usize)
        .take((region.v1 - region.v0) as usize)
        .map(move |row| &row[u0..u1])
}

/// The gray level under which a share `p` of the histogram's pixels lie.
fn percentile(histogram: &[usize; 256], count: usize, p: f64) -> f64 {
    let wanted = (p * count as f64).ceil() as usize;
    let mut seen = 0;
    for (level, n) in histogram.iter().enumerate() {
        seen += n;
        if seen >= wanted.max(1) {
            return level as f64;
        }
    }
    255.0
}

/// [`PictureMetrics::sharpness`] from the edges' ratios ([`SHARPEST_EDGES_PERCENTILE`]).
fn sharpest(ratios: &mut [f64]) -> Option<f64> {
    if ratios.len() < MIN_EDGE_PIXELS {
        return None;
    }
    let rank = ((SHARPEST_EDGES_PERCENTILE * ratios.len() as f64) as usize).min(ratios.len() - 1);
    let (_, sharpest, _) = ratios.select_nth_unstable_by(rank, f64::total_cmp);
    Some(*sharpest)
}

/// The edge ratios of [`PictureMetrics::sharpness`] in one region, on the region smoothed by a
/// 3 x 3 box (a ninth of the noise power; its own spread, sigma 0.82 px, is small against the
/// blur it must tell): at each edge pixel (a local maximum of the step along the row or the
/// column, whichever is steeper), the step `|I(x+1) - I(x-1)| / 2` over the range of `I` on
/// `x ± EDGE_HALF_RUN_PX`.
fn edge_ratios(values: &[f32], width: usize, noise_dn: f64, ratios: &mut Vec<f64>) {
    let height = values.len() / width.max(1);
    let min_height = (EDGE_MIN_NOISE_SIGMAS * noise_dn / 3.0).max(EDGE_MIN_HEIGHT_DN) as f32;
    let run = EDGE_HALF_RUN_PX;
    let step = |i: usize, stride: usize| (values[i + stride] - values[i - stride]).abs() / 2.0;
    for row in (run + 1..height.saturating_sub(run + 1)).step_by(EDGE_SAMPLE_STRIDE_PX) {
        for col in (run + 1..width.saturating_sub(run + 1)).step_by(EDGE_SAMPLE_STRIDE_PX) {
            let i = row * width + col;
            let (step_u, step_v) = (step(i, 1), step(i, width));
            let (stride, steepest) = if step_u >= step_v {
                (1, step_u)
            } else {
                (width, step_v)
            };
            // Too gentle to be an edge this sharpness could tell (and most noise), or not the
            // steepest point of its edge.
            if steepest < MIN_EDGE_RATIO * min_height
                || step(i - stride, stride) > steepest
                || step(i + stride, stride) > steepest
            {
                continue;
            }
            let (low, high) = (0..=2 * run)
                .map(|k| values[i + k * stride - run * stride])
                .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), x| {
                    (lo.min(x), hi.max(x))
                });
            let edge_height = high - low;
            if edge_height >= min_height && steepest >= MIN_EDGE_RATIO * edge_height {
                ratios.push(f64::from(steepest / edge_height));
            }
        }
    }
}

/// `region` averaged over 3 x 3 pixels (edges clamp) into `scratch.smooth`, row-major, by
/// separable sums.
fn smooth_box(frame: &GrayImage, region: Region, scratch: &mut Scratch) {
    let (width, height) = (
        (region.u1 - region.u0) as usize,
        (region.v1 - region.v0) as usize,
    );
    let across = &mut scratch.across;
    across.clear();
    for row in rows(frame, region) {
        for col in 0..width {
            let left = row[col.saturating_sub(1)];
            let right = row[(col + 1).min(width - 1)];
            across.push(f32::from(left) + f32::from(row[col]) + f32::from(right));
        }
    }
    let smooth = &mut scratch.smooth;
    smooth.clear();
    for row in 0..height {
        let (up, down) = (row.saturating_sub(1), (row + 1).min(height - 1));
        for col in 0..width {
            let sum =
                across[up * width + col] + across[row * width + col] + across[down * width + col];
            smooth.push(sum / 9.0);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The 3 x 3 box's variance along an axis, px^2.
    const BOX_VARIANCE_PX2: f64 = 2.0 / 3.0;

    fn stripes(blur: f64) -> GrayImage {
        // Vertical bars 16 px wide, 40 and 200 gray, with Gaussian edges of sigma `blur`, in
        // the middle of each 32 px period (far from the wrap).
        GrayImage::from_fn(128, 48, |u, _| {
            let x = f64::from(u % 32);
            let edge = |d: f64| {
                if blur == 0.0 {
                    if d >= 0.0 { 1.0 } else { 0.0 }
                } else {
                    0.5 * (1.0 + erf(d / (blur * std::f64::consts::SQRT_2)))
                }
            };
            let level = edge(x - 7.5) * edge(23.5 - x);
            image::Luma([(40.0 + 160.0 * level).round() as u8])
        })
    }

    /// Abramowitz and Stegun 7.1.26 (1.5e-7): enough for a test pattern.
    fn erf(x: f64) -> f64 {
        let t = 1.0 / (1.0 + 0.327_591_1 * x.abs());
        let poly = t
            * (0.254_829_592
                + t * (-0.284_496_736
                    + t * (1.421_413_741 + t * (-1.453_152_027 + t * 1.061_405_429))));
        (1.0 - poly * (-x * x).exp()).copysign(x)
    }

    #[test]
    fn sharpness_falls_with_blur_and_not_with_contrast() {
        let sharp = measure(&stripes(0.0), &[Region::whole(&stripes(0.0))]);
        let soft = measure(&stripes(1.5), &[Region::whole(&stripes(1.5))]);
        let softer = measure(&stripes(3.0), &[Region::whole(&stripes(3.0))]);
        let [s0, s1, s2] = [sharp, soft, softer].map(|m| m.sharpness.unwrap());
        let blurred = |sigma: f64| 0.4 / (sigma * sigma + BOX_VARIANCE_PX2).sqrt();
        assert!((s0 - 1.0 / 3.0).abs() < 0.02, "sharp {s0}");
        assert!((s1 - blurred(1.5)).abs() < 0.03, "1.5 px {s1}");
        assert!((s2 - blurred(3.0)).abs() < 0.03, "3 px {s2}");
        let dim = GrayImage::from_fn(128, 48, |u, v| {
            image::Luma([stripes(1.5).get_pixel(u, v).0[0] / 4])
        });
        let dim_s = measure(&dim, &[Region::whole(&dim)]).sharpness.unwrap();
        assert!(
            (dim_s - s1).abs() < 0.04,
            "a quarter of the contrast: {dim_s} vs {s1}"
        );
    }

    #[test]
    fn a_flat_frame_has_no_sharpness_and_no_spread() {
        let flat = GrayImage::from_pixel(64, 64, image::Luma([120]));
        let metrics = measure(&flat, &[Region::whole(&flat)]);
        assert_eq!(metrics.sharpness, None);
        assert_eq!(metrics.spread_dn, 0.0);
        assert_eq!(metrics.mean_dn, 120.0);
        assert_eq!(metrics.saturated_fraction, 0.0);
    }

    #[test]
    fn clipped_pixels_are_counted_as_saturated() {
        let frame = GrayImage::from_fn(10, 10, |u, _| image::Luma([if u < 3 { 255 } else { 100 }]));
        let metrics = measure(&frame, &[Region::whole(&frame)]);
        assert!((metrics.saturated_fraction - 0.3).abs() < 1e-12);
    }
}
