//! Registration of one reference patch in a later frame: masked ZNCC (the NID of PAPER_NOTES
//! "Fiducial matching", `eps = 2 n (1 - ZNCC)`, restricted to the pixels of a fixed part), coarse
//! to fine. ZNCC is invariant to the gain and offset of the light, so a patch registers at 5 kLux
//! against a reference taken at 95; a shadow edge across a patch, or the chair over it, is not an
//! affine change and lowers the score, and the patch is then dropped.

use image::GrayImage;

/// Blocks with less spread than this under the mask are flat and never match, gray levels.
const MIN_SIGMA_DN: f64 = 0.5;
/// The score of a flat block or of no block at all.
pub const NO_MATCH_ZNCC: f64 = -1.0;

/// A gray image as `f32`, with its size.
#[derive(Debug, Clone)]
pub struct Plane {
    pub width: usize,
    pub height: usize,
    pub values: Vec<f32>,
}

impl Plane {
    pub fn of_image(image: &GrayImage) -> Self {
        Self {
            width: image.width() as usize,
            height: image.height() as usize,
            values: image.as_raw().iter().map(|v| f32::from(*v)).collect(),
        }
    }

    /// The 2 x 2 box average at half the resolution (pixel (c, r) covers (2c..2c+2, 2r..2r+2)).
    pub fn halved(&self) -> Self {
        let (width, height) = (self.width / 2, self.height / 2);
        let mut values = Vec::with_capacity(width * height);
        for row in 0..height {
            for col in 0..width {
                let at = |c: usize, r: usize| self.values[r * self.width + c];
                let (c, r) = (2 * col, 2 * row);
                values.push(0.25 * (at(c, r) + at(c + 1, r) + at(c, r + 1) + at(c + 1, r + 1)));
            }
        }
        Self {
            width,
            height,
            values,
        }
    }
}

/// A patch to register: the masked pixels' offsets from its centre and its zero-mean,
/// unit-norm values there.
#[derive(Debug, Clone)]
pub struct MaskedPatch {
    pub centre_px: [usize; 2],
    pub half_px: usize,
    /// (column offset, row offset, normalised value) of each pixel under the mask.
    taps: Vec<(isize, isize, f32)>,
}

impl MaskedPatch {
    /// The patch of `plane` centred on `centre_px` over the pixels where `mask(col, row)`; `None`
    /// when it is flat or has too few pixels under the mask to carry a pattern.
    pub fn cut(
        plane: &Plane,
        centre_px: [usize; 2],
        half_px: usize,
        mask: impl Fn(usize, usize) -> bool,
    ) -> Option<Self> {
        let side = 2 * half_px + 1;
        let [cu, cv] = centre_px;
        if cu < half_px
            || cv < half_px
            || cu + half_px >= plane.width
            || cv + half_px >= plane.height
        {
            return None;
        }
        let mut taps = Vec::with_capacity(side * side);
        for dv in -(half_px as isize)..=half_px as isize {
            for du in -(half_px as isize)..=half_px as isize {
                let (col, row) = (cu.wrapping_add_signed(du), cv.wrapping_add_signed(dv));
                if mask(col, row) {
                    taps.push((du, dv, plane.values[row * plane.width + col]));
                }
            }
        }
        if taps.len() < side * side / 4 {
            return None;
        }
        let n = taps.len() as f64;
        let mean = taps.iter().map(|t| f64::from(t.2)).sum::<f64>() / n;
        let norm = taps
            .iter()
            .map(|t| (f64::from(t.2) - mean).powi(2))
            .sum::<f64>()
            .sqrt();
        if norm < MIN_SIGMA_DN * n.sqrt() {
            return None;
        }
        for tap in &mut taps {
            tap.2 = ((f64::from(tap.2) - mean) / norm) as f32;
        }
        Some(Self {
            centre_px,
            half_px,
            taps,
        })
    }

    /// Masked ZNCC of the patch with `plane` when its centre is moved to `(col, row)`.
    pub fn zncc_at(&self, plane: &Plane, col: isize, row: isize) -> f64 {
        let half = self.half_px as isize;
        if col < half
            || row < half
            || col + half >= plane.width as isize
            || row + half >= plane.height as isize
        {
            return NO_MATCH_ZNCC;
        }
        let (mut sum, mut sum_sq, mut cross) = (0.0f64, 0.0f64, 0.0f64);
        for &(du, dv, t) in &self.taps {
            let value = plane.values[((row + dv) as usize) * plane.width + (col + du) as usize];
            sum += f64::from(value);
            sum_sq += f64::from(value) * f64::from(value);
            cross += f64::from(t * value);
        }
        let n = self.taps.len() as f64;
        let variance = (sum_sq - sum * sum / n).max(0.0);
        if variance < MIN_SIGMA_DN * MIN_SIGMA_DN * n {
            return NO_MATCH_ZNCC;
        }
        cross / variance.sqrt()
    }

