//! Initial localisation (PAPER_NOTES, "Initial localisation"): a tessellated search window about
//! the handoff site (or a prior), the best candidate of each subregion, pair validation, lowest
//! summed NID, up to two window expansions, then not-found with a reason.

use super::search::{CoarsePeak, CoarseScan, Match, MatchViews, SearchScratch, WorldRect};
use crate::calib::SiteCalib;
use crate::geometry::{Pose, pose_from_point_pair, wrap_angle};
use nalgebra::Vector3;
use serde::Serialize;
use std::fmt;

/// Thresholds of localisation and tracking; defaults measured on rendered scenes (tests/).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DetectConfig {
    /// A coarse peak below this ZNCC is not worth refining.
    pub coarse_candidate_min_zncc: f64,
    /// Absolute acceptance: a fiducial's fine ZNCC must reach this, so that a frame without a
    /// chair is not-found rather than a wrong pose.
    pub accept_min_zncc: f64,
    /// A match's modulation (block sigma / mean) must reach this fraction of the printed design's:
    /// printed black on gray is deeply modulated in any light, ground texture that happens to
    /// correlate with the rings is not (measured: fiducials >= 0.58, asphalt <= 0.15, design 1.4).
    pub min_modulation_fraction: f64,
    /// |measured spacing - site spacing| allowed for a valid pair, metres.
    pub pair_distance_tolerance_m: f64,
    /// Window expansions (by one subregion on every side) before giving up (the paper: two).
    pub max_expansions: usize,
    /// Poses sampled per axis of the prior box to bound the search window.
    pub window_samples_per_axis: usize,
}

impl Default for DetectConfig {
    fn default() -> Self {
        Self {
            coarse_candidate_min_zncc: 0.45,
            accept_min_zncc: 0.70,
            min_modulation_fraction: 0.25,
            pair_distance_tolerance_m: 0.03,
            max_expansions: 2,
            window_samples_per_axis: 7,
        }
    }
}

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
    /// the detection is (near 0: a look-alike competes).
    pub margin: f64,
    /// Standard deviation of the matched block, gray levels.
    pub contrast_dn: f64,
    /// Standard deviation over mean of the matched block (light-independent print contrast).
    pub modulation: f64,
}

/// A found chair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Localisation {
    pub pose: Pose,
    /// Left armrest first, as `fiducials_chair_m`.
    pub fiducials: [FiducialObservation; 2],
}

/// Why no chair was reported (reason codes in `engine::reasons`).
#[derive(Debug, Clone, PartialEq, strum::EnumIter)]
pub enum NotFound {
    /// No refined candidate that looks printed (modulation) reached the acceptance threshold.
    NoCandidate {
        best_zncc: f64,
        threshold: f64,
        expansions: usize,
    },
    /// Candidates were found but no two form a valid pair.
    NoValidPair {
        candidates: usize,
        expansions: usize,
    },
    /// Tracking: a fiducial's score fell below the threshold.
    TrackScoreLow { zncc: f64, threshold: f64 },
    /// Tracking: a fiducial's match is not modulated like print (washed out, or texture).
    TrackWashedOut { modulation: f64 },
    /// Tracking: the two fiducials are not at the site spacing.
    TrackPairDistance { distance_m: f64 },
}

