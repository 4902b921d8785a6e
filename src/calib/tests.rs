//! Tests of calibration loading: every field checked, every error naming the file and field.
use super::*;

/// `text` in a file whose name ends in `name`, removed when the returned path is dropped.
fn write_temp(name: &str, text: &str) -> tempfile::TempPath {
    let file = tempfile::Builder::new().suffix(name).tempfile().unwrap();
    std::fs::write(file.path(), text).unwrap();
    file.into_temp_path()
}

fn nominal_camera_text() -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("calib/camera.json"))
        .unwrap()
}

#[test]
fn nominal_calibration_matches_the_specified_camera_placement() {
    let calib = Calibration::nominal().unwrap();
    let cam = &calib.camera;
    let centre = -cam.camera_from_world_rotation.transpose() * cam.camera_from_world_translation;
    assert!((centre - Vector3::new(0.6, 0.0, 1.83)).norm() < 1e-9);
    let optical_axis = cam.camera_from_world_rotation.row(2).transpose();
    let pitch_from_down = optical_axis.dot(&Vector3::new(0.0, 0.0, -1.0)).acos();
    assert!((pitch_from_down.to_degrees() - 50.0).abs() < 1e-6);
    assert!(optical_axis.x < 0.0, "the camera looks towards -x");
    let image_right = cam.camera_from_world_rotation.row(0).transpose();
    assert!((image_right - Vector3::new(0.0, 1.0, 0.0)).norm() < 1e-9);
    assert_eq!(calib.site.handoff_pose, Pose::new(-1.8, 0.0, 0.0));
}

#[test]
fn a_non_orthonormal_rotation_is_rejected_naming_the_field() {
    let text = nominal_camera_text().replacen("0.642787609687", "0.9", 1);
    let err = CameraCalib::load(&write_temp("camera.json", &text)).unwrap_err();
    let message = err.to_string();
    assert!(message.contains("world_to_camera.rotation"), "{message}");
    assert!(message.contains("camera.json"), "{message}");
}

#[test]
fn four_distortion_terms_are_rejected() {
    let text = nominal_camera_text()
        .replacen("-0.01\n", "\n", 1)
        .replacen("-0.0003,", "-0.0003", 1);
    let err = CameraCalib::load(&write_temp("camera4.json", &text)).unwrap_err();
    assert!(
        err.to_string().contains("`dist` must have 5 entries"),
        "{err}"
    );
}

#[test]
fn a_missing_field_is_reported_with_the_file() {
    let text = nominal_camera_text().replacen("\"fx\": 560.0,", "", 1);
    let err = CameraCalib::load(&write_temp("camera-nofx.json", &text)).unwrap_err();
    let message = err.to_string();
    assert!(message.contains("missing field `fx`") && message.contains("camera-nofx.json"));
}

#[test]
fn negative_focal_length_is_rejected() {
    let text = nominal_camera_text().replacen("\"fy\": 560.0", "\"fy\": -560.0", 1);
    let err = CameraCalib::load(&write_temp("camera-fy.json", &text)).unwrap_err();
    assert!(
        err.to_string().contains("`fy` is -560, outside its range"),
        "{err}"
    );
}

#[test]
fn rings_that_do_not_decrease_are_rejected() {
    let text = r#"{"fiducial_height_m": 0.75, "fiducials_chair_m": [[0.1, 0.3], [0.1, -0.3]],
      "fiducial_rings": [{"radius_m": 0.02, "gray": 0.0}, {"radius_m": 0.03, "gray": 0.6}],
      "handoff_pose": [-1.8, 0, 0], "handoff_tolerance": [0.5, 0.5, 0.5],
      "dock_tolerance": {"y_m": 0.04, "theta_rad": 0.26}}"#;
    let err = SiteCalib::load(&write_temp("site.json", text)).unwrap_err();
    assert!(err.to_string().contains("strictly decreasing"), "{err}");
}