    /// The scores of every centre within `radius_px` of `around` (row-major, side `2 r + 1`).
    pub fn scores_around(&self, plane: &Plane, around: [isize; 2], radius_px: usize) -> ScoreGrid {
        let r = radius_px as isize;
        let mut scores = Vec::with_capacity((2 * radius_px + 1).pow(2));
        for dv in -r..=r {
            for du in -r..=r {
                scores.push(self.zncc_at(plane, around[0] + du, around[1] + dv));
            }
        }
        ScoreGrid {
            around,
            radius_px,
            scores,
        }
    }
}

/// Scores of a patch over a square of centres.
#[derive(Debug, Clone)]
pub struct ScoreGrid {
    around: [isize; 2],
    radius_px: usize,
    scores: Vec<f64>,
}

impl ScoreGrid {
    fn side(&self) -> usize {
        2 * self.radius_px + 1
    }

    fn at(&self, index: usize) -> f64 {
        self.scores[index]
    }

    /// The best centre and its score.
    pub fn best(&self) -> ([isize; 2], f64) {
        let index = self.best_index();
        (self.centre_of(index), self.at(index))
    }

    fn best_index(&self) -> usize {
        (0..self.scores.len())
            .max_by(|a, b| self.at(*a).total_cmp(&self.at(*b)))
            .unwrap_or(0)
    }

    fn centre_of(&self, index: usize) -> [isize; 2] {
        let r = self.radius_px as isize;
        let side = self.side();
        [
            self.around[0] + (index % side) as isize - r,
            self.around[1] + (index / side) as isize - r,
        ]
    }

    /// The best score more than `exclusion_px` (per axis) from the best centre: a second peak
    /// close to the first means the patch could match in two places (a repeating tread).
    pub fn second_best(&self, exclusion_px: usize) -> f64 {
        let best = self.centre_of(self.best_index());
        (0..self.scores.len())
            .filter(|k| {
                let c = self.centre_of(*k);
                (c[0] - best[0]).unsigned_abs() > exclusion_px
                    || (c[1] - best[1]).unsigned_abs() > exclusion_px
            })
            .map(|k| self.at(k))
            .fold(NO_MATCH_ZNCC, f64::max)
    }

    /// The best centre refined to sub-pixel by a parabola through it and its neighbours, per
    /// axis (clamped to half a pixel; none at the grid's border).
    pub fn best_subpixel(&self) -> [f64; 2] {
        let index = self.best_index();
        let side = self.side();
        let (col, row) = (index % side, index / side);
        let centre = self.at(index);
        let fit = |before: f64, after: f64| {
            let curvature = before - 2.0 * centre + after;
            if curvature < 0.0 {
                (0.5 * (before - after) / curvature).clamp(-0.5, 0.5)
            } else {
                0.0
            }
        };
        let du = if col > 0 && col + 1 < side {
            fit(self.at(index - 1), self.at(index + 1))
        } else {
            0.0
        };
        let dv = if row > 0 && row + 1 < side {
            fit(self.at(index - side), self.at(index + side))
        } else {
            0.0
        };
        let best = self.centre_of(index);
        [best[0] as f64 + du, best[1] as f64 + dv]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A smooth pattern with structure in both directions.
    fn pattern(width: usize, height: usize, shift: [f64; 2], gain: f64, offset: f64) -> Plane {
        let values = (0..width * height)
            .map(|i| {
                let x = (i % width) as f64 - shift[0];
                let y = (i / width) as f64 - shift[1];
                let v = (x * 0.21).sin() * (y * 0.17).cos() + 0.5 * ((x + 2.0 * y) * 0.05).sin();
                (offset + gain * v) as f32
            })
            .collect();
        Plane {
            width,
            height,
            values,
        }
    }

    #[test]
    fn a_shifted_patch_registers_to_a_tenth_of_a_pixel_whatever_the_gain() {
        let reference = pattern(160, 120, [0.0, 0.0], 60.0, 100.0);
        let patch = MaskedPatch::cut(&reference, [80, 60], 15, |_, _| true).unwrap();
        let moved = pattern(160, 120, [3.4, -2.3], 15.0, 20.0);
        let grid = patch.scores_around(&moved, [80, 60], 8);
        let [u, v] = grid.best_subpixel();
        assert!((u - 83.4).abs() < 0.1 && (v - 57.7).abs() < 0.1, "{u} {v}");
        assert!(grid.best().1 > 0.99);
    }

    #[test]
    fn pixels_outside_the_mask_do_not_count() {
        let reference = pattern(160, 120, [0.0, 0.0], 60.0, 100.0);
        let left_half = |col: usize, _| col <= 80;
        let patch = MaskedPatch::cut(&reference, [80, 60], 15, left_half).unwrap();
        let mut moved = reference.clone();
        for row in 0..120 {
            for col in 81..160 {
                moved.values[row * 160 + col] = ((col * 7919 + row * 104_729) % 255) as f32;
            }
        }
        assert!(patch.zncc_at(&moved, 80, 60) > 0.999);
    }

    #[test]
    fn a_flat_patch_is_not_cut() {
        let flat = Plane {
            width: 40,
            height: 40,
            values: vec![7.0; 1600],
        };
        assert!(MaskedPatch::cut(&flat, [20, 20], 5, |_, _| true).is_none());
    }
}
