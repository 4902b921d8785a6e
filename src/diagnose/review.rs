//! A recording diagnosed frame by frame for the diagnosis screen (no egui here). [`Review`] is
//! a plain struct that steps a [`Diagnoser`] over a recording's frames, with the recording's
//! own calibration, and keeps what the screen draws over each frame: the windows searched and
//! the candidates with their scores. [`spawn`] runs it on thread `atrs-diagnosis`: each frame
//! comes back through a bounded channel, and a waker asks the UI to repaint.

use super::{Diagnoser, Diagnosis};
use crate::camera::CameraModel;
use crate::engine::Waker;
use crate::record::{RecordError, RecordedFrame, Recording};
use crate::vision::not_found::Gate;
use crate::vision::search::WorldRect;
use crate::vision::{
    FiducialObservation, Mode, NotFound, Outcome, SearchPrior, TrackConfig, Tracker, Vision,
    VisionError,
};
use crossbeam_channel::{Receiver, Sender};
use image::GrayImage;
use nalgebra::Vector3;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// Points a side of a search window's outline (the lens bows its sides).
const OUTLINE_SAMPLES: usize = 8;
/// Frames in flight between the diagnosis thread and the screen: enough to keep the thread
/// busy while the screen paints, few enough that closing a recording stops it soon.
const EVENT_QUEUE: usize = 16;

/// Why a recording could not be reviewed.
#[derive(Debug, thiserror::Error)]
pub enum ReviewError {
    /// The recording, or the calibration it carries, could not be read.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// A frame does not fit the recording's calibration.
    #[error("{path}: frame {index}: {source}")]
    Vision {
        path: String,
        index: usize,
        source: VisionError,
    },
}

/// What became of a candidate the vision weighed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MarkVerdict {
    /// One of the pair the chair's pose was taken from.
    Found,
    /// It passed every per-candidate test, but no partner made a pair with it.
    Unpaired,
    /// This test rejected it.
    Rejected(Gate),
}

/// A candidate fiducial, where the screen marks it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CandidateMark {
    /// Where it matched, image pixels.
    pub pixel: [f64; 2],
    pub zncc: f64,
    /// The strongest rival peak about it, `zncc - margin` (none: not computed for it).
    pub second_zncc: Option<f64>,
    pub verdict: MarkVerdict,
}

impl CandidateMark {
    /// One of a found pair.
    pub fn found(fiducial: &FiducialObservation) -> Self {
        Self {
            pixel: [fiducial.u_px, fiducial.v_px],
            zncc: fiducial.zncc,
            second_zncc: Some(fiducial.zncc - fiducial.margin),
            verdict: MarkVerdict::Found,
        }
    }
}

/// One diagnosed frame, with what the screen draws over it.
#[derive(Debug, Clone)]
pub struct ReviewedFrame {
    pub index: usize,
    /// As `atrs diagnose` names it: `FILE.mcap#000012`.
    pub name: String,
    /// Since the recording's first frame, seconds.
    pub time_s: f64,
    pub image: Arc<GrayImage>,
    pub mode: Mode,
    pub outcome: Outcome,
    pub diagnosis: Diagnosis,
    /// The outlines of the windows searched, image pixels, each closed.
    pub windows_px: Vec<Vec<[f64; 2]>>,
    pub marks: Vec<CandidateMark>,
    /// Host time the diagnosis took, milliseconds (reported, never decided on).
    pub ms: f64,
}

/// A recording and a diagnoser stepping through its frames.
pub struct Review {
    path: PathBuf,
    frames: std::vec::IntoIter<RecordedFrame>,
    total: usize,
    next_index: usize,
    first_time_ns: Option<u64>,
    diagnoser: Diagnoser,
    camera: CameraModel,
    plane_z_m: f64,
    outcome: Option<String>,
    truncated: bool,
    /// The camera's settings by frame log time.
    camera_settings: std::collections::BTreeMap<u64, crate::record::topics::CameraSettingsMessage>,
}

impl Review {
    /// Reads the recording at `path` and prepares its diagnosis with its own calibration.
    pub fn open(path: &Path) -> Result<Self, ReviewError> {
        let recording = Recording::read(path)?;
        let calib = recording.calibration()?;
        let tracker = Tracker::new(Vision::new(&calib), TrackConfig::default());
        Ok(Self {
            path: path.to_path_buf(),
            total: recording.frames.len(),
            outcome: recording.outcome().map(str::to_owned),
            truncated: recording.truncated,
            frames: recording.frames.into_iter(),
            camera_settings: recording.camera_settings,
            next_index: 0,
            first_time_ns: None,
            diagnoser: Diagnoser::new(tracker, &calib),
            camera: CameraModel::new(&calib.camera),
            plane_z_m: calib.site.fiducial_height_m,
        })
    }

