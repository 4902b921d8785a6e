//! One recording file: [`Recorder`] writes the calibration, then one engine step at a time.

use super::topics::{self, ImageMessage, Timestamp, TopicSchema};
use super::{RecordError, nanoseconds};
use crate::calib::Calibration;
use crate::engine::Telemetry;
use base64::Engine as _;
use image::GrayImage;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// How the frames are stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum FrameFormat {
    /// `foxglove.RawImage`, mono8: exact, 0.8 MB a 1024 x 768 frame.
    Raw,
    /// `foxglove.CompressedImage`, PNG: exact too, about half the size on noisy frames.
    #[default]
    Png,
}

/// The MCAP profile field: none of ROS's; plain JSON messages.
const PROFILE: &str = "";
const JSON_SCHEMA_ENCODING: &str = "jsonschema";
const JSON_ENCODING: &str = "json";

/// A recording being written.
pub struct Recorder {
    writer: mcap::Writer<BufWriter<File>>,
    path: PathBuf,
    format: FrameFormat,
    image_channel: u16,
    step_channels: [u16; topics::STEP_TOPICS.len()],
    bytes_written: u64,
}

impl Recorder {
    /// Creates `path` and writes the calibration in use into it (the files of `calib_dir` as
    /// attachments, their ids as metadata), so that the recording alone is enough to diagnose.
    pub fn create(
        path: &Path,
        calib: &Calibration,
        calib_dir: &Path,
        format: FrameFormat,
    ) -> Result<Self, RecordError> {
        let file = File::create(path).map_err(|source| RecordError::Io {
            path: path.display().to_string(),
            source,
        })?;
        let mcap_error = |source| RecordError::Mcap {
            path: path.display().to_string(),
            source,
        };
        let options = mcap::WriteOptions::new()
            .profile(PROFILE)
            .library(concat!("atrs ", env!("CARGO_PKG_VERSION")))
            .compression(None);
        let mut writer = options.create(BufWriter::new(file)).map_err(mcap_error)?;
        let image_schema = match format {
            FrameFormat::Raw => topics::RAW_IMAGE,
            FrameFormat::Png => topics::COMPRESSED_IMAGE,
        };
        let image_channel = add_channel(&mut writer, &image_schema).map_err(mcap_error)?;
        let mut step_channels = [0; topics::STEP_TOPICS.len()];
        for (channel, schema) in step_channels.iter_mut().zip(&topics::STEP_TOPICS) {
            *channel = add_channel(&mut writer, schema).map_err(mcap_error)?;
        }
        let mut recorder = Self {
            writer,
            path: path.to_path_buf(),
            format,
            image_channel,
            step_channels,
            bytes_written: 0,
        };
        recorder.write_calibration(calib, calib_dir)?;
        Ok(recorder)
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Bytes of messages written so far (the file is a little larger).
    pub fn bytes_written(&self) -> u64 {
        self.bytes_written
    }

    /// Writes one engine step: its frame (when it read one; log time the frame's capture
    /// time) and its telemetry on every step topic, then ends the chunk so that everything up
    /// to here survives the process being killed.
    pub fn write_step(
        &mut self,
        frame: Option<(&GrayImage, f64)>,
        telemetry: &Telemetry,
        frames_dropped: u64,
    ) -> Result<(), RecordError> {
        let log_time_ns = frame.map_or(nanoseconds(telemetry.time_s), |(_, t)| nanoseconds(t));
        if let Some((image, _)) = frame {
            let data = self.image_message(image, log_time_ns)?;
            self.write(self.image_channel, log_time_ns, &data)?;
        }
        let messages = topics::step_messages(telemetry, frames_dropped).map_err(|error| {
            RecordError::Message {
                path: self.path.display().to_string(),
                topic: topics::ENGINE_STATE.to_owned(),
                detail: error.to_string(),
            }
        })?;
        for (channel, data) in self.step_channels.into_iter().zip(messages) {
            self.write(channel, log_time_ns, &data)?;
        }
        self.writer
            .flush()
            .map_err(|source| self.mcap_error(source))
    }

    /// Writes how the recording ended (`outcome`: `docked`, a reason code, `idle`...) and the
    /// summary section, and closes the file.
    pub fn finish(mut self, outcome: &str) -> Result<PathBuf, RecordError> {
        let metadata = mcap::records::Metadata {
            name: topics::OUTCOME_METADATA.to_owned(),
            metadata: BTreeMap::from([("outcome".to_owned(), outcome.to_owned())]),
        };
        self.writer
            .write_metadata(&metadata)
            .map_err(|source| self.mcap_error(source))?;
        self.writer
            .finish()
            .map_err(|source| self.mcap_error(source))?;
        Ok(self.path)
    }

    fn write(&mut self, channel: u16, log_time_ns: u64, data: &[u8]) -> Result<(), RecordError> {
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: 0,
            log_time: log_time_ns,
            publish_time: log_time_ns,
        };
        self.writer
            .write_to_known_channel(&header, data)
            .map_err(|source| self.mcap_error(source))?;
        self.bytes_written += data.len() as u64;
        Ok(())
    }

