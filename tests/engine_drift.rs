//! The drift check in the engine, on the simulated site: a bumped camera refuses Dock with
//! `calibration_drift` while Manual still drives, and after recalibrating (new extrinsics and a
//! new reference view) the chair docks again; a camera in place docks after its check.
// Test code: a broken set-up should panic with its message.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use atrs::calib::Calibration;
use atrs::control::{Command, DockingState};
use atrs::drift::{DriftVerdict, take_reference};
use atrs::engine::reasons::Action;
use atrs::engine::{
    DriftState, DriveMode, Engine, EngineCommand, Reason, RefusalReason, SimCommand, Telemetry,
};
use atrs::sim::bump::CameraBump;
use atrs::sim::render::{Renderer, Scene};
use common::engine_kit::Rig;
use std::sync::Arc;
use std::time::SystemTime;

/// A knock that moves the lift platform about 5 px in the image.
fn knock() -> CameraBump {
    CameraBump::degrees(1.0, 0.5)
}

fn bumped_rig() -> Rig {
    let mut rig = Rig::new(|_| {});
    rig.engine
        .handle(EngineCommand::Sim(SimCommand::BumpCamera(knock())));
    rig.engine.step();
    rig
}

fn press_dock(engine: &mut Engine) -> Telemetry {
    engine.handle(EngineCommand::SetMode(DriveMode::Dock));
    engine.step().telemetry
}

#[test]
fn the_nominal_calibration_carries_a_reference_view() {
    let calib = Calibration::nominal().unwrap();
    let reference = calib.drift_reference.expect("calib/reference.json");
    assert_eq!(reference.calibration_id, calib.camera.id());
}

#[test]
fn a_bumped_camera_refuses_dock_with_calibration_drift_and_manual_still_drives() {
    let mut rig = bumped_rig();
    let telemetry = press_dock(&mut rig.engine);
    let refusal = telemetry.refusal.clone().expect("Dock refused");
    assert_eq!(refusal.action, Action::Mode(DriveMode::Dock));
    assert!(
        matches!(refusal.reason, RefusalReason::CalibrationDrift { drift_px } if drift_px > 3.0)
    );
    assert_eq!(refusal.code(), "calibration_drift");
    assert!(
        refusal.to_string().contains("Manual still works"),
        "{refusal}"
    );
    assert_eq!(telemetry.mode, DriveMode::Stopped);
    assert_eq!(telemetry.command, Command::STOP);
    assert_eq!(telemetry.drift.verdict(), Some(DriftVerdict::Drifted));
    for _ in 0..10 {
        assert_eq!(rig.engine.step().telemetry.command, Command::STOP);
    }
    rig.engine.handle(EngineCommand::SetMode(DriveMode::Manual));
    rig.engine
        .handle(EngineCommand::Teleop(Command::new(0.2, 0.0)));
    let telemetry = rig.engine.step().telemetry;
    assert_eq!(telemetry.mode, DriveMode::Manual);
    assert!(telemetry.command.speed_mps > 0.1, "{:?}", telemetry.command);
}

#[test]
fn a_camera_in_place_docks_after_its_check() {
    let mut rig = Rig::new(|_| {});
    let telemetry = press_dock(&mut rig.engine);
    assert_eq!(telemetry.refusal, None);
    assert_eq!(telemetry.mode, DriveMode::Dock);
    assert_eq!(telemetry.drift.verdict(), Some(DriftVerdict::Steady));
}

#[test]
fn after_recalibrating_the_bumped_camera_the_chair_docks() {
    let mut rig = bumped_rig();
    assert!(press_dock(&mut rig.engine).refusal.is_some());
    // The technician calibrates the camera where it now is and takes a new reference view.
    let nominal = Calibration::nominal().unwrap();
    let mut recalibrated = Calibration {
        camera: knock().applied_to(&nominal.camera),
        drift_reference: None,
        ..nominal
    };
    let frame = Renderer::new(&recalibrated)
        .render(&Scene::chair_at(recalibrated.site.handoff_pose, 30.0, 3))
        .unwrap();
    let reference = take_reference(&recalibrated, &frame, SystemTime::UNIX_EPOCH).unwrap();
    recalibrated.drift_reference = Some(Arc::new(reference));
    rig.engine.use_calibration(&recalibrated);
    assert!(matches!(
        rig.engine.step().telemetry.drift,
        DriftState::NotYetChecked
    ));
    let telemetry = press_dock(&mut rig.engine);
    assert_eq!(telemetry.refusal, None, "{:?}", telemetry.drift);
    let docked = (0..15 * 60).any(|_| rig.engine.step().telemetry.docking == DockingState::Docked);
    assert!(docked, "the chair docked on the recalibrated camera");
}

#[test]
fn without_a_reference_docking_goes_on_and_says_the_camera_is_unchecked() {
    let mut calib = Calibration::nominal().unwrap();
    calib.drift_reference = None;
    let mut rig = Rig::new(|_| {});
    rig.engine.use_calibration(&calib);
    let telemetry = press_dock(&mut rig.engine);
    assert_eq!(telemetry.refusal, None);
    assert_eq!(telemetry.mode, DriveMode::Dock);
    assert_eq!(telemetry.drift, DriftState::NoReference);
}
