//! The camera's pose from marked image points of known world position (the paper's Fig. 8):
//! SQPnP (the `sqpnp` crate) on subsets for a consensus that a wrongly marked point cannot
//! sway, Levenberg-Marquardt over the consensus (the maximum-likelihood pose under pixel noise),
//! then per point the reprojection error in pixels and in millimetres on its own horizontal
//! plane.

use super::CalibrateError;
use super::lens::{Intrinsics, rotated_point_jacobian, rotation_from_vector, vector_from_rotation};
use crate::camera::CameraModel;
use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::{DMatrix, DVector, Dyn, Matrix3, Owned, Rotation3, Vector2, Vector3};
use rand::{SeedableRng, rngs::SmallRng, seq::index::sample};

/// A pose needs four points at least (SQPnP's minimum).
pub const MIN_POINTS: usize = 4;
/// Points per consensus sample: more than the minimum, so that a sample's pose is stable.
const SAMPLE_POINTS: usize = 5;
/// Consensus samples drawn (all of them for small sets, seeded so results repeat).
const SAMPLES: usize = 300;
/// A point farther than this from its reprojection is outside the consensus, pixels: well above
/// a careful mark's ~1 px, well below a wrong landmark's tens.
pub const OUTLIER_THRESHOLD_PX: f64 = 6.0;
const SAMPLING_SEED: u64 = 8;

/// One marked point: where it is in the world and where the technician put it in the image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MarkedPoint {
    pub world_m: [f64; 3],
    pub pixel: [f64; 2],
}

/// The Fig. 8 figures of one point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointReport {
    pub reprojected: [f64; 2],
    pub error_px: f64,
    /// Horizontal distance between the world point and where the ray through its marked pixel
    /// meets the point's own plane z = const, millimetres (`None` if that ray misses it).
    pub error_mm: Option<f64>,
    pub outlier: bool,
}

/// The solved pose.
#[derive(Debug, Clone)]
pub struct ExtrinsicSolution {
    /// `Pc = rotation P + translation` (camera.json's `world_to_camera`).
    pub rotation: Matrix3<f64>,
    pub translation: Vector3<f64>,
    pub camera_position_m: Vector3<f64>,
    /// Root mean square reprojection error over the consensus, pixels.
    pub rms_px: f64,
    pub inliers: usize,
    pub points: Vec<PointReport>,
}

/// Solves the camera's pose from marked points with the given intrinsics.
pub fn solve_extrinsics(
    lens: &Intrinsics,
    points: &[MarkedPoint],
) -> Result<ExtrinsicSolution, CalibrateError> {
    if points.len() < MIN_POINTS {
        return Err(CalibrateError::TooFewPoints {
            found: points.len(),
            needed: MIN_POINTS,
        });
    }
    let camera = lens.camera_model();
    let normalised: Vec<Vector2<f64>> = points
        .iter()
        .map(|p| {
            camera.undistort(Vector2::new(
                (p.pixel[0] - lens.cx) / lens.fx,
                (p.pixel[1] - lens.cy) / lens.fy,
            ))
        })
        .collect();
    let start = consensus_pose(lens, points, &normalised)?;
    let inliers = within_threshold(lens, points, &start);
    let pose = refine(lens, points, &inliers, start)?;
    let inliers = within_threshold(lens, points, &pose);
    let pose = refine(lens, points, &inliers, pose)?;
    Ok(report(lens, points, &inliers, pose))
}

/// A pose as rotation vector and translation (`Pc = R(r) P + t`).
type Pose = (Vector3<f64>, Vector3<f64>);

/// SQPnP on every point, then on seeded samples; the pose with the most points within
/// [`OUTLIER_THRESHOLD_PX`] (ties: the lower total error) wins.
fn consensus_pose(
    lens: &Intrinsics,
    points: &[MarkedPoint],
    normalised: &[Vector2<f64>],
) -> Result<Pose, CalibrateError> {
    let all: Vec<usize> = (0..points.len()).collect();
    let mut candidates: Vec<Vec<usize>> = vec![all];
    if points.len() > SAMPLE_POINTS {
        let mut rng = SmallRng::seed_from_u64(SAMPLING_SEED);
        candidates
            .extend((0..SAMPLES).map(|_| sample(&mut rng, points.len(), SAMPLE_POINTS).into_vec()));
    }
    candidates
        .iter()
        .filter_map(|subset| sqpnp_pose(points, normalised, subset))
        .map(|pose| {
            let errors: Vec<f64> = points
                .iter()
                .map(|p| reprojection_error(lens, p, &pose))
                .collect();
            let inliers = errors
                .iter()
                .filter(|e| **e <= OUTLIER_THRESHOLD_PX)
                .count();
            let total: f64 = errors.iter().map(|e| e.min(OUTLIER_THRESHOLD_PX)).sum();
            (pose, inliers, total)
        })
        .max_by(|a, b| a.1.cmp(&b.1).then(b.2.total_cmp(&a.2)))
        .map(|(pose, _, _)| pose)
        .ok_or(CalibrateError::Degenerate("no pose fits the marked points"))
}

