//! Intrinsic calibration from views of a flat board: Zhang's start ([`super::zhang`]), then
//! Levenberg-Marquardt over every intrinsic, the five distortion terms and each view's pose,
//! with analytic Jacobians; then what OpenCV's `calibrateCameraExtended` reports (RMS, per-view
//! RMS, a standard deviation per parameter) and the views whose error stands out, left out.

use super::CalibrateError;
use super::lens::{
    INTRINSIC_PARAMETERS, Intrinsics, rotated_point_jacobian, rotation_from_vector,
    vector_from_rotation,
};
use super::zhang::{homography, initial_intrinsics, pose_from_homography};
use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::{DMatrix, DVector, Dyn, Isometry3, Owned, Vector3};

/// Views a calibration needs at least (Zhang's closed form needs three).
pub const MIN_VIEWS: usize = 3;
/// Pose parameters of a view: rotation vector, translation.
const POSE_PARAMETERS: usize = 6;
/// A view is left out when its RMS exceeds this multiple of the median view's RMS...
const OUTLIER_VIEW_FACTOR: f64 = 3.0;
/// ...and this absolute error, pixels (so that a set of excellent views keeps them all).
const OUTLIER_VIEW_FLOOR_PX: f64 = 0.5;
/// Levenberg-Marquardt's relative tolerances (MINPACK's meaning), tighter than the default so
/// that the intrinsics converge well below their own uncertainty.
const SOLVER_TOLERANCE: f64 = 1e-12;
/// The coarse pass of the refinement uses every this many points of a view...
const COARSE_STRIDE: usize = 3;
/// ...when that leaves at least this many (a 4 x 11 grid leaves 15).
const MIN_COARSE_POINTS: usize = 12;

/// A solved intrinsic calibration.
#[derive(Debug, Clone)]
pub struct IntrinsicSolution {
    pub lens: Intrinsics,
    /// One standard deviation per parameter ([`super::lens::INTRINSIC_NAMES`] order), from the
    /// covariance `s^2 (J^T J)^-1`, `s^2` the residuals' variance (as OpenCV's).
    pub std_dev: [f64; INTRINSIC_PARAMETERS],
    /// Root mean square of the reprojection error over every point of the views used, px.
    pub rms_px: f64,
    /// Per view given: its RMS if it was used, `None` if it was left out.
    pub view_rms_px: Vec<Option<f64>>,
    /// Per view given: its pose (`camera_from_board`) if it was used.
    pub camera_from_board: Vec<Option<Isometry3<f64>>>,
    /// The views left out, with the RMS that made them stand out, px.
    pub rejected: Vec<(usize, f64)>,
}

/// Calibrates from views of one board: `object_m` the board's features (plane z = 0, metres),
/// each view the same features' pixels in the same order.
pub fn calibrate_intrinsics(
    object_m: &[[f64; 2]],
    views: &[Vec<[f64; 2]>],
    width_px: u32,
    height_px: u32,
) -> Result<IntrinsicSolution, CalibrateError> {
    let mut used: Vec<usize> = (0..views.len()).collect();
    let mut rejected = Vec::new();
    loop {
        if used.len() < MIN_VIEWS {
            return Err(CalibrateError::TooFewViews {
                found: used.len(),
                needed: MIN_VIEWS,
            });
        }
        let chosen: Vec<&[[f64; 2]]> = used.iter().map(|&v| views[v].as_slice()).collect();
        let bundle = solve(object_m, &chosen, width_px, height_px)?;
        let view_rms = bundle.view_rms();
        match standout_view(&view_rms) {
            Some(worst) if used.len() > MIN_VIEWS => {
                rejected.push((used[worst], view_rms[worst]));
                used.remove(worst);
            }
            _ => return Ok(bundle.into_solution(&used, views.len(), rejected, &view_rms)),
        }
    }
}

/// The view whose RMS is far above the others', if any.
fn standout_view(view_rms: &[f64]) -> Option<usize> {
    let mut sorted = view_rms.to_vec();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[sorted.len() / 2];
    let (worst, &rms) = view_rms
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))?;
    (rms > OUTLIER_VIEW_FACTOR * median && rms > OUTLIER_VIEW_FLOOR_PX).then_some(worst)
}

