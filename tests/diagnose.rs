//! `atrs diagnose`'s causes on rendered frames made to show each one: the right cause on
//! nearly every frame, `ok` on normal ones, across response curves, JPEG and vignetting (a
//! real camera, not our linear renderer).
// Test code: a broken set-up should panic with its message.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use atrs::calib::Calibration;
use atrs::diagnose::{Cause, Diagnoser};
use atrs::geometry::Pose;
use atrs::sim::bump::CameraBump;
use atrs::sim::render::{CoverSide, Occluder, Renderer, ResponseCurve, Scene};
use atrs::sim::sequences::random_handoff_poses;
use atrs::vision::{TrackConfig, Tracker, Vision};
use common::cli_kit::{atrs, json_lines, render};

/// Frames per condition.
const FRAMES: usize = 12;
/// Of them, at least this many must get the cause (nearly all; a frame near a threshold may
/// honestly read as the neighbouring cause).
const MIN_RIGHT: usize = 11;

/// How a camera of the field encodes frame `index`: three response curves, half of the frames
/// through MJPEG at q75, a third with vignetting.
fn camera_like(scene: Scene, index: usize) -> Scene {
    let response = [
        ResponseCurve::Linear,
        ResponseCurve::Srgb,
        ResponseCurve::Gamma(0.5),
    ][index % 3];
    Scene {
        response,
        jpeg_quality: (index % 2 == 1).then_some(75),
        vignetting: if index % 3 == 1 { 0.4 } else { 0.0 },
        ..scene
    }
}

/// The causes of [`FRAMES`] frames of `variant` (each a still, at a random handoff pose and
/// daylight level), rendered through `renderer` and diagnosed with `calib`.
fn causes_with(
    calib: &Calibration,
    renderer: &Renderer,
    variant: impl Fn(Scene) -> Scene,
) -> Vec<Cause> {
    let tracker = Tracker::new(Vision::new(calib), TrackConfig::default());
    let mut diagnoser = Diagnoser::new(tracker, calib);
    random_handoff_poses(&calib.site, FRAMES, 31)
        .into_iter()
        .enumerate()
        .map(|(index, (pose, lux))| {
            let scene = camera_like(
                variant(Scene::chair_at(pose, lux, 700 + index as u64)),
                index,
            );
            let frame = renderer.render(&scene).unwrap();
            diagnoser.reset();
            diagnoser.step(&frame).unwrap().1.cause
        })
        .collect()
}

fn causes(variant: impl Fn(Scene) -> Scene) -> Vec<Cause> {
    let (calib, renderer, _) = common::nominal();
    causes_with(&calib, &renderer, variant)
}

fn assert_mostly(causes: &[Cause], expected: Cause) {
    let right = causes.iter().filter(|c| **c == expected).count();
    assert!(
        right >= MIN_RIGHT,
        "{right} of {} read {expected:?}: {causes:?}",
        causes.len()
    );
}

#[test]
fn normal_daylight_frames_are_ok() {
    assert_mostly(&causes(|scene| scene), Cause::Ok);
}

#[test]
fn dusk_frames_are_too_dark() {
    assert_mostly(
        &causes(|scene| Scene {
            lux_klux: 0.05 + 0.5 * (scene.seed % 4) as f64 / 4.0,
            ..scene
        }),
        Cause::TooDark,
    );
}

#[test]
fn an_overexposed_frame_is_saturated() {
    assert_mostly(
        &causes(|scene| Scene {
            exposure_scale: 1200.0 / scene.lux_klux,
            ..scene
        }),
        Cause::Saturated,
    );
}

#[test]
fn a_veiled_frame_has_low_contrast() {
    assert_mostly(
        // Under 40 kLux: above it this veil clips the fixed-exposure camera (saturated).
        &causes(|scene| Scene {
            haze: 0.75,
            lux_klux: 5.0 + scene.lux_klux % 30.0,
            ..scene
        }),
        Cause::LowContrast,
    );
}

#[test]
fn a_badly_defocused_frame_is_blurred() {
    assert_mostly(
        // Past what the vision can still read: through a Gaussian of 4 px it finds about one
        // frame in five (and says so: `Ok`), through 5 px none.
        &causes(|scene| Scene {
            defocus_sigma_px: 5.0,
            ..scene
        }),
        Cause::Blurred,
    );
}

#[test]
fn a_covered_fiducial_is_occluded() {
    let sides = [
        CoverSide::Front,
        CoverSide::Back,
        CoverSide::Left,
        CoverSide::Right,
    ];
    assert_mostly(
        &causes(|scene| Scene {
            occluder: Some(Occluder::flat(
                (scene.seed % 2) as usize,
                1.0,
                sides[scene.seed as usize % 4],
            )),
            ..scene
        }),
        Cause::Occluded,
    );
}

#[test]
fn an_empty_site_or_a_chair_elsewhere_is_out_of_view() {
    assert_mostly(
        &causes(|scene| Scene {
            chair: (scene.seed % 2 == 0).then_some(Pose::new(-4.5, 1.6, 0.4)),
            ..scene
        }),
        Cause::OutOfView,
    );
}

#[test]
fn a_knocked_camera_is_calibration_drift() {
    let calib = Calibration::nominal().unwrap();
    let knocked = Calibration {
        camera: CameraBump::degrees(2.0, 2.0).applied_to(&calib.camera),
        ..calib.clone()
    };
    let causes = causes_with(&calib, &Renderer::new(&knocked), |scene| scene);
    assert_mostly(&causes, Cause::CalibrationDrift);
}

