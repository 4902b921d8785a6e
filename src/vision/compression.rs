//! How coarsely a frame was JPEG-compressed, read from the frame itself: the gray levels below
//! which its patterns were drawn by the codec rather than the scene.
//!
//! A JPEG (an MJPEG camera, or a still saved as JPEG once) stores each 8 x 8 block's DCT
//! coefficients as integer multiples of a quantisation step `Q(u, v)`. In a dark frame the
//! print and the ground differ by a few gray levels, one or two steps of the lowest
//! coefficients: what is left of a block is then one of the codec's own cosine patterns, and a
//! few of them side by side look like a ring at the print's scale (10 x 4 camera pixels, about one
//! block). Measured: through the renderer at 1-20 kLux and JPEG q20-75, 25 of 2,400 stills gave a
//! wrong pose, 9 of them on an empty site, every one of them from matches whose contrast was at
//! most 1.8 of [`step_sigma_dn`]'s steps (all but one at most 1.04). With matches of less than
//! two steps refused (`DetectConfig::min_compression_steps`): none of those 2,400 and none of
//! 1,200 new stills (1.5-12 kLux, q25-85, linear, sRGB and gamma 0.6, seed 7) is wrong.
//!
//! The decoded frame still shows its steps: the lowest AC coefficients `F(0, 1)` and `F(1, 0)`
//! (JPEG's orthonormal DCT, PAPER_NOTES does not cover it: `F(u, v) = C(u) C(v) / 4 *
//! sum_x sum_y f(x, y) cos((2x + 1) u pi / 16) cos((2y + 1) v pi / 16)`) of its blocks lie on
//! the lattice `k Q` to within the decoder's rounding and integer inverse DCT (up to 1.5),
//! where a frame that never went through JPEG has them anywhere. The step is the largest `Q` whose lattice holds nearly
//! every coefficient that is not zero.

use image::GrayImage;
use std::cell::OnceCell;

/// The codec's block side, pixels.
const BLOCK_PX: usize = 8;
/// The largest step looked for: Annex K's `F(0, 1)` step of 11 at quality 50 is 28 at quality
/// 20 and 55 at quality 10.
const MAX_STEP: u32 = 64;
/// Steps below this are not told from the decoder's rounding: the tolerance about every multiple
/// of a step of 5 already holds 76 % of coefficients spread evenly (a step of 4 is quality 80
/// or more, whose patterns are half a gray level).
const MIN_STEP: u32 = 5;
/// A coefficient is on the lattice when within `LATTICE_TOLERANCE + LATTICE_TOLERANCE_PER_STEP *
/// step` of a multiple of the step. The pixels' rounding and the decoder's integer inverse DCT
/// move a coefficient by up to 1.5 (a q70 frame's step of 7 read as 5.7 to 8.7); clipping at
/// black pulls one step's coefficient in by up to a tenth of it (30 read as 28.5 in dark
/// frames). A share alone let a step of 28.5 pass as one of 33.
const LATTICE_TOLERANCE: f32 = 1.6;
const LATTICE_TOLERANCE_PER_STEP: f32 = 0.06;
/// Share of the nonzero coefficients that must be on a step's lattice for the frame to be read
/// as quantised by it (on rendered stills at q20-75: 0.93-1.0 at the true step; frames never
/// compressed, or only median or bilateral filtered: no step passes).
const MIN_ON_LATTICE: f64 = 0.9;
/// Fewest nonzero coefficients a step is judged on: fewer could sit on a larger lattice by
/// chance (they then overstate the step, which only makes the floor stricter). A 1 kLux frame
/// at q35 has 20-70 in its 12,288 blocks.
const MIN_NONZERO: usize = 20;
/// Strips of blocks read first: every eighth (12 of a 768-row frame's 96). Every sixteenth was
/// too few to tell on frames never compressed at 3-5 kLux, which then read the whole frame.
const SAMPLED_STRIP_STRIDE: usize = 8;
/// Coefficients off the zero multiple a sample of strips must judge on to show that no step
/// refuses a match.
const MIN_CONCLUSIVE: usize = 150;
/// No step quantised coefficients of which its lattice holds less than this share (a
/// compressed frame's true step holds 0.93-1.0).
const MAX_UNCOMPRESSED_SHARE: f64 = 0.8;
/// No step quantised coefficients of which its lattice, zero included, holds less than this
/// share of those off zero. Measured on 3,335 dim JPEG stills with a step (1-20 kLux, q20-75):
/// the true step holds 0.88-1.0 in the whole frame, and 0.84-1.0 in every eighth strip where
/// those hold at least [`MIN_CONCLUSIVE`] coefficients off zero. On 378 stills never compressed
/// (some blurred, median or bilateral filtered), no step from 9 to 64 holds more than 0.47.
const MAX_UNCOMPRESSED_SHARE_OFF_ZERO: f64 = 0.65;
/// Coefficients under this are the decoder's rounding about zero, on any lattice.
const ROUNDING_ZERO: f32 = 0.5;
/// Histogram bins per unit of coefficient: the lattice test counts whole bins, so each step's
/// test costs a few lookups however many blocks the frame has.
const BINS_PER_UNIT: f32 = 8.0;
/// Standard deviation over a block of the pattern of one step of `F(0, 1)` or `F(1, 0)`: its
/// amplitude is `Q / (4 sqrt 2)`, over a cosine in one axis (`/ sqrt 2`), so `Q / 8`.
const STEP_SIGMA_PER_Q: f64 = 0.125;

