//! Template search in windows of the fiducial plane, shared by localisation and tracking.
//!
//! Every window is scanned exhaustively — NID at every block position — in a virtual view at
//! `coarse_factor` times the matching scale, rendered directly from the real image through its own
//! lookup table (no decimation of a fine view, which the paper found destroys the small template).
//! Each peak is then re-matched in a small fine view around it, where the score that is reported
//! and thresholded is computed, with a quadratic sub-pixel fit.

use super::nid::{
    KnownScores, MIN_BLOCK_SIGMA_DN, ScoreMap, ScoreScratch, nid_from_zncc, score_map,
    score_map_around,
};
use super::partial::CoverBank;
use super::template::Template;
use crate::calib::Calibration;
use crate::camera::{CameraModel, PlaneGrid, WarpLut, WindowPx};
use image::GrayImage;

mod defocus;
mod margin;
mod reach;

pub use margin::Competitors;

pub use defocus::DEFOCUS_BANK_SIGMA_PX;

/// How far past the docked fiducials the views reach towards the vehicle, metres.
const DOCK_SIDE_MARGIN_M: f64 = 0.2;

/// Every this many block contrasts of a window enter its median.
const MEDIAN_SAMPLE_STRIDE: usize = 7;
/// Matching parameters that fix the virtual views.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViewConfig {
    /// Scale of the fine virtual view, metres per pixel (2.5 mm, as the paper's tracker).
    pub fine_metres_per_px: f64,
    /// The coarse view's scale is this many times the fine one.
    pub coarse_factor: usize,
    /// Fine pixels searched on each side of a coarse peak when refining.
    pub refine_radius_px: usize,
    /// Extra margin around the handoff box covered by the views, metres (room for two window
    /// expansions and the corridor to the dock).
    pub coverage_margin_m: f64,
}

impl Default for ViewConfig {
    fn default() -> Self {
        Self {
            fine_metres_per_px: 0.0025,
            coarse_factor: 2,
            refine_radius_px: 4,
            coverage_margin_m: 1.0,
        }
    }
}

/// A world rectangle on the fiducial plane: `[min_x, max_x] x [min_y, max_y]`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct WorldRect {
    pub min_xy_m: [f64; 2],
    pub max_xy_m: [f64; 2],
}

impl WorldRect {
    pub fn around(centre_xy_m: [f64; 2], half_extent_m: f64) -> Self {
        Self {
            min_xy_m: [
                centre_xy_m[0] - half_extent_m,
                centre_xy_m[1] - half_extent_m,
            ],
            max_xy_m: [
                centre_xy_m[0] + half_extent_m,
                centre_xy_m[1] + half_extent_m,
            ],
        }
    }

    pub fn grown(&self, by_m: f64) -> Self {
        Self {
            min_xy_m: [self.min_xy_m[0] - by_m, self.min_xy_m[1] - by_m],
            max_xy_m: [self.max_xy_m[0] + by_m, self.max_xy_m[1] + by_m],
        }
    }
}

/// What a refined match's contrast is measured against: the scene's typical block contrast
/// ([`CoarseScan::typical_contrast_dn`]) and the least ratio to it the caller's gate accepts
/// ([`super::DetectConfig::min_contrast_ratio`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContrastGate {
    pub typical_contrast_dn: f64,
    pub min_ratio: f64,
}

/// One refined template match.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Match {
    /// Fiducial centre on the fiducial plane.
    pub world_xy_m: [f64; 2],
    /// Fine-view ZNCC at the peak, in [-1, 1].
    pub zncc: f64,
    /// The paper's NID, `2 m n (1 - ZNCC)` of the fine template.
    pub nid: f64,
    /// Standard deviation of the matched block, gray levels (how much signal the fiducial has).
    pub contrast_dn: f64,
    /// Standard deviation over mean of the matched block: high for printed black on a light
    /// gray, low for texture; independent of the light level, not of the response curve.
    pub modulation: f64,
    /// The block's contrast over the search window's typical block contrast
    /// ([`CoarseScan::typical_contrast_dn`]): how far the match stands out of the scene's
    /// texture and noise, whatever the light level.
    pub contrast_ratio: f64,
    /// Share of the print matched: 1 for the whole template, less for a partly covered
    /// fiducial matched by a masked template while tracking ([`super::partial`]).
    pub visible_fraction: f64,
}

/// The best coarse peak of a region of a coarse scan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoarsePeak {
    pub world_xy_m: [f64; 2],
    pub zncc: f64,
    /// Position in the scan's score map.
    pub map_col: usize,
    pub map_row: usize,
}

