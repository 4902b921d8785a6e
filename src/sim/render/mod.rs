//! The project's own scene renderer: seeded, deterministic camera frames of the site through the
//! calibrated camera model.
//!
//! The static site (textured ground, lift platform with rails, the vehicle's bumper) is ray cast
//! once per renderer. Per frame only the pixels that can change — the chair's image footprint and
//! any ground look-alikes — are ray cast again, 3 x 3 samples a pixel (antialiased, and spread
//! over the exposure for motion blur); light, shade, optics and sensor then apply to the frame.

pub mod board;
mod chair;
mod ground;
mod scene;
mod sensor;

use crate::calib::{Calibration, Ring};
use crate::camera::CameraModel;
use crate::geometry::Pose;
use chair::{ChairModel, ChairPlacement, ring_albedo};
use ground::{PaintedMark, light_factor, site_albedo};

/// Whether [`Renderer::shade`] computes the ground's albedo or only recognises it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Ground {
    Classify,
    Shade,
}

/// What a ray sees, to decide where a pixel needs more than its centre sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Surface {
    Sky,
    Ground,
    /// A ground look-alike ring.
    Ring,
    /// A chair part (box index).
    Part(usize),
    /// The printed fiducial zone of a chair part.
    Print(usize),
}
use image::GrayImage;
use nalgebra::Vector3;
pub use scene::{GroundRing, Motion, Occluder, Scene, ShadowEdge};
pub use sensor::ResponseCurve;

/// Samples per pixel side in the re-rendered regions.
const SAMPLES_PER_SIDE: usize = 3;
/// Pixels added around a projected bounding box (box edges bow under lens distortion).
const FOOTPRINT_MARGIN_PX: f64 = 8.0;
/// Around a ground ring, this multiple of its outer radius is sampled finely.
const RING_ZONE_PER_RADIUS: f64 = 1.3;
/// Albedo of the sky, seen above the horizon.
const SKY_ALBEDO: f32 = 1.0;

/// Errors of the renderer.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// The JPEG stage failed to encode or decode.
    #[error("JPEG round trip failed: {0}")]
    Jpeg(image::ImageError),
}

/// A renderer for one calibration.
#[derive(Debug, Clone)]
pub struct Renderer {
    camera: CameraModel,
    chair: ChairModel,
    rings: Vec<Ring>,
    width: usize,
    height: usize,
    centre: Vector3<f64>,
    /// Unit world ray of each pixel centre.
    rays: Vec<Vector3<f64>>,
    /// Albedo of the static site at each pixel, antialiased.
    background: Vec<f32>,
    /// World (x, y) of the ground point each pixel sees (NaN for the sky).
    ground_xy: Vec<[f32; 2]>,
    /// cos^4 of each pixel's angle from the optical axis.
    cos4: Vec<f32>,
    /// The site's painted ground marks (landmarks with a painted square).
    marks: Vec<PaintedMark>,
}

/// A rectangle of pixels `[u0, u1) x [v0, v1)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PixelRect {
    pub u0: usize,
    pub v0: usize,
    pub u1: usize,
    pub v1: usize,
}

impl PixelRect {
    fn intersection(&self, other: &PixelRect) -> Option<PixelRect> {
        let r = PixelRect {
            u0: self.u0.max(other.u0),
            v0: self.v0.max(other.v0),
            u1: self.u1.min(other.u1),
            v1: self.v1.min(other.v1),
        };
        (r.u0 < r.u1 && r.v0 < r.v1).then_some(r)
    }

    fn clipped(&self, width: usize, height: usize) -> Option<PixelRect> {
        self.intersection(&PixelRect {
            u0: 0,
            v0: 0,
            u1: width,
            v1: height,
        })
    }
}

