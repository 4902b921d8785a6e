//! A recording diagnosed frame by frame for the diagnosis screen (no egui here). [`Review`] is
//! a plain struct that steps a [`Diagnoser`] over a recording's frames, with the recording's
//! own calibration, and keeps what the screen draws over each frame: the windows searched and
//! the candidates with their scores. [`spawn`] runs it on thread `atrs-diagnosis`: each frame
//! comes back through a bounded channel, and a waker asks the UI to repaint.

use super::{Diagnoser, Diagnosis};
use crate::camera::CameraModel;
use crate::diagnose::metrics::SATURATED_DN;
use crate::engine::Waker;
use crate::record::{Finished, RecordError, RecordingStream, finished_summary};
use crate::vision::not_found::{Gate, Rejected};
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

/// Bins of a preview's histogram (8 gray levels each).
pub const HISTOGRAM_BINS: usize = 32;
/// A preview's pixels per frame pixel, each way.
pub const PREVIEW_SCALE: f64 = 0.5;

/// What the diagnosis screen keeps of a frame: half its size each way (the screen shows a
/// frame at half size or less), which 2 x 2 blocks held a clipped pixel, and the whole frame's
/// histogram. A quarter of the frame's memory: a two-minute attempt's 1,800 frames keep 0.4 GB
/// instead of 1.4.
#[derive(Debug, Clone, PartialEq)]
pub struct FramePreview {
    /// Each pixel the mean of a 2 x 2 block of the frame.
    pub image: GrayImage,
    /// One bit a preview pixel: a pixel of its block was clipped.
    clipped: Vec<u64>,
    /// The frame's gray levels in [`HISTOGRAM_BINS`] bins.
    pub histogram: [u64; HISTOGRAM_BINS],
}

impl FramePreview {
    pub fn of(frame: &GrayImage) -> Self {
        let (width, height) = ((frame.width() / 2).max(1), (frame.height() / 2).max(1));
        let mut clipped = vec![0_u64; (width * height) as usize / 64 + 1];
        let image = GrayImage::from_fn(width, height, |u, v| {
            let block = [(0, 0), (1, 0), (0, 1), (1, 1)].map(|(du, dv)| {
                let (x, y) = (
                    (2 * u + du).min(frame.width() - 1),
                    (2 * v + dv).min(frame.height() - 1),
                );
                frame.get_pixel(x, y)[0]
            });
            if block.iter().any(|level| *level >= SATURATED_DN) {
                let index = (v * width + u) as usize;
                clipped[index / 64] |= 1 << (index % 64);
            }
            image::Luma([(block.iter().map(|l| u32::from(*l)).sum::<u32>() / 4) as u8])
        });
        Self {
            image,
            clipped,
            histogram: histogram(frame),
        }
    }

    /// Whether preview pixel `index` (row-major) covers a clipped pixel of the frame.
    pub fn clipped(&self, index: usize) -> bool {
        self.clipped
            .get(index / 64)
            .is_some_and(|word| word & (1 << (index % 64)) != 0)
    }
}

/// Counts of gray levels in [`HISTOGRAM_BINS`] bins.
pub fn histogram(image: &GrayImage) -> [u64; HISTOGRAM_BINS] {
    let mut bins = [0_u64; HISTOGRAM_BINS];
    let per_bin = 256 / HISTOGRAM_BINS;
    for value in image.as_raw() {
        bins[usize::from(*value) / per_bin] += 1;
    }
    bins
}

/// One diagnosed frame, with what the screen draws over it.
#[derive(Debug, Clone)]
pub struct ReviewedFrame {
    pub index: usize,
    /// As `atrs diagnose` names it: `FILE.mcap#000012`.
    pub name: String,
    /// Since the recording's first frame, seconds.
    pub time_s: f64,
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
    /// Read a frame at a time (a long attempt's file is a gigabyte).
    frames: RecordingStream,
    /// From the file's summary; none when it has none (cut short, or still being written).
    finished: Option<Finished>,
    next_index: usize,
    first_time_ns: Option<u64>,
    diagnoser: Diagnoser,
    camera: CameraModel,
    plane_z_m: f64,
}

impl Review {
    /// Reads the recording at `path` and prepares its diagnosis with its own calibration.
    pub fn open(path: &Path) -> Result<Self, ReviewError> {
        let frames = RecordingStream::open(path)?;
        let calib = frames.calibration().clone();
        let tracker = Tracker::new(Vision::new(&calib), TrackConfig::default());
        Ok(Self {
            path: path.to_path_buf(),
            finished: finished_summary(path)?,
            frames,
            next_index: 0,
            first_time_ns: None,
            diagnoser: Diagnoser::new(tracker, &calib),
            camera: CameraModel::new(&calib.camera),
            plane_z_m: calib.site.fiducial_height_m,
        })
    }

