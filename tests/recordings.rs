//! Recordings (CONTRACT "Recordings"): a simulated docking recorded and replayed gives the same
//! poses frame for frame; every channel has its JSON Schema and every message parses; the
//! calibration rides along; a recording killed mid-docking reads back to its last complete
//! step; the recorder thread writes attempts whole, keeps an idle ring under its cap and drops
//! (and counts) rather than make the engine wait.
// Test code: a broken set-up should panic with its message.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use atrs::calib::Calibration;
use atrs::engine::{DriveMode, EngineCommand, StepSink};
use atrs::record::thread::{RecorderConfig, recordings_in, spawn};
use atrs::record::{FrameFormat, Recording, outcome_of};
use atrs::study::simulate::{
    DockingConditions, DockingOutcome, SimulationKit, SiteLinks, TrialRecordings, run_docking,
};
use atrs::vision::{TrackConfig, Tracker, Vision};
use common::engine_kit::Rig;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// The kill comes once the file is this large: past the attached calibration (its drift
/// reference image is 0.4 MB) and the first, localising frames (the handoff window, at the
/// gain the exposure loop raised for 5 kLux: about 0.6 MB), about twenty frames into the
/// docking (which grows by about 0.3 MB a second).
const KILL_AFTER_BYTES: u64 = 1_500_000;

fn calib_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("calib")
}

/// Records trial 0 of a 20 kLux study into `dir`; returns the recording's path.
fn record_a_docking(dir: &Path, format: FrameFormat) -> PathBuf {
    let calib = Calibration::nominal().unwrap();
    let mut kit = SimulationKit::new(&calib);
    kit.recordings = Some(TrialRecordings {
        dir: dir.to_path_buf(),
        calib_dir: calib_dir(),
        format,
    });
    let run = run_docking(
        &kit,
        SiteLinks::Simulated,
        3,
        0,
        &DockingConditions::at(20.0),
    );
    assert_eq!(run.outcome, DockingOutcome::Docked, "{:?}", run.outcome);
    kit.recordings.unwrap().path_of(0)
}

#[test]
fn a_recorded_docking_replays_to_the_same_poses_frame_for_frame() {
    for format in [FrameFormat::Png, FrameFormat::Raw] {
        let scratch = tempfile::tempdir().unwrap();
        let dir = scratch.path();
        let recording = Recording::read(&record_a_docking(dir, format)).unwrap();
        assert!(!recording.truncated);
        assert_eq!(recording.outcome(), Some("docked"));
        assert!(
            recording.frames.len() > 30,
            "{} frames",
            recording.frames.len()
        );
        assert_eq!(recording.frames.len(), recording.poses.len());
        let calib = recording.calibration().unwrap();
        let mut tracker = Tracker::new(Vision::new(&calib), TrackConfig::default());
        for (index, (frame, recorded)) in recording.frames.iter().zip(&recording.poses).enumerate()
        {
            let replayed = tracker.step(&frame.image).unwrap();
            let pose = replayed.outcome.as_ref().ok().map(|found| found.pose);
            assert_eq!(pose, recorded.pose, "frame {index} ({format:?})");
        }
    }
}

#[test]
fn every_channel_has_a_json_schema_and_every_message_is_json_of_it() {
    let scratch = tempfile::tempdir().unwrap();
    let dir = scratch.path();
    let path = record_a_docking(dir, FrameFormat::Png);
    let bytes = std::fs::read(&path).unwrap();
    let mut topics = BTreeSet::new();
    for message in mcap::MessageStream::new(&bytes).unwrap() {
        let message = message.unwrap();
        let channel = &message.channel;
        let schema = channel.schema.as_ref().expect("a schema");
        assert_eq!(schema.encoding, "jsonschema", "{}", channel.topic);
        assert_eq!(channel.message_encoding, "json", "{}", channel.topic);
        let schema_json: serde_json::Value = serde_json::from_slice(&schema.data).unwrap();
        assert_eq!(schema_json["type"], "object", "{}", schema.name);
        assert_eq!(schema_json["title"], schema.name.as_str());
        let body: serde_json::Value = serde_json::from_slice(&message.data).unwrap();
        let properties = schema_json["properties"].as_object().unwrap();
        for key in body.as_object().unwrap().keys() {
            assert!(
                properties.contains_key(key),
                "{}: {key} not in its schema",
                schema.name
            );
        }
        for required in schema_json["required"].as_array().into_iter().flatten() {
            assert!(
                body.get(required.as_str().unwrap()).is_some(),
                "{}: {required}",
                schema.name
            );
        }
        topics.insert(channel.topic.clone());
    }
    let expected: BTreeSet<String> = [
        "/camera/image",
        "/vision/detections",
        "/vision/pose",
        "/engine/state",
        "/chair/command",
        "/links/health",
        "/camera/settings",
    ]
    .map(String::from)
    .into();
    assert_eq!(topics, expected);
    let summary = mcap::Summary::read(&bytes).unwrap().expect("a summary");
    assert_eq!(summary.channels.len(), expected.len());
}

