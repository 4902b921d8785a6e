//! Geometric sanity of a calibration as a whole: each file can be valid on its own and the two
//! together still describe no site the vision can work in (a camera that looks up, sits below
//! the armrests or behind the scene, or sees the rings as a pixel). Such a calibration is
//! refused at load with what is wrong in the site's terms, instead of loading and then reporting
//! "no fiducial candidate", which would send a technician looking in the wrong place.

use super::{CalibError, Calibration, CameraCalib, Checker, SiteCalib};
use crate::camera::CameraModel;
use crate::geometry::Pose;
use nalgebra::Vector3;
use std::path::Path;

/// The camera must sit at least this far above the fiducial plane to look down on it, metres.
const MIN_HEIGHT_ABOVE_FIDUCIALS_M: f64 = 0.1;
/// The outer ring must span at least this many pixels across, at the handoff, for the NID
/// templates to have a shape to match (the nominal site: about 8 px).
const MIN_RING_DIAMETER_PX: f64 = 3.0;
/// The field named when the camera's placement is what is wrong.
const EXTRINSICS: &str = "world_to_camera";

/// The calibration of `camera` and `site`, once the camera is seen to look down on the
/// fiducials and to see them at the handoff pose and at the dock, with rings large enough to
/// match. Errors name `camera_path`.
pub fn check_geometry(
    camera: CameraCalib,
    site: SiteCalib,
    camera_path: &Path,
) -> Result<Calibration, CalibError> {
    let calib = Calibration {
        camera,
        site,
        drift_reference: None,
        template: None,
    };
    check_calibration(&calib, camera_path)?;
    Ok(calib)
}

fn check_calibration(calib: &Calibration, camera_path: &Path) -> Result<(), CalibError> {
    let check = Checker { path: camera_path };
    let camera = CameraModel::new(&calib.camera);
    let site = &calib.site;
    let height_m = camera.centre_in_world().z;
    if height_m < site.fiducial_height_m + MIN_HEIGHT_ABOVE_FIDUCIALS_M {
        return Err(check.fail(
            EXTRINSICS,
            format!(
                "puts the camera {height_m:.2} m high, not above the fiducials ({:.2} m in \
                 site.json): it must look down on them",
                site.fiducial_height_m
            ),
        ));
    }
    // The optical axis in the world is the third row of the rotation.
    let looks_up = calib.camera.camera_from_world_rotation[(2, 2)] >= 0.0;
    for (place, pose) in [
        ("the handoff area", site.handoff_pose),
        ("the dock", Pose::default()),
    ] {
        for fiducial in site.fiducials_chair_m {
            let [x, y] = pose.world_from_chair(fiducial);
            let point = Vector3::new(x, y, site.fiducial_height_m);
            seen(&check, &camera, looks_up, point, place)?;
        }
    }
    check_ring_size(calib, &check, &camera)
}

/// Fails unless the camera sees `point` inside its image.
fn seen(
    check: &Checker,
    camera: &CameraModel,
    camera_looks_up: bool,
    point: Vector3<f64>,
    place: &str,
) -> Result<[f64; 2], CalibError> {
    let Some(pixel) = camera.project(point) else {
        let why = if camera_looks_up {
            "it looks up"
        } else {
            "it is behind the camera"
        };
        return Err(check.fail(
            EXTRINSICS,
            format!("gives a camera that does not see {place}: {why}"),
        ));
    };
    if !camera.contains(pixel) || !pixel.iter().all(|v| v.is_finite()) {
        return Err(check.fail(
            EXTRINSICS,
            format!(
                "gives a camera that does not see {place}: a fiducial there falls at pixel \
                 ({:.0}, {:.0}), outside the {} x {} image",
                pixel[0], pixel[1], camera.width_px, camera.height_px
            ),
        ));
    }
    Ok(pixel)
}

/// The outer ring's diameter in pixels at the handoff pose must reach [`MIN_RING_DIAMETER_PX`].
fn check_ring_size(
    calib: &Calibration,
    check: &Checker,
    camera: &CameraModel,
) -> Result<(), CalibError> {
    let site = &calib.site;
    let [x, y] = site
        .handoff_pose
        .world_from_chair(site.fiducials_chair_m[0]);
    let radius_m = site.fiducial_radius_m();
    let centre = Vector3::new(x, y, site.fiducial_height_m);
    let across = [Vector3::x(), Vector3::y()].map(|axis| {
        let a = camera.project(centre - axis * radius_m);
        let b = camera.project(centre + axis * radius_m);
        match (a, b) {
            (Some(a), Some(b)) => (a[0] - b[0]).hypot(a[1] - b[1]),
            _ => 0.0,
        }
    });
    let diameter_px = across[0].min(across[1]);
    if diameter_px < MIN_RING_DIAMETER_PX {
        return Err(check.fail(
            "fx/fy",
            format!(
                "make the fiducial's outer ring (radius {radius_m} m in site.json) only \
                 {diameter_px:.1} px across at the handoff: at least {MIN_RING_DIAMETER_PX} px \
                 are needed"
            ),
        ));
    }
    Ok(())
}