    /// Frames in the recording, when its summary tells (none: cut short, or still being
    /// written).
    pub fn frames(&self) -> Option<usize> {
        self.finished.as_ref().map(|f| f.frames)
    }

    /// How the recording ended (none: cut short, or finished without an outcome).
    pub fn outcome(&self) -> Option<&str> {
        self.finished.as_ref().and_then(|f| f.outcome.as_deref())
    }

    /// Whether the file has no summary (cut short, or still being written).
    pub fn unfinished(&self) -> bool {
        self.finished.is_none()
    }

    /// Diagnoses the next frame (none: all done); the frame comes back with its diagnosis.
    pub fn step(&mut self) -> Option<Result<(ReviewedFrame, GrayImage), ReviewError>> {
        let frame = match self.frames.next_frame()? {
            Ok(frame) => frame,
            Err(error) => return Some(Err(error.into())),
        };
        let index = self.next_index;
        self.next_index += 1;
        let first_ns = *self.first_time_ns.get_or_insert(frame.log_time_ns);
        let searched = windows_searched(self.diagnoser.tracker());
        let start = std::time::Instant::now();
        let stepped = self.diagnoser.step(&frame.image);
        let ms = start.elapsed().as_secs_f64() * 1e3;
        let settings = frame.settings;
        Some(match stepped {
            Ok((report, mut diagnosis)) => {
                diagnosis.metrics.exposure_s = settings.and_then(|s| s.exposure_s);
                diagnosis.metrics.gain = settings.and_then(|s| s.gain);
                let reviewed = ReviewedFrame {
                    index,
                    name: super::report::recorded_frame_name(&self.path, index),
                    time_s: frame.log_time_ns.saturating_sub(first_ns) as f64 * 1e-9,
                    windows_px: searched
                        .iter()
                        .map(|w| outline_px(&self.camera, w, self.plane_z_m))
                        .collect(),
                    marks: candidate_marks(&report.outcome, &self.camera, self.plane_z_m),
                    mode: report.mode,
                    outcome: report.outcome,
                    diagnosis,
                    ms,
                };
                Ok((reviewed, frame.image))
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

/// The candidates behind an outcome: the found pair; or the best candidate the search saw,
/// with the match refused where its partner would be.
pub fn candidate_marks(
    outcome: &Outcome,
    camera: &CameraModel,
    plane_z_m: f64,
) -> Vec<CandidateMark> {
    let at = |xy: [f64; 2]| camera.project(Vector3::new(xy[0], xy[1], plane_z_m));
    let refused = |r: &Rejected| {
        at(r.world_xy_m).map(|pixel| CandidateMark {
            pixel,
            zncc: r.zncc,
            second_zncc: r.margin.map(|m| r.zncc - m),
            verdict: MarkVerdict::Rejected(r.gate),
        })
    };
    match outcome {
        Ok(found) => found.fiducials.iter().map(CandidateMark::found).collect(),
        Err(NotFound::NoCandidate { best: Some(r), .. }) => refused(r).into_iter().collect(),
        Err(NotFound::NoValidPair {
            strongest: s,
            partner_refused,
            ..
        }) => at(s.world_xy_m)
            .map(|pixel| CandidateMark {
                pixel,
                zncc: s.zncc,
                second_zncc: Some(s.zncc - s.margin),
                verdict: MarkVerdict::Unpaired,
            })
            .into_iter()
            .chain(partner_refused.as_deref().and_then(refused))
            .collect(),
        Err(_) => Vec::new(),
    }
}

/// What the diagnosis thread tells the screen.
#[derive(Debug)]
pub enum ReviewEvent {
    /// The recording was opened: its frames and how it ended, as its summary tells (none of
    /// either when it has no summary: `unfinished`).
    Opened {
        frames: Option<usize>,
        outcome: Option<String>,
        unfinished: bool,
    },
    /// A frame diagnosed, with what the screen shows of it.
    Frame(Box<ReviewedFrame>, Arc<FramePreview>),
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
        frames: review.frames(),
        outcome: review.outcome().map(str::to_owned),
        unfinished: review.unfinished(),
    };
    if !send(opened) {
        return;
    }
    while let Some(result) = review.step() {
        if stop.load(Ordering::Relaxed) {
            return;
        }
        let event = match result {
            Ok((frame, image)) => {
                ReviewEvent::Frame(Box::new(frame), Arc::new(FramePreview::of(&image)))
            }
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
mod tests;
