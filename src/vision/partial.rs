//! A fiducial partly covered while it is tracked: a hand, a strap or a bag over one armrest.
//!
//! Localisation never accepts part of a fiducial. At the handoff a fiducial is about 10 x 4
//! camera pixels, half of it 5 x 4: matched anywhere in a search window, half templates fitted
//! the covers' own corners as well as the print (README, "Not yet"). While tracking, the covered
//! fiducial's position is known to millimetres: its partner is found whole in the same frame and
//! the chair is rigid. There, and only over a few pixels about that prediction, the visible part
//! is matched with the template masked by a straight cover edge: a bank of edges at
//! [`EDGE_ORIENTATIONS`] directions and [`EDGE_OFFSETS_M`] distances from the centre, each scored
//! by ZNCC over the template pixels it leaves visible, the best mask and position winning.
//!
//! Masked ZNCC (PAPER_NOTES, "Fiducial matching", eq. 8 restricted to the visible set `V`):
//! `ZNCC_V = sum_V (T - muT_V) B / sqrt(sum_V (T - muT_V)^2 * sum_V (B - muB_V)^2)`. Over `V` it is
//! invariant to the light's gain and offset as the whole-template score is, and whatever lies
//! under the cover does not enter it.

use super::nid::{MIN_BLOCK_SIGMA_DN, nid_from_zncc};
use super::search::{Match, MatchViews, SearchScratch};
use super::template::Template;
use image::GrayImage;

/// Directions of the cover's edge in the bank: every 22.5 degrees, so that a real edge is
/// within 11.25 degrees of one (4 mm at the gray ring's outer edge, 21 mm out).
pub const EDGE_ORIENTATIONS: usize = 16;
/// Distances of the cover's edge from the fiducial's centre, towards the cover, metres. A flat
/// cover over a fraction `f` of the diameter has its edge at `(1 - 2 f) R` (R = 30 mm): 30 %
/// is 12 mm, 50 % is 0. None goes past the centre: masks that left less than half the print
/// visible fitted a cover's own corner (a bright corner on the dark pad looks like half the
/// gray ring at this resolution) and let the track follow a sliding cover.
pub const EDGE_OFFSETS_M: [f64; 3] = [0.012, 0.006, 0.0];
/// What a hidden template pixel costs in the choice of the mask, in the NID's units (a pixel's
/// squared normalised residual): a visible pixel of a well-matched print costs about 0.1, one
/// under a cover 1 or more. The mask and position of least `NID_V + cost * hidden` win, so a
/// mask hides what the cover hides and no more (by the best ZNCC alone the smallest masks won,
/// their few pixels fitting anywhere within 5 mm).
pub const HIDDEN_PIXEL_COST: f64 = 0.5;
/// Fine pixels searched each way about the predicted centre (5 mm at 2.5 mm/px): the
/// prediction from the whole partner is good to a few millimetres at 15 Hz, and a wider
/// window reached the cover's edge.
pub const SEARCH_RADIUS_PX: usize = 2;

/// One cover edge: the template pixels it leaves visible, the template's zero-mean values there
/// and their norm.
#[derive(Debug, Clone, PartialEq)]
struct CoverMask {
    /// Offsets of the visible pixels in a view [`CoverBank::view_side_px`] wide.
    view_offsets: Vec<usize>,
    /// `T - muT_V` at each visible pixel.
    template_zero_mean: Vec<f32>,
    /// `sqrt(sum_V (T - muT_V)^2)`.
    template_norm: f64,
    /// Share of the print's disc this mask leaves visible.
    visible_fraction: f64,
}

/// The best masked match in a view.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PartialPeak {
    /// Sub-pixel offset of the fiducial's centre from the view's centre, fine pixels.
    pub offset_px: [f64; 2],
    /// Masked ZNCC at the best integer position.
    pub zncc: f64,
    /// Standard deviation of the visible pixels there, gray levels.
    pub contrast_dn: f64,
    /// Mean of the visible pixels there, gray levels.
    pub mean_dn: f64,
    /// Share of the print's disc the winning mask leaves visible.
    pub visible_fraction: f64,
}

