//! The dashboard as its users drive it: egui_kittest on the real app struct, with the engine
//! running on the simulated site, widgets found by their accessible labels.
// Test code: a broken set-up should panic with its message.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use atrs::calib::{Calibration, CameraCalib};
use atrs::control::{Command, DockingState};
use atrs::engine::DriveMode;
use atrs::ui::Screen;
mod ui_kit;

use ui_kit::{
    harness, harness_of_size, harness_saving_into, harness_with, mark_landmarks_solve_and_save,
    wait_for,
};

use egui_kittest::kittest::{NodeT, Queryable};
use std::time::{Duration, Instant};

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

#[test]
fn a_watchdog_stop_is_told_in_words_on_the_status_line_and_in_the_recent_events() {
    // Tall enough that the simulation controls, at the bottom of the controls panel, are in view.
    let mut harness = harness_of_size([1280.0, 1400.0]);
    // The simulation control cuts the RF link; docking then starts, and the silent-link
    // watchdog stops the chair (the engine runs far faster than real time here, so the link is
    // cut first rather than mid-docking).
    harness.get_by_label("Drop link").click();
    harness.step();
    harness.get_by_label("Dock").click();
    wait_for(&mut harness, "the watchdog's stop", |t| {
        t.mode == DriveMode::Stopped && t.safe_stop.is_some()
    });
    harness.step();
    let status = harness.state().telemetry().unwrap().status.clone();
    assert!(status.starts_with("Chair link silent for"), "{status}");
    assert!(
        harness.query_by_label(&status).is_some(),
        "the status line says why: {status}"
    );
    assert!(
        harness
            .query_by_label_contains("Stopped: Chair link silent for")
            .is_some(),
        "and the recent events list it"
    );
}

#[test]
fn the_technician_calibrates_the_simulated_camera_saves_and_the_engine_uses_it() {
    let scratch = tempfile::tempdir().unwrap();
    let dir = scratch.path();
    for file in ["camera.json", "site.json"] {
        std::fs::copy(
            format!("{}/calib/{file}", env!("CARGO_MANIFEST_DIR")),
            dir.join(file),
        )
        .unwrap();
    }
    let mut harness = harness_saving_into([1280.0, 800.0], Some(dir.to_path_buf()));
    harness.get_by_label("Calibration").click();
    harness.step();
    assert_eq!(harness.state().screen(), Screen::Calibration);
    assert!(
        harness
            .get_by_label("Calibrate")
            .accesskit_node()
            .is_disabled(),
        "Calibrate waits for enough views"
    );
    assert!(
        harness
            .query_by_label("Capture at least 3 views first")
            .is_some()
    );
    let mut moves = 0;
    while harness.state().captured_views() < 12 {
        moves += 1;
        assert!(moves < 40, "the board was found in too few poses");
        let capture = harness.get_by_label("Capture view");
        if !capture.accesskit_node().is_disabled() {
            capture.click();
        }
        harness.step();
        harness.get_by_label("Move board").click();
        harness.step();
    }
    assert!(harness.query_by_label("Captured views: 12").is_some());
    assert!(harness.query_by_label_contains("Across (X):").is_some());
    harness.get_by_label("Calibrate").click();
    harness.step();
    harness.step();
    let true_fx = Calibration::nominal().unwrap().camera.fx;
    let fx_line = harness
        .query_by_label_contains("fx = ")
        .expect("the result is shown as text")
        .accesskit_node()
        .value()
        .or_else(|| {
            harness
                .query_by_label_contains("fx = ")?
                .accesskit_node()
                .label()
        })
        .unwrap_or_default();
    let fx: f64 = fx_line
        .trim_start_matches("fx = ")
        .split(' ')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!((fx / true_fx - 1.0).abs() < 0.002, "{fx_line}");
    assert!(harness.query_by_label_contains("View 1: RMS").is_some());
    // Save: camera.json rewritten (the old one backed up), and the engine takes it.
    let nominal_id = Calibration::nominal().unwrap().camera.id();
    harness.get_by_label("Save").scroll_to_me();
    harness.run_steps(3);
    harness.get_by_label("Save").click();
    harness.run_steps(2);
    let saved_id = CameraCalib::load(&dir.join("camera.json")).unwrap().id();
    assert_ne!(saved_id, nominal_id);
    wait_for(&mut harness, "the engine on the new calibration", |t| {
        t.calibration_id == saved_id
    });
    harness.step();
    assert!(
        harness
            .query_by_label(&format!("Calibration {saved_id:08x}"))
            .is_some(),
        "the status bar shows its id"
    );
    // Revert puts the old file back, and the engine returns to it.
    harness.get_by_label("Revert").click();
    harness.run_steps(2);
    assert_eq!(
        CameraCalib::load(&dir.join("camera.json")).unwrap().id(),
        nominal_id
    );
    wait_for(&mut harness, "the engine on the old calibration", |t| {
        t.calibration_id == nominal_id
    });
    // A tap removes a view (scrolled to, as a finger would); the solution is then stale until
    // Calibrate is pressed again.
    harness.get_by_label("Remove view 1").scroll_to_me();
    harness.run_steps(3);
    harness.get_by_label("Remove view 1").click();
    // One frame takes the tap, the next draws without the view.
    harness.run_steps(2);

    assert_eq!(harness.state().captured_views(), 11);
    assert!(harness.query_by_label_contains("fx = ").is_none());
    // STOP stays on every screen.
    assert!(harness.query_by_label("STOP").is_some());
    mark_landmarks_solve_and_save(&mut harness, dir, &Calibration::nominal().unwrap().camera);
}