#[test]
fn a_recording_carries_the_calibration_and_its_drift_reference() {
    let scratch = tempfile::tempdir().unwrap();
    let dir = scratch.path();
    let recording = Recording::read(&record_a_docking(dir, FrameFormat::Png)).unwrap();
    let nominal = Calibration::nominal().unwrap();
    let carried = recording.calibration().unwrap();
    assert_eq!(carried.camera.id(), nominal.camera.id());
    assert_eq!(carried.site, nominal.site);
    assert!(carried.drift_reference.is_some());
    let ids = &recording.metadata["atrs.calibration"];
    assert_eq!(
        ids["calibration_id"],
        format!("{:08x}", nominal.camera.id())
    );
}

#[test]
fn a_recording_killed_mid_docking_reads_back_to_its_last_complete_step() {
    let scratch = tempfile::tempdir().unwrap();
    let dir = scratch.path();
    // Over the serial links a docking takes its real seven seconds: killed after about one.
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_atrs"))
        .args(["simulate", "--links", "serial", "--trials", "1", "--record"])
        .arg(dir)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let file = dir.join("trial-000000.mcap");
    let deadline = Instant::now() + Duration::from_secs(60);
    while std::fs::metadata(&file).map_or(0, |m| m.len()) < KILL_AFTER_BYTES {
        assert!(Instant::now() < deadline, "nothing recorded");
        assert!(
            child.try_wait().unwrap().is_none(),
            "the docking ended before the kill"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    child.kill().unwrap(); // SIGKILL: no destructor, no summary.
    child.wait().unwrap();
    let recording = Recording::read(&file).unwrap();
    assert!(recording.truncated);
    assert_eq!(recording.outcome(), None);
    assert_eq!(outcome_of(&file).unwrap(), None, "no summary to list it by");
    assert!(
        recording.frames.len() >= 5,
        "{} frames",
        recording.frames.len()
    );
    assert_eq!(recording.frames.len(), recording.poses.len());
    for frame in &recording.frames {
        assert_eq!(frame.image.dimensions(), (1024, 768));
    }
    assert!(recording.calibration().is_ok());
    let tracked = common::cli_kit::atrs(&["track", file.to_str().unwrap()]);
    assert!(tracked.status.success(), "{tracked:?}");
    assert_eq!(
        common::cli_kit::json_lines(&tracked).len(),
        recording.frames.len()
    );
}

/// Steps `rig`'s engine `steps` times, offering each step to `sink`; returns the steps offered
/// with a frame.
fn feed(rig: &mut Rig, sink: &dyn StepSink, steps: usize) -> usize {
    (0..steps)
        .map(|_| {
            let output = rig.engine.step();
            sink.offer(&output);
            usize::from(output.frame.is_some())
        })
        .sum()
}

#[test]
fn the_recorder_writes_each_attempt_whole_and_keeps_an_idle_ring() {
    let scratch = tempfile::tempdir().unwrap();
    let dir = scratch.path();
    let config = RecorderConfig {
        idle_segment_s: 1.0,
        idle_keep_s: 2.0,
        ..RecorderConfig::new(dir.to_path_buf(), calib_dir())
    };
    let mut rig = Rig::new(|_| {});
    let recorder = spawn(config, Calibration::nominal().unwrap()).unwrap();
    feed(&mut rig, &recorder, 75); // 5 s idle: five segments
    rig.engine.handle(EngineCommand::SetMode(DriveMode::Dock));
    for _ in 0..300 {
        feed(&mut rig, &recorder, 1);
        if rig.engine.mode() == DriveMode::Stopped {
            break;
        }
    }
    feed(&mut rig, &recorder, 20);
    recorder.finish().unwrap();
    let files: Vec<PathBuf> = recordings_in(dir).into_iter().map(|(p, _)| p).collect();
    let name = |p: &PathBuf| p.file_name().unwrap().to_string_lossy().into_owned();
    let attempts: Vec<&PathBuf> = files.iter().filter(|p| name(p).contains("-dock")).collect();
    let idle = files.iter().filter(|p| name(p).contains("-idle")).count();
    assert_eq!(attempts.len(), 1, "{files:?}");
    assert!(
        idle <= 2,
        "{idle} idle segments kept of a 2 s ring: {files:?}"
    );
    let attempt = Recording::read(attempts[0]).unwrap();
    assert_eq!(attempt.outcome(), Some("docked"));
    assert_eq!(
        outcome_of(attempts[0]).unwrap().as_deref(),
        Some("docked"),
        "the list reads the outcome from the summary alone"
    );
    assert!(attempt.frames.len() > 30);
}

#[test]
fn a_full_queue_drops_and_counts_steps_instead_of_making_the_engine_wait() {
    let scratch = tempfile::tempdir().unwrap();
    let dir = scratch.path();
    let config = RecorderConfig {
        idle_segment_s: 1e6,
        ..RecorderConfig::new(dir.to_path_buf(), calib_dir())
    };
    let mut rig = Rig::new(|site| site.full_frames = true);
    let output = rig.engine.step();
    let recorder = spawn(config, Calibration::nominal().unwrap()).unwrap();
    // Offered far faster than a whole frame encodes: the queue fills and the rest are dropped.
    let offered = 500;
    for _ in 0..offered {
        recorder.offer(&output);
    }
    let dropped = recorder.dropped();
    recorder.finish().unwrap();
    let files = recordings_in(dir);
    assert_eq!(files.len(), 1);
    let written = Recording::read(&files[0].0).unwrap().frames.len() as u64;
    assert!(dropped > 0, "nothing dropped");
    assert_eq!(written + dropped, offered, "every step written or counted");
}

#[test]
fn the_size_cap_removes_the_oldest_recordings_first_and_keeps_the_newest() {
    let scratch = tempfile::tempdir().unwrap();
    let dir = scratch.path();
    let config = RecorderConfig {
        idle_segment_s: 0.5,
        idle_keep_s: 100.0,
        max_total_bytes: 1,
        ..RecorderConfig::new(dir.to_path_buf(), calib_dir())
    };
    let mut rig = Rig::new(|_| {});
    let recorder = spawn(config, Calibration::nominal().unwrap()).unwrap();
    feed(&mut rig, &recorder, 40);
    recorder.finish().unwrap();
    let files = recordings_in(dir);
    assert_eq!(files.len(), 1, "{files:?}");
    assert!(!Recording::read(&files[0].0).unwrap().frames.is_empty());
}

#[test]
fn the_foxglove_layout_reads_only_topics_and_fields_the_recordings_have() {
    let layout: serde_json::Value =
        serde_json::from_str(include_str!("../assets/foxglove/atrs_dock_layout.json")).unwrap();
    let mut schemas: Vec<(&str, &str)> = atrs::record::topics::STEP_TOPICS
        .iter()
        .map(|t| (t.topic, t.json_schema))
        .collect();
    schemas.push((
        atrs::record::topics::IMAGE,
        atrs::record::topics::RAW_IMAGE.json_schema,
    ));
    let mut paths = Vec::new();
    for panel in layout["configById"].as_object().unwrap().values() {
        for key in ["imageMode", "topicPath"] {
            match &panel[key] {
                serde_json::Value::String(path) => paths.push(path.clone()),
                serde_json::Value::Object(mode) => {
                    paths.push(mode["imageTopic"].as_str().unwrap().to_owned());
                }
                _ => {}
            }
        }
        for path in panel["paths"].as_array().into_iter().flatten() {
            paths.push(path["value"].as_str().unwrap().to_owned());
        }
    }
    assert!(paths.len() >= 10, "{paths:?}");
    for path in paths {
        let (topic, field) = path.split_once('.').unwrap_or((&path, ""));
        let (_, schema) = schemas
            .iter()
            .find(|(t, _)| *t == topic)
            .unwrap_or_else(|| panic!("{path}: no such topic"));
        let schema: serde_json::Value = serde_json::from_str(schema).unwrap();
        let first = field.split(['.', '[']).next().unwrap();
        assert!(
            first.is_empty() || schema["properties"].get(first).is_some(),
            "{path}: {first} is not a field of {topic}"
        );
    }
}

#[test]
fn an_engine_replaying_a_recording_sees_the_recorded_poses_frame_for_frame() {
    let scratch = tempfile::tempdir().unwrap();
    let dir = scratch.path();
    let recording = Recording::read(&record_a_docking(dir, FrameFormat::Png)).unwrap();
    let calib = recording.calibration().unwrap();
    // The simulated site keeps the time; its chair stays put, the pictures are the recording's.
    let mut outside = common::engine_kit::site_outside(&calib, |_| {});
    atrs::record::replay::replay_into(&mut outside, recording.frames.clone());
    let mut engine = atrs::engine::Engine::new(
        &calib,
        atrs::engine::EngineConfig::headless(&calib),
        outside,
    );
    for (index, recorded) in recording.poses.iter().enumerate() {
        let telemetry = engine.step().telemetry;
        assert_eq!(telemetry.found_pose, recorded.pose, "frame {index}");
    }
    // Its end is the camera's end: a defined stop, as a camera that fails.
    let after = engine.step().telemetry;
    assert_eq!(
        after.safe_stop.map(|why| atrs::engine::Reason::code(&why)),
        Some("camera_failed")
    );
    assert!(after.found_pose.is_none());
    assert_eq!(after.command, atrs::control::Command::STOP);
}

#[test]
fn a_file_that_is_not_a_recording_is_refused_with_its_name() {
    let scratch = tempfile::tempdir().unwrap();
    let dir = scratch.path();
    let path = dir.join("garbage.mcap");
    std::fs::write(&path, b"this is no MCAP file").unwrap();
    for command in ["track", "diagnose"] {
        let output = common::cli_kit::atrs(&[command, path.to_str().unwrap()]);
        assert!(!output.status.success(), "{command}");
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(stderr.contains("garbage.mcap"), "{command}: {stderr}");
        assert!(!stderr.contains("panicked"), "{command}: {stderr}");
    }
}
