//! The composite template, the paper's way (PAPER_NOTES "Fiducial matching", Fig. 5): crops of
//! the virtual views centred on located fiducials in frames across the day's light, each
//! z-normalised and averaged ([`Template::from_aligned_crops`]), at both matching scales; and the
//! Fig. 5 measure of a template on a frame: the best NID at the true fiducials against the best
//! NID anywhere else in the search window, and the margin between them.

use super::nid::{ScoreMap, ScoreScratch, nid_from_zncc, score_map};
use super::search::{MatchViews, WorldRect};
use super::template::{Template, TemplateError};
use super::{SearchPrior, Vision, VisionError};
use crate::calib::{CompositeTemplate, TemplateImage, timestamp};
use crate::camera::{CameraModel, PlaneGrid, WarpLut};
use image::GrayImage;
use nalgebra::Vector3;
use serde::Serialize;
use std::time::SystemTime;

/// A block counts as the true match within this many template pixels of a located fiducial.
const TRUE_MATCH_RADIUS_PX: f64 = 2.0;
/// The composite averages this share of the crops, the sharpest (lucky imaging): averaging in
/// defocused or motion-blurred crops blurs the composite, which then matches smooth clutter
/// better (measured: with a third of the crops at 1 px of blur, averaging all of them left the
/// margin below the design template's on 15 of 18 held-out frames, by up to 50 %).
const SHARPEST_FRACTION: f64 = 0.34;
/// A composite keeps at least this many crops.
const MIN_KEPT_CROPS: usize = 2;

/// A block is a false match when its centre is further than this many outer ring radii from
/// both fiducials (nearer, it overlaps the fiducial itself).
const FALSE_MATCH_EXCLUSION_RADII: f64 = 2.0;

/// The `side x side` virtual view at `metres_per_px` centred exactly on a world point of the
/// plane `plane_z_m` (rows along world x, as every view); `None` when it reaches off the frame.
pub fn aligned_crop(
    camera: &CameraModel,
    frame: &GrayImage,
    centre_xy_m: [f64; 2],
    plane_z_m: f64,
    metres_per_px: f64,
    side: usize,
) -> Option<Vec<f32>> {
    let half = (side / 2) as f64 * metres_per_px;
    let grid = PlaneGrid {
        origin_x_m: centre_xy_m[0] - half,
        origin_y_m: centre_xy_m[1] - half,
        metres_per_px,
        width_px: side,
        height_px: side,
        plane_z_m,
    };
    let corners = [[-half, -half], [-half, half], [half, -half], [half, half]];
    let inside = corners.iter().all(|[dx, dy]| {
        let world = Vector3::new(centre_xy_m[0] + dx, centre_xy_m[1] + dy, plane_z_m);
        camera.project(world).is_some_and(|p| camera.contains(p))
    });
    if !inside {
        return None;
    }
    let mut values = Vec::new();
    WarpLut::build(camera, grid).warp(frame, &mut values);
    Some(values)
}

/// Crops collected for a composite, at the fine and the coarse matching scales.
#[derive(Debug, Clone, Default)]
pub struct CompositeBuilder {
    fine: Vec<Vec<f32>>,
    coarse: Vec<Vec<f32>>,
    /// Frames offered in which the chair was not found (so gave no crops).
    pub frames_missed: usize,
}

impl CompositeBuilder {
    /// Locates the chair in `frame` and, when found, keeps both fiducials' crops. Returns
    /// whether it was found.
    pub fn add_frame(
        &mut self,
        vision: &mut Vision,
        frame: &GrayImage,
    ) -> Result<bool, VisionError> {
        let Ok(found) = vision.locate(frame, SearchPrior::Handoff)? else {
            self.frames_missed += 1;
            return Ok(false);
        };
        let views = vision.views().clone();
        let plane_z_m = views.fine_grid().plane_z_m;
        let scales = [
            (
                views.fine_grid().metres_per_px,
                views.fine_template.side_px(),
            ),
            (
                views.coarse_grid().metres_per_px,
                views.coarse_template.side_px(),
            ),
        ];
        for fiducial in found.fiducials {
            let crops: Option<Vec<Vec<f32>>> = scales
                .iter()
                .map(|(scale, side)| {
                    aligned_crop(
                        &views.camera,
                        frame,
                        [fiducial.x_m, fiducial.y_m],
                        plane_z_m,
                        *scale,
                        *side,
                    )
                })
                .collect();
            if let Some(mut crops) = crops {
                self.coarse.push(crops.pop().unwrap_or_default());
                self.fine.push(crops.pop().unwrap_or_default());
            }
        }
        Ok(true)
    }

