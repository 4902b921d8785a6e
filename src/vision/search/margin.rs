//! A coarse peak's margin over its rivals in its subregion of the initial localisation, and
//! which blocks count as rivals. PAPER_NOTES, "Fiducial matching": the true match scores far
//! from every false one, and "that margin is what makes detection reliable".

use super::{CoarsePeak, CoarseScan, MatchViews};
use crate::vision::nid::ScoreMap;

/// Which blocks of a coarse scan compete with a peak for its margin ([`MatchViews::margin`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Competitors {
    /// Every block.
    All,
    /// Only blocks modulated and contrasted like a print: at least this block sigma over mean,
    /// and at least this block sigma, gray levels (the localiser's print gates).
    PrintLike {
        min_modulation: f64,
        min_contrast_dn: f64,
    },
}

impl Competitors {
    fn include(self, map: &ScoreMap, at: usize) -> bool {
        match self {
            Self::All => true,
            Self::PrintLike {
                min_modulation,
                min_contrast_dn,
            } => {
                let sigma_dn = f64::from(map.block_sigma[at]);
                sigma_dn >= min_contrast_dn
                    && sigma_dn >= min_modulation * f64::from(map.block_mean[at])
            }
        }
    }
}

impl MatchViews {
    /// The margin of a peak: the best ZNCC within one template radius of it (a peak found at a
    /// subregion's edge may lie just across it) minus the best ZNCC of the scan's `competitors`
    /// within `half_extent_m` (a square) but beyond twice that radius. Near 0, a look-alike
    /// competes.
    pub fn margin(
        &self,
        scan: &CoarseScan,
        peak: &CoarsePeak,
        half_extent_m: f64,
        competitors: Competitors,
    ) -> f64 {
        let half = (half_extent_m / self.coarse_grid().metres_per_px).ceil() as usize;
        let exclusion = self.coarse_template.half_px() as isize;
        let (col, row) = (peak.map_col as isize, peak.map_row as isize);
        let (mut own, mut runner_up) = (-1.0f32, -1.0f32);
        for r in peak.map_row.saturating_sub(half)..(peak.map_row + half + 1).min(scan.map.height) {
            for c in
                peak.map_col.saturating_sub(half)..(peak.map_col + half + 1).min(scan.map.width)
            {
                let (dc, dr) = (c as isize - col, r as isize - row);
                let score = scan.map.at(c, r);
                if dc * dc + dr * dr > 4 * exclusion * exclusion {
                    // The score first: most blocks cannot raise the runner-up anyway.
                    if score > runner_up && competitors.include(&scan.map, r * scan.map.width + c) {
                        runner_up = score;
                    }
                } else if dc * dc + dr * dr <= exclusion * exclusion {
                    own = own.max(score);
                }
            }
        }
        f64::from(own - runner_up)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calib::Calibration;
    use crate::vision::search::ViewConfig;

    /// A 41 x 41 coarse scan scoring 0.3 everywhere on texture of sigma 2 over mean 100, with
    /// a peak of 0.8 at its centre and one `rival` 0.79 block 15 pixels (75 mm) to its right.
    fn scan_with_rival(rival_sigma_dn: f32, rival_mean_dn: f32) -> (CoarseScan, CoarsePeak) {
        let side = 41;
        let mut map = ScoreMap {
            width: side,
            height: side,
            zncc: vec![0.3; side * side],
            block_sigma: vec![2.0; side * side],
            block_mean: vec![100.0; side * side],
        };
        let centre = 20 * side + 20;
        map.zncc[centre] = 0.8;
        map.zncc[centre + 15] = 0.79;
        map.block_sigma[centre + 15] = rival_sigma_dn;
        map.block_mean[centre + 15] = rival_mean_dn;
        let peak = CoarsePeak {
            world_xy_m: [0.0, 0.0],
            zncc: 0.8,
            map_col: 20,
            map_row: 20,
        };
        let scan = CoarseScan {
            map,
            typical_contrast_dn: 2.0,
            col0: 0,
            row0: 0,
        };
        (scan, peak)
    }

    #[test]
    fn a_rival_unlike_a_print_takes_the_margin_only_when_every_block_competes() {
        let calib = Calibration::nominal().unwrap();
        let views = MatchViews::new(&calib, ViewConfig::default());
        let print_like = Competitors::PrintLike {
            min_modulation: 0.15,
            min_contrast_dn: 3.0,
        };
        // Blurred texture: as contrasted as a print (sigma 10) but hardly modulated (0.1).
        let (scan, peak) = scan_with_rival(10.0, 100.0);
        let all = views.margin(&scan, &peak, 0.15, Competitors::All);
        assert!((all - 0.01).abs() < 1e-6, "{all}");
        // No block is print-like: the peak is measured against the floor of ZNCC, -1.
        let printed = views.margin(&scan, &peak, 0.15, print_like);
        assert!((printed - 1.8).abs() < 1e-6, "{printed}");
        // A second print (sigma 40 over mean 80) competes either way.
        let (scan, peak) = scan_with_rival(40.0, 80.0);
        let printed = views.margin(&scan, &peak, 0.15, print_like);
        assert!((printed - 0.01).abs() < 1e-6, "{printed}");
    }
}
