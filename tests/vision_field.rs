//! What the field brings: each condition gives an accurate pose or not-found with a reason,
//! never a wrong pose; a ring look-alike on the ground is never chosen.
// Test code: a broken set-up should panic with its message.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use atrs::geometry::Pose;
use atrs::sim::render::{GroundRing, Motion, Occluder, Scene, ShadowEdge};
use atrs::sim::sequences::random_handoff_poses;
use atrs::vision::SearchPrior;
use common::{assert_not_wrong, nominal, pose_error};

/// Runs `variant` of a plain scene over several handoff poses and light levels; returns how
/// many were found (every one is checked not to be wrong).
fn run_condition(name: &str, variant: impl Fn(Scene) -> Scene) -> usize {
    let (calib, renderer, mut vision) = nominal();
    let mut found = 0;
    for (index, (pose, lux)) in random_handoff_poses(&calib.site, 16, 99)
        .into_iter()
        .enumerate()
    {
        let scene = variant(Scene::chair_at(pose, lux, 500 + index as u64));
        let frame = renderer.render(&scene).unwrap();
        let outcome = vision.locate(&frame, SearchPrior::Handoff).unwrap();
        found += usize::from(assert_not_wrong(
            &outcome,
            pose,
            &format!("{name}, {pose:?}, {lux:.0} kLux"),
        ));
    }
    found
}

#[test]
fn motion_blur_at_approach_speed_still_localises() {
    let found = run_condition("motion blur", |scene| Scene {
        motion: Some(Motion {
            speed_mps: 0.5,
            turn_rate_radps: 0.25,
            exposure_s: 1.0 / 30.0,
        }),
        ..scene
    });
    assert!(found >= 14, "found {found} of 16");
}

#[test]
fn slight_defocus_still_localises() {
    let found = run_condition("defocus", |scene| Scene {
        defocus_sigma_px: 1.0,
        ..scene
    });
    assert!(found >= 14, "found {found} of 16");
}

#[test]
fn mjpeg_artefacts_and_vignetting_still_localise() {
    let found = run_condition("jpeg", |scene| Scene {
        jpeg_quality: Some(60),
        vignetting: 0.5,
        ..scene
    });
    assert!(found >= 14, "found {found} of 16");
}

#[test]
fn a_strap_over_part_of_a_fiducial_is_never_a_wrong_pose() {
    for covered_fraction in [0.2, 0.5, 1.0] {
        run_condition("occlusion", |scene| Scene {
            occluder: Some(Occluder::strap(0, covered_fraction)),
            ..scene
        });
    }
    // Fully covered: one fiducial cannot make a pair.
    assert_eq!(
        run_condition("full cover", |scene| Scene {
            occluder: Some(Occluder::strap(1, 1.0)),
            ..scene
        }),
        0
    );
}

/// A hand or a sticker lying flat over a fiducial, from each side: up to half covered, the
/// fiducial's remaining half is a few pixels in this camera, so it is not found; it must never
/// pair into a wrong pose either. (Half templates were tried and not kept: on these frames
/// they matched the cover's corners at ZNCC 0.9, 4-5 cm from the print.)
#[test]
fn a_flat_cover_over_part_of_a_fiducial_from_any_side_is_never_a_wrong_pose() {
    use atrs::sim::render::CoverSide;
    use strum::IntoEnumIterator;
    for from in CoverSide::iter() {
        for covered_fraction in [0.3, 0.5] {
            run_condition("flat cover", |scene| Scene {
                occluder: Some(Occluder::flat(0, covered_fraction, from)),
                ..scene
            });
        }
    }
}

#[test]
fn shadow_edges_across_the_chair_are_never_a_wrong_pose() {
    for offset_m in [-2.1, -1.8, -1.6, -1.4] {
        run_condition("shadow", |scene| Scene {
            shadow: Some(ShadowEdge {
                normal_rad: 0.4,
                offset_m,
                shade_fraction: 0.15,
                penumbra_m: 0.02,
            }),
            ..scene
        });
    }
}