/// Zhang's start and the Levenberg-Marquardt refinement over the chosen views.
fn solve(
    object_m: &[[f64; 2]],
    views: &[&[[f64; 2]]],
    width_px: u32,
    height_px: u32,
) -> Result<Bundle, CalibrateError> {
    let homographies = views
        .iter()
        .map(|pixels| homography(object_m, pixels))
        .collect::<Option<Vec<_>>>()
        .ok_or(CalibrateError::Degenerate(
            "a view's points do not fix a homography",
        ))?;
    let lens = initial_intrinsics(&homographies, width_px, height_px).ok_or(
        CalibrateError::Degenerate("the views do not fix the focal length"),
    )?;
    let mut params = lens.to_parameters().to_vec();
    for h in &homographies {
        let pose = pose_from_homography(h, &lens).ok_or(CalibrateError::Degenerate(
            "a view's pose cannot be recovered",
        ))?;
        params.extend(vector_from_rotation(&pose.rotation.to_rotation_matrix()).iter());
        params.extend(pose.translation.vector.iter());
    }
    let object: Vec<Vector3<f64>> = object_m
        .iter()
        .map(|p| Vector3::new(p[0], p[1], 0.0))
        .collect();
    let every = |k: usize| k.is_multiple_of(COARSE_STRIDE);
    let coarse = Bundle {
        object: decimated(&object, every),
        views: views.iter().map(|v| decimated(v, every)).collect(),
        template: lens,
        params: DVector::from_vec(params),
    };
    // Most of the way on every third point (a third of the cost an iteration), the rest on all.
    let params = if coarse.object.len() >= MIN_COARSE_POINTS {
        minimise(coarse).params
    } else {
        coarse.params
    };
    let bundle = minimise(Bundle {
        object,
        views: views.iter().map(|v| v.to_vec()).collect(),
        template: lens,
        params,
    });
    if bundle.params.iter().all(|p| p.is_finite()) && bundle.residuals().is_some() {
        Ok(bundle)
    } else {
        Err(CalibrateError::Diverged)
    }
}

fn decimated<T: Copy>(items: &[T], keep: impl Fn(usize) -> bool) -> Vec<T> {
    items
        .iter()
        .enumerate()
        .filter(|(k, _)| keep(*k))
        .map(|(_, item)| *item)
        .collect()
}

fn minimise(bundle: Bundle) -> Bundle {
    let (bundle, report) = LevenbergMarquardt::new()
        .with_ftol(SOLVER_TOLERANCE)
        .with_xtol(SOLVER_TOLERANCE)
        .minimize(bundle);
    log::debug!(
        "Levenberg-Marquardt on {} points x {} views: {} evaluations, {:?}",
        bundle.object.len(),
        bundle.views.len(),
        report.number_of_evaluations,
        report.termination
    );
    bundle
}

/// The least-squares problem: residuals `project(R_v P + t_v) - pixel` over views v, points P.
struct Bundle {
    object: Vec<Vector3<f64>>,
    views: Vec<Vec<[f64; 2]>>,
    /// The image size (the parameters are in `params`).
    template: Intrinsics,
    params: DVector<f64>,
}

impl Bundle {
    fn lens(&self) -> Intrinsics {
        self.template
            .with_parameters(&self.params.as_slice()[..INTRINSIC_PARAMETERS])
    }

    /// The rotation vector and translation of view `v`.
    fn pose_parameters(&self, v: usize) -> (Vector3<f64>, Vector3<f64>) {
        let at = INTRINSIC_PARAMETERS + POSE_PARAMETERS * v;
        let p = &self.params;
        (
            Vector3::new(p[at], p[at + 1], p[at + 2]),
            Vector3::new(p[at + 3], p[at + 4], p[at + 5]),
        )
    }

    fn camera_from_board(&self, v: usize) -> Isometry3<f64> {
        let (rotation, translation) = self.pose_parameters(v);
        Isometry3::from_parts(
            translation.into(),
            nalgebra::UnitQuaternion::from_rotation_matrix(&rotation_from_vector(&rotation)),
        )
    }

