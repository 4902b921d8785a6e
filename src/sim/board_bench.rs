//! The simulated site's calibration board: what the technician's screen photographs when there
//! is no camera. "Move board" puts it at another random pose in view; each photo has the
//! imperfections of a real one (uneven light, slight defocus, a gamma response, sensor noise).

use crate::calibrate::{BoardCamera, Intrinsics, TargetSpec};
use crate::camera::CameraModel;
use crate::sim::render::ResponseCurve;
use crate::sim::render::board::{BoardShot, random_board_pose, render_board};
use image::GrayImage;

/// The board the simulated site shows: the screen's default.
pub const SIMULATED_BOARD: TargetSpec = crate::calibrate::DEFAULT_BOARD;

/// A board in front of the simulated camera.
pub struct BoardBench {
    camera: CameraModel,
    spec: TargetSpec,
    moves: u64,
    photo: GrayImage,
}

impl BoardBench {
    /// The board at its first pose, seen through `lens` (the simulated camera's true lens).
    pub fn new(lens: &Intrinsics, spec: TargetSpec) -> Self {
        let camera = lens.camera_model();
        let photo = GrayImage::new(lens.width_px, lens.height_px);
        let mut bench = Self {
            camera,
            spec,
            moves: 0,
            photo,
        };
        bench.photograph();
        bench
    }

    /// Photographs the board where it is.
    fn photograph(&mut self) {
        if let Some(pose) = random_board_pose(&self.camera, &self.spec, self.moves) {
            let shot = BoardShot {
                light_gradient: 0.4,
                defocus_sigma_px: 0.6,
                response: ResponseCurve::Gamma(0.7),
                ..BoardShot::plain(pose, self.moves)
            };
            self.photo = render_board(&self.camera, &self.spec, &shot);
        }
    }
}

impl BoardCamera for BoardBench {
    fn photo(&self) -> &GrayImage {
        &self.photo
    }

    fn target(&self) -> TargetSpec {
        self.spec
    }

    /// Moves the board to the next random pose and photographs it.
    fn move_board(&mut self) -> bool {
        self.moves += 1;
        self.photograph();
        true
    }
}
