//! Tests of the NID / ZNCC score maps against the paper's eq. 7 reference.

use super::*;
use rand::{Rng, SeedableRng, rngs::SmallRng};

fn template() -> Template {
    let site = crate::calib::Calibration::nominal().unwrap().site;
    Template::from_rings(&site.fiducial_rings, 0.005)
}

/// A noisy image with the template pasted at `(col, row)` under gain and offset.
fn scene(
    t: &Template,
    width: usize,
    height: usize,
    at: (usize, usize),
    gain: f32,
    offset: f32,
    seed: u64,
) -> Vec<f32> {
    let mut rng = SmallRng::seed_from_u64(seed);
    let mut image: Vec<f32> = (0..width * height)
        .map(|_| rng.random_range(20.0..120.0))
        .collect();
    let side = t.side_px();
    for r in 0..side {
        for c in 0..side {
            image[(at.1 + r) * width + at.0 + c] =
                t.values()[r * side + c] * gain + offset + rng.random_range(-2.0..2.0);
        }
    }
    image
}

fn map_of(t: &Template, image: &[f32], width: usize, height: usize) -> ScoreMap {
    let mut map = ScoreMap::default();
    score_map(
        t,
        image,
        width,
        height,
        &mut ScoreScratch::default(),
        &mut map,
    );
    map
}

#[test]
fn fast_form_agrees_with_the_eq7_reference_on_every_block() {
    let t = template();
    let (w, h) = (60, 45);
    let image = scene(&t, w, h, (20, 11), 0.7, 30.0, 1);
    let map = map_of(&t, &image, w, h);
    let mut worst: f64 = 0.0;
    for row in 0..map.height {
        for col in 0..map.width {
            let reference = nid_reference(&t, &image, w, col, row).unwrap();
            let fast = nid_from_zncc(&t, f64::from(map.at(col, row)));
            worst = worst.max((reference - fast).abs());
        }
    }
    // NID spans 0..4 m n = 900; f32 correlation keeps it within 0.01.
    assert!(worst < 1e-2, "worst |eps - eps_fast| = {worst}");
}

#[test]
fn fast_form_ranks_blocks_like_the_reference() {
    let t = template();
    let (w, h) = (50, 40);
    let image = scene(&t, w, h, (9, 14), 1.3, -10.0, 2);
    let map = map_of(&t, &image, w, h);
    let n = map.width * map.height;
    let reference: Vec<f64> = (0..n)
        .map(|i| nid_reference(&t, &image, w, i % map.width, i / map.width).unwrap())
        .collect();
    let mut by_reference: Vec<usize> = (0..n).collect();
    by_reference.sort_by(|a, b| reference[*a].total_cmp(&reference[*b]));
    let mut by_fast: Vec<usize> = (0..n).collect();
    by_fast.sort_by(|a, b| map.zncc[*b].total_cmp(&map.zncc[*a]));
    assert_eq!(by_reference[0], 14 * map.width + 9);
    assert_eq!(by_fast[..10], by_reference[..10]);
}

#[test]
fn score_is_invariant_to_gain_and_offset_of_the_block() {
    let t = template();
    let (w, h) = (40, 40);
    let image = scene(&t, w, h, (10, 10), 1.0, 0.0, 3);
    let scaled: Vec<f32> = image.iter().map(|v| v * 0.25 + 7.0).collect();
    let (a, b) = (map_of(&t, &image, w, h), map_of(&t, &scaled, w, h));
    for (x, y) in a.zncc.iter().zip(&b.zncc) {
        assert!((x - y).abs() < 1e-4);
    }
}

#[test]
fn score_is_invariant_to_the_printed_gray_levels() {
    let t = template();
    // The same design printed with black 0.2 and white 0.9 instead of 0 and 0.6.
    let printed: Vec<f32> = t
        .values()
        .iter()
        .map(|v| 0.2 * 255.0 + v / 153.0 * 0.7 * 255.0)
        .collect();
    let side = t.side_px();
    let map = map_of(&t, &printed, side, side);
    assert!((map.at(0, 0) - 1.0).abs() < 1e-5);
    assert!(nid_reference(&t, &printed, side, 0, 0).unwrap() < 1e-6);
}

#[test]
fn flat_blocks_never_match_and_give_no_nan() {
    let t = template();
    let side = t.side_px();
    let image = vec![128.0f32; (side + 4) * (side + 4)];
    let map = map_of(&t, &image, side + 4, side + 4);
    assert!(map.zncc.iter().all(|z| *z == FLAT_BLOCK_ZNCC));
    assert_eq!(nid_reference(&t, &image, side + 4, 0, 0), None);
}

#[test]
fn subpixel_offset_finds_the_vertex_of_a_parabola() {
    let mut map = ScoreMap {
        width: 3,
        height: 3,
        zncc: vec![0.0; 9],
        block_sigma: vec![1.0; 9],
        block_mean: vec![1.0; 9],
    };
    // f(x) = 1 - (x - 0.3)^2 along columns; flat along rows.
    for c in 0..3 {
        let x = c as f32 - 1.0;
        for r in 0..3 {
            map.zncc[r * 3 + c] = 1.0 - (x - 0.3) * (x - 0.3);
        }
    }
    let [dc, dr] = map.subpixel_offset(1, 1);
    assert!((dc - 0.3).abs() < 1e-6 && dr == 0.0);
}

#[test]
fn image_smaller_than_the_template_gives_an_empty_map() {
    let t = template();
    let map = map_of(&t, &[0.0; 16], 4, 4);
    assert_eq!((map.width, map.height), (0, 0));
}

#[test]
fn a_map_grown_about_a_known_one_equals_a_map_scored_afresh() {
    let t = template();
    let (w, h) = (70, 52);
    let image = scene(&t, w, h, (30, 17), 0.9, 12.0, 4);
    let fresh = map_of(&t, &image, w, h);
    // The inner window starts at (a, b) and is 33 x 21 pixels.
    let (a, b, inner_w, inner_h) = (11, 9, 33, 21);
    let inner: Vec<f32> = (0..inner_h)
        .flat_map(|r| image[(b + r) * w + a..][..inner_w].to_vec())
        .collect();
    let known = map_of(&t, &inner, inner_w, inner_h);
    let grown_about = |known: &ScoreMap| {
        let mut grown = ScoreMap::default();
        let known = KnownScores { known, at: [a, b] };
        score_map_around(
            &t,
            &image,
            (w, h),
            Some(known),
            &mut ScoreScratch::default(),
            &mut grown,
        );
        grown
    };
    let grown = grown_about(&known);
    assert_eq!((grown.width, grown.height), (fresh.width, fresh.height));
    for (index, (g, f)) in grown.zncc.iter().zip(&fresh.zncc).enumerate() {
        assert!((g - f).abs() < 1e-5, "zncc at {index}: {g} != {f}");
    }
    for (g, f) in grown.block_sigma.iter().zip(&fresh.block_sigma) {
        assert!((g - f).abs() < 1e-3 * f.max(1.0), "sigma {g} != {f}");
    }
    // The copied block really was copied: a known map that lies replaces the scores.
    let mut lying = known.clone();
    lying.zncc.iter_mut().for_each(|z| *z = 0.5);
    let grown = grown_about(&lying);
    assert_eq!(grown.at(a + 3, b + 2), 0.5);
    assert_eq!(grown.at(a - 1, b), fresh.at(a - 1, b));
}