#[test]
fn the_command_prints_the_cause_hint_and_metrics_on_each_line_and_plots_the_timeline() {
    let scratch = tempfile::tempdir().unwrap();
    let dir = scratch.path();
    let (dark, normal) = (dir.join("dark.png"), dir.join("normal.png"));
    render("calib".as_ref(), &dark, &["--lux", "0.2"]);
    render("calib".as_ref(), &normal, &["--lux", "20"]);
    let plots = dir.join("plots");
    let output = atrs(&[
        "diagnose",
        "--calib",
        "calib",
        "--plot",
        plots.to_str().unwrap(),
        dark.to_str().unwrap(),
        normal.to_str().unwrap(),
    ]);
    assert!(output.status.success(), "{output:?}");
    let lines = json_lines(&output);
    assert_eq!(lines.len(), 2);
    assert_eq!(lines[0]["frame"], "dark.png");
    assert_eq!(lines[0]["found"], false);
    assert_eq!(lines[0]["cause"], "too_dark");
    assert!(lines[0]["hint"].as_str().unwrap().contains("too dark"));
    for field in [
        "mean_dn",
        "saturated_fraction",
        "fiducial_contrast_dn",
        "best_zncc",
        "second_zncc",
        "sharpness",
    ] {
        assert!(lines[0]["metrics"].get(field).is_some(), "metrics.{field}");
    }
    assert!(lines[0]["metrics"]["mean_dn"].as_f64().unwrap() < 10.0);
    assert_eq!(lines[1]["found"], true);
    assert_eq!(lines[1]["cause"], "ok");
    assert!(lines[1]["pose"]["x_m"].is_number());
    let timeline = image::open(plots.join("timeline.png")).unwrap();
    assert_eq!(
        (timeline.width(), timeline.height()),
        atrs::plots::FIGURE_PX
    );
    let causes = std::fs::read_to_string(plots.join("causes.md")).unwrap();
    assert!(
        causes.contains("| too_dark | 1 | 50.0 % | dark.png |"),
        "{causes}"
    );
    assert!(
        causes.contains("| ok | 1 | 50.0 % | normal.png |"),
        "{causes}"
    );
}

/// The diagnosis of one still of the chair at `pose` through JPEG at `quality`, vignetting 0.6.
fn diagnosed_jpeg_still(pose: Pose, lux_klux: f64, quality: u8, seed: u64) -> (Cause, String) {
    let (calib, renderer, _) = common::nominal();
    let tracker = Tracker::new(Vision::new(&calib), TrackConfig::default());
    let mut diagnoser = Diagnoser::new(tracker, &calib);
    let scene = Scene {
        jpeg_quality: Some(quality),
        vignetting: 0.6,
        ..Scene::chair_at(pose, lux_klux, seed)
    };
    let (_, diagnosis) = diagnoser.step(&renderer.render(&scene).unwrap()).unwrap();
    (diagnosis.cause, diagnosis.hint)
}

#[test]
fn a_print_the_codec_left_under_its_floor_is_too_dark_with_a_hint_to_raise_the_jpeg_quality() {
    // 5 kLux, q60, a far handoff pose: the codec left the far print just under the floor
    // (tests/vision_compression.rs).
    let (cause, hint) = diagnosed_jpeg_still(Pose::new(-2.2674, -0.0815, 0.1094), 5.0, 60, 30007);
    assert_eq!(cause, Cause::TooDark);
    assert!(hint.contains("raise the camera's JPEG quality"), "{hint}");
}

#[test]
fn a_partner_the_codec_took_in_daylight_is_low_contrast_not_a_cover() {
    // 25 kLux through q10: one print found, its partner seen at the spacing under the floor.
    // Before, this read `occluded` and told the driver to uncover the armrests.
    let (cause, hint) = diagnosed_jpeg_still(Pose::new(-2.25, -0.4, -0.4), 25.0, 10, 23);
    assert_eq!(cause, Cause::LowContrast, "{hint}");
    assert!(
        hint.contains("JPEG compression took its partner's contrast"),
        "{hint}"
    );
}

/// Stills at random handoff poses through an sRGB camera with a light veil (haze 0.16 and 0.11,
/// defocused, JPEG, vignetting 0.6) where the print matched at ZNCC 0.97-0.98 and stood 6.1x
/// the scene's contrast, but the veil had lifted its black under the print-modulation floor.
/// The picture as a whole did not read as veiled, and both read `out_of_view` before: "bring
/// the chair to the handoff area", to a chair standing there.
#[test]
fn a_print_a_light_veil_washed_out_is_low_contrast_not_out_of_view() {
    let (calib, renderer, _) = common::nominal();
    let tracker = Tracker::new(Vision::new(&calib), TrackConfig::default());
    let mut diagnoser = Diagnoser::new(tracker, &calib);
    let veiled = |pose: Pose, lux_klux: f64, seed: u64| Scene {
        response: ResponseCurve::Srgb,
        vignetting: 0.6,
        ..Scene::chair_at(pose, lux_klux, seed)
    };
    for scene in [
        Scene {
            defocus_disc_radius_px: 2.9,
            haze: 0.16,
            jpeg_quality: Some(60),
            ..veiled(Pose::new(-1.6737, 0.1828, 0.2768), 20.0, 40254)
        },
        Scene {
            defocus_sigma_px: 1.24,
            haze: 0.11,
            jpeg_quality: Some(78),
            ..veiled(Pose::new(-2.2833, -0.0591, -0.4202), 95.0, 40109)
        },
    ] {
        diagnoser.reset();
        let (_, diagnosis) = diagnoser.step(&renderer.render(&scene).unwrap()).unwrap();
        assert_eq!(diagnosis.cause, Cause::LowContrast, "{}", diagnosis.hint);
        assert!(
            diagnosis.hint.contains("in view but washed out"),
            "{}",
            diagnosis.hint
        );
    }
}
