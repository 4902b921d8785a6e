//! The camera's sensor and optics: fixed exposure, vignetting, defocus, saturation with blooming,
//! shot and read noise, the tone response curve, 8-bit quantisation and the JPEG artefacts of an
//! MJPEG camera.

use image::GrayImage;
use rand::{SeedableRng, rngs::SmallRng};
use rand_distr::{Distribution, StandardNormal};

/// Signal of a white (albedo 1) surface per kilolux, gray levels: white saturates at 40 kLux and
/// the fiducial's 0.6 gray at ~67 kLux, so strong sun blooms, as the paper reports.
pub const EXPOSURE_DN_PER_KLUX: f32 = 255.0 / 40.0;
/// The sensor's full scale, gray levels.
const FULL_SCALE_DN: f32 = 255.0;
/// Read noise at unity gain, gray levels (one sigma), in two parts: the pixel's, before the
/// analogue gain (amplified with the signal), and the converter's, after it (not amplified).
/// Together 1.2 at unity gain, as the camera had before its gain could be set.
const PIXEL_READ_NOISE_DN: f32 = 0.5;
const ADC_NOISE_DN: f32 = 1.09;
/// Photo-electrons per gray level: shot-noise variance is `signal / ELECTRONS_PER_DN`.
const ELECTRONS_PER_DN: f32 = 16.0;
/// Share of the excess charge that spills along the column (the rest is drained).
const SPILL_FRACTION: f32 = 0.8;
/// Share of the excess spread as glare over neighbours within [`BLOOM_RADIUS_PX`].
const GLARE_FRACTION: f32 = 0.2;
const BLOOM_RADIUS_PX: usize = 2;

/// Gaussian tails beyond this many sigmas are cut off.
const GAUSSIAN_SUPPORT_SIGMAS: f64 = 3.0;

/// How the camera maps the linear sensor signal to its 8-bit output (before quantisation).
/// Real cameras are rarely linear: most encode with a gamma or an sRGB-like curve that lifts
/// the dark tones.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum ResponseCurve {
    /// Output proportional to the signal (a machine-vision camera with gamma off).
    #[default]
    Linear,
    /// `out = in^exponent` on the normalised range (exponent < 1 lifts dark tones).
    Gamma(f64),
    /// The sRGB transfer function: a linear toe, then `1.055 in^(1/2.4) - 0.055`.
    Srgb,
}

impl ResponseCurve {
    /// Encodes a linear value normalised to [0, 1] (clamped).
    pub fn encode(&self, linear: f32) -> f32 {
        let x = linear.clamp(0.0, 1.0);
        match self {
            Self::Linear => x,
            Self::Gamma(exponent) => x.powf(*exponent as f32),
            Self::Srgb if x <= 0.003_130_8 => 12.92 * x,
            Self::Srgb => 1.055 * x.powf(1.0 / 2.4) - 0.055,
        }
    }
}

/// Gaussian blur of standard deviation `sigma_px` (a defocused lens), separable, in place;
/// edges clamp. A sigma of 0 leaves the values as they are.
pub fn gaussian_blur(values: &mut [f32], width: usize, height: usize, sigma_px: f64) {
    if sigma_px <= 0.0 {
        return;
    }
    let radius = (GAUSSIAN_SUPPORT_SIGMAS * sigma_px).ceil() as isize;
    let weights: Vec<f32> = (-radius..=radius)
        .map(|i| (-0.5 * (i as f64 / sigma_px).powi(2)).exp() as f32)
        .collect();
    let total: f32 = weights.iter().sum();
    let kernel: Vec<f32> = weights.iter().map(|w| w / total).collect();
    let mut line = Vec::new();
    for row in 0..height {
        convolve_line(values, row * width, 1, width, &kernel, &mut line);
    }
    for col in 0..width {
        convolve_line(values, col, width, height, &kernel, &mut line);
    }
}

/// Convolves one line of `len` values spaced `step` apart from `start` with an odd kernel.
fn convolve_line(
    values: &mut [f32],
    start: usize,
    step: usize,
    len: usize,
    kernel: &[f32],
    line: &mut Vec<f32>,
) {
    line.clear();
    line.extend((0..len).map(|i| values[start + i * step]));
    let radius = (kernel.len() / 2) as isize;
    for i in 0..len as isize {
        values[start + i as usize * step] = kernel
            .iter()
            .enumerate()
            .map(|(k, w)| w * line[(i + k as isize - radius).clamp(0, len as isize - 1) as usize])
            .sum();
    }
}

/// Sub-samples per pixel side when a disc kernel's weights are integrated over its pixels.
const DISC_KERNEL_SUBSAMPLES: usize = 8;

