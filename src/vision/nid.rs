//! Normalized intensity distribution (NID) matching, PAPER_NOTES "Fiducial matching".
//!
//! Reference, eq. 7: `eps(T,B) = sum ((T - muT)/sigmaT - (B - muB)/sigmaB)^2 = 2 m n (1 - ZNCC)`.
//! Fast form, eq. 9: `eps'(T,B) = (K muB - sum T B) / sigmaB` with `K = m n muT`, which equals
//! `-m n sigmaT ZNCC` and so ranks blocks identically. The fast form is computed for every block
//! of an image: `sum T B - K muB = sum (T - muT) B` is a correlation with the zero-mean template
//! (vectorised, AVX2 when the CPU has it), and muB, sigmaB come from integral images of B and B^2.
//! Scores are stored as ZNCC in [-1, 1] (higher is better); NID is `2 m n (1 - ZNCC)`.

use super::template::Template;

/// Blocks whose standard deviation is below this many gray levels are flat: they never match
/// (ZNCC is set to -1) instead of producing a 0/0.
pub const MIN_BLOCK_SIGMA_DN: f64 = 0.5;
/// The score given to a flat block.
pub const FLAT_BLOCK_ZNCC: f32 = -1.0;
/// Template columns processed together by the correlation kernel (register blocking).
const KERNEL_COLUMNS: usize = 4;

/// The exact NID of eq. 7 for the block whose top-left pixel is `(col, row)`; `None` for a flat
/// block (sigmaB below [`MIN_BLOCK_SIGMA_DN`]).
pub fn nid_reference(
    template: &Template,
    image: &[f32],
    width: usize,
    col: usize,
    row: usize,
) -> Option<f64> {
    let side = template.side_px();
    let block: Vec<f32> = (0..side)
        .flat_map(|r| image[(row + r) * width + col..][..side].iter().copied())
        .collect();
    let (block_mean, block_sigma) = super::template::mean_and_sigma(&block);
    if block_sigma < MIN_BLOCK_SIGMA_DN {
        return None;
    }
    let (t_mean, t_sigma) = (template.mean(), template.sigma());
    let eps = template
        .values()
        .iter()
        .zip(&block)
        .map(|(t, b)| {
            ((f64::from(*t) - t_mean) / t_sigma - (f64::from(*b) - block_mean) / block_sigma)
                .powi(2)
        })
        .sum();
    Some(eps)
}

/// NID from ZNCC: `eps = 2 m n (1 - ZNCC)`.
pub fn nid_from_zncc(template: &Template, zncc: f64) -> f64 {
    2.0 * template.area_px() as f64 * (1.0 - zncc)
}

/// ZNCC of every block position of an image: `zncc[row * width + col]` for the block whose
/// top-left pixel is `(col, row)`.
#[derive(Debug, Clone, Default)]
pub struct ScoreMap {
    pub width: usize,
    pub height: usize,
    pub zncc: Vec<f32>,
    /// Standard deviation of each block, gray levels.
    pub block_sigma: Vec<f32>,
    /// Mean of each block, gray levels.
    pub block_mean: Vec<f32>,
}

impl ScoreMap {
    pub fn at(&self, col: usize, row: usize) -> f32 {
        self.zncc[row * self.width + col]
    }

    /// The best (highest ZNCC) position inside the rectangle `[col0, col1) x [row0, row1)`.
    pub fn best_in(
        &self,
        col0: usize,
        row0: usize,
        col1: usize,
        row1: usize,
    ) -> Option<(usize, usize, f32)> {
        let mut best: Option<(usize, usize, f32)> = None;
        for row in row0..row1.min(self.height) {
            for col in col0..col1.min(self.width) {
                let score = self.at(col, row);
                if best.is_none_or(|(_, _, s)| score > s) {
                    best = Some((col, row, score));
                }
            }
        }
        best
    }

    /// Sub-pixel offset of a peak by a quadratic through it and its two neighbours, per axis
    /// (clamped to half a pixel; zero at the border or where the surface is not concave).
    pub fn subpixel_offset(&self, col: usize, row: usize) -> [f64; 2] {
        let fit = |before: f32, centre: f32, after: f32| {
            let curvature = f64::from(before) - 2.0 * f64::from(centre) + f64::from(after);
            if curvature < 0.0 {
                (0.5 * f64::from(before - after) / curvature).clamp(-0.5, 0.5)
            } else {
                0.0
            }
        };
        let centre = self.at(col, row);
        let dcol = if col > 0 && col + 1 < self.width {
            fit(self.at(col - 1, row), centre, self.at(col + 1, row))
        } else {
            0.0
        };
        let drow = if row > 0 && row + 1 < self.height {
            fit(self.at(col, row - 1), centre, self.at(col, row + 1))
        } else {
            0.0
        };
        [dcol, drow]
    }
}