/// A coarse score map over a window, with the mapping back to the world.
#[derive(Debug, Clone, Default)]
pub struct CoarseScan {
    pub map: ScoreMap,
    /// The median block contrast (sigma) over the window's positions, gray levels: the scene's
    /// texture and noise at the fiducial's scale, what a fiducial must stand out of.
    pub typical_contrast_dn: f64,
    col0: isize,
    row0: isize,
}

/// The virtual views and templates of one calibration, built once (tables are large) and shared.
#[derive(Debug)]
pub struct MatchViews {
    pub camera: CameraModel,
    pub config: ViewConfig,
    fine: WarpLut,
    coarse: WarpLut,
    pub fine_template: Template,
    /// The fine template as a defocused lens shows it ([`DEFOCUS_BANK_SIGMA_PX`]).
    pub defocused_templates: Vec<Template>,
    pub coarse_template: Template,
    /// The fine template and its defocused ones, each masked by cover edges, for a covered
    /// fiducial while tracking.
    pub cover_banks: Vec<CoverBank>,
    /// sigma / mean of the ideal printed design (with its dark surround): the modulation a
    /// perfectly imaged fiducial would have.
    pub design_modulation: f64,
    /// The id of the composite template matched, when the calibration has one.
    pub template_id: Option<u32>,
}

/// Per-user buffers, so that searching allocates nothing in steady state.
#[derive(Debug, Default, Clone)]
pub struct SearchScratch {
    view: Vec<f32>,
    score: ScoreScratch,
    fine_map: ScoreMap,
    /// The blocks about a sharp peak, and their scores against a defocused template.
    bank_view: Vec<f32>,
    bank_map: ScoreMap,
    /// The best defocused template's map so far.
    bank_best: ScoreMap,
    /// The coarse scan's window and view, and before a window expansion the previous ones with
    /// their map, whose pixels and scores the grown scan copies.
    coarse_window: Option<WindowPx>,
    coarse_view: Vec<f32>,
    previous_coarse_view: Vec<f32>,
    previous_coarse_map: ScoreMap,
}

impl MatchViews {
    /// Builds views covering the handoff box, the corridor to the dock and a margin.
    pub fn new(calib: &Calibration, config: ViewConfig) -> Self {
        let camera = CameraModel::new(&calib.camera);
        let site = &calib.site;
        let reach_m = site
            .fiducials_chair_m
            .iter()
            .map(|p| p[0].hypot(p[1]))
            .fold(0.0, f64::max);
        let margin = config.coverage_margin_m + reach_m;
        let [hx, hy] = [site.handoff_pose.x_m, site.handoff_pose.y_m];
        let [tx, ty, _] = site.handoff_tolerance;
        let min = [hx.min(0.0) - tx - margin, hy - ty - margin];
        // Towards the vehicle the chair stops at the dock (x = 0): no need to look further.
        let max = [hx.max(0.0) + reach_m + DOCK_SIDE_MARGIN_M, hy + ty + margin];
        let plane_z = site.fiducial_height_m;
        let fine_grid = PlaneGrid::covering(min, max, config.fine_metres_per_px, plane_z);
        let coarse_scale = config.fine_metres_per_px * config.coarse_factor as f64;
        let coarse_grid = PlaneGrid::covering(min, max, coarse_scale, plane_z);
        let handoff_fiducial = site
            .handoff_pose
            .world_from_chair(site.fiducials_chair_m[0]);
        let footprint = pixel_footprint(&camera, handoff_fiducial, plane_z);
        let design = Template::from_rings(&site.fiducial_rings, config.fine_metres_per_px);
        let fine_template = Template::from_rings_seen_through(
            &site.fiducial_rings,
            config.fine_metres_per_px,
            footprint,
            0.0,
        );
        let defocused_templates: Vec<Template> = DEFOCUS_BANK_SIGMA_PX
            .iter()
            .map(|sigma| {
                Template::from_rings_seen_through(
                    &site.fiducial_rings,
                    config.fine_metres_per_px,
                    footprint,
                    *sigma,
                )
            })
            .collect();
        let coarse_template =
            Template::from_rings_seen_through(&site.fiducial_rings, coarse_scale, footprint, 0.0);
        let composite = calib.template.as_deref().and_then(|t| {
            super::composite::templates_of(t, config.fine_metres_per_px, coarse_scale)
        });
        let template_id = composite.as_ref().map(|(_, _, id)| *id);
        let (fine_template, coarse_template) = composite
            .map_or((fine_template, coarse_template), |(fine, coarse, _)| {
                (fine, coarse)
            });
        let print_radius_m = site.fiducial_rings.first().map_or(0.0, |r| r.radius_m);
        let cover_banks = std::iter::once(&fine_template)
            .chain(&defocused_templates)
            .map(|t| CoverBank::new(t, config.fine_metres_per_px, print_radius_m))
            .collect();
        Self {
            template_id,
            cover_banks,
            design_modulation: design.sigma() / design.mean().max(f64::EPSILON),
            fine: WarpLut::build(&camera, fine_grid),
            coarse: WarpLut::build(&camera, coarse_grid),
            fine_template,
            defocused_templates,
            coarse_template,
            camera,
            config,
        }
    }

