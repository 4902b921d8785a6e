//! Initial localisation (PAPER_NOTES, "Initial localisation"): a tessellated search window about
//! the handoff site (or a prior), the best candidate of each subregion, pair validation, lowest
//! summed NID, up to two window expansions, then not-found with a reason.

mod config;
mod marks;
mod outshone;
mod pairs;
use outshone::outshone;
use pairs::PairTally;

use super::compression::CompressionFloor;
pub use super::not_found::{Gate, NotFound, Rejected, Strongest};
use super::search::{
    CoarsePeak, CoarseScan, Competitors, ContrastGate, Match, MatchViews, SearchScratch, WorldRect,
};
use crate::calib::SiteCalib;
use crate::geometry::{Pose, pose_from_point_pair, wrap_angle};
pub use config::DetectConfig;
use nalgebra::Vector3;
use serde::Serialize;

/// Where the search window sits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SearchPrior {
    /// About the site's handoff pose, with its tolerance box (the default).
    Handoff,
    /// About a known pose (last pose after a loss, docked pose before undocking), with a box of
    /// the handoff tolerance's size.
    Near(Pose),
}

/// One fiducial as reported (CONTRACT.md `fiducials` entries, plus diagnosis fields).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FiducialObservation {
    pub u_px: f64,
    pub v_px: f64,
    pub x_m: f64,
    pub y_m: f64,
    pub nid: f64,
    pub zncc: f64,
    /// Peak ZNCC minus the best ZNCC of its search region away from the peak: how unambiguous
    /// the detection is (near 0: a look-alike competes). 0 for a covered fiducial matched while
    /// tracking, where no competitor is searched for.
    pub margin: f64,
    /// Standard deviation of the matched block, gray levels.
    pub contrast_dn: f64,
    /// Standard deviation over mean of the matched block (light-independent print contrast).
    pub modulation: f64,
    /// The block's contrast over the search window's median block contrast.
    pub contrast_ratio: f64,
    /// Share of the print that was matched: 1 whole, less when partly covered while tracked.
    pub visible_fraction: f64,
}

/// A found chair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Localisation {
    pub pose: Pose,
    /// Left armrest first, as `fiducials_chair_m`.
    pub fiducials: [FiducialObservation; 2],
}

/// The result of looking for the chair in one frame.
pub type Outcome = Result<Localisation, NotFound>;

/// A candidate: a refined match and its margin (computed only for reported fiducials).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Candidate {
    pub matched: Match,
    pub coarse: CoarsePeak,
    pub margin: f64,
}

/// The localiser: the window geometry of the site and the detection thresholds.
#[derive(Debug, Clone)]
pub struct Localiser {
    site: SiteCalib,
    config: DetectConfig,
    /// Subregion side, metres: half the fiducial spacing, so at most one fiducial per subregion.
    tile_m: f64,
}

impl Localiser {
    pub fn new(site: &SiteCalib, config: DetectConfig) -> Self {
        Self {
            site: site.clone(),
            config,
            tile_m: 0.5 * site.fiducial_spacing_m(),
        }
    }

    pub fn config(&self) -> &DetectConfig {
        &self.config
    }

    pub fn site(&self) -> &SiteCalib {
        &self.site
    }

    /// The pose the search window is centred on.
    fn reference(&self, prior: SearchPrior) -> Pose {
        match prior {
            SearchPrior::Handoff => self.site.handoff_pose,
            SearchPrior::Near(pose) => pose,
        }
    }

    /// Searches the frame, expanding the window up to `max_expansions` times; `compression` is
    /// the frame's floor, which a tracker that has just tried the frame has already read.
    pub(crate) fn locate(
        &self,
        views: &MatchViews,
        (frame, compression): (&image::GrayImage, &CompressionFloor),
        prior: SearchPrior,
        scratch: &mut SearchScratch,
        scan: &mut CoarseScan,
    ) -> Outcome {
        let reference = self.reference(prior);
        let mut rect = self.window_about(reference);
        let mut outcome = Err(NotFound::NoCandidate {
            best: None,
            expansions: 0,
        });
        for expansions in 0..=self.config.max_expansions {
            // Each expansion repairs what it reads: a pixel's repair depends on the frame alone,
            // so the part of the view a grown scan keeps is the same as if read again.
            let frame = &*views.repaired(frame, &[rect]);
            if expansions == 0 {
                views.coarse_scan(frame, rect, scratch, scan);
            } else {
                views.coarse_scan_grown(frame, rect, scratch, scan);
            }
            let candidates = self.candidates(views, frame, scratch, scan);
            outcome = self.best_pair(views, scan, &candidates, compression, reference, expansions);
            if outcome.is_ok() {
                break;
            }
            rect = rect.grown(self.tile_m);
        }
        outcome
    }