#[test]
fn a_ring_look_alike_on_the_ground_is_not_chosen() {
    let (_, renderer, mut vision) = nominal();
    let truth = Pose::new(-1.8, 0.0, 0.0);
    // Scaled so that it appears as large as a fiducial in the virtual view of the armrest plane.
    let scale = 1.83 / (1.83 - 0.75);
    for (index, xy_m) in [[-1.1, 0.5], [-1.6, 0.75], [-2.2, -0.4], [-1.5, -0.62]]
        .into_iter()
        .enumerate()
    {
        let scene = Scene {
            ground_rings: vec![GroundRing { xy_m, scale }],
            ..Scene::chair_at(truth, 40.0, index as u64)
        };
        let outcome = vision
            .locate(&renderer.render(&scene).unwrap(), SearchPrior::Handoff)
            .unwrap();
        let (metres, _) = pose_error(&outcome, truth).expect("the chair is still found");
        assert!(
            metres < 0.01,
            "look-alike at {xy_m:?} pulled the pose {metres} m"
        );
    }
}

/// The painted-mark site an earlier session found wrong poses on: the site's four painted
/// squares moved to two rows, one behind the other, at the fiducials' spacing as the camera sees
/// it on the armrest plane, 7 cm a side (the light ring's size there). The two marks of a row
/// match the fiducial template (ZNCC up to 0.97) and paired crosswise they gave a pose a quarter
/// turn off in 15 of 18 empty frames.
#[test]
fn painted_marks_one_behind_the_other_are_never_a_chair() {
    let calib =
        common::with_painted_marks([[-1.4, 1.0], [-1.4, -1.0], [-2.4, 1.0], [-2.4, -1.0]], 0.07);
    let renderer = atrs::sim::render::Renderer::new(&calib);
    // Marks the site file does not list: the localiser passes over those it lists.
    let mut vision = atrs::vision::Vision::new(&common::unaware_of_marks(&calib));
    let mut turned = 0;
    for lux in [5.0, 20.0, 95.0] {
        for (seed, defocus_sigma_px) in [(1, 0.0), (2, 1.2), (3, 0.0)] {
            let scene = Scene {
                defocus_sigma_px,
                response: atrs::sim::render::ResponseCurve::Srgb,
                ..Scene::empty(lux, seed)
            };
            let outcome = vision
                .locate(&renderer.render(&scene).unwrap(), SearchPrior::Handoff)
                .unwrap();
            let reason = match outcome {
                Ok(found) => panic!("{lux} kLux, seed {seed}: a chair at {:?}", found.pose),
                Err(reason) => reason.to_string(),
            };
            turned += usize::from(reason.contains("facing too far from the expected heading"));
        }
    }
    // The marks were seen, and paired, and the pair refused for its heading.
    assert!(
        turned >= 6,
        "only {turned} of 9 frames refused a turned pair"
    );
}

/// Painted squares where the camera sees a handoff chair's fiducials (the motion watch's
/// decoys, tests/engine_motion_watch.rs): a vision not told of them takes them for a chair,
/// one that has them in its site file passes over them and finds nothing.
#[test]
fn painted_marks_the_site_file_lists_are_never_candidates() {
    let calib = common::with_painted_marks(
        [[-2.6, 0.508], [-2.6, -0.508], [-3.3, 0.508], [-3.3, -0.508]],
        0.07,
    );
    let frame = atrs::sim::render::Renderer::new(&calib)
        .render(&Scene::empty(20.0, 4))
        .unwrap();
    let mut unaware = atrs::vision::Vision::new(&common::unaware_of_marks(&calib));
    let decoy = unaware.locate(&frame, SearchPrior::Handoff).unwrap();
    assert!(decoy.is_ok(), "the decoys were not seen: {decoy:?}");
    let mut aware = atrs::vision::Vision::new(&calib);
    match aware.locate(&frame, SearchPrior::Handoff).unwrap() {
        Err(atrs::vision::NotFound::NoCandidate { .. }) => {}
        other => panic!("the listed marks were candidates: {other:?}"),
    }
}
