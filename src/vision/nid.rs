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
    score_map_around(template, image, (width, height), None, scratch, map);
}

/// Positions of a map already scored: `known` holds the scores of the blocks whose top-left
/// corner is at `(col, row) + at` in the map being filled, of the very same pixels.
#[derive(Debug, Clone, Copy)]
pub struct KnownScores<'a> {
    pub known: &'a ScoreMap,
    pub at: [usize; 2],
}

/// [`score_map`], copying the scores of `known` (when it lies inside the map) instead of
/// computing them again: a search window grown about the one already scanned computes only
/// its new border. Each block's correlation is summed in the same order wherever the image
/// starts; its mean and sigma come from integral images summed from another corner, which
/// may differ in the last bits.
pub fn score_map_around(
    template: &Template,
    image: &[f32],
    (width, height): (usize, usize),
    known: Option<KnownScores>,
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
    let known = known
        .filter(|k| k.at[0] + k.known.width <= map.width && k.at[1] + k.known.height <= map.height);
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
    let map_width = map.width;
    let rows = map
        .zncc
        .chunks_exact_mut(map_width)
        .zip(map.block_sigma.chunks_exact_mut(map_width))
        .zip(map.block_mean.chunks_exact_mut(map_width));
    for (row, ((zncc, sigma), mean)) in rows.enumerate() {
        let known_row = known.and_then(|k| {
            let known_row = row.checked_sub(k.at[1]).filter(|r| *r < k.known.height)?;
            Some((k, known_row))
        });
        let Some((k, known_row)) = known_row else {
            let outputs = RowOutputs {
                correlation: &mut scratch.correlation,
                zncc,
                sigma,
                mean,
            };
            score_row(&inputs, (row, 0), outputs);
            continue;
        };
        let (from, to) = (k.at[0], k.at[0] + k.known.width);
        let copied = known_row * k.known.width..(known_row + 1) * k.known.width;
        zncc[from..to].copy_from_slice(&k.known.zncc[copied.clone()]);
        sigma[from..to].copy_from_slice(&k.known.block_sigma[copied.clone()]);
        mean[from..to].copy_from_slice(&k.known.block_mean[copied]);
        for cols in [0..from, to..map_width] {
            if cols.is_empty() {
                continue;
            }
            let outputs = RowOutputs {
                correlation: &mut scratch.correlation[..cols.len()],
                zncc: &mut zncc[cols.clone()],
                sigma: &mut sigma[cols.clone()],
                mean: &mut mean[cols.clone()],
            };
            score_row(&inputs, (row, cols.start), outputs);
        }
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

/// One run of a row of block positions' results, each slice the run's length.
struct RowOutputs<'a> {
    correlation: &'a mut [f32],
    zncc: &'a mut [f32],
    sigma: &'a mut [f32],
    mean: &'a mut [f32],
}

/// Scores a run of one row of block positions, starting at `(row, col)`, with AVX2 when the CPU
/// has it.
fn score_row(inputs: &RowInputs, at: (usize, usize), mut outputs: RowOutputs) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // The crate's one unsafe site outside the `v4l` feature (Cargo.toml [lints]).
            // SAFETY: the CPU supports the features the function is compiled for (checked above).
            #[allow(unsafe_code)]
            unsafe {
                score_row_avx2(inputs, at, &mut outputs)
            };
            return;
        }
    }
    score_row_portable(inputs, at, &mut outputs);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn score_row_avx2(inputs: &RowInputs, at: (usize, usize), outputs: &mut RowOutputs) {
    score_row_portable(inputs, at, outputs);
}

#[inline(always)]
fn score_row_portable(inputs: &RowInputs, at: (usize, usize), outputs: &mut RowOutputs) {
    outputs.correlation.fill(0.0);
    correlate_row(inputs, at, outputs.correlation);
    normalise_row(inputs, at, outputs);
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

/// `out[k] = sum_{i,j} T'(i, j) B(row + i, col + k + j)` for a run of one row of block
/// positions. For each template row, four template columns at a time are applied to the whole
/// run of outputs, a loop the compiler vectorises along the outputs.
#[inline(always)]
fn correlate_row(inputs: &RowInputs, (row, col): (usize, usize), out: &mut [f32]) {
    let (side, width) = (inputs.side, inputs.width);
    let out_width = out.len();
    for i in 0..side {
        let image_row = &inputs.image[(row + i) * width + col..][..out_width + side - 1];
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
fn normalise_row(inputs: &RowInputs, (row, col): (usize, usize), outputs: &mut RowOutputs) {
    let n = outputs.zncc.len();
    let (side, stride) = (inputs.side, inputs.width + 1);
    let (top, bottom) = (row * stride + col, (row + side) * stride + col);
    let corners = |table| block_corners(table, top, bottom, side, n);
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
mod tests;
