//! A technician's intrinsic calibration in progress: the views captured so far, their coverage,
//! and the solution once Calibrate is pressed. The calibration screen drives it; it knows
//! nothing of screens.

use super::coverage::{Coverage, ViewShape, board_view_shape, coverage_of};
use super::intrinsics::{IntrinsicSolution, calibrate_intrinsics};
use super::{CalibrateError, TargetSpec};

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

    /// The solution for the views as they are now (`None` before Calibrate or after a change).
    pub fn solution(&self) -> Option<&IntrinsicSolution> {
        self.solution.as_ref()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