/// The gray-level standard deviation of one quantisation step of the frame's lowest AC
/// coefficients, or `None` when the frame shows no JPEG quantisation.
pub fn step_sigma_dn(frame: &GrayImage) -> Option<f64> {
    let [vertical, horizontal] = lowest_ac_coefficients(frame, 1).map(|m| Histogram::of(&m));
    // The better-sampled coefficient decides: few samples overstate the step.
    let estimates = [estimated_step(&vertical), estimated_step(&horizontal)];
    let (step, _) = estimates
        .into_iter()
        .flatten()
        .max_by_key(|&(_, samples)| samples)?;
    Some(STEP_SIGMA_PER_Q * f64::from(step))
}

/// The least contrast a match may have in one frame: `steps` of its compression's step. The
/// frame is read only when a candidate is dim enough for the floor to matter, an eighth of it
/// first (a whole 1024 x 768 frame takes 0.26-0.5 ms, the more the fewer its blocks quantised
/// to zero).
#[derive(Debug)]
pub(crate) struct CompressionFloor<'a> {
    frame: &'a GrayImage,
    steps: f64,
    /// Every [`SAMPLED_STRIP_STRIDE`]-th strip's coefficients, read first.
    sampled: OnceCell<[Histogram; 2]>,
    /// [`step_sigma_dn`] of the whole frame.
    step_sigma_dn: OnceCell<Option<f64>>,
}

impl<'a> CompressionFloor<'a> {
    pub(crate) fn new(frame: &'a GrayImage, steps: f64) -> Self {
        Self {
            frame,
            steps,
            sampled: OnceCell::new(),
            step_sigma_dn: OnceCell::new(),
        }
    }

    /// `Err(floor)` when `contrast_dn` is under the frame's floor.
    ///
    /// Only steps from `contrast / (steps * Q-sigma)` up could refuse it. Every eighth strip of
    /// the frame settles most frames: when none of the lattices of those steps holds its
    /// coefficients, the frame has none of them (in a compressed frame every coefficient off
    /// zero is a nonzero multiple of the true step, and lies on it), and only when they cannot
    /// tell is the whole frame read.
    pub(crate) fn admits(&self, contrast_dn: f64) -> Result<(), f64> {
        // Steps of at most `contrast / (steps * Q-sigma)` set a floor at or under the contrast.
        let admitting_steps = contrast_dn / (self.steps * STEP_SIGMA_PER_Q);
        // NaN (no floor at all and no contrast) admits too.
        if admitting_steps.is_nan() || admitting_steps >= f64::from(MAX_STEP) {
            return Ok(());
        }
        let smallest_refusing = admitting_steps.floor() as u32 + 1;
        let sampled = self.sampled.get_or_init(|| {
            lowest_ac_coefficients(self.frame, SAMPLED_STRIP_STRIDE).map(|m| Histogram::of(&m))
        });
        if sampled
            .iter()
            .all(|h| has_no_step_from(h, smallest_refusing.max(MIN_STEP)))
        {
            return Ok(());
        }
        let floor_dn = self.step_sigma_dn().map_or(0.0, |sigma| self.steps * sigma);
        if contrast_dn < floor_dn {
            Err(floor_dn)
        } else {
            Ok(())
        }
    }

