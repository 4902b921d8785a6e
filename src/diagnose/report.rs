//! The per-frame JSON lines of `atrs locate`, `track` and `diagnose` (CONTRACT.md: field names
//! and order fixed; `zncc`, `margin`, `contrast_dn` per fiducial and the not-found reason's
//! stable `code` added), and the report the diagnosis screen exports for an engineer's ticket:
//! the same lines as `atrs diagnose` gives on the recording, with its plots.

use super::Diagnosis;
use crate::engine::Reason;
use crate::geometry::Pose;
use crate::plots::diagnosis::{TimelineFrame, write_diagnosis};
use crate::vision::{FiducialObservation, Mode, Outcome};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// The report's JSON lines, one a frame.
pub const REPORT_JSONL: &str = "diagnosis.jsonl";

#[derive(Debug, Serialize)]
pub struct FrameLine<'a> {
    pub frame: &'a str,
    pub found: bool,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub code: Option<&'static str>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pose: Option<Pose>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fiducials: Option<[FiducialObservation; 2]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mode: Option<Mode>,
    pub ms: f64,
}

impl<'a> FrameLine<'a> {
    pub fn new(frame: &'a str, outcome: &Outcome, mode: Option<Mode>, ms: f64) -> Self {
        let found = outcome.as_ref().ok();
        Self {
            frame,
            found: found.is_some(),
            reason: outcome.as_ref().err().map(ToString::to_string),
            code: outcome.as_ref().err().map(Reason::code),
            pose: found.map(|f| f.pose),
            fiducials: found.map(|f| f.fiducials),
            mode,
            ms: (ms * 1000.0).round() / 1000.0,
        }
    }
}

/// A file's name for the JSON lines (the whole path if it has none).
pub fn file_name(path: &Path) -> String {
    path.file_name().map_or_else(
        || path.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    )
}

/// A recorded frame's name in the JSON lines: `FILE.mcap#000012`.
pub fn recorded_frame_name(path: &Path, index: usize) -> String {
    format!("{}#{index:06}", file_name(path))
}

/// One line of `atrs diagnose`: `locate`'s fields, then the diagnosis's.
#[derive(Debug, Serialize)]
pub struct DiagnoseLine<'a> {
    #[serde(flatten)]
    pub frame: FrameLine<'a>,
    #[serde(flatten)]
    pub diagnosis: &'a Diagnosis,
}

/// One frame of a report.
pub struct ReportFrame<'a> {
    pub name: &'a str,
    pub outcome: &'a Outcome,
    pub mode: Mode,
    pub diagnosis: &'a Diagnosis,
    /// Host time the frame's diagnosis took (reported, never decided on).
    pub ms: f64,
}

impl ReportFrame<'_> {
    /// The frame as the timeline plots it.
    pub fn timeline_frame(&self) -> TimelineFrame {
        TimelineFrame {
            name: self.name.to_owned(),
            found: self.outcome.is_ok(),
            diagnosis: self.diagnosis.clone(),
        }
    }

    /// The frame's line of `atrs diagnose`.
    pub fn line(&self) -> DiagnoseLine<'_> {
        DiagnoseLine {
            frame: FrameLine::new(self.name, self.outcome, Some(self.mode), self.ms),
            diagnosis: self.diagnosis,
        }
    }
}

/// Why a report could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// The folder or a file in it could not be written.
    #[error("cannot write {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// A line did not serialise (a metric that is not a number).
    #[error("cannot write a line of {path}: {source}")]
    Json {
        path: PathBuf,
        source: serde_json::Error,
    },
    /// The plots could not be drawn.
    #[error(transparent)]
    Plot(#[from] crate::plots::PlotError),
}

/// Writes `dir/diagnosis.jsonl` (the lines of `atrs diagnose`), `dir/timeline.png` and
/// `dir/causes.md` (those of `atrs diagnose --plot`).
pub fn write_report(dir: &Path, frames: &[ReportFrame]) -> Result<(), ReportError> {
    let timeline: Vec<TimelineFrame> = frames.iter().map(ReportFrame::timeline_frame).collect();
    write_diagnosis(&timeline, dir)?;
    let path = dir.join(REPORT_JSONL);
    let mut text = Vec::new();
    for frame in frames {
        serde_json::to_writer(&mut text, &frame.line()).map_err(|source| ReportError::Json {
            path: path.clone(),
            source,
        })?;
        text.push(b'\n');
    }
    std::fs::write(&path, text).map_err(|source| ReportError::Io { path, source })
}
