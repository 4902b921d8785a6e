//! The JSON lines of `atrs locate` and `atrs track` (CONTRACT.md): field names and order fixed,
//! extra diagnosis fields (`zncc`, `margin`, `contrast_dn` per fiducial) and the not-found
//! reason's stable `code` (CONTRACT.md "Reason codes") added.

use crate::engine::Reason;
use crate::geometry::Pose;
use crate::vision::{FiducialObservation, Mode, Outcome};
use serde::Serialize;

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
pub fn file_name(path: &std::path::Path) -> String {
    path.file_name().map_or_else(
        || path.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    )
}

/// Prints one JSON line on stdout and flushes it (a pipe reads each frame as it comes).
pub fn emit(line: &impl Serialize) -> anyhow::Result<()> {
    use std::io::Write;
    let mut stdout = std::io::stdout().lock();
    serde_json::to_writer(&mut stdout, line)?;
    writeln!(stdout)?;
    Ok(stdout.flush()?)
}