    pub fn crops(&self) -> usize {
        self.fine.len()
    }

    /// The indices of the sharpest [`SHARPEST_FRACTION`] of the crops.
    fn sharpest(&self) -> Vec<usize> {
        let mut order: Vec<(usize, f64)> = self
            .fine
            .iter()
            .enumerate()
            .map(|(k, crop)| (k, sharpness(crop)))
            .collect();
        order.sort_by(|a, b| b.1.total_cmp(&a.1));
        let keep = ((order.len() as f64 * SHARPEST_FRACTION).ceil() as usize)
            .max(MIN_KEPT_CROPS)
            .min(order.len());
        order.into_iter().take(keep).map(|(k, _)| k).collect()
    }

    /// The composite of the crops so far, for views at `fine_metres_per_px` and
    /// `coarse_metres_per_px`.
    pub fn build(
        &self,
        fine_metres_per_px: f64,
        coarse_metres_per_px: f64,
        now: SystemTime,
    ) -> Result<CompositeTemplate, TemplateError> {
        let image =
            |crops: &[Vec<f32>], metres_per_px: f64| -> Result<TemplateImage, TemplateError> {
                let side = (crops.first().map_or(0, Vec::len) as f64).sqrt().round() as usize;
                let template = Template::from_aligned_crops(side, crops)?;
                Ok(TemplateImage {
                    metres_per_px,
                    side_px: side,
                    values: template.values().to_vec(),
                })
            };
        let kept = self.sharpest();
        let pick = |crops: &[Vec<f32>]| -> Vec<Vec<f32>> {
            kept.iter().map(|k| crops[*k].clone()).collect()
        };
        Ok(CompositeTemplate {
            fine: image(&pick(&self.fine), fine_metres_per_px)?,
            coarse: image(&pick(&self.coarse), coarse_metres_per_px)?,
            crops: kept.len(),
            built_at: timestamp(now),
        })
    }
}

/// The mean squared gradient of a square crop over its variance (gain and offset cancel): a
/// defocused or motion-blurred fiducial has softer edges and scores lower.
fn sharpness(crop: &[f32]) -> f64 {
    let side = (crop.len() as f64).sqrt().round() as usize;
    let n = crop.len() as f64;
    let (_, sigma) = super::template::mean_and_sigma(crop);
    let mut energy = 0.0;
    for row in 0..side.saturating_sub(1) {
        for col in 0..side.saturating_sub(1) {
            let at = |c: usize, r: usize| f64::from(crop[r * side + c]);
            energy += (at(col + 1, row) - at(col, row)).powi(2)
                + (at(col, row + 1) - at(col, row)).powi(2);
        }
    }
    energy / n / (sigma * sigma).max(f64::EPSILON)
}

/// The Fig. 5 measure of one template on one frame, NID (eq. 7: 0 is a perfect match).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct NidMargin {
    /// The weaker of the two fiducials' best NID.
    pub true_nid: f64,
    /// The best NID away from both fiducials in the search window.
    pub false_nid: f64,
    /// `false_nid - true_nid`: how far the true matches stand out (larger is safer).
    pub margin_nid: f64,
}

/// Scores `template` (of the fine scale) over the search window `window` of `frame` in a fine
/// view of `views` and measures the true fiducials at `fiducials_xy_m` against the rest.
pub fn nid_margin(
    views: &MatchViews,
    frame: &GrayImage,
    template: &Template,
    window: WorldRect,
    fiducials_xy_m: [[f64; 2]; 2],
    outer_radius_m: f64,
) -> NidMargin {
    let (metres_per_px, plane_z_m) = (views.fine_grid().metres_per_px, views.fine_grid().plane_z_m);
    let camera = &views.camera;
    let half = template.half_px() as f64 * metres_per_px;
    let grid = PlaneGrid::covering(
        [window.min_xy_m[0] - half, window.min_xy_m[1] - half],
        [window.max_xy_m[0] + half, window.max_xy_m[1] + half],
        metres_per_px,
        plane_z_m,
    );
    let mut view = Vec::new();
    WarpLut::build(camera, grid).warp(frame, &mut view);
    let mut map = ScoreMap::default();
    score_map(
        template,
        &view,
        grid.width_px,
        grid.height_px,
        &mut ScoreScratch::default(),
        &mut map,
    );
    let offset = template.half_px() as f64;
    let (mut best_true, mut best_false) = ([f64::from(-1.0f32); 2], -1.0f64);
    for row in 0..map.height {
        for col in 0..map.width {
            let xy = grid.world_of(col as f64 + offset, row as f64 + offset);
            let zncc = f64::from(map.at(col, row));
            let distances = fiducials_xy_m.map(|f| (f[0] - xy[0]).hypot(f[1] - xy[1]));
            for (k, d) in distances.iter().enumerate() {
                if *d <= TRUE_MATCH_RADIUS_PX * metres_per_px {
                    best_true[k] = best_true[k].max(zncc);
                }
            }
            if distances
                .iter()
                .all(|d| *d > FALSE_MATCH_EXCLUSION_RADII * outer_radius_m)
            {
                best_false = best_false.max(zncc);
            }
        }
    }
    let true_nid = nid_from_zncc(template, best_true[0].min(best_true[1]));
    let false_nid = nid_from_zncc(template, best_false);
    NidMargin {
        true_nid,
        false_nid,
        margin_nid: false_nid - true_nid,
    }
}

