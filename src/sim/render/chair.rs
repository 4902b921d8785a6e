//! The chair's geometry as axis-aligned boxes in the chair frame (axle centre, x forward, z up),
//! with the armrest tops at the site's fiducial height carrying the printed rings.

use super::scene::{CoverSide, Occluder};
use crate::calib::{Ring, SiteCalib};
use crate::geometry::Pose;
use nalgebra::Vector3;

/// Albedo of the armrest pads around the fiducials (matte black).
const ARMREST_ALBEDO: f32 = 0.05;
/// Albedo of the printed black of a fiducial.
const PRINT_BLACK_ALBEDO: f32 = 0.03;
/// Albedo of a strap or hand over a fiducial.
pub const OCCLUDER_ALBEDO: f32 = 0.45;
/// How far a cover reaches past the fiducial's edge on its side, metres.
const OCCLUDER_OVERHANG_M: f64 = 0.04;
/// Half the width of a cover across its direction, metres.
const OCCLUDER_HALF_WIDTH_M: f64 = 0.06;
/// Gap between the print and a cover's underside, metres.
const OCCLUDER_GAP_M: f64 = 0.001;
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

    /// Chair-frame points on fiducial `fiducial`'s print (its outermost ring's disc, on the
    /// armrest's top), on a square grid of `per_diameter` points across.
    pub fn print_points(&self, fiducial: usize, per_diameter: usize) -> Vec<Vector3<f64>> {
        let [x_m, y_m] = self.fiducials_chair_m[fiducial.min(1)];
        let radius_m = self.rings.first().map_or(0.0, |r| r.radius_m);
        let top_m = self
            .boxes
            .iter()
            .filter(|b| b.fiducial == Some(fiducial.min(1)))
            .map(|b| b.max.z)
            .fold(0.0, f64::max);
        let step_m = 2.0 * radius_m / per_diameter.max(1) as f64;
        let offsets = (0..per_diameter).map(|i| -radius_m + (i as f64 + 0.5) * step_m);
        offsets
            .clone()
            .flat_map(|dx| offsets.clone().map(move |dy| (dx, dy)))
            .filter(|(dx, dy)| dx.hypot(*dy) <= radius_m)
            .map(|(dx, dy)| Vector3::new(x_m + dx, y_m + dy, top_m))
            .collect()
    }

    /// Adds a cover over part of a fiducial, just above its surface: `covered_fraction` of the
    /// diameter from the `from` side, its top `top_above_print_m` above the print.
    pub fn with_occluder(&self, occluder: &Occluder) -> Self {
        let mut model = self.clone();
        let centre = self.fiducials_chair_m[occluder.fiducial.min(1)];
        let radius = self.rings[0].radius_m;
        let top = self
            .boxes
            .iter()
            .filter_map(|b| b.fiducial.map(|_| b.max.z))
            .fold(0.0, f64::max);
        // Along the covered axis: from beyond the edge on the `from` side to the cover's own
        // edge; across it, wider than the fiducial.
        let (axis, sign) = match occluder.from {
            CoverSide::Front => (0, 1.0),
            CoverSide::Back => (0, -1.0),
            CoverSide::Left => (1, 1.0),
            CoverSide::Right => (1, -1.0),
        };
        let inner_edge = centre[axis]
            + sign * (radius - 2.0 * radius * occluder.covered_fraction.clamp(0.0, 1.0));
        let outer_edge = centre[axis] + sign * (radius + OCCLUDER_OVERHANG_M);
        let mut min = [0.0; 3];
        let mut max = [0.0; 3];
        min[axis] = inner_edge.min(outer_edge);
        max[axis] = inner_edge.max(outer_edge);
        let across = 1 - axis;
        min[across] = centre[across] - OCCLUDER_HALF_WIDTH_M;
        max[across] = centre[across] + OCCLUDER_HALF_WIDTH_M;
        min[2] = top + OCCLUDER_GAP_M;
        max[2] = top + occluder.top_above_print_m.max(2.0 * OCCLUDER_GAP_M);
        model.boxes.push(part(min, max, OCCLUDER_ALBEDO));
        model
    }

    /// Albedo seen on the top face of a box at chair-frame point (x, y), and whether the point
    /// lies in a fiducial's print zone.
    fn top_albedo(&self, part: &ChairBox, x: f64, y: f64) -> (f32, bool) {
        let Some(index) = part.fiducial else {
            return (part.albedo, false);
        };
        let [fx, fy] = self.fiducials_chair_m[index];
        // Not `hypot`: no overflow to guard against at these sizes, and this runs once a ray.
        let radius = ((x - fx).powi(2) + (y - fy).powi(2)).sqrt();
        let on_print = radius <= PRINT_ZONE_PER_RADIUS * self.rings[0].radius_m;
        (
            ring_albedo(&self.rings, radius).unwrap_or(part.albedo),
            on_print,
        )
    }

    /// What a chair-frame ray from `origin` along `dir` sees where it enters `part` at `t`
    /// through a face normal to `entry_axis`.
    fn hit(
        &self,
        part: usize,
        origin: Vector3<f64>,
        dir: Vector3<f64>,
        (t, entry_axis): (f64, usize),
    ) -> ChairHit {
        let face = &self.boxes[part];
        let point = origin + dir * t;
        let (albedo, on_print) = if entry_axis == 2 && dir.z < 0.0 {
            self.top_albedo(face, point.x, point.y)
        } else {
            (face.albedo * side_shading(entry_axis), false)
        };
        ChairHit {
            t,
            albedo,
            part,
            on_print,
        }
    }
}

