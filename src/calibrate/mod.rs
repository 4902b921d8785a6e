//! Commissioning a camera (the technician's work, PAPER_NOTES "Calibration"): detecting a
//! calibration board in photos, intrinsic calibration (Zhang's start, Levenberg-Marquardt over
//! everything), the extrinsics from marked points of known world position (the paper's Fig. 8),
//! and how well the captured views cover what the lens model needs.
//!
//! Nothing here reads or writes files; `cli::calibrate` and the technician's screen do.

mod chessboard;
mod circles;
mod coverage;
mod extrinsics;
mod grid;
mod intrinsics;
pub mod lens;
mod session;
mod target;
mod zhang;

pub use coverage::{Coverage, ViewShape, board_view_shape, coverage_of, view_shape};
pub use extrinsics::{ExtrinsicSolution, MarkedPoint, PointReport, solve_extrinsics};
pub use grid::TargetMiss;
pub use intrinsics::{IntrinsicSolution, MIN_VIEWS, calibrate_intrinsics};
pub use lens::{INTRINSIC_NAMES, Intrinsics};
pub use session::{CapturedView, IntrinsicSession};
pub use target::{DEFAULT_BOARD, TargetKind, TargetSpec};

use image::GrayImage;

/// Where the calibration screen's photos of the board come from: the simulated site's board
/// (`sim::board_bench`) or, on a vehicle, its camera.
pub trait BoardCamera: Send {
    /// The newest photo.
    fn photo(&self) -> &GrayImage;
    /// The board it shows.
    fn target(&self) -> TargetSpec;
    /// Puts the board somewhere else, where the site can (the simulated site can; a vehicle's
    /// technician moves the real board by hand): false if it cannot.
    fn move_board(&mut self) -> bool;
    /// Offers the camera's newest frame; true if it is now the photo (a live camera), false if
    /// this source makes its own photos (the simulated board).
    fn offer_frame(&mut self, _frame: &GrayImage) -> bool {
        false
    }
}

/// The board photographed by the vehicle's own camera: the newest frame the engine published.
pub struct CameraFrames {
    target: TargetSpec,
    photo: GrayImage,
}

impl CameraFrames {
    /// Frames of `width_px` x `height_px` showing `target`; blank until the first frame.
    pub fn new(target: TargetSpec, width_px: u32, height_px: u32) -> Self {
        Self {
            target,
            photo: GrayImage::new(width_px, height_px),
        }
    }
}

impl BoardCamera for CameraFrames {
    fn photo(&self) -> &GrayImage {
        &self.photo
    }

    fn target(&self) -> TargetSpec {
        self.target
    }

    fn move_board(&mut self) -> bool {
        false
    }

    fn offer_frame(&mut self, frame: &GrayImage) -> bool {
        self.photo.clone_from(frame);
        true
    }
}

/// Errors of the calibration solvers.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CalibrateError {
    /// Fewer usable views than the solver needs.
    #[error("{found} usable views; calibration needs at least {needed}")]
    TooFewViews { found: usize, needed: usize },
    /// Fewer marked points than a pose needs.
    #[error("{found} marked points; the camera's pose needs at least {needed}")]
    TooFewPoints { found: usize, needed: usize },
    /// The data do not determine the solution (all views alike, points on a line).
    #[error("the data do not determine the calibration: {0}")]
    Degenerate(&'static str),
    /// The refinement ended on non-finite values.
    #[error("the least-squares refinement diverged")]
    Diverged,
}

/// Finds the board in a photo: its features' pixels in OpenCV's order.
pub fn detect_target(image: &GrayImage, spec: &TargetSpec) -> Result<Vec<[f64; 2]>, TargetMiss> {
    match spec.kind {
        TargetKind::Chessboard => chessboard::detect_chessboard(image, spec),
        TargetKind::Circles | TargetKind::AsymmetricCircles => {
            circles::detect_circle_grid(image, spec)
        }
    }
}
