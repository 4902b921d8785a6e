//! Calibration files (CONTRACT.md): `camera.json` (intrinsics, OpenCV distortion, world-to-camera
//! extrinsics) and `site.json` (fiducial design and placement, handoff and dock tolerances).
//!
//! Files are parsed into raw serde structs and then validated field by field, so that every error
//! names the file and the field and no malformed calibration ever reaches the vision code.

use crate::geometry::Pose;
use nalgebra::{Matrix3, Vector3};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// How far `R R^T` may be from the identity, element-wise, for a rotation to be accepted.
const ROTATION_ORTHONORMALITY_TOLERANCE: f64 = 1e-6;

/// Errors from reading or validating a calibration file.
#[derive(Debug, thiserror::Error)]
pub enum CalibError {
    /// The file could not be read at all (missing, permissions).
    #[error("cannot read {}: {source}", path.display())]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The file is not valid JSON or lacks a field or has one of the wrong type.
    #[error("{}: {source}", path.display())]
    Parse {
        path: PathBuf,
        #[source]
        source: serde_json::Error,
    },
    /// A field parsed but its value is not acceptable.
    #[error("{}: field `{field}` {problem}", path.display())]
    Invalid {
        path: PathBuf,
        field: &'static str,
        problem: String,
    },
}

/// The real camera: pinhole intrinsics, distortion `[k1, k2, p1, p2, k3]` and `Pc = R P + t`.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraCalib {
    pub image_width: u32,
    pub image_height: u32,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    pub dist: [f64; 5],
    pub camera_from_world_rotation: Matrix3<f64>,
    pub camera_from_world_translation: Vector3<f64>,
}

/// One printed ring of the fiducial: a filled disc drawn over the previous (outer) ones.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
pub struct Ring {
    pub radius_m: f64,
    pub gray: f64,
}

/// Success criterion at x = 0.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
pub struct DockTolerance {
    pub y_m: f64,
    pub theta_rad: f64,
}

/// The site: where the fiducials sit on the chair and what the handoff and dock must satisfy.
#[derive(Debug, Clone, PartialEq)]
pub struct SiteCalib {
    pub fiducial_height_m: f64,
    /// Left armrest first (CONTRACT.md).
    pub fiducials_chair_m: [[f64; 2]; 2],
    /// Outermost first, radii strictly decreasing.
    pub fiducial_rings: Vec<Ring>,
    pub handoff_pose: Pose,
    /// Half-widths of the handoff box in x (m), y (m) and theta (rad).
    pub handoff_tolerance: [f64; 3],
    pub dock_tolerance: DockTolerance,
}

impl SiteCalib {
    /// World distance between the two fiducial centres.
    pub fn fiducial_spacing_m(&self) -> f64 {
        let [a, b] = self.fiducials_chair_m;
        (a[0] - b[0]).hypot(a[1] - b[1])
    }

    /// Radius of the printed fiducial's outermost ring.
    pub fn fiducial_radius_m(&self) -> f64 {
        self.fiducial_rings[0].radius_m
    }
}

/// Both files of a calibration directory.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    pub camera: CameraCalib,
    pub site: SiteCalib,
}

impl Calibration {
    /// Loads and validates `DIR/camera.json` and `DIR/site.json`.
    pub fn load(dir: &Path) -> Result<Self, CalibError> {
        Ok(Self {
            camera: CameraCalib::load(&dir.join("camera.json"))?,
            site: SiteCalib::load(&dir.join("site.json"))?,
        })
    }

    /// The nominal calibration committed in the repository's `calib/` directory.
    pub fn nominal() -> Result<Self, CalibError> {
        Self::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("calib"))
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawExtrinsics {
    rotation: Vec<Vec<f64>>,
    translation: Vec<f64>,
}

#[derive(Deserialize)]
struct RawCamera {
    image_width: u32,
    image_height: u32,
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
    dist: Vec<f64>,
    world_to_camera: RawExtrinsics,
}

#[derive(Deserialize)]
struct RawSite {
    fiducial_height_m: f64,
    fiducials_chair_m: Vec<Vec<f64>>,
    fiducial_rings: Vec<Ring>,
    handoff_pose: Vec<f64>,
    handoff_tolerance: Vec<f64>,
    dock_tolerance: DockTolerance,
}

pub(crate) fn read_json<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<T, CalibError> {
    let text = std::fs::read_to_string(path).map_err(|source| CalibError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    serde_json::from_str(&text).map_err(|source| CalibError::Parse {
        path: path.to_path_buf(),
        source,
    })
}

/// Builds `CalibError::Invalid` for `field` of the file at `path`.
pub(crate) struct Checker<'a> {
    pub(crate) path: &'a Path,
}

impl Checker<'_> {
    pub(crate) fn fail(&self, field: &'static str, problem: impl Into<String>) -> CalibError {
        CalibError::Invalid {
            path: self.path.to_path_buf(),
            field,
            problem: problem.into(),
        }
    }

    pub(crate) fn finite(&self, field: &'static str, values: &[f64]) -> Result<(), CalibError> {
        match values.iter().all(|v| v.is_finite()) {
            true => Ok(()),
            false => Err(self.fail(field, "must hold finite numbers")),
        }
    }

    pub(crate) fn positive(&self, field: &'static str, value: f64) -> Result<(), CalibError> {
        self.finite(field, &[value])?;
        match value > 0.0 {
            true => Ok(()),
            false => Err(self.fail(field, format!("must be positive, got {value}"))),
        }
    }

    fn array<const N: usize>(
        &self,
        field: &'static str,
        values: &[f64],
    ) -> Result<[f64; N], CalibError> {
        self.finite(field, values)?;
        values.try_into().map_err(|_| {
            self.fail(
                field,
                format!("must have {N} entries, got {}", values.len()),
            )
        })
    }
}

