//! A dim frame through JPEG: the codec draws its own cosine patterns over the few gray levels the
//! print and the ground differ by, and a few of them side by side look like a ring. Frames that
//! gave wrong poses before the localiser read the frame's compression (`vision::compression`)
//! are not-found or right now, and without that floor some of them are wrong again.
// Test code: a broken set-up should panic with its message.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use atrs::geometry::Pose;
use atrs::sim::render::{CoverSide, Occluder, ResponseCurve, Scene};
use atrs::vision::{DetectConfig, SearchPrior, TrackConfig, Tracker, Vision};
use common::{WRONG_POSE_M, WRONG_POSE_RAD, nominal, pose_error};
use std::sync::Arc;

/// A still: chair pose (or none), kLux, JPEG quality, vignetting, response, defocus sigma in
/// pixels, noise seed.
type Still = (Option<[f64; 3]>, f64, u8, f64, ResponseCurve, f64, u64);

/// Stills that gave a wrong pose before the compression floor (`atrs render` of a sweep over
/// 1-20 kLux and JPEG q20-75).
const ONCE_WRONG: [Still; 9] = [
    (None, 1.0, 50, 0.0, ResponseCurve::Linear, 0.0, 2),
    (None, 8.0, 50, 0.0, ResponseCurve::Linear, 0.0, 1),
    (None, 8.0, 50, 0.6, ResponseCurve::Linear, 0.0, 1),
    (None, 3.0, 75, 0.6, ResponseCurve::Linear, 1.5, 1),
    (
        Some([-1.0, 0.1, 0.1]),
        3.0,
        60,
        0.0,
        ResponseCurve::Linear,
        0.0,
        1,
    ),
    (
        Some([-2.2, 0.4, 0.4]),
        3.0,
        35,
        0.0,
        ResponseCurve::Linear,
        0.0,
        1,
    ),
    (
        Some([-1.8, 0.0, 0.0]),
        1.0,
        20,
        0.0,
        ResponseCurve::Srgb,
        0.0,
        2,
    ),
    (
        Some([-2.2, 0.4, 0.4]),
        5.0,
        20,
        0.0,
        ResponseCurve::Linear,
        0.0,
        2,
    ),
    (
        Some([-1.0, 0.1, 0.1]),
        20.0,
        20,
        0.0,
        ResponseCurve::Linear,
        0.0,
        1,
    ),
];

/// How many of [`ONCE_WRONG`] `config` localises at a wrong pose.
fn wrong_poses(config: DetectConfig) -> usize {
    let (calib, renderer, vision) = nominal();
    let mut vision = Vision::with_views(Arc::clone(vision.views()), &calib, config);
    let mut wrong = 0;
    for (pose, lux, quality, vignetting, response, defocus_sigma_px, seed) in ONCE_WRONG {
        let chair = pose.map(|[x, y, theta]| Pose::new(x, y, theta));
        let scene = Scene {
            chair,
            jpeg_quality: Some(quality),
            vignetting,
            response,
            defocus_sigma_px,
            ..Scene::chair_at(Pose::default(), lux, seed)
        };
        let outcome = vision
            .locate(&renderer.render(&scene).unwrap(), SearchPrior::Handoff)
            .unwrap();
        let right = match chair {
            None => outcome.is_err(),
            Some(truth) => pose_error(&outcome, truth).is_none_or(|(metres, radians)| {
                metres <= WRONG_POSE_M && radians <= WRONG_POSE_RAD
            }),
        };
        wrong += usize::from(!right);
    }
    wrong
}

#[test]
fn dim_jpeg_frames_that_once_gave_wrong_poses_are_not_found_or_right() {
    assert_eq!(wrong_poses(DetectConfig::default()), 0);
}

#[test]
fn without_the_compression_floor_those_frames_give_wrong_poses() {
    let unfloored = DetectConfig {
        min_compression_steps: 0.0,
        ..DetectConfig::default()
    };
    assert!(wrong_poses(unfloored) >= 5);
}

/// A chair tracked through a JPEG stream at 20 kLux for 8 frames, then `dim` frames at `lux`:
/// the chair left where it was, or gone (`vanished`). How many of the dim frames were found,
/// and how many of those wrong.
fn tracked_into_the_dusk(chair: Pose, vanished: bool, lux: f64, quality: u8) -> (usize, usize) {
    const BRIGHT_FRAMES: u64 = 8;
    const DIM_FRAMES: u64 = 24;
    let (calib, renderer, vision) = nominal();
    let vision = Vision::with_views(Arc::clone(vision.views()), &calib, DetectConfig::default());
    let mut tracker = Tracker::new(vision, TrackConfig::default());
    let (mut found, mut wrong) = (0, 0);
    for k in 0..BRIGHT_FRAMES + DIM_FRAMES {
        let dim = k >= BRIGHT_FRAMES;
        let scene = Scene {
            chair: (!(dim && vanished)).then_some(chair),
            jpeg_quality: Some(if dim { quality } else { 60 }),
            ..Scene::chair_at(chair, if dim { lux } else { 20.0 }, 2000 + k)
        };
        let report = tracker.step(&renderer.render(&scene).unwrap()).unwrap();
        if dim && report.outcome.is_ok() {
            found += 1;
            let right = !vanished
                && pose_error(&report.outcome, chair)
                    .is_some_and(|(m, rad)| m <= WRONG_POSE_M && rad <= WRONG_POSE_RAD);
            wrong += usize::from(!right);
        }
    }
    (found, wrong)
}

