//! A recording read frame by frame from its file, one frame in memory at a time. A docking
//! recorded whole in the app is about 0.5 MB a frame (7.4 MB/s), so a two-minute attempt is a
//! gigabyte; [`super::Recording::read`], which holds the file and every decoded frame (about
//! 1.6 MB a frame), is for tests and replays. `atrs track`, `atrs diagnose` and the diagnosis
//! screen stream.

use super::RecordError;
use super::reader::{calibration_from, decode_image};
use super::topics::{self, CameraSettingsMessage};
use crate::calib::Calibration;
use image::GrayImage;
use mcap::records::{Record, op};
use mcap::sans_io::{LinearReadEvent, LinearReader};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufReader, Read};
use std::path::{Path, PathBuf};

/// One frame as streamed, with what the camera was set to for it.
#[derive(Debug, Clone, PartialEq)]
pub struct StreamedFrame {
    /// Capture time, nanoseconds (the message's log time).
    pub log_time_ns: u64,
    pub image: GrayImage,
    /// The step's `/camera/settings` (none when the step wrote none).
    pub settings: Option<CameraSettingsMessage>,
}

/// A recording's frames, read as they are asked for.
pub struct RecordingStream {
    path: PathBuf,
    calibration: Calibration,
    messages: mcap::io::MessageReader<BufReader<File>>,
    /// The last frame read, until its step's other messages have gone by.
    pending: Option<StreamedFrame>,
    truncated: bool,
}

impl RecordingStream {
    /// Opens `path` and reads the calibration it carries (its attachments come first).
    pub fn open(path: &Path) -> Result<Self, RecordError> {
        let calibration = calibration_from(path, &attachments_of(path)?)?;
        let file = File::open(path).map_err(|source| io_error(path, source))?;
        Ok(Self {
            path: path.to_path_buf(),
            calibration,
            messages: mcap::io::MessageReader::new(BufReader::new(file)),
            pending: None,
            truncated: false,
        })
    }

    /// The calibration the recording was made with.
    pub fn calibration(&self) -> &Calibration {
        &self.calibration
    }

    /// Whether the file ended in damage (cut short) before its summary; known once the frames
    /// have been read.
    pub fn truncated(&self) -> bool {
        self.truncated
    }

    /// The next frame (none: the end, or the damage of a file cut short).
    pub fn next_frame(&mut self) -> Option<Result<StreamedFrame, RecordError>> {
        loop {
            let message = match self.messages.next() {
                Some(Ok(message)) => message,
                Some(Err(_)) => {
                    self.truncated = true;
                    return self.pending.take().map(Ok);
                }
                None => return self.pending.take().map(Ok),
            };
            match message.channel.topic.as_str() {
                topics::IMAGE => {
                    let image = match decode_image(&self.path, &message.data, message.log_time) {
                        Ok(image) => image,
                        Err(error) => return Some(Err(error)),
                    };
                    let frame = StreamedFrame {
                        log_time_ns: message.log_time,
                        image,
                        settings: None,
                    };
                    if let Some(previous) = self.pending.replace(frame) {
                        return Some(Ok(previous));
                    }
                }
                topics::CAMERA_SETTINGS => {
                    // The step's topics follow its frame, at the frame's log time.
                    if let Some(frame) = self
                        .pending
                        .as_mut()
                        .filter(|f| f.log_time_ns == message.log_time)
                    {
                        frame.settings = serde_json::from_slice(&message.data).ok();
                    }
                }
                _ => {}
            }
        }
    }
}

/// The attachments, read from the start of the file up to its first message (the recorder
/// writes them before any step).
fn attachments_of(path: &Path) -> Result<BTreeMap<String, Vec<u8>>, RecordError> {
    let mcap_error = |source: mcap::McapError| RecordError::Mcap {
        path: path.display().to_string(),
        source,
    };
    let mut file = File::open(path).map_err(|source| io_error(path, source))?;
    let mut reader = LinearReader::new();
    let mut attachments = BTreeMap::new();
    while let Some(event) = reader.next_event() {
        match event.map_err(mcap_error)? {
            LinearReadEvent::ReadRequest(need) => {
                let read = file
                    .read(reader.insert(need))
                    .map_err(|source| io_error(path, source))?;
                reader.notify_read(read);
            }
            LinearReadEvent::Record { opcode, data } => match opcode {
                op::ATTACHMENT => {
                    if let Record::Attachment { header, data, .. } =
                        mcap::parse_record(opcode, data).map_err(mcap_error)?
                    {
                        attachments.insert(header.name, data.into_owned());
                    }
                }
                op::MESSAGE | op::CHUNK => break,
                _ => {}
            },
        }
    }
    Ok(attachments)
}

fn io_error(path: &Path, source: std::io::Error) -> RecordError {
    RecordError::Io {
        path: path.display().to_string(),
        source,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::{FrameFormat, Recorder};

    #[test]
    fn a_streamed_recording_gives_every_frame_with_its_settings_as_read_whole() {
        let calib = Calibration::nominal().unwrap();
        let scratch = tempfile::tempdir().unwrap();
        let dir = scratch.path();
        let path = dir.join("stream.mcap");
        let calib_dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("calib");
        let mut recorder = Recorder::create(&path, &calib, &calib_dir, FrameFormat::Raw).unwrap();
        let mut engine = crate::engine::Engine::new(
            &calib,
            crate::engine::EngineConfig::headless(&calib),
            crate::sites::simulated_engine(&calib).outside,
        );
        for _ in 0..5 {
            let output = engine.step();
            let frame = output
                .frame
                .as_ref()
                .map(|f| (f.image.as_ref(), f.timestamp_s));
            recorder.write_step(frame, &output.telemetry, 0).unwrap();
        }
        recorder.finish("stopped").unwrap();
        let whole = crate::record::Recording::read(&path).unwrap();
        let mut stream = RecordingStream::open(&path).unwrap();
        assert_eq!(stream.calibration().camera.id(), calib.camera.id());
        let mut streamed = Vec::new();
        while let Some(frame) = stream.next_frame() {
            streamed.push(frame.unwrap());
        }
        assert!(!stream.truncated());
        assert_eq!(streamed.len(), whole.frames.len());
        for (s, w) in streamed.iter().zip(&whole.frames) {
            assert_eq!((s.log_time_ns, &s.image), (w.log_time_ns, &w.image));
            assert_eq!(
                s.settings,
                whole.camera_settings.get(&w.log_time_ns).copied()
            );
            assert!(s.settings.is_some_and(|c| c.exposure_s.is_some()));
        }
    }
}
