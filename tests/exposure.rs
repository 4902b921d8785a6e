//! The exposure loop aimed at the fiducials, on the simulated site: at dusk it docks where the
//! camera's fixed exposure finds no chair; in glare it shortens the exposure and clips less of
//! the fiducials' surroundings; every step says what its frame was taken with, and a recording
//! keeps it.
// Test code: a broken set-up should panic with its message.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use atrs::calib::Calibration;
use atrs::camera::exposure::{ExposureConfig, NOMINAL_EXPOSURE_S};
use atrs::engine::{Engine, EngineConfig};
use atrs::record::{FrameFormat, Recording};
use atrs::study::simulate::{
    DockingConditions, DockingOutcome, SimulationKit, SiteLinks, TrialRecordings, run_docking,
};
use common::engine_kit::site_outside;

/// Light at which the fixed exposure finds nothing (README table: found on 0 % of frames).
const DUSK_KLUX: f64 = 0.3;
const GLARE_KLUX: f64 = 150.0;

fn docking_at_dusk(exposure: Option<ExposureConfig>) -> DockingOutcome {
    let calib = Calibration::nominal().unwrap();
    let mut kit = SimulationKit::new(&calib);
    kit.engine.exposure = exposure;
    run_docking(
        &kit,
        SiteLinks::Simulated,
        1,
        0,
        &DockingConditions::at(DUSK_KLUX),
    )
    .outcome
}

#[test]
fn at_dusk_the_loop_docks_where_the_fixed_exposure_finds_no_chair() {
    assert_eq!(
        docking_at_dusk(Some(ExposureConfig::default())),
        DockingOutcome::Docked
    );
    assert!(
        matches!(docking_at_dusk(None), DockingOutcome::Failed(_)),
        "the fixed exposure's docking must fail at {DUSK_KLUX} kLux, or this test shows nothing"
    );
}

/// Steps an engine at `lux_klux` (the chair at the handoff, stopped) `steps` times; returns
/// the engine.
fn engine_in_light(lux_klux: f64, exposure: Option<ExposureConfig>, steps: usize) -> Engine {
    let calib = Calibration::nominal().unwrap();
    let outside = site_outside(&calib, |site| site.lux_klux = lux_klux);
    let config = EngineConfig {
        exposure,
        ..EngineConfig::headless(&calib)
    };
    let mut engine = Engine::new(&calib, config, outside);
    for _ in 0..steps {
        engine.step();
    }
    engine
}

#[test]
fn in_glare_the_loop_shortens_the_exposure_and_keeps_gain_at_one() {
    let mut engine = engine_in_light(GLARE_KLUX, Some(ExposureConfig::default()), 30);
    let telemetry = engine.step().telemetry;
    let settings = telemetry
        .camera_settings
        .expect("the loop reports its settings");
    assert!(
        // The ring at 200 of 255 under 150 kLux measured 2.2 ms.
        settings.exposure_s < 0.75 * NOMINAL_EXPOSURE_S,
        "{settings:?}"
    );
    assert_eq!(settings.gain, 1.0);
    assert!(telemetry.found_pose.is_some(), "the chair is still found");
    let mut fixed = engine_in_light(GLARE_KLUX, None, 30);
    assert_eq!(fixed.step().telemetry.camera_settings, None);
}

#[test]
fn a_recording_keeps_the_exposure_each_frame_was_taken_with() {
    let scratch = tempfile::tempdir().unwrap();
    let dir = scratch.path();
    let calib = Calibration::nominal().unwrap();
    let mut kit = SimulationKit::new(&calib);
    kit.recordings = Some(TrialRecordings {
        dir: dir.to_path_buf(),
        calib_dir: std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("calib"),
        format: FrameFormat::Png,
    });
    let run = run_docking(
        &kit,
        SiteLinks::Simulated,
        2,
        0,
        &DockingConditions::at(5.0),
    );
    assert_eq!(run.outcome, DockingOutcome::Docked);
    let recording = Recording::read(&kit.recordings.unwrap().path_of(0)).unwrap();
    let config = ExposureConfig::default();
    for frame in &recording.frames {
        let settings = recording.camera_settings[&frame.log_time_ns];
        let exposure_s = settings.exposure_s.expect("each frame's exposure");
        assert!((config.min_exposure_s..=config.max_exposure_s).contains(&exposure_s));
        assert!((1.0..=config.max_gain).contains(&settings.gain.unwrap()));
    }
    let first = recording.camera_settings.values().next().unwrap();
    assert_eq!(
        first.exposure_s,
        Some(NOMINAL_EXPOSURE_S),
        "the first frame at the loop's start"
    );
    let last = recording.camera_settings.values().last().unwrap();
    assert!(
        last.exposure_s.unwrap() > NOMINAL_EXPOSURE_S,
        "5 kLux asks for more light than the nominal exposure gives: {last:?}"
    );
}

#[test]
fn an_engine_on_its_own_threads_sets_the_camera_through_the_capture_thread() {
    use atrs::engine::{EngineCommand, Pacing, SimCommand};
    let calib = Calibration::nominal().unwrap();
    let setup = atrs::engine::EngineSetup {
        pacing: Pacing::AsFastAsPossible,
        ..atrs::sites::simulated_engine(&calib)
    };
    let engine = setup.start(&calib, std::sync::Arc::new(|| {})).unwrap();
    // At dusk the loop lengthens the exposure to its limit and raises the gain.
    assert!(engine.send(EngineCommand::Sim(SimCommand::SetLight {
        lux_klux: DUSK_KLUX
    })));
    let config = ExposureConfig::default();
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(60);
    loop {
        let settings = engine.latest_telemetry().and_then(|t| t.camera_settings);
        if settings.is_some_and(|s| s.exposure_s == config.max_exposure_s && s.gain > 1.0) {
            break;
        }
        assert!(
            std::time::Instant::now() < deadline,
            "the camera was never set for dusk: {settings:?}"
        );
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
}
