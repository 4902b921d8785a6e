//! The dashboard as its users drive it: egui_kittest on the real app struct, with the engine
//! running on the simulated site, widgets found by their accessible labels.
// Test code: a broken set-up should panic with its message.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use atrs::calib::{Calibration, CameraCalib};
use atrs::control::{Command, DockingState};
use atrs::engine::{DriveMode, EngineSetup, Pacing, Telemetry};
use atrs::sites::{simulated_board_camera, simulated_engine};
use atrs::ui::{DockApp, Screen};
use egui_kittest::Harness;
use egui_kittest::kittest::{NodeT, Queryable};
use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

fn harness() -> Harness<'static, DockApp> {
    harness_of_size([1280.0, 800.0])
}

/// The app in a window of `size` points, on the simulated site, after its first telemetry.
fn harness_of_size(size: [f32; 2]) -> Harness<'static, DockApp> {
    harness_saving_into(size, None)
}

/// [`harness_of_size`] whose calibration screen saves into `dir`.
fn harness_saving_into(size: [f32; 2], dir: Option<PathBuf>) -> Harness<'static, DockApp> {
    harness_with(size, dir, true)
}

/// The app on the simulated site; its calibration screen photographs the simulated board, or,
/// without `simulated_board`, the engine's own frames (as on a vehicle).
fn harness_with(
    size: [f32; 2],
    dir: Option<PathBuf>,
    simulated_board: bool,
) -> Harness<'static, DockApp> {
    let calib = Calibration::nominal().unwrap();
    let setup = EngineSetup {
        pacing: Pacing::AsFastAsPossible,
        ..simulated_engine(&calib)
    };
    let engine = setup.start(&calib, Arc::new(|| {})).unwrap();
    let app = DockApp::new(engine, &calib);
    let app = if simulated_board {
        app.with_board_camera(simulated_board_camera(&calib))
    } else {
        app
    };
    let app = match dir {
        Some(dir) => app.with_calibration_dir(dir),
        None => app,
    };
    let mut harness = Harness::builder()
        .with_size(size)
        .build_ui_state(|ui, app: &mut DockApp| app.show(ui), app);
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
    let dir = std::env::temp_dir().join(format!("atrs-ui-calibration-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for file in ["camera.json", "site.json"] {
        std::fs::copy(
            format!("{}/calib/{file}", env!("CARGO_MANIFEST_DIR")),
            dir.join(file),
        )
        .unwrap();
    }
    let mut harness = harness_saving_into([1280.0, 800.0], Some(dir.clone()));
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
    mark_landmarks_solve_and_save(&mut harness, &dir);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Taps the screen at `pos` (a finger: press and release there).
fn tap_at(harness: &mut Harness<'static, DockApp>, pos: egui::Pos2) {
    harness.hover_at(pos);
    for pressed in [true, false] {
        harness.event(egui::Event::PointerButton {
            pos,
            button: egui::PointerButton::Primary,
            pressed,
            modifiers: egui::Modifiers::NONE,
        });
    }
    harness.run_steps(2);
}

/// The camera-pose step: each landmark of site.json tapped in the frame, placed in the loupe,
/// named; Solve; Save; the engine on the new file.
fn mark_landmarks_solve_and_save(harness: &mut Harness<'static, DockApp>, dir: &std::path::Path) {
    let calib = Calibration::nominal().unwrap();
    let camera = atrs::camera::CameraModel::new(&calib.camera);
    harness.get_by_label("Camera pose").scroll_to_me();
    harness.run_steps(3);
    harness.get_by_label("Camera pose").click();
    harness.run_steps(3);
    assert!(
        harness
            .query_by_label("Mark at least 4 landmarks (0 so far)")
            .is_some()
    );
    for landmark in &calib.site.landmarks {
        let truth = camera
            .project(nalgebra::Vector3::from(landmark.world_m))
            .unwrap();
        let frame = harness.get_by_label("Camera frame: tap a landmark").rect();
        let scale = frame.width() / camera.width_px as f32;
        let on_screen = |p: [f64; 2]| {
            frame.min + egui::Vec2::new((p[0] as f32 + 0.5) * scale, (p[1] as f32 + 0.5) * scale)
        };
        tap_at(harness, on_screen(truth));
        // The loupe magnifies 8 times about the tap: a tap there places the mark to 1/8 px.
        let loupe = harness
            .get_by_label("Loupe: tap to place the mark exactly")
            .rect();
        let tapped = (on_screen(truth) - frame.min) / scale - egui::Vec2::splat(0.5);
        let correction = egui::Vec2::new(truth[0] as f32 - tapped.x, truth[1] as f32 - tapped.y);
        tap_at(harness, loupe.center() + correction * 8.0);
        let button = format!("Mark {}", landmark.name);
        harness.get_by_label(&button).scroll_to_me();
        harness.run_steps(3);
        harness.get_by_label(&button).click();
        harness.run_steps(2);
    }
    harness.get_by_label("Solve").scroll_to_me();
    harness.run_steps(3);
    harness.get_by_label("Solve").click();
    harness.run_steps(3);
    assert!(
        harness.query_by_label_contains("8 of 8 points").is_some(),
        "every landmark agrees"
    );
    let position = harness
        .query_by_label_contains("Camera at (")
        .expect("the pose is said in words");
    let text = position
        .accesskit_node()
        .value()
        .or_else(|| position.accesskit_node().label())
        .unwrap_or_default();
    let numbers: Vec<f64> = text
        .trim_start_matches("Camera at (")
        .trim_end_matches(") m")
        .split(", ")
        .map(|n| n.parse().unwrap())
        .collect();
    let truth = camera.centre_in_world();
    let offset_m = (nalgebra::Vector3::from_vec(numbers) - truth).norm();
    assert!(offset_m < 0.01, "{text}: {offset_m:.4} m from the truth");
    harness.get_by_label("Save").scroll_to_me();
    harness.run_steps(3);
    harness.get_by_label("Save").click();
    harness.run_steps(2);
    let saved_id = CameraCalib::load(&dir.join("camera.json")).unwrap().id();
    wait_for(harness, "the engine on the new pose", |t| {
        t.calibration_id == saved_id
    });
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