/// The masks of one template, for views `side + 2 SEARCH_RADIUS_PX` pixels square.
#[derive(Debug, Clone, PartialEq)]
pub struct CoverBank {
    template_side_px: usize,
    masks: Vec<CoverMask>,
}

impl CoverBank {
    /// The bank of `template` (sampled at `metres_per_px`) for a print of radius `print_radius_m`.
    pub fn new(template: &Template, metres_per_px: f64, print_radius_m: f64) -> Self {
        let side = template.side_px();
        let view_side = side + 2 * SEARCH_RADIUS_PX;
        let half = template.half_px() as f64;
        let mut masks = Vec::with_capacity(EDGE_ORIENTATIONS * EDGE_OFFSETS_M.len());
        for k in 0..EDGE_ORIENTATIONS {
            let angle_rad = std::f64::consts::TAU * k as f64 / EDGE_ORIENTATIONS as f64;
            let towards_cover = [angle_rad.cos(), angle_rad.sin()];
            for edge_m in EDGE_OFFSETS_M {
                let visible_at = |index: usize| {
                    let x_m = (index % side) as f64 - half;
                    let y_m = (index / side) as f64 - half;
                    let along_m = (x_m * towards_cover[0] + y_m * towards_cover[1]) * metres_per_px;
                    along_m < edge_m
                };
                masks.push(CoverMask::new(
                    template,
                    view_side,
                    print_radius_m / metres_per_px,
                    visible_at,
                ));
            }
        }
        Self {
            template_side_px: side,
            masks,
        }
    }

    /// Side of the square view [`best`](Self::best) scores, pixels.
    pub fn view_side_px(&self) -> usize {
        self.template_side_px + 2 * SEARCH_RADIUS_PX
    }

    /// The best mask and position in `view` (row-major, [`view_side_px`](Self::view_side_px)
    /// square), with a quadratic sub-pixel fit of that mask's scores; `None` when every block is
    /// flat.
    pub fn best(&self, view: &[f32]) -> Option<PartialPeak> {
        let span = 2 * SEARCH_RADIUS_PX + 1;
        let view_side = self.view_side_px();
        if view.len() < view_side * view_side {
            return None;
        }
        let template_px = (self.template_side_px * self.template_side_px) as f64;
        let mut best: Option<(usize, usize, Score, f64)> = None;
        for (index, mask) in self.masks.iter().enumerate() {
            let hidden_cost = HIDDEN_PIXEL_COST * (template_px - mask.view_offsets.len() as f64);
            for position in 0..span * span {
                let origin = (position / span) * view_side + position % span;
                let Some(score) = mask.score(view, origin) else {
                    continue;
                };
                let cost = 2.0 * mask.view_offsets.len() as f64 * (1.0 - score.zncc) + hidden_cost;
                if best.is_none_or(|(_, _, _, b)| cost < b) {
                    best = Some((index, position, score, cost));
                }
            }
        }
        let (index, position, score, _) = best?;
        let mask = &self.masks[index];
        let at = |col: usize, row: usize| {
            mask.score(view, row * view_side + col)
                .map_or(-1.0, |s| s.zncc)
        };
        let (col, row) = (position % span, position / span);
        let offset_px = [
            subpixel(col, span, |c| at(c, row)) - SEARCH_RADIUS_PX as f64,
            subpixel(row, span, |r| at(col, r)) - SEARCH_RADIUS_PX as f64,
        ];
        Some(PartialPeak {
            offset_px,
            zncc: score.zncc,
            contrast_dn: score.sigma_dn,
            mean_dn: score.mean_dn,
            visible_fraction: mask.visible_fraction,
        })
    }
}

