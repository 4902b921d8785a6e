use super::*;
use crate::calib::Calibration;
use crate::geometry::Pose;
use crate::sim::render::{Renderer, Scene};

/// A rendered chair at the handoff, saved as JPEG at `jpeg_quality` when given.
fn frame(lux_klux: f64, seed: u64, jpeg_quality: Option<u8>) -> GrayImage {
    let renderer = Renderer::new(&Calibration::nominal().unwrap());
    let scene = Scene {
        jpeg_quality,
        ..Scene::chair_at(Pose::new(-1.8, 0.1, 0.1), lux_klux, seed)
    };
    renderer.render(&scene).unwrap()
}

/// Annex K's luminance steps for `F(0, 1)` and `F(1, 0)` (11 and 12) scaled to `quality` as
/// libjpeg scales them.
fn annex_k_steps(quality: u32) -> [u32; 2] {
    let scale = if quality < 50 {
        5000 / quality
    } else {
        200 - 2 * quality
    };
    [11, 12].map(|base| ((base * scale + 50) / 100).max(1))
}

/// Whether `sigma_dn` is the sigma of a step from Annex K's `F(0, 1)` step at `quality` to
/// [`MAX_OVERSTATED`] above its `F(1, 0)` step: the decoder's rounding lets a slightly larger
/// lattice hold the coefficients, which only makes the floor stricter.
fn is_the_step_of(sigma_dn: f64, quality: u8) -> bool {
    let [down, across] = annex_k_steps(u32::from(quality));
    let step = (sigma_dn / STEP_SIGMA_PER_Q).round() as u32;
    (down..=across + MAX_OVERSTATED).contains(&step)
}

const MAX_OVERSTATED: u32 = 3;

#[test]
fn a_jpeg_frame_shows_the_step_its_quality_quantised_it_with() {
    for quality in [20u8, 35, 50, 60, 75] {
        let sigma_dn = step_sigma_dn(&frame(20.0, 1, Some(quality))).unwrap();
        assert!(is_the_step_of(sigma_dn, quality), "q{quality}: {sigma_dn}");
    }
}

#[test]
fn a_dark_jpeg_frame_still_shows_its_step() {
    // At 2 kLux most blocks are flat and quantised to zero; those with an edge remain.
    let decoded = frame(2.0, 3, Some(60));
    let expected = annex_k_steps(60).map(|q| STEP_SIGMA_PER_Q * f64::from(q));
    let sigma_dn = step_sigma_dn(&decoded).unwrap();
    assert!(
        expected.iter().any(|e| (sigma_dn - e).abs() < 1e-9),
        "{sigma_dn}"
    );
}

#[test]
fn a_frame_that_never_went_through_jpeg_shows_no_step() {
    for (lux_klux, seed) in [(1.0, 1), (5.0, 2), (95.0, 3)] {
        assert_eq!(
            step_sigma_dn(&frame(lux_klux, seed, None)),
            None,
            "{lux_klux} kLux"
        );
    }
}

#[test]
fn a_flat_frame_shows_no_step() {
    assert_eq!(
        step_sigma_dn(&GrayImage::from_pixel(64, 48, image::Luma([90]))),
        None
    );
}

#[test]
fn coefficients_on_a_lattice_give_its_step_and_scattered_ones_none() {
    let on_lattice: Vec<f32> = (1..200)
        .map(|k| (k % 7) as f32 * 9.0 + 0.2)
        .filter(|&m| m > 1.0)
        .collect();
    assert_eq!(
        estimated_step(&Histogram::of(&on_lattice)).map(|(step, _)| step),
        Some(9)
    );
    let scattered: Vec<f32> = (1..200).map(|k| 0.37 * k as f32 + 0.6).collect();
    assert_eq!(estimated_step(&Histogram::of(&scattered)), None);
}

