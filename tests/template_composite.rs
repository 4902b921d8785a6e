//! The composite template (PAPER_NOTES "Fiducial matching", the paper's Fig. 5) on rendered
//! frames across the day's light and through ordinary cameras (response curves, defocus): built
//! from crops of located fiducials, it matches or beats the design template's margin on frames
//! it was not built from, and the vision matches it when the calibration has one.
// Test code: a broken set-up should panic with its message.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use atrs::calib::{Calibration, CompositeTemplate};
use atrs::geometry::Pose;
use atrs::sim::render::{Renderer, ResponseCurve, Scene};
use atrs::vision::composite::{CompositeBuilder, nid_margin};
use atrs::vision::template::Template;
use atrs::vision::{SearchPrior, Vision};
use std::sync::Arc;
use std::time::SystemTime;

const LIGHTS_KLUX: [f64; 6] = [5.0, 10.0, 20.0, 40.0, 70.0, 95.0];
/// Frames a light level gives the composite, and held-out frames it is judged on.
const TRAINING_FRAMES: u64 = 4;
const HELD_OUT_FRAMES: u64 = 3;
/// Held-out frames are numbered from here (seeds and poses unlike the training ones).
const HELD_OUT_FROM: u64 = 1000;

/// Frame `k` at `lux`: a chair about the handoff site, through one of three cameras (linear,
/// sRGB, gamma 0.6) with 0, 0.5 or 1 px of defocus.
fn frame(renderer: &Renderer, lux_klux: f64, k: u64) -> (image::GrayImage, Pose) {
    let f = k as f64;
    let pose = Pose::new(
        -1.8 + 0.3 * (f * 1.3).sin(),
        0.3 * (f * 0.7).cos(),
        0.3 * (f * 0.9).sin(),
    );
    let responses = [
        ResponseCurve::Linear,
        ResponseCurve::Srgb,
        ResponseCurve::Gamma(0.6),
    ];
    let scene = Scene {
        response: responses[k as usize % 3],
        defocus_sigma_px: 0.5 * (k % 3) as f64,
        ..Scene::chair_at(pose, lux_klux, 100 + k)
    };
    (renderer.render(&scene).unwrap(), pose)
}

/// A composite built from the training frames of every light level.
fn composite(calib: &Calibration, renderer: &Renderer) -> CompositeTemplate {
    let mut vision = Vision::new(calib);
    let mut builder = CompositeBuilder::default();
    for (i, lux) in LIGHTS_KLUX.iter().enumerate() {
        for k in 0..TRAINING_FRAMES {
            let (image, _) = frame(renderer, *lux, 10 * i as u64 + k);
            assert!(
                builder.add_frame(&mut vision, &image).unwrap(),
                "{lux} kLux frame {k}"
            );
        }
    }
    let views = vision.views();
    builder
        .build(
            views.fine_grid().metres_per_px,
            views.coarse_grid().metres_per_px,
            SystemTime::UNIX_EPOCH,
        )
        .unwrap()
}

#[test]
fn the_composite_of_crops_across_the_day_matches_or_beats_the_design_margin_on_held_out_frames() {
    let calib = Calibration::nominal().unwrap();
    let renderer = Renderer::new(&calib);
    let composite = composite(&calib, &renderer);
    let composite_fine =
        Template::from_gray(composite.fine.side_px, composite.fine.values.clone()).unwrap();
    let mut vision = Vision::new(&calib);
    let views = vision.views().clone();
    let window = vision.search_window(SearchPrior::Handoff);
    let radius_m = calib.site.fiducial_radius_m();
    for (i, lux) in LIGHTS_KLUX.iter().enumerate() {
        let (mut design_sum, mut composite_sum) = (0.0, 0.0);
        for k in 0..HELD_OUT_FRAMES {
            let (image, truth) = frame(&renderer, *lux, HELD_OUT_FROM + 10 * i as u64 + k);
            let outcome = vision.locate(&image, SearchPrior::Handoff).unwrap();
            assert!(common::assert_not_wrong(&outcome, truth, "held-out frame"));
            let fiducials = outcome.unwrap().fiducials.map(|f| [f.x_m, f.y_m]);
            let design = nid_margin(
                &views,
                &image,
                &views.fine_template,
                window,
                fiducials,
                radius_m,
            );
            let ours = nid_margin(&views, &image, &composite_fine, window, fiducials, radius_m);
            assert!(design.true_nid < design.false_nid && ours.true_nid < ours.false_nid);
            design_sum += design.margin_nid;
            composite_sum += ours.margin_nid;
        }
        let n = HELD_OUT_FRAMES as f64;
        println!(
            "{lux:>4} kLux: mean margin design {:.0}, composite {:.0} (NID)",
            design_sum / n,
            composite_sum / n
        );
        assert!(
            composite_sum >= design_sum,
            "{lux} kLux: composite margin {:.0} below the design's {:.0}",
            composite_sum / n,
            design_sum / n
        );
    }
}

#[test]
fn the_vision_matches_the_composite_when_the_calibration_has_one() {
    let nominal = Calibration::nominal().unwrap();
    let renderer = Renderer::new(&nominal);
    let composite = composite(&nominal, &renderer);
    let id = composite.id();
    let calib = Calibration {
        template: Some(Arc::new(composite)),
        ..nominal
    };
    let mut vision = Vision::new(&calib);
    assert_eq!(vision.views().template_id, Some(id));
    assert_eq!(
        Vision::new(&Calibration::nominal().unwrap())
            .views()
            .template_id,
        None
    );
    let mut found = 0;
    for (i, lux) in LIGHTS_KLUX.iter().enumerate() {
        let (image, truth) = frame(&renderer, *lux, HELD_OUT_FROM + 10 * i as u64);
        let outcome = vision.locate(&image, SearchPrior::Handoff).unwrap();
        found += usize::from(common::assert_not_wrong(&outcome, truth, "composite"));
    }
    assert_eq!(found, LIGHTS_KLUX.len());
}

#[test]
fn a_saved_composite_loads_back_with_its_calibration_and_a_bad_one_is_named() {
    let nominal = Calibration::nominal().unwrap();
    let composite = composite(&nominal, &Renderer::new(&nominal));
    let scratch = tempfile::tempdir().unwrap();
    let dir = scratch.path();
    for file in ["camera.json", "site.json"] {
        std::fs::copy(
            std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("calib")
                .join(file),
            dir.join(file),
        )
        .unwrap();
    }
    composite.save(dir, SystemTime::UNIX_EPOCH).unwrap();
    let loaded = Calibration::load(dir).unwrap();
    assert_eq!(loaded.template.as_deref(), Some(&composite));
    let mut bad = composite.clone();
    bad.fine.values.pop();
    bad.save(dir, SystemTime::UNIX_EPOCH).unwrap();
    let message = Calibration::load(dir).unwrap_err().to_string();
    assert!(
        message.contains("template.json") && message.contains("`fine`"),
        "{message}"
    );
}