impl MatchViews {
    /// Matches a partly covered fiducial about `predicted_xy_m` (within [`SEARCH_RADIUS_PX`]
    /// fine pixels) with the masked templates of each of [`MatchViews::cover_banks`], the best
    /// bank winning; the ZNCC, contrast and modulation are the visible part's.
    pub fn match_covered(
        &self,
        frame: &GrayImage,
        predicted_xy_m: [f64; 2],
        typical_contrast_dn: f64,
        scratch: &mut SearchScratch,
    ) -> Option<Match> {
        let side = self.cover_banks.first()?.view_side_px();
        let ([col, row], view) = self.warp_fine_square(frame, predicted_xy_m, side, scratch);
        let peak = self
            .cover_banks
            .iter()
            .filter_map(|bank| bank.best(view))
            .max_by(|a, b| a.zncc.total_cmp(&b.zncc))?;
        let world_xy_m = self.fine_grid().world_of(
            col as f64 + peak.offset_px[0],
            row as f64 + peak.offset_px[1],
        );
        Some(Match {
            world_xy_m,
            zncc: peak.zncc,
            nid: nid_from_zncc(&self.fine_template, peak.zncc),
            contrast_dn: peak.contrast_dn,
            modulation: peak.contrast_dn / peak.mean_dn.max(f64::EPSILON),
            contrast_ratio: peak.contrast_dn / typical_contrast_dn,
            visible_fraction: peak.visible_fraction,
        })
    }
}

/// A masked block's score and statistics.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Score {
    zncc: f64,
    sigma_dn: f64,
    mean_dn: f64,
}

impl CoverMask {
    fn new(
        template: &Template,
        view_side: usize,
        print_radius_px: f64,
        visible_at: impl Fn(usize) -> bool,
    ) -> Self {
        let side = template.side_px();
        let half = template.half_px() as f64;
        let visible: Vec<usize> = (0..side * side).filter(|&i| visible_at(i)).collect();
        let values = template.values();
        let mean = visible.iter().map(|&i| f64::from(values[i])).sum::<f64>()
            / visible.len().max(1) as f64;
        let template_zero_mean: Vec<f32> = visible
            .iter()
            .map(|&i| (f64::from(values[i]) - mean) as f32)
            .collect();
        let template_norm = template_zero_mean
            .iter()
            .map(|t| f64::from(*t).powi(2))
            .sum::<f64>()
            .sqrt();
        let in_print = |i: usize| {
            let (x, y) = ((i % side) as f64 - half, (i / side) as f64 - half);
            x.hypot(y) <= print_radius_px
        };
        let print_px = (0..side * side).filter(|&i| in_print(i)).count();
        let visible_print_px = visible.iter().filter(|&&i| in_print(i)).count();
        Self {
            view_offsets: visible
                .iter()
                .map(|&i| (i / side) * view_side + i % side)
                .collect(),
            template_zero_mean,
            template_norm,
            visible_fraction: visible_print_px as f64 / print_px.max(1) as f64,
        }
    }

    /// The masked ZNCC of the block whose top-left pixel is at `origin` in the view; `None` for
    /// a flat block (sigma below [`MIN_BLOCK_SIGMA_DN`]) or a flat mask.
    fn score(&self, view: &[f32], origin: usize) -> Option<Score> {
        let (mut sum, mut sum_sq, mut cross) = (0.0f64, 0.0f64, 0.0f64);
        for (offset, t) in self.view_offsets.iter().zip(&self.template_zero_mean) {
            let b = f64::from(view[origin + offset]);
            sum += b;
            sum_sq += b * b;
            cross += b * f64::from(*t);
        }
        let n = self.view_offsets.len() as f64;
        let variance = (sum_sq - sum * sum / n).max(0.0) / n;
        let sigma_dn = variance.sqrt();
        if sigma_dn < MIN_BLOCK_SIGMA_DN || self.template_norm <= f64::EPSILON {
            return None;
        }
        Some(Score {
            zncc: cross / (self.template_norm * sigma_dn * n.sqrt()),
            sigma_dn,
            mean_dn: sum / n,
        })
    }
}