    fn image_message(&self, image: &GrayImage, log_time_ns: u64) -> Result<Vec<u8>, RecordError> {
        let base64 = base64::engine::general_purpose::STANDARD;
        let timestamp = Timestamp::of_nanoseconds(log_time_ns);
        let message = match self.format {
            FrameFormat::Raw => ImageMessage {
                timestamp,
                frame_id: topics::CAMERA_FRAME_ID.to_owned(),
                width: Some(image.width()),
                height: Some(image.height()),
                encoding: Some("mono8".to_owned()),
                step: Some(image.width()),
                data: base64.encode(image.as_raw()),
                format: None,
            },
            FrameFormat::Png => {
                let mut png = Vec::new();
                image
                    .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
                    .map_err(|error| RecordError::Frame {
                        path: self.path.display().to_string(),
                        log_time_ns,
                        detail: error.to_string(),
                    })?;
                ImageMessage {
                    timestamp,
                    frame_id: topics::CAMERA_FRAME_ID.to_owned(),
                    width: None,
                    height: None,
                    encoding: None,
                    step: None,
                    data: base64.encode(&png),
                    format: Some("png".to_owned()),
                }
            }
        };
        serde_json::to_vec(&message).map_err(|error| RecordError::Message {
            path: self.path.display().to_string(),
            topic: topics::IMAGE.to_owned(),
            detail: error.to_string(),
        })
    }

    /// Attaches the calibration files: `camera.json` as the camera in use (the technician may
    /// have recalibrated since it was loaded), the others as `calib_dir` has them.
    fn write_calibration(
        &mut self,
        calib: &Calibration,
        calib_dir: &Path,
    ) -> Result<(), RecordError> {
        let mut files = vec![(
            topics::CAMERA_ATTACHMENT.to_owned(),
            crate::calib::camera_json(&calib.camera).into_bytes(),
        )];
        for name in topics::CALIBRATION_FILES {
            let path = calib_dir.join(name);
            match std::fs::read(&path) {
                Ok(data) => files.push((name.to_owned(), data)),
                Err(error) if error.kind() == std::io::ErrorKind::NotFound => {}
                Err(source) => {
                    return Err(RecordError::Io {
                        path: path.display().to_string(),
                        source,
                    });
                }
            }
        }
        for (name, data) in files {
            let media_type = match name.ends_with(".png") {
                true => "image/png",
                false => "application/json",
            };
            let attachment = mcap::Attachment {
                log_time: 0,
                create_time: 0,
                name,
                media_type: media_type.to_owned(),
                data: std::borrow::Cow::Owned(data),
            };
            self.writer
                .attach(&attachment)
                .map_err(|source| self.mcap_error(source))?;
        }
        let mut ids = BTreeMap::from([(
            "calibration_id".to_owned(),
            format!("{:08x}", calib.camera.id()),
        )]);
        if let Some(template) = &calib.template {
            ids.insert("template_id".to_owned(), format!("{:08x}", template.id()));
        }
        let metadata = mcap::records::Metadata {
            name: topics::CALIBRATION_METADATA.to_owned(),
            metadata: ids,
        };
        self.writer
            .write_metadata(&metadata)
            .map_err(|source| self.mcap_error(source))?;
        self.writer
            .flush()
            .map_err(|source| self.mcap_error(source))
    }

    fn mcap_error(&self, source: mcap::McapError) -> RecordError {
        RecordError::Mcap {
            path: self.path.display().to_string(),
            source,
        }
    }
}

fn add_channel(
    writer: &mut mcap::Writer<BufWriter<File>>,
    schema: &TopicSchema,
) -> mcap::McapResult<u16> {
    let schema_id = writer.add_schema(
        schema.name,
        JSON_SCHEMA_ENCODING,
        schema.json_schema.as_bytes(),
    )?;
    writer.add_channel(schema_id, schema.topic, JSON_ENCODING, &BTreeMap::new())
}