    pub fn fine_grid(&self) -> &PlaneGrid {
        self.fine.grid()
    }

    pub fn coarse_grid(&self) -> &PlaneGrid {
        self.coarse.grid()
    }

    /// Scans `rect` exhaustively in the coarse view.
    pub fn coarse_scan(
        &self,
        frame: &GrayImage,
        rect: WorldRect,
        scratch: &mut SearchScratch,
        scan: &mut CoarseScan,
    ) {
        scratch.coarse_window = None;
        self.coarse_scan_grown(frame, rect, scratch, scan);
    }

    /// Scans `rect`, which holds the window `scan` already scanned *in this frame*, computing
    /// only the blocks that scan did not: a window expansion rescans only its new border.
    /// The result is [`Self::coarse_scan`]'s (`nid::score_map_around`).
    pub(crate) fn coarse_scan_grown(
        &self,
        frame: &GrayImage,
        rect: WorldRect,
        scratch: &mut SearchScratch,
        scan: &mut CoarseScan,
    ) {
        let grid = self.coarse.grid();
        let half = self.coarse_template.half_px() as isize;
        let [col_a, row_a] = grid.pixel_of(rect.min_xy_m);
        let [col_b, row_b] = grid.pixel_of(rect.max_xy_m);
        // Block centres cover the rectangle, so the view reaches one template radius beyond it.
        let window = WindowPx {
            col0: col_a.floor() as isize - half,
            row0: row_a.floor() as isize - half,
            width: (col_b.ceil() - col_a.floor()) as usize + 1 + 2 * half as usize,
            height: (row_b.ceil() - row_a.floor()) as usize + 1 + 2 * half as usize,
        };
        let previous = scratch.coarse_window.replace(window);
        std::mem::swap(&mut scratch.coarse_view, &mut scratch.previous_coarse_view);
        std::mem::swap(&mut scan.map, &mut scratch.previous_coarse_map);
        let previous = previous.filter(|inner| window.holds(inner));
        self.coarse.warp_window_around(
            frame,
            window,
            previous.map(|inner| (inner, &scratch.previous_coarse_view[..])),
            &mut scratch.coarse_view,
        );
        // A block's map position is its view column and row: the known scores sit where the
        // known view does.
        let known = previous.map(|inner| KnownScores {
            known: &scratch.previous_coarse_map,
            at: [
                (inner.col0 - window.col0) as usize,
                (inner.row0 - window.row0) as usize,
            ],
        });
        score_map_around(
            &self.coarse_template,
            &scratch.coarse_view,
            (window.width, window.height),
            known,
            &mut scratch.score,
            &mut scan.map,
        );
        scan.typical_contrast_dn = median_or_floor(&scan.map.block_sigma, MIN_BLOCK_SIGMA_DN);
        scan.col0 = window.col0 + half;
        scan.row0 = window.row0 + half;
    }

    /// World position of the block centred at map position `(col, row)` of a scan.
    pub fn coarse_world(&self, scan: &CoarseScan, col: f64, row: f64) -> [f64; 2] {
        self.coarse
            .grid()
            .world_of(scan.col0 as f64 + col, scan.row0 as f64 + row)
    }

    /// The best peak of the map region `[col0, col1) x [row0, row1)`.
    pub fn coarse_peak(
        &self,
        scan: &CoarseScan,
        cols: std::ops::Range<usize>,
        rows: std::ops::Range<usize>,
    ) -> Option<CoarsePeak> {
        let (map_col, map_row, zncc) = scan
            .map
            .best_in(cols.start, rows.start, cols.end, rows.end)?;
        Some(CoarsePeak {
            world_xy_m: self.coarse_world(scan, map_col as f64, map_row as f64),
            zncc: f64::from(zncc),
            map_col,
            map_row,
        })
    }