    /// Frames in the recording.
    pub fn len(&self) -> usize {
        self.total
    }

    pub fn is_empty(&self) -> bool {
        self.total == 0
    }

    /// How the recording ended (none: it was cut short).
    pub fn outcome(&self) -> Option<&str> {
        self.outcome.as_deref()
    }

    /// Diagnoses the next frame (none: all done).
    pub fn step(&mut self) -> Option<Result<ReviewedFrame, ReviewError>> {
        let frame = self.frames.next()?;
        let index = self.next_index;
        self.next_index += 1;
        let first_ns = *self.first_time_ns.get_or_insert(frame.log_time_ns);
        let searched = windows_searched(self.diagnoser.tracker());
        let start = std::time::Instant::now();
        let stepped = self.diagnoser.step(&frame.image);
        let ms = start.elapsed().as_secs_f64() * 1e3;
        let settings = self.camera_settings.get(&frame.log_time_ns);
        Some(match stepped {
            Ok((report, mut diagnosis)) => {
                diagnosis.metrics.exposure_s = settings.and_then(|s| s.exposure_s);
                diagnosis.metrics.gain = settings.and_then(|s| s.gain);
                Ok(ReviewedFrame {
                    index,
                    name: format!("{}#{index:06}", file_name(&self.path)),
                    time_s: frame.log_time_ns.saturating_sub(first_ns) as f64 * 1e-9,
                    windows_px: searched
                        .iter()
                        .map(|w| outline_px(&self.camera, w, self.plane_z_m))
                        .collect(),
                    marks: candidate_marks(&report.outcome, &self.camera, self.plane_z_m),
                    image: Arc::new(frame.image),
                    mode: report.mode,
                    outcome: report.outcome,
                    diagnosis,
                    ms,
                })
            }
            Err(source) => Err(ReviewError::Vision {
                path: self.path.display().to_string(),
                index,
                source,
            }),
        })
    }
}

/// The windows the tracker searches next: the two about the fiducials it predicts, or the
/// handoff window the localiser starts from.
pub fn windows_searched(tracker: &Tracker) -> Vec<WorldRect> {
    match tracker.next_search_windows() {
        Some(windows) => windows.to_vec(),
        None => vec![tracker.vision().search_window(SearchPrior::Handoff)],
    }
}

/// A window's outline on the fiducial plane, in image pixels (points behind the camera left
/// out).
pub fn outline_px(camera: &CameraModel, window: &WorldRect, plane_z_m: f64) -> Vec<[f64; 2]> {
    camera.outline_of(
        (window.min_xy_m, window.max_xy_m),
        plane_z_m,
        OUTLINE_SAMPLES,
    )
}

/// The candidates behind an outcome: the found pair, or the best candidate the search saw.
pub fn candidate_marks(
    outcome: &Outcome,
    camera: &CameraModel,
    plane_z_m: f64,
) -> Vec<CandidateMark> {
    let at = |xy: [f64; 2]| camera.project(Vector3::new(xy[0], xy[1], plane_z_m));
    match outcome {
        Ok(found) => found.fiducials.iter().map(CandidateMark::found).collect(),
        Err(NotFound::NoCandidate { best: Some(r), .. }) => at(r.world_xy_m)
            .map(|pixel| CandidateMark {
                pixel,
                zncc: r.zncc,
                second_zncc: r.margin.map(|m| r.zncc - m),
                verdict: MarkVerdict::Rejected(r.gate),
            })
            .into_iter()
            .collect(),
        Err(NotFound::NoValidPair { strongest: s, .. }) => at(s.world_xy_m)
            .map(|pixel| CandidateMark {
                pixel,
                zncc: s.zncc,
                second_zncc: Some(s.zncc - s.margin),
                verdict: MarkVerdict::Unpaired,
            })
            .into_iter()
            .collect(),
        Err(_) => Vec::new(),
    }
}

fn file_name(path: &Path) -> String {
    path.file_name().map_or_else(
        || path.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    )
}

/// What the diagnosis thread tells the screen.
#[derive(Debug)]
pub enum ReviewEvent {
    /// The recording was read: its frames and how it ended.
    Opened {
        frames: usize,
        outcome: Option<String>,
        truncated: bool,
    },
    Frame(Box<ReviewedFrame>),
    /// It could not be read, or a frame could not be diagnosed (what came before stays).
    Failed(String),
    /// Every frame is diagnosed.
    Finished,
}

