use super::*;
use crate::camera::CameraModel;
use crate::geometry::Pose;
use crate::sim::bump::CameraBump;
use crate::sim::render::{Renderer, ResponseCurve, Scene, ShadowEdge};

/// The fixed parts' true displacement in the image between the calibrated camera and the
/// bumped one: the mean over the reference's patch centres, projected through both.
fn true_shift_px(calib: &Calibration, bumped: &Calibration, reference: &DriftReference) -> f64 {
    let (before, after) = (
        CameraModel::new(&calib.camera),
        CameraModel::new(&bumped.camera),
    );
    let shifts: Vec<[f64; 2]> = reference
        .patches
        .iter()
        .map(|p| {
            let pixel = [f64::from(p.centre_px[0]), f64::from(p.centre_px[1])];
            let xy = before.pixel_to_plane(pixel, 0.0).unwrap();
            let moved = after.project([xy[0], xy[1], 0.0].into()).unwrap();
            [moved[0] - pixel[0], moved[1] - pixel[1]]
        })
        .collect();
    let n = shifts.len() as f64;
    let mean = [0, 1].map(|axis| shifts.iter().map(|s| s[axis]).sum::<f64>() / n);
    mean[0].hypot(mean[1])
}

fn bumped(calib: &Calibration, bump: CameraBump) -> Calibration {
    Calibration {
        camera: bump.applied_to(&calib.camera),
        ..calib.clone()
    }
}

/// The nominal calibration and a reference taken at 30 kLux with the chair at the handoff.
fn nominal_reference() -> (Calibration, DriftReference) {
    let calib = Calibration::nominal().unwrap();
    let frame = Renderer::new(&calib)
        .render(&Scene::chair_at(calib.site.handoff_pose, 30.0, 1))
        .unwrap();
    let reference = take_reference(&calib, &frame, SystemTime::UNIX_EPOCH).unwrap();
    (calib, reference)
}

/// A frame as an ordinary camera gives it: its own response curve, slight defocus and, at
/// times, MJPEG compression.
fn camera_like(scene: Scene, variant: usize) -> Scene {
    let responses = [
        ResponseCurve::Linear,
        ResponseCurve::Srgb,
        ResponseCurve::Gamma(0.6),
    ];
    Scene {
        response: responses[variant % responses.len()],
        defocus_sigma_px: 0.4 * (variant % 3) as f64,
        jpeg_quality: (variant % 2 == 1).then_some(75),
        ..scene
    }
}

#[test]
fn bumps_of_a_third_to_two_degrees_and_one_to_three_centimetres_are_flagged_in_any_light() {
    let (calib, reference) = nominal_reference();
    let check = DriftCheck::new(&calib, &reference);
    let shift = |x, y, z| CameraBump {
        shift_m: [x, y, z],
        ..CameraBump::default()
    };
    let bumps = [
        CameraBump::degrees(0.3, 0.0),
        CameraBump::degrees(0.0, 0.3),
        CameraBump::degrees(-2.0, 0.0),
        CameraBump::degrees(0.0, -2.0),
        CameraBump::degrees(1.0, 1.0),
        shift(0.01, 0.0, 0.0),
        shift(0.0, 0.03, 0.0),
        shift(0.0, -0.01, 0.02),
    ];
    let (mut variant, mut worst_error) = (0, 0.0f64);
    for bump in bumps {
        let moved = bumped(&calib, bump);
        let truth_px = true_shift_px(&calib, &moved, &reference);
        assert!(
            truth_px >= DRIFT_LIMIT_PX,
            "{bump:?} moves only {truth_px:.2} px"
        );
        let renderer = Renderer::new(&moved);
        for lux_klux in [5.0, 20.0, 95.0] {
            variant += 1;
            let scene = Scene::chair_at(Pose::new(-1.6, 0.2, 0.3), lux_klux, variant as u64);
            let frame = renderer.render(&camera_like(scene, variant)).unwrap();
            let report = check.check(&frame, calib.camera.id()).unwrap();
            let drift_px = report.drift_px.unwrap_or(0.0);
            assert_eq!(
                report.verdict,
                DriftVerdict::Drifted,
                "{bump:?} at {lux_klux} kLux: {report:?}"
            );
            worst_error = worst_error.max((drift_px - truth_px).abs() / truth_px);
            assert!(
                (drift_px - truth_px).abs() <= 0.25 * truth_px,
                "{bump:?} at {lux_klux} kLux: {drift_px:.2} px measured, {truth_px:.2} px true"
            );
        }
    }
    println!(
        "worst drift error: {:.1} % of the true displacement",
        100.0 * worst_error
    );
}

