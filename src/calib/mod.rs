//! Calibration files (CONTRACT.md): `camera.json` (intrinsics, OpenCV distortion, world-to-camera
//! extrinsics) and `site.json` (fiducial design and placement, handoff and dock tolerances).
//!
//! Files are parsed into raw serde structs and then validated field by field, so that every error
//! names the file and the field and no malformed calibration ever reaches the vision code.

mod checker;
mod fixed_parts;
mod landmarks;
mod reference;
mod sanity;
mod template_file;
mod write;

pub(crate) use checker::Checker;
pub use fixed_parts::FixedPart;
pub use landmarks::Landmark;
pub use reference::{DriftReference, REFERENCE_JSON, REFERENCE_PNG, ReferencePatch};
pub use sanity::check_geometry;
pub use template_file::{CompositeTemplate, TEMPLATE_JSON, TemplateImage};
pub use write::{camera_json, replace_with_backup, timestamp};

use crate::geometry::Pose;
use nalgebra::{Matrix3, Vector3};
use serde::Deserialize;
use std::io::Read;
use std::path::{Path, PathBuf};

/// How far `R R^T` may be from the identity, element-wise, for a rotation to be accepted.
const ROTATION_ORTHONORMALITY_TOLERANCE: f64 = 1e-6;
/// Calibration and hardware files are small; a larger one is not one of them, bytes.
pub const MAX_FILE_BYTES: u64 = 1 << 20;

/// The documented range of every calibration value (README, "Calibration files"). They bound
/// the work sized from the calibration, the virtual views' tables above all, to well under a
/// gigabyte, and they refuse values no real site has.
pub mod limits {
    /// Image width and height, pixels (a 4K sensor fits).
    pub const IMAGE_SIDE_PX: std::ops::RangeInclusive<u32> = 16..=4096;
    /// Focal lengths, pixels.
    pub const FOCAL_PX: std::ops::RangeInclusive<f64> = 10.0..=100_000.0;
    /// Each distortion coefficient, in absolute value.
    pub const DISTORTION_TERM: f64 = 100.0;
    /// Distance of the world origin from the camera, metres.
    pub const CAMERA_DISTANCE_M: f64 = 20.0;
    /// Height of the fiducial plane, metres.
    pub const FIDUCIAL_HEIGHT_M: std::ops::RangeInclusive<f64> = 0.05..=2.5;
    /// Distance of a fiducial from the chair's axle centre, metres (a chair, not a bus).
    pub const FIDUCIAL_REACH_M: f64 = 1.0;
    /// Ring radii, metres.
    pub const RING_RADIUS_M: std::ops::RangeInclusive<f64> = 0.003..=0.15;
    /// Printed rings at most.
    pub const RINGS: usize = 16;
    /// Distance of the handoff pose from the dock, metres.
    pub const HANDOFF_DISTANCE_M: f64 = 5.0;
    /// Half-widths of the handoff box in x and y, metres.
    pub const HANDOFF_HALF_WIDTH_M: f64 = 1.0;
    /// Lateral dock tolerance, metres.
    pub const DOCK_TOLERANCE_Y_M: f64 = 0.5;
}

/// Errors from reading or validating a calibration file. Each says its cause in its own text
/// (and so has no `source()`), so that an error chain says it once.
#[derive(Debug, thiserror::Error)]
pub enum CalibError {
    /// The file could not be read at all (missing, permissions, too large).
    #[error("cannot read {}: {cause}", path.display())]
    Read {
        path: PathBuf,
        cause: std::io::Error,
    },
    /// The file is not valid JSON or lacks a field or has one of the wrong type.
    #[error("{}: {cause}", path.display())]
    Parse {
        path: PathBuf,
        cause: serde_json::Error,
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
    /// Points of known world position for the extrinsic calibration (may be none).
    pub landmarks: Vec<Landmark>,
    /// Surfaces fixed to the vehicle, for the drift check (the nominal platform if unlisted).
    pub fixed_parts: Vec<FixedPart>,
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

    /// A short id of the site's values, for telling studies on different sites apart (a
    /// study's shards): the CRC-32 of their debug text, in which every float is written in full
    /// (Rust prints the shortest text that reads back as the same float).
    pub fn id(&self) -> u32 {
        crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC).checksum(format!("{self:?}").as_bytes())
    }
}