fn sqpnp_pose(
    points: &[MarkedPoint],
    normalised: &[Vector2<f64>],
    subset: &[usize],
) -> Option<Pose> {
    let world: Vec<glam::Vec3> = subset
        .iter()
        .map(|&k| {
            let [x, y, z] = points[k].world_m;
            glam::Vec3::new(x as f32, y as f32, z as f32)
        })
        .collect();
    let image: Vec<glam::Vec2> = subset
        .iter()
        .map(|&k| glam::Vec2::new(normalised[k].x as f32, normalised[k].y as f32))
        .collect();
    let mut solver = sqpnp::Solver::<sqpnp::DefaultParameters>::new();
    if !solver.solve(&world, &image, None) {
        return None;
    }
    let solution = solver.best_solution()?;
    let m = solution.rotation_matrix().to_cols_array();
    let rotation = Matrix3::from_column_slice(&m.map(f64::from));
    let t = solution.translation();
    let rotation = Rotation3::from_matrix(&rotation);
    Some((
        vector_from_rotation(&rotation),
        Vector3::new(f64::from(t.x), f64::from(t.y), f64::from(t.z)),
    ))
}

fn reprojection_error(lens: &Intrinsics, point: &MarkedPoint, pose: &Pose) -> f64 {
    let world = Vector3::from(point.world_m);
    lens.project(&(rotation_from_vector(&pose.0) * world + pose.1))
        .map_or(f64::INFINITY, |p| (p - Vector2::from(point.pixel)).norm())
}

fn within_threshold(lens: &Intrinsics, points: &[MarkedPoint], pose: &Pose) -> Vec<usize> {
    (0..points.len())
        .filter(|&k| reprojection_error(lens, &points[k], pose) <= OUTLIER_THRESHOLD_PX)
        .collect()
}

/// Levenberg-Marquardt over the pose on the chosen points: the maximum-likelihood pose for
/// Gaussian pixel noise.
fn refine(
    lens: &Intrinsics,
    points: &[MarkedPoint],
    chosen: &[usize],
    start: Pose,
) -> Result<Pose, CalibrateError> {
    if chosen.len() < MIN_POINTS {
        return Err(CalibrateError::Degenerate(
            "fewer than four points agree on one pose",
        ));
    }
    let problem = PoseProblem {
        lens: *lens,
        points: chosen.iter().map(|&k| points[k]).collect(),
        params: DVector::from_iterator(6, start.0.iter().chain(start.1.iter()).copied()),
    };
    let (problem, _) = LevenbergMarquardt::new()
        .with_ftol(1e-15)
        .with_xtol(1e-15)
        .minimize(problem);
    let p = &problem.params;
    p.iter()
        .all(|v| v.is_finite())
        .then(|| {
            (
                Vector3::new(p[0], p[1], p[2]),
                Vector3::new(p[3], p[4], p[5]),
            )
        })
        .ok_or(CalibrateError::Diverged)
}

fn report(
    lens: &Intrinsics,
    points: &[MarkedPoint],
    inliers: &[usize],
    pose: Pose,
) -> ExtrinsicSolution {
    let rotation = *rotation_from_vector(&pose.0).matrix();
    let camera = CameraModel::new(&lens.with_pose(rotation, pose.1));
    let reports: Vec<PointReport> = points
        .iter()
        .enumerate()
        .map(|(k, point)| {
            let world = Vector3::from(point.world_m);
            let reprojected = lens
                .project(&(rotation * world + pose.1))
                .map_or([f64::NAN; 2], |p| [p.x, p.y]);
            let error_mm = camera
                .pixel_to_plane(point.pixel, point.world_m[2])
                .map(|[x, y]| 1000.0 * (x - world.x).hypot(y - world.y));
            PointReport {
                reprojected,
                error_px: (reprojected[0] - point.pixel[0]).hypot(reprojected[1] - point.pixel[1]),
                error_mm,
                outlier: !inliers.contains(&k),
            }
        })
        .collect();
    let squared: f64 = inliers.iter().map(|&k| reports[k].error_px.powi(2)).sum();
    ExtrinsicSolution {
        rotation,
        translation: pose.1,
        camera_position_m: -rotation.transpose() * pose.1,
        rms_px: (squared / inliers.len().max(1) as f64).sqrt(),
        inliers: inliers.len(),
        points: reports,
    }
}

/// Residuals `project(R(r) P + t) - pixel` over the chosen points.
struct PoseProblem {
    lens: Intrinsics,
    points: Vec<MarkedPoint>,
    params: DVector<f64>,
}

impl PoseProblem {
    fn pose(&self) -> Pose {
        let p = &self.params;
        (
            Vector3::new(p[0], p[1], p[2]),
            Vector3::new(p[3], p[4], p[5]),
        )
    }
}

impl LeastSquaresProblem<f64, Dyn, Dyn> for PoseProblem {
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
        let (r, t) = self.pose();
        let rotation = rotation_from_vector(&r);
        let mut residuals = Vec::with_capacity(2 * self.points.len());
        for point in &self.points {
            let p = self
                .lens
                .project(&(rotation * Vector3::from(point.world_m) + t))?;
            residuals.extend([p.x - point.pixel[0], p.y - point.pixel[1]]);
        }
        Some(DVector::from_vec(residuals))
    }

    fn jacobian(&self) -> Option<DMatrix<f64>> {
        let (r, t) = self.pose();
        let rotation = rotation_from_vector(&r);
        let mut jacobian = DMatrix::zeros(2 * self.points.len(), 6);
        for (k, point) in self.points.iter().enumerate() {
            let world = Vector3::from(point.world_m);
            let (_, d) = self.lens.project_with_jacobians(&(rotation * world + t))?;
            let d_rotation = d.point * rotated_point_jacobian(&r, &world);
            jacobian.view_mut((2 * k, 0), (2, 3)).copy_from(&d_rotation);
            jacobian.view_mut((2 * k, 3), (2, 3)).copy_from(&d.point);
        }
        Some(jacobian)
    }
}
