//! The site's painted marks as the localiser sees them: where each appears on the fiducial
//! plane, so that a candidate there is not taken for a fiducial.

use crate::calib::SiteCalib;
use crate::camera::CameraModel;
use nalgebra::Vector3;

/// Where the site's painted marks (`landmarks` with a `painted_side_m`, on the ground) appear
/// on the fiducial plane, seen from `camera`, with the radius of each one's corners there. A
/// mark is no fiducial, but through a blurred or dim view its square can score, be modulated
/// and stand out like one (measured: a 10 cm mark at 0.73-0.78, 6.6-7.2 times the scene's
/// contrast), and its candidate would then read as a fiducial seen whose partner is covered.
/// The mark's centre and a corner are projected into the image and back onto the plane
/// (`CameraModel::project`, `CameraModel::pixel_to_plane`): the camera sees them there.
pub(super) fn painted_marks_on_plane(
    site: &SiteCalib,
    camera: &CameraModel,
) -> Vec<([f64; 2], f64)> {
    let on_plane = |point_m: [f64; 3]| {
        let pixel = camera.project(Vector3::from(point_m))?;
        camera.pixel_to_plane(pixel, site.fiducial_height_m)
    };
    site.landmarks
        .iter()
        .filter_map(|mark| {
            let half_side_m = 0.5 * mark.painted_side_m?;
            let [x, y, z] = mark.world_m;
            let centre = on_plane(mark.world_m)?;
            let corner = on_plane([x + half_side_m, y + half_side_m, z])?;
            Some((centre, (corner[0] - centre[0]).hypot(corner[1] - centre[1])))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calib::Calibration;

    #[test]
    fn the_far_right_mark_appears_where_the_localiser_matched_it_on_an_empty_site() {
        let calib = Calibration::nominal().unwrap();
        let marks = painted_marks_on_plane(&calib.site, &CameraModel::new(&calib.camera));
        // Four painted marks in the nominal site; the lift's corners are not painted.
        assert_eq!(marks.len(), 4);
        // Seen at (-1.288, -1.004) on the fiducial plane, ZNCC 0.73-0.78 (empty site, 20 kLux).
        let (far_right, radius_m) = marks
            .iter()
            .copied()
            .find(|(xy, _)| xy[0] < -1.0 && xy[1] < 0.0)
            .expect("the far right mark");
        assert!((far_right[0] + 1.2885).abs() < 1e-3, "{far_right:?}");
        assert!((far_right[1] + 1.0033).abs() < 1e-3, "{far_right:?}");
        // A 10 cm square, 1.08 m of the camera's 1.83 m above the plane: corners 42 mm out.
        assert!((radius_m - 0.0417).abs() < 1e-3, "{radius_m}");
    }
}
