//! Pair validation (PAPER_NOTES, "Initial localisation"): of the candidate pairs, the one of
//! lowest summed NID that is at the site's spacing, alike, facing the van and not outshone.

use super::{Candidate, Localiser, distance_m, outshone};
use crate::geometry::Pose;

/// What the pair tests refused, for the not-found reason.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct PairTally {
    /// The smallest |distance - spacing| of any pair apart enough to be two prints, metres.
    pub closest_spacing_error_m: Option<f64>,
    pub unlike: usize,
    pub turned: usize,
    pub outshone: usize,
}

impl Localiser {
    /// The valid pair of least summed NID among the candidates that passed every gate
    /// (`accepted`, also the outshone test's rivals); `min_separation_m` is the distance two
    /// prints are at least apart (the template's side).
    pub(super) fn best_valid_pair(
        &self,
        accepted: &[Candidate],
        min_separation_m: f64,
        reference: Pose,
        tally: &mut PairTally,
    ) -> Option<(Candidate, Candidate)> {
        let spacing_m = self.site.fiducial_spacing_m();
        let mut best: Option<(f64, Candidate, Candidate)> = None;
        let pairs = accepted
            .iter()
            .enumerate()
            .flat_map(|(i, a)| accepted[i + 1..].iter().map(move |b| (a, b)));
        for (a, b) in pairs {
            let distance = distance_m(a.matched.world_xy_m, b.matched.world_xy_m);
            if distance <= min_separation_m {
                continue;
            }
            let spacing_error_m = (distance - spacing_m).abs();
            if tally
                .closest_spacing_error_m
                .is_none_or(|e| spacing_error_m < e)
            {
                tally.closest_spacing_error_m = Some(spacing_error_m);
            }
            if spacing_error_m > self.config.pair_distance_tolerance_m {
                continue;
            }
            if !self.alike(&a.matched, &b.matched) {
                tally.unlike += 1;
                continue;
            }
            if !self.faces_as_expected(&self.pair_pose(a, b, reference).0, reference) {
                tally.turned += 1;
                continue;
            }
            if outshone(accepted, [a, b], min_separation_m, |c, d| self.alike(c, d)) {
                tally.outshone += 1;
                continue;
            }
            let summed_nid = a.matched.nid + b.matched.nid;
            if best.as_ref().is_none_or(|(s, _, _)| summed_nid < *s) {
                best = Some((summed_nid, *a, *b));
            }
        }
        best.map(|(_, a, b)| (a, b))
    }
}
