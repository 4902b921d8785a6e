//! A technician's intrinsic calibration in progress: the views captured so far, their coverage,
//! and the solution once Calibrate is pressed. The calibration screen drives it; it knows
//! nothing of screens.

use super::coverage::{Coverage, ViewShape, board_view_shape, coverage_of};
use super::extrinsics::{MarkedPoint, solve_extrinsics};
use super::intrinsics::{IntrinsicSolution, calibrate_intrinsics};
use super::{CalibrateError, Intrinsics, TargetSpec};

/// One captured view: the board's features in OpenCV's order and the view's shape.
#[derive(Debug, Clone)]
pub struct CapturedView {
    pub pixels: Vec<[f64; 2]>,
    pub shape: ViewShape,
}

/// Views captured of one board through one camera.
#[derive(Debug, Clone)]
pub struct IntrinsicSession {
    pub spec: TargetSpec,
    pub width_px: u32,
    pub height_px: u32,
    views: Vec<CapturedView>,
    solution: Option<IntrinsicSolution>,
}

impl IntrinsicSession {
    pub fn new(spec: TargetSpec, width_px: u32, height_px: u32) -> Self {
        Self {
            spec,
            width_px,
            height_px,
            views: Vec::new(),
            solution: None,
        }
    }

    pub fn views(&self) -> &[CapturedView] {
        &self.views
    }

    /// Adds a view (the board's pixels from detection). A new view makes the last solution stale.
    pub fn capture(&mut self, pixels: Vec<[f64; 2]>) {
        let shape = board_view_shape(&self.spec, &pixels, self.width_px, self.height_px);
        self.views.push(CapturedView { pixels, shape });
        self.solution = None;
    }

    /// Removes view `index` (a tap on it), if there is one.
    pub fn remove(&mut self, index: usize) {
        if index < self.views.len() {
            self.views.remove(index);
            self.solution = None;
        }
    }

    pub fn coverage(&self) -> Coverage {
        let shapes: Vec<ViewShape> = self.views.iter().map(|v| v.shape).collect();
        coverage_of(&shapes)
    }

    /// Solves from the views captured.
    pub fn calibrate(&mut self) -> Result<&IntrinsicSolution, CalibrateError> {
        let views: Vec<Vec<[f64; 2]>> = self.views.iter().map(|v| v.pixels.clone()).collect();
        let solution = calibrate_intrinsics(
            &self.spec.object_points_m(),
            &views,
            self.width_px,
            self.height_px,
        )?;
        Ok(self.solution.insert(solution))
    }

    /// How well `lens` fits the captured views: the RMS reprojection error over all their
    /// points, each view's board pose fitted to it (so that the calibration in use and a new
    /// one are judged on the same photos). `None` without views or if a view cannot be fitted.
    pub fn rms_with(&self, lens: &Intrinsics) -> Option<f64> {
        let object = self.spec.object_points_m();
        let mut squared = 0.0;
        let mut points = 0;
        for view in &self.views {
            let marked: Vec<MarkedPoint> = object
                .iter()
                .zip(&view.pixels)
                .map(|(board, pixel)| MarkedPoint {
                    world_m: [board[0], board[1], 0.0],
                    pixel: *pixel,
                })
                .collect();
            let fit = solve_extrinsics(lens, &marked).ok()?;
            squared += fit
                .points
                .iter()
                .map(|p| p.error_px * p.error_px)
                .sum::<f64>();
            points += fit.points.len();
        }
        (points > 0).then(|| (squared / points as f64).sqrt())
    }

    /// The solution for the views as they are now (`None` before Calibrate or after a change).
    pub fn solution(&self) -> Option<&IntrinsicSolution> {
        self.solution.as_ref()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_true_lens_fits_captured_views_better_than_a_wrong_one() {
        use crate::calibrate::BoardCamera;
        use crate::sim::board_bench::{BoardBench, SIMULATED_BOARD};
        let truth = Intrinsics::of_camera(&crate::calib::Calibration::nominal().unwrap().camera);
        let mut bench = BoardBench::new(&truth, SIMULATED_BOARD);
        let mut session = IntrinsicSession::new(SIMULATED_BOARD, truth.width_px, truth.height_px);
        while session.views().len() < 3 {
            if let Ok(pixels) = super::super::detect_target(bench.photo(), &SIMULATED_BOARD) {
                session.capture(pixels);
            }
            bench.move_board();
        }
        let wrong = Intrinsics {
            fx: truth.fx * 1.02,
            ..truth
        };
        let (right_px, wrong_px) = (
            session.rms_with(&truth).unwrap(),
            session.rms_with(&wrong).unwrap(),
        );
        assert!(right_px < 0.1, "{right_px}");
        assert!(wrong_px > 3.0 * right_px, "{wrong_px} against {right_px}");
    }

    #[test]
    fn a_live_camera_takes_each_offered_frame_as_its_photo_and_cannot_move_the_board() {
        use crate::calibrate::{BoardCamera, CameraFrames, DEFAULT_BOARD};
        let mut camera = CameraFrames::new(DEFAULT_BOARD, 4, 3);
        let frame = image::GrayImage::from_pixel(4, 3, image::Luma([77]));
        assert!(camera.offer_frame(&frame));
        assert_eq!(camera.photo(), &frame);
        assert!(!camera.move_board());
        assert_eq!(camera.target(), DEFAULT_BOARD);
    }

    #[test]
    fn capturing_or_removing_a_view_makes_the_solution_stale() {
        let spec = TargetSpec::parse("circles:3x3:0.1").unwrap();
        let mut session = IntrinsicSession::new(spec, 640, 480);
        let pixels: Vec<[f64; 2]> = spec
            .layout_units()
            .iter()
            .map(|[x, y]| [100.0 + 50.0 * *x as f64, 100.0 + 50.0 * *y as f64])
            .collect();
        session.capture(pixels.clone());
        assert!(matches!(
            session.calibrate(),
            Err(CalibrateError::TooFewViews { found: 1, .. })
        ));
        session.capture(pixels);
        assert_eq!(session.views().len(), 2);
        session.remove(0);
        session.remove(7);
        assert_eq!(session.views().len(), 1);
        assert!(session.solution().is_none());
    }
}
