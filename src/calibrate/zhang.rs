//! The closed-form start of intrinsic calibration (Zhang, 2000): a homography per view of the
//! flat board, the intrinsics from the views' homographies, and each view's pose from its
//! homography and the intrinsics. Distortion starts at zero; Levenberg-Marquardt
//! ([`super::intrinsics`]) then refines everything together.

use super::lens::Intrinsics;
use nalgebra::{DMatrix, Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};

/// Fewest point correspondences a homography needs.
pub const MIN_HOMOGRAPHY_POINTS: usize = 4;

/// The homography `pixel ~ H (X, Y, 1)` of a view, by the normalised DLT (Hartley): both point
/// sets are centred and scaled to a mean distance of sqrt 2, the 2N x 9 system is solved by its
/// smallest singular vector, and the normalisation is undone. `None` for a degenerate set.
pub fn homography(board_m: &[[f64; 2]], pixels: &[[f64; 2]]) -> Option<Matrix3<f64>> {
    if board_m.len() != pixels.len() || board_m.len() < MIN_HOMOGRAPHY_POINTS {
        return None;
    }
    let (from, from_norm) = normalised(board_m)?;
    let (to, to_norm) = normalised(pixels)?;
    let mut normal = DMatrix::<f64>::zeros(9, 9);
    for (p, q) in from.iter().zip(&to) {
        let (x, y, u, v) = (p[0], p[1], q[0], q[1]);
        let rows = [
            [-x, -y, -1.0, 0.0, 0.0, 0.0, u * x, u * y, u],
            [0.0, 0.0, 0.0, -x, -y, -1.0, v * x, v * y, v],
        ];
        for row in rows {
            for i in 0..9 {
                for j in 0..9 {
                    normal[(i, j)] += row[i] * row[j];
                }
            }
        }
    }
    let h = smallest_singular_vector(normal)?;
    let normalised_h = Matrix3::from_row_slice(h.as_slice());
    let h = to_norm.try_inverse()? * normalised_h * from_norm;
    (h[(2, 2)].abs() > f64::EPSILON).then(|| h / h[(2, 2)])
}

/// Centres and scales points to a mean distance of sqrt 2 from the origin; the points and the
/// similarity that did it.
fn normalised(points: &[[f64; 2]]) -> Option<(Vec<[f64; 2]>, Matrix3<f64>)> {
    let n = points.len() as f64;
    let (mx, my) = points
        .iter()
        .fold((0.0, 0.0), |(x, y), p| (x + p[0] / n, y + p[1] / n));
    let spread = points
        .iter()
        .map(|p| ((p[0] - mx).powi(2) + (p[1] - my).powi(2)).sqrt())
        .sum::<f64>()
        / n;
    if spread <= f64::EPSILON {
        return None;
    }
    let s = std::f64::consts::SQRT_2 / spread;
    let transform = Matrix3::new(s, 0.0, -s * mx, 0.0, s, -s * my, 0.0, 0.0, 1.0);
    let moved = points
        .iter()
        .map(|p| [s * (p[0] - mx), s * (p[1] - my)])
        .collect();
    Some((moved, transform))
}

/// The unit vector minimising `x^T A x` for a symmetric positive semi-definite `A`.
fn smallest_singular_vector(normal: DMatrix<f64>) -> Option<nalgebra::DVector<f64>> {
    let eigen = normal.symmetric_eigen();
    let (index, _) = eigen
        .eigenvalues
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))?;
    Some(eigen.eigenvectors.column(index).into_owned())
}

/// Zhang's constraint row `v_ij` on `b = (B11, B12, B22, B13, B23, B33)`, `B = K^-T K^-1`.
fn zhang_row(h: &Matrix3<f64>, i: usize, j: usize) -> [f64; 6] {
    let (hi, hj) = (h.column(i), h.column(j));
    [
        hi[0] * hj[0],
        hi[0] * hj[1] + hi[1] * hj[0],
        hi[1] * hj[1],
        hi[2] * hj[0] + hi[0] * hj[2],
        hi[2] * hj[1] + hi[1] * hj[2],
        hi[2] * hj[2],
    ]
}

/// The intrinsics from three or more views' homographies (Zhang's closed form, zero skew):
/// `v12^T b = 0` and `(v11 - v22)^T b = 0` per view, then
/// `v0 = (B12 B13 - B11 B23) / (B11 B22 - B12^2)`, `l = B33 - (B13^2 + v0 (B12 B13 - B11 B23)) / B11`,
/// `fx = sqrt(l / B11)`, `fy = sqrt(l B11 / (B11 B22 - B12^2))`, `u0 = -B13 fx^2 / l`.
/// Falls back to [`centred_focal_lengths`] when the views do not determine the principal point
/// (fewer than three, or nearly parallel boards).
pub fn initial_intrinsics(
    homographies: &[Matrix3<f64>],
    width_px: u32,
    height_px: u32,
) -> Option<Intrinsics> {
    zhang_closed_form(homographies, width_px, height_px)
        .or_else(|| centred_focal_lengths(homographies, width_px, height_px))
}

