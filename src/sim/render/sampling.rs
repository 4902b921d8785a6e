//! How the renderer samples a region: what each pixel centre sees, classified on a coarse grid
//! first, and 3 x 3 samples only where a pixel straddles an edge or the chair moves.

use super::chair::{ChairModel, ChairPlacement, ring_albedo};
use super::ground::{light_factor, site_albedo};
use super::{PixelRect, Renderer, SAMPLES_PER_SIDE, SKY_ALBEDO, Scene};
use nalgebra::Vector3;

/// Around a ground ring, this multiple of its outer radius is sampled finely.
const RING_ZONE_PER_RADIUS: f64 = 1.3;
/// The 4 neighbours of a pixel, whose centre samples tell whether it straddles an edge.
const NEIGHBOURS: [(isize, isize); 4] = [(-1, 0), (1, 0), (0, -1), (0, 1)];

/// Whether [`Renderer::shade`] computes the ground's albedo or only recognises it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Ground {
    Classify,
    /// Shade it with the static background's albedo of this pixel (already antialiased over
    /// the pixel, so a sample of it needs no texture of its own).
    Shade {
        pixel: usize,
    },
}

/// What a ray sees, to decide where a pixel needs more than its centre sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Surface {
    Sky,
    Ground,
    /// A ground look-alike ring.
    Ring,
    /// A chair part (box index; a chair has a handful, and a small index keeps a pixel's
    /// classification in 8 bytes, copied in one move).
    Part(u16),
    /// The printed fiducial zone of a chair part.
    Print(u16),
}

impl Renderer {
    /// The pixel ray's change per pixel along u and along v (central differences of the
    /// neighbouring pixel rays), to interpolate rays through sub-pixel positions.
    fn ray_gradient(&self, u: usize, v: usize) -> (Vector3<f64>, Vector3<f64>) {
        let index = |uu: usize, vv: usize| vv * self.width + uu;
        let (ul, ur) = (u.saturating_sub(1), (u + 1).min(self.width - 1));
        let (vu, vd) = (v.saturating_sub(1), (v + 1).min(self.height - 1));
        let d_du = (self.rays[index(ur, v)] - self.rays[index(ul, v)]) / (ur - ul).max(1) as f64;
        let d_dv = (self.rays[index(u, vd)] - self.rays[index(u, vu)]) / (vd - vu).max(1) as f64;
        (d_du, d_dv)
    }

    /// Re-renders a region: one centre sample a pixel to see what is there, then 3 x 3 samples
    /// where it matters: where any of the 4 neighbours sees another surface or another shade
    /// (silhouettes, the faces of a box, the bands of a printed ring, a penumbra), on look-alike
    /// rings, and on the chair when it moves during the exposure. Inside a uniform face or band
    /// the centre sample is the pixel's value; plain ground keeps the static background.
    pub(super) fn render_region(
        &self,
        region: PixelRect,
        within: PixelRect,
        scene: &Scene,
        chair: &ChairModel,
        placements: &[ChairPlacement],
        radiance: &mut [f32],
    ) {
        let region_width = region.u1 - region.u0;
        let centre =
            self.classify_region(region, scene, chair, scene.chair.map(|_| &placements[0]));
        let moving = placements.len() > 1;
        let seen_at = |u: isize, v: isize| {
            let inside = u >= region.u0 as isize
                && u < region.u1 as isize
                && v >= region.v0 as isize
                && v < region.v1 as isize;
            inside.then(|| centre[(v as usize - region.v0) * region_width + u as usize - region.u0])
        };
        for v in region.v0..region.v1 {
            for u in region.u0..region.u1 {
                let seen = centre[(v - region.v0) * region_width + (u - region.u0)];
                let (ui, vi) = (u as isize, v as isize);
                let on_edge = NEIGHBOURS
                    .iter()
                    .any(|(du, dv)| seen_at(ui + du, vi + dv).is_some_and(|n| n != seen));
                let fine = on_edge
                    || seen.1 == Surface::Ring
                    || (moving && matches!(seen.1, Surface::Part(_) | Surface::Print(_)));
                let index = (v - within.v0) * (within.u1 - within.u0) + (u - within.u0);
                radiance[index] = match (fine, seen.1) {
                    (true, _) => self.supersample(u, v, scene, chair, placements),
                    (false, Surface::Ground | Surface::Sky) => radiance[index],
                    (false, _) => seen.0,
                };
            }
        }
    }

    /// What each pixel centre of `region` sees (row-major), cast on a grid of every other pixel
    /// (and the region's last row and column) first. A pixel between grid samples that agree
    /// exactly, on a plain chair face or on the ground, sees the same (the chair's parts and
    /// the platform span many pixels); one next to print, a look-alike ring or any disagreement
    /// is cast itself. That saves most of the rays on the chair's faces, which fill the
    /// tracker's windows.
    fn classify_region(
        &self,
        region: PixelRect,
        scene: &Scene,
        chair: &ChairModel,
        placement: Option<&ChairPlacement>,
    ) -> Vec<(f32, Surface)> {
        let (width, height) = (region.u1 - region.u0, region.v1 - region.v0);
        let cast = |local_u: usize, local_v: usize| {
            let pixel = (region.v0 + local_v) * self.width + region.u0 + local_u;
            let ray = &self.rays[pixel];
            self.shade(ray, scene, chair, placement, Ground::Classify)
        };
        let mut seen = vec![(0.0, Surface::Sky); width * height];
        for local_v in (0..height).filter(|&l| on_grid(l, height)) {
            for local_u in (0..width).filter(|&l| on_grid(l, width)) {
                seen[local_v * width + local_u] = cast(local_u, local_v);
            }
        }
        for local_v in 0..height {
            let rows = grid_bracket(local_v, height);
            for local_u in 0..width {
                if on_grid(local_u, width) && on_grid(local_v, height) {
                    continue;
                }
                let columns = grid_bracket(local_u, width);
                let first = seen[rows[0] * width + columns[0]];
                let plain = matches!(first.1, Surface::Part(_) | Surface::Ground | Surface::Sky);
                let agree = rows
                    .iter()
                    .all(|r| columns.iter().all(|c| seen[r * width + c] == first));
                seen[local_v * width + local_u] = if plain && agree {
                    first
                } else {
                    cast(local_u, local_v)
                };
            }
        }
        seen
    }

