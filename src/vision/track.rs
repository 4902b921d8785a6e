//! 15 Hz tracking (PAPER_NOTES, "Tracking"): each fiducial's next position is predicted at
//! constant velocity from its two previous world positions, a 144 x 144 px window of the fine
//! virtual view centred there is searched, the pair is validated as in localisation, and after a
//! loss the chair is re-localised about its last known pose. A fiducial partly covered while
//! its partner is found whole is tracked on its visible part ([`covered`]), held to the heading
//! the whole frames lead to expect ([`anchor`]).

use super::compression::CompressionFloor;
use super::localise::{
    Candidate, Localisation, Localiser, NotFound, Outcome, SearchPrior, distance_m,
    refine_candidate,
};
use super::search::{CoarseScan, Competitors, ContrastGate, MatchViews, SearchScratch, WorldRect};
use super::{Vision, VisionError};
use crate::geometry::{Pose, pose_from_point_pair, wrap_angle};
use anchor::HeadingAnchor;
use covered::{best_whole, held_to_heading, track_covered, with_partner};
use image::GrayImage;
use serde::Serialize;

pub mod anchor;
mod covered;

pub use covered::{
    COVERED_MAX_TURN_RAD, COVERED_MAX_ZNCC_BELOW_PARTNER, COVERED_MIN_CONTRAST_SHARE,
    COVERED_MIN_ZNCC, COVERED_PREFERRED_BY_ZNCC, COVERED_RECHECK_BELOW_ZNCC,
};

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
    /// The turn commanded to the chair since the last frame, when the engine has told it
    /// ([`Self::note_commanded_turn`]): a covered fiducial is looked for where it puts the chair.
    commanded_turn_rad: Option<f64>,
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
            commanded_turn_rad: None,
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
        self.commanded_turn_rad = Some(turn_rad);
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
        let commanded_turn_rad = self.commanded_turn_rad.take();
        // One floor for the frame: a relocalisation after a failed track reads no step again.
        let compression = self.vision.compression_floor(frame);
        let report = match self.prediction() {
            Some(predicted) => {
                let tracked = self.track((frame, &compression), predicted, commanded_turn_rad);
                match tracked {
                    Ok(found) => FrameReport {
                        mode: Mode::Track,
                        outcome: Ok(found),
                        predicted_xy_m: Some(predicted),
                        confirmed: false,
                    },
                    Err(_) => self.relocalise((frame, &compression), Some(predicted)),
                }
            }
            None => self.relocalise((frame, &compression), None),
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

    fn relocalise(
        &mut self,
        (frame, compression): (&GrayImage, &CompressionFloor),
        predicted: Option<[[f64; 2]; 2]>,
    ) -> FrameReport {
        let prior = self
            .last_found
            .map_or(SearchPrior::Handoff, |found| SearchPrior::Near(found.pose));
        FrameReport {
            mode: Mode::Locate,
            outcome: self.vision.locate_checked(frame, compression, prior),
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
    fn track(
        &mut self,
        (frame, compression): (&GrayImage, &CompressionFloor),
        predicted: [[f64; 2]; 2],
        commanded_turn_rad: Option<f64>,
    ) -> Outcome {
        let half_extent_m = (self.config.window_px / 2)
            .saturating_sub(self.vision.views.fine_template.half_px())
            as f64
            * self.vision.views.fine_grid().metres_per_px;
        let windows = predicted.map(|xy_m| WorldRect::around(xy_m, half_extent_m));
        let frame = &*self.vision.views.repaired(frame, &windows);
        let Vision {
            views,
            localiser,
            scratch,
            scan,
        } = &mut self.vision;
        let min_contrast_ratio = localiser.config().min_contrast_ratio;
        let matches = predicted.map(|xy_m| {
            let window = (xy_m, half_extent_m, min_contrast_ratio);
            track_one(views, frame, window, scratch, scan)
        });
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
                // Only here: most tracked frames never ask.
                let expected_heading_rad = self.anchor.heading_at(self.frame_number)?;
                let covered_heading_rad =
                    heading_ahead(localiser, self.last_found, predicted, commanded_turn_rad);
                let covered =
                    track_covered(localiser, views, frame, covered_heading_rad, seen, scratch)?;
                held_to_heading(localiser, with_partner(seen, covered), expected_heading_rad)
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
        above_compression_floor(compression, &pair)?;
        Ok(Localisation {
            pose: pair_pose(localiser, &pair),
            fiducials: pair.map(|c| localiser.observation(views, &c)),
        })
    }
}

/// The chair's heading in the frame being tracked: the last pose's turned by the turn commanded
/// since, when the engine has told it (the controller's changes of turn show at once: a change
/// of 0.26 rad/s, ending a recovery curve, is a centimetre at the other armrest in one frame);
/// else the constant-velocity prediction's.
fn heading_ahead(
    localiser: &Localiser,
    last_found: Option<Localisation>,
    predicted: [[f64; 2]; 2],
    commanded_turn_rad: Option<f64>,
) -> f64 {
    match (last_found, commanded_turn_rad) {
        (Some(last), Some(turn_rad)) => wrap_angle(last.pose.theta_rad + turn_rad),
        _ => {
            let [left_chair_m, right_chair_m] = localiser.site().fiducials_chair_m;
            pose_from_point_pair(left_chair_m, right_chair_m, predicted[0], predicted[1]).theta_rad
        }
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

/// `Ok` when both matches of `pair` stand above the frame's JPEG compression floor, as the
/// localisation's gate requires. Without it, a tracked chair gone from a dim JPEG frame (3 kLux,
/// q60) left the codec's patterns about the predicted places, and the tracker paired them: a
/// wrong pose (tests/vision_compression.rs).
fn above_compression_floor(
    floor: &CompressionFloor,
    pair: &[Candidate; 2],
) -> Result<(), NotFound> {
    pair.iter().try_for_each(|candidate| {
        let contrast_dn = candidate.matched.contrast_dn;
        floor
            .admits(contrast_dn)
            .map_err(|floor_dn| NotFound::TrackCompressed {
                contrast_dn,
                floor_dn,
            })
    })
}

/// The best match in a tracking window, `(predicted centre, half extent, the contrast gate's
/// ratio)`, with its margin over the window.
fn track_one(
    views: &MatchViews,
    frame: &GrayImage,
    (predicted_xy_m, half_extent_m, min_contrast_ratio): ([f64; 2], f64, f64),
    scratch: &mut SearchScratch,
    scan: &mut CoarseScan,
) -> Option<super::localise::Candidate> {
    let window = WorldRect::around(predicted_xy_m, half_extent_m);
    views.coarse_scan(frame, window, scratch, scan);
    let peak = views.coarse_peak(scan, 0..scan.map.width, 0..scan.map.height)?;
    let contrast = ContrastGate {
        typical_contrast_dn: scan.typical_contrast_dn,
        min_ratio: min_contrast_ratio,
    };
    let mut candidate = refine_candidate(views, frame, peak, contrast, scratch)?;
    candidate.margin = views.margin(scan, &peak, half_extent_m, Competitors::All);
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
