//! 15 Hz tracking (PAPER_NOTES, "Tracking"): each fiducial's next position is predicted at
//! constant velocity from its two previous world positions, a 144 x 144 px window of the fine
//! virtual view centred there is searched, the pair is validated as in localisation, and after a
//! loss the chair is re-localised about its last known pose.

use super::localise::{
    Localisation, Localiser, NotFound, Outcome, SearchPrior, distance_m, refine_candidate,
};
use super::search::{CoarseScan, MatchViews, SearchScratch, WorldRect};
use super::{Vision, VisionError};
use crate::geometry::pose_from_point_pair;
use image::GrayImage;
use serde::Serialize;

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

    /// Drops the velocity history (a frame was missed) but keeps the last pose as the prior.
    pub fn forget_motion(&mut self) {
        self.history.clear();
    }

    /// Processes the next frame of the sequence.
    pub fn step(&mut self, frame: &GrayImage) -> Result<FrameReport, VisionError> {
        self.vision.check_frame(frame)?;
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
            }
            Err(_) => {
                self.history.clear();
                self.found_run = 0;
            }
        }
    }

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
        let first = track_one(views, frame, predicted[0], half_extent_m, scratch, scan);
        let second = track_one(views, frame, predicted[1], half_extent_m, scratch, scan);
        let (Some(first), Some(second)) = (first, second) else {
            return Err(NotFound::TrackScoreLow {
                zncc: None,
                threshold: self.config.min_zncc,
            });
        };
        let weakest = first.matched.zncc.min(second.matched.zncc);
        if weakest < self.config.min_zncc {
            return Err(NotFound::TrackScoreLow {
                zncc: Some(weakest),
                threshold: self.config.min_zncc,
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
        let [left, right] = localiser.site().fiducials_chair_m;
        let pose = pose_from_point_pair(
            left,
            right,
            first.matched.world_xy_m,
            second.matched.world_xy_m,
        );
        Ok(Localisation {
            pose,
            fiducials: [
                localiser.observation(views, &first),
                localiser.observation(views, &second),
            ],
        })
    }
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
