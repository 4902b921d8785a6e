//! `atrs simulate --record DIR`: one recording a trial, written as the docking runs (simulated
//! time: writing costs host time only, never changes an outcome).

use super::DockingOutcome;
use crate::calib::Calibration;
use crate::engine::{Reason, StepOutput};
use crate::record::{FrameFormat, Recorder};
use std::path::{Path, PathBuf};

/// Where a study's trials are recorded.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TrialRecordings {
    pub dir: PathBuf,
    /// The calibration folder whose files each recording carries.
    pub calib_dir: PathBuf,
    pub format: FrameFormat,
}

impl TrialRecordings {
    /// The recording of trial `index`: `DIR/trial-NNNNNN.mcap`.
    pub fn path_of(&self, index: usize) -> PathBuf {
        self.dir.join(format!(
            "trial-{index:06}.{}",
            crate::record::thread::EXTENSION
        ))
    }
}

/// A trial's recorder; a write that fails is logged and ends the recording, not the docking.
pub struct TrialRecorder {
    recorder: Option<Recorder>,
}

impl TrialRecorder {
    /// Opens trial `index`'s recording (none when `recordings` is `None`).
    pub fn open(recordings: Option<&TrialRecordings>, calib: &Calibration, index: usize) -> Self {
        let recorder = recordings.and_then(|to| {
            let path = to.path_of(index);
            Recorder::create(&path, calib, &to.calib_dir, to.format)
                .map_err(|error| log::warn!("trial {index} not recorded: {error}"))
                .ok()
        });
        Self { recorder }
    }

    pub fn step(&mut self, output: &StepOutput) {
        let Some(recorder) = self.recorder.as_mut() else {
            return;
        };
        let frame = output
            .frame
            .as_ref()
            .map(|f| (f.image.as_ref(), f.timestamp_s));
        if let Err(error) = recorder.write_step(frame, &output.telemetry, 0) {
            log::warn!("recording ended early: {error}");
            self.recorder = None;
        }
    }

    /// Closes the recording with the docking's outcome (`docked` or the failure's code).
    pub fn finish(self, outcome: &DockingOutcome) {
        let Some(recorder) = self.recorder else {
            return;
        };
        let code = match outcome {
            DockingOutcome::Docked => "docked",
            DockingOutcome::Failed(failure) => failure.code(),
        };
        let path: PathBuf = recorder.path().to_path_buf();
        if let Err(error) = recorder.finish(code) {
            log::warn!("{}: not finished: {error}", Path::display(&path));
        }
    }
}