fn zhang_closed_form(
    homographies: &[Matrix3<f64>],
    width_px: u32,
    height_px: u32,
) -> Option<Intrinsics> {
    if homographies.len() < 3 {
        return None;
    }
    let mut normal = DMatrix::<f64>::zeros(6, 6);
    for h in homographies {
        // Scale each homography to unit norm so that every view weighs alike.
        let h = h / h.norm();
        let v12 = zhang_row(&h, 0, 1);
        let (v11, v22) = (zhang_row(&h, 0, 0), zhang_row(&h, 1, 1));
        let difference: Vec<f64> = v11.iter().zip(&v22).map(|(a, b)| a - b).collect();
        for row in [v12.as_slice(), difference.as_slice()] {
            for i in 0..6 {
                for j in 0..6 {
                    normal[(i, j)] += row[i] * row[j];
                }
            }
        }
    }
    let b = smallest_singular_vector(normal)?;
    // b is defined up to sign; B is positive definite for a real camera.
    let b = if b[0] < 0.0 { -b } else { b };
    let (b11, b12, b22, b13, b23, b33) = (b[0], b[1], b[2], b[3], b[4], b[5]);
    let denominator = b11 * b22 - b12 * b12;
    if b11 <= 0.0 || denominator <= 0.0 {
        return None;
    }
    let v0 = (b12 * b13 - b11 * b23) / denominator;
    let lambda = b33 - (b13 * b13 + v0 * (b12 * b13 - b11 * b23)) / b11;
    let fx = (lambda / b11).sqrt();
    let fy = (lambda * b11 / denominator).sqrt();
    let u0 = -b13 * fx * fx / lambda;
    let inside = |c: f64, side: u32| c.is_finite() && c > 0.0 && c < f64::from(side);
    (inside(u0, width_px)
        && inside(v0, height_px)
        && fx.is_finite()
        && fy.is_finite()
        && fx > 0.0
        && fy > 0.0)
        .then_some(Intrinsics {
            width_px,
            height_px,
            fx,
            fy,
            cx: u0,
            cy: v0,
            dist: [0.0; 5],
        })
}

/// Focal lengths with the principal point at the image centre (OpenCV's initial guess): the
/// orthogonality of the board's axes, `h1^T W h2 = 0` and `h1^T W h1 = h2^T W h2` with
/// `W = diag(1/fx^2, 1/fy^2, 1)` on centred homographies, solved for `(1/fx^2, 1/fy^2)` by least
/// squares over the views.
pub fn centred_focal_lengths(
    homographies: &[Matrix3<f64>],
    width_px: u32,
    height_px: u32,
) -> Option<Intrinsics> {
    let (cx, cy) = (
        (f64::from(width_px) - 1.0) / 2.0,
        (f64::from(height_px) - 1.0) / 2.0,
    );
    let uncentre = Matrix3::new(1.0, 0.0, -cx, 0.0, 1.0, -cy, 0.0, 0.0, 1.0);
    let mut normal = nalgebra::Matrix2::zeros();
    let mut rhs = nalgebra::Vector2::zeros();
    for h in homographies {
        let h = uncentre * h;
        let h = h / h.norm();
        let (h1, h2) = (h.column(0), h.column(1));
        let rows = [
            ([h1[0] * h2[0], h1[1] * h2[1]], -h1[2] * h2[2]),
            (
                [h1[0] * h1[0] - h2[0] * h2[0], h1[1] * h1[1] - h2[1] * h2[1]],
                -(h1[2] * h1[2] - h2[2] * h2[2]),
            ),
        ];
        for (a, y) in rows {
            let a = nalgebra::Vector2::new(a[0], a[1]);
            normal += a * a.transpose();
            rhs += a * y;
        }
    }
    let solution = normal.try_inverse()? * rhs;
    (solution.x > 0.0 && solution.y > 0.0).then(|| Intrinsics {
        width_px,
        height_px,
        fx: 1.0 / solution.x.sqrt(),
        fy: 1.0 / solution.y.sqrt(),
        cx,
        cy,
        dist: [0.0; 5],
    })
}

/// A view's pose from its homography and the intrinsics: `r1 = l K^-1 h1`, `r2 = l K^-1 h2`,
/// `r3 = r1 x r2`, `t = l K^-1 h3`, `l = 1 / |K^-1 h1|`, the rotation made orthonormal by SVD.
pub fn pose_from_homography(h: &Matrix3<f64>, lens: &Intrinsics) -> Option<Isometry3<f64>> {
    let k = Matrix3::new(lens.fx, 0.0, lens.cx, 0.0, lens.fy, lens.cy, 0.0, 0.0, 1.0);
    let m = k.try_inverse()? * h;
    let scale = 1.0 / m.column(0).norm();
    // The board lies in front of the camera.
    let scale = if m[(2, 2)] * scale < 0.0 {
        -scale
    } else {
        scale
    };
    let r1: Vector3<f64> = m.column(0) * scale;
    let r2: Vector3<f64> = m.column(1) * scale;
    let translation: Vector3<f64> = m.column(2) * scale;
    let approximate = Matrix3::from_columns(&[r1, r2, r1.cross(&r2)]);
    let svd = approximate.svd(true, true);
    let rotation = svd.u? * svd.v_t?;
    let rotation = if rotation.determinant() < 0.0 {
        -rotation
    } else {
        rotation
    };
    let rotation = Rotation3::from_matrix_unchecked(rotation);
    Some(Isometry3::from_parts(
        Translation3::from(translation),
        UnitQuaternion::from_rotation_matrix(&rotation),
    ))
}