impl Renderer {
    pub fn new(calib: &Calibration) -> Self {
        let camera = CameraModel::new(&calib.camera);
        let (width, height) = (camera.width_px as usize, camera.height_px as usize);
        let centre = camera.centre_in_world();
        let axis = camera.ray_in_world([calib.camera.cx, calib.camera.cy]);
        let rays: Vec<Vector3<f64>> = (0..width * height)
            .map(|i| camera.ray_in_world([(i % width) as f64, (i / width) as f64]))
            .collect();
        let ground_xy = rays
            .iter()
            .map(|ray| match ground_hit(centre, ray) {
                Some([x, y]) => [x as f32, y as f32],
                None => [f32::NAN; 2],
            })
            .collect();
        let cos4 = rays
            .iter()
            .map(|ray| (ray.dot(&axis).max(0.0) as f32).powi(4))
            .collect();
        let mut renderer = Self {
            chair: ChairModel::new(&calib.site),
            rings: calib.site.fiducial_rings.clone(),
            camera,
            width,
            height,
            centre,
            rays,
            background: Vec::new(),
            ground_xy,
            cos4,
            marks: calib
                .site
                .landmarks
                .iter()
                .filter_map(|l| {
                    l.painted_side_m
                        .map(|side| ([l.world_m[0], l.world_m[1]], side / 2.0))
                })
                .collect(),
        };
        renderer.background = renderer.render_background();
        renderer
    }

    pub fn camera(&self) -> &CameraModel {
        &self.camera
    }

    /// Renders one frame of the scene.
    pub fn render(&self, scene: &Scene) -> Result<GrayImage, RenderError> {
        let full = PixelRect {
            u0: 0,
            v0: 0,
            u1: self.width,
            v1: self.height,
        };
        self.render_within(scene, &[full])
    }

