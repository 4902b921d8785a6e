//! Chessboard detection, by the `calib-targets-chessboard` crate: ChESS X-junction corners with
//! sub-pixel positions, labelled by a detector that accepts missing corners but not wrong ones
//! (each label is checked by independent geometric invariants). This module only asks it for the
//! whole board and puts its labels in OpenCV's order.

use super::grid::{Labelled, TargetMiss, order_as_board};
use super::target::TargetSpec;
use calib_targets_chessboard::{
    ChessboardDetector, ChessboardParams, GrayImageView, default_chess_config, detect_corners,
};
use image::GrayImage;

/// Finds the board's inner corners and returns them in OpenCV's order.
pub fn detect_chessboard(
    image: &GrayImage,
    spec: &TargetSpec,
) -> Result<Vec<[f64; 2]>, TargetMiss> {
    const WHAT: &str = "corners";
    let view = GrayImageView {
        width: image.width() as usize,
        height: image.height() as usize,
        data: image.as_raw(),
    };
    let corners = detect_corners(&view, &default_chess_config());
    if corners.len() < spec.feature_count() {
        return Err(TargetMiss::TooFewFeatures {
            what: WHAT,
            found: corners.len(),
            needed: spec.feature_count(),
        });
    }
    // The detector's own floor on labelled corners; a partial board is refused below, with
    // its count.
    let detector = ChessboardDetector::new(ChessboardParams::default())
        .map_err(|_| TargetMiss::NoLattice { what: WHAT })?;
    let detection = detector
        .detect(&corners)
        .ok_or(TargetMiss::NoLattice { what: WHAT })?;
    let labelled: Vec<Labelled> = detection
        .corners
        .iter()
        .map(|c| Labelled {
            lattice: [i64::from(c.grid.u), i64::from(c.grid.v)],
            pixel: [f64::from(c.position.x), f64::from(c.position.y)],
        })
        .collect();
    order_as_board(spec, &labelled, WHAT)
}
