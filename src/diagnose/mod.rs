//! Field diagnosis of failed frames (CONTRACT `atrs diagnose`): per frame, what the picture
//! looks like where the vision searched ([`metrics`]), what the vision made of it, and the
//! cause that explains a failure best, with a hint in plain words ([`cause`]).
//!
//! [`Diagnoser`] is a plain struct over a [`Tracker`] and, when the calibration has one, the
//! drift check's reference: `step` takes a frame and gives the tracker's report with its
//! diagnosis. The CLI, the engine's recordings and the diagnosis screen share it.

pub mod cause;
pub mod metrics;
pub mod report;
pub mod review;

use crate::calib::Calibration;
use crate::camera::CameraModel;
use crate::drift::DriftCheck;
use crate::vision::not_found::{Gate, Rejected};
use crate::vision::search::WorldRect;
use crate::vision::{FrameReport, NotFound, Outcome, SearchPrior, Tracker, VisionError};
pub use cause::{Cause, DriftSay, VisionVerdict};
use cause::{UnderFloor, WASHED_OUT_MIN_CONTRAST_RATIO, WashedOut};
use image::GrayImage;
pub use metrics::{PictureMetrics, Region};
use serde::Serialize;

/// Half the side of the square measured about each tracked fiducial, metres: three ring radii
/// (the print and its surround, where a cover, a shadow or blur shows), a ninth of the
/// tracker's window, so that diagnosing costs little more than tracking.
const TRACKED_MEASURE_HALF_M: f64 = 0.1;

/// The numbers of a diagnosis (CONTRACT `metrics`; fields not measured are `null`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DiagnosisMetrics {
    pub mean_dn: f64,
    pub saturated_fraction: f64,
    /// The matched block's standard deviation at the best fiducial candidate, gray levels.
    pub fiducial_contrast_dn: Option<f64>,
    /// The best fiducial candidate's fine ZNCC.
    pub best_zncc: Option<f64>,
    /// The strongest rival peak about it (`best_zncc - margin`).
    pub second_zncc: Option<f64>,
    pub margin: Option<f64>,
    pub sharpness: Option<f64>,
    pub spread_dn: f64,
    pub bright_dn: f64,
    pub noise_dn: f64,
    /// The drift check's displacement of the fixed parts, when the calibration has a reference.
    pub drift_px: Option<f64>,
    /// Exposure time and analogue gain, when the source knows them (recordings, V4L2).
    pub exposure_s: Option<f64>,
    pub gain: Option<f64>,
    /// The pixel regions measured (the views of the windows searched first).
    pub regions: Vec<Region>,
}

/// A failed frame's cause and hint, as the dashboard shows them (the same words as `atrs
/// diagnose`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FrameCause {
    pub cause: Cause,
    pub hint: String,
}

impl FrameCause {
    /// "Not found (too dark): The scene is too dark ..."
    pub fn sentence(&self) -> String {
        format!(
            "Not found ({}): {}",
            self.cause.code().replace('_', " "),
            self.hint
        )
    }
}

/// One frame's diagnosis.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Diagnosis {
    pub cause: Cause,
    pub hint: String,
    pub metrics: DiagnosisMetrics,
}

/// The vision's candidate numbers behind an outcome.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct CandidateNumbers {
    zncc: Option<f64>,
    margin: Option<f64>,
    contrast_dn: Option<f64>,
}

/// Diagnoses a sequence frame by frame (a still is a sequence of one).
pub struct Diagnoser {
    tracker: Tracker,
    calib: Calibration,
    /// Built at the first failed frame (its fixed-part mask takes tens of milliseconds, and a
    /// sequence that never fails needs none); `None` inside without a reference.
    drift: std::cell::OnceCell<Option<DriftCheck>>,
    scratch: metrics::Scratch,
}

impl Diagnoser {
    /// A diagnoser of frames taken with `calib`; its drift reference, when it has one, enables
    /// the `calibration_drift` cause.
    pub fn new(tracker: Tracker, calib: &Calibration) -> Self {
        Self {
            tracker,
            calib: calib.clone(),
            drift: std::cell::OnceCell::new(),
            scratch: metrics::Scratch::default(),
        }
    }