#[test]
fn two_hundred_still_frames_with_shadows_and_the_chair_anywhere_raise_no_alarm() {
    let (calib, reference) = nominal_reference();
    let check = DriftCheck::new(&calib, &reference);
    let renderer = Renderer::new(&calib);
    let (mut away, mut unchecked_away) = (0, 0);
    for k in 0..200u64 {
        let f = k as f64 / 200.0;
        // The chair from the handoff site up onto the platform, the light from 5 to 95 kLux,
        // a shadow edge sweeping across at a turning angle.
        let chair = Pose::new(
            -2.2 + 2.2 * f,
            0.3 * (k as f64 * 0.7).sin(),
            0.4 * (k as f64 * 0.3).cos(),
        );
        let shadow = ShadowEdge {
            normal_rad: 0.5 + 2.5 * f,
            offset_m: -1.5 + 3.0 * ((k * 37) % 200) as f64 / 200.0,
            shade_fraction: 0.25,
            penumbra_m: 0.03,
        };
        let scene = Scene {
            shadow: (k % 4 != 0).then_some(shadow),
            ..Scene::chair_at(
                chair,
                5.0 + 90.0 * ((k * 53) % 200) as f64 / 199.0,
                1000 + k,
            )
        };
        let frame = renderer.render(&camera_like(scene, k as usize)).unwrap();
        let report = check.check(&frame, calib.camera.id()).unwrap();
        assert_ne!(
            report.verdict,
            DriftVerdict::Drifted,
            "frame {k}: {report:?}"
        );
        if let Some(drift_px) = report.drift_px {
            assert!(drift_px < 1.0, "frame {k}: {report:?}");
        }
        if chair.x_m < -CHAIR_CLEAR_OF_PLATFORM_M {
            away += 1;
            unchecked_away += usize::from(report.drift_px.is_none());
        }
    }
    println!("{unchecked_away} of {away} frames with the platform clear unchecked");
    // Nearer the dock the chair hides the platform and the check rightly cannot answer.
    assert!(
        unchecked_away * 20 <= away,
        "{unchecked_away} of {away} frames with the platform clear unchecked"
    );
}

/// With the chair's axle this far from the dock, the platform's far corners are in view.
const CHAIR_CLEAR_OF_PLATFORM_M: f64 = 1.0;

#[test]
fn a_reference_of_another_calibration_is_reported_stale() {
    let (calib, reference) = nominal_reference();
    let report = DriftCheck::new(&calib, &reference)
        .check(&reference.image, calib.camera.id() ^ 1)
        .unwrap();
    assert_eq!(report.verdict, DriftVerdict::StaleReference);
    assert_eq!(report.verdict.code(), "reference_stale");
    assert!(report.to_string().contains("take a new reference"));
}

#[test]
fn a_frame_of_another_size_is_refused_by_name() {
    let (calib, reference) = nominal_reference();
    let small = image::GrayImage::new(640, 480);
    let error = DriftCheck::new(&calib, &reference)
        .check(&small, calib.camera.id())
        .unwrap_err();
    assert!(error.to_string().contains("640x480"), "{error}");
    assert!(take_reference(&calib, &small, SystemTime::UNIX_EPOCH).is_err());
}

#[test]
fn a_reference_needs_the_platform_in_view() {
    let calib = Calibration::nominal().unwrap();
    let dark = image::GrayImage::new(calib.camera.image_width, calib.camera.image_height);
    let error = take_reference(&calib, &dark, SystemTime::UNIX_EPOCH).unwrap_err();
    assert_eq!(error, DriftError::TooFewPatches { found: 0 });
}

/// A calibration folder of its own holding the nominal files (tests run in parallel).
fn scratch_calib_dir(name: &str) -> tempfile::TempDir {
    let scratch = tempfile::Builder::new().prefix(name).tempdir().unwrap();
    let dir = scratch.path();
    let nominal = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("calib");
    for file in ["camera.json", "site.json"] {
        std::fs::copy(nominal.join(file), dir.join(file)).unwrap();
    }
    scratch
}

#[test]
fn a_saved_reference_loads_back_with_its_calibration() {
    let (_, reference) = nominal_reference();
    let scratch = scratch_calib_dir("roundtrip");
    let dir = scratch.path();
    reference.save(dir, SystemTime::UNIX_EPOCH).unwrap();
    let loaded = Calibration::load(dir).unwrap();
    assert_eq!(loaded.drift_reference.as_deref(), Some(&reference));
    // Saving again keeps the first pair as backups.
    reference.save(dir, SystemTime::UNIX_EPOCH).unwrap();
    assert!(dir.join("reference.json.19700101-000000.bak").exists());
    assert!(dir.join("reference.png.19700101-000000.bak").exists());
}