/// Reusable buffers for [`score_map`], so that tracking allocates nothing per frame.
#[derive(Debug, Default, Clone)]
pub struct ScoreScratch {
    integral: Vec<f64>,
    integral_sq: Vec<f64>,
    correlation: Vec<f32>,
}

/// Fills `map` with the ZNCC of every block of the `width x height` image (eq. 9 evaluated for
/// every block, converted to ZNCC).
pub fn score_map(
    template: &Template,
    image: &[f32],
    width: usize,
    height: usize,
    scratch: &mut ScoreScratch,
    map: &mut ScoreMap,
) {
    let side = template.side_px();
    map.width = (width + 1).saturating_sub(side);
    map.height = (height + 1).saturating_sub(side);
    map.zncc.clear();
    map.block_sigma.clear();
    map.block_mean.clear();
    if map.width == 0 || map.height == 0 {
        map.width = 0;
        map.height = 0;
        return;
    }
    integral_images(image, width, height, scratch);
    let positions = map.width * map.height;
    map.zncc.resize(positions, 0.0);
    map.block_sigma.resize(positions, 0.0);
    map.block_mean.resize(positions, 0.0);
    scratch.correlation.clear();
    scratch.correlation.resize(map.width, 0.0);
    let area = template.area_px() as f64;
    let inputs = RowInputs {
        zero_mean: template.zero_mean(),
        side,
        image,
        width,
        integral: &scratch.integral,
        integral_sq: &scratch.integral_sq,
        area,
        normaliser: area * template.sigma(),
    };
    let rows = map
        .zncc
        .chunks_exact_mut(map.width)
        .zip(map.block_sigma.chunks_exact_mut(map.width))
        .zip(map.block_mean.chunks_exact_mut(map.width));
    for (row, ((zncc, sigma), mean)) in rows.enumerate() {
        let outputs = RowOutputs {
            correlation: &mut scratch.correlation,
            zncc,
            sigma,
            mean,
        };
        score_row(&inputs, row, outputs);
    }
}

/// What every row of a score map reads: the template, the image and its integral images.
struct RowInputs<'a> {
    zero_mean: &'a [f32],
    side: usize,
    image: &'a [f32],
    width: usize,
    integral: &'a [f64],
    integral_sq: &'a [f64],
    /// `m n`, the template's pixel count.
    area: f64,
    /// `m n sigmaT`: the correlation over `normaliser * sigmaB` is the ZNCC.
    normaliser: f64,
}

/// One row of block positions' results, each slice the map's width.
struct RowOutputs<'a> {
    correlation: &'a mut [f32],
    zncc: &'a mut [f32],
    sigma: &'a mut [f32],
    mean: &'a mut [f32],
}

/// Scores one row of block positions, with AVX2 when the CPU has it.
fn score_row(inputs: &RowInputs, row: usize, mut outputs: RowOutputs) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // The crate's one unsafe site outside the `v4l` feature (Cargo.toml [lints]).
            // SAFETY: the CPU supports the features the function is compiled for (checked above).
            #[allow(unsafe_code)]
            unsafe {
                score_row_avx2(inputs, row, &mut outputs)
            };
            return;
        }
    }
    score_row_portable(inputs, row, &mut outputs);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn score_row_avx2(inputs: &RowInputs, row: usize, outputs: &mut RowOutputs) {
    score_row_portable(inputs, row, outputs);
}

#[inline(always)]
fn score_row_portable(inputs: &RowInputs, row: usize, outputs: &mut RowOutputs) {
    outputs.correlation.fill(0.0);
    correlate_row(inputs, row, outputs.correlation);
    normalise_row(inputs, row, outputs);
}

/// Integral images of B and B^2 with a zero first row and column.
fn integral_images(image: &[f32], width: usize, height: usize, scratch: &mut ScoreScratch) {
    let stride = width + 1;
    scratch.integral.clear();
    scratch.integral.resize(stride * (height + 1), 0.0);
    scratch.integral_sq.clear();
    scratch.integral_sq.resize(stride * (height + 1), 0.0);
    for row in 0..height {
        let (mut sum, mut sum_sq) = (0.0f64, 0.0f64);
        for col in 0..width {
            let value = f64::from(image[row * width + col]);
            sum += value;
            sum_sq += value * value;
            let here = (row + 1) * stride + col + 1;
            scratch.integral[here] = scratch.integral[here - stride] + sum;
            scratch.integral_sq[here] = scratch.integral_sq[here - stride] + sum_sq;
        }
    }
}