#[test]
fn without_a_simulated_board_the_calibration_screen_shows_the_live_camera() {
    let mut harness = harness_with([1280.0, 800.0], None, false);
    harness.get_by_label("Calibration").click();
    // The site's frames hold no board: once a few have been looked at, the screen says so.
    // (A deadline, not a speed budget: the engine's frames arrive on its own thread.)
    let deadline = Instant::now() + Duration::from_secs(60);
    while Instant::now() < deadline
        && harness
            .query_by_label_contains("Board not found:")
            .is_none()
    {
        harness.step();
        std::thread::sleep(Duration::from_millis(5));
    }
    assert!(
        harness
            .query_by_label_contains("Board not found:")
            .is_some()
    );
    assert!(
        harness
            .get_by_label("Capture view")
            .accesskit_node()
            .is_disabled()
    );
    harness.get_by_label("Move board").click();
    harness.run_steps(2);
    assert!(
        harness
            .query_by_label("Move the board by hand, then capture the view")
            .is_some()
    );
}

#[test]
fn a_frame_with_no_chair_names_its_cause_and_hint_in_the_diagnosis_words() {
    use atrs::engine::{EngineCommand, SimCommand};
    let mut harness = harness();
    harness
        .state_mut()
        .send_command(EngineCommand::Sim(SimCommand::SetLight { lux_klux: 0.1 }));
    wait_for(&mut harness, "a too-dark diagnosis", |t| {
        t.cause
            .as_ref()
            .is_some_and(|c| c.cause == atrs::diagnose::Cause::TooDark)
    });
    harness.step();
    assert!(
        harness
            .query_by_label_contains("Not found (too dark): The scene is too dark")
            .is_some(),
        "the cause and its hint are on the dashboard as text"
    );
}

#[test]
fn the_dashboard_says_in_words_whether_it_records_and_what_it_dropped() {
    let mut harness = harness();
    harness.step();
    assert!(harness.query_by_label("Not recording").is_some());
    let scratch = tempfile::tempdir().unwrap();
    let dir = scratch.path();
    let recorder = atrs::record::thread::spawn(
        atrs::record::thread::RecorderConfig::new(dir.to_path_buf(), "calib".into()),
        Calibration::nominal().unwrap(),
    )
    .unwrap();
    let mut harness = ui_kit::harness_with_app(|app| app.with_recording(Some(recorder.status())));
    harness.step();
    let line = format!("Recording into {} (0 steps dropped)", dir.display());
    assert!(harness.query_by_label(&line).is_some(), "{line}");
    recorder.finish().unwrap();
}