    /// Renders only the pixels inside `rects` (the rest of the frame stays black): what a
    /// headless simulation needs when the tracker will read nothing else. Each rectangle gets its
    /// own light, optics and noise pass (blur and blooming clamp at its edges).
    pub fn render_within(
        &self,
        scene: &Scene,
        rects: &[PixelRect],
    ) -> Result<GrayImage, RenderError> {
        let mut frame = GrayImage::new(self.width as u32, self.height as u32);
        let chair = scene.occluder.map_or_else(
            || self.chair.clone(),
            |o| self.chair.with_occluder(o.fiducial, o.covered_fraction),
        );
        let poses = exposure_poses(scene);
        let dynamic = self.dynamic_regions(scene, &chair, &poses);
        let placements: Vec<ChairPlacement> = poses
            .iter()
            .map(|pose| ChairPlacement::new(self.centre, *pose))
            .collect();
        for (index, rect) in rects
            .iter()
            .filter_map(|r| r.clipped(self.width, self.height))
            .enumerate()
        {
            let mut radiance = self.lit_background(rect, scene.shadow);
            for region in dynamic.iter().filter_map(|d| d.intersection(&rect)) {
                self.render_region(region, rect, scene, &chair, &placements, &mut radiance);
            }
            let (width, height) = (rect.u1 - rect.u0, rect.v1 - rect.v0);
            sensor::gaussian_blur(&mut radiance, width, height, scene.defocus_sigma_px);
            let vignetting = scene.vignetting.clamp(0.0, 1.0) as f32;
            let exposure = scene.lux_klux.max(0.0) as f32 * sensor::EXPOSURE_DN_PER_KLUX;
            for (local, value) in radiance.iter_mut().enumerate() {
                let cos4 = self.cos4[self.frame_index(rect, local)];
                *value *= exposure * (1.0 - vignetting * (1.0 - cos4));
            }
            sensor::bloom(&mut radiance, width, height);
            let seed = scene
                .seed
                .wrapping_add((index as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
            let patch = sensor::quantise_with_noise(
                &radiance,
                width as u32,
                height as u32,
                seed,
                scene.response,
            );
            image::imageops::replace(&mut frame, &patch, rect.u0 as i64, rect.v0 as i64);
        }
        Ok(match scene.jpeg_quality {
            Some(quality) => sensor::jpeg_round_trip(&frame, quality).map_err(RenderError::Jpeg)?,
            None => frame,
        })
    }

    /// The frame index of the `local`-th pixel (row-major) of `rect`.
    fn frame_index(&self, rect: PixelRect, local: usize) -> usize {
        let width = rect.u1 - rect.u0;
        (rect.v0 + local / width) * self.width + rect.u0 + local % width
    }

    /// The pixel rectangle that sees a world rectangle of the horizontal plane z = `plane_z_m`
    /// (with a margin for lens curvature), clipped to the image.
    pub fn footprint_of(
        &self,
        min_xy_m: [f64; 2],
        max_xy_m: [f64; 2],
        plane_z_m: f64,
    ) -> Option<PixelRect> {
        let corners: Vec<Vector3<f64>> = (0..4)
            .map(|k| {
                Vector3::new(
                    if k & 1 == 0 { min_xy_m[0] } else { max_xy_m[0] },
                    if k & 2 == 0 { min_xy_m[1] } else { max_xy_m[1] },
                    plane_z_m,
                )
            })
            .collect();
        self.footprint(&corners)
    }

    /// The static site, 3 x 3 samples a pixel at ground points interpolated between the pixel
    /// centres' ground points (the ground mapping is smooth, so no ray is cast again).
    fn render_background(&self) -> Vec<f32> {
        (0..self.width * self.height)
            .map(|i| {
                let (u, v) = (i % self.width, i / self.width);
                let centre = self.ground_xy[i];
                if centre[0].is_nan() {
                    return SKY_ALBEDO;
                }
                let neighbour = |uu: usize, vv: usize| {
                    let xy = self.ground_xy[vv * self.width + uu];
                    if xy[0].is_nan() { centre } else { xy }
                };
                let right = neighbour((u + 1).min(self.width - 1), v);
                let down = neighbour(u, (v + 1).min(self.height - 1));
                let sum: f32 = subsample_offsets()
                    .map(|(du, dv)| {
                        let (du, dv) = (du as f32, dv as f32);
                        let x =
                            centre[0] + du * (right[0] - centre[0]) + dv * (down[0] - centre[0]);
                        let y =
                            centre[1] + du * (right[1] - centre[1]) + dv * (down[1] - centre[1]);
                        site_albedo(&self.marks, f64::from(x), f64::from(y))
                    })
                    .sum();
                sum / (SAMPLES_PER_SIDE * SAMPLES_PER_SIDE) as f32
            })
            .collect()
    }

    /// The static site's lit albedo inside `rect`, row-major.
    fn lit_background(&self, rect: PixelRect, shadow: Option<ShadowEdge>) -> Vec<f32> {
        let count = (rect.u1 - rect.u0) * (rect.v1 - rect.v0);
        (0..count)
            .map(|local| {
                let index = self.frame_index(rect, local);
                let (albedo, xy) = (self.background[index], self.ground_xy[index]);
                if xy[0].is_nan() {
                    albedo
                } else {
                    albedo * light_factor(shadow, [f64::from(xy[0]), f64::from(xy[1])])
                }
            })
            .collect()
    }

    /// The ray through a sub-pixel position, interpolated from neighbouring pixel rays.
    fn subsample_ray(&self, u: usize, v: usize, du: f64, dv: f64) -> Vector3<f64> {
        let index = |uu: usize, vv: usize| vv * self.width + uu;
        let (ul, ur) = (u.saturating_sub(1), (u + 1).min(self.width - 1));
        let (vu, vd) = (v.saturating_sub(1), (v + 1).min(self.height - 1));
        let d_du = (self.rays[index(ur, v)] - self.rays[index(ul, v)]) / (ur - ul).max(1) as f64;
        let d_dv = (self.rays[index(u, vd)] - self.rays[index(u, vu)]) / (vd - vu).max(1) as f64;
        (self.rays[index(u, v)] + d_du * du + d_dv * dv).normalize()
    }

    /// Image footprints of the chair over the exposure and of each ground look-alike.
    fn dynamic_regions(&self, scene: &Scene, chair: &ChairModel, poses: &[Pose]) -> Vec<PixelRect> {
        let mut regions = Vec::new();
        if scene.chair.is_some() {
            let mut corners = Vec::new();
            for pose in poses {
                for corner in 0..8 {
                    let pick = |axis: usize| {
                        if corner >> axis & 1 == 0 {
                            chair.extent_min[axis]
                        } else {
                            chair.extent_max[axis]
                        }
                    };
                    let [x, y] = pose.world_from_chair([pick(0), pick(1)]);
                    corners.push(Vector3::new(x, y, pick(2)));
                }
            }
            regions.extend(self.footprint(&corners));
        }
        for ring in &scene.ground_rings {
            let r = self.rings[0].radius_m * ring.scale;
            let corners: Vec<Vector3<f64>> = (0..4)
                .map(|k| {
                    Vector3::new(
                        ring.xy_m[0] + if k & 1 == 0 { -r } else { r },
                        ring.xy_m[1] + if k & 2 == 0 { -r } else { r },
                        0.0,
                    )
                })
                .collect();
            regions.extend(self.footprint(&corners));
        }
        regions
    }

    /// Pixel bounding box of projected points, with a margin, clipped to the image.
    fn footprint(&self, points: &[Vector3<f64>]) -> Option<PixelRect> {
        let full = PixelRect {
            u0: 0,
            v0: 0,
            u1: self.width,
            v1: self.height,
        };
        let mut min = [f64::INFINITY; 2];
        let mut max = [f64::NEG_INFINITY; 2];
        for point in points {
            let Some(pixel) = self.camera.project(*point) else {
                return Some(full);
            };
            for axis in 0..2 {
                min[axis] = min[axis].min(pixel[axis]);
                max[axis] = max[axis].max(pixel[axis]);
            }
        }
        let clip = |value: f64, limit: usize| value.clamp(0.0, limit as f64) as usize;
        let rect = PixelRect {
            u0: clip(min[0] - FOOTPRINT_MARGIN_PX, self.width),
            v0: clip(min[1] - FOOTPRINT_MARGIN_PX, self.height),
            u1: clip(max[0] + FOOTPRINT_MARGIN_PX, self.width),
            v1: clip(max[1] + FOOTPRINT_MARGIN_PX, self.height),
        };
        (rect.u0 < rect.u1 && rect.v0 < rect.v1).then_some(rect)
    }

    /// Re-renders a region: one centre sample a pixel to see what is there, then 3 x 3 samples
    /// where it matters — across edges between surfaces, on print and look-alike rings, and on
    /// the chair when it moves during the exposure. Plain ground keeps the static background.
    fn render_region(
        &self,
        region: PixelRect,
        within: PixelRect,
        scene: &Scene,
        chair: &ChairModel,
        placements: &[ChairPlacement],
        radiance: &mut [f32],
    ) {
        let region_width = region.u1 - region.u0;
        let placement = scene.chair.map(|_| &placements[0]);
        let centre: Vec<(f32, Surface)> = (region.v0..region.v1)
            .flat_map(|v| (region.u0..region.u1).map(move |u| (u, v)))
            .map(|(u, v)| {
                self.shade(
                    &self.rays[v * self.width + u],
                    scene,
                    chair,
                    placement,
                    Ground::Classify,
                )
            })
            .collect();
        let moving = placements.len() > 1;
        let surface_at = |u: isize, v: isize| {
            let inside = u >= region.u0 as isize
                && u < region.u1 as isize
                && v >= region.v0 as isize
                && v < region.v1 as isize;
            inside
                .then(|| centre[(v as usize - region.v0) * region_width + u as usize - region.u0].1)
        };
        for v in region.v0..region.v1 {
            for u in region.u0..region.u1 {
                let (value, surface) = centre[(v - region.v0) * region_width + (u - region.u0)];
                let (ui, vi) = (u as isize, v as isize);
                let on_edge = [(-1, 0), (1, 0), (0, -1), (0, 1)]
                    .iter()
                    .any(|(du, dv)| surface_at(ui + du, vi + dv).is_some_and(|s| s != surface));
                let fine = on_edge
                    || matches!(surface, Surface::Print(_) | Surface::Ring)
                    || (moving && matches!(surface, Surface::Part(_)));
                let index = (v - within.v0) * (within.u1 - within.u0) + (u - within.u0);
                radiance[index] = match (fine, surface) {
                    (true, _) => self.supersample(u, v, scene, chair, placements),
                    (false, Surface::Ground | Surface::Sky) => radiance[index],
                    (false, _) => value,
                };
            }
        }
    }

    /// The mean of 3 x 3 samples of a pixel, spread over the exposure's poses.
    fn supersample(
        &self,
        u: usize,
        v: usize,
        scene: &Scene,
        chair: &ChairModel,
        placements: &[ChairPlacement],
    ) -> f32 {
        let sum: f32 = subsample_offsets()
            .enumerate()
            .map(|(sample, (du, dv))| {
                let placement = scene.chair.map(|_| &placements[sample % placements.len()]);
                self.shade(
                    &self.subsample_ray(u, v, du, dv),
                    scene,
                    chair,
                    placement,
                    Ground::Shade,
                )
                .0
            })
            .sum();
        sum / (SAMPLES_PER_SIDE * SAMPLES_PER_SIDE) as f32
    }

    /// Lit albedo seen along one world ray, and what was hit: the chair if it is nearer than
    /// the ground. With [`Ground::Classify`] plain ground is only recognised, not shaded (the
    /// static background already holds it).
    fn shade(
        &self,
        ray: &Vector3<f64>,
        scene: &Scene,
        chair: &ChairModel,
        placement: Option<&ChairPlacement>,
        ground: Ground,
    ) -> (f32, Surface) {
        let ground_t = if ray.z < 0.0 {
            -self.centre.z / ray.z
        } else {
            f64::INFINITY
        };
        if let Some(hit) = placement.and_then(|p| p.intersect(chair, ray, ground_t)) {
            let point = self.centre + ray * hit.t;
            let surface = if hit.on_print {
                Surface::Print(hit.part)
            } else {
                Surface::Part(hit.part)
            };
            return (
                hit.albedo * light_factor(scene.shadow, [point.x, point.y]),
                surface,
            );
        }
        if !ground_t.is_finite() {
            return (SKY_ALBEDO, Surface::Sky);
        }
        let hit = self.centre + ray * ground_t;
        let near_ring = scene.ground_rings.iter().find_map(|ring| {
            let radius = (hit.x - ring.xy_m[0]).hypot(hit.y - ring.xy_m[1]) / ring.scale;
            let zone = radius <= RING_ZONE_PER_RADIUS * self.rings[0].radius_m;
            zone.then(|| {
                ring_albedo(&self.rings, radius)
                    .unwrap_or_else(|| site_albedo(&self.marks, hit.x, hit.y))
            })
        });
        let (albedo, surface) = match (near_ring, ground) {
            (Some(albedo), _) => (albedo, Surface::Ring),
            (None, Ground::Classify) => return (0.0, Surface::Ground),
            (None, Ground::Shade) => (site_albedo(&self.marks, hit.x, hit.y), Surface::Ground),
        };
        (albedo * light_factor(scene.shadow, [hit.x, hit.y]), surface)
    }
}

/// Sub-pixel sample offsets of a pixel, a regular 3 x 3 grid.
fn subsample_offsets() -> impl Iterator<Item = (f64, f64)> {
    let n = SAMPLES_PER_SIDE;
    (0..n * n).map(move |k| {
        (
            ((k % n) as f64 + 0.5) / n as f64 - 0.5,
            ((k / n) as f64 + 0.5) / n as f64 - 0.5,
        )
    })
}

/// The chair's poses over the exposure (one without motion), for motion blur.
fn exposure_poses(scene: &Scene) -> Vec<Pose> {
    let Some(pose) = scene.chair else {
        return vec![Pose::default()];
    };
    let Some(motion) = scene.motion else {
        return vec![pose];
    };
    let steps = SAMPLES_PER_SIDE * SAMPLES_PER_SIDE;
    (0..steps)
        .map(|k| {
            let back_s = motion.exposure_s * k as f64 / (steps - 1) as f64;
            let theta = pose.theta_rad - motion.turn_rate_radps * back_s;
            let distance = motion.speed_mps * back_s;
            Pose::new(
                pose.x_m - distance * theta.cos(),
                pose.y_m - distance * theta.sin(),
                theta,
            )
        })
        .collect()
}

fn ground_hit(centre: Vector3<f64>, ray: &Vector3<f64>) -> Option<[f64; 2]> {
    (ray.z < 0.0).then(|| {
        let t = -centre.z / ray.z;
        [centre.x + ray.x * t, centre.y + ray.y * t]
    })
}

#[cfg(test)]
#[path = "render_tests.rs"]
mod tests;