/// `out[col] = sum_{i,j} T'(i, j) B(row + i, col + j)` for one row of block positions. For each
/// template row, four template columns at a time are applied to a whole row of outputs, a loop
/// the compiler vectorises along the outputs.
#[inline(always)]
fn correlate_row(inputs: &RowInputs, row: usize, out: &mut [f32]) {
    let (side, width) = (inputs.side, inputs.width);
    let out_width = out.len();
    for i in 0..side {
        let image_row = &inputs.image[(row + i) * width..][..width];
        let template_row = &inputs.zero_mean[i * side..][..side];
        let mut j = 0;
        while j + KERNEL_COLUMNS <= side {
            let (t0, t1, t2, t3) = (
                template_row[j],
                template_row[j + 1],
                template_row[j + 2],
                template_row[j + 3],
            );
            let b0 = &image_row[j..][..out_width];
            let b1 = &image_row[j + 1..][..out_width];
            let b2 = &image_row[j + 2..][..out_width];
            let b3 = &image_row[j + 3..][..out_width];
            for c in 0..out_width {
                out[c] += t0 * b0[c] + t1 * b1[c] + t2 * b2[c] + t3 * b3[c];
            }
            j += KERNEL_COLUMNS;
        }
        for (jj, t) in template_row.iter().enumerate().skip(j) {
            let b = &image_row[jj..][..out_width];
            for c in 0..out_width {
                out[c] += t * b[c];
            }
        }
    }
}

/// Each block's mean and sigma from the integral images (the sum over a block is
/// `I(r+m, c+n) - I(r, c+n) - I(r+m, c) + I(r, c)`), and its ZNCC, `sum T'B / (m n sigmaT
/// sigmaB)`; a flat block gets [`FLAT_BLOCK_ZNCC`]. Written over whole rows of slices of the
/// same length, so that the compiler vectorises it.
#[inline(always)]
fn normalise_row(inputs: &RowInputs, row: usize, outputs: &mut RowOutputs) {
    let n = outputs.zncc.len();
    let (side, stride) = (inputs.side, inputs.width + 1);
    let corners = |table| block_corners(table, row * stride, (row + side) * stride, side, n);
    let [top_left, top_right, bottom_left, bottom_right] = corners(inputs.integral);
    let [sq_top_left, sq_top_right, sq_bottom_left, sq_bottom_right] = corners(inputs.integral_sq);
    let correlation = &outputs.correlation[..n];
    let (zncc, sigma_out, mean_out) = (
        &mut outputs.zncc[..n],
        &mut outputs.sigma[..n],
        &mut outputs.mean[..n],
    );
    for c in 0..n {
        let sum = bottom_right[c] - top_right[c] - bottom_left[c] + top_left[c];
        let sum_sq = sq_bottom_right[c] - sq_top_right[c] - sq_bottom_left[c] + sq_top_left[c];
        let mean = sum / inputs.area;
        let sigma = (sum_sq / inputs.area - mean * mean).max(0.0).sqrt();
        let score = (f64::from(correlation[c]) / (inputs.normaliser * sigma)).clamp(-1.0, 1.0);
        sigma_out[c] = sigma as f32;
        mean_out[c] = mean as f32;
        zncc[c] = if sigma < MIN_BLOCK_SIGMA_DN {
            FLAT_BLOCK_ZNCC
        } else {
            score as f32
        };
    }
}

