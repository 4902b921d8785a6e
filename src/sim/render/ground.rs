//! The static site's look: the vehicle's bumper, the lift platform with its rails, textured
//! asphalt, and the light a shadow edge lets through.

use super::ShadowEdge;

/// Far edge (towards the vehicle) and near edge of the lift platform, world x, metres.
const PLATFORM_X_RANGE_M: [f64; 2] = [-0.55, 0.55];
/// Half-width of the platform deck and the rails' inner edge, metres.
const PLATFORM_HALF_WIDTH_M: f64 = 0.45;
const RAIL_INNER_M: f64 = 0.38;

/// Fraction of the light reaching a world point under an optional shadow edge.
pub(super) fn light_factor(shadow: Option<ShadowEdge>, xy: [f64; 2]) -> f32 {
    let Some(edge) = shadow else {
        return 1.0;
    };
    let (s, c) = edge.normal_rad.sin_cos();
    let depth = c * xy[0] + s * xy[1] - edge.offset_m;
    let blend = (depth / edge.penumbra_m.max(1e-6) + 0.5).clamp(0.0, 1.0);
    (1.0 - (1.0 - edge.shade_fraction) * blend) as f32
}

/// Albedo of a painted ground mark (white road paint).
const PAINT_ALBEDO: f32 = 0.8;

/// A square painted on the ground: its centre (x, y) and half its side, metres.
pub(super) type PaintedMark = ([f64; 2], f64);

/// Albedo of the static site: the vehicle's bumper, the lift platform with its rails, the
/// painted marks, asphalt.
pub(super) fn site_albedo(marks: &[PaintedMark], x: f64, y: f64) -> f32 {
    if marks
        .iter()
        .any(|(c, half)| (x - c[0]).abs() <= *half && (y - c[1]).abs() <= *half)
    {
        return PAINT_ALBEDO;
    }
    if x > PLATFORM_X_RANGE_M[1] {
        return 0.06;
    }
    if x >= PLATFORM_X_RANGE_M[0] && y.abs() <= PLATFORM_HALF_WIDTH_M {
        if y.abs() >= RAIL_INNER_M {
            return 0.55;
        }
        let tread = ((x * 60.0).sin() * (y * 60.0).sin()) as f32;
        return 0.30 + 0.03 * tread;
    }
    0.16 + 0.05 * value_noise(x * 12.0, y * 12.0) + 0.03 * value_noise(x * 70.0, y * 70.0)
}

/// Smooth lattice noise in [-1, 1], a fixed texture (not seeded per frame).
fn value_noise(x: f64, y: f64) -> f32 {
    let (ix, iy) = (x.floor(), y.floor());
    let (fx, fy) = (x - ix, y - iy);
    let smooth = |t: f64| t * t * (3.0 - 2.0 * t);
    let lattice = |i: f64, j: f64| {
        let mut h = (i as i64 as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
            ^ (j as i64 as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F);
        h ^= h >> 29;
        h = h.wrapping_mul(0xBF58_476D_1CE4_E5B9);
        h ^= h >> 32;
        (h as f64 / u64::MAX as f64) * 2.0 - 1.0
    };
    let (sx, sy) = (smooth(fx), smooth(fy));
    let top = lattice(ix, iy) * (1.0 - sx) + lattice(ix + 1.0, iy) * sx;
    let bottom = lattice(ix, iy + 1.0) * (1.0 - sx) + lattice(ix + 1.0, iy + 1.0) * sx;
    (top * (1.0 - sy) + bottom * sy) as f32
}