/// Defocus as a lens with a round aperture makes it: every point spread uniformly over a disc of
/// `radius_px` (the circle of confusion), in place; edges clamp. Each kernel weight is the share
/// of its pixel inside the disc. Its standard deviation per axis is `radius_px / 2`, but unlike
/// a Gaussian of that sigma it keeps no sharp core. A radius of 0 leaves the values as they are,
/// and so does one too small to reach a sub-sample of its own pixel (under 0.09 px): such a
/// disc lies within that pixel.
pub fn disc_blur(values: &mut [f32], width: usize, height: usize, radius_px: f64) {
    if radius_px <= 0.0 {
        return;
    }
    let reach = radius_px.ceil() as isize;
    let subsample_offsets: Vec<f64> = (0..DISC_KERNEL_SUBSAMPLES)
        .map(|k| (k as f64 + 0.5) / DISC_KERNEL_SUBSAMPLES as f64 - 0.5)
        .collect();
    let share_inside = |dx: isize, dy: isize| {
        let inside = subsample_offsets
            .iter()
            .flat_map(|ox| subsample_offsets.iter().map(move |oy| (ox, oy)))
            .filter(|(ox, oy)| (dx as f64 + *ox).hypot(dy as f64 + *oy) <= radius_px)
            .count();
        inside as f64 / subsample_offsets.len().pow(2) as f64
    };
    let weights: Vec<(isize, isize, f64)> = (-reach..=reach)
        .flat_map(|dy| (-reach..=reach).map(move |dx| (dx, dy)))
        .map(|(dx, dy)| (dx, dy, share_inside(dx, dy)))
        .filter(|(_, _, w)| *w > 0.0)
        .collect();
    let total: f64 = weights.iter().map(|(_, _, w)| w).sum();
    if total <= 0.0 {
        // Dividing by it made every value NaN: `atrs render --defocus-disc 0.05` was black.
        return;
    }
    let source = values.to_vec();
    let clamp = |i: isize, len: usize| i.clamp(0, len as isize - 1) as usize;
    for row in 0..height {
        for col in 0..width {
            let sum: f64 = weights
                .iter()
                .map(|&(dx, dy, w)| {
                    let (c, r) = (
                        clamp(col as isize + dx, width),
                        clamp(row as isize + dy, height),
                    );
                    w * f64::from(source[r * width + c])
                })
                .sum();
            values[row * width + col] = (sum / total) as f32;
        }
    }
}

/// Box blur of radius `radius` (a `2r+1` square), separable, in place; edges clamp.
pub fn box_blur(values: &mut [f32], width: usize, height: usize, radius: usize) {
    if radius == 0 {
        return;
    }
    let mut line = Vec::new();
    for row in 0..height {
        blur_line(values, row * width, 1, width, radius, &mut line);
    }
    for col in 0..width {
        blur_line(values, col, width, height, radius, &mut line);
    }
}

/// Running-sum box filter along one line of `len` values spaced `step` apart from `start`.
fn blur_line(
    values: &mut [f32],
    start: usize,
    step: usize,
    len: usize,
    radius: usize,
    line: &mut Vec<f32>,
) {
    line.clear();
    line.extend((0..len).map(|i| values[start + i * step]));
    let at = |i: isize| line[i.clamp(0, len as isize - 1) as usize];
    let window = (2 * radius + 1) as f32;
    let r = radius as isize;
    let mut sum: f32 = (-r..=r).map(at).sum();
    for i in 0..len as isize {
        values[start + i as usize * step] = sum / window;
        sum += at(i + r + 1) - at(i - r);
    }
}

/// CCD blooming: the charge above full scale spills along the sensor column, half upwards and
/// half downwards, filling the neighbours in turn, so that whites grow with the light; a smaller
/// share spreads isotropically (lens glare).
pub fn bloom(signal_dn: &mut [f32], width: usize, height: usize) {
    // Most frames saturate nowhere: told by one pass, with nothing allocated.
    if signal_dn.iter().all(|s| *s <= FULL_SCALE_DN) {
        return;
    }
    let mut glare: Vec<f32> = signal_dn
        .iter()
        .map(|s| (s - FULL_SCALE_DN).max(0.0))
        .collect();
    if glare.iter().all(|e| *e == 0.0) {
        return;
    }
    for col in 0..width {
        spill_column(signal_dn, col, width, 0..height);
        spill_column(signal_dn, col, width, (0..height).rev());
    }
    box_blur(&mut glare, width, height, BLOOM_RADIUS_PX);
    for (s, e) in signal_dn.iter_mut().zip(&glare) {
        *s += GLARE_FRACTION * e;
    }
}