    /// Forgets the sequence: the next frame is localised afresh (a new still, a gap).
    pub fn reset(&mut self) {
        self.tracker.reset();
    }

    pub fn tracker(&self) -> &Tracker {
        &self.tracker
    }

    pub fn tracker_mut(&mut self) -> &mut Tracker {
        &mut self.tracker
    }

    /// Runs the tracker on `frame` and diagnoses its outcome.
    pub fn step(&mut self, frame: &GrayImage) -> Result<(FrameReport, Diagnosis), VisionError> {
        let windows = windows_to_measure(&self.tracker);
        let report = self.tracker.step(frame)?;
        let drift = match report.outcome.is_ok() {
            false => self.drift_check().map_or(DriftSay::CannotTell, |check| {
                drift_say(check, frame, self.calib.camera.id())
            }),
            true => DriftSay::CannotTell,
        };
        let seen = Seen {
            camera: &self.tracker.vision().views().camera,
            plane_z_m: self.calib.site.fiducial_height_m,
            frame,
            windows: &windows,
        };
        let diagnosis = diagnose_frame(&seen, &report.outcome, drift, &mut self.scratch);
        Ok((report, diagnosis))
    }
}

/// What the picture is measured on, before the tracker's step: about each fiducial the
/// tracker predicts, or the handoff's first search window.
pub fn windows_to_measure(tracker: &Tracker) -> Vec<WorldRect> {
    match tracker.next_search_windows() {
        Some(windows) => windows
            .iter()
            .map(|w| {
                let centre = [0, 1].map(|i| (w.min_xy_m[i] + w.max_xy_m[i]) / 2.0);
                WorldRect::around(centre, TRACKED_MEASURE_HALF_M)
            })
            .collect(),
        None => vec![tracker.vision().search_window(SearchPrior::Handoff)],
    }
}

/// A frame and where it was looked at.
pub struct Seen<'a> {
    pub camera: &'a CameraModel,
    /// The fiducials' plane, metres above the ground.
    pub plane_z_m: f64,
    pub frame: &'a GrayImage,
    pub windows: &'a [WorldRect],
}

/// Diagnoses the vision's `outcome` on a frame: the picture measured in the windows' views
/// (the whole frame if none is in view), the cause and its hint.
pub fn diagnose_frame(
    seen: &Seen,
    outcome: &Outcome,
    drift: DriftSay,
    scratch: &mut metrics::Scratch,
) -> Diagnosis {
    let mut regions: Vec<Region> = seen
        .windows
        .iter()
        .filter_map(|w| Region::seeing(seen.camera, w, seen.plane_z_m))
        .collect();
    if regions.is_empty() {
        regions.push(Region::whole(seen.frame));
    }
    let picture = metrics::measure_with(seen.frame, &regions, scratch);
    let numbers = candidate_numbers(outcome);
    let verdict = vision_verdict(outcome, numbers);
    let cause = cause::decide(&picture, &verdict, drift);
    Diagnosis {
        cause,
        hint: cause::hint(cause, &picture, &verdict, drift),
        metrics: DiagnosisMetrics {
            mean_dn: picture.mean_dn,
            saturated_fraction: picture.saturated_fraction,
            fiducial_contrast_dn: numbers.contrast_dn,
            best_zncc: numbers.zncc,
            second_zncc: numbers.zncc.zip(numbers.margin).map(|(z, m)| z - m),
            margin: numbers.margin,
            sharpness: picture.sharpness,
            spread_dn: picture.spread_dn,
            bright_dn: picture.bright_dn,
            noise_dn: picture.noise_dn,
            drift_px: match drift {
                DriftSay::Moved { drift_px } => Some(drift_px),
                DriftSay::InPlace { drift_px } => drift_px,
                DriftSay::CannotTell => None,
            },
            exposure_s: None,
            gain: None,
            regions,
        },
    }
}

impl Diagnoser {
    fn drift_check(&self) -> Option<&DriftCheck> {
        self.drift
            .get_or_init(|| {
                let reference = self.calib.drift_reference.as_deref()?;
                Some(DriftCheck::new(&self.calib, reference))
            })
            .as_ref()
    }
}