/// A box's bounds less the camera centre, in the chair frame: what the slab test subtracts,
/// done once a pose instead of once a ray.
#[derive(Debug, Clone, Copy)]
struct RelativeBox {
    low: [f64; 3],
    high: [f64; 3],
}

impl RelativeBox {
    fn new(min: &Vector3<f64>, max: &Vector3<f64>, origin: &Vector3<f64>) -> Self {
        Self {
            low: [min.x - origin.x, min.y - origin.y, min.z - origin.z],
            high: [max.x - origin.x, max.y - origin.y, max.z - origin.z],
        }
    }

    /// Where a ray from the camera centre with inverse direction `inverse` enters the box,
    /// before `t_far`, and the axis of the face it enters by (slab test: the ray is inside the
    /// box for `t` in the intersection of each axis' `[low, high] / dir`). A NaN bound (a ray
    /// parallel to a face, starting in its plane) constrains nothing.
    #[inline]
    #[allow(clippy::needless_range_loop)] // three arrays indexed by one axis read plainest
    fn entry(&self, inverse: &[f64; 3], mut t_far: f64) -> Option<(f64, usize)> {
        let (mut t_near, mut entry_axis) = (0.0, usize::MAX);
        for axis in 0..3 {
            let t0 = self.low[axis] * inverse[axis];
            let t1 = self.high[axis] * inverse[axis];
            let (near, far) = if t0 < t1 { (t0, t1) } else { (t1, t0) };
            if near > t_near {
                t_near = near;
                entry_axis = axis;
            }
            if far < t_far {
                t_far = far;
            }
        }
        (t_near < t_far).then_some((t_near, entry_axis))
    }
}

/// The chair at one pose as the camera's rays meet it: the camera centre in the chair's frame,
/// the rotation into that frame and the parts' bounds from the centre, computed once a pose
/// instead of once a ray.
#[derive(Debug, Clone)]
pub struct ChairPlacement {
    origin_in_chair: Vector3<f64>,
    sin_theta: f64,
    cos_theta: f64,
    extent: RelativeBox,
    parts: Vec<RelativeBox>,
}

impl ChairPlacement {
    /// `chair` at `pose`, seen from the camera centre `centre` (world frame).
    pub fn new(chair: &ChairModel, centre: Vector3<f64>, pose: Pose) -> Self {
        let (sin_theta, cos_theta) = pose.theta_rad.sin_cos();
        let (s, c) = (sin_theta, cos_theta);
        let w = centre - Vector3::new(pose.x_m, pose.y_m, 0.0);
        let origin = Vector3::new(c * w.x + s * w.y, -s * w.x + c * w.y, w.z);
        Self {
            origin_in_chair: origin,
            sin_theta,
            cos_theta,
            extent: RelativeBox::new(&chair.extent_min, &chair.extent_max, &origin),
            parts: chair
                .boxes
                .iter()
                .map(|b| RelativeBox::new(&b.min, &b.max, &origin))
                .collect(),
        }
    }

    /// A world-frame direction in the chair's frame.
    fn in_chair_frame(&self, w: Vector3<f64>) -> Vector3<f64> {
        let (s, c) = (self.sin_theta, self.cos_theta);
        Vector3::new(c * w.x + s * w.y, -s * w.x + c * w.y, w.z)
    }

    /// Nearest hit of the world ray from the camera centre along `ray` with `chair` (the model
    /// this placement was made of), before `t_max`. A ray that misses the chair's whole extent
    /// misses every part (each lies within it), so it is told apart with one test, not one a
    /// part.
    pub fn intersect(
        &self,
        chair: &ChairModel,
        ray: &Vector3<f64>,
        t_max: f64,
    ) -> Option<ChairHit> {
        let dir = self.in_chair_frame(*ray);
        let inverse = [1.0 / dir.x, 1.0 / dir.y, 1.0 / dir.z];
        self.extent.entry(&inverse, t_max)?;
        let mut nearest: Option<(usize, (f64, usize))> = None;
        for (part, bounds) in self.parts.iter().enumerate() {
            let t_far = nearest.map_or(t_max, |(_, (t, _))| t);
            if let Some(entry) = bounds.entry(&inverse, t_far)
                && entry.1 != usize::MAX
            {
                nearest = Some((part, entry));
            }
        }
        nearest.map(|(part, entry)| chair.hit(part, self.origin_in_chair, dir, entry))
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
