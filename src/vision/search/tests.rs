//! Tests of the virtual views and their coarse scans.

use super::*;

#[test]
fn views_cover_the_handoff_box_and_the_dock() {
    let calib = Calibration::nominal().unwrap();
    let views = MatchViews::new(&calib, ViewConfig::default());
    let grid = views.fine_grid();
    let [c, r] = grid.pixel_of([-2.3, -0.5]);
    assert!(c >= 0.0 && r >= 0.0);
    let [c, r] = grid.pixel_of([0.1, 0.5]);
    assert!(c < grid.width_px as f64 && r < grid.height_px as f64);
    assert_eq!(views.coarse_grid().metres_per_px, 0.005);
}

#[test]
fn a_grown_coarse_scan_equals_a_fresh_scan_of_the_grown_window() {
    let calib = Calibration::nominal().unwrap();
    let views = MatchViews::new(&calib, ViewConfig::default());
    let frame = crate::sim::render::Renderer::new(&calib)
        .render(&crate::sim::render::Scene::chair_at(
            calib.site.handoff_pose,
            20.0,
            3,
        ))
        .unwrap();
    let small = WorldRect::around([-1.8, 0.0], 0.5);
    let large = small.grown(0.3);
    let (mut scratch, mut fresh, mut grown) = (
        SearchScratch::default(),
        CoarseScan::default(),
        CoarseScan::default(),
    );
    views.coarse_scan(&frame, large, &mut scratch, &mut fresh);
    views.coarse_scan(&frame, small, &mut scratch, &mut grown);
    views.coarse_scan_grown(&frame, large, &mut scratch, &mut grown);
    assert_eq!(
        (grown.map.width, grown.map.height, grown.col0, grown.row0),
        (fresh.map.width, fresh.map.height, fresh.col0, fresh.row0)
    );
    for (g, f) in grown.map.zncc.iter().zip(&fresh.map.zncc) {
        assert!((g - f).abs() < 1e-5, "{g} != {f}");
    }
    assert!((grown.typical_contrast_dn - fresh.typical_contrast_dn).abs() < 1e-4);
}