#[test]
fn a_missing_file_is_a_read_error_naming_it() {
    let err = Calibration::load(Path::new("/nonexistent/calib")).unwrap_err();
    assert!(matches!(err, CalibError::Read { .. }));
    assert!(err.to_string().contains("/nonexistent/calib/camera.json"));
}

/// A calibration folder holding the nominal files with `edit` applied to their JSON.
fn calib_dir_with(
    name: &str,
    edit: impl FnOnce(&mut serde_json::Value, &mut serde_json::Value),
) -> tempfile::TempDir {
    let nominal = Path::new(env!("CARGO_MANIFEST_DIR")).join("calib");
    let read = |file: &str| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(nominal.join(file)).unwrap()).unwrap()
    };
    let (mut camera, mut site) = (read("camera.json"), read("site.json"));
    edit(&mut camera, &mut site);
    let scratch = tempfile::Builder::new().prefix(name).tempdir().unwrap();
    let dir = scratch.path();
    std::fs::write(dir.join("camera.json"), camera.to_string()).unwrap();
    std::fs::write(dir.join("site.json"), site.to_string()).unwrap();
    scratch
}

/// Loads the edited calibration and returns its error's text.
fn refusal(
    name: &str,
    edit: impl FnOnce(&mut serde_json::Value, &mut serde_json::Value),
) -> String {
    match Calibration::load(calib_dir_with(name, edit).path()) {
        Ok(_) => panic!("{name}: the calibration loaded"),
        Err(error) => error.to_string(),
    }
}

/// Sets the extrinsics to a camera at `centre` whose rotation has `rows`.
fn place_camera(camera: &mut serde_json::Value, rows: Matrix3<f64>, centre: Vector3<f64>) {
    let translation = -(rows * centre);
    camera["world_to_camera"]["rotation"] = serde_json::json!([
        [rows[(0, 0)], rows[(0, 1)], rows[(0, 2)]],
        [rows[(1, 0)], rows[(1, 1)], rows[(1, 2)]],
        [rows[(2, 0)], rows[(2, 1)], rows[(2, 2)]]
    ]);
    camera["world_to_camera"]["translation"] =
        serde_json::json!([translation.x, translation.y, translation.z]);
}

/// The nominal camera's centre in the world (CONTRACT.md's liftgate camera).
const NOMINAL_CENTRE: [f64; 3] = [0.6, 0.0, 1.83];

#[test]
fn the_nominal_calibration_passes_the_geometric_checks() {
    assert!(Calibration::load(calib_dir_with("nominal", |_, _| {}).path()).is_ok());
}

#[test]
fn a_camera_that_looks_up_is_refused_in_the_sites_terms() {
    let message = refusal("looks-up", |camera, _| {
        let up = Matrix3::new(0.0, 1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 1.0);
        place_camera(camera, up, Vector3::from(NOMINAL_CENTRE));
    });
    assert!(
        message.contains("does not see the handoff area: it looks up"),
        "{message}"
    );
    assert!(
        message.contains("camera.json") && message.contains("world_to_camera"),
        "{message}"
    );
}

#[test]
fn a_camera_turned_away_from_the_scene_is_refused() {
    let message = refusal("behind", |camera, _| {
        let nominal = Calibration::nominal()
            .unwrap()
            .camera
            .camera_from_world_rotation;
        let half_turn = Matrix3::new(-1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 1.0);
        place_camera(camera, nominal * half_turn, Vector3::from(NOMINAL_CENTRE));
    });
    assert!(
        message.contains("does not see the handoff area: it is behind the camera"),
        "{message}"
    );
}

#[test]
fn fiducials_above_the_camera_are_refused() {
    let message = refusal("above", |_, site| site["fiducial_height_m"] = 2.0.into());
    assert!(message.contains("not above the fiducials"), "{message}");
}

