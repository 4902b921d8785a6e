//! Where the site's fixed parts are in the image, and which patches of them to keep in a
//! reference: textured in both directions (the structure tensor's smaller eigenvalue, so that
//! an edge alone, which slides along itself, is not chosen) and unlike their surroundings (a
//! second peak of the patch against its own frame means a repeating tread that could register
//! one period off).

use super::register::{MaskedPatch, Plane};
use crate::calib::{Calibration, FixedPart, ReferencePatch};
use crate::camera::CameraModel;

/// A patch reaches this far past a fixed part's outline, pixels: its edge against the ground
/// is then inside the patch, the ground beyond (which changes as the van parks elsewhere)
/// hardly.
const MASK_MARGIN_PX: usize = 4;
/// Samples along each edge of a part's outline, to bound its image.
const OUTLINE_SAMPLES_PER_EDGE: usize = 64;
/// Candidate centres are this far apart, pixels.
const CANDIDATE_STEP_PX: usize = 6;
/// A patch's texture in its weaker direction (the mean smaller eigenvalue of the structure
/// tensor per pixel) must be this many times the noise's share of it (half the noise variance,
/// for central differences). At 30 kLux the platform's faint tread gives about 1 (it registers
/// one period off in the next frame's noise); a corner of its rails 10 to 30.
const MIN_TEXTURE_SNR: f64 = 4.0;
/// A chosen patch may look this much like itself elsewhere within the search (ZNCC); a rail
/// corner slid along the rail scores about 0.83.
const MAX_SELF_SIMILARITY: f64 = 0.9;
/// MAD to standard deviation for Gaussian noise.
const MAD_TO_SIGMA: f64 = 1.4826;
/// Variance of the 4-neighbour residual `I - mean(neighbours)` per unit pixel noise variance.
const RESIDUAL_VARIANCE_PER_NOISE: f64 = 1.25;
/// Its own peak is excluded within this many coarse pixels of the true one.
pub(super) const PEAK_EXCLUSION_COARSE_PX: usize = 2;

/// Which pixels show a fixed part (dilated by [`MASK_MARGIN_PX`]), over the parts' bounding box.
#[derive(Debug, Clone)]
pub struct PartMask {
    u0: usize,
    v0: usize,
    width: usize,
    height: usize,
    /// 0 for none, else 1 + the part's index.
    part: Vec<u8>,
}

impl PartMask {
    /// The mask of `calib`'s fixed parts in its camera's frames.
    pub fn build(calib: &Calibration) -> Self {
        let camera = CameraModel::new(&calib.camera);
        let (image_w, image_h) = (
            calib.camera.image_width as usize,
            calib.camera.image_height as usize,
        );
        let parts = &calib.site.fixed_parts;
        let Some([u0, v0, u1, v1]) = outline_bounds(&camera, parts, [image_w, image_h]) else {
            return Self::empty();
        };
        let (width, height) = (u1 - u0, v1 - v0);
        let mut inside = vec![0u8; width * height];
        for row in 0..height {
            for col in 0..width {
                let pixel = [(u0 + col) as f64, (v0 + row) as f64];
                inside[row * width + col] = parts
                    .iter()
                    .position(|part| {
                        camera
                            .pixel_to_plane(pixel, part.z_m)
                            .is_some_and(|xy| part.contains(xy))
                    })
                    .map_or(0, |k| k as u8 + 1);
            }
        }
        Self {
            u0,
            v0,
            width,
            height,
            part: dilate(&inside, width, height, MASK_MARGIN_PX),
        }
    }

    fn empty() -> Self {
        Self {
            u0: 0,
            v0: 0,
            width: 0,
            height: 0,
            part: Vec::new(),
        }
    }

    /// The index of the fixed part at a pixel, if any.
    pub fn part_at(&self, col: usize, row: usize) -> Option<usize> {
        let (c, r) = (col.checked_sub(self.u0)?, row.checked_sub(self.v0)?);
        if c >= self.width || r >= self.height {
            return None;
        }
        self.part[r * self.width + c]
            .checked_sub(1)
            .map(usize::from)
    }