#[test]
fn the_lowest_coefficients_are_the_dct_of_the_definition() {
    // A textured 16 x 8 image (two blocks), against F(u, v) summed straight from its formula.
    let image = GrayImage::from_fn(16, 8, |x, y| {
        image::Luma([((x * 37 + y * 91 + x * y * 13) % 251) as u8])
    });
    let definition = |block: usize, u: f64, v: f64| {
        let c = |k: f64| {
            if k == 0.0 {
                std::f64::consts::FRAC_1_SQRT_2
            } else {
                1.0
            }
        };
        let mut sum = 0.0;
        for y in 0..8 {
            for x in 0..8 {
                let value = f64::from(image.get_pixel((block * 8 + x) as u32, y as u32)[0]);
                sum += value
                    * ((2 * x + 1) as f64 * u * std::f64::consts::PI / 16.0).cos()
                    * ((2 * y + 1) as f64 * v * std::f64::consts::PI / 16.0).cos();
            }
        }
        (c(u) * c(v) / 4.0 * sum).abs() as f32
    };
    let [vertical, horizontal] = lowest_ac_coefficients(&image, 1);
    assert_eq!((vertical.len(), horizontal.len()), (2, 2));
    for block in 0..2 {
        let (down, across) = (definition(block, 0.0, 1.0), definition(block, 1.0, 0.0));
        assert!((vertical[block] - down).abs() < 1e-3, "{vertical:?}");
        assert!((horizontal[block] - across).abs() < 1e-3, "{horizontal:?}");
    }
}

#[test]
fn the_histogram_counts_what_a_direct_count_of_bin_centres_counts() {
    // Magnitudes at bin centres, spread over 0-80 unevenly.
    let magnitudes: Vec<f32> = (0..3000u32)
        .map(|k| ((k * k * 7 + k * 13) % 640) as f32 / BINS_PER_UNIT + 0.5 / BINS_PER_UNIT)
        .collect();
    let histogram = Histogram::of(&magnitudes);
    for (low, high) in [
        (0.0, 1.0),
        (2.3, 7.9),
        (4.5, f32::INFINITY),
        (30.01, 31.99),
        (79.0, 200.0),
        (5.0, 4.0),
    ] {
        let direct = magnitudes.iter().filter(|&&m| m > low && m < high).count();
        assert_eq!(histogram.between(low, high), direct, "({low}, {high})");
    }
}

#[test]
fn the_strips_read_first_admit_and_refuse_what_the_whole_frame_does() {
    let mut frames = vec![frame(20.0, 4, None), frame(3.0, 5, None)];
    frames.extend([20u8, 50, 60, 75].map(|quality| frame(5.0, 6, Some(quality))));
    frames.push(frame(2.0, 7, Some(60)));
    for (index, decoded) in frames.iter().enumerate() {
        let whole_floor_dn = step_sigma_dn(decoded).map_or(0.0, |sigma| 2.0 * sigma);
        for tenth in 0..170 {
            let contrast_dn = f64::from(tenth) / 10.0;
            let expected = if contrast_dn < whole_floor_dn {
                Err(whole_floor_dn)
            } else {
                Ok(())
            };
            let floor = CompressionFloor::new(decoded, 2.0);
            assert_eq!(
                floor.admits(contrast_dn),
                expected,
                "frame {index}, {contrast_dn} DN"
            );
        }
    }
}

#[test]
fn a_dim_frame_never_compressed_is_settled_without_reading_the_whole_frame() {
    // Few of its coefficients reach half a step, but its noise fills the space between zero
    // and a step's first multiple, where a compressed frame has none.
    for (lux_klux, seed) in [(3.0, 8), (5.0, 9), (10.0, 10)] {
        let decoded = frame(lux_klux, seed, None);
        let floor = CompressionFloor::new(&decoded, 2.0);
        assert_eq!(floor.admits(4.0), Ok(()), "{lux_klux} kLux");
        assert!(floor.step_sigma_dn.get().is_none(), "{lux_klux} kLux");
    }
}
