//! Reading a recording back: its frames, poses and calibration, up to its last complete chunk
//! when it was cut short.

use super::RecordError;
use super::topics::{self, CameraSettingsMessage, ImageMessage, PoseMessage};
use crate::calib::Calibration;
use base64::Engine as _;
use image::GrayImage;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// One recorded camera frame.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordedFrame {
    /// Capture time, nanoseconds (the message's log time).
    pub log_time_ns: u64,
    pub image: GrayImage,
}

/// A recording read into memory.
#[derive(Debug, Clone, Default)]
pub struct Recording {
    pub path: PathBuf,
    pub frames: Vec<RecordedFrame>,
    /// The vision's pose per step, as the engine found it.
    pub poses: Vec<PoseMessage>,
    /// The camera's exposure and gain per step, by log time (a frame's capture time), null
    /// where the camera kept its own.
    pub camera_settings: BTreeMap<u64, CameraSettingsMessage>,
    /// Every message's topic, schema name and schema encoding, by channel (for checks).
    pub channels: BTreeMap<u16, ChannelInfo>,
    /// Messages per topic.
    pub message_counts: BTreeMap<String, usize>,
    /// The attached files, by name.
    pub attachments: BTreeMap<String, Vec<u8>>,
    /// The metadata records, by name.
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// The file ended before its summary (cut short): read up to the damage.
    pub truncated: bool,
}

/// A channel's topic and schema.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelInfo {
    pub topic: String,
    pub schema_name: Option<String>,
    pub schema_encoding: Option<String>,
    pub schema_data: Vec<u8>,
    pub message_encoding: String,
}

impl Recording {
    /// Reads `path`: every message up to the first damaged record, the attachments and the
    /// metadata.
    pub fn read(path: &Path) -> Result<Self, RecordError> {
        let bytes = std::fs::read(path).map_err(|source| RecordError::Io {
            path: path.display().to_string(),
            source,
        })?;
        let mut recording = Self {
            path: path.to_path_buf(),
            ..Self::default()
        };
        recording.read_records(&bytes)?;
        recording.read_messages(&bytes)?;
        Ok(recording)
    }

    /// How the recording ended (`docked`, a reason code...), when it was finished.
    pub fn outcome(&self) -> Option<&str> {
        self.metadata
            .get(topics::OUTCOME_METADATA)
            .and_then(|m| m.get("outcome"))
            .map(String::as_str)
    }

    /// The calibration the recording was made with, rebuilt from its attachments (and checked
    /// as `Calibration::load` checks a folder's).
    pub fn calibration(&self) -> Result<Calibration, RecordError> {
        calibration_from(&self.path, &self.attachments)
    }

    /// Schemas, channels, attachments and metadata (outside chunks), up to the damage.
    fn read_records(&mut self, bytes: &[u8]) -> Result<(), RecordError> {
        let reader = mcap::read::LinearReader::new_with_options(
            bytes,
            mcap::read::Options::IgnoreEndMagic.into(),
        )
        .map_err(|source| self.mcap_error(source))?;
        for record in reader {
            let Ok(record) = record else {
                self.truncated = true;
                break;
            };
            match record {
                mcap::records::Record::Attachment { header, data, .. } => {
                    self.attachments.insert(header.name, data.into_owned());
                }
                mcap::records::Record::Metadata(metadata) => {
                    self.metadata.insert(metadata.name, metadata.metadata);
                }
                mcap::records::Record::Footer(_) => return Ok(()),
                _ => {}
            }
        }
        self.truncated = true;
        Ok(())
    }

