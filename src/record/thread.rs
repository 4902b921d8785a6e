//! The recorder thread: the engine offers each step through a bounded queue and never waits
//! (a full queue drops the step and counts it); the thread writes every docking attempt whole
//! into its own file and, between attempts, a ring of short idle segments, and keeps the
//! folder under its size cap by removing the oldest files first.

use super::RecordError;
use super::writer::{FrameFormat, Recorder};
use crate::calib::Calibration;
use crate::engine::links::Frame;
use crate::engine::reasons::Reason;
use crate::engine::{DriveMode, Telemetry};
use crossbeam_channel::{Receiver, Sender, TrySendError, bounded};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::SystemTime;

/// Steps the queue holds (about 2 s at 15 Hz): enough to ride out a slow PNG or disk write.
pub const QUEUE_STEPS: usize = 32;
/// The recordings folder's default size cap. A whole 1024 x 768 frame is about 0.49 MB in its
/// message (PNG, base64 in JSON), 7.4 MB/s at 15 Hz: a 2-minute docking attempt is about 0.9 GB.
pub const DEFAULT_MAX_TOTAL_BYTES: u64 = 4_000_000_000;
/// Idle segments are this long (simulated or real seconds of the engine's clock).
pub const DEFAULT_IDLE_SEGMENT_S: f64 = 60.0;
/// ... and the last this many seconds of them are kept (about 0.9 GB of whole frames).
pub const DEFAULT_IDLE_KEEP_S: f64 = 120.0;
/// The file extension of recordings.
pub const EXTENSION: &str = "mcap";
/// File name ending of idle segments (attempts end `-dock` or `-undock`).
const IDLE_SUFFIX: &str = "-idle";

/// Where and how to record.
#[derive(Debug, Clone)]
pub struct RecorderConfig {
    pub dir: PathBuf,
    /// The calibration folder whose files each recording carries.
    pub calib_dir: PathBuf,
    pub format: FrameFormat,
    pub max_total_bytes: u64,
    pub idle_segment_s: f64,
    pub idle_keep_s: f64,
}

impl RecorderConfig {
    pub fn new(dir: PathBuf, calib_dir: PathBuf) -> Self {
        Self {
            dir,
            calib_dir,
            format: FrameFormat::default(),
            max_total_bytes: DEFAULT_MAX_TOTAL_BYTES,
            idle_segment_s: DEFAULT_IDLE_SEGMENT_S,
            idle_keep_s: DEFAULT_IDLE_KEEP_S,
        }
    }
}

/// One engine step to record.
pub struct RecordStep {
    pub frame: Option<Frame>,
    pub telemetry: Telemetry,
}

/// What the app shows of its recorder (plain text: where it records, what it dropped).
#[derive(Debug, Clone)]
pub struct RecorderStatus {
    dir: PathBuf,
    dropped: Arc<AtomicU64>,
}

impl RecorderStatus {
    /// "Recording into recordings (0 steps dropped)".
    pub fn line(&self) -> String {
        format!(
            "Recording into {} ({} steps dropped)",
            self.dir.display(),
            self.dropped.load(Ordering::Relaxed)
        )
    }
}

/// The engine's side of the recorder.
pub struct RecorderHandle {
    sender: Option<Sender<RecordStep>>,
    dir: PathBuf,
    dropped: Arc<AtomicU64>,
    thread: Option<std::thread::JoinHandle<Result<(), RecordError>>>,
}

impl RecorderHandle {
    /// Offers a step without waiting: `false` (and counted) when the queue is full.
    pub fn offer_step(&self, step: RecordStep) -> bool {
        let Some(sender) = &self.sender else {
            return false;
        };
        match sender.try_send(step) {
            Ok(()) => true,
            Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) => {
                self.dropped.fetch_add(1, Ordering::Relaxed);
                false
            }
        }
    }

    /// Steps dropped so far because the recorder was behind.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    /// A view of where it records and what it dropped, for the app to show.
    pub fn status(&self) -> RecorderStatus {
        RecorderStatus {
            dir: self.dir.clone(),
            dropped: self.dropped.clone(),
        }
    }

    /// Writes what is queued, closes the open file and ends the thread.
    pub fn finish(mut self) -> Result<(), RecordError> {
        self.sender = None;
        match self.thread.take().map(std::thread::JoinHandle::join) {
            Some(Ok(result)) => result,
            Some(Err(_)) | None => Ok(()),
        }
    }
}

