//! 15 Hz tracking (PAPER_NOTES, "Tracking"): each fiducial's next position is predicted at
//! constant velocity from its two previous world positions, a 144 x 144 px window of the fine
//! virtual view centred there is searched, the pair is validated as in localisation, and after a
//! loss the chair is re-localised about its last known pose.

use super::localise::{
    Candidate, Localisation, Localiser, NotFound, Outcome, SearchPrior, distance_m,
    refine_candidate,
};
use super::search::{CoarseScan, MatchViews, SearchScratch, WorldRect};
use super::{Vision, VisionError};
use crate::geometry::{Pose, pose_from_point_pair, wrap_angle};
use anchor::HeadingAnchor;
use image::GrayImage;
use serde::Serialize;

pub mod anchor;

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

/// A found fiducial farther than this from its predicted position is a jump no chair makes in
/// a frame (the prediction carries the chair's velocity; from a single frame, 0.3 m/s is 2 cm
/// a frame): the pose starts a new run of [`TrackConfig::confirm_frames`]. Seen in a covered
/// docking: tracking lost the covered print, and the relocalisation about the last pose paired
/// its partner with a look-alike 14 cm and 25 degrees off, which the unbroken run of found
/// frames confirmed at once.
pub const MAX_JUMP_M: f64 = 0.04;

/// Tracking parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackConfig {
    /// Side of the searched window in fine virtual pixels (the paper's 144).
    pub window_px: usize,
    /// A tracked fiducial below this fine ZNCC is lost.
    pub min_zncc: f64,
    /// Consecutive found frames before a pose is confirmed, i.e. acted on: a wrong pair that
    /// slips through on one noisy frame (deep dusk) must also survive being tracked.
    pub confirm_frames: usize,
}

impl Default for TrackConfig {
    fn default() -> Self {
        Self {
            window_px: 144,
            min_zncc: 0.60,
            confirm_frames: 3,
        }
    }
}

/// How a frame's result was obtained (CONTRACT.md `mode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    Locate,
    Track,
}

/// One processed frame of a sequence.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameReport {
    pub mode: Mode,
    pub outcome: Outcome,
    /// Where the tracker searched (fiducial world positions), when it tracked.
    pub predicted_xy_m: Option<[[f64; 2]; 2]>,
    /// Found on at least [`TrackConfig::confirm_frames`] consecutive frames, this one included:
    /// only a confirmed pose moves the chair.
    pub confirmed: bool,
}

impl FrameReport {
    /// The localisation when it is confirmed.
    pub fn confirmed_localisation(&self) -> Option<&Localisation> {
        self.outcome.as_ref().ok().filter(|_| self.confirmed)
    }
}

/// The sequence tracker: windowed search between frames, localisation at the start and after a loss.
#[derive(Debug, Clone)]
pub struct Tracker {
    vision: Vision,
    config: TrackConfig,
    /// Fiducial world positions in the last two found frames, newest last.
    history: Vec<[[f64; 2]; 2]>,
    last_found: Option<Localisation>,
    /// Headings of the recent frames whose two fiducials were matched whole, while tracking
    /// holds: what a covered fiducial's poses are held to ([`COVERED_MAX_TURN_RAD`]).
    anchor: HeadingAnchor,
    /// Frames stepped so far: the anchor's clock.
    frame_number: u64,
    /// Consecutive found frames up to the last one.
    found_run: usize,
}

impl Tracker {
    pub fn new(vision: Vision, config: TrackConfig) -> Self {
        Self {
            vision,
            config,
            history: Vec::with_capacity(2),
            last_found: None,
            anchor: HeadingAnchor::default(),
            frame_number: 0,
            found_run: 0,
        }
    }

    pub fn vision(&self) -> &Vision {
        &self.vision
    }

    /// The last localisation, if any frame has been found.
    pub fn last_found(&self) -> Option<&Localisation> {
        self.last_found.as_ref()
    }

    /// Forgets the sequence: the next frame is localised about the handoff site.
    pub fn reset(&mut self) {
        self.history.clear();
        self.last_found = None;
        self.anchor.clear();
        self.found_run = 0;
    }

