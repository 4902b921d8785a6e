//! Tests of the defect repair: what it replaces, what it leaves, and that the renderer's
//! frames have nothing to replace.

use super::*;
use proptest::prelude::*;

/// A `width` x `height` frame of `gray` everywhere.
fn flat(width: u32, height: u32, gray: u8) -> GrayImage {
    GrayImage::from_pixel(width, height, image::Luma([gray]))
}

#[test]
fn a_stuck_white_pixel_on_a_dim_frame_is_replaced_by_its_neighbours_median() {
    let mut frame = flat(9, 7, 5);
    frame.put_pixel(3, 2, image::Luma([60]));
    frame.put_pixel(4, 3, image::Luma([255]));
    let repaired = repaired(&frame, PixelRect::whole(&frame));
    assert_eq!(repaired.get_pixel(4, 3).0, [5]);
    assert_eq!(
        repaired.get_pixel(3, 2).0,
        [60],
        "a neighbour within the excess stays"
    );
}

#[test]
fn two_stuck_pixels_side_by_side_are_both_replaced() {
    let mut frame = flat(9, 7, 120);
    frame.put_pixel(4, 3, image::Luma([255]));
    frame.put_pixel(5, 3, image::Luma([250]));
    let defects = isolated_defects(&frame, PixelRect::whole(&frame));
    assert_eq!(defects, vec![([4, 3], 120), ([5, 3], 120)]);
}

#[test]
fn a_dark_point_is_left_as_the_prints_centre_dot_is_one() {
    let mut frame = flat(9, 7, 200);
    frame.put_pixel(4, 3, image::Luma([0]));
    frame.put_pixel(2, 5, image::Luma([10]));
    frame.put_pixel(3, 5, image::Luma([10]));
    assert!(isolated_defects(&frame, PixelRect::whole(&frame)).is_empty());
}

#[test]
fn a_frame_without_defects_is_lent_not_copied() {
    let frame = flat(16, 8, 90);
    assert!(matches!(
        repaired(&frame, PixelRect::whole(&frame)),
        Cow::Borrowed(_)
    ));
}

#[test]
fn lines_edges_and_a_dot_of_three_pixels_are_scene_not_defects() {
    let mut frame = flat(16, 12, 10);
    for col in 2..14 {
        frame.put_pixel(col, 3, image::Luma([200])); // a line one pixel tall, ends included
    }
    for row in 6..12 {
        for col in 8..16 {
            frame.put_pixel(col, row, image::Luma([220])); // a bright corner
        }
    }
    frame.put_pixel(3, 8, image::Luma([230]));
    frame.put_pixel(4, 8, image::Luma([230])); // a dot of three pixels
    frame.put_pixel(3, 9, image::Luma([230]));
    assert!(isolated_defects(&frame, PixelRect::whole(&frame)).is_empty());
}

#[test]
fn a_defect_outside_the_region_is_left_as_it_is() {
    let mut frame = flat(20, 10, 5);
    frame.put_pixel(15, 5, image::Luma([255]));
    let region = PixelRect {
        col0: 0,
        row0: 0,
        col1: 12,
        row1: 10,
    };
    assert!(isolated_defects(&frame, region).is_empty());
}

#[test]
fn a_bounding_rectangle_holds_its_points_with_the_margin_and_stays_in_the_frame() {
    let rect = PixelRect::bounding([[10.2, 5.5], [3.7, 8.0], [7.0, 99.0]], 2, (50, 40)).unwrap();
    assert_eq!(
        rect,
        PixelRect {
            col0: 1,
            row0: 3,
            col1: 14,
            row1: 40
        }
    );
    assert!(PixelRect::bounding(std::iter::empty(), 2, (50, 40)).is_none());
}

#[test]
fn the_renderers_frames_have_no_defect_to_repair() {
    use crate::calib::Calibration;
    use crate::geometry::Pose;
    use crate::sim::render::{Renderer, ResponseCurve, Scene};
    let calib = Calibration::nominal().unwrap();
    let renderer = Renderer::new(&calib);
    let curves = [
        ResponseCurve::Linear,
        ResponseCurve::Srgb,
        ResponseCurve::Gamma(0.4),
    ];
    // The far poses show the print's centre dot as one or two dark pixels in bright light.
    let poses = [
        Pose::new(-1.8, 0.05, 0.1),
        Pose::new(-1.4, 0.2, -0.3),
        Pose::new(-1.7, -0.35, -0.54),
        Pose::new(-2.3, -0.37, 0.52),
        Pose::new(-2.24, 0.3, -0.35),
        Pose::new(-2.2, -0.37, 0.5),
    ];
    let lights_klux = [0.2, 1.0, 5.0, 20.0, 95.0, 120.0];
    for (index, (lux, pose)) in lights_klux.into_iter().zip(poses).enumerate() {
        for curve in curves {
            for (jpeg, defocus_sigma_px) in [(None, 0.0), (Some(60), 0.0), (None, 1.5)] {
                let scene = Scene {
                    response: curve,
                    jpeg_quality: jpeg,
                    vignetting: if jpeg.is_some() { 0.6 } else { 0.0 },
                    defocus_sigma_px,
                    ..Scene::chair_at(pose, lux, 40 + index as u64)
                };
                let frame = renderer.render(&scene).unwrap();
                let defects = isolated_defects(&frame, PixelRect::whole(&frame));
                assert!(
                    defects.is_empty(),
                    "{lux} kLux, {curve:?}, {jpeg:?}, {defocus_sigma_px} px: {} pixels taken for defects, e.g. {:?}",
                    defects.len(),
                    defects.first()
                );
            }
        }
    }
}

proptest! {
    /// Whatever the frame, a pixel changes only to its neighbours' median and only where it
    /// stands above all but one of them by the excess.
    #[test]
    fn only_a_pixel_standing_above_its_neighbours_changes_and_only_to_their_median(
        pixels in proptest::collection::vec(any::<u8>(), 8 * 6),
    ) {
        let frame = GrayImage::from_raw(8, 6, pixels).unwrap();
        let repaired = repaired(&frame, PixelRect::whole(&frame));
        for (col, row, before) in frame.enumerate_pixels() {
            let after = repaired.get_pixel(col, row);
            if after == before {
                continue;
            }
            let mut n: Vec<u8> = (-1i32..=1)
                .flat_map(|dr| (-1i32..=1).map(move |dc| (dc, dr)))
                .filter(|&d| d != (0, 0))
                .map(|(dc, dr)| frame.get_pixel((col as i32 + dc) as u32, (row as i32 + dr) as u32).0[0])
                .collect();
            n.sort_unstable();
            let p = before.0[0];
            prop_assert!(i32::from(p) - i32::from(n[6]) > i32::from(MIN_EXCESS_DN));
            prop_assert_eq!(after.0[0], (u16::from(n[3]) + u16::from(n[4])).div_ceil(2) as u8);
        }
    }
}
