//! Which camera pixels a search of a window reads, so that the frame's isolated defects
//! (`camera::defects`) are repaired there, before the warp, and nowhere else: a tracked frame
//! reads two small windows, and scanning the whole frame for defects would cost more than
//! tracking it.

use super::{MatchViews, WorldRect};
use crate::camera::defects::{self, PixelRect};
use image::GrayImage;
use std::borrow::Cow;

/// Border points sampled on each side of a window to bound the camera pixels it covers: a lens
/// bends the side's image, by less than a pixel between samples this close.
const BORDER_SAMPLES_PER_SIDE: usize = 4;
/// Camera pixels added about that bound: the warp's bilinear taps and the bend between samples.
const BORDER_MARGIN_PX: u32 = 2;
/// Fine pixels a defocused template is tried about the sharp peak, plus one for rounding the
/// peak to a pixel (`defocus::DEFOCUS_BANK_RADIUS_PX` is 1).
const BANK_AND_ROUNDING_PX: usize = 2;

impl MatchViews {
    /// `frame` with its isolated defective pixels repaired wherever a search of `windows` reads;
    /// the frame itself when there are none. Only the warp reads the repair: the compression
    /// floor is the codec's, read from the frame as it came.
    pub(crate) fn repaired<'f>(
        &self,
        frame: &'f GrayImage,
        windows: &[WorldRect],
    ) -> Cow<'f, GrayImage> {
        let region = windows
            .iter()
            .filter_map(|window| self.pixels_read(*window))
            .reduce(PixelRect::union);
        match region {
            Some(region) => defects::repaired(frame, region),
            None => Cow::Borrowed(frame),
        }
    }

    /// The camera pixels a search of `window` may read: the window grown by the farthest a view
    /// reaches past it ([`Self::reach_past_window_m`]), projected.
    pub(crate) fn pixels_read(&self, window: WorldRect) -> Option<PixelRect> {
        let grown = window.grown(self.reach_past_window_m());
        let [x0, y0] = grown.min_xy_m;
        let [x1, y1] = grown.max_xy_m;
        let along = |a: f64, b: f64| {
            (0..=BORDER_SAMPLES_PER_SIDE)
                .map(move |i| a + (b - a) * i as f64 / BORDER_SAMPLES_PER_SIDE as f64)
        };
        let border = along(x0, x1)
            .flat_map(|x| [[x, y0], [x, y1]])
            .chain(along(y0, y1).flat_map(|y| [[x0, y], [x1, y]]));
        let plane_z_m = self.fine.grid().plane_z_m;
        let pixels = border
            .filter_map(|[x, y]| self.camera.project(nalgebra::Vector3::new(x, y, plane_z_m)));
        let size = (self.camera.width_px, self.camera.height_px);
        PixelRect::bounding(pixels, BORDER_MARGIN_PX, size)
    }

    /// The farthest a view reaches past a searched window, metres. Block centres cover the
    /// window: the coarse view reaches a coarse template's half side past it; a refinement
    /// reaches the fine template's half side and its radius past a candidate, the defocused
    /// templates theirs about the sharp peak, a covered match its bank's half view about its
    /// prediction (within a fine template of the window).
    pub(crate) fn reach_past_window_m(&self) -> f64 {
        let fine_m = self.fine.grid().metres_per_px;
        let fine_half_px = std::iter::once(&self.fine_template)
            .chain(&self.defocused_templates)
            .map(|t| t.half_px())
            .chain(self.cover_banks.iter().map(|b| b.view_side_px() / 2))
            .max()
            .unwrap_or(0);
        let fine_reach_px = fine_half_px + self.config.refine_radius_px + BANK_AND_ROUNDING_PX;
        let coarse_m = self.coarse.grid().metres_per_px;
        let coarse_reach_m = (self.coarse_template.half_px() + 1) as f64 * coarse_m;
        (fine_reach_px as f64 * fine_m).max(coarse_reach_m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calib::Calibration;
    use crate::vision::search::ViewConfig;

    #[test]
    fn every_pixel_a_window_and_its_reach_cover_lies_in_the_region_read() {
        let calib = Calibration::nominal().unwrap();
        let views = MatchViews::new(&calib, ViewConfig::default());
        let handoff = calib.site.handoff_pose;
        let reach_m = views.reach_past_window_m();
        for (centre, half_m) in [
            (
                handoff.world_from_chair(calib.site.fiducials_chair_m[0]),
                0.18,
            ),
            ([-0.4, 0.25], 0.18),
            ([handoff.x_m, handoff.y_m], 0.8),
        ] {
            let window = WorldRect::around(centre, half_m);
            let region = views.pixels_read(window).unwrap();
            let grown = window.grown(reach_m);
            let step_m = 0.0025;
            let steps = |a: f64, b: f64| {
                (0..=((b - a) / step_m) as usize).map(move |i| a + i as f64 * step_m)
            };
            for x in steps(grown.min_xy_m[0], grown.max_xy_m[0]) {
                for y in steps(grown.min_xy_m[1], grown.max_xy_m[1]) {
                    let point = nalgebra::Vector3::new(x, y, calib.site.fiducial_height_m);
                    let Some([u, v]) = views.camera.project(point) else {
                        continue;
                    };
                    // The bilinear taps: the pixel and the next one each way.
                    let inside = u.floor() >= f64::from(region.col0)
                        && u.floor() + 1.0 < f64::from(region.col1)
                        && v.floor() >= f64::from(region.row0)
                        && v.floor() + 1.0 < f64::from(region.row1);
                    let last = [views.camera.width_px - 1, views.camera.height_px - 1];
                    let in_frame =
                        u >= 0.0 && v >= 0.0 && u < f64::from(last[0]) && v < f64::from(last[1]);
                    assert!(
                        !in_frame || inside,
                        "({x:.3}, {y:.3}) at ({u:.1}, {v:.1}) outside {region:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn the_reach_holds_a_refinement_and_a_coarse_block() {
        let calib = Calibration::nominal().unwrap();
        let views = MatchViews::new(&calib, ViewConfig::default());
        let fine_m = views.fine_grid().metres_per_px;
        let refinement_m =
            (views.fine_template.half_px() + views.config.refine_radius_px) as f64 * fine_m;
        let coarse_m = views.coarse_template.half_px() as f64 * views.coarse_grid().metres_per_px;
        let reach_m = views.reach_past_window_m();
        assert!(reach_m > refinement_m && reach_m > coarse_m, "{reach_m} m");
    }
}
