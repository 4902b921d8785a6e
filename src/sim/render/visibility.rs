//! How much of a fiducial's print the camera sees past a cover: the ground truth by which the
//! covered-fiducial tests tell "at least half visible" frames from the rest. A strap stands
//! above the print and the camera looks down at a slant, so it hides more in the image than it
//! covers; this counts what the image shows.

use super::Renderer;
use super::chair::ChairPlacement;
use super::scene::Scene;

/// Grid points across the print's diameter that are tested (about 1,250 in the disc).
const POINTS_PER_DIAMETER: usize = 40;
/// A ray that meets the chair this much before the print is blocked, metres: the armrest's top,
/// which carries the print, is met at the print itself.
const BLOCKED_BEFORE_M: f64 = 0.001;

impl Renderer {
    /// Share of fiducial `fiducial`'s print in view of the camera in `scene` (0 with no chair):
    /// each sampled print point is visible when the ray from the camera centre to it meets no
    /// part of the chair or its cover first.
    pub fn visible_print_fraction(&self, scene: &Scene, fiducial: usize) -> f64 {
        let Some(pose) = scene.chair else {
            return 0.0;
        };
        let chair = scene
            .occluder
            .map_or_else(|| self.chair.clone(), |o| self.chair.with_occluder(&o));
        let placement = ChairPlacement::new(&chair, self.centre, pose);
        let points = chair.print_points(fiducial, POINTS_PER_DIAMETER);
        let visible = points
            .iter()
            .filter(|p| {
                let [x_m, y_m] = pose.world_from_chair([p.x, p.y]);
                let to_point = nalgebra::Vector3::new(x_m, y_m, p.z) - self.centre;
                let distance_m = to_point.norm();
                placement
                    .intersect(
                        &chair,
                        &(to_point / distance_m),
                        distance_m - BLOCKED_BEFORE_M,
                    )
                    .is_none()
            })
            .count();
        visible as f64 / points.len().max(1) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calib::Calibration;
    use crate::sim::render::{CoverSide, Occluder};

    fn visible(occluder: Option<Occluder>) -> f64 {
        let calib = Calibration::nominal().expect("nominal calibration");
        let renderer = Renderer::new(&calib);
        let scene = Scene {
            occluder,
            ..Scene::chair_at(calib.site.handoff_pose, 20.0, 1)
        };
        renderer.visible_print_fraction(&scene, 0)
    }

    #[test]
    fn an_uncovered_print_is_wholly_visible_and_no_chair_shows_none() {
        assert!((visible(None) - 1.0).abs() < 1e-9);
        let calib = Calibration::nominal().expect("nominal calibration");
        let empty = Scene::empty(20.0, 1);
        assert_eq!(Renderer::new(&calib).visible_print_fraction(&empty, 0), 0.0);
    }

    #[test]
    fn a_flat_cover_over_half_the_diameter_hides_about_half_the_print() {
        let from_left = visible(Some(Occluder::flat(0, 0.5, CoverSide::Left)));
        assert!((from_left - 0.5).abs() < 0.05, "visible {from_left}");
    }

    #[test]
    fn a_strap_hides_more_of_the_print_than_it_covers() {
        let strap = visible(Some(Occluder::strap(0, 0.3)));
        let flat = visible(Some(Occluder::flat(0, 0.3, CoverSide::Front)));
        assert!(strap < flat - 0.1, "strap {strap}, flat {flat}");
    }
}