    /// The two windows the next frame will be searched in (fiducial plane), when tracking; `None`
    /// when the next frame will be localised over a whole window instead.
    pub fn next_search_windows(&self) -> Option<[WorldRect; 2]> {
        let predicted = self.prediction()?;
        let views = self.vision.views();
        let half_extent_m = (self.config.window_px / 2) as f64 * views.fine_grid().metres_per_px;
        Some(predicted.map(|xy| WorldRect::around(xy, half_extent_m)))
    }

    /// Tells the tracker how far the chair was commanded to turn since the frame it last
    /// stepped: a covered fiducial's heading anchor follows the controller's changes of turn.
    pub fn note_commanded_turn(&mut self, turn_rad: f64) {
        self.anchor
            .record_commanded(self.frame_number + 1, turn_rad);
    }

    /// Drops the velocity history (a frame was missed) but keeps the last pose as the prior.
    pub fn forget_motion(&mut self) {
        self.history.clear();
        self.anchor.forget_rate();
    }

    /// Processes the next frame of the sequence.
    pub fn step(&mut self, frame: &GrayImage) -> Result<FrameReport, VisionError> {
        self.vision.check_frame(frame)?;
        self.frame_number += 1;
        let report = match self.prediction() {
            Some(predicted) => {
                let tracked = self.track(frame, predicted);
                match tracked {
                    Ok(found) => FrameReport {
                        mode: Mode::Track,
                        outcome: Ok(found),
                        predicted_xy_m: Some(predicted),
                        confirmed: false,
                    },
                    Err(_) => self.relocalise(frame, Some(predicted)),
                }
            }
            None => self.relocalise(frame, None),
        };
        if let (Some(predicted), Ok(found)) = (report.predicted_xy_m, &report.outcome)
            && jumped(predicted, found)
        {
            // A new chair as far as motion can tell: its pose must be confirmed afresh, and
            // neither the old velocity nor the old heading carries over to it.
            self.history.clear();
            self.anchor.clear();
            self.found_run = 0;
        }
        self.remember(&report.outcome);
        Ok(FrameReport {
            confirmed: report.outcome.is_ok() && self.found_run >= self.config.confirm_frames,
            ..report
        })
    }

    /// Constant-velocity prediction: `p_next = 2 p_k - p_{k-1}` per fiducial.
    fn prediction(&self) -> Option<[[f64; 2]; 2]> {
        let last = *self.history.last()?;
        let Some(previous) = self.history.len().checked_sub(2).map(|i| self.history[i]) else {
            return Some(last);
        };
        Some(std::array::from_fn(|i| {
            [
                2.0 * last[i][0] - previous[i][0],
                2.0 * last[i][1] - previous[i][1],
            ]
        }))
    }

    fn relocalise(&mut self, frame: &GrayImage, predicted: Option<[[f64; 2]; 2]>) -> FrameReport {
        let prior = self
            .last_found
            .map_or(SearchPrior::Handoff, |found| SearchPrior::Near(found.pose));
        FrameReport {
            mode: Mode::Locate,
            outcome: self.vision.locate_checked(frame, prior),
            predicted_xy_m: predicted,
            confirmed: false,
        }
    }

    fn remember(&mut self, outcome: &Outcome) {
        match outcome {
            Ok(found) => {
                if self.history.len() == 2 {
                    self.history.remove(0);
                }
                self.history.push([
                    [found.fiducials[0].x_m, found.fiducials[0].y_m],
                    [found.fiducials[1].x_m, found.fiducials[1].y_m],
                ]);
                self.last_found = Some(*found);
                self.found_run += 1;
                if found.fiducials.iter().all(|f| f.visible_fraction >= 1.0) {
                    self.anchor
                        .record_whole(self.frame_number, found.pose.theta_rad);
                } else {
                    self.anchor
                        .record_covered(self.frame_number, found.pose.theta_rad);
                }
            }
            Err(_) => {
                self.history.clear();
                self.anchor.clear();
                self.found_run = 0;
            }
        }
    }