    pub fn contains(&self, col: usize, row: usize) -> bool {
        self.part_at(col, row).is_some()
    }
}

/// The pixel box `[u0, v0, u1, v1)` of the parts' outlines (plus the mask margin), in the image.
fn outline_bounds(
    camera: &CameraModel,
    parts: &[FixedPart],
    size: [usize; 2],
) -> Option<[usize; 4]> {
    let mut bounds = [
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    ];
    for part in parts {
        let corners = &part.corners_m;
        for (k, a) in corners.iter().enumerate() {
            let b = corners[(k + 1) % corners.len()];
            for s in 0..=OUTLINE_SAMPLES_PER_EDGE {
                let f = s as f64 / OUTLINE_SAMPLES_PER_EDGE as f64;
                let world = [a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]), part.z_m];
                if let Some([u, v]) = camera.project(world.into()) {
                    bounds = [
                        bounds[0].min(u),
                        bounds[1].min(v),
                        bounds[2].max(u),
                        bounds[3].max(v),
                    ];
                }
            }
        }
    }
    let margin = (MASK_MARGIN_PX + 1) as f64;
    let clip = |value: f64, limit: usize| value.clamp(0.0, limit as f64) as usize;
    let box_px = [
        clip(bounds[0] - margin, size[0]),
        clip(bounds[1] - margin, size[1]),
        clip(bounds[2] + margin + 1.0, size[0]),
        clip(bounds[3] + margin + 1.0, size[1]),
    ];
    (box_px[0] < box_px[2] && box_px[1] < box_px[3]).then_some(box_px)
}

/// Square dilation of a label image by `radius` (the first non-zero label found wins).
fn dilate(labels: &[u8], width: usize, height: usize, radius: usize) -> Vec<u8> {
    let pass = |source: &[u8], along_rows: bool| {
        let mut out = source.to_vec();
        for row in 0..height {
            for col in 0..width {
                if source[row * width + col] != 0 {
                    continue;
                }
                let (lo, hi, fixed) = if along_rows {
                    (col, width, row)
                } else {
                    (row, height, col)
                };
                let found = (lo.saturating_sub(radius)..(lo + radius + 1).min(hi))
                    .map(|k| {
                        if along_rows {
                            source[fixed * width + k]
                        } else {
                            source[k * width + fixed]
                        }
                    })
                    .find(|l| *l != 0);
                if let Some(label) = found {
                    out[row * width + col] = label;
                }
            }
        }
        out
    };
    pass(&pass(labels, true), false)
}

/// The frame's noise variance over the fixed parts, gray levels squared: from the median
/// absolute 4-neighbour residual, which edges (few pixels) do not move.
fn noise_variance_dn2(plane: &Plane, mask: &PartMask) -> f64 {
    let at = |c: usize, r: usize| f64::from(plane.values[r * plane.width + c]);
    let mut residuals: Vec<f64> = (1..plane.height.saturating_sub(1))
        .flat_map(|r| (1..plane.width.saturating_sub(1)).map(move |c| (c, r)))
        .filter(|&(c, r)| mask.contains(c, r))
        .map(|(c, r)| {
            let neighbours = 0.25 * (at(c - 1, r) + at(c + 1, r) + at(c, r - 1) + at(c, r + 1));
            (at(c, r) - neighbours).abs()
        })
        .collect();
    if residuals.is_empty() {
        return f64::INFINITY;
    }
    let middle = residuals.len() / 2;
    let (_, median, _) = residuals.select_nth_unstable_by(middle, f64::total_cmp);
    (MAD_TO_SIGMA * *median).powi(2) / RESIDUAL_VARIANCE_PER_NOISE
}