/// The files of a calibration directory.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    pub camera: CameraCalib,
    pub site: SiteCalib,
    /// The drift check's reference view, when the folder has one (`atrs calibrate reference`).
    pub drift_reference: Option<std::sync::Arc<DriftReference>>,
    /// The composite template, when the folder has one (`atrs template build`).
    pub template: Option<std::sync::Arc<CompositeTemplate>>,
}

impl Calibration {
    /// Loads and validates `DIR/camera.json` and `DIR/site.json`, each on its own and then
    /// together: the camera must see the handoff area and the dock from above, with rings of a
    /// size it can resolve ([`sanity`]).
    pub fn load(dir: &Path) -> Result<Self, CalibError> {
        let camera_path = dir.join("camera.json");
        let camera = CameraCalib::load(&camera_path)?;
        let site = SiteCalib::load(&dir.join("site.json"))?;
        let size_px = [camera.image_width, camera.image_height];
        let mut calib = check_geometry(camera, site, &camera_path)?;
        calib.drift_reference = DriftReference::load(dir, size_px)?.map(std::sync::Arc::new);
        calib.template = CompositeTemplate::load(dir)?.map(std::sync::Arc::new);
        Ok(calib)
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
    #[serde(default)]
    landmarks: Vec<landmarks::RawLandmark>,
    #[serde(default)]
    fixed_parts: Option<Vec<fixed_parts::RawFixedPart>>,
}

/// Reads a file of at most `max_bytes` (a device or a huge file is refused, not read on).
pub fn read_limited(path: &Path, max_bytes: u64) -> std::io::Result<Vec<u8>> {
    let file = std::fs::File::open(path)?;
    let mut bytes = Vec::new();
    file.take(max_bytes + 1).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > max_bytes {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("larger than {max_bytes} bytes"),
        ));
    }
    Ok(bytes)
}

/// The bytes of a calibration or hardware file (at most [`MAX_FILE_BYTES`]).
fn read_file(path: &Path) -> Result<Vec<u8>, CalibError> {
    read_limited(path, MAX_FILE_BYTES).map_err(|cause| CalibError::Read {
        path: path.to_path_buf(),
        cause,
    })
}

pub(crate) fn read_json<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<T, CalibError> {
    parse_json(path, &read_file(path)?)
}

/// Parses JSON read from `path` (named in the error).
pub(crate) fn parse_json<T: for<'de> Deserialize<'de>>(
    path: &Path,
    bytes: &[u8],
) -> Result<T, CalibError> {
    serde_json::from_slice(bytes).map_err(|cause| CalibError::Parse {
        path: path.to_path_buf(),
        cause,
    })
}

impl CameraCalib {
    /// Loads and validates a `camera.json`.
    pub fn load(path: &Path) -> Result<Self, CalibError> {
        Self::parse(path, &read_file(path)?)
    }

    /// Parses and validates the bytes of a `camera.json` read from `path` (named in errors).
    pub fn parse(path: &Path, bytes: &[u8]) -> Result<Self, CalibError> {
        let raw: RawCamera = parse_json(path, bytes)?;
        let check = Checker { path };
        for (field, side) in [
            ("image_width", raw.image_width),
            ("image_height", raw.image_height),
        ] {
            if !limits::IMAGE_SIDE_PX.contains(&side) {
                let (low, high) = (limits::IMAGE_SIDE_PX.start(), limits::IMAGE_SIDE_PX.end());
                return Err(check.fail(field, format!("is {side} px, outside {low} to {high}")));
            }
        }
        check.within("fx", raw.fx, limits::FOCAL_PX)?;
        check.within("fy", raw.fy, limits::FOCAL_PX)?;
        // The principal point lies on the sensor (OpenCV's pixel-centre convention).
        check.within("cx", raw.cx, -0.5..=f64::from(raw.image_width) - 0.5)?;
        check.within("cy", raw.cy, -0.5..=f64::from(raw.image_height) - 0.5)?;
        let dist = check.array::<5>("dist", &raw.dist)?;
        if let Some(term) = dist.iter().find(|k| k.abs() > limits::DISTORTION_TERM) {
            return Err(check.fail(
                "dist",
                format!("holds {term}, beyond +-{}", limits::DISTORTION_TERM),
            ));
        }
        let rotation = parse_rotation(&check, &raw.world_to_camera.rotation)?;
        let translation = check.array::<3>(
            "world_to_camera.translation",
            &raw.world_to_camera.translation,
        )?;
        let distance_m = Vector3::from(translation).norm();
        if distance_m > limits::CAMERA_DISTANCE_M {
            return Err(check.fail(
                "world_to_camera.translation",
                format!(
                    "puts the world origin {distance_m:.1} m from the camera (at most {} m)",
                    limits::CAMERA_DISTANCE_M
                ),
            ));
        }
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
        Self::parse(path, &read_file(path)?)
    }

