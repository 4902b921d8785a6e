//! The chair's geometry as axis-aligned boxes in the chair frame (axle centre, x forward, z up),
//! with the armrest tops at the site's fiducial height carrying the printed rings.

use crate::calib::{Ring, SiteCalib};
use crate::geometry::Pose;
use nalgebra::Vector3;

/// Albedo of the armrest pads around the fiducials (matte black).
const ARMREST_ALBEDO: f32 = 0.05;
/// Albedo of the printed black of a fiducial.
const PRINT_BLACK_ALBEDO: f32 = 0.03;
/// Albedo of a strap or hand over a fiducial.
pub const OCCLUDER_ALBEDO: f32 = 0.45;
/// Around a fiducial, this multiple of its outer radius counts as print (sampled finely).
const PRINT_ZONE_PER_RADIUS: f64 = 1.3;
/// Armrest pad width as a multiple of the fiducial's outer radius.
const ARMREST_WIDTH_PER_RADIUS: f64 = 2.8;

/// An axis-aligned box in the chair frame.
#[derive(Debug, Clone, Copy)]
pub struct ChairBox {
    pub min: Vector3<f64>,
    pub max: Vector3<f64>,
    pub albedo: f32,
    /// Index of the fiducial printed on its top face.
    pub fiducial: Option<usize>,
}

/// Where a chair-frame ray hits the chair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChairHit {
    pub t: f64,
    pub albedo: f32,
    /// Index of the box hit.
    pub part: usize,
    /// On or near a printed fiducial.
    pub on_print: bool,
}

/// The chair: boxes, the fiducial centres and the ring design.
#[derive(Debug, Clone)]
pub struct ChairModel {
    pub boxes: Vec<ChairBox>,
    fiducials_chair_m: [[f64; 2]; 2],
    rings: Vec<Ring>,
    /// Bounding box of all parts, chair frame.
    pub extent_min: Vector3<f64>,
    pub extent_max: Vector3<f64>,
}

fn part(min: [f64; 3], max: [f64; 3], albedo: f32) -> ChairBox {
    ChairBox {
        min: Vector3::from(min),
        max: Vector3::from(max),
        albedo,
        fiducial: None,
    }
}

impl ChairModel {
    pub fn new(site: &SiteCalib) -> Self {
        let top = site.fiducial_height_m;
        let half_width = 0.5 * ARMREST_WIDTH_PER_RADIUS * site.fiducial_radius_m();
        let seat_z = 0.6 * top;
        let mut boxes = vec![
            part([-0.30, -0.30, 0.05], [0.35, 0.30, 0.35], 0.10),
            part([-0.20, -0.22, seat_z - 0.08], [0.25, 0.22, seat_z], 0.18),
            part([-0.28, -0.22, seat_z], [-0.20, 0.22, top + 0.2], 0.15),
            part([0.30, -0.20, 0.05], [0.45, 0.20, 0.10], 0.12),
        ];
        for (index, [fx, fy]) in site.fiducials_chair_m.iter().copied().enumerate() {
            boxes.push(ChairBox {
                min: Vector3::new(fx - 0.25, fy - half_width, top - 0.05),
                max: Vector3::new(fx + 0.12, fy + half_width, top),
                albedo: ARMREST_ALBEDO,
                fiducial: Some(index),
            });
        }
        let mut extent_min = Vector3::repeat(f64::INFINITY);
        let mut extent_max = Vector3::repeat(f64::NEG_INFINITY);
        for b in &boxes {
            extent_min = extent_min.inf(&b.min);
            extent_max = extent_max.sup(&b.max);
        }
        Self {
            boxes,
            fiducials_chair_m: site.fiducials_chair_m,
            rings: site.fiducial_rings.clone(),
            extent_min,
            extent_max,
        }
    }

    /// Adds a strap over part of a fiducial, just above its surface.
    pub fn with_occluder(&self, fiducial: usize, covered_fraction: f64) -> Self {
        let mut model = self.clone();
        let [fx, fy] = self.fiducials_chair_m[fiducial.min(1)];
        let radius = self.rings[0].radius_m;
        let top = self
            .boxes
            .iter()
            .filter_map(|b| b.fiducial.map(|_| b.max.z))
            .fold(0.0, f64::max);
        let back_edge = fx + radius - 2.0 * radius * covered_fraction.clamp(0.0, 1.0);
        model.boxes.push(part(
            [back_edge, fy - 0.06, top + 0.002],
            [fx + radius + 0.04, fy + 0.06, top + 0.02],
            OCCLUDER_ALBEDO,
        ));
        model
    }

