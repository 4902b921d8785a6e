//! The camera's sensor and optics: fixed exposure, vignetting, defocus, saturation with blooming,
//! shot and read noise, 8-bit quantisation and the JPEG artefacts of an MJPEG camera.

use image::GrayImage;
use rand::{SeedableRng, rngs::SmallRng};
use rand_distr::{Distribution, StandardNormal};

/// Signal of a white (albedo 1) surface per kilolux, gray levels: white saturates at 40 kLux and
/// the fiducial's 0.6 gray at ~67 kLux, so strong sun blooms, as the paper reports.
pub const EXPOSURE_DN_PER_KLUX: f32 = 255.0 / 40.0;
/// The sensor's full scale, gray levels.
const FULL_SCALE_DN: f32 = 255.0;
/// Read noise, gray levels (one sigma).
const READ_NOISE_DN: f32 = 1.2;
/// Photo-electrons per gray level: shot-noise variance is `signal / ELECTRONS_PER_DN`.
const ELECTRONS_PER_DN: f32 = 16.0;
/// Share of the excess charge that spills along the column (the rest is drained).
const SPILL_FRACTION: f32 = 0.8;
/// Share of the excess spread as glare over neighbours within [`BLOOM_RADIUS_PX`].
const GLARE_FRACTION: f32 = 0.2;
const BLOOM_RADIUS_PX: usize = 2;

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

/// Adds shot and read noise (Gaussian, variance `read^2 + signal / e_per_dn`), quantises to 8 bits.
pub fn quantise_with_noise(signal_dn: &[f32], width: u32, height: u32, seed: u64) -> GrayImage {
    let mut rng = SmallRng::seed_from_u64(seed);
    let pixels = signal_dn
        .iter()
        .map(|s| {
            let sigma = (READ_NOISE_DN * READ_NOISE_DN + s.max(0.0) / ELECTRONS_PER_DN).sqrt();
            let noise: f32 = StandardNormal.sample(&mut rng);
            (s + sigma * noise).round().clamp(0.0, FULL_SCALE_DN) as u8
        })
        .collect();
    // The buffer has exactly width * height pixels.
    GrayImage::from_raw(width, height, pixels).unwrap_or_else(|| GrayImage::new(width, height))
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
        let a = quantise_with_noise(&dark, 64, 64, 7);
        assert_eq!(a, quantise_with_noise(&dark, 64, 64, 7));
        assert!(spread(&quantise_with_noise(&bright, 64, 64, 7)) > 2.0 * spread(&a));
    }
}