/// The sub-pixel peak position about integer `at` in `0..span` of a sampled score: the vertex of
/// the parabola through it and its neighbours, within half a pixel (`at` itself at the border).
fn subpixel(at: usize, span: usize, score: impl Fn(usize) -> f64) -> f64 {
    if at == 0 || at + 1 >= span {
        return at as f64;
    }
    let (left, centre, right) = (score(at - 1), score(at), score(at + 1));
    let curvature = left - 2.0 * centre + right;
    if curvature >= 0.0 {
        return at as f64;
    }
    at as f64 + (0.5 * (left - right) / curvature).clamp(-0.5, 0.5)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calib::Calibration;

    const METRES_PER_PX: f64 = 0.0025;
    /// A cover's gray (the renderer's occluder albedo), gray levels.
    const COVER_DN: f32 = 115.0;

    fn bank_and_template() -> (CoverBank, Template) {
        let site = Calibration::nominal().expect("nominal calibration").site;
        let template = Template::from_rings(&site.fiducial_rings, METRES_PER_PX);
        let radius_m = site.fiducial_rings[0].radius_m;
        (CoverBank::new(&template, METRES_PER_PX, radius_m), template)
    }

    /// A view with the template pasted `shift_px` from its centre on the template's surround,
    /// and every pixel right of column `cover_from_col` (if any) painted over by a cover.
    fn view_with(
        bank: &CoverBank,
        template: &Template,
        shift_px: [usize; 2],
        cover_from_col: Option<usize>,
    ) -> Vec<f32> {
        let side = bank.view_side_px();
        let surround = template.values()[0];
        let mut view = vec![surround; side * side];
        let t = template.side_px();
        for (i, value) in template.values().iter().enumerate() {
            view[(shift_px[1] + i / t) * side + shift_px[0] + i % t] = *value;
        }
        if let Some(from) = cover_from_col {
            for (i, pixel) in view.iter_mut().enumerate() {
                if i % side >= from {
                    *pixel = COVER_DN;
                }
            }
        }
        view
    }

    #[test]
    fn the_uncovered_template_matches_itself_at_the_centre() {
        let (bank, template) = bank_and_template();
        let r = SEARCH_RADIUS_PX;
        let peak = bank
            .best(&view_with(&bank, &template, [r, r], None))
            .expect("a match");
        assert!(peak.zncc > 0.999, "zncc {}", peak.zncc);
        assert!(peak.offset_px.iter().all(|o| o.abs() < 0.05), "{peak:?}");
    }

    #[test]
    fn a_half_covered_print_is_found_at_its_own_centre_not_the_covers_edge() {
        let (bank, template) = bank_and_template();
        let r = SEARCH_RADIUS_PX;
        // Shifted one pixel right and two up; covered from its centre column rightwards.
        let shift = [r + 1, r - 2];
        let centre_col = shift[0] + template.half_px();
        let view = view_with(&bank, &template, shift, Some(centre_col + 1));
        let peak = bank.best(&view).expect("a match");
        assert!(peak.zncc > 0.95, "zncc {}", peak.zncc);
        assert!((peak.offset_px[0] - 1.0).abs() < 0.3, "{peak:?}");
        assert!((peak.offset_px[1] + 2.0).abs() < 0.3, "{peak:?}");
        assert!(peak.visible_fraction < 0.6, "{peak:?}");
    }

    #[test]
    fn a_print_covered_whole_is_not_matched() {
        let (bank, template) = bank_and_template();
        let r = SEARCH_RADIUS_PX;
        assert_eq!(
            bank.best(&view_with(&bank, &template, [r, r], Some(0))),
            None
        );
    }

    #[test]
    fn the_sub_pixel_peak_is_the_parabola_vertex() {
        // Samples of -(x - 2.3)^2 at 0..5.
        let at = subpixel(2, 5, |x| -(x as f64 - 2.3).powi(2));
        assert!((at - 2.3).abs() < 1e-9, "{at}");
        assert_eq!(subpixel(0, 5, |x| x as f64), 0.0);
    }
}
