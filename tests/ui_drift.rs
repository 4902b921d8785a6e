//! The drift story on screen, as the people who live it drive it: the simulated camera is
//! bumped, Dock is refused with the reason in words, the technician recalibrates the camera's
//! pose and takes a new reference view, and Dock works again.
// Test code: a broken set-up should panic with its message.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod ui_kit;

use atrs::calib::Calibration;
use atrs::drift::DriftVerdict;
use atrs::engine::{DriftState, DriveMode, EngineCommand, Reason, SimCommand};
use atrs::sim::bump::CameraBump;
use egui_kittest::kittest::{NodeT, Queryable};
use ui_kit::{calib_copy, harness_saving_into, mark_landmarks_solve_and_save, wait_for};

#[test]
fn a_bumped_camera_refuses_dock_until_the_technician_recalibrates_and_takes_a_new_reference() {
    let scratch = calib_copy("drift-story");
    let dir = scratch.path();
    // The camera's fixed exposure: with the exposure loop, the reference can be taken at one
    // exposure and the check made at another 2.5 times longer, where the site's white marks
    // clip and the check cannot tell (see the session note; `atrs check` at --exposure 4:
    // 2 of 4 patches). This test is the technician's flow, not that interplay.
    let mut harness = ui_kit::harness_with_engine(
        [1280.0, 1800.0],
        |engine| engine.exposure = None,
        |app, calib| {
            app.with_board_camera(atrs::sites::simulated_board_camera(calib))
                .with_calibration_dir(dir.to_path_buf())
        },
    );
    assert!(
        harness
            .query_by_label("Camera check: not yet (it runs when Dock is pressed)")
            .is_some()
    );
    // The slider starts at 1 degree of pitch.
    harness.get_by_label("Bump camera").scroll_to_me();
    harness.run_steps(2);
    harness.get_by_label("Bump camera").click();
    wait_for(&mut harness, "the camera knocked", |t| {
        t.camera_bump.is_some_and(|b| !b.is_none())
    });
    harness.get_by_label("Dock").click();
    wait_for(&mut harness, "Dock refused for drift", |t| {
        t.refusal
            .as_ref()
            .is_some_and(|r| r.code() == "calibration_drift")
    });
    harness.run_steps(2);
    // On the status line and in the recent events.
    assert!(
        harness
            .query_all_by_label_contains("Refused: Dock: the camera has moved about")
            .next()
            .is_some()
    );
    assert!(
        harness
            .query_by_label_contains("Camera check: MOVED about")
            .is_some()
    );
    assert_eq!(
        harness.state().telemetry().unwrap().mode,
        DriveMode::Stopped
    );

    // The technician marks the landmarks where the bumped camera now sees them.
    harness.get_by_label("Calibration").click();
    harness.run_steps(3);
    let bumped = CameraBump::degrees(1.0, 0.0).applied_to(&Calibration::nominal().unwrap().camera);
    mark_landmarks_solve_and_save(&mut harness, dir, &bumped);
    assert!(
        harness
            .query_by_label_contains("Reference view: none for this calibration")
            .is_some(),
        "Save says the new calibration needs a reference"
    );
    harness.get_by_label("Take reference view").scroll_to_me();
    harness.run_steps(2);
    harness.get_by_label("Take reference view").click();
    harness.run_steps(2);
    assert!(
        harness
            .query_by_label_contains("Kept a reference view")
            .is_some()
    );
    let saved = Calibration::load(dir).unwrap();
    let reference = saved.drift_reference.unwrap();
    assert_eq!(
        reference.calibration_id,
        saved.camera.id(),
        "the reference is of the new calibration"
    );
    wait_for(&mut harness, "the engine on the new reference", |t| {
        t.drift == DriftState::NotYetChecked
    });

    harness.get_by_label("Dashboard").click();
    harness.run_steps(3);
    harness.get_by_label("Dock").click();
    wait_for(&mut harness, "docking on the recalibrated camera", |t| {
        t.mode == DriveMode::Dock && t.drift.verdict() == Some(DriftVerdict::Steady)
    });
    assert!(
        harness
            .query_by_label_contains("Camera check: in place")
            .is_some()
    );
}

#[test]
fn the_technician_collects_crops_builds_the_composite_and_the_engine_matches_it() {
    let scratch = calib_copy("template");
    let dir = scratch.path();
    let mut harness = harness_saving_into([1280.0, 1800.0], Some(dir.to_path_buf()));
    harness.get_by_label("Calibration").click();
    harness.run_steps(3);
    harness.get_by_label("Camera pose").click();
    harness.run_steps(3);
    assert!(
        harness
            .query_by_label("In use: the printed design")
            .is_some()
    );
    assert!(
        harness
            .get_by_label("Build template")
            .accesskit_node()
            .is_disabled()
    );
    for light_klux in [10.0, 40.0, 90.0] {
        let light = SimCommand::SetLight {
            lux_klux: light_klux,
        };
        harness.state_mut().send_command(EngineCommand::Sim(light));
        wait_for(&mut harness, "the new light", |t| {
            t.lux_klux == Some(light_klux)
        });
        harness.run_steps(3);
        harness.get_by_label("Add this frame").scroll_to_me();
        harness.run_steps(2);
        harness.get_by_label("Add this frame").click();
        harness.run_steps(2);
    }
    assert!(
        harness
            .query_by_label_contains("Collected: 6 crops")
            .is_some()
    );
    harness.get_by_label("Build template").click();
    harness.run_steps(2);
    assert!(harness.query_by_label_contains("Built template").is_some());
    let template = Calibration::load(dir)
        .unwrap()
        .template
        .expect("template.json written");
    wait_for(&mut harness, "the engine on the composite", |t| {
        t.template_id == Some(template.id())
    });
    harness.get_by_label("Dashboard").click();
    harness.run_steps(3);
    assert!(
        harness
            .query_by_label(&format!("Template {:08x} (composite)", template.id()))
            .is_some()
    );
}
