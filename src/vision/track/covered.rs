//! A tracked fiducial partly covered (a bag, a hand, a strap): its partner is found whole, so
//! the covered one is looked for where the rigid chair puts it and matched on its visible part
//! by the masked templates ([`MatchViews::match_covered`], `vision::partial`); the pair must
//! then keep the heading the whole frames lead to expect ([`super::anchor`]).

use super::super::localise::{Candidate, Localiser};
use super::super::search::{MatchViews, SearchScratch};
use super::{pair_pose, validate_pair};
use crate::geometry::{Pose, wrap_angle};
use image::GrayImage;

/// A covered fiducial's visible part must reach this masked ZNCC. Seen while tuning on
/// `tests/vision_covered.rs`: half-visible prints mostly 0.83-0.98; with a threshold of 0.80 a
/// 50 % cover seen through 1.5 px of defocus was lost at 0.796.
pub const COVERED_MIN_ZNCC: f64 = 0.75;
/// A whole match of a tracked fiducial below this ZNCC is checked against the covered match:
/// well-lit fiducials score 0.90-0.97 whole, and a cover over a tenth of the print already
/// drops it to 0.70 and shifts its peak by up to 6 mm (0.6 degrees of heading).
pub const COVERED_RECHECK_BELOW_ZNCC: f64 = 0.85;
/// The covered match replaces a whole one that paired only when it scores this much higher.
pub const COVERED_PREFERRED_BY_ZNCC: f64 = 0.1;
/// While one fiducial is covered, the chair's heading may differ from the one the frames with
/// both whole lead to expect ([`HeadingAnchor`]) by at most this: a cover's own corner looks like
/// half a ring at this resolution, and a match that follows a sliding cover from frame to frame
/// would turn the pose (measured: 3.5 degrees over 7 frames before this limit; at 1.5 degrees a
/// defocused half cover reached 1.03 degrees of error). A chair whose turn changes by more while
/// covered is lost: the engine then stops it, as on any loss it cannot re-localise.
pub const COVERED_MAX_TURN_RAD: f64 = 0.0175;
/// The visible part's masked ZNCC may fall at most this far below its whole partner's: the same
/// print in the same light through the same lens. Measured on `tests/vision_covered.rs`: at
/// least half visible, the gap is at most 0.117 (99 % under 0.073); a cover's corner matched with
/// the whole print hidden, at 0.141-0.149 (its ZNCC, 0.82, clears [`COVERED_MIN_ZNCC`]).
pub const COVERED_MAX_ZNCC_BELOW_PARTNER: f64 = 0.13;
/// The visible part's contrast must be this share of its whole partner's: the same print in the
/// same light. A cover over all of it is flat.
pub const COVERED_MIN_CONTRAST_SHARE: f64 = 0.5;

/// The index of the fiducial to keep when its partner may be covered: the better of two whole
/// matches, or the only one.
pub(super) fn best_whole([first, second]: [Option<Candidate>; 2]) -> Option<usize> {
    match (first, second) {
        (Some(a), Some(b)) => Some(usize::from(b.matched.zncc > a.matched.zncc)),
        (Some(_), None) => Some(0),
        (None, Some(_)) => Some(1),
        (None, None) => None,
    }
}

/// `pair` when its pose's heading is within [`COVERED_MAX_TURN_RAD`] of `expected_heading_rad`.
pub(super) fn held_to_heading(
    localiser: &Localiser,
    pair: [Candidate; 2],
    expected_heading_rad: f64,
) -> Option<[Candidate; 2]> {
    let turned_rad = wrap_angle(pair_pose(localiser, &pair).theta_rad - expected_heading_rad);
    (turned_rad.abs() <= COVERED_MAX_TURN_RAD).then_some(pair)
}

/// The (left, right) pair of the whole fiducial `seen` (index, match) and its covered partner.
pub(super) fn with_partner(
    (index, seen): (usize, Candidate),
    covered: Candidate,
) -> [Candidate; 2] {
    if index == 0 {
        [seen, covered]
    } else {
        [covered, seen]
    }
}

/// The partner of the fiducial `seen` (index, whole match) when it is partly covered: where the
/// rigid chair puts it from `seen` at heading `heading_rad` ([`super::heading_ahead`]), matched
/// there by the masked templates ([`MatchViews::match_covered`]).
/// Accepted only when the visible part scores [`COVERED_MIN_ZNCC`] and within
/// [`COVERED_MAX_ZNCC_BELOW_PARTNER`] of its partner, is printed, keeps
/// [`COVERED_MIN_CONTRAST_SHARE`] of its partner's contrast (the same print in the same light)
/// and leaves the pair at the site's spacing.
pub(super) fn track_covered(
    localiser: &Localiser,
    views: &MatchViews,
    frame: &GrayImage,
    heading_rad: f64,
    (seen_index, seen): (usize, Candidate),
    scratch: &mut SearchScratch,
) -> Option<Candidate> {
    let fiducials_chair_m = localiser.site().fiducials_chair_m;
    let (seen_chair_m, covered_chair_m) = (
        fiducials_chair_m[seen_index],
        fiducials_chair_m[1 - seen_index],
    );
    let offset_m = Pose::new(0.0, 0.0, heading_rad).world_from_chair([
        covered_chair_m[0] - seen_chair_m[0],
        covered_chair_m[1] - seen_chair_m[1],
    ]);
    let [seen_x_m, seen_y_m] = seen.matched.world_xy_m;
    let guess_xy_m = [seen_x_m + offset_m[0], seen_y_m + offset_m[1]];
    let typical_contrast_dn = seen.matched.contrast_dn / seen.matched.contrast_ratio;
    let matched = views.match_covered(frame, guess_xy_m, typical_contrast_dn, scratch)?;
    let accepted = matched.zncc >= COVERED_MIN_ZNCC
        && matched.zncc >= seen.matched.zncc - COVERED_MAX_ZNCC_BELOW_PARTNER
        && matched.contrast_dn >= COVERED_MIN_CONTRAST_SHARE * seen.matched.contrast_dn
        && localiser.is_printed(views, &matched)
        && validate_pair(localiser, seen.matched.world_xy_m, matched.world_xy_m).is_ok();
    accepted.then_some(Candidate {
        matched,
        // A covered fiducial has no coarse peak of its own; tracking never reads it.
        coarse: seen.coarse,
        // No competitor is searched for in so small a window.
        margin: 0.0,
    })
}