#[test]
fn a_tracked_chair_that_vanishes_in_dim_jpeg_frames_is_lost_not_tracked_onto_the_codec() {
    // Before the tracker applied the compression floor, the first of these tracked the
    // codec's patterns about the predicted places on the first dim frame: a wrong pose, though
    // not confirmed (it had jumped from the prediction).
    for (chair, quality) in [
        (Pose::new(-2.1, -0.3, -0.3), 60),
        (Pose::new(-2.1, -0.3, -0.3), 50),
        (Pose::new(-1.8, 0.0, 0.0), 60),
    ] {
        let (found, _) = tracked_into_the_dusk(chair, true, 3.0, quality);
        assert_eq!(found, 0, "{chair:?} at q{quality}");
    }
}

#[test]
fn a_tracked_chair_above_the_compression_floor_stays_tracked() {
    let (found, wrong) = tracked_into_the_dusk(Pose::new(-1.8, 0.0, 0.0), false, 5.0, 60);
    assert_eq!((found, wrong), (24, 0));
}

/// Handoff poses at 5 kLux, q60 and vignetting 0.6, linear (`atrs render --lux 5 --jpeg 60
/// --vignetting 0.6 --seed S`), where the codec took a print's contrast: before the localiser
/// allowed for it, these lost their margin to the codec's own patterns, which the compression
/// floor refuses as candidates but which still competed. The mean gray level there is 4 to 5.
const DIM_Q60_STILLS: [([f64; 3], u64); 5] = [
    ([-1.5196, 0.1667, 0.4033], 9170),
    ([-2.2292, -0.4812, -0.3730], 9038),
    ([-2.2510, 0.4110, 0.0924], 9053),
    ([-2.1171, -0.1785, -0.4293], 9006),
    ([-2.2076, 0.4072, -0.2538], 9095),
];

/// How many of `stills` (chair pose, noise seed; 5 kLux, q60, vignetting 0.6) `config` finds;
/// panics on a wrong pose.
fn dim_q60_found(stills: &[([f64; 3], u64)], config: DetectConfig) -> usize {
    let (calib, renderer, vision) = nominal();
    let mut vision = Vision::with_views(Arc::clone(vision.views()), &calib, config);
    let mut found = 0;
    for &([x, y, theta], seed) in stills {
        let truth = Pose::new(x, y, theta);
        let scene = Scene {
            jpeg_quality: Some(60),
            vignetting: 0.6,
            ..Scene::chair_at(truth, 5.0, seed)
        };
        let outcome = vision
            .locate(&renderer.render(&scene).unwrap(), SearchPrior::Handoff)
            .unwrap();
        if let Some((metres, radians)) = pose_error(&outcome, truth) {
            assert!(
                metres <= WRONG_POSE_M && radians <= WRONG_POSE_RAD,
                "seed {seed}: wrong pose {outcome:?}"
            );
            found += 1;
        }
    }
    found
}

#[test]
fn prints_the_codec_dimmed_are_found_past_its_patterns() {
    assert_eq!(
        dim_q60_found(&DIM_Q60_STILLS, DetectConfig::default()),
        DIM_Q60_STILLS.len()
    );
}

/// A far pose of the handoff box where a print under a cover left its partner beside the end of
/// the armrest's pad, which looks like a dim print.
const FAR_COVERED_POSE: Pose = Pose::new(-2.2842, 0.3215, -0.1387);

/// Stills with the left print wholly under a flat cover, at [`FAR_COVERED_POSE`]
/// (`atrs render --pose=-2.2842,0.3215,-0.1387 --occlude 1 --occlude-flat --occlude-from SIDE
/// --jpeg 60`): kLux, vignetting, the side the cover comes from, seed. The localiser paired the
/// visible print with the end of the armrest's pad beside the cover, 120 mm and 22 degrees off,
/// while it granted a dim match the contrast the codec may have taken: modulations 1.70 (the
/// second), 1.77, 1.79 and 2.02 apart, where the plain test allows 1.6.
const COVER_CORNER_STILLS: [(f64, f64, CoverSide, u64); 4] = [
    (8.0, 0.0, CoverSide::Back, 50218),
    (8.0, 0.0, CoverSide::Back, 371),
    (8.0, 0.0, CoverSide::Front, 195),
    (12.0, 0.6, CoverSide::Back, 42),
];

