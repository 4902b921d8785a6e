//! The camera's pose from marked points (the paper's Fig. 8) on the nominal site: a wrongly
//! marked point found and left out, the pose equal to the maximum-likelihood pose over the
//! others, exact without noise, the Fig. 8 errors as computed by hand, and
//! `atrs calibrate extrinsics` as scripts call it.
// Test code: a broken set-up should panic with its message.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use atrs::calib::{Calibration, CameraCalib};
use atrs::calibrate::{Intrinsics, MarkedPoint, solve_extrinsics};
use atrs::camera::CameraModel;
use nalgebra::{DMatrix, DVector, Matrix3, Rotation3, Vector2, Vector3};
use rand::{Rng, SeedableRng, rngs::SmallRng};
use rand_distr::{Distribution, Normal};
use std::process::Command;

fn nominal() -> CameraCalib {
    Calibration::nominal().unwrap().camera
}

/// `count` landmarks about the handoff site and the platform, on the ground and 5-12 cm above
/// it (platform corners, a kerb), all in view; marked with `noise_px` of pixel noise, the third
/// one `wrong_px` off.
fn marked(count: usize, noise_px: f64, wrong_px: f64, seed: u64) -> Vec<MarkedPoint> {
    let camera = CameraModel::new(&nominal());
    let mut rng = SmallRng::seed_from_u64(seed);
    let noise = Normal::new(0.0, noise_px.max(1e-300)).unwrap();
    let mut points = Vec::new();
    while points.len() < count {
        let height = [0.0, 0.0, 0.05, 0.12][points.len() % 4];
        let world = [
            rng.random_range(-2.4..0.4),
            rng.random_range(-0.7..0.7),
            height,
        ];
        let Some(pixel) = camera
            .project(Vector3::from(world))
            .filter(|p| camera.contains(*p))
        else {
            continue;
        };
        let mut pixel = [
            pixel[0] + noise.sample(&mut rng),
            pixel[1] + noise.sample(&mut rng),
        ];
        if points.len() == 2 {
            pixel[0] += wrong_px * 0.6;
            pixel[1] += wrong_px * 0.8;
        }
        points.push(MarkedPoint {
            world_m: world,
            pixel,
        });
    }
    points
}

/// The maximum-likelihood pose over `points` by plain Gauss-Newton with numeric derivatives,
/// started from the true pose: the reference the solver must reach.
fn maximum_likelihood(points: &[MarkedPoint]) -> (Matrix3<f64>, Vector3<f64>) {
    let truth = nominal();
    let lens = Intrinsics::of_camera(&truth);
    let residuals = |x: &DVector<f64>| {
        let rotation = Rotation3::new(Vector3::new(x[0], x[1], x[2]));
        let t = Vector3::new(x[3], x[4], x[5]);
        DVector::from_iterator(
            2 * points.len(),
            points.iter().flat_map(|p| {
                let q = lens
                    .project(&(rotation * Vector3::from(p.world_m) + t))
                    .unwrap();
                [q.x - p.pixel[0], q.y - p.pixel[1]]
            }),
        )
    };
    let start = Rotation3::from_matrix(&truth.camera_from_world_rotation).scaled_axis();
    let t = truth.camera_from_world_translation;
    let mut x = DVector::from_vec(vec![start.x, start.y, start.z, t.x, t.y, t.z]);
    for _ in 0..20 {
        let r = residuals(&x);
        let mut jacobian = DMatrix::zeros(r.len(), 6);
        for k in 0..6 {
            let mut step = x.clone();
            step[k] += 1e-7;
            jacobian.set_column(k, &((residuals(&step) - &r) / 1e-7));
        }
        let update =
            (jacobian.transpose() * &jacobian).try_inverse().unwrap() * jacobian.transpose() * r;
        x -= update;
    }
    let rotation = Rotation3::new(Vector3::new(x[0], x[1], x[2]));
    (*rotation.matrix(), Vector3::new(x[3], x[4], x[5]))
}

fn rotation_difference_deg(a: &Matrix3<f64>, b: &Matrix3<f64>) -> f64 {
    Rotation3::from_matrix(&(a * b.transpose()))
        .angle()
        .to_degrees()
}

#[test]
fn a_wrongly_marked_point_is_left_out_and_the_pose_is_the_maximum_likelihood_one() {
    let lens = Intrinsics::of_camera(&nominal());
    for (count, seed) in [(8, 1), (12, 2), (20, 3)] {
        let points = marked(count, 0.3, 30.0, seed);
        let solution = solve_extrinsics(&lens, &points).unwrap();
        let outliers: Vec<usize> = (0..count).filter(|&k| solution.points[k].outlier).collect();
        assert_eq!(outliers, vec![2], "{count} points");
        assert_eq!(solution.inliers, count - 1);
        let others: Vec<MarkedPoint> = points
            .iter()
            .enumerate()
            .filter(|(k, _)| *k != 2)
            .map(|(_, p)| *p)
            .collect();
        let (rotation, translation) = maximum_likelihood(&others);
        let centre = -rotation.transpose() * translation;
        let offset_mm = 1000.0 * (solution.camera_position_m - centre).norm();
        let angle_deg = rotation_difference_deg(&solution.rotation, &rotation);
        assert!(
            offset_mm < 0.5,
            "{count} points: camera {offset_mm:.3} mm from the ML pose"
        );
        assert!(
            angle_deg < 0.005,
            "{count} points: {angle_deg:.5} deg from the ML pose"
        );
    }
}