/// One direction of the column spill: each pixel passes half its excess (times the share the
/// anti-blooming drain leaves) to the next.
fn spill_column(
    signal_dn: &mut [f32],
    col: usize,
    width: usize,
    rows: impl Iterator<Item = usize>,
) {
    let mut carry = 0.0;
    for row in rows {
        let value = &mut signal_dn[row * width + col];
        *value += carry;
        carry = 0.5 * SPILL_FRACTION * (*value - FULL_SCALE_DN).max(0.0);
    }
}

/// Adds shot and read noise to the linear signal, encodes it with the camera's response curve
/// and quantises to 8 bits. The signal has been amplified by the analogue `gain` `g`, which
/// amplifies the pixel's noise with it: variance `(g pixel)^2 + adc^2 + g signal / e_per_dn`
/// (the electrons are the signal over `g`).
pub fn quantise_with_noise(
    signal_dn: &[f32],
    (width, height): (u32, u32),
    seed: u64,
    response: ResponseCurve,
    gain: f32,
) -> GrayImage {
    let pixel_read_dn = PIXEL_READ_NOISE_DN * gain;
    let read_variance = pixel_read_dn * pixel_read_dn + ADC_NOISE_DN * ADC_NOISE_DN;
    let mut rng = SmallRng::seed_from_u64(seed);
    let pixels = signal_dn
        .iter()
        .map(|s| {
            let sigma = (read_variance + gain * s.max(0.0) / ELECTRONS_PER_DN).sqrt();
            let noise: f32 = StandardNormal.sample(&mut rng);
            let linear = (s + sigma * noise) / FULL_SCALE_DN;
            (FULL_SCALE_DN * response.encode(linear)).round() as u8
        })
        .collect();
    // The buffer has exactly width * height pixels.
    GrayImage::from_raw(width, height, pixels).unwrap_or_else(|| GrayImage::new(width, height))
}

/// Seed of the sensor's own defects: the same photosites in every frame, whatever the frame's
/// noise seed, as a real sensor's are.
const DEFECT_MAP_SEED: u64 = 0x5EED_DEAD_B1A5;

/// Sets `share` (0-1) of the frame's pixels to full white: photosites stuck at the top (hot,
/// or defective), the same ones every frame. They come after the noise and the response curve
/// (a stuck site reads full scale whatever the light) and before any JPEG encoding.
pub fn stick_pixels(frame: &mut GrayImage, share: f64) {
    let pixels: &mut [u8] = frame;
    let count = (share.clamp(0.0, 1.0) * pixels.len() as f64).round() as usize;
    let mut rng = SmallRng::seed_from_u64(DEFECT_MAP_SEED);
    for index in rand::seq::index::sample(&mut rng, pixels.len(), count.min(pixels.len())) {
        pixels[index] = u8::MAX;
    }
}