    /// Albedo seen on the top face of a box at chair-frame point (x, y), and whether the point
    /// lies in a fiducial's print zone.
    fn top_albedo(&self, part: &ChairBox, x: f64, y: f64) -> (f32, bool) {
        let Some(index) = part.fiducial else {
            return (part.albedo, false);
        };
        let [fx, fy] = self.fiducials_chair_m[index];
        let radius = (x - fx).hypot(y - fy);
        let on_print = radius <= PRINT_ZONE_PER_RADIUS * self.rings[0].radius_m;
        (
            ring_albedo(&self.rings, radius).unwrap_or(part.albedo),
            on_print,
        )
    }

    /// Nearest hit of a chair-frame ray `origin + t dir` with t in (0, t_max) (slab test). A
    /// ray that misses the chair's whole extent misses every part (each lies within it, and the
    /// slab bounds are monotonic in the box's), so it is told apart with one test, not one a part.
    pub fn intersect(
        &self,
        origin: Vector3<f64>,
        dir: Vector3<f64>,
        t_max: f64,
    ) -> Option<ChairHit> {
        let inverse = Vector3::new(1.0 / dir.x, 1.0 / dir.y, 1.0 / dir.z);
        let (mut t_near, mut t_far) = (0.0f64, t_max);
        for axis in 0..3 {
            let t0 = (self.extent_min[axis] - origin[axis]) * inverse[axis];
            let t1 = (self.extent_max[axis] - origin[axis]) * inverse[axis];
            t_near = t_near.max(t0.min(t1));
            t_far = t_far.min(t0.max(t1));
        }
        if t_near > t_far {
            return None;
        }
        let mut best: Option<ChairHit> = None;
        for (index, part) in self.boxes.iter().enumerate() {
            let (mut t_near, mut t_far) = (0.0f64, best.map_or(t_max, |b| b.t));
            let mut entry_axis = usize::MAX;
            for axis in 0..3 {
                let t0 = (part.min[axis] - origin[axis]) * inverse[axis];
                let t1 = (part.max[axis] - origin[axis]) * inverse[axis];
                let (lo, hi) = if t0 < t1 { (t0, t1) } else { (t1, t0) };
                if lo > t_near {
                    t_near = lo;
                    entry_axis = axis;
                }
                t_far = t_far.min(hi);
            }
            if t_near >= t_far || entry_axis == usize::MAX {
                continue;
            }
            let hit = origin + dir * t_near;
            let (albedo, on_print) = if entry_axis == 2 && dir.z < 0.0 {
                self.top_albedo(part, hit.x, hit.y)
            } else {
                (part.albedo * side_shading(entry_axis), false)
            };
            best = Some(ChairHit {
                t: t_near,
                albedo,
                part: index,
                on_print,
            });
        }
        best
    }
}

/// The chair at one pose as the camera's rays meet it: the camera centre in the chair's frame and
/// the rotation into that frame, computed once a pose instead of once a ray.
#[derive(Debug, Clone, Copy)]
pub struct ChairPlacement {
    origin_in_chair: Vector3<f64>,
    sin_theta: f64,
    cos_theta: f64,
}

impl ChairPlacement {
    /// The chair at `pose`, seen from the camera centre `centre` (world frame).
    pub fn new(centre: Vector3<f64>, pose: Pose) -> Self {
        let (sin_theta, cos_theta) = pose.theta_rad.sin_cos();
        let mut placement = Self {
            origin_in_chair: Vector3::zeros(),
            sin_theta,
            cos_theta,
        };
        placement.origin_in_chair =
            placement.in_chair_frame(centre - Vector3::new(pose.x_m, pose.y_m, 0.0));
        placement
    }

    /// A world-frame direction (or offset from the chair's origin) in the chair's frame.
    fn in_chair_frame(&self, w: Vector3<f64>) -> Vector3<f64> {
        let (s, c) = (self.sin_theta, self.cos_theta);
        Vector3::new(c * w.x + s * w.y, -s * w.x + c * w.y, w.z)
    }

    /// Nearest hit of the world ray from the camera centre along `ray` with `chair`, before
    /// `t_max`.
    pub fn intersect(
        &self,
        chair: &ChairModel,
        ray: &Vector3<f64>,
        t_max: f64,
    ) -> Option<ChairHit> {
        chair.intersect(self.origin_in_chair, self.in_chair_frame(*ray), t_max)
    }
}

/// Vertical faces receive less light than tops under a high sky.
fn side_shading(axis: usize) -> f32 {
    if axis == 2 { 1.0 } else { 0.7 }
}

/// Albedo of a ring design at a radius, `None` outside the outermost ring.
pub fn ring_albedo(rings: &[Ring], radius_m: f64) -> Option<f32> {
    rings
        .iter()
        .take_while(|ring| radius_m <= ring.radius_m)
        .last()
        .map(|ring| (ring.gray as f32).max(PRINT_BLACK_ALBEDO))
}