    /// The gray-level standard deviation of one of the frame's quantisation steps
    /// ([`step_sigma_dn`]), `None` when it shows none; the whole frame is read, once.
    pub(crate) fn step_sigma_dn(&self) -> Option<f64> {
        *self.step_sigma_dn.get_or_init(|| step_sigma_dn(self.frame))
    }
}

/// `|F(0, 1)|` (a cosine down the block) and `|F(1, 0)|` (across it) of the whole 8 x 8 blocks
/// of every `strip_stride`-th strip of blocks, those above the rounding about zero.
fn lowest_ac_coefficients(frame: &GrayImage, strip_stride: usize) -> [Vec<f32>; 2] {
    let (width, height) = (frame.width() as usize, frame.height() as usize);
    let blocks_across = width / BLOCK_PX;
    let basis = first_cosine();
    let (mut vertical, mut horizontal) = (Vec::new(), Vec::new());
    // One strip of blocks at a time: its columns' sums (a whole row added at once) and each
    // block's row sums (8 pixels each), both at most 8 x 255.
    let mut column_sums = vec![0u16; blocks_across * BLOCK_PX];
    let mut row_sums = vec![[0u16; BLOCK_PX]; blocks_across];
    for strip in (0..height / BLOCK_PX).step_by(strip_stride.max(1)) {
        column_sums.fill(0);
        for y in 0..BLOCK_PX {
            let start = (strip * BLOCK_PX + y) * width;
            let row = &frame.as_raw()[start..start + blocks_across * BLOCK_PX];
            for (sum, &value) in column_sums.iter_mut().zip(row) {
                *sum += u16::from(value);
            }
            for (sums, pixels) in row_sums.iter_mut().zip(row.chunks_exact(BLOCK_PX)) {
                sums[y] = pixels.iter().map(|&value| u16::from(value)).sum();
            }
        }
        for (sums, columns) in row_sums.iter().zip(column_sums.chunks_exact(BLOCK_PX)) {
            // Only the coefficients that are not zero say anything about the step.
            for (coefficient, kept) in [
                (first_coefficient(sums, &basis), &mut vertical),
                (first_coefficient(columns, &basis), &mut horizontal),
            ] {
                if coefficient > ROUNDING_ZERO {
                    kept.push(coefficient);
                }
            }
        }
    }
    [vertical, horizontal]
}

/// `|F(0, 1)|` from a block's row sums, or `|F(1, 0)|` from its column sums: `C(0) C(1) / 4`
/// (the orthonormal scale, `C(0) = 1 / sqrt 2`) times the sums weighted by the first cosine.
fn first_coefficient(sums: &[u16], basis: &[f32; BLOCK_PX]) -> f32 {
    let scale = std::f32::consts::FRAC_1_SQRT_2 / 4.0;
    let weighted: f32 = sums.iter().zip(basis).map(|(&s, c)| f32::from(s) * c).sum();
    (scale * weighted).abs()
}

/// `cos((2i + 1) pi / 16)` for i in 0..8.
fn first_cosine() -> [f32; BLOCK_PX] {
    std::array::from_fn(|i| ((2 * i + 1) as f32 * std::f32::consts::PI / 16.0).cos())
}

/// Coefficient magnitudes binned at [`BINS_PER_UNIT`], with running totals.
#[derive(Debug)]
struct Histogram {
    /// `below[i]`: how many magnitudes fall in bins `0..i`.
    below: Vec<usize>,
}

impl Histogram {
    fn of(magnitudes: &[f32]) -> Self {
        let bin = |m: f32| (m * BINS_PER_UNIT) as usize;
        let bins = magnitudes.iter().map(|&m| bin(m) + 1).max().unwrap_or(0);
        let mut counts = vec![0usize; bins];
        for &m in magnitudes {
            counts[bin(m)] += 1;
        }
        let below = std::iter::once(0)
            .chain(counts.iter().scan(0, |total, &c| {
                *total += c;
                Some(*total)
            }))
            .collect();
        Self { below }
    }