/// The four corners' rows of `n` blocks `side` wide in an integral image: top-left, top-right,
/// bottom-left, bottom-right, the top row starting at `top` and the bottom one at `bottom`.
#[inline(always)]
fn block_corners(table: &[f64], top: usize, bottom: usize, side: usize, n: usize) -> [&[f64]; 4] {
    [
        &table[top..][..n],
        &table[top + side..][..n],
        &table[bottom..][..n],
        &table[bottom + side..][..n],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng, rngs::SmallRng};

    fn template() -> Template {
        let site = crate::calib::Calibration::nominal().unwrap().site;
        Template::from_rings(&site.fiducial_rings, 0.005)
    }

    /// A noisy image with the template pasted at `(col, row)` under gain and offset.
    fn scene(
        t: &Template,
        width: usize,
        height: usize,
        at: (usize, usize),
        gain: f32,
        offset: f32,
        seed: u64,
    ) -> Vec<f32> {
        let mut rng = SmallRng::seed_from_u64(seed);
        let mut image: Vec<f32> = (0..width * height)
            .map(|_| rng.random_range(20.0..120.0))
            .collect();
        let side = t.side_px();
        for r in 0..side {
            for c in 0..side {
                image[(at.1 + r) * width + at.0 + c] =
                    t.values()[r * side + c] * gain + offset + rng.random_range(-2.0..2.0);
            }
        }
        image
    }

    fn map_of(t: &Template, image: &[f32], width: usize, height: usize) -> ScoreMap {
        let mut map = ScoreMap::default();
        score_map(
            t,
            image,
            width,
            height,
            &mut ScoreScratch::default(),
            &mut map,
        );
        map
    }

    #[test]
    fn fast_form_agrees_with_the_eq7_reference_on_every_block() {
        let t = template();
        let (w, h) = (60, 45);
        let image = scene(&t, w, h, (20, 11), 0.7, 30.0, 1);
        let map = map_of(&t, &image, w, h);
        let mut worst: f64 = 0.0;
        for row in 0..map.height {
            for col in 0..map.width {
                let reference = nid_reference(&t, &image, w, col, row).unwrap();
                let fast = nid_from_zncc(&t, f64::from(map.at(col, row)));
                worst = worst.max((reference - fast).abs());
            }
        }
        // NID spans 0..4 m n = 900; f32 correlation keeps it within 0.01.
        assert!(worst < 1e-2, "worst |eps - eps_fast| = {worst}");
    }

    #[test]
    fn fast_form_ranks_blocks_like_the_reference() {
        let t = template();
        let (w, h) = (50, 40);
        let image = scene(&t, w, h, (9, 14), 1.3, -10.0, 2);
        let map = map_of(&t, &image, w, h);
        let n = map.width * map.height;
        let reference: Vec<f64> = (0..n)
            .map(|i| nid_reference(&t, &image, w, i % map.width, i / map.width).unwrap())
            .collect();
        let mut by_reference: Vec<usize> = (0..n).collect();
        by_reference.sort_by(|a, b| reference[*a].total_cmp(&reference[*b]));
        let mut by_fast: Vec<usize> = (0..n).collect();
        by_fast.sort_by(|a, b| map.zncc[*b].total_cmp(&map.zncc[*a]));
        assert_eq!(by_reference[0], 14 * map.width + 9);
        assert_eq!(by_fast[..10], by_reference[..10]);
    }

    #[test]
    fn score_is_invariant_to_gain_and_offset_of_the_block() {
        let t = template();
        let (w, h) = (40, 40);
        let image = scene(&t, w, h, (10, 10), 1.0, 0.0, 3);
        let scaled: Vec<f32> = image.iter().map(|v| v * 0.25 + 7.0).collect();
        let (a, b) = (map_of(&t, &image, w, h), map_of(&t, &scaled, w, h));
        for (x, y) in a.zncc.iter().zip(&b.zncc) {
            assert!((x - y).abs() < 1e-4);
        }
    }

    #[test]
    fn score_is_invariant_to_the_printed_gray_levels() {
        let t = template();
        // The same design printed with black 0.2 and white 0.9 instead of 0 and 0.6.
        let printed: Vec<f32> = t
            .values()
            .iter()
            .map(|v| 0.2 * 255.0 + v / 153.0 * 0.7 * 255.0)
            .collect();
        let side = t.side_px();
        let map = map_of(&t, &printed, side, side);
        assert!((map.at(0, 0) - 1.0).abs() < 1e-5);
        assert!(nid_reference(&t, &printed, side, 0, 0).unwrap() < 1e-6);
    }

    #[test]
    fn flat_blocks_never_match_and_give_no_nan() {
        let t = template();
        let side = t.side_px();
        let image = vec![128.0f32; (side + 4) * (side + 4)];
        let map = map_of(&t, &image, side + 4, side + 4);
        assert!(map.zncc.iter().all(|z| *z == FLAT_BLOCK_ZNCC));
        assert_eq!(nid_reference(&t, &image, side + 4, 0, 0), None);
    }

    #[test]
    fn subpixel_offset_finds_the_vertex_of_a_parabola() {
        let mut map = ScoreMap {
            width: 3,
            height: 3,
            zncc: vec![0.0; 9],
            block_sigma: vec![1.0; 9],
            block_mean: vec![1.0; 9],
        };
        // f(x) = 1 - (x - 0.3)^2 along columns; flat along rows.
        for c in 0..3 {
            let x = c as f32 - 1.0;
            for r in 0..3 {
                map.zncc[r * 3 + c] = 1.0 - (x - 0.3) * (x - 0.3);
            }
        }
        let [dc, dr] = map.subpixel_offset(1, 1);
        assert!((dc - 0.3).abs() < 1e-6 && dr == 0.0);
    }

    #[test]
    fn image_smaller_than_the_template_gives_an_empty_map() {
        let t = template();
        let map = map_of(&t, &[0.0; 16], 4, 4);
        assert_eq!((map.width, map.height), (0, 0));
    }
}
