//! Nothing hard-codes the nominal fiducials: a site with another ring design and another
//! spacing works from its own site.json alone.
// Test code: a broken set-up should panic with its message.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use atrs::calib::{Calibration, CameraCalib, SiteCalib};
use atrs::geometry::Pose;
use atrs::sim::render::{Renderer, Scene};
use atrs::vision::{SearchPrior, Vision};
use std::path::Path;

const OTHER_SITE: &str = r#"{
  "fiducial_height_m": 0.70,
  "fiducials_chair_m": [[0.05, 0.26], [0.05, -0.26]],
  "fiducial_rings": [
    {"radius_m": 0.035, "gray": 0.0},
    {"radius_m": 0.026, "gray": 0.8},
    {"radius_m": 0.016, "gray": 0.0},
    {"radius_m": 0.007, "gray": 0.8}
  ],
  "handoff_pose": [-1.7, 0.1, 0.0],
  "handoff_tolerance": [0.4, 0.4, 0.4],
  "dock_tolerance": {"y_m": 0.04, "theta_rad": 0.2618}
}"#;

#[test]
fn another_ring_design_and_spacing_are_localised_from_site_json_alone() {
    let scratch = tempfile::tempdir().unwrap();
    let dir = scratch.path();
    std::fs::write(dir.join("site.json"), OTHER_SITE).unwrap();
    let calib = Calibration {
        camera: CameraCalib::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("calib/camera.json"))
            .unwrap(),
        site: SiteCalib::load(&dir.join("site.json")).unwrap(),
        drift_reference: None,
        template: None,
    };
    let renderer = Renderer::new(&calib);
    let mut vision = Vision::new(&calib);
    for (index, truth) in [
        Pose::new(-1.7, 0.1, 0.0),
        Pose::new(-1.45, -0.2, 0.3),
        Pose::new(-2.0, 0.4, -0.3),
    ]
    .into_iter()
    .enumerate()
    {
        let frame = renderer
            .render(&Scene::chair_at(truth, 40.0, index as u64))
            .unwrap();
        let found = vision
            .locate(&frame, SearchPrior::Handoff)
            .unwrap()
            .unwrap_or_else(|e| panic!("{truth:?}: {e}"));
        assert!(
            found.pose.distance_m(&truth) < 0.005,
            "{truth:?} -> {:?}",
            found.pose
        );
        let spacing = (found.fiducials[0].y_m - found.fiducials[1].y_m)
            .hypot(found.fiducials[0].x_m - found.fiducials[1].x_m);
        assert!((spacing - 0.52).abs() < 0.01);
    }
}
