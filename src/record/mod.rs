//! Recordings (CONTRACT "Recordings"): MCAP files of what the engine saw and did, for the field
//! engineer who must find out why a docking failed, and a frame source that replays them.
//!
//! [`writer::Recorder`] writes one file: the calibration as attachments and its ids as
//! metadata, then per engine step the camera frame (`foxglove.RawImage` mono8 or
//! `foxglove.CompressedImage` PNG), the detections, the pose, the engine's state with its reason
//! codes, the chair command, the links' health and the camera settings, each a JSON message
//! with a JSON Schema (`assets/schemas/`). Every step ends its chunk, so a file cut short (kill
//! -9, power loss) reads back to its last complete step. [`reader::Recording`] reads one back,
//! up to the damage. [`thread`] runs a recorder on its own thread behind a bounded queue, so
//! that recording never makes the engine wait.

pub mod reader;
pub mod replay;
pub mod stream;
pub mod thread;
pub mod topics;
pub mod writer;

pub use reader::{Finished, RecordedFrame, Recording, finished_summary, outcome_of};
pub use stream::{RecordingStream, StreamedFrame};
pub use writer::{FrameFormat, Recorder};

/// Errors of writing or reading a recording.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The file could not be created, written or read.
    #[error("{path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    /// The MCAP library refused a record, or the file is not MCAP.
    #[error("{path}: MCAP: {source}")]
    Mcap {
        path: String,
        source: mcap::McapError,
    },
    /// A message could not be encoded or decoded as its topic's JSON.
    #[error("{path}: topic {topic}: {detail}")]
    Message {
        path: String,
        topic: String,
        detail: String,
    },
    /// A frame could not be encoded or decoded.
    #[error("{path}: frame at {log_time_ns} ns: {detail}")]
    Frame {
        path: String,
        log_time_ns: u64,
        detail: String,
    },
    /// The recording holds no calibration (attachments `camera.json` and `site.json`).
    #[error("{path}: no calibration attached ({detail})")]
    NoCalibration { path: String, detail: String },
}

/// Nanoseconds of a time in seconds (MCAP log times; negative times clamp to 0).
pub fn nanoseconds(time_s: f64) -> u64 {
    (time_s.max(0.0) * 1e9).round() as u64
}
