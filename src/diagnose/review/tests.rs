//! Tests of the review thread's pieces: candidate marks, previews, window outlines.
use super::*;
use crate::calib::Calibration;
use crate::vision::not_found::Strongest;

fn nominal() -> (Calibration, CameraModel) {
    let calib = Calibration::nominal().unwrap();
    let camera = CameraModel::new(&calib.camera);
    (calib, camera)
}

#[test]
fn a_rejected_candidate_is_marked_where_it_matched_with_its_gate() {
    let (calib, camera) = nominal();
    let plane_z_m = calib.site.fiducial_height_m;
    let handoff = calib.site.handoff_pose;
    let at_m = [handoff.x_m, handoff.y_m + 0.1];
    let best = Rejected {
        world_xy_m: at_m,
        zncc: 0.66,
        gate: Gate::Score,
        threshold: 0.7,
        ..Rejected::default()
    };
    let outcome: Outcome = Err(NotFound::NoCandidate {
        best: Some(best),
        expansions: 0,
    });
    let marks = candidate_marks(&outcome, &camera, plane_z_m);
    let expected = camera
        .project(Vector3::new(at_m[0], at_m[1], plane_z_m))
        .unwrap();
    assert_eq!(marks.len(), 1);
    assert_eq!(marks[0].pixel, expected);
    assert_eq!(marks[0].verdict, MarkVerdict::Rejected(Gate::Score));
    assert_eq!(marks[0].second_zncc, None, "no margin was computed for it");
    let nothing: Outcome = Err(NotFound::NoCandidate {
        best: None,
        expansions: 2,
    });
    assert!(candidate_marks(&nothing, &camera, plane_z_m).is_empty());
}

#[test]
fn an_unpaired_candidate_is_marked_with_the_partner_a_test_refused() {
    let (calib, camera) = nominal();
    let plane_z_m = calib.site.fiducial_height_m;
    let handoff = calib.site.handoff_pose;
    let partner = Rejected {
        world_xy_m: [handoff.x_m, handoff.y_m - 0.3],
        zncc: 0.9,
        gate: Gate::Compression,
        threshold: 2.5,
        ..Rejected::default()
    };
    let outcome: Outcome = Err(NotFound::NoValidPair {
        candidates: 1,
        strongest: Strongest {
            world_xy_m: [handoff.x_m, handoff.y_m + 0.3],
            zncc: 0.95,
            margin: 0.5,
            contrast_dn: 4.0,
        },
        closest_spacing_error_m: None,
        unlike_pairs: 0,
        turned_pairs: 0,
        outshone_pairs: 0,
        partner_refused: Some(Box::new(partner)),
        expansions: 2,
    });
    let verdicts: Vec<MarkVerdict> = candidate_marks(&outcome, &camera, plane_z_m)
        .iter()
        .map(|m| m.verdict)
        .collect();
    assert_eq!(
        verdicts,
        [
            MarkVerdict::Unpaired,
            MarkVerdict::Rejected(Gate::Compression)
        ]
    );
}

#[test]
fn a_preview_halves_the_frame_keeps_its_clipped_blocks_and_counts_every_pixel() {
    let mut frame = GrayImage::from_fn(64, 32, |u, _| image::Luma([(u * 2) as u8]));
    frame.put_pixel(63, 31, image::Luma([255]));
    let preview = FramePreview::of(&frame);
    assert_eq!(preview.image.dimensions(), (32, 16));
    // The block of columns 2 and 3 holds 4 and 6: its mean is 5.
    assert_eq!(preview.image.get_pixel(1, 0)[0], 5);
    let clipped: Vec<usize> = (0..32 * 16).filter(|i| preview.clipped(*i)).collect();
    assert_eq!(clipped, vec![32 * 16 - 1]);
    assert_eq!(preview.histogram.iter().sum::<u64>(), 64 * 32);
    assert_eq!(preview.histogram[HISTOGRAM_BINS - 1], 1);
}

#[test]
fn the_handoff_window_outline_is_closed_and_in_the_image() {
    let (calib, camera) = nominal();
    let tracker = Tracker::new(Vision::new(&calib), TrackConfig::default());
    let windows = windows_searched(&tracker);
    assert_eq!(windows.len(), 1, "localising searches the handoff window");
    let outline = outline_px(&camera, &windows[0], calib.site.fiducial_height_m);
    assert_eq!(outline.len(), 4 * OUTLINE_SAMPLES + 1);
    assert_eq!(outline.first(), outline.last());
    assert!(outline.iter().all(|p| camera.contains(*p)), "{outline:?}");
}