/// A change to a reference file's JSON.
type Edit = fn(&mut serde_json::Value);

#[test]
fn a_reference_file_with_a_bad_field_is_refused_naming_the_file_and_field() {
    let (_, reference) = nominal_reference();
    let scratch = scratch_calib_dir("bad-fields");
    let dir = scratch.path();
    reference.save(dir, SystemTime::UNIX_EPOCH).unwrap();
    let path = dir.join(crate::calib::REFERENCE_JSON);
    let good: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let edits: [(&str, Edit); 4] = [
        ("patches", |v| {
            v["patches"][0]["centre_px"] = serde_json::json!([5000, 10])
        }),
        ("patch_side_px", |v| {
            v["patch_side_px"] = serde_json::json!(40)
        }),
        ("calibration_id", |v| {
            v["calibration_id"] = serde_json::json!("not hex")
        }),
        ("image", |v| {
            v["image"] = serde_json::json!("../elsewhere.png")
        }),
    ];
    for (field, edit) in edits {
        let mut bad = good.clone();
        edit(&mut bad);
        std::fs::write(&path, bad.to_string()).unwrap();
        let message = Calibration::load(dir).unwrap_err().to_string();
        assert!(
            message.contains("reference.json") && message.contains(&format!("`{field}`")),
            "{field}: {message}"
        );
    }
    std::fs::write(&path, good.to_string()).unwrap();
    std::fs::write(dir.join(crate::calib::REFERENCE_PNG), "not a png").unwrap();
    let message = Calibration::load(dir).unwrap_err().to_string();
    assert!(
        message.contains("`image`") && message.contains("reference.png"),
        "{message}"
    );
}

#[test]
fn fixed_parts_from_the_site_file_are_checked_and_default_to_the_platform() {
    let scratch = scratch_calib_dir("fixed-parts");
    let dir = scratch.path();
    let site_path = dir.join("site.json");
    let mut site: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&site_path).unwrap()).unwrap();
    site.as_object_mut().unwrap().remove("fixed_parts");
    std::fs::write(&site_path, site.to_string()).unwrap();
    let loaded = Calibration::load(dir).unwrap();
    assert_eq!(
        loaded.site.fixed_parts,
        vec![crate::calib::FixedPart::nominal_platform()]
    );
    site["fixed_parts"] =
        serde_json::json!([{"name": "step", "z_m": 0.2, "corners_m": [[0, 0], [1, 0]]}]);
    std::fs::write(&site_path, site.to_string()).unwrap();
    let message = Calibration::load(dir).unwrap_err().to_string();
    assert!(
        message.contains("`fixed_parts`") && message.contains("corners"),
        "{message}"
    );
}

#[test]
fn a_sensor_with_one_percent_of_its_pixels_stuck_white_is_checked_in_any_light() {
    // Before, the knocked camera read as steady at 5 kLux, all 12 patches agreeing on no
    // displacement; with the stuck pixels repaired but kept in the reference, 5 of 9 did.
    let calib = Calibration::nominal().unwrap();
    let stuck = |scene: Scene| Scene {
        stuck_pixels: 0.01,
        ..scene
    };
    let frame = Renderer::new(&calib)
        .render(&stuck(Scene::chair_at(calib.site.handoff_pose, 30.0, 1)))
        .unwrap();
    let reference = take_reference(&calib, &frame, SystemTime::UNIX_EPOCH).unwrap();
    let check = DriftCheck::new(&calib, &reference);
    let moved = bumped(&calib, CameraBump::degrees(1.0, 0.0));
    for (index, lux_klux) in [5.0, 20.0, 95.0].into_iter().enumerate() {
        let scene = stuck(Scene::chair_at(
            Pose::new(-1.6, 0.2, 0.3),
            lux_klux,
            7 + index as u64,
        ));
        for (camera, expected) in [
            (&calib, DriftVerdict::Steady),
            (&moved, DriftVerdict::Drifted),
        ] {
            let frame = Renderer::new(camera).render(&scene).unwrap();
            let report = check.check(&frame, calib.camera.id()).unwrap();
            assert_eq!(report.verdict, expected, "{lux_klux} kLux: {report:?}");
        }
    }
}