    /// The first window a search with `prior` scans (PAPER_NOTES "Initial localisation": W).
    pub fn search_window(&self, prior: SearchPrior) -> WorldRect {
        self.window_about(self.reference(prior))
    }

    /// The window: the bounding box of both fiducials over a grid of poses in the prior's box.
    fn window_about(&self, centre: Pose) -> WorldRect {
        let [tx, ty, tt] = self.site.handoff_tolerance;
        let n = self.config.window_samples_per_axis.max(2);
        let steps = |half: f64| (0..n).map(move |i| -half + 2.0 * half * i as f64 / (n - 1) as f64);
        let mut min = [f64::INFINITY; 2];
        let mut max = [f64::NEG_INFINITY; 2];
        for dx in steps(tx) {
            for dy in steps(ty) {
                for dt in steps(tt) {
                    let pose = Pose::new(centre.x_m + dx, centre.y_m + dy, centre.theta_rad + dt);
                    for fiducial in &self.site.fiducials_chair_m {
                        let p = pose.world_from_chair(*fiducial);
                        for axis in 0..2 {
                            min[axis] = min[axis].min(p[axis]);
                            max[axis] = max[axis].max(p[axis]);
                        }
                    }
                }
            }
        }
        WorldRect {
            min_xy_m: min,
            max_xy_m: max,
        }
    }

    /// The best coarse peak of every subregion of the window `scan` scanned, refined in the fine
    /// view and de-duplicated.
    fn candidates(
        &self,
        views: &MatchViews,
        frame: &image::GrayImage,
        scratch: &mut SearchScratch,
        scan: &CoarseScan,
    ) -> Vec<Candidate> {
        let marks = marks::painted_marks_on_plane(&self.site, &views.camera);
        let tile_px = ((self.tile_m / views.coarse_grid().metres_per_px) as usize).max(1);
        let mut candidates: Vec<Candidate> = Vec::new();
        for row0 in (0..scan.map.height).step_by(tile_px) {
            for col0 in (0..scan.map.width).step_by(tile_px) {
                let Some(peak) =
                    views.coarse_peak(scan, col0..col0 + tile_px, row0..row0 + tile_px)
                else {
                    continue;
                };
                if peak.zncc < self.config.coarse_candidate_min_zncc {
                    continue;
                }
                let contrast = ContrastGate {
                    typical_contrast_dn: scan.typical_contrast_dn,
                    min_ratio: self.config.min_contrast_ratio,
                };
                let Some(candidate) = refine_candidate(views, frame, peak, contrast, scratch)
                else {
                    continue;
                };
                let on_mark = |(centre_xy_m, radius_m): &([f64; 2], f64)| {
                    distance_m(*centre_xy_m, candidate.matched.world_xy_m) <= *radius_m
                };
                if !marks.iter().any(on_mark) {
                    merge_candidate(&mut candidates, candidate, self.site.fiducial_radius_m());
                }
            }
        }
        candidates
    }

    /// Lowest summed NID over valid pairs (PAPER_NOTES: spacing within tolerance and pixel
    /// distance above max(m, n)); the assignment of left/right is the one whose heading is
    /// closer to the reference.
    fn best_pair(
        &self,
        views: &MatchViews,
        scan: &CoarseScan,
        candidates: &[Candidate],
        compression: &CompressionFloor,
        reference: Pose,
        expansions: usize,
    ) -> Outcome {
        let (mut accepted, mut refused) = (Vec::new(), Vec::<Rejected>::new());
        for candidate in candidates {
            match self.gate(views, scan, candidate, compression) {
                Ok(passed) => accepted.push(passed),
                Err(rejected) => refused.push(rejected),
            }
        }
        if accepted.is_empty() {
            return Err(NotFound::NoCandidate {
                best: refused
                    .into_iter()
                    .reduce(|best, r| if r.zncc > best.zncc { r } else { best }),
                expansions,
            });
        }
        let min_separation_m =
            views.fine_template_side_px() as f64 * views.fine_grid().metres_per_px;
        let mut tally = PairTally::default();
        let best = self.best_valid_pair(&accepted, min_separation_m, reference, &mut tally);
        let (a, b) = best.ok_or_else(|| {
            let found_xy_m: Vec<[f64; 2]> = accepted.iter().map(|c| c.matched.world_xy_m).collect();
            NotFound::NoValidPair {
                candidates: accepted.len(),
                strongest: strongest(&accepted),
                closest_spacing_error_m: tally.closest_spacing_error_m,
                unlike_pairs: tally.unlike,
                turned_pairs: tally.turned,
                outshone_pairs: tally.outshone,
                partner_refused: Rejected::best_at_spacing(
                    &refused,
                    &found_xy_m,
                    self.site.fiducial_spacing_m(),
                    self.config.pair_distance_tolerance_m,
                )
                .map(Box::new),
                expansions,
            }
        })?;
        Ok(self.assemble(views, &a, &b, reference))
    }