    /// Every message in order, decoding the frames and poses, up to the damage.
    fn read_messages(&mut self, bytes: &[u8]) -> Result<(), RecordError> {
        let stream = mcap::MessageStream::new_with_options(
            bytes,
            mcap::read::Options::IgnoreEndMagic.into(),
        )
        .map_err(|source| self.mcap_error(source))?;
        for message in stream {
            let Ok(message) = message else {
                self.truncated = true;
                break;
            };
            let channel = &message.channel;
            self.channels
                .entry(channel.id)
                .or_insert_with(|| ChannelInfo {
                    topic: channel.topic.clone(),
                    schema_name: channel.schema.as_ref().map(|s| s.name.clone()),
                    schema_encoding: channel.schema.as_ref().map(|s| s.encoding.clone()),
                    schema_data: channel
                        .schema
                        .as_ref()
                        .map(|s| s.data.to_vec())
                        .unwrap_or_default(),
                    message_encoding: channel.message_encoding.clone(),
                });
            *self
                .message_counts
                .entry(channel.topic.clone())
                .or_default() += 1;
            match channel.topic.as_str() {
                topics::IMAGE => {
                    let image = decode_image(&self.path, &message.data, message.log_time)?;
                    self.frames.push(RecordedFrame {
                        log_time_ns: message.log_time,
                        image,
                    });
                }
                topics::POSE => {
                    let pose = serde_json::from_slice(&message.data)
                        .map_err(|e| self.message_error(topics::POSE, e.to_string()))?;
                    self.poses.push(pose);
                }
                topics::CAMERA_SETTINGS => {
                    let settings = serde_json::from_slice(&message.data)
                        .map_err(|e| self.message_error(topics::CAMERA_SETTINGS, e.to_string()))?;
                    self.camera_settings.insert(message.log_time, settings);
                }
                _ => {}
            }
        }
        Ok(())
    }

    fn mcap_error(&self, source: mcap::McapError) -> RecordError {
        RecordError::Mcap {
            path: self.path.display().to_string(),
            source,
        }
    }

    fn message_error(&self, topic: &str, detail: String) -> RecordError {
        RecordError::Message {
            path: self.path.display().to_string(),
            topic: topic.to_owned(),
            detail,
        }
    }
}

/// The calibration in a recording's attachments, checked as `Calibration::load` checks a
/// folder's.
pub(super) fn calibration_from(
    path: &Path,
    attachments: &BTreeMap<String, Vec<u8>>,
) -> Result<Calibration, RecordError> {
    let no_calibration = |detail: String| RecordError::NoCalibration {
        path: path.display().to_string(),
        detail,
    };
    for needed in [topics::CAMERA_ATTACHMENT, "site.json"] {
        if !attachments.contains_key(needed) {
            return Err(no_calibration(format!("{needed} missing")));
        }
    }
    // The folder is only a way into the loader's checks; it is removed when dropped.
    let dir = tempfile::Builder::new()
        .prefix("atrs-recording-calib-")
        .tempdir()
        .map_err(|e| no_calibration(e.to_string()))?;
    attachments
        .iter()
        .try_for_each(|(name, data)| std::fs::write(dir.path().join(file_name_only(name)), data))
        .map_err(|e| no_calibration(e.to_string()))?;
    Calibration::load(dir.path()).map_err(|e| no_calibration(e.to_string()))
}

/// A `/camera/image` message's frame: PNG (or JPEG), or raw mono8.
pub(super) fn decode_image(
    path: &Path,
    data: &[u8],
    log_time_ns: u64,
) -> Result<GrayImage, RecordError> {
    let frame_error = |detail: String| RecordError::Frame {
        path: path.display().to_string(),
        log_time_ns,
        detail,
    };
    let message: ImageMessage =
        serde_json::from_slice(data).map_err(|e| frame_error(e.to_string()))?;
    let bytes = base64::engine::general_purpose::STANDARD
        .decode(&message.data)
        .map_err(|e| frame_error(e.to_string()))?;
    match (message.format.as_deref(), message.encoding.as_deref()) {
        (Some(_), _) => image::load_from_memory(&bytes)
            .map(|image| image.to_luma8())
            .map_err(|e| frame_error(e.to_string())),
        (None, Some("mono8")) => {
            let (width, height) = (message.width.unwrap_or(0), message.height.unwrap_or(0));
            GrayImage::from_raw(width, height, bytes)
                .ok_or_else(|| frame_error(format!("{width}x{height} mono8 does not fit its data")))
        }
        (None, encoding) => Err(frame_error(format!("unsupported encoding {encoding:?}"))),
    }
}