impl fmt::Display for NotFound {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NoCandidate {
                best_zncc,
                threshold,
                expansions,
            } => write!(
                f,
                "no fiducial candidate (best ZNCC {best_zncc:.2} < {threshold:.2}) after {expansions} window expansions"
            ),
            Self::NoValidPair {
                candidates,
                expansions,
            } => write!(
                f,
                "{candidates} fiducial candidates but no pair at the fiducial spacing after {expansions} window expansions"
            ),
            Self::TrackScoreLow { zncc, threshold } => {
                write!(
                    f,
                    "track lost: fiducial score ZNCC {zncc:.2} < {threshold:.2}"
                )
            }
            Self::TrackWashedOut { modulation } => write!(
                f,
                "track lost: fiducial washed out (modulation {modulation:.2})"
            ),
            Self::TrackPairDistance { distance_m } => {
                write!(
                    f,
                    "track lost: fiducials {distance_m:.3} m apart, not at the site spacing"
                )
            }
        }
    }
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

    /// Searches the frame, expanding the window up to `max_expansions` times.
    pub fn locate(
        &self,
        views: &MatchViews,
        frame: &image::GrayImage,
        prior: SearchPrior,
        scratch: &mut SearchScratch,
        scan: &mut CoarseScan,
    ) -> Outcome {
        let reference = match prior {
            SearchPrior::Handoff => self.site.handoff_pose,
            SearchPrior::Near(pose) => pose,
        };
        let mut rect = self.window_about(reference);
        let mut outcome = Err(NotFound::NoCandidate {
            best_zncc: -1.0,
            threshold: self.config.accept_min_zncc,
            expansions: 0,
        });
        for expansions in 0..=self.config.max_expansions {
            let candidates = self.candidates(views, frame, rect, scratch, scan);
            outcome = self.best_pair(views, scan, &candidates, reference, expansions);
            if outcome.is_ok() {
                break;
            }
            rect = rect.grown(self.tile_m);
        }
        outcome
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

    /// The best coarse peak of every subregion, refined in the fine view and de-duplicated.
    fn candidates(
        &self,
        views: &MatchViews,
        frame: &image::GrayImage,
        rect: WorldRect,
        scratch: &mut SearchScratch,
        scan: &mut CoarseScan,
    ) -> Vec<Candidate> {
        views.coarse_scan(frame, rect, scratch, scan);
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
                if let Some(candidate) = refine_candidate(views, frame, peak, scratch) {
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
        reference: Pose,
        expansions: usize,
    ) -> Outcome {
        let looks_printed = |c: &&Candidate| self.is_printed(views, &c.matched);
        let accepted: Vec<&Candidate> = candidates
            .iter()
            .filter(|c| c.matched.zncc >= self.config.accept_min_zncc)
            .filter(looks_printed)
            .collect();
        if accepted.is_empty() {
            let best_zncc = candidates
                .iter()
                .filter(looks_printed)
                .map(|c| c.matched.zncc)
                .fold(-1.0, f64::max);
            return Err(NotFound::NoCandidate {
                best_zncc,
                threshold: self.config.accept_min_zncc,
                expansions,
            });
        }
        let spacing = self.site.fiducial_spacing_m();
        let min_separation_m =
            views.fine_template_side_px() as f64 * views.fine_grid().metres_per_px;
        let mut best: Option<(f64, Candidate, Candidate)> = None;
        for (i, a) in accepted.iter().enumerate() {
            for b in &accepted[i + 1..] {
                let distance = distance_m(a.matched.world_xy_m, b.matched.world_xy_m);
                if (distance - spacing).abs() > self.config.pair_distance_tolerance_m
                    || distance <= min_separation_m
                {
                    continue;
                }
                let summed_nid = a.matched.nid + b.matched.nid;
                if best.as_ref().is_none_or(|(s, _, _)| summed_nid < *s) {
                    best = Some((summed_nid, **a, **b));
                }
            }
        }
        let (_, mut a, mut b) = best.ok_or(NotFound::NoValidPair {
            candidates: accepted.len(),
            expansions,
        })?;
        for candidate in [&mut a, &mut b] {
            candidate.margin = views.margin(scan, &candidate.coarse, self.tile_m);
        }
        Ok(self.assemble(views, &a, &b, reference))
    }

    /// Whether a match is modulated like the printed fiducial rather than like texture.
    pub(crate) fn is_printed(&self, views: &MatchViews, matched: &Match) -> bool {
        matched.modulation >= self.config.min_modulation_fraction * views.design_modulation
    }

    /// The pose from a pair, choosing which fiducial is the left one.
    pub(crate) fn assemble(
        &self,
        views: &MatchViews,
        a: &Candidate,
        b: &Candidate,
        reference: Pose,
    ) -> Localisation {
        let [left, right] = self.site.fiducials_chair_m;
        let as_given =
            pose_from_point_pair(left, right, a.matched.world_xy_m, b.matched.world_xy_m);
        let swapped = pose_from_point_pair(left, right, b.matched.world_xy_m, a.matched.world_xy_m);
        let heading_error = |p: &Pose| wrap_angle(p.theta_rad - reference.theta_rad).abs();
        let (pose, first, second) = if heading_error(&as_given) <= heading_error(&swapped) {
            (as_given, a, b)
        } else {
            (swapped, b, a)
        };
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
        }
    }
}

pub(crate) fn refine_candidate(
    views: &MatchViews,
    frame: &image::GrayImage,
    peak: CoarsePeak,
    scratch: &mut SearchScratch,
) -> Option<Candidate> {
    views
        .refine(frame, peak.world_xy_m, scratch)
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