#[test]
fn a_visible_print_does_not_pair_with_the_pad_beside_the_cover_over_its_partner() {
    let (_, renderer, mut vision) = nominal();
    for (lux, vignetting, from, seed) in COVER_CORNER_STILLS {
        let scene = Scene {
            jpeg_quality: Some(60),
            vignetting,
            occluder: Some(Occluder::flat(0, 1.0, from)),
            ..Scene::chair_at(FAR_COVERED_POSE, lux, seed)
        };
        let outcome = vision
            .locate(&renderer.render(&scene).unwrap(), SearchPrior::Handoff)
            .unwrap();
        assert!(outcome.is_err(), "seed {seed}: {outcome:?}");
    }
}

/// The noise seed of a frame at [`FAR_COVERED_POSE`] (5 kLux, q75, the left print under a flat
/// cover from the front) where the visible print still pairs with the pad's end: a pose 120 mm
/// and 21 degrees off (`cargo run --release --example false_accepts -- ... 75 covered` printed
/// it; 4 such frames in 9,000 at this pose and 5 kLux).
const PAIRED_WITH_THE_PAD_SEED: u64 = 3_000_501 * 10_000_019 + 55;

/// The engine acts only on a confirmed pose. A wrong pair that passes on one noisy frame must
/// pass again on the frames after, fresh noise each, before it counts: here it never does. (If
/// the localiser stops pairing the first frame wrongly, this test's premise fails: find another
/// such frame with the example above.)
#[test]
fn a_wrong_pair_found_once_with_a_print_covered_is_not_confirmed_over_the_frames_after() {
    const FOLLOWING_FRAMES: u64 = 30;
    let (_, renderer, vision) = nominal();
    let mut tracker = Tracker::new(vision, TrackConfig::default());
    let mut frame = |seed| {
        let scene = Scene {
            jpeg_quality: Some(75),
            occluder: Some(Occluder::flat(0, 1.0, CoverSide::Front)),
            ..Scene::chair_at(FAR_COVERED_POSE, 5.0, seed)
        };
        tracker.step(&renderer.render(&scene).unwrap()).unwrap()
    };
    let first = frame(PAIRED_WITH_THE_PAD_SEED);
    let off = pose_error(&first.outcome, FAR_COVERED_POSE);
    assert!(
        off.is_some_and(|(m, rad)| m > WRONG_POSE_M || rad > WRONG_POSE_RAD),
        "the premise: {first:?}"
    );
    assert!(!first.confirmed, "acted on at once: {first:?}");
    for k in 1..=FOLLOWING_FRAMES {
        let report = frame(PAIRED_WITH_THE_PAD_SEED + k);
        assert!(!report.confirmed, "frame {k}: {report:?}");
    }
}

/// A dim q60 still (5 kLux, vignetting 0.6; a random handoff pose) where the codec left the far
/// print just under the floor: the reason says that the partner was seen, and what refused it.
#[test]
fn a_partner_under_the_compression_floor_is_named_in_the_reason_with_its_numbers() {
    let (_, renderer, mut vision) = nominal();
    let scene = Scene {
        jpeg_quality: Some(60),
        vignetting: 0.6,
        ..Scene::chair_at(Pose::new(-2.2674, -0.0815, 0.1094), 5.0, 30007)
    };
    let outcome = vision
        .locate(&renderer.render(&scene).unwrap(), SearchPrior::Handoff)
        .unwrap();
    let reason = outcome.unwrap_err().to_string();
    assert!(
        reason.contains("at the site spacing from it, the best match failed the compression test"),
        "{reason}"
    );
}

/// Stills at 12 kLux through q75 with vignetting 0.6 and one print covered (random handoff
/// poses; a flat cover over all of it, a strap over all of it, a flat cover over 80 %) that gave
/// wrong poses 0.5-0.66 m off: two weak matches among the chair's own shapes paired while the
/// visible print, far more print-like, stayed unpaired.
fn covered_once_wrong() -> [([f64; 3], Occluder, u64); 4] {
    [
        (
            [-1.7674, -0.3520, 0.4561],
            Occluder::flat(0, 1.0, CoverSide::Front),
            50044,
        ),
        (
            [-1.7733, -0.2252, 0.2289],
            Occluder::flat(0, 1.0, CoverSide::Left),
            80101,
        ),
        (
            [-1.8046, -0.4067, -0.3634],
            Occluder {
                from: CoverSide::Right,
                ..Occluder::strap(0, 1.0)
            },
            81007,
        ),
        (
            [-1.8540, 0.2685, 0.3205],
            Occluder::flat(0, 0.8, CoverSide::Left),
            81257,
        ),
    ]
}

#[test]
fn a_covered_print_in_dim_jpeg_leaves_the_chair_not_found_not_paired_with_its_own_shapes() {
    let (_, renderer, mut vision) = nominal();
    for (pose, occluder, seed) in covered_once_wrong() {
        let scene = Scene {
            jpeg_quality: Some(75),
            vignetting: 0.6,
            occluder: Some(occluder),
            ..Scene::chair_at(Pose::new(pose[0], pose[1], pose[2]), 12.0, seed)
        };
        let outcome = vision
            .locate(&renderer.render(&scene).unwrap(), SearchPrior::Handoff)
            .unwrap();
        assert!(outcome.is_err(), "seed {seed}: {outcome:?}");
    }
}