/// Passes a frame through a JPEG encoder and decoder at `quality` (1-100).
pub fn jpeg_round_trip(frame: &GrayImage, quality: u8) -> Result<GrayImage, image::ImageError> {
    let mut bytes = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut bytes, quality.clamp(1, 100))
        .encode_image(frame)?;
    Ok(image::load_from_memory_with_format(&bytes, image::ImageFormat::Jpeg)?.to_luma8())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_disc_blur_spreads_a_spike_evenly_over_its_radius_and_nowhere_beyond() {
        let side = 15;
        let mut spike = vec![0.0f32; side * side];
        spike[7 * side + 7] = 100.0;
        disc_blur(&mut spike, side, side, 3.0);
        let at = |dx: usize, dy: usize| spike[(7 + dy) * side + 7 + dx];
        assert!((spike.iter().sum::<f32>() - 100.0).abs() < 1e-3);
        // Pixels wholly inside the disc get the same share; those wholly outside, none.
        assert!((at(0, 0) - at(2, 0)).abs() < 1e-5 && (at(0, 0) - at(1, 1)).abs() < 1e-5);
        assert!(at(0, 0) > 0.0);
        assert_eq!(at(4, 0), 0.0);
        assert_eq!(at(3, 3), 0.0);
        let mut flat = vec![3.0f32; 49];
        disc_blur(&mut flat, 7, 7, 2.5);
        assert!(flat.iter().all(|v| (v - 3.0).abs() < 1e-5));
    }

    #[test]
    fn a_disc_smaller_than_its_pixels_sub_samples_leaves_the_values_as_they_are() {
        for radius_px in [0.01, 0.05, 0.08] {
            let mut spike = vec![0.0f32; 25];
            spike[12] = 100.0;
            let before = spike.clone();
            disc_blur(&mut spike, 5, 5, radius_px);
            assert_eq!(spike, before, "radius {radius_px}");
        }
        // From the first sub-sample it reaches, the disc blurs as before.
        let mut spike = vec![0.0f32; 25];
        spike[12] = 100.0;
        disc_blur(&mut spike, 5, 5, 0.6);
        assert!(spike[12] < 100.0 && spike[13] > 0.0, "{spike:?}");
    }

    #[test]
    fn box_blur_preserves_a_constant_and_the_mean_of_a_spike() {
        let mut flat = vec![3.0f32; 25];
        box_blur(&mut flat, 5, 5, 1);
        assert!(flat.iter().all(|v| (v - 3.0).abs() < 1e-6));
        let mut spike = vec![0.0f32; 49];
        spike[24] = 9.0;
        box_blur(&mut spike, 7, 7, 1);
        assert!((spike.iter().sum::<f32>() - 9.0).abs() < 1e-4);
        assert!((spike[24] - 1.0).abs() < 1e-6);
    }

    #[test]
    fn blooming_grows_a_saturated_spot_into_its_neighbours() {
        let mut signal = vec![10.0f32; 81];
        signal[40] = 2000.0;
        bloom(&mut signal, 9, 9);
        assert!(
            signal[40 + 9] > FULL_SCALE_DN,
            "the pixel below saturates too: {}",
            signal[49]
        );
        assert!(
            signal[40 - 9] > FULL_SCALE_DN,
            "and the one above: {}",
            signal[31]
        );
        assert!(
            signal[41] > 10.0 && signal[41] < FULL_SCALE_DN,
            "glare only sideways"
        );
        assert!(signal[0] == 10.0);
    }

    #[test]
    fn stuck_pixels_are_white_and_the_same_ones_in_every_frame() {
        let mut a = GrayImage::from_pixel(100, 50, image::Luma([7]));
        let mut b = GrayImage::from_pixel(100, 50, image::Luma([90]));
        stick_pixels(&mut a, 0.01);
        stick_pixels(&mut b, 0.01);
        let stuck = |frame: &GrayImage| -> Vec<usize> {
            frame
                .as_raw()
                .iter()
                .enumerate()
                .filter(|(_, v)| **v == 255)
                .map(|(i, _)| i)
                .collect()
        };
        assert_eq!(stuck(&a).len(), 50);
        assert_eq!(stuck(&a), stuck(&b));
    }

    #[test]
    fn noise_is_seeded_and_scales_with_the_signal() {
        let dark = vec![10.0f32; 4096];
        let bright = vec![200.0f32; 4096];
        let spread = |image: &GrayImage| {
            let mean = image.as_raw().iter().map(|v| f64::from(*v)).sum::<f64>() / 4096.0;
            (image
                .as_raw()
                .iter()
                .map(|v| (f64::from(*v) - mean).powi(2))
                .sum::<f64>()
                / 4096.0)
                .sqrt()
        };
        let linear = ResponseCurve::Linear;
        let a = quantise_with_noise(&dark, (64, 64), 7, linear, 1.0);
        assert_eq!(a, quantise_with_noise(&dark, (64, 64), 7, linear, 1.0));
        assert!(spread(&quantise_with_noise(&bright, (64, 64), 7, linear, 1.0)) > 2.0 * spread(&a));
    }

    #[test]
    fn response_curves_keep_black_and_white_and_lift_the_dark_tones() {
        for curve in [
            ResponseCurve::Gamma(0.4),
            ResponseCurve::Gamma(0.6),
            ResponseCurve::Srgb,
        ] {
            assert_eq!(curve.encode(0.0), 0.0);
            assert!((curve.encode(1.0) - 1.0).abs() < 1e-6);
            assert!(curve.encode(0.1) > 0.2, "{curve:?} lifts a dark tone");
            assert!(
                curve.encode(0.3) > curve.encode(0.2),
                "{curve:?} is monotone"
            );
        }
        assert_eq!(ResponseCurve::Linear.encode(0.25), 0.25);
        // sRGB encodes mid-gray 0.18 near 0.46.
        assert!((ResponseCurve::Srgb.encode(0.18) - 0.46).abs() < 0.01);
    }

    #[test]
    fn gaussian_blur_keeps_the_mean_and_spreads_by_sigma() {
        let mut spike = vec![0.0f32; 41 * 41];
        spike[20 * 41 + 20] = 1.0;
        gaussian_blur(&mut spike, 41, 41, 1.5);
        assert!((spike.iter().sum::<f32>() - 1.0).abs() < 1e-4);
        let variance: f32 = (0..41)
            .map(|col| spike[20 * 41 + col] * ((col as f32 - 20.0).powi(2)))
            .sum::<f32>()
            / spike[20 * 41..21 * 41].iter().sum::<f32>();
        assert!(
            (variance.sqrt() - 1.5).abs() < 0.05,
            "sigma {}",
            variance.sqrt()
        );
        let mut flat = vec![2.0f32; 100];
        gaussian_blur(&mut flat, 10, 10, 0.7);
        assert!(flat.iter().all(|v| (v - 2.0).abs() < 1e-5));
    }
}