    /// How many magnitudes have their bin's centre strictly between `low` and `high`.
    fn between(&self, low: f32, high: f32) -> usize {
        // Bin i's centre (i + 0.5) / BINS_PER_UNIT is above `low` from the first i past
        // `low * BINS_PER_UNIT - 0.5`, and below `high` up to the last i before
        // `high * BINS_PER_UNIT - 0.5`.
        let first = ((low * BINS_PER_UNIT - 0.5).floor() + 1.0).max(0.0) as usize;
        let end = ((high * BINS_PER_UNIT - 0.5).ceil().max(0.0) as usize).min(self.below.len() - 1);
        self.below[end.max(first.min(end))] - self.below[first.min(end)]
    }

    /// The largest magnitude's bin's upper edge.
    fn top(&self) -> f32 {
        (self.below.len() - 1) as f32 / BINS_PER_UNIT
    }
}

/// The largest step whose lattice holds nearly all the nonzero coefficients, with how many
/// coefficients it was judged on.
fn estimated_step(histogram: &Histogram) -> Option<(u32, usize)> {
    (MIN_STEP..=MAX_STEP).rev().find_map(|step| {
        // Judged on the coefficients not quantised to zero (above half the step).
        let nonzero = nonzero_for(histogram, step);
        let share = share_of(on_lattice(histogram, step), nonzero);
        (nonzero >= MIN_NONZERO && share >= MIN_ON_LATTICE).then_some((step, nonzero))
    })
}

/// Whether enough coefficients off the zero multiple of `smallest` ([`MIN_CONCLUSIVE`]) show
/// that no step from `smallest` up quantised them. Such a step is refuted when its lattice holds
/// under [`MAX_UNCOMPRESSED_SHARE`] of the coefficients it did not quantise to zero, or, its
/// zero included, under [`MAX_UNCOMPRESSED_SHARE_OFF_ZERO`] of all those off zero. In a frame
/// quantised by it every coefficient off zero sits on a nonzero multiple; a frame never
/// compressed has the sensor's noise between zero and the first multiple, which a dim frame,
/// with few coefficients above half a step, shows where the nonzero multiples alone could not.
fn has_no_step_from(histogram: &Histogram, smallest: u32) -> bool {
    let judged = histogram.between(lattice_tolerance(smallest), f32::INFINITY);
    judged >= MIN_CONCLUSIVE
        && (smallest..=MAX_STEP).all(|step| {
            let on = on_lattice(histogram, step);
            let nonzero = nonzero_for(histogram, step);
            let off_zero = histogram.between(lattice_tolerance(step), f32::INFINITY);
            nonzero < MIN_NONZERO
                || share_of(on, nonzero) < MAX_UNCOMPRESSED_SHARE
                || share_of(on, off_zero) < MAX_UNCOMPRESSED_SHARE_OFF_ZERO
        })
}

/// How far from a multiple of `step` a coefficient may lie and still be on its lattice.
fn lattice_tolerance(step: u32) -> f32 {
    LATTICE_TOLERANCE + LATTICE_TOLERANCE_PER_STEP * step as f32
}

/// How many coefficients `step` does not quantise to zero: those above half of it.
fn nonzero_for(histogram: &Histogram, step: u32) -> usize {
    histogram.between(0.5 * step as f32, f32::INFINITY)
}

/// How many coefficients lie on a nonzero multiple of `step` (within [`lattice_tolerance`]; all
/// of them are above half the step and off zero, so they are a share of either count).
fn on_lattice(histogram: &Histogram, step: u32) -> usize {
    let q = step as f32;
    let tolerance = lattice_tolerance(step);
    let multiples = (histogram.top() / q).ceil() as usize + 1;
    (1..=multiples)
        .map(|k| k as f32 * q)
        .map(|centre| histogram.between(centre - tolerance, centre + tolerance))
        .sum()
}

/// `part` over `whole`, 0 of none.
fn share_of(part: usize, whole: usize) -> f64 {
    part as f64 / whole.max(1) as f64
}

#[cfg(test)]
mod tests;
