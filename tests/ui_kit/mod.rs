//! Shared set-up of the UI tests: the app on the simulated site in an egui_kittest harness,
//! waiting on the engine's telemetry (with a deadline, never a speed budget), taps, and the
//! technician's camera-pose step done as a person does it.
// Test code: a broken set-up should panic with its message.
#![allow(clippy::unwrap_used, clippy::expect_used)]
#![allow(dead_code)]

use atrs::calib::{Calibration, CameraCalib};
use atrs::engine::{EngineSetup, Pacing, Telemetry};
use atrs::sites::{simulated_board_camera, simulated_engine};
use atrs::ui::DockApp;
use egui_kittest::Harness;
use egui_kittest::kittest::{NodeT, Queryable};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// A scratch calibration folder holding copies of the nominal files (each test its own).
pub fn calib_copy(name: &str) -> tempfile::TempDir {
    let scratch = tempfile::Builder::new().prefix(name).tempdir().unwrap();
    let dir = scratch.path();
    let nominal = Path::new(env!("CARGO_MANIFEST_DIR")).join("calib");
    for file in [
        "camera.json",
        "site.json",
        "reference.json",
        "reference.png",
    ] {
        std::fs::copy(nominal.join(file), dir.join(file)).unwrap();
    }
    scratch
}

pub fn harness() -> Harness<'static, DockApp> {
    harness_of_size([1280.0, 800.0])
}

/// The app in a window of `size` points, on the simulated site, after its first telemetry.
pub fn harness_of_size(size: [f32; 2]) -> Harness<'static, DockApp> {
    harness_saving_into(size, None)
}

/// [`harness_of_size`] whose calibration screen saves into `dir`.
pub fn harness_saving_into(size: [f32; 2], dir: Option<PathBuf>) -> Harness<'static, DockApp> {
    harness_with(size, dir, true)
}

/// The app on the simulated site; its calibration screen photographs the simulated board, or,
/// without `simulated_board`, the engine's own frames (as on a vehicle).
pub fn harness_with(
    size: [f32; 2],
    dir: Option<PathBuf>,
    simulated_board: bool,
) -> Harness<'static, DockApp> {
    harness_configured(size, |app, calib| {
        let app = if simulated_board {
            app.with_board_camera(simulated_board_camera(calib))
        } else {
            app
        };
        match dir {
            Some(dir) => app.with_calibration_dir(dir),
            None => app,
        }
    })
}

/// The app as [`harness`] makes it, then changed by `configure`.
pub fn harness_with_app(configure: impl FnOnce(DockApp) -> DockApp) -> Harness<'static, DockApp> {
    harness_configured([1280.0, 800.0], |app, calib| {
        configure(app.with_board_camera(simulated_board_camera(calib)))
    })
}

fn harness_configured(
    size: [f32; 2],
    configure: impl FnOnce(DockApp, &Calibration) -> DockApp,
) -> Harness<'static, DockApp> {
    harness_with_engine(size, |_| {}, configure)
}

/// [`harness_configured`] with the engine's configuration changed by `engine`.
pub fn harness_with_engine(
    size: [f32; 2],
    engine: impl FnOnce(&mut atrs::engine::EngineConfig),
    configure: impl FnOnce(DockApp, &Calibration) -> DockApp,
) -> Harness<'static, DockApp> {
    let calib = Calibration::nominal().unwrap();
    let mut setup = EngineSetup {
        pacing: Pacing::AsFastAsPossible,
        ..simulated_engine(&calib)
    };
    engine(&mut setup.config);
    let engine = setup.start(&calib, Arc::new(|| {})).unwrap();
    let app = configure(DockApp::new(engine, &calib), &calib);
    let mut harness = Harness::builder()
        .with_size(size)
        .build_ui_state(|ui, app: &mut DockApp| app.show(ui), app);
    wait_for(&mut harness, "the first telemetry", |_| true);
    harness
}

/// Steps the UI until the latest telemetry satisfies `done` (the engine runs on its own thread).
pub fn wait_for(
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
    let last = harness.state().telemetry().map(|t| {
        format!(
            "mode {:?}, drift {:?}, status {:?}, refusal {:?}, safe stop {:?}, camera {:?}",
            t.mode, t.drift, t.status, t.refusal, t.safe_stop, t.camera_settings
        )
    });
    panic!("timed out waiting for {what}; last telemetry: {last:?}");
}

/// Taps the screen at `pos` (a finger: press and release there).
pub fn tap_at(harness: &mut Harness<'static, DockApp>, pos: egui::Pos2) {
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

/// The camera-pose step, the site's camera being `truth`: each landmark of site.json tapped in
/// the frame, placed in the loupe,
/// named; Solve; Save; the engine on the new file.
pub fn mark_landmarks_solve_and_save(
    harness: &mut Harness<'static, DockApp>,
    dir: &Path,
    truth: &CameraCalib,
) {
    let calib = Calibration::nominal().unwrap();
    let camera = atrs::camera::CameraModel::new(truth);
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