    /// The per-candidate tests in order (score, modulation, contrast, compression, margin): the
    /// candidate with its margin, or what rejected it with the numbers.
    fn gate(
        &self,
        views: &MatchViews,
        scan: &CoarseScan,
        candidate: &Candidate,
        compression: &CompressionFloor,
    ) -> Result<Candidate, Rejected> {
        let matched = &candidate.matched;
        let rejected = |gate: Gate, threshold: f64, margin: Option<f64>| Rejected {
            world_xy_m: matched.world_xy_m,
            zncc: matched.zncc,
            contrast_dn: matched.contrast_dn,
            modulation: matched.modulation,
            contrast_ratio: matched.contrast_ratio,
            margin,
            gate,
            threshold,
        };
        let min_modulation = self.config.min_modulation_fraction * views.design_modulation;
        if matched.zncc < self.config.accept_min_zncc {
            return Err(rejected(Gate::Score, self.config.accept_min_zncc, None));
        }
        if matched.modulation < min_modulation {
            return Err(rejected(Gate::Modulation, min_modulation, None));
        }
        if matched.contrast_ratio < self.config.min_contrast_ratio {
            return Err(rejected(
                Gate::Contrast,
                self.config.min_contrast_ratio,
                None,
            ));
        }
        if let Err(floor_dn) = compression.admits(matched.contrast_dn) {
            return Err(rejected(Gate::Compression, floor_dn, None));
        }
        // The margin scans a whole subregion of the map: only for what passed the rest.
        // Only what could be a print competes: a defocused lens blurs ground texture into blobs
        // that score like the blurred print at the coarse scale but are not modulated like it
        // (measured through a 3 px disc: prints' contrast 2.0-7.9x the scene's and modulation
        // 0.37-0.58; the texture that took their margin 0.5-1.7x and 0.03-0.12). Half-covered
        // prints, the margin's first reason, still compete: they are prints.
        // Nor does what stands under the compression floor: the codec drew it, as the gate
        // above says of candidates (at 5 kLux and q60 the codec's patterns, 1 gray level of
        // contrast against the print's 3-5, outscored 5 of 200 prints at the coarse scale).
        let min_contrast_dn = self.config.min_contrast_ratio * scan.typical_contrast_dn;
        let competitors = Competitors::PrintLike {
            min_modulation,
            // `admits` refuses only a contrast under the floor, which is then the larger.
            min_contrast_dn: compression
                .admits(min_contrast_dn)
                .err()
                .unwrap_or(min_contrast_dn),
        };
        let margin = views.margin(scan, &candidate.coarse, self.tile_m, competitors);
        if margin < self.config.min_margin {
            return Err(rejected(Gate::Margin, self.config.min_margin, Some(margin)));
        }
        Ok(Candidate {
            margin,
            ..*candidate
        })
    }

    /// Whether two matches could be the chair's two fiducials by their look: modulations within
    /// [`DetectConfig::pair_max_modulation_ratio`] of each other, `m_high <= r m_low`.
    ///
    /// A compressed frame gets no allowance beyond `r`. The codec takes contrast from a dim
    /// print, and the weaker of a pair was once granted back up to 1.5 of the frame's steps
    /// before the ratio was taken. Measured (2026-12-24), that rescued 2 of 600 correct pairs at
    /// 5 kLux, q60 and vignetting 0.6 (ratios 1.64-1.71), but let a cover's corner pair with the
    /// visible print at ratios from 1.70 (one print wholly covered at 8-12 kLux through q60: up
    /// to 18 of 152 frames wrong, one of them confirmed). The two overlap; the plain ratio keeps
    /// them apart.
    pub(crate) fn alike(&self, a: &Match, b: &Match) -> bool {
        let (low, high) = if a.modulation <= b.modulation {
            (a, b)
        } else {
            (b, a)
        };
        high.modulation <= self.config.pair_max_modulation_ratio * low.modulation
    }

