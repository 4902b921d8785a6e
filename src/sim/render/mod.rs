//! The project's own scene renderer: seeded, deterministic camera frames of the site through the
//! calibrated camera model.
//!
//! The static site (textured ground, lift platform with rails, the vehicle's bumper) is ray cast
//! once per renderer. Per frame only the pixels that can change — the chair's image footprint and
//! any ground look-alikes — are ray cast again: one sample a pixel, and 3 x 3 samples (antialiased,
//! and spread over the exposure for motion blur) where a pixel straddles an edge; light, shade,
//! optics and sensor then apply to the frame.

pub mod board;
mod chair;
mod ground;
mod sampling;
mod scene;
mod sensor;
mod visibility;

use crate::calib::{Calibration, Ring};
use crate::camera::CameraModel;
use crate::geometry::Pose;
use chair::{ChairModel, ChairPlacement};
use ground::{PaintedMark, light_factor, site_albedo};
use sampling::SUBSAMPLE_OFFSETS;

use image::GrayImage;
use nalgebra::Vector3;
pub use scene::{CoverSide, GroundRing, Motion, Occluder, Scene, ShadowEdge};
pub use sensor::{ResponseCurve, jpeg_round_trip};

/// Samples per pixel side in the re-rendered regions.
const SAMPLES_PER_SIDE: usize = 3;
/// Pixels added around a projected bounding box (box edges bow under lens distortion).
const FOOTPRINT_MARGIN_PX: f64 = 8.0;
/// Points projected along each side of a window's outline (its sides bow under distortion).
const OUTLINE_SAMPLES: usize = 16;
/// Pixels added around a window's projected outline: the bilinear interpolation that reads a
/// point needs the pixels on both sides of it, and the bounds round down.
const WINDOW_MARGIN_PX: f64 = 2.0;
/// Albedo of the sky, seen above the horizon.
const SKY_ALBEDO: f32 = 1.0;
/// The veil's radiance, as an albedo under the site's light ([`Scene::haze`]): bright, as
/// scattered daylight is.
const VEIL_ALBEDO: f32 = 0.9;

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

/// A frame's noise-free sensor signal ([`Renderer::signal`]).
#[derive(Debug, Clone)]
pub struct SensorSignal {
    rect: PixelRect,
    signal_dn: Vec<f32>,
    /// The scene's analogue gain (the noise it amplifies is added when exposed).
    gain: f32,
}

impl SensorSignal {
    /// A frame of this signal with the sensor noise of `seed` and the camera's response curve:
    /// what [`Renderer::render`] gives for the scene with that seed and no JPEG stage.
    pub fn exposed(&self, seed: u64, response: ResponseCurve) -> GrayImage {
        self.rect
            .exposed(&self.signal_dn, seed, response, self.gain)
    }
}