/// The fine and coarse templates of a composite, when it was built at these scales (a composite
/// of another scale is ignored, said in the log: the design is used instead).
pub(super) fn templates_of(
    composite: &CompositeTemplate,
    fine_metres_per_px: f64,
    coarse_metres_per_px: f64,
) -> Option<(Template, Template, u32)> {
    let same_scale = |image: &TemplateImage, scale: f64| (image.metres_per_px - scale).abs() < 1e-9;
    if !same_scale(&composite.fine, fine_metres_per_px)
        || !same_scale(&composite.coarse, coarse_metres_per_px)
    {
        log::warn!(
            "the composite template {:08x} is of another scale; matching the design",
            composite.id()
        );
        return None;
    }
    let template = |image: &TemplateImage| Template::from_gray(image.side_px, image.values.clone());
    match (template(&composite.fine), template(&composite.coarse)) {
        (Ok(fine), Ok(coarse)) => Some((fine, coarse, composite.id())),
        (Err(error), _) | (_, Err(error)) => {
            log::warn!("the composite template is unusable ({error}); matching the design");
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ring_image(metres_per_px: f64, side: usize) -> TemplateImage {
        let half = (side / 2) as f64;
        let values = (0..side * side)
            .map(|i| {
                let r = ((i % side) as f64 - half).hypot((i / side) as f64 - half);
                if (half * 0.4..half * 0.8).contains(&r) {
                    150.0
                } else {
                    10.0
                }
            })
            .collect();
        TemplateImage {
            metres_per_px,
            side_px: side,
            values,
        }
    }

    fn composite(fine_metres_per_px: f64) -> CompositeTemplate {
        CompositeTemplate {
            fine: ring_image(fine_metres_per_px, 29),
            coarse: ring_image(2.0 * fine_metres_per_px, 15),
            crops: 4,
            built_at: "19700101-000000".into(),
        }
    }

    #[test]
    fn a_composite_is_matched_only_at_the_scales_it_was_built_for() {
        let matching = composite(0.0025);
        let (fine, coarse, id) = templates_of(&matching, 0.0025, 0.005).expect("same scales");
        assert_eq!(
            (fine.side_px(), coarse.side_px(), id),
            (29, 15, matching.id())
        );
        assert!(templates_of(&composite(0.003), 0.0025, 0.005).is_none());
    }

    #[test]
    fn the_sharpest_crops_are_the_ones_kept() {
        let sharp = ring_image(0.0025, 29).values;
        // The same ring, box-blurred along rows: softer edges.
        let blurred: Vec<f32> = (0..sharp.len())
            .map(|i| {
                let (row, col) = (i / 29, i % 29);
                let at = |c: usize| sharp[row * 29 + c.min(28)];
                (at(col.saturating_sub(1)) + at(col) + at(col + 1)) / 3.0
            })
            .collect();
        assert!(sharpness(&sharp) > sharpness(&blurred));
        let builder = CompositeBuilder {
            fine: vec![
                blurred.clone(),
                sharp.clone(),
                blurred.clone(),
                sharp,
                blurred.clone(),
                blurred,
            ],
            coarse: vec![vec![0.0; 4]; 6],
            frames_missed: 0,
        };
        let kept = builder.sharpest();
        // A third of six, rounded up over the 0.34: both sharp crops and one blurred.
        assert_eq!(kept.len(), 3);
        assert_eq!(&kept[..2], &[1, 3]);
    }
}