impl CameraCalib {
    /// Loads and validates a `camera.json`.
    pub fn load(path: &Path) -> Result<Self, CalibError> {
        let raw: RawCamera = read_json(path)?;
        let check = Checker { path };
        if raw.image_width == 0 || raw.image_height == 0 {
            return Err(check.fail("image_width/image_height", "must be non-zero"));
        }
        check.positive("fx", raw.fx)?;
        check.positive("fy", raw.fy)?;
        check.finite("cx", &[raw.cx])?;
        check.finite("cy", &[raw.cy])?;
        let dist = check.array::<5>("dist", &raw.dist)?;
        let rotation = parse_rotation(&check, &raw.world_to_camera.rotation)?;
        let translation = check.array::<3>(
            "world_to_camera.translation",
            &raw.world_to_camera.translation,
        )?;
        Ok(Self {
            image_width: raw.image_width,
            image_height: raw.image_height,
            fx: raw.fx,
            fy: raw.fy,
            cx: raw.cx,
            cy: raw.cy,
            dist,
            camera_from_world_rotation: rotation,
            camera_from_world_translation: Vector3::from(translation),
        })
    }
}

fn parse_rotation(check: &Checker, rows: &[Vec<f64>]) -> Result<Matrix3<f64>, CalibError> {
    const FIELD: &str = "world_to_camera.rotation";
    if rows.len() != 3 || rows.iter().any(|r| r.len() != 3) {
        return Err(check.fail(FIELD, "must be a 3x3 array of rows"));
    }
    let flat: Vec<f64> = rows.iter().flatten().copied().collect();
    check.finite(FIELD, &flat)?;
    let rotation = Matrix3::from_row_slice(&flat);
    let defect = (rotation * rotation.transpose() - Matrix3::identity())
        .abs()
        .max();
    if defect > ROTATION_ORTHONORMALITY_TOLERANCE {
        return Err(check.fail(
            FIELD,
            format!("is not orthonormal (R R^T - I up to {defect:.2e})"),
        ));
    }
    if rotation.determinant() < 0.0 {
        return Err(check.fail(FIELD, "is a reflection (determinant -1), not a rotation"));
    }
    Ok(rotation)
}

impl SiteCalib {
    /// Loads and validates a `site.json`.
    pub fn load(path: &Path) -> Result<Self, CalibError> {
        let raw: RawSite = read_json(path)?;
        let check = Checker { path };
        check.positive("fiducial_height_m", raw.fiducial_height_m)?;
        let fiducials = parse_fiducials(&check, &raw.fiducials_chair_m)?;
        check_rings(&check, &raw.fiducial_rings)?;
        let [hx, hy, ht] = check.array::<3>("handoff_pose", &raw.handoff_pose)?;
        let tolerance = check.array::<3>("handoff_tolerance", &raw.handoff_tolerance)?;
        if tolerance.iter().any(|t| *t < 0.0) {
            return Err(check.fail("handoff_tolerance", "must be non-negative"));
        }
        check.positive("dock_tolerance.y_m", raw.dock_tolerance.y_m)?;
        check.positive("dock_tolerance.theta_rad", raw.dock_tolerance.theta_rad)?;
        Ok(Self {
            fiducial_height_m: raw.fiducial_height_m,
            fiducials_chair_m: fiducials,
            fiducial_rings: raw.fiducial_rings,
            handoff_pose: Pose::new(hx, hy, ht),
            handoff_tolerance: tolerance,
            dock_tolerance: raw.dock_tolerance,
        })
    }
}

fn parse_fiducials(check: &Checker, rows: &[Vec<f64>]) -> Result<[[f64; 2]; 2], CalibError> {
    const FIELD: &str = "fiducials_chair_m";
    if rows.len() != 2 {
        return Err(check.fail(
            FIELD,
            format!("must hold 2 (x, y) pairs, got {}", rows.len()),
        ));
    }
    let first = check.array::<2>(FIELD, &rows[0])?;
    let second = check.array::<2>(FIELD, &rows[1])?;
    if (first[0] - second[0]).hypot(first[1] - second[1]) <= 0.0 {
        return Err(check.fail(FIELD, "the two fiducials coincide"));
    }
    Ok([first, second])
}

fn check_rings(check: &Checker, rings: &[Ring]) -> Result<(), CalibError> {
    const FIELD: &str = "fiducial_rings";
    if rings.is_empty() {
        return Err(check.fail(FIELD, "is empty"));
    }
    for ring in rings {
        check.positive(FIELD, ring.radius_m)?;
        if !(0.0..=1.0).contains(&ring.gray) {
            return Err(check.fail(FIELD, format!("gray must be in [0, 1], got {}", ring.gray)));
        }
    }
    if rings.windows(2).any(|w| w[1].radius_m >= w[0].radius_m) {
        return Err(check.fail(FIELD, "radii must be strictly decreasing (outermost first)"));
    }
    let grays_differ = rings.iter().any(|r| r.gray != rings[0].gray);
    if !grays_differ {
        return Err(check.fail(FIELD, "all rings have the same gray: nothing to match"));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write_temp(name: &str, text: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("atrs-calib-{}-{name}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        path
    }

    fn nominal_camera_text() -> String {
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("calib/camera.json"))
            .unwrap()
    }

    #[test]
    fn nominal_calibration_matches_the_specified_camera_placement() {
        let calib = Calibration::nominal().unwrap();
        let cam = &calib.camera;
        let centre =
            -cam.camera_from_world_rotation.transpose() * cam.camera_from_world_translation;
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
        assert!(err.to_string().contains("`fy` must be positive"), "{err}");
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
}
