//! Photos of a calibration board (chessboard or circle grid) through a known lens: what the
//! technician's calibration is tested on, and what the simulated site shows when the technician
//! moves the board. Uneven light, defocus, sensor noise and the response curve apply as in the
//! site's frames, so that detection is tested on imperfect photos, not on clean drawings.

use super::sensor::{ResponseCurve, gaussian_blur, quantise_with_noise};
use crate::calibrate::{TargetKind, TargetSpec};
use crate::camera::CameraModel;
use image::GrayImage;
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng, rngs::SmallRng};

/// Samples per pixel side (4 x 4): edges are antialiased as a real sensor integrates them.
const SAMPLES_PER_SIDE: usize = 4;
/// Albedo of the board's white, its print and what lies behind the board.
const WHITE_ALBEDO: f32 = 0.85;
const PRINT_ALBEDO: f32 = 0.06;
const BACKGROUND_ALBEDO: f32 = 0.3;
/// Blank border of the board around its outermost features, in feature spacings.
const BORDER_SPACINGS: f64 = 1.0;
/// Random board poses keep every feature this far inside the image, pixels.
const IN_VIEW_MARGIN_PX: f64 = 12.0;
/// Random poses see the board at most this far from face on, radians (50 degrees: what a
/// technician's tilted views reach; beyond it the circles are slivers).
const MAX_VIEW_TILT_RAD: f64 = 0.87;
/// Random poses tried before giving up on one in view.
const POSE_ATTEMPTS: usize = 2000;

/// How one photo of the board is taken.
#[derive(Debug, Clone, Copy)]
pub struct BoardShot {
    /// Where the board is: `P_camera = camera_from_board * P_board` (board plane z = 0).
    pub camera_from_board: Isometry3<f64>,
    /// Signal of the board's white at the image centre, gray levels.
    pub white_dn: f32,
    /// Light falls off linearly across the image by this share from left to right (uneven light).
    pub light_gradient: f32,
    pub defocus_sigma_px: f64,
    pub response: ResponseCurve,
    pub seed: u64,
}

impl BoardShot {
    /// A well-lit, sharp, linear photo of the board at `camera_from_board`.
    pub fn plain(camera_from_board: Isometry3<f64>, seed: u64) -> Self {
        Self {
            camera_from_board,
            white_dn: 200.0,
            light_gradient: 0.0,
            defocus_sigma_px: 0.0,
            response: ResponseCurve::Linear,
            seed,
        }
    }
}

/// Albedo of the board (and beyond it) at a point of its plane, metres; `extent` is
/// [`board_extent_units`].
fn board_albedo(spec: &TargetSpec, extent: (f64, f64), x_m: f64, y_m: f64) -> f32 {
    let [x, y] = [x_m / spec.spacing_m, y_m / spec.spacing_m];
    let (max_x, max_y) = extent;
    let border = BORDER_SPACINGS
        + match spec.kind {
            TargetKind::Chessboard => 1.0,
            TargetKind::Circles | TargetKind::AsymmetricCircles => 0.0,
        };
    if x < -border || y < -border || x > max_x + border || y > max_y + border {
        return BACKGROUND_ALBEDO;
    }
    let printed = match spec.kind {
        TargetKind::Chessboard => {
            let inside = x >= -1.0 && y >= -1.0 && x < max_x + 1.0 && y < max_y + 1.0;
            inside && ((x.floor() + y.floor()) as i64).rem_euclid(2) == 0
        }
        TargetKind::Circles | TargetKind::AsymmetricCircles => on_circle(spec, x, y),
    };
    if printed { PRINT_ALBEDO } else { WHITE_ALBEDO }
}

/// The largest feature coordinates, in spacings.
fn board_extent_units(spec: &TargetSpec) -> (f64, f64) {
    spec.layout_units()
        .into_iter()
        .fold((0.0, 0.0), |(x, y), [u, v]| {
            (f64::max(x, u as f64), f64::max(y, v as f64))
        })
}

/// Whether a board point (in spacings) lies on one of the grid's circles.
fn on_circle(spec: &TargetSpec, x: f64, y: f64) -> bool {
    let radius = spec.circle_radius_m().unwrap_or(0.0) / spec.spacing_m;
    let row = y.round();
    if row < 0.0 || row >= spec.rows as f64 {
        return false;
    }
    let shift = match spec.kind {
        TargetKind::AsymmetricCircles => (row as i64 % 2) as f64,
        TargetKind::Chessboard | TargetKind::Circles => 0.0,
    };
    let col_pitch = match spec.kind {
        TargetKind::AsymmetricCircles => 2.0,
        TargetKind::Chessboard | TargetKind::Circles => 1.0,
    };
    let col = ((x - shift) / col_pitch).round();
    if col < 0.0 || col >= spec.cols as f64 {
        return false;
    }
    let (dx, dy) = (x - (col * col_pitch + shift), y - row);
    dx * dx + dy * dy <= radius * radius
}

