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
            occluder: Some(Occluder {
                fiducial: 0,
                covered_fraction,
            }),
            ..scene
        });
    }
    // Fully covered: one fiducial cannot make a pair.
    assert_eq!(
        run_condition("full cover", |scene| Scene {
            occluder: Some(Occluder {
                fiducial: 1,
                covered_fraction: 1.0
            }),
            ..scene
        }),
        0
    );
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
