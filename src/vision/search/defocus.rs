//! The defocused templates a refinement also tries (issue 10: a real lens at 1.8 m spreads a
//! ring by up to 1.5 px): only about the sharp template's peak, and only where they can change
//! what the gates decide, so that a sharp camera pays almost nothing for them.

use super::{ContrastGate, MatchViews, SearchScratch};
use crate::vision::nid::score_map;
use crate::vision::template::Template;

/// Defocus (Gaussian sigma, real pixels) of the extra fine templates a refinement also tries:
/// a real lens focused for 1.8 m spreads up to ~1.5 px over the approach; the best-fitting
/// template wins, so a sharp camera loses nothing and a soft one keeps its score.
pub const DEFOCUS_BANK_SIGMA_PX: [f64; 2] = [0.8, 1.5];
/// Fine pixels about the sharp peak where the defocused templates are tried.
const DEFOCUS_BANK_RADIUS_PX: usize = 1;
/// Below this sharp ZNCC a defocused template cannot lift a match to acceptance (measured
/// gains: at most +0.15 on fiducials at 1.5 px of defocus), so it is not tried.
const DEFOCUS_BANK_MIN_SHARP_ZNCC: f64 = 0.5;
/// From this sharp ZNCC on the lens is in focus where it matters: the sharp match is kept.
const DEFOCUS_BANK_MAX_SHARP_ZNCC: f64 = 0.92;
/// The defocused templates are tried only on a block whose contrast ratio is at least this
/// share of what the caller's contrast gate asks ([`ContrastGate::min_ratio`]): the bank's peak
/// lies within a pixel of the sharp one, where a 29 x 29 block's sigma differs by a few percent,
/// so a block below it is refused whatever the bank scores. On `atrs bench`'s frames 80 % of the
/// bank's calls were on such texture (735 calls in 30 frames, 159 of them at 1.2 or more).
const DEFOCUS_BANK_CONTRAST_SHARE: f64 = 0.8;

impl MatchViews {
    /// The defocused templates about the sharp peak `(col, row, zncc)` of the fine map (the
    /// view is `view_width` wide): only the positions within [`DEFOCUS_BANK_RADIUS_PX`] of it
    /// (defocus spreads a ring symmetrically, so the peak stays put), and only when the sharp
    /// score and the block's contrast leave a defocused one a chance to matter. The winner's map
    /// is left in `scratch.bank_best`; returns its sub-view origin, peak and score when it beats
    /// the sharp.
    pub(super) fn defocused_peak(
        &self,
        (col, row, sharp_zncc): (usize, usize, f32),
        view_width: usize,
        contrast: ContrastGate,
        scratch: &mut SearchScratch,
    ) -> Option<(usize, usize, usize, usize, f32)> {
        let sharp = f64::from(sharp_zncc);
        if !(DEFOCUS_BANK_MIN_SHARP_ZNCC..DEFOCUS_BANK_MAX_SHARP_ZNCC).contains(&sharp) {
            return None;
        }
        let map = &scratch.fine_map;
        let sharp_sigma_dn = f64::from(map.block_sigma[row * map.width + col]);
        let contrast_floor_dn =
            DEFOCUS_BANK_CONTRAST_SHARE * contrast.min_ratio * contrast.typical_contrast_dn;
        if sharp_sigma_dn < contrast_floor_dn {
            return None;
        }
        let span = 2 * DEFOCUS_BANK_RADIUS_PX + 1;
        let col0 = col
            .saturating_sub(DEFOCUS_BANK_RADIUS_PX)
            .min(map.width.saturating_sub(span));
        let row0 = row
            .saturating_sub(DEFOCUS_BANK_RADIUS_PX)
            .min(map.height.saturating_sub(span));
        let side = self.fine_template.side_px() + span.min(map.width).min(map.height) - 1;
        scratch.bank_view.clear();
        for r in row0..row0 + side {
            let start = r * view_width + col0;
            scratch
                .bank_view
                .extend_from_slice(&scratch.view[start..start + side]);
        }
        let mut best: Option<(usize, usize, f32)> = None;
        for template in &self.defocused_templates {
            bank_score(template, side, scratch);
            let peak = scratch.bank_map.best_in(0, 0, side, side)?;
            if peak.2 > best.map_or(sharp_zncc, |b| b.2) {
                best = Some(peak);
                // The winner's map is kept; the next template scores into the other buffer.
                std::mem::swap(&mut scratch.bank_map, &mut scratch.bank_best);
            }
        }
        let (best_col, best_row, zncc) = best?;
        Some((col0, row0, best_col, best_row, zncc))
    }
}

/// Scores the `side x side` blocks about a sharp peak (`scratch.bank_view`) into `bank_map`.
fn bank_score(template: &Template, side: usize, scratch: &mut SearchScratch) {
    score_map(
        template,
        &scratch.bank_view,
        side,
        side,
        &mut scratch.score,
        &mut scratch.bank_map,
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calib::Calibration;
    use crate::sim::render::{Renderer, Scene};
    use crate::vision::search::ViewConfig;

    /// A typical block contrast of 1 gray level: the ratio is then the block's sigma itself.
    fn gate(min_ratio: f64) -> ContrastGate {
        ContrastGate {
            typical_contrast_dn: 1.0,
            min_ratio,
        }
    }

    #[test]
    fn a_defocused_fiducial_scores_higher_unless_its_block_is_too_faint_for_the_contrast_gate() {
        let calib = Calibration::nominal().unwrap();
        let views = MatchViews::new(&calib, ViewConfig::default());
        let pose = calib.site.handoff_pose;
        let scene = Scene {
            defocus_sigma_px: 1.5,
            ..Scene::chair_at(pose, 20.0, 3)
        };
        let frame = Renderer::new(&calib).render(&scene).unwrap();
        let centre_xy_m = pose.world_from_chair(calib.site.fiducials_chair_m[0]);
        let mut scratch = SearchScratch::default();
        let with_bank = views
            .refine(&frame, centre_xy_m, gate(1.5), &mut scratch)
            .unwrap();
        // A gate asking more contrast than the print has: the bank cannot change the verdict.
        let too_faint = with_bank.contrast_dn / DEFOCUS_BANK_CONTRAST_SHARE * 1.01;
        let sharp_only = views
            .refine(&frame, centre_xy_m, gate(too_faint), &mut scratch)
            .unwrap();
        assert!(
            with_bank.zncc > sharp_only.zncc + 0.01,
            "with the bank {:.3}, sharp only {:.3}",
            with_bank.zncc,
            sharp_only.zncc
        );
        assert!(sharp_only.zncc >= DEFOCUS_BANK_MIN_SHARP_ZNCC);
    }
}