/// How a finished recording ended (`docked`, a reason code...), read from its summary and its
/// outcome record only, not its frames: cheap enough for a list of the recordings folder.
/// `None`: cut short (no summary) or finished without an outcome.
pub fn outcome_of(path: &Path) -> Result<Option<String>, RecordError> {
    Ok(finished_summary(path)?.and_then(|finished| finished.outcome))
}

/// What a finished recording's summary tells without reading its frames.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Finished {
    /// How it ended (`docked`, a reason code...).
    pub outcome: Option<String>,
    /// Frames on `/camera/image`.
    pub frames: usize,
}

/// The summary of a finished recording (`None`: cut short, or still being written: no closing
/// magic, so no summary).
pub fn finished_summary(path: &Path) -> Result<Option<Finished>, RecordError> {
    use mcap::sans_io::summary_reader::{SummaryReadEvent, SummaryReader};
    use std::io::{Read, Seek, SeekFrom};
    let io_error = |source: std::io::Error| RecordError::Io {
        path: path.display().to_string(),
        source,
    };
    let mcap_error = |source: mcap::McapError| RecordError::Mcap {
        path: path.display().to_string(),
        source,
    };
    let mut file = std::fs::File::open(path).map_err(io_error)?;
    let mut end_magic = [0_u8; 8];
    let ends_whole = file.seek(SeekFrom::End(-(end_magic.len() as i64))).is_ok()
        && file.read_exact(&mut end_magic).is_ok()
        && end_magic[..] == *mcap::MAGIC;
    if !ends_whole {
        return Ok(None);
    }
    let mut reader = SummaryReader::new();
    while let Some(event) = reader.next_event() {
        match event.map_err(mcap_error)? {
            SummaryReadEvent::ReadRequest(need) => {
                let read = file.read(reader.insert(need)).map_err(io_error)?;
                reader.notify_read(read);
            }
            SummaryReadEvent::SeekRequest(to) => {
                reader.notify_seeked(file.seek(to).map_err(io_error)?);
            }
        }
    }
    let Some(summary) = reader.finish() else {
        return Ok(None);
    };
    let frames = summary.stats.as_ref().map_or(0, |stats| {
        summary
            .channels
            .values()
            .filter(|channel| channel.topic == topics::IMAGE)
            .filter_map(|channel| stats.channel_message_counts.get(&channel.id))
            .sum::<u64>() as usize
    });
    let outcome = match summary
        .metadata_indexes
        .iter()
        .find(|index| index.name == topics::OUTCOME_METADATA)
    {
        Some(index) => read_outcome(&mut file, index, path)?,
        None => None,
    };
    Ok(Some(Finished { outcome, frames }))
}

/// The outcome in the metadata record `index` points at.
fn read_outcome(
    file: &mut std::fs::File,
    index: &mcap::records::MetadataIndex,
    path: &Path,
) -> Result<Option<String>, RecordError> {
    use std::io::{Read, Seek, SeekFrom};
    // The index's length covers the record's opcode and length prefix (9 bytes).
    let mut record = vec![0_u8; usize::try_from(index.length).unwrap_or(0)];
    file.seek(SeekFrom::Start(index.offset))
        .and_then(|_| file.read_exact(&mut record))
        .map_err(|source| RecordError::Io {
            path: path.display().to_string(),
            source,
        })?;
    let (opcode, body) = match record.split_first() {
        Some((opcode, rest)) if rest.len() >= 8 => (*opcode, &rest[8..]),
        _ => return Ok(None),
    };
    Ok(
        match mcap::parse_record(opcode, body).map_err(|source| RecordError::Mcap {
            path: path.display().to_string(),
            source,
        })? {
            mcap::records::Record::Metadata(metadata) => metadata.metadata.get("outcome").cloned(),
            _ => None,
        },
    )
}

/// An attachment's name as a plain file name (a recording from elsewhere must not write
/// outside the folder).
fn file_name_only(name: &str) -> String {
    Path::new(name).file_name().map_or_else(
        || "unnamed".to_owned(),
        |n| n.to_string_lossy().into_owned(),
    )
}