/// The smaller eigenvalue of the structure tensor over the masked pixels of a patch, per pixel
/// (central differences): how well the patch pins a displacement in its weaker direction.
fn weaker_texture_dn2(plane: &Plane, mask: &PartMask, centre: [usize; 2], half: usize) -> f64 {
    let (mut xx, mut yy, mut xy, mut n) = (0.0, 0.0, 0.0, 0.0);
    for row in centre[1] - half + 1..centre[1] + half {
        for col in centre[0] - half + 1..centre[0] + half {
            if !mask.contains(col, row) {
                continue;
            }
            let at = |c: usize, r: usize| f64::from(plane.values[r * plane.width + c]);
            let gx = 0.5 * (at(col + 1, row) - at(col - 1, row));
            let gy = 0.5 * (at(col, row + 1) - at(col, row - 1));
            xx += gx * gx;
            yy += gy * gy;
            xy += gx * gy;
            n += 1.0;
        }
    }
    if n == 0.0 {
        return 0.0;
    }
    let (mean, spread) = (0.5 * (xx + yy), (0.25 * (xx - yy).powi(2) + xy * xy).sqrt());
    (mean - spread) / n
}

/// Chooses up to `max_patches` patches of side `2 half + 1` on the fixed parts of `frame`.
pub(super) fn choose_patches(
    calib: &Calibration,
    frame: &Plane,
    half: usize,
    search_coarse_px: usize,
    max_patches: usize,
) -> Vec<ReferencePatch> {
    let mask = PartMask::build(calib);
    let min_texture_dn2 = MIN_TEXTURE_SNR * 0.5 * noise_variance_dn2(frame, &mask);
    let coarse = frame.halved();
    let fits = |c: usize, r: usize| {
        c >= half && r >= half && c + half < frame.width && r + half < frame.height
    };
    let mut candidates: Vec<([usize; 2], f64)> = (0..frame.height)
        .step_by(CANDIDATE_STEP_PX)
        .flat_map(|r| {
            (0..frame.width)
                .step_by(CANDIDATE_STEP_PX)
                .map(move |c| (c, r))
        })
        .filter(|&(c, r)| fits(c, r) && mask.contains(c, r))
        .map(|(c, r)| ([c, r], weaker_texture_dn2(frame, &mask, [c, r], half)))
        .filter(|(_, texture)| *texture >= min_texture_dn2)
        .collect();
    candidates.sort_by(|a, b| b.1.total_cmp(&a.1));
    let mut chosen: Vec<ReferencePatch> = Vec::new();
    for (centre, _) in candidates {
        if chosen.len() == max_patches {
            break;
        }
        let apart = chosen.iter().all(|p| {
            let [u, v] = p.centre_px;
            (u as usize)
                .abs_diff(centre[0])
                .max((v as usize).abs_diff(centre[1]))
                > half
        });
        if apart && distinct(&coarse, &mask, centre, half, search_coarse_px) {
            let part = mask.part_at(centre[0], centre[1]).unwrap_or(0);
            chosen.push(ReferencePatch {
                centre_px: [centre[0] as u32, centre[1] as u32],
                part: calib.site.fixed_parts[part].name.clone(),
            });
        }
    }
    chosen
}

/// Whether the patch at `centre` matches itself nowhere else in its search (coarse level).
fn distinct(
    coarse: &Plane,
    mask: &PartMask,
    centre: [usize; 2],
    half: usize,
    radius: usize,
) -> bool {
    let coarse_centre = [centre[0] / 2, centre[1] / 2];
    let Some(patch) = MaskedPatch::cut(coarse, coarse_centre, half / 2, |c, r| {
        mask.contains(2 * c, 2 * r)
    }) else {
        return false;
    };
    let around = [coarse_centre[0] as isize, coarse_centre[1] as isize];
    patch
        .scores_around(coarse, around, radius)
        .second_best(PEAK_EXCLUSION_COARSE_PX)
        <= MAX_SELF_SIMILARITY
}
