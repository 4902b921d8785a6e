//! A pair outshone ([`outshone`]): the frame holds a match more print-like than either of the
//! pair's, too much so to be the same print.

use super::{Candidate, distance_m};
use crate::vision::search::Match;

/// Whether another candidate outshines the pair: more modulated than its stronger match, and
/// too much so to be the same print (`alike`). The chair's two prints are the same print seen
/// by the same camera, and the frame's most print-like match is most often one of them. Measured
/// (2026-12-24): with one print covered, in dim JPEG stills (12 kLux, q75, vignetting 0.6), the
/// visible print stayed unpaired and two weak matches among the chair's own shapes paired
/// instead (modulation 0.16-0.26 beside the print's 0.7-0.8): 9 wrong poses in 1,500 stills.
/// On 1,500 stills of every condition no correct pair was outshone.
pub(super) fn outshone(
    accepted: &[Candidate],
    pair: [&Candidate; 2],
    min_separation_m: f64,
    alike: impl Fn(&Match, &Match) -> bool,
) -> bool {
    let [a, b] = pair.map(|c| &c.matched);
    let stronger = if a.modulation >= b.modulation { a } else { b };
    accepted.iter().map(|c| &c.matched).any(|c| {
        distance_m(c.world_xy_m, a.world_xy_m) > min_separation_m
            && distance_m(c.world_xy_m, b.world_xy_m) > min_separation_m
            && c.modulation > stronger.modulation
            && !alike(c, stronger)
    })
}
