//! The diagnosis screen's list of the recordings folder: newest first, each with how its
//! attempt ended, read from the file's summary alone (`record::outcome_of`).

use super::file_stem;
use std::path::{Path, PathBuf};

/// A recording of the folder, as listed.
pub(super) struct Listed {
    pub path: PathBuf,
    bytes: u64,
    /// How it ended, in words.
    ended: String,
}

impl Listed {
    pub fn label(&self) -> String {
        format!(
            "{}\n{} ({:.1} MB)",
            file_stem(&self.path),
            self.ended,
            self.bytes as f64 / 1e6
        )
    }
}

/// The folder's recordings, newest first, each with how it ended.
pub(super) fn list_recordings(dir: &Path) -> Vec<Listed> {
    let mut listing: Vec<Listed> = crate::record::thread::recordings_in(dir)
        .into_iter()
        .map(|(path, bytes)| {
            // No outcome in the summary: cut short, or still being written.
            let ended = match crate::record::outcome_of(&path) {
                Ok(outcome) => ended_words(outcome.as_deref(), true),
                Err(error) => format!("unreadable: {error}"),
            };
            Listed { path, bytes, ended }
        })
        .collect();
    listing.reverse();
    listing
}

/// How a recording ended, in words.
pub(super) fn ended_words(outcome: Option<&str>, truncated: bool) -> String {
    match (outcome, truncated) {
        (Some(outcome), _) => outcome.replace('_', " "),
        (None, true) => "unfinished (cut short, or still recording)".to_owned(),
        (None, false) => "no outcome recorded".to_owned(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_recording_is_listed_by_its_outcome_in_words_or_as_unfinished() {
        assert_eq!(
            ended_words(Some("chair_not_found"), false),
            "chair not found"
        );
        assert_eq!(
            ended_words(None, true),
            "unfinished (cut short, or still recording)"
        );
        assert_eq!(ended_words(None, false), "no outcome recorded");
    }
}
