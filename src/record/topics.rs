//! The recordings' topics, their schemas and the JSON of their messages (CONTRACT
//! "Recordings"). The schemas live in `assets/schemas/`, one JSON Schema a topic.

use crate::engine::Telemetry;
use crate::engine::reasons::serialize_reason;
use crate::geometry::Pose;
use crate::vision::{FiducialObservation, Mode, NotFound};
use serde::{Deserialize, Serialize};

pub const IMAGE: &str = "/camera/image";
pub const DETECTIONS: &str = "/vision/detections";
pub const POSE: &str = "/vision/pose";
pub const ENGINE_STATE: &str = "/engine/state";
pub const CHAIR_COMMAND: &str = "/chair/command";
pub const LINKS_HEALTH: &str = "/links/health";
pub const CAMERA_SETTINGS: &str = "/camera/settings";

/// Attachment names of the calibration files, and the metadata record of their ids.
pub const CAMERA_ATTACHMENT: &str = "camera.json";
/// The calibration directory's other files, attached as they are when present.
pub const CALIBRATION_FILES: [&str; 4] = [
    "site.json",
    crate::calib::TEMPLATE_JSON,
    crate::calib::REFERENCE_JSON,
    crate::calib::REFERENCE_PNG,
];
pub const CALIBRATION_METADATA: &str = "atrs.calibration";
/// The metadata record written when a recording is finished: how it ended.
pub const OUTCOME_METADATA: &str = "atrs.outcome";

/// A topic's schema: its name and its JSON Schema.
#[derive(Debug, Clone, Copy)]
pub struct TopicSchema {
    pub topic: &'static str,
    pub name: &'static str,
    pub json_schema: &'static str,
}

/// A topic's schema from `assets/schemas/NAME.json`.
macro_rules! topic_schema {
    ($topic:expr, $name:literal) => {
        TopicSchema {
            topic: $topic,
            name: $name,
            json_schema: include_str!(concat!("../../assets/schemas/", $name, ".json")),
        }
    };
}

/// The non-image topics, in the order they are written each step.
pub const STEP_TOPICS: [TopicSchema; 6] = [
    topic_schema!(DETECTIONS, "atrs.Detections"),
    topic_schema!(POSE, "atrs.Pose"),
    topic_schema!(ENGINE_STATE, "atrs.EngineState"),
    topic_schema!(CHAIR_COMMAND, "atrs.ChairCommand"),
    topic_schema!(LINKS_HEALTH, "atrs.LinkHealth"),
    topic_schema!(CAMERA_SETTINGS, "atrs.CameraSettings"),
];

pub const RAW_IMAGE: TopicSchema = topic_schema!(IMAGE, "foxglove.RawImage");
pub const COMPRESSED_IMAGE: TopicSchema = topic_schema!(IMAGE, "foxglove.CompressedImage");

/// Foxglove's time: whole seconds and nanoseconds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Timestamp {
    pub sec: u64,
    pub nsec: u32,
}

impl Timestamp {
    pub fn of_nanoseconds(time_ns: u64) -> Self {
        Self {
            sec: time_ns / 1_000_000_000,
            nsec: (time_ns % 1_000_000_000) as u32,
        }
    }
}

/// `foxglove.RawImage` and `foxglove.CompressedImage` in one (the fields of the other absent).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ImageMessage {
    pub timestamp: Timestamp,
    pub frame_id: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub width: Option<u32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub height: Option<u32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub encoding: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub step: Option<u32>,
    /// The pixels (raw) or the file bytes (compressed), base64.
    pub data: String,
    /// `png` or `jpeg` for a compressed image.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub format: Option<String>,
}

/// The frame id of the camera's images.
pub const CAMERA_FRAME_ID: &str = "liftgate_camera";

fn serialize_optional_reason<S: serde::Serializer>(
    reason: &Option<NotFound>,
    serializer: S,
) -> Result<S::Ok, S::Error> {
    match reason {
        Some(reason) => serialize_reason(reason, serializer),
        None => serializer.serialize_none(),
    }
}

#[derive(Debug, Serialize)]
pub struct DetectionsMessage<'a> {
    pub time_s: f64,
    pub mode: Option<Mode>,
    pub fiducials: &'a [FiducialObservation],
    #[serde(serialize_with = "serialize_optional_reason")]
    pub not_found: Option<NotFound>,
}

/// The pose the vision found this frame (`pose`, what replay must reproduce) and whether the
/// engine acted on it (`confirmed`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PoseMessage {
    pub time_s: f64,
    pub found: bool,
    pub confirmed: bool,
    pub pose: Option<Pose>,
    pub true_pose: Option<Pose>,
}

#[derive(Debug, Serialize)]
pub struct EngineStateMessage<'a> {
    pub time_s: f64,
    pub mode: crate::engine::DriveMode,
    pub docking: crate::control::DockingState,
    pub status: &'a str,
    pub safe_stop: Option<&'a crate::engine::StopReason>,
    pub refusal: Option<&'a crate::engine::Refusal>,
    pub step_ms: f64,
    pub overruns: u64,
    pub calibration_id: u32,
    /// Frames the recorder dropped so far rather than make the engine wait.
    pub frames_dropped: u64,
}

#[derive(Debug, Serialize)]
pub struct ChairCommandMessage {
    pub time_s: f64,
    pub speed_mps: f64,
    pub turn_rate_radps: f64,
}

#[derive(Debug, Serialize)]
pub struct LinksHealthMessage<'a> {
    pub time_s: f64,
    pub chair: &'a crate::engine::links::LinkHealth,
    pub lift: &'a crate::engine::links::LiftStatus,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CameraSettingsMessage {
    pub time_s: f64,
    pub exposure_s: Option<f64>,
    pub gain: Option<f64>,
    pub lux_klux: Option<f64>,
}

/// The JSON of each of [`STEP_TOPICS`] for one step's telemetry, in that order.
pub fn step_messages(
    telemetry: &Telemetry,
    frames_dropped: u64,
) -> serde_json::Result<[Vec<u8>; 6]> {
    let time_s = telemetry.time_s;
    let found = telemetry.found_pose.is_some();
    Ok([
        serde_json::to_vec(&DetectionsMessage {
            time_s,
            mode: telemetry.vision_mode,
            fiducials: &telemetry.detections,
            not_found: telemetry.not_found.clone(),
        })?,
        serde_json::to_vec(&PoseMessage {
            time_s,
            found,
            confirmed: telemetry.estimate.is_some(),
            pose: telemetry.found_pose,
            true_pose: telemetry.true_pose,
        })?,
        serde_json::to_vec(&EngineStateMessage {
            time_s,
            mode: telemetry.mode,
            docking: telemetry.docking,
            status: &telemetry.status,
            safe_stop: telemetry.safe_stop.as_ref(),
            refusal: telemetry.refusal.as_ref(),
            step_ms: telemetry.timings.step_ms,
            overruns: telemetry.overruns.count,
            calibration_id: telemetry.calibration_id,
            frames_dropped,
        })?,
        serde_json::to_vec(&ChairCommandMessage {
            time_s,
            speed_mps: telemetry.command.speed_mps,
            turn_rate_radps: telemetry.command.turn_rate_radps,
        })?,
        serde_json::to_vec(&LinksHealthMessage {
            time_s,
            chair: &telemetry.link,
            lift: &telemetry.lift,
        })?,
        serde_json::to_vec(&CameraSettingsMessage {
            time_s,
            exposure_s: telemetry.camera_settings.map(|c| c.exposure_s),
            gain: telemetry.camera_settings.map(|c| c.gain),
            lux_klux: telemetry.lux_klux,
        })?,
    ])
}
