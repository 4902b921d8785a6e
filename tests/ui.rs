//! The dashboard as its users drive it: egui_kittest on the real app struct, with the engine
//! running on the simulated site, widgets found by their accessible labels.
// Test code: a broken set-up should panic with its message.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use atrs::calib::Calibration;
use atrs::control::{Command, DockingState};
use atrs::engine::{DriveMode, EngineSetup, Pacing, Telemetry};
use atrs::sites::simulated_engine;
use atrs::ui::DockApp;
use egui_kittest::Harness;
use egui_kittest::kittest::{NodeT, Queryable};
use std::sync::Arc;
use std::time::{Duration, Instant};

fn harness() -> Harness<'static, DockApp> {
    let calib = Calibration::nominal().unwrap();
    let setup = EngineSetup {
        pacing: Pacing::AsFastAsPossible,
        ..simulated_engine(&calib)
    };
    let engine = setup.start(&calib, Arc::new(|| {})).unwrap();
    let mut harness = Harness::builder()
        .with_size([1280.0, 800.0])
        .build_ui_state(|ui, app: &mut DockApp| app.show(ui), DockApp::new(engine));
    wait_for(&mut harness, "the first telemetry", |_| true);
    harness
}

/// Steps the UI until the latest telemetry satisfies `done` (the engine runs on its own thread).
fn wait_for(
    harness: &mut Harness<'static, DockApp>,
    what: &str,
    done: impl Fn(&Telemetry) -> bool,
) {
    let deadline = Instant::now() + Duration::from_secs(60);
    while Instant::now() < deadline {
        harness.step();
        if harness.state().telemetry().is_some_and(&done) {
            return;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    panic!("timed out waiting for {what}");
}

#[test]
fn pressing_dock_changes_the_mode_and_the_status_says_so() {
    let mut harness = harness();
    assert_eq!(
        harness.state().telemetry().map(|t| t.mode),
        Some(DriveMode::Stopped)
    );
    harness.get_by_label("Dock").click();
    wait_for(&mut harness, "docking mode", |t| t.mode == DriveMode::Dock);
    wait_for(&mut harness, "the docking status", |t| {
        t.status.contains("docking")
    });
    harness.step();
    assert!(
        harness
            .query_by_label_contains("behind the lift, docking")
            .is_some(),
        "the status line is exposed as text"
    );
    assert!(harness.query_by_label("Mode: docking").is_some());
}

#[test]
fn stop_zeroes_the_command() {
    let mut harness = harness();
    harness.get_by_label("Dock").click();
    wait_for(&mut harness, "the chair moving", |t| {
        t.command.speed_mps > 0.2
    });
    harness.get_by_label("STOP").click();
    wait_for(&mut harness, "a zero command", |t| {
        t.command == Command::STOP && t.mode == DriveMode::Stopped
    });
}

#[test]
fn raise_lift_is_disabled_with_a_reason_until_the_chair_is_docked() {
    let mut harness = harness();
    harness.step();
    assert!(
        harness
            .get_by_label("Raise lift")
            .accesskit_node()
            .is_disabled()
    );
    assert!(
        harness
            .query_by_label("Lift raise: the chair is not docked and locked on the lift")
            .is_some(),
        "the reason is shown as text"
    );
    harness.get_by_label("Dock").click();
    wait_for(&mut harness, "the chair docked and locked", |t| {
        t.docking == DockingState::Docked && t.lift.lock_engaged
    });
    harness.step();
    assert!(
        !harness
            .get_by_label("Raise lift")
            .accesskit_node()
            .is_disabled()
    );
}