#[test]
fn without_noise_the_pose_is_exact() {
    let truth = nominal();
    let lens = Intrinsics::of_camera(&truth);
    let solution = solve_extrinsics(&lens, &marked(10, 0.0, 0.0, 4)).unwrap();
    assert!(solution.rms_px < 1e-6, "RMS {}", solution.rms_px);
    assert!((solution.translation - truth.camera_from_world_translation).norm() < 1e-6);
    assert!(rotation_difference_deg(&solution.rotation, &truth.camera_from_world_rotation) < 1e-6);
    assert!(solution.points.iter().all(|p| !p.outlier));
}

#[test]
fn the_fig8_errors_are_the_ones_computed_by_hand() {
    let lens = Intrinsics::of_camera(&nominal());
    let points = marked(12, 0.8, 0.0, 5);
    let solution = solve_extrinsics(&lens, &points).unwrap();
    let camera = CameraModel::new(&lens.with_pose(solution.rotation, solution.translation));
    let centre = solution.camera_position_m;
    for (point, report) in points.iter().zip(&solution.points) {
        // Reprojection: the world point through the solved pose and the lens.
        let projected = lens
            .project(&(solution.rotation * Vector3::from(point.world_m) + solution.translation))
            .unwrap();
        assert!((Vector2::from(report.reprojected) - projected).norm() < 1e-9);
        assert!((report.error_px - (projected - Vector2::from(point.pixel)).norm()).abs() < 1e-9);
        // Millimetres: the marked pixel's ray, undistorted by hand, met with the point's plane.
        let distorted = Vector2::new(
            (point.pixel[0] - lens.cx) / lens.fx,
            (point.pixel[1] - lens.cy) / lens.fy,
        );
        let normalised = camera.undistort(distorted);
        let ray = solution.rotation.transpose() * Vector3::new(normalised.x, normalised.y, 1.0);
        let hit = centre + ray * ((point.world_m[2] - centre.z) / ray.z);
        let by_hand_mm = 1000.0 * (hit.x - point.world_m[0]).hypot(hit.y - point.world_m[1]);
        assert!(
            (report.error_mm.unwrap() - by_hand_mm).abs() < 1e-6,
            "{} vs {by_hand_mm}",
            report.error_mm.unwrap()
        );
    }
}

#[test]
fn atrs_calibrate_extrinsics_prints_the_contract_json_and_writes_the_pose() {
    let scratch = tempfile::tempdir().unwrap();
    let dir = scratch.path();
    std::fs::copy(
        concat!(env!("CARGO_MANIFEST_DIR"), "/calib/camera.json"),
        dir.join("camera.json"),
    )
    .unwrap();
    let points = marked(10, 0.3, 30.0, 6);
    let file = serde_json::json!({"points": points.iter().map(|p| serde_json::json!({"world_m": p.world_m, "pixel": p.pixel})).collect::<Vec<_>>()});
    let points_path = dir.join("points.json");
    std::fs::write(&points_path, file.to_string()).unwrap();
    let output = Command::new(env!("CARGO_BIN_EXE_atrs"))
        .args(["calibrate", "extrinsics", "--json", "--write", "--calib"])
        .arg(dir)
        .arg("--points")
        .arg(&points_path)
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let document: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    assert_eq!(document["inliers"], 9);
    assert_eq!(document["points"][2]["outlier"], true);
    assert_eq!(document["points"][0]["outlier"], false);
    assert!(document["points"][2]["error_px"].as_f64().unwrap() > 20.0);
    assert!(document["rms_px"].as_f64().unwrap() < 1.0);
    let position: Vec<f64> = serde_json::from_value(document["camera_position_m"].clone()).unwrap();
    let truth = CameraModel::new(&nominal()).centre_in_world();
    assert!((Vector3::from_vec(position) - truth).norm() < 0.01);
    let written = CameraCalib::load(&dir.join("camera.json")).unwrap();
    let rotation: Vec<Vec<f64>> =
        serde_json::from_value(document["world_to_camera"]["rotation"].clone()).unwrap();
    assert!((written.camera_from_world_rotation[(1, 2)] - rotation[1][2]).abs() < 1e-12);
    // A file with a bad value is refused, naming the file and the field.
    std::fs::write(
        &points_path,
        r#"{"points": [{"world_m": [0, 0, 0], "pixel": [1, "x"]}]}"#,
    )
    .unwrap();
    let output = Command::new(env!("CARGO_BIN_EXE_atrs"))
        .args(["calibrate", "extrinsics", "--calib"])
        .arg(dir)
        .arg("--points")
        .arg(&points_path)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success());
    assert!(stderr.contains("points.json"), "{stderr}");
}