    /// Parses and validates the bytes of a `site.json` read from `path` (named in errors).
    pub fn parse(path: &Path, bytes: &[u8]) -> Result<Self, CalibError> {
        let raw: RawSite = parse_json(path, bytes)?;
        let check = Checker { path };
        check.within(
            "fiducial_height_m",
            raw.fiducial_height_m,
            limits::FIDUCIAL_HEIGHT_M,
        )?;
        check_rings(&check, &raw.fiducial_rings)?;
        let fiducials = parse_fiducials(&check, &raw.fiducials_chair_m)?;
        let outer_radius_m = raw.fiducial_rings[0].radius_m;
        let [a, b] = fiducials;
        if (a[0] - b[0]).hypot(a[1] - b[1]) < 2.0 * outer_radius_m {
            return Err(check.fail("fiducials_chair_m", "the two fiducials overlap"));
        }
        let [hx, hy, ht] = check.array::<3>("handoff_pose", &raw.handoff_pose)?;
        if hx.hypot(hy) > limits::HANDOFF_DISTANCE_M {
            return Err(check.fail(
                "handoff_pose",
                format!(
                    "is {:.1} m from the dock (at most {} m)",
                    hx.hypot(hy),
                    limits::HANDOFF_DISTANCE_M
                ),
            ));
        }
        check.within(
            "handoff_pose",
            ht,
            -std::f64::consts::PI..=std::f64::consts::PI,
        )?;
        let tolerance = check.array::<3>("handoff_tolerance", &raw.handoff_tolerance)?;
        let half_width = 0.0..=limits::HANDOFF_HALF_WIDTH_M;
        check.within("handoff_tolerance", tolerance[0], half_width.clone())?;
        check.within("handoff_tolerance", tolerance[1], half_width)?;
        check.within(
            "handoff_tolerance",
            tolerance[2],
            0.0..=std::f64::consts::PI,
        )?;
        check.within(
            "dock_tolerance.y_m",
            raw.dock_tolerance.y_m,
            f64::MIN_POSITIVE..=limits::DOCK_TOLERANCE_Y_M,
        )?;
        check.within(
            "dock_tolerance.theta_rad",
            raw.dock_tolerance.theta_rad,
            f64::MIN_POSITIVE..=std::f64::consts::FRAC_PI_2,
        )?;
        let landmarks = landmarks::parse_landmarks(&check, raw.landmarks)?;
        let fixed_parts = fixed_parts::parse_fixed_parts(&check, raw.fixed_parts)?;
        Ok(Self {
            landmarks,
            fixed_parts,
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
    if let Some(far) = [first, second]
        .iter()
        .find(|p| p[0].hypot(p[1]) > limits::FIDUCIAL_REACH_M)
    {
        return Err(check.fail(
            FIELD,
            format!(
                "puts a fiducial {:.2} m from the axle centre (at most {} m)",
                far[0].hypot(far[1]),
                limits::FIDUCIAL_REACH_M
            ),
        ));
    }
    Ok([first, second])
}

fn check_rings(check: &Checker, rings: &[Ring]) -> Result<(), CalibError> {
    const FIELD: &str = "fiducial_rings";
    if rings.is_empty() || rings.len() > limits::RINGS {
        return Err(check.fail(
            FIELD,
            format!(
                "must hold 1 to {} rings, got {}",
                limits::RINGS,
                rings.len()
            ),
        ));
    }
    for ring in rings {
        check.within(FIELD, ring.radius_m, limits::RING_RADIUS_M)?;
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
mod tests;