    /// Whether a match is modulated like the printed fiducial rather than like texture.
    pub(crate) fn is_printed(&self, views: &MatchViews, matched: &Match) -> bool {
        matched.modulation >= self.config.min_modulation_fraction * views.design_modulation
            && matched.contrast_ratio >= self.config.min_contrast_ratio
    }

    /// Whether a pose faces within the prior box's heading tolerance, plus
    /// [`DetectConfig::prior_heading_slack_rad`].
    fn faces_as_expected(&self, pose: &Pose, reference: Pose) -> bool {
        let [_, _, heading_tolerance_rad] = self.site.handoff_tolerance;
        wrap_angle(pose.theta_rad - reference.theta_rad).abs()
            <= heading_tolerance_rad + self.config.prior_heading_slack_rad
    }

    /// The pose from a pair, choosing which fiducial is the left one: the assignment whose
    /// heading is closer to the reference's. Returns the pose and the (left, right) matches.
    fn pair_pose<'a>(
        &self,
        a: &'a Candidate,
        b: &'a Candidate,
        reference: Pose,
    ) -> (Pose, &'a Candidate, &'a Candidate) {
        let [left, right] = self.site.fiducials_chair_m;
        let as_given =
            pose_from_point_pair(left, right, a.matched.world_xy_m, b.matched.world_xy_m);
        let swapped = pose_from_point_pair(left, right, b.matched.world_xy_m, a.matched.world_xy_m);
        let heading_error = |p: &Pose| wrap_angle(p.theta_rad - reference.theta_rad).abs();
        if heading_error(&as_given) <= heading_error(&swapped) {
            (as_given, a, b)
        } else {
            (swapped, b, a)
        }
    }

    /// The localisation of a pair, left fiducial first.
    pub(crate) fn assemble(
        &self,
        views: &MatchViews,
        a: &Candidate,
        b: &Candidate,
        reference: Pose,
    ) -> Localisation {
        let (pose, first, second) = self.pair_pose(a, b, reference);
        Localisation {
            pose,
            fiducials: [
                self.observation(views, first),
                self.observation(views, second),
            ],
        }
    }

    pub(crate) fn observation(
        &self,
        views: &MatchViews,
        candidate: &Candidate,
    ) -> FiducialObservation {
        let [x, y] = candidate.matched.world_xy_m;
        let [u, v] = views
            .camera
            .project(Vector3::new(x, y, self.site.fiducial_height_m))
            .unwrap_or([f64::NAN; 2]);
        FiducialObservation {
            u_px: u,
            v_px: v,
            x_m: x,
            y_m: y,
            nid: candidate.matched.nid,
            zncc: candidate.matched.zncc,
            margin: candidate.margin,
            contrast_dn: candidate.matched.contrast_dn,
            modulation: candidate.matched.modulation,
            contrast_ratio: candidate.matched.contrast_ratio,
            visible_fraction: candidate.matched.visible_fraction,
        }
    }
}

pub(crate) fn refine_candidate(
    views: &MatchViews,
    frame: &image::GrayImage,
    peak: CoarsePeak,
    contrast: ContrastGate,
    scratch: &mut SearchScratch,
) -> Option<Candidate> {
    views
        .refine(frame, peak.world_xy_m, contrast, scratch)
        .map(|matched| Candidate {
            matched,
            coarse: peak,
            margin: f64::NAN,
        })
}

/// Adds a candidate unless a better one sits within one fiducial radius (the same fiducial seen
/// from two neighbouring subregions); replaces a worse one there.
fn merge_candidate(candidates: &mut Vec<Candidate>, candidate: Candidate, radius_m: f64) {
    let near = candidates
        .iter()
        .position(|c| distance_m(c.matched.world_xy_m, candidate.matched.world_xy_m) < radius_m);
    match near {
        Some(i) if candidates[i].matched.zncc >= candidate.matched.zncc => {}
        Some(i) => candidates[i] = candidate,
        None => candidates.push(candidate),
    }
}

pub(crate) fn distance_m(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// The highest-scoring of the candidates that passed the gates (the diagnosis's numbers).
fn strongest(accepted: &[Candidate]) -> Strongest {
    accepted
        .iter()
        .max_by(|a, b| a.matched.zncc.total_cmp(&b.matched.zncc))
        .map(|c| Strongest {
            world_xy_m: c.matched.world_xy_m,
            zncc: c.matched.zncc,
            margin: c.margin,
            contrast_dn: c.matched.contrast_dn,
        })
        .unwrap_or_default()
}