fn drift_say(check: &DriftCheck, frame: &GrayImage, calibration_id: u32) -> DriftSay {
    check
        .check(frame, calibration_id)
        .map_or(DriftSay::CannotTell, |report| DriftSay::of(&report))
}

/// The best candidate's numbers: found, the stronger fiducial of the pair; not found, the best
/// candidate the search saw.
fn candidate_numbers(outcome: &Outcome) -> CandidateNumbers {
    match outcome {
        Ok(found) => {
            let best = found
                .fiducials
                .iter()
                .max_by(|a, b| a.zncc.total_cmp(&b.zncc))
                .unwrap_or(&found.fiducials[0]);
            CandidateNumbers {
                zncc: Some(best.zncc),
                margin: Some(best.margin),
                contrast_dn: Some(best.contrast_dn),
            }
        }
        Err(NotFound::NoCandidate { best: Some(r), .. }) => CandidateNumbers {
            zncc: Some(r.zncc),
            margin: r.margin,
            contrast_dn: Some(r.contrast_dn),
        },
        Err(NotFound::NoValidPair { strongest, .. }) => CandidateNumbers {
            zncc: Some(strongest.zncc),
            margin: Some(strongest.margin),
            contrast_dn: Some(strongest.contrast_dn),
        },
        Err(NotFound::TrackScoreLow { zncc, .. }) => CandidateNumbers {
            zncc: *zncc,
            ..CandidateNumbers::default()
        },
        Err(_) => CandidateNumbers::default(),
    }
}

/// The refused match that decided a still's failure: the best candidate when none passed, else
/// the one at the site's spacing from a fiducial that did (its partner, most often).
fn deciding_refusal(outcome: &Outcome) -> Option<&Rejected> {
    match outcome {
        Err(NotFound::NoCandidate {
            best: Some(best), ..
        }) => Some(best),
        Err(NotFound::NoValidPair {
            partner_refused: Some(partner),
            ..
        }) => Some(partner),
        _ => None,
    }
}

/// A match refused for its modulation alone while it stood out of the scene like print.
fn washed_out(refused: &Rejected) -> Option<WashedOut> {
    (refused.gate == Gate::Modulation && refused.contrast_ratio >= WASHED_OUT_MIN_CONTRAST_RATIO)
        .then_some(WashedOut {
            modulation: refused.modulation,
            floor: refused.threshold,
        })
}

fn vision_verdict(outcome: &Outcome, numbers: CandidateNumbers) -> VisionVerdict {
    let (fiducials_seen, lost_track) = match outcome {
        Ok(_) => (2, false),
        Err(NotFound::NoValidPair { candidates, .. }) => (*candidates, false),
        // Under the compression floor the codec's patterns are not told from print, as with
        // the localisation's compression gate.
        Err(NotFound::NoCandidate { .. } | NotFound::TrackCompressed { .. }) => (0, false),
        // One fiducial's score fell: the other still held (covered, or left the view).
        Err(NotFound::TrackScoreLow { .. } | NotFound::TrackWashedOut { .. }) => (1, false),
        Err(NotFound::TrackPairDistance { .. } | NotFound::TrackUnlike { .. }) => (2, true),
    };
    let under_floor = |refused: &Rejected| {
        (refused.gate == Gate::Compression).then_some(UnderFloor {
            contrast_dn: refused.contrast_dn,
            floor_dn: refused.threshold,
        })
    };
    let compressed = match outcome {
        Err(NotFound::TrackCompressed {
            contrast_dn,
            floor_dn,
        }) => Some(UnderFloor {
            contrast_dn: *contrast_dn,
            floor_dn: *floor_dn,
        }),
        _ => deciding_refusal(outcome).and_then(under_floor),
    };
    VisionVerdict {
        found: outcome.is_ok(),
        fiducials_seen,
        lost_track,
        margin: numbers.margin,
        compressed,
        washed_out: deciding_refusal(outcome).and_then(washed_out),
    }
}