    /// Both fiducials searched about their predictions; the pair taken whole, or with one of
    /// them matched as partly covered ([`track_covered`]) when the pair fails or that one's
    /// whole match is weak (a cover over a little of the print shifts the whole template's peak).
    /// A pair with a covered fiducial must keep the heading the whole pairs lead to expect.
    fn track(&mut self, frame: &GrayImage, predicted: [[f64; 2]; 2]) -> Outcome {
        let Vision {
            views,
            localiser,
            scratch,
            scan,
        } = &mut self.vision;
        let half_extent_m = (self.config.window_px / 2)
            .saturating_sub(views.fine_template.half_px()) as f64
            * views.fine_grid().metres_per_px;
        let matches =
            predicted.map(|xy_m| track_one(views, frame, xy_m, half_extent_m, scratch, scan));
        let min_zncc = self.config.min_zncc;
        let whole = whole_pair(localiser, views, matches, min_zncc);
        let is_whole =
            |c: &Candidate| c.matched.zncc >= min_zncc && localiser.is_printed(views, &c.matched);
        let seen = best_whole(matches.map(|c| c.filter(is_whole)));
        let weak_whole = |index: usize| {
            whole
                .as_ref()
                .is_ok_and(|pair| pair[1 - index].matched.zncc < COVERED_RECHECK_BELOW_ZNCC)
        };
        let covered = seen
            .filter(|&index| whole.is_err() || weak_whole(index))
            .and_then(|index| {
                let seen = (index, matches[index]?);
                let covered = track_covered(localiser, views, frame, predicted, seen, scratch)?;
                held_to_heading(
                    localiser,
                    with_partner(seen, covered),
                    // Only here: most tracked frames never ask.
                    self.anchor.heading_at(self.frame_number)?,
                )
            });
        let pair = match (whole, covered) {
            (Ok(pair), Some(with_covered)) => {
                let index = seen.map_or(0, |i| 1 - i);
                let preferred = with_covered[index].matched.zncc
                    >= pair[index].matched.zncc + COVERED_PREFERRED_BY_ZNCC;
                if preferred { with_covered } else { pair }
            }
            (Ok(pair), None) => pair,
            (Err(_), Some(with_covered)) => with_covered,
            (Err(failure), None) => return Err(failure),
        };
        Ok(Localisation {
            pose: pair_pose(localiser, &pair),
            fiducials: pair.map(|c| localiser.observation(views, &c)),
        })
    }
}

/// The index of the fiducial to keep when its partner may be covered: the better of two whole
/// matches, or the only one.
fn best_whole([first, second]: [Option<Candidate>; 2]) -> Option<usize> {
    match (first, second) {
        (Some(a), Some(b)) => Some(usize::from(b.matched.zncc > a.matched.zncc)),
        (Some(_), None) => Some(0),
        (None, Some(_)) => Some(1),
        (None, None) => None,
    }
}

/// `pair` when its pose's heading is within [`COVERED_MAX_TURN_RAD`] of `expected_heading_rad`.
fn held_to_heading(
    localiser: &Localiser,
    pair: [Candidate; 2],
    expected_heading_rad: f64,
) -> Option<[Candidate; 2]> {
    let turned_rad = wrap_angle(pair_pose(localiser, &pair).theta_rad - expected_heading_rad);
    (turned_rad.abs() <= COVERED_MAX_TURN_RAD).then_some(pair)
}

/// The (left, right) pair of the whole fiducial `seen` (index, match) and its covered partner.
fn with_partner((index, seen): (usize, Candidate), covered: Candidate) -> [Candidate; 2] {
    if index == 0 {
        [seen, covered]
    } else {
        [covered, seen]
    }
}

/// Whether a fiducial of `found` lies farther than [`MAX_JUMP_M`] from where the tracker
/// predicted it.
fn jumped(predicted: [[f64; 2]; 2], found: &Localisation) -> bool {
    predicted
        .iter()
        .zip(&found.fiducials)
        .any(|(xy_m, fiducial)| distance_m(*xy_m, [fiducial.x_m, fiducial.y_m]) > MAX_JUMP_M)
}