    /// Re-matches around `guess_xy_m` in the fine view, with a sub-pixel peak.
    pub fn refine(
        &self,
        frame: &GrayImage,
        guess_xy_m: [f64; 2],
        contrast: ContrastGate,
        scratch: &mut SearchScratch,
    ) -> Option<Match> {
        let grid = self.fine.grid();
        let half = self.fine_template.half_px() as isize;
        let radius = self.config.refine_radius_px as isize;
        let [col, row] = grid.pixel_of(guess_xy_m);
        let window = WindowPx {
            col0: col.round() as isize - half - radius,
            row0: row.round() as isize - half - radius,
            width: (2 * (half + radius) + 1) as usize,
            height: (2 * (half + radius) + 1) as usize,
        };
        self.fine.warp_window(frame, window, &mut scratch.view);
        score_map(
            &self.fine_template,
            &scratch.view,
            window.width,
            window.height,
            &mut scratch.score,
            &mut scratch.fine_map,
        );
        let sharp = scratch
            .fine_map
            .best_in(0, 0, window.width, window.height)?;
        let defocused = self.defocused_peak(sharp, window.width, contrast, scratch);
        let (map, best_col, best_row, zncc, view_col0, view_row0) = match defocused {
            Some((col0, row0, col, row, zncc)) => (&scratch.bank_best, col, row, zncc, col0, row0),
            None => (&scratch.fine_map, sharp.0, sharp.1, sharp.2, 0, 0),
        };
        let [dcol, drow] = map.subpixel_offset(best_col, best_row);
        let world_xy_m = grid.world_of(
            (window.col0 + half + (view_col0 + best_col) as isize) as f64 + dcol,
            (window.row0 + half + (view_row0 + best_row) as isize) as f64 + drow,
        );
        let zncc = f64::from(zncc);
        let at = best_row * map.width + best_col;
        Some(Match {
            world_xy_m,
            zncc,
            nid: nid_from_zncc(&self.fine_template, zncc),
            contrast_dn: f64::from(map.block_sigma[at]),
            modulation: f64::from(map.block_sigma[at] / map.block_mean[at].max(f32::EPSILON)),
            contrast_ratio: f64::from(map.block_sigma[at]) / contrast.typical_contrast_dn,
            visible_fraction: 1.0,
        })
    }

    /// Warps the `side`-square window of the fine view centred on the fine pixel nearest
    /// `centre_xy_m` into the scratch; returns that pixel and the window's values.
    pub(crate) fn warp_fine_square<'a>(
        &self,
        frame: &GrayImage,
        centre_xy_m: [f64; 2],
        side: usize,
        scratch: &'a mut SearchScratch,
    ) -> ([isize; 2], &'a [f32]) {
        let [col, row] = self.fine.grid().pixel_of(centre_xy_m);
        let centre = [col.round() as isize, row.round() as isize];
        let half = (side / 2) as isize;
        let window = WindowPx {
            col0: centre[0] - half,
            row0: centre[1] - half,
            width: side,
            height: side,
        };
        self.fine.warp_window(frame, window, &mut scratch.view);
        (centre, &scratch.view)
    }

    /// The fine template's side, pixels (m = n).
    pub fn fine_template_side_px(&self) -> usize {
        self.fine_template.side_px()
    }
}

/// The median of `values` (of every [`MEDIAN_SAMPLE_STRIDE`]-th: neighbouring blocks overlap
/// almost wholly, so a sample loses nothing), at least `floor`.
fn median_or_floor(values: &[f32], floor: f64) -> f64 {
    let mut sorted: Vec<f32> = values
        .iter()
        .step_by(MEDIAN_SAMPLE_STRIDE)
        .copied()
        .collect();
    if sorted.is_empty() {
        return floor;
    }
    let middle = sorted.len() / 2;
    let (_, median, _) = sorted.select_nth_unstable_by(middle, f32::total_cmp);
    f64::from(*median).max(floor)
}

/// World (x, y) displacement on the plane z = `plane_z_m` of one real pixel step along u and v,
/// at the world point `at_xy_m` (zero if the point is not seen).
pub fn pixel_footprint(camera: &CameraModel, at_xy_m: [f64; 2], plane_z_m: f64) -> [[f64; 2]; 2] {
    let Some([u, v]) = camera.project(nalgebra::Vector3::new(at_xy_m[0], at_xy_m[1], plane_z_m))
    else {
        return [[0.0; 2]; 2];
    };
    let hit = |pixel: [f64; 2]| camera.pixel_to_plane(pixel, plane_z_m);
    match (hit([u, v]), hit([u + 1.0, v]), hit([u, v + 1.0])) {
        (Some(c), Some(du), Some(dv)) => {
            [[du[0] - c[0], du[1] - c[1]], [dv[0] - c[0], dv[1] - c[1]]]
        }
        _ => [[0.0; 2]; 2],
    }
}

#[cfg(test)]
mod tests;