/// Renders one photo of the board. `camera` must have identity extrinsics (its world frame is
/// the camera frame).
pub fn render_board(camera: &CameraModel, spec: &TargetSpec, shot: &BoardShot) -> GrayImage {
    let (width, height) = (camera.width_px as usize, camera.height_px as usize);
    // Rays at the pixel corners, interpolated inside each pixel: distortion is smooth at that
    // scale, and one undistortion a corner instead of sixteen a pixel keeps a photo fast.
    let corner_rays: Vec<Vector3<f64>> = (0..(width + 1) * (height + 1))
        .map(|k| {
            let (u, v) = (
                (k % (width + 1)) as f64 - 0.5,
                (k / (width + 1)) as f64 - 0.5,
            );
            camera.ray_in_world([u, v])
        })
        .collect();
    let board_from_camera = shot.camera_from_board.inverse();
    let origin_in_board = board_from_camera * Point3::origin();
    let board_from_camera_rotation = board_from_camera.rotation.to_rotation_matrix();
    let extent = board_extent_units(spec);
    let mut signal_dn = vec![0.0_f32; width * height];
    for (k, signal) in signal_dn.iter_mut().enumerate() {
        let (u, v) = (k % width, k / width);
        let ray_at = |a: usize, b: usize| corner_rays[(v + b) * (width + 1) + u + a];
        let [r00, r10, r01, r11] = [ray_at(0, 0), ray_at(1, 0), ray_at(0, 1), ray_at(1, 1)];
        let mut albedo_sum = 0.0_f32;
        for s in 0..SAMPLES_PER_SIDE * SAMPLES_PER_SIDE {
            let fu = ((s % SAMPLES_PER_SIDE) as f64 + 0.5) / SAMPLES_PER_SIDE as f64;
            let fv = ((s / SAMPLES_PER_SIDE) as f64 + 0.5) / SAMPLES_PER_SIDE as f64;
            let ray =
                (r00 * (1.0 - fu) + r10 * fu) * (1.0 - fv) + (r01 * (1.0 - fu) + r11 * fu) * fv;
            let ray_in_board = board_from_camera_rotation * ray;
            albedo_sum += if ray_in_board.z.abs() < f64::EPSILON {
                BACKGROUND_ALBEDO
            } else {
                let distance = -origin_in_board.z / ray_in_board.z;
                if distance <= 0.0 {
                    BACKGROUND_ALBEDO
                } else {
                    let hit = origin_in_board + ray_in_board * distance;
                    board_albedo(spec, extent, hit.x, hit.y)
                }
            };
        }
        let across = u as f32 / width as f32 - 0.5;
        let light = shot.white_dn * (1.0 - shot.light_gradient * across);
        *signal = light * albedo_sum / (SAMPLES_PER_SIDE * SAMPLES_PER_SIDE) as f32 / WHITE_ALBEDO;
    }
    gaussian_blur(&mut signal_dn, width, height, shot.defocus_sigma_px);
    quantise_with_noise(
        &signal_dn,
        (camera.width_px, camera.height_px),
        shot.seed,
        shot.response,
        1.0,
    )
}

/// The board's features projected into the image, in OpenCV's order (`None` behind the camera).
pub fn project_features(
    camera: &CameraModel,
    spec: &TargetSpec,
    camera_from_board: &Isometry3<f64>,
) -> Vec<Option<[f64; 2]>> {
    spec.object_points_m()
        .into_iter()
        .map(|[x, y]| camera.project((camera_from_board * Point3::new(x, y, 0.0)).coords))
        .collect()
}

/// A random pose of the board that keeps all its features in view: 0.9 to 2.6 board sizes away,
/// seen at most 50 degrees from face on, anywhere in the image. `None` if none was found (a board too large
/// for the lens).
pub fn random_board_pose(
    camera: &CameraModel,
    spec: &TargetSpec,
    seed: u64,
) -> Option<Isometry3<f64>> {
    let mut rng = SmallRng::seed_from_u64(seed);
    let (max_x, max_y) = board_extent_units(spec);
    let size_m = max_x.max(max_y) * spec.spacing_m;
    let centre_in_board = Vector3::new(max_x, max_y, 0.0) * (0.5 * spec.spacing_m);
    (0..POSE_ATTEMPTS).find_map(|_| {
        let distance_m = size_m * rng.random_range(0.9..2.6);
        let ray = camera.ray_in_world([
            rng.random_range(0.0..f64::from(camera.width_px)),
            rng.random_range(0.0..f64::from(camera.height_px)),
        ]);
        let tilt = UnitQuaternion::from_euler_angles(
            rng.random_range(-0.8..0.8),
            rng.random_range(-0.8..0.8),
            rng.random_range(-std::f64::consts::PI..std::f64::consts::PI),
        );
        let centre_in_camera = ray * (distance_m / ray.z.max(f64::EPSILON));
        let translation = centre_in_camera - tilt * centre_in_board;
        let pose = Isometry3::from_parts(Translation3::from(translation), tilt);
        let facing_camera =
            (tilt * Vector3::z()).dot(&centre_in_camera.normalize()) > MAX_VIEW_TILT_RAD.cos();
        let in_view = project_features(camera, spec, &pose).iter().all(|pixel| {
            pixel.is_some_and(|[u, v]| {
                u > IN_VIEW_MARGIN_PX
                    && v > IN_VIEW_MARGIN_PX
                    && u < f64::from(camera.width_px) - IN_VIEW_MARGIN_PX
                    && v < f64::from(camera.height_px) - IN_VIEW_MARGIN_PX
            })
        });
        (facing_camera && in_view).then_some(pose)
    })
}