    /// The mean of 3 x 3 samples of a pixel, spread over the exposure's poses; the sample rays
    /// are interpolated from the pixel's ray and its gradient. The four corner samples go first:
    /// when they see the same surface and shade, the edge that flagged the pixel passes beside it
    /// (it lies in one of the two pixels it runs between), and their shade is the pixel's.
    fn supersample(
        &self,
        u: usize,
        v: usize,
        scene: &Scene,
        chair: &ChairModel,
        placements: &[ChairPlacement],
    ) -> f32 {
        let pixel = v * self.width + u;
        let ray = self.rays[pixel];
        let (d_du, d_dv) = self.ray_gradient(u, v);
        let sample = |index: usize| {
            let pose = if placements.len() == 1 {
                0
            } else {
                index % placements.len()
            };
            let (du, dv) = SUBSAMPLE_OFFSETS[index];
            let sample_ray = ray + d_du * du + d_dv * dv;
            self.shade(
                &(sample_ray * sample_ray.norm().recip()),
                scene,
                chair,
                scene.chair.map(|_| &placements[pose]),
                Ground::Shade { pixel },
            )
        };
        let corners = CORNER_SAMPLES.map(sample);
        if corners.iter().all(|seen| *seen == corners[0]) {
            return corners[0].0;
        }
        let mut values = [0.0f32; SAMPLES_PER_SIDE * SAMPLES_PER_SIDE];
        for (index, value) in values.iter_mut().enumerate() {
            *value = match CORNER_SAMPLES.iter().position(|&corner| corner == index) {
                Some(k) => corners[k].0,
                None => sample(index).0,
            };
        }
        values.iter().sum::<f32>() / values.len() as f32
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
                Surface::Print(hit.part as u16)
            } else {
                Surface::Part(hit.part as u16)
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
            let radius = ((hit.x - ring.xy_m[0]).powi(2) + (hit.y - ring.xy_m[1]).powi(2)).sqrt()
                / ring.scale;
            let zone = radius <= RING_ZONE_PER_RADIUS * self.rings[0].radius_m;
            zone.then(|| {
                ring_albedo(&self.rings, radius)
                    .unwrap_or_else(|| site_albedo(&self.marks, hit.x, hit.y))
            })
        });
        let (albedo, surface) = match (near_ring, ground) {
            (Some(albedo), _) => (albedo, Surface::Ring),
            (None, Ground::Classify) => return (0.0, Surface::Ground),
            (None, Ground::Shade { pixel }) if !self.ground_xy[pixel][0].is_nan() => {
                (self.background[pixel], Surface::Ground)
            }
            (None, Ground::Shade { .. }) => {
                (site_albedo(&self.marks, hit.x, hit.y), Surface::Ground)
            }
        };
        (albedo * light_factor(scene.shadow, [hit.x, hit.y]), surface)
    }
}

/// Whether local coordinate `l` of a region `n` pixels long is on the classification grid.
fn on_grid(l: usize, n: usize) -> bool {
    l.is_multiple_of(2) || l + 1 == n
}

/// The grid coordinates on either side of local coordinate `l` (itself twice when on the grid).
fn grid_bracket(l: usize, n: usize) -> [usize; 2] {
    if on_grid(l, n) {
        [l, l]
    } else {
        [l - 1, l + 1]
    }
}

/// The indices in [`SUBSAMPLE_OFFSETS`] of the grid's four corners.
const CORNER_SAMPLES: [usize; 4] = [
    0,
    SAMPLES_PER_SIDE - 1,
    SAMPLES_PER_SIDE * (SAMPLES_PER_SIDE - 1),
    SAMPLES_PER_SIDE * SAMPLES_PER_SIDE - 1,
];

/// Sub-pixel sample offsets of a pixel, a regular 3 x 3 grid.
pub(super) const SUBSAMPLE_OFFSETS: [(f64, f64); SAMPLES_PER_SIDE * SAMPLES_PER_SIDE] =
    subsample_offsets();

const fn subsample_offsets() -> [(f64, f64); SAMPLES_PER_SIDE * SAMPLES_PER_SIDE] {
    let n = SAMPLES_PER_SIDE;
    let mut offsets = [(0.0, 0.0); SAMPLES_PER_SIDE * SAMPLES_PER_SIDE];
    let mut k = 0;
    while k < n * n {
        offsets[k] = (
            ((k % n) as f64 + 0.5) / n as f64 - 0.5,
            ((k / n) as f64 + 0.5) / n as f64 - 0.5,
        );
        k += 1;
    }
    offsets
}