/// The screen's end of a diagnosis thread. Dropping it stops the thread at its next frame.
pub struct ReviewHandle {
    events: Receiver<ReviewEvent>,
    stop: Arc<AtomicBool>,
}

impl ReviewHandle {
    /// The events that have arrived, without waiting.
    pub fn drain(&self) -> Vec<ReviewEvent> {
        self.events.try_iter().collect()
    }
}

impl Drop for ReviewHandle {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
    }
}

/// Diagnoses the recording at `path` on thread `atrs-diagnosis`; `waker` is called after each
/// event is queued.
pub fn spawn(path: PathBuf, waker: Waker) -> std::io::Result<ReviewHandle> {
    let (sender, events) = crossbeam_channel::bounded(EVENT_QUEUE);
    let stop = Arc::new(AtomicBool::new(false));
    let thread_stop = Arc::clone(&stop);
    std::thread::Builder::new()
        .name("atrs-diagnosis".into())
        .spawn(move || review_thread(&path, &sender, &thread_stop, &waker))?;
    Ok(ReviewHandle { events, stop })
}

fn review_thread(path: &Path, sender: &Sender<ReviewEvent>, stop: &AtomicBool, waker: &Waker) {
    // A send fails only when the screen has gone: then there is no one to tell.
    let send = |event: ReviewEvent| {
        let sent = sender.send(event).is_ok();
        waker();
        sent
    };
    let mut review = match Review::open(path) {
        Ok(review) => review,
        Err(error) => {
            send(ReviewEvent::Failed(error.to_string()));
            return;
        }
    };
    let opened = ReviewEvent::Opened {
        frames: review.len(),
        outcome: review.outcome.clone(),
        truncated: review.truncated,
    };
    if !send(opened) {
        return;
    }
    while let Some(result) = review.step() {
        if stop.load(Ordering::Relaxed) {
            return;
        }
        let event = match result {
            Ok(frame) => ReviewEvent::Frame(Box::new(frame)),
            Err(error) => {
                send(ReviewEvent::Failed(error.to_string()));
                return;
            }
        };
        if !send(event) {
            return;
        }
    }
    send(ReviewEvent::Finished);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calib::Calibration;
    use crate::vision::not_found::Rejected;

    fn nominal() -> (Calibration, CameraModel) {
        let calib = Calibration::nominal().unwrap();
        let camera = CameraModel::new(&calib.camera);
        (calib, camera)
    }

    #[test]
    fn a_rejected_candidate_is_marked_where_it_matched_with_its_gate() {
        let (calib, camera) = nominal();
        let plane_z_m = calib.site.fiducial_height_m;
        let handoff = calib.site.handoff_pose;
        let at_m = [handoff.x_m, handoff.y_m + 0.1];
        let best = Rejected {
            world_xy_m: at_m,
            zncc: 0.66,
            gate: Gate::Score,
            threshold: 0.7,
            ..Rejected::default()
        };
        let outcome: Outcome = Err(NotFound::NoCandidate {
            best: Some(best),
            expansions: 0,
        });
        let marks = candidate_marks(&outcome, &camera, plane_z_m);
        let expected = camera
            .project(Vector3::new(at_m[0], at_m[1], plane_z_m))
            .unwrap();
        assert_eq!(marks.len(), 1);
        assert_eq!(marks[0].pixel, expected);
        assert_eq!(marks[0].verdict, MarkVerdict::Rejected(Gate::Score));
        assert_eq!(marks[0].second_zncc, None, "no margin was computed for it");
        let nothing: Outcome = Err(NotFound::NoCandidate {
            best: None,
            expansions: 2,
        });
        assert!(candidate_marks(&nothing, &camera, plane_z_m).is_empty());
    }

    #[test]
    fn the_handoff_window_outline_is_closed_and_in_the_image() {
        let (calib, camera) = nominal();
        let tracker = Tracker::new(Vision::new(&calib), TrackConfig::default());
        let windows = windows_searched(&tracker);
        assert_eq!(windows.len(), 1, "localising searches the handoff window");
        let outline = outline_px(&camera, &windows[0], calib.site.fiducial_height_m);
        assert_eq!(outline.len(), 4 * OUTLINE_SAMPLES + 1);
        assert_eq!(outline.first(), outline.last());
        assert!(outline.iter().all(|p| camera.contains(*p)), "{outline:?}");
    }
}