/// The chair's pose from its (left, right) fiducials.
fn pair_pose(localiser: &Localiser, [left, right]: &[Candidate; 2]) -> Pose {
    let [left_chair_m, right_chair_m] = localiser.site().fiducials_chair_m;
    pose_from_point_pair(
        left_chair_m,
        right_chair_m,
        left.matched.world_xy_m,
        right.matched.world_xy_m,
    )
}

/// Both tracked fiducials found whole: each above the tracking ZNCC and printed, the pair at
/// the site's spacing and alike.
fn whole_pair(
    localiser: &Localiser,
    views: &MatchViews,
    [first, second]: [Option<Candidate>; 2],
    min_zncc: f64,
) -> Result<[Candidate; 2], NotFound> {
    let (Some(first), Some(second)) = (first, second) else {
        return Err(NotFound::TrackScoreLow {
            zncc: None,
            threshold: min_zncc,
        });
    };
    let weakest = first.matched.zncc.min(second.matched.zncc);
    if weakest < min_zncc {
        return Err(NotFound::TrackScoreLow {
            zncc: Some(weakest),
            threshold: min_zncc,
        });
    }
    if let Some(washed) = [&first, &second]
        .into_iter()
        .find(|c| !localiser.is_printed(views, &c.matched))
    {
        return Err(NotFound::TrackWashedOut {
            modulation: washed.matched.modulation,
        });
    }
    validate_pair(
        localiser,
        first.matched.world_xy_m,
        second.matched.world_xy_m,
    )?;
    if !localiser.alike(&first.matched, &second.matched) {
        return Err(NotFound::TrackUnlike {
            modulation: [first.matched.modulation, second.matched.modulation],
        });
    }
    Ok([first, second])
}

/// The partner of the fiducial `seen` (index, whole match) when it is partly covered: its
/// predicted position moved as `seen` moved from its own prediction (the chair is rigid and
/// turns little in a frame), matched there by the masked templates ([`MatchViews::match_covered`]).
/// Accepted only when the visible part scores [`COVERED_MIN_ZNCC`] and within
/// [`COVERED_MAX_ZNCC_BELOW_PARTNER`] of its partner, is printed, keeps
/// [`COVERED_MIN_CONTRAST_SHARE`] of its partner's contrast (the same print in the same light)
/// and leaves the pair at the site's spacing.
fn track_covered(
    localiser: &Localiser,
    views: &MatchViews,
    frame: &GrayImage,
    predicted: [[f64; 2]; 2],
    (seen_index, seen): (usize, Candidate),
    scratch: &mut SearchScratch,
) -> Option<Candidate> {
    let covered_index = 1 - seen_index;
    let [x_m, y_m] = seen.matched.world_xy_m;
    let [seen_x_m, seen_y_m] = predicted[seen_index];
    let [covered_x_m, covered_y_m] = predicted[covered_index];
    let guess_xy_m = [covered_x_m + x_m - seen_x_m, covered_y_m + y_m - seen_y_m];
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

fn track_one(
    views: &MatchViews,
    frame: &GrayImage,
    predicted_xy_m: [f64; 2],
    half_extent_m: f64,
    scratch: &mut SearchScratch,
    scan: &mut CoarseScan,
) -> Option<super::localise::Candidate> {
    views.coarse_scan(
        frame,
        WorldRect::around(predicted_xy_m, half_extent_m),
        scratch,
        scan,
    );
    let peak = views.coarse_peak(scan, 0..scan.map.width, 0..scan.map.height)?;
    let mut candidate = refine_candidate(views, frame, peak, scan.typical_contrast_dn, scratch)?;
    candidate.margin = views.margin(scan, &peak, half_extent_m);
    Some(candidate)
}

fn validate_pair(localiser: &Localiser, a: [f64; 2], b: [f64; 2]) -> Result<(), NotFound> {
    let distance = distance_m(a, b);
    let spacing = localiser.site().fiducial_spacing_m();
    if (distance - spacing).abs() > localiser.config().pair_distance_tolerance_m {
        return Err(NotFound::TrackPairDistance {
            distance_m: distance,
        });
    }
    Ok(())
}
