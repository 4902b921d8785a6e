//! Printing the commands' JSON lines (CONTRACT.md), one a frame, as each frame is done; the
//! lines themselves are `diagnose::report`'s (the diagnosis screen's report writes them too).

pub use crate::diagnose::report::{FrameLine, file_name, recorded_frame_name};
use serde::Serialize;

/// Prints one JSON line on stdout and flushes it (a pipe reads each frame as it comes).
pub fn emit(line: &impl Serialize) -> anyhow::Result<()> {
    use std::io::Write;
    let mut stdout = std::io::stdout().lock();
    serde_json::to_writer(&mut stdout, line)?;
    writeln!(stdout)?;
    Ok(stdout.flush()?)
}
