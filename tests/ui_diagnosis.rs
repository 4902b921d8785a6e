//! The field engineer's diagnosis screen as they use it (egui_kittest, widgets found by their
//! labels): a recording of the folder opened from the list, scrubbed to its first failed frame,
//! whose cause and hint show in words; the report exported holds the lines `atrs diagnose`
//! gives on the same recording.
// Test code: a broken set-up should panic with its message.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;
mod ui_kit;

use atrs::calib::Calibration;
use atrs::engine::{EngineCommand, SimCommand};
use atrs::record::{FrameFormat, Recorder};
use common::engine_kit::Rig;
use egui_kittest::kittest::Queryable;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Steps recorded in daylight, then as many at dusk.
const STEPS_EACH: usize = 8;
const DUSK_KLUX: f64 = 0.1;
const RECORDING_STEM: &str = "2026-12-15-120000-dock";

/// Records the engine on the simulated site: daylight steps, then dusk ones.
fn record_daylight_then_dusk(dir: &Path) -> PathBuf {
    let calib = Calibration::nominal().unwrap();
    let calib_dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("calib");
    let path = dir.join(format!("{RECORDING_STEM}.mcap"));
    let mut recorder = Recorder::create(&path, &calib, &calib_dir, FrameFormat::Png).unwrap();
    let mut rig = Rig::new(|_| {});
    for step in 0..2 * STEPS_EACH {
        if step == STEPS_EACH {
            rig.engine.handle(EngineCommand::Sim(SimCommand::SetLight {
                lux_klux: DUSK_KLUX,
            }));
        }
        let output = rig.engine.step();
        let frame = output
            .frame
            .as_ref()
            .map(|f| (f.image.as_ref(), f.timestamp_s));
        recorder.write_step(frame, &output.telemetry, 0).unwrap();
    }
    recorder.finish("chair_not_found").unwrap();
    path
}

/// Steps the UI until `label` shows (the diagnosis runs on its own thread).
fn wait_for_label(harness: &mut egui_kittest::Harness<'static, atrs::ui::DockApp>, label: &str) {
    let deadline = Instant::now() + Duration::from_secs(120);
    while Instant::now() < deadline {
        harness.step();
        if harness.query_by_label_contains(label).is_some() {
            return;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    panic!("timed out waiting for {label:?}");
}

#[test]
fn the_engineer_opens_a_recording_scrubs_to_its_first_failure_and_reads_the_cause() {
    let scratch = tempfile::tempdir().unwrap();
    let dir = scratch.path();
    let recording = record_daylight_then_dusk(dir);
    let mut harness = ui_kit::harness_with_app(|app| app.with_recordings_dir(dir.to_path_buf()));
    harness.get_by_label("Diagnosis").click();
    harness.run_steps(2);
    // The list names each recording with how its attempt ended.
    let listed = format!("{RECORDING_STEM}\nchair not found");
    harness.get_by_label_contains(&listed).click();
    let frames = 2 * STEPS_EACH;
    wait_for_label(
        &mut harness,
        &format!("Diagnosed {frames} of {frames} frames"),
    );
    assert!(
        harness.query_by_label_contains("Found (ok)").is_some(),
        "the first, daylight frame is found"
    );
    harness.get_by_label("Next failed frame").click();
    harness.run_steps(2);
    assert!(harness.query_by_label("Not found (too dark)").is_some());
    assert!(
        harness
            .query_by_label_contains("switch on the liftgate light")
            .is_some(),
        "the hint says what to do"
    );
    assert!(harness.query_by_label_contains("Vision: ").is_some());
    assert!(
        harness
            .query_by_label_contains("Camera: exposure")
            .is_some(),
        "the frame's recorded exposure and gain"
    );
    let failed_at = (1..=frames)
        .find(|n| {
            harness
                .query_by_label_contains(&format!("Frame {n} of {frames},"))
                .is_some()
        })
        .unwrap();
    assert!(
        failed_at > STEPS_EACH,
        "no daylight frame is a failure: {failed_at}"
    );
    harness.get_by_label("Previous frame").click();
    harness.run_steps(2);
    assert!(
        harness
            .query_by_label_contains(&format!("Frame {} of {frames},", failed_at - 1))
            .is_some()
    );
    assert!(harness.query_by_label_contains("Found (ok)").is_some());
    export_and_compare_with_the_cli(&mut harness, &recording, frames);
}

/// Exports the report and checks it against `atrs diagnose` on the same recording (all but
/// the host's timing).
fn export_and_compare_with_the_cli(
    harness: &mut egui_kittest::Harness<'static, atrs::ui::DockApp>,
    recording: &Path,
    frames: usize,
) {
    harness.get_by_label("Export report").click();
    harness.run_steps(2);
    assert!(
        harness
            .query_by_label_contains("Report written to")
            .is_some()
    );
    let report = recording
        .parent()
        .unwrap()
        .join("reports")
        .join(RECORDING_STEM);
    for file in ["timeline.png", "causes.md"] {
        assert!(
            report.join(file).is_file(),
            "{file} in {}",
            report.display()
        );
    }
    let exported = std::fs::read_to_string(report.join("diagnosis.jsonl")).unwrap();
    let cli = std::process::Command::new(env!("CARGO_BIN_EXE_atrs"))
        .arg("diagnose")
        .arg(recording)
        .output()
        .unwrap();
    assert!(
        cli.status.success(),
        "{}",
        String::from_utf8_lossy(&cli.stderr)
    );
    let without_timing = |text: &str| -> Vec<serde_json::Value> {
        text.lines()
            .map(|line| {
                let mut value: serde_json::Value = serde_json::from_str(line).unwrap();
                value.as_object_mut().unwrap().remove("ms");
                value
            })
            .collect()
    };
    let exported = without_timing(&exported);
    assert_eq!(exported.len(), frames);
    assert_eq!(
        exported,
        without_timing(&String::from_utf8(cli.stdout).unwrap())
    );
}

#[test]
fn an_empty_recordings_folder_says_so() {
    let scratch = tempfile::tempdir().unwrap();
    let dir = scratch.path();
    let mut harness = ui_kit::harness_with_app(|app| app.with_recordings_dir(dir.to_path_buf()));
    harness.get_by_label("Diagnosis").click();
    harness.run_steps(2);
    assert!(
        harness
            .query_by_label("No recordings in this folder yet.")
            .is_some()
    );
    harness.get_by_label("Watch live").click();
    harness.run_steps(3);
    assert!(harness.query_by_label("Live camera").is_some());
}
