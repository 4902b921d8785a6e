//! Printing the commands' JSON lines (CONTRACT.md), one a frame, as each frame is done; the
//! lines themselves are `diagnose::report`'s (the diagnosis screen's report writes them too).

pub use crate::diagnose::report::FrameLine;
use serde::Serialize;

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