impl PixelRect {
    /// The 8-bit patch of this rectangle's signal with the noise of `seed`.
    fn exposed(
        &self,
        signal_dn: &[f32],
        seed: u64,
        response: ResponseCurve,
        gain: f32,
    ) -> GrayImage {
        sensor::quantise_with_noise(
            signal_dn,
            ((self.u1 - self.u0) as u32, (self.v1 - self.v0) as u32),
            seed,
            response,
            gain,
        )
    }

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
        let signal = self.signal_within(scene, rects);
        for (index, (rect, signal_dn)) in signal.iter().enumerate() {
            let seed = scene
                .seed
                .wrapping_add((index as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
            let patch = rect.exposed(signal_dn, seed, scene.response, scene.gain as f32);
            image::imageops::replace(&mut frame, &patch, rect.u0 as i64, rect.v0 as i64);
        }
        if scene.stuck_pixels > 0.0 {
            sensor::stick_pixels(&mut frame, scene.stuck_pixels);
        }
        Ok(match scene.jpeg_quality {
            Some(quality) => sensor::jpeg_round_trip(&frame, quality).map_err(RenderError::Jpeg)?,
            None => frame,
        })
    }

    /// The whole frame's sensor signal before noise, gray levels, row-major: the expensive,
    /// noise-free part of a render, so that a study of many frames of one scene (`examples/
    /// false_accepts.rs`) draws only fresh noise per frame ([`SensorSignal::exposed`]).
    pub fn signal(&self, scene: &Scene) -> SensorSignal {
        let full = PixelRect {
            u0: 0,
            v0: 0,
            u1: self.width,
            v1: self.height,
        };
        let mut signal = self.signal_within(scene, &[full]);
        let (rect, signal_dn) = signal.pop().unwrap_or((full, Vec::new()));
        SensorSignal {
            rect,
            signal_dn,
            gain: scene.gain as f32,
        }
    }

    /// The noise-free signal of each rectangle (clipped to the frame): light, optics, bloom.
    fn signal_within(&self, scene: &Scene, rects: &[PixelRect]) -> Vec<(PixelRect, Vec<f32>)> {
        let chair = scene
            .occluder
            .map_or_else(|| self.chair.clone(), |o| self.chair.with_occluder(&o));
        let poses = exposure_poses(scene);
        let dynamic = self.dynamic_regions(scene, &chair, &poses);
        let placements: Vec<ChairPlacement> = poses
            .iter()
            .map(|pose| ChairPlacement::new(&chair, self.centre, *pose))
            .collect();
        rects
            .iter()
            .filter_map(|r| r.clipped(self.width, self.height))
            .map(|rect| {
                let mut radiance = self.lit_background(rect, scene.shadow);
                for region in dynamic.iter().filter_map(|d| d.intersection(&rect)) {
                    self.render_region(region, rect, scene, &chair, &placements, &mut radiance);
                }
                let (width, height) = (rect.u1 - rect.u0, rect.v1 - rect.v0);
                veil(&mut radiance, scene.haze);
                sensor::gaussian_blur(&mut radiance, width, height, scene.defocus_sigma_px);
                sensor::disc_blur(&mut radiance, width, height, scene.defocus_disc_radius_px);
                let vignetting = scene.vignetting.clamp(0.0, 1.0) as f32;
                let exposure = (scene.lux_klux * scene.exposure_scale * scene.gain).max(0.0) as f32
                    * sensor::EXPOSURE_DN_PER_KLUX;
                for (value, index) in radiance.iter_mut().zip(self.frame_indices(rect)) {
                    *value *= exposure * (1.0 - vignetting * (1.0 - self.cos4[index]));
                }
                sensor::bloom(&mut radiance, width, height);
                (rect, radiance)
            })
            .collect()
    }

    /// The frame indices of `rect`'s pixels, row-major.
    fn frame_indices(&self, rect: PixelRect) -> impl Iterator<Item = usize> + use<> {
        let width = self.width;
        (rect.v0..rect.v1).flat_map(move |v| v * width + rect.u0..v * width + rect.u1)
    }

    /// The pixel rectangle that sees a world rectangle of the horizontal plane z = `plane_z_m`,
    /// clipped to the image: its outline projected at [`OUTLINE_SAMPLES`] points a side (lens
    /// distortion bows the sides), and [`WINDOW_MARGIN_PX`] around for the interpolation that
    /// reads it.
    pub fn footprint_of(
        &self,
        min_xy_m: [f64; 2],
        max_xy_m: [f64; 2],
        plane_z_m: f64,
    ) -> Option<PixelRect> {
        let outline =
            crate::geometry::plane_rect_outline(min_xy_m, max_xy_m, plane_z_m, OUTLINE_SAMPLES);
        self.footprint(&outline, WINDOW_MARGIN_PX)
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
                let sum: f32 = SUBSAMPLE_OFFSETS
                    .iter()
                    .map(|&(du, dv)| {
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
        self.frame_indices(rect)
            .map(|index| {
                let (albedo, xy) = (self.background[index], self.ground_xy[index]);
                if xy[0].is_nan() {
                    albedo
                } else {
                    albedo * light_factor(shadow, [f64::from(xy[0]), f64::from(xy[1])])
                }
            })
            .collect()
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
            regions.extend(self.footprint(&corners, FOOTPRINT_MARGIN_PX));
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
            regions.extend(self.footprint(&corners, FOOTPRINT_MARGIN_PX));
        }
        regions
    }

    /// Pixel bounding box of projected points, with a margin, clipped to the image.
    fn footprint(&self, points: &[Vector3<f64>], margin_px: f64) -> Option<PixelRect> {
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
            u0: clip(min[0] - margin_px, self.width),
            v0: clip(min[1] - margin_px, self.height),
            u1: clip(max[0] + margin_px, self.width),
            v1: clip(max[1] + margin_px, self.height),
        };
        (rect.u0 < rect.u1 && rect.v0 < rect.v1).then_some(rect)
    }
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

/// Mixes the veil into the radiance ([`Scene::haze`]).
fn veil(radiance: &mut [f32], haze: f64) {
    let haze = haze.clamp(0.0, 1.0) as f32;
    if haze > 0.0 {
        for value in radiance {
            *value = (1.0 - haze) * *value + haze * VEIL_ALBEDO;
        }
    }
}

#[cfg(test)]
#[path = "render_tests.rs"]
mod tests;