#[test]
fn impossible_intrinsics_are_refused_naming_the_field() {
    let message = refusal("fx", |camera, _| camera["fx"] = 1e308.into());
    assert!(
        message.contains("`fx`") && message.contains("outside its range"),
        "{message}"
    );
    let message = refusal("cx", |camera, _| camera["cx"] = 1e9.into());
    assert!(message.contains("`cx`"), "{message}");
    let message = refusal("size", |camera, _| {
        camera["image_width"] = 4_294_967_295u64.into()
    });
    assert!(
        message.contains("`image_width`") && message.contains("4294967295 px"),
        "{message}"
    );
    let message = refusal("big", |camera, _| {
        camera["image_width"] = 20000.into();
        camera["image_height"] = 20000.into();
    });
    assert!(message.contains("`image_width`"), "{message}");
}

#[test]
fn a_site_that_would_size_the_views_beyond_reason_is_refused() {
    for (name, spacing_m) in [("100m", 50.0), ("1e6m", 5e5)] {
        let message = refusal(name, |_, site| {
            site["fiducials_chair_m"] = serde_json::json!([[0.1, spacing_m], [0.1, -spacing_m]]);
        });
        assert!(message.contains("`fiducials_chair_m`"), "{message}");
    }
    let message = refusal("tolerance", |_, site| {
        site["handoff_tolerance"] = serde_json::json!([1e9, 1e9, 0.52]);
    });
    assert!(message.contains("`handoff_tolerance`"), "{message}");
    let message = refusal("rings", |_, site| {
        site["fiducial_rings"] = serde_json::json!([
            {"radius_m": 10.0, "gray": 0.0}, {"radius_m": 5.0, "gray": 1.0}
        ]);
    });
    assert!(message.contains("`fiducial_rings`"), "{message}");
}

#[test]
fn rings_too_small_for_the_camera_to_resolve_are_refused() {
    let message = refusal("tiny", |_, site| {
        site["fiducial_rings"] = serde_json::json!([
            {"radius_m": 0.004, "gray": 0.0}, {"radius_m": 0.003, "gray": 1.0}
        ]);
    });
    assert!(message.contains("px across at the handoff"), "{message}");
}

#[test]
fn a_file_that_never_ends_is_not_read_on() {
    let error = CameraCalib::load(Path::new("/dev/zero")).unwrap_err();
    assert!(error.to_string().contains("larger than"), "{error}");
}

/// `site` in a `site.json` of its own, removed when the returned path is dropped.
fn write_site(site: &serde_json::Value) -> tempfile::TempPath {
    write_temp("site.json", &site.to_string())
}

fn nominal_site() -> serde_json::Value {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("calib/site.json");
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn a_site_file_without_landmarks_stays_valid() {
    let mut site = nominal_site();
    site.as_object_mut().unwrap().remove("landmarks");
    let parsed = SiteCalib::load(&write_site(&site)).unwrap();
    assert!(parsed.landmarks.is_empty());
    assert_eq!(
        SiteCalib::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("calib/site.json"))
            .unwrap()
            .landmarks
            .len(),
        8
    );
}

#[test]
fn bad_landmarks_are_refused_naming_the_field() {
    for (change, expected) in [
        (
            serde_json::json!({"name": "", "world_m": [0.0, 0.0, 0.0]}),
            "name of 1 to 80",
        ),
        (
            serde_json::json!({"name": "a", "world_m": [0.0, 0.0]}),
            "landmarks",
        ),
        (
            serde_json::json!({"name": "a", "world_m": [99.0, 0.0, 0.0]}),
            "off the site",
        ),
        (
            serde_json::json!({"name": "a", "world_m": [0.0, 0.0, 0.0], "painted_side_m": 5.0}),
            "landmarks",
        ),
    ] {
        let mut site = nominal_site();
        site["landmarks"] = serde_json::json!([change]);
        let message = SiteCalib::load(&write_site(&site)).unwrap_err().to_string();
        assert!(
            message.contains("site.json") && message.contains(expected),
            "{message}"
        );
    }
    let mut site = nominal_site();
    site["landmarks"] = serde_json::json!([{"name": "a", "world_m": [0, 0, 0]}, {"name": "a", "world_m": [1, 0, 0]}]);
    let message = SiteCalib::load(&write_site(&site)).unwrap_err().to_string();
    assert!(message.contains("twice"), "{message}");
}