    fn view_rms(&self) -> Vec<f64> {
        let residuals = self.residuals().unwrap_or_default();
        let per_view = 2 * self.object.len();
        residuals
            .as_slice()
            .chunks(per_view)
            .map(|r| (r.iter().map(|e| e * e).sum::<f64>() / self.object.len() as f64).sqrt())
            .collect()
    }

    fn into_solution(
        self,
        used: &[usize],
        given: usize,
        rejected: Vec<(usize, f64)>,
        view_rms: &[f64],
    ) -> IntrinsicSolution {
        let residuals = self.residuals().unwrap_or_default();
        let points = residuals.len() / 2;
        let squared: f64 = residuals.iter().map(|e| e * e).sum();
        let mut solution = IntrinsicSolution {
            lens: self.lens(),
            std_dev: standard_deviations(&self, squared),
            rms_px: (squared / points.max(1) as f64).sqrt(),
            view_rms_px: vec![None; given],
            camera_from_board: vec![None; given],
            rejected,
        };
        for (k, &v) in used.iter().enumerate() {
            solution.view_rms_px[v] = Some(view_rms[k]);
            solution.camera_from_board[v] = Some(self.camera_from_board(k));
        }
        solution
    }
}

/// `sqrt(diag(s^2 (J^T J)^-1))` for the intrinsics, `s^2 = SSE / (residuals - parameters)`.
fn standard_deviations(bundle: &Bundle, squared_error: f64) -> [f64; INTRINSIC_PARAMETERS] {
    let mut std_dev = [f64::NAN; INTRINSIC_PARAMETERS];
    let Some(jacobian) = bundle.jacobian() else {
        return std_dev;
    };
    let redundancy = jacobian.nrows().saturating_sub(jacobian.ncols());
    if redundancy == 0 {
        return std_dev;
    }
    let variance = squared_error / redundancy as f64;
    if let Some(inverse) = (jacobian.transpose() * &jacobian).try_inverse() {
        for (k, s) in std_dev.iter_mut().enumerate() {
            *s = (variance * inverse[(k, k)]).max(0.0).sqrt();
        }
    }
    std_dev
}

impl LeastSquaresProblem<f64, Dyn, Dyn> for Bundle {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, x: &DVector<f64>) {
        self.params.copy_from(x);
    }

    fn params(&self) -> DVector<f64> {
        self.params.clone()
    }

    fn residuals(&self) -> Option<DVector<f64>> {
        let lens = self.lens();
        let mut residuals = Vec::with_capacity(2 * self.object.len() * self.views.len());
        for (v, pixels) in self.views.iter().enumerate() {
            let (rotation, translation) = self.pose_parameters(v);
            let rotation = rotation_from_vector(&rotation);
            for (point, pixel) in self.object.iter().zip(pixels.iter()) {
                let projected = lens.project(&(rotation * point + translation))?;
                residuals.extend([projected.x - pixel[0], projected.y - pixel[1]]);
            }
        }
        Some(DVector::from_vec(residuals))
    }

    fn jacobian(&self) -> Option<DMatrix<f64>> {
        let lens = self.lens();
        let rows = 2 * self.object.len() * self.views.len();
        let mut jacobian = DMatrix::zeros(rows, self.params.len());
        for v in 0..self.views.len() {
            let (rotation_vector, translation) = self.pose_parameters(v);
            let rotation = rotation_from_vector(&rotation_vector);
            let column = INTRINSIC_PARAMETERS + POSE_PARAMETERS * v;
            for (k, point) in self.object.iter().enumerate() {
                let row = 2 * (v * self.object.len() + k);
                let (_, d) = lens.project_with_jacobians(&(rotation * point + translation))?;
                let d_rotation = d.point * rotated_point_jacobian(&rotation_vector, point);
                jacobian
                    .view_mut((row, 0), (2, INTRINSIC_PARAMETERS))
                    .copy_from(&d.intrinsics);
                jacobian
                    .view_mut((row, column), (2, 3))
                    .copy_from(&d_rotation);
                jacobian
                    .view_mut((row, column + 3), (2, 3))
                    .copy_from(&d.point);
            }
        }
        Some(jacobian)
    }
}