impl Drop for RecorderHandle {
    fn drop(&mut self) {
        self.sender = None;
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

impl crate::engine::StepSink for RecorderHandle {
    fn offer(&self, output: &crate::engine::StepOutput) {
        self.offer_step(RecordStep {
            frame: output.frame.clone(),
            telemetry: output.telemetry.clone(),
        });
    }
}

/// Starts the recorder thread (`atrs-recorder`), writing into `config.dir` (created).
pub fn spawn(config: RecorderConfig, calib: Calibration) -> std::io::Result<RecorderHandle> {
    std::fs::create_dir_all(&config.dir)?;
    let (sender, receiver) = bounded(QUEUE_STEPS);
    let dropped = Arc::new(AtomicU64::new(0));
    let counter = dropped.clone();
    let dir = config.dir.clone();
    let thread = std::thread::Builder::new()
        .name("atrs-recorder".to_owned())
        .spawn(move || {
            let result = run(&config, &calib, &receiver, &counter);
            // Nobody may be waiting for the result (the app ends by dropping the handle): the
            // log says why recording stopped; the steps offered since are counted as dropped.
            if let Err(error) = &result {
                log::error!("recording stopped: {error}");
            }
            result
        })?;
    Ok(RecorderHandle {
        sender: Some(sender),
        dir,
        dropped,
        thread: Some(thread),
    })
}

/// The open file and what it holds.
struct OpenFile {
    recorder: Recorder,
    attempt: bool,
    started_s: f64,
}

fn run(
    config: &RecorderConfig,
    calib: &Calibration,
    steps: &Receiver<RecordStep>,
    dropped: &AtomicU64,
) -> Result<(), RecordError> {
    let mut open: Option<OpenFile> = None;
    let mut last: Option<Telemetry> = None;
    for step in steps {
        let attempt = is_attempt(step.telemetry.mode);
        let time_s = step.telemetry.time_s;
        // An idle segment ends when an attempt starts or its time is up.
        if let Some(file) = open
            .take_if(|f| !f.attempt && (attempt || time_s - f.started_s >= config.idle_segment_s))
        {
            close(file, last.as_ref().unwrap_or(&step.telemetry), config)?;
        }
        let file = match open.as_mut() {
            Some(file) => file,
            None => open.insert(create(config, calib, &step.telemetry, attempt)?),
        };
        write(file, &step, dropped)?;
        // An attempt's file ends with its last step: the stop and its reason.
        if let Some(file) = open.take_if(|f| f.attempt && !attempt) {
            close(file, &step.telemetry, config)?;
        }
        last = Some(step.telemetry);
    }
    if let (Some(file), Some(telemetry)) = (open, last) {
        close(file, &telemetry, config)?;
    }
    Ok(())
}

fn is_attempt(mode: DriveMode) -> bool {
    matches!(mode, DriveMode::Dock | DriveMode::Undock)
}

fn write(file: &mut OpenFile, step: &RecordStep, dropped: &AtomicU64) -> Result<(), RecordError> {
    let frame = step
        .frame
        .as_ref()
        .map(|f| (f.image.as_ref(), f.timestamp_s));
    file.recorder
        .write_step(frame, &step.telemetry, dropped.load(Ordering::Relaxed))
}

fn create(
    config: &RecorderConfig,
    calib: &Calibration,
    telemetry: &Telemetry,
    attempt: bool,
) -> Result<OpenFile, RecordError> {
    let kind = match (attempt, telemetry.mode) {
        (true, DriveMode::Undock) => "-undock",
        (true, _) => "-dock",
        (false, _) => IDLE_SUFFIX,
    };
    let path = free_name(
        &config.dir,
        &crate::calib::timestamp(SystemTime::now()),
        kind,
    );
    Ok(OpenFile {
        recorder: Recorder::create(&path, calib, &config.calib_dir, config.format)?,
        attempt,
        started_s: telemetry.time_s,
    })
}

/// `DIR/STAMP KIND.mcap`, or with `-2`, `-3`... when a file of that second exists.
fn free_name(dir: &Path, stamp: &str, kind: &str) -> PathBuf {
    let mut path = dir.join(format!("{stamp}{kind}.{EXTENSION}"));
    let mut n = 2;
    while path.exists() {
        path = dir.join(format!("{stamp}{kind}-{n}.{EXTENSION}"));
        n += 1;
    }
    path
}

fn close(file: OpenFile, last: &Telemetry, config: &RecorderConfig) -> Result<(), RecordError> {
    let outcome = match file.attempt {
        true => attempt_outcome(last),
        false => "idle".to_owned(),
    };
    let attempt = file.attempt;
    let path = file.recorder.finish(&outcome)?;
    if !attempt {
        prune_idle(
            &config.dir,
            config.idle_keep_s / config.idle_segment_s.max(1e-3),
            &path,
        );
    }
    prune_to_cap(&config.dir, config.max_total_bytes);
    Ok(())
}

/// How an attempt ended: `docked`, the stop's or the refusal's reason code, or `stopped`.
pub fn attempt_outcome(last: &Telemetry) -> String {
    if last.docking == crate::control::DockingState::Docked && last.lift.lock_engaged {
        return "docked".to_owned();
    }
    match (&last.safe_stop, &last.refusal) {
        (Some(why), _) => why.code().to_owned(),
        (None, Some(refusal)) => refusal.code().to_owned(),
        (None, None) => "stopped".to_owned(),
    }
}

/// The recordings of a folder, oldest first (names start with the date and time).
pub fn recordings_in(dir: &Path) -> Vec<(PathBuf, u64)> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut files: Vec<(PathBuf, u64)> = entries
        .filter_map(Result::ok)
        .filter(|e| e.path().extension().is_some_and(|x| x == EXTENSION))
        .filter_map(|e| Some((e.path(), e.metadata().ok()?.len())))
        .collect();
    files.sort();
    files
}

/// Keeps the newest `keep_segments` idle segments (rounded up).
fn prune_idle(dir: &Path, keep_segments: f64, just_closed: &Path) {
    let idle: Vec<PathBuf> = recordings_in(dir)
        .into_iter()
        .map(|(path, _)| path)
        .filter(|p| is_idle(p) || p == just_closed)
        .collect();
    let keep = keep_segments.ceil().max(1.0) as usize;
    for path in idle.iter().take(idle.len().saturating_sub(keep)) {
        let _ = std::fs::remove_file(path);
    }
}

fn is_idle(path: &Path) -> bool {
    path.file_stem()
        .is_some_and(|s| s.to_string_lossy().contains(IDLE_SUFFIX))
}

/// Removes recordings until the folder holds at most `max_total_bytes`: idle segments first,
/// oldest first, then the oldest attempts; never the newest file (the one just closed, what
/// the engineer will ask for).
fn prune_to_cap(dir: &Path, max_total_bytes: u64) {
    let mut files = recordings_in(dir);
    let mut total: u64 = files.iter().map(|(_, bytes)| bytes).sum();
    files.pop();
    // A stable sort: idle before attempts, each still oldest first.
    files.sort_by_key(|(path, _)| !is_idle(path));
    for (path, bytes) in files {
        if total <= max_total_bytes {
            break;
        }
        if std::fs::remove_file(&path).is_ok() {
            total -= bytes;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn over_the_cap_idle_segments_go_before_any_attempt_and_the_newest_file_stays() {
        let scratch = tempfile::tempdir().unwrap();
        let dir = scratch.path();
        let names = [
            "20261215-100000-idle.mcap",
            "20261215-100100-dock.mcap",
            "20261215-100200-idle.mcap",
            "20261215-100300-idle.mcap",
        ];
        for name in names {
            std::fs::write(dir.join(name), [0u8; 100]).unwrap();
        }
        prune_to_cap(dir, 250);
        let left: Vec<String> = recordings_in(dir)
            .iter()
            .map(|(p, _)| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(left, [names[1], names[3]]);
        prune_to_cap(dir, 0);
        let left = recordings_in(dir);
        assert_eq!(left.len(), 1, "the newest stays: {left:?}");
    }
}
