//! The virtual overhead camera (PAPER_NOTES, "Virtual camera warp", eqs. 1-6).
//!
//! A virtual pinhole straight above the fiducial plane z = Zf images that plane orthographically:
//! virtual pixel (col, row) sees the world point `(x0 + row s, y0 + col s, Zf)` at `s` metres per
//! pixel (image right = world +y, image down = world +x, the docking direction). Perspective and
//! lens distortion compose into one lookup table built once per grid: for every virtual pixel,
//! the real pixel it comes from in fixed point (top-left source index and 8-bit bilinear weights).
//! Windows (tessellation subregions, tracking windows) are integer sub-rectangles of a grid, i.e.
//! virtual cameras translated over the plane, so they share one table.

use super::CameraModel;
use image::GrayImage;
use nalgebra::Vector3;

/// Fractional bits of the bilinear weights (weights in 0..=256).
const WEIGHT_BITS: u32 = 8;
const WEIGHT_ONE: u32 = 1 << WEIGHT_BITS;
/// Marks a virtual pixel whose source falls outside the real image.
const OUTSIDE_IMAGE: u32 = u32::MAX;

/// An axis-aligned, regularly sampled rectangle of a horizontal world plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlaneGrid {
    /// World x of the centre of virtual pixel (0, 0).
    pub origin_x_m: f64,
    /// World y of the centre of virtual pixel (0, 0).
    pub origin_y_m: f64,
    pub metres_per_px: f64,
    pub width_px: usize,
    pub height_px: usize,
    pub plane_z_m: f64,
}

impl PlaneGrid {
    /// The smallest grid at `metres_per_px` whose pixel centres cover the world rectangle
    /// `[min_x, max_x] x [min_y, max_y]`.
    pub fn covering(
        min_xy_m: [f64; 2],
        max_xy_m: [f64; 2],
        metres_per_px: f64,
        plane_z_m: f64,
    ) -> Self {
        let rows = ((max_xy_m[0] - min_xy_m[0]) / metres_per_px)
            .ceil()
            .max(0.0) as usize
            + 1;
        let cols = ((max_xy_m[1] - min_xy_m[1]) / metres_per_px)
            .ceil()
            .max(0.0) as usize
            + 1;
        Self {
            origin_x_m: min_xy_m[0],
            origin_y_m: min_xy_m[1],
            metres_per_px,
            width_px: cols,
            height_px: rows,
            plane_z_m,
        }
    }

    /// World (x, y) of a (possibly fractional) virtual pixel `(col, row)`: eq. 1.
    pub fn world_of(&self, col: f64, row: f64) -> [f64; 2] {
        [
            self.origin_x_m + row * self.metres_per_px,
            self.origin_y_m + col * self.metres_per_px,
        ]
    }

    /// Fractional virtual pixel `(col, row)` of a world point: the inverse of [`Self::world_of`].
    pub fn pixel_of(&self, world_xy_m: [f64; 2]) -> [f64; 2] {
        [
            (world_xy_m[1] - self.origin_y_m) / self.metres_per_px,
            (world_xy_m[0] - self.origin_x_m) / self.metres_per_px,
        ]
    }

    /// The sub-rectangle of this grid starting at integer pixel `(col0, row0)`.
    pub fn window(&self, col0: isize, row0: isize, width_px: usize, height_px: usize) -> Self {
        let [x, y] = self.world_of(col0 as f64, row0 as f64);
        Self {
            origin_x_m: x,
            origin_y_m: y,
            width_px,
            height_px,
            ..*self
        }
    }
}

#[derive(Debug, Clone, Copy)]
struct LutEntry {
    /// Index of the top-left source pixel, or [`OUTSIDE_IMAGE`].
    source_index: u32,
    weight_x: u16,
    weight_y: u16,
}

/// The precomputed virtual-camera warp of one [`PlaneGrid`].
#[derive(Debug, Clone)]
pub struct WarpLut {
    grid: PlaneGrid,
    source_width_px: u32,
    source_height_px: u32,
    entries: Vec<LutEntry>,
}

impl WarpLut {
    /// Builds the table: each virtual pixel -> world point (eq. 1) -> real pixel (eqs. 2-6).
    pub fn build(camera: &CameraModel, grid: PlaneGrid) -> Self {
        let mut entries = Vec::with_capacity(grid.width_px * grid.height_px);
        for row in 0..grid.height_px {
            for col in 0..grid.width_px {
                let [x, y] = grid.world_of(col as f64, row as f64);
                let source = camera.project(Vector3::new(x, y, grid.plane_z_m));
                entries.push(lut_entry(source, camera.width_px, camera.height_px));
            }
        }
        Self {
            grid,
            source_width_px: camera.width_px,
            source_height_px: camera.height_px,
            entries,
        }
    }

    pub fn grid(&self) -> &PlaneGrid {
        &self.grid
    }

    /// Warps the sub-rectangle `window` (in this grid's pixels, may reach past its edges) of
    /// `image` into `out` (row-major, `width * height` values in gray levels 0..255). Virtual
    /// pixels outside the grid or whose source is outside the image are 0.
    ///
    /// Bilinear interpolation in fixed point:
    /// `v = ((p00 (1-a) + p01 a)(1-b) + (p10 (1-a) + p11 a) b)` with a, b in 1/256 steps.
    pub fn warp_window(&self, image: &GrayImage, window: WindowPx, out: &mut Vec<f32>) {
        self.warp_window_around(image, window, None, out);
    }

    /// [`Self::warp_window`], copying the pixels of `known` (a window of this grid already
    /// warped from the same image, with its values) where it lies inside `window` instead of
    /// warping them again: each virtual pixel depends only on its own table entry, so the
    /// result is the same to the bit.
    pub fn warp_window_around(
        &self,
        image: &GrayImage,
        window: WindowPx,
        known: Option<(WindowPx, &[f32])>,
        out: &mut Vec<f32>,
    ) {
        debug_assert_eq!(image.width(), self.source_width_px);
        debug_assert_eq!(image.height(), self.source_height_px);
        out.clear();
        out.resize(window.width * window.height, 0.0);
        let known = known.filter(|(inner, values)| {
            values.len() == inner.width * inner.height && window.holds(inner)
        });
        let first_col = (-window.col0).max(0) as usize;
        let last_col =
            (self.grid.width_px as isize - window.col0).clamp(0, window.width as isize) as usize;
        for out_row in 0..window.height {
            let grid_row = window.row0 + out_row as isize;
            if grid_row < 0 || grid_row as usize >= self.grid.height_px {
                continue;
            }
            let grid_row = grid_row as usize;
            let dest = &mut out[out_row * window.width..][..window.width];
            let known_row = known.and_then(|(inner, values)| {
                let row = usize::try_from(grid_row as isize - inner.row0).ok()?;
                let start = usize::try_from(inner.col0 - window.col0).ok()?;
                (row < inner.height).then(|| (start, &values[row * inner.width..][..inner.width]))
            });
            // The columns [lo, hi) of this row that lie on the grid, warped.
            let warp = |dest: &mut [f32], lo: usize, hi: usize| {
                let (lo, hi) = (lo.max(first_col), hi.min(last_col));
                if lo < hi {
                    self.warp_run(
                        image,
                        (grid_row, window.col0 + lo as isize),
                        &mut dest[lo..hi],
                    );
                }
            };
            match known_row {
                Some((start, values)) => {
                    dest[start..start + values.len()].copy_from_slice(values);
                    warp(dest, 0, start);
                    warp(dest, start + values.len(), window.width);
                }
                None => warp(dest, 0, window.width),
            }
        }
    }

    /// Warps the run `dest` of grid row `row` starting at grid column `col` (every pixel of the
    /// run on the grid).
    fn warp_run(&self, image: &GrayImage, (row, col): (usize, isize), dest: &mut [f32]) {
        let pixels = image.as_raw();
        let stride = self.source_width_px as usize;
        let scale = 1.0 / (WEIGHT_ONE * WEIGHT_ONE) as f32;
        let lut_row = &self.entries[row * self.grid.width_px..][..self.grid.width_px];
        let entries = &lut_row[col as usize..][..dest.len()];
        for (value, entry) in dest.iter_mut().zip(entries) {
            if entry.source_index != OUTSIDE_IMAGE {
                *value = bilinear(pixels, stride, *entry) as f32 * scale;
            }
        }
    }

    /// Warps the whole grid into an 8-bit image (the unwarped overhead view the UI shows).
    pub fn warp_to_image(&self, image: &GrayImage) -> GrayImage {
        let mut values = Vec::new();
        self.warp(image, &mut values);
        let pixels = values
            .iter()
            .map(|v| v.round().clamp(0.0, 255.0) as u8)
            .collect();
        GrayImage::from_raw(
            self.grid.width_px as u32,
            self.grid.height_px as u32,
            pixels,
        )
        .unwrap_or_else(|| GrayImage::new(self.grid.width_px as u32, self.grid.height_px as u32))
    }

    /// Warps the whole grid.
    pub fn warp(&self, image: &GrayImage, out: &mut Vec<f32>) {
        let window = WindowPx {
            col0: 0,
            row0: 0,
            width: self.grid.width_px,
            height: self.grid.height_px,
        };
        self.warp_window(image, window, out);
    }
}

/// A sub-rectangle of a grid, in grid pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WindowPx {
    pub col0: isize,
    pub row0: isize,
    pub width: usize,
    pub height: usize,
}

impl WindowPx {
    /// Whether `inner` lies wholly inside this window.
    pub fn holds(&self, inner: &WindowPx) -> bool {
        let ends = |w: &WindowPx| (w.col0 + w.width as isize, w.row0 + w.height as isize);
        let ((col1, row1), (inner_col1, inner_row1)) = (ends(self), ends(inner));
        inner.col0 >= self.col0
            && inner.row0 >= self.row0
            && inner_col1 <= col1
            && inner_row1 <= row1
    }
}

fn lut_entry(source: Option<[f64; 2]>, width_px: u32, height_px: u32) -> LutEntry {
    let outside = LutEntry {
        source_index: OUTSIDE_IMAGE,
        weight_x: 0,
        weight_y: 0,
    };
    let Some([u, v]) = source else {
        return outside;
    };
    let (u0, v0) = (u.floor(), v.floor());
    // Both bilinear neighbours must exist.
    if u0 < 0.0
        || v0 < 0.0
        || u0 + 1.0 > f64::from(width_px - 1)
        || v0 + 1.0 > f64::from(height_px - 1)
    {
        return outside;
    }
    let to_weight = |fraction: f64| (fraction * f64::from(WEIGHT_ONE)).round() as u16;
    LutEntry {
        source_index: v0 as u32 * width_px + u0 as u32,
        weight_x: to_weight(u - u0),
        weight_y: to_weight(v - v0),
    }
}

#[inline]
fn bilinear(pixels: &[u8], stride: usize, entry: LutEntry) -> u32 {
    let index = entry.source_index as usize;
    let (a, b) = (u32::from(entry.weight_x), u32::from(entry.weight_y));
    let p00 = u32::from(pixels[index]);
    let p01 = u32::from(pixels[index + 1]);
    let p10 = u32::from(pixels[index + stride]);
    let p11 = u32::from(pixels[index + stride + 1]);
    let top = p00 * (WEIGHT_ONE - a) + p01 * a;
    let bottom = p10 * (WEIGHT_ONE - a) + p11 * a;
    top * (WEIGHT_ONE - b) + bottom * b
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calib::Calibration;

    fn camera() -> CameraModel {
        CameraModel::new(&Calibration::nominal().unwrap().camera)
    }

    /// An image whose gray level is a known smooth function of the world point it sees on the
    /// plane z = 0.75, so that the warp's output can be predicted exactly.
    fn plane_textured_image(camera: &CameraModel, pattern: impl Fn([f64; 2]) -> f64) -> GrayImage {
        GrayImage::from_fn(camera.width_px, camera.height_px, |u, v| {
            let world = camera
                .pixel_to_plane([f64::from(u), f64::from(v)], 0.75)
                .unwrap_or([0.0; 2]);
            image::Luma([pattern(world).round().clamp(0.0, 255.0) as u8])
        })
    }

    #[test]
    fn warp_maps_each_virtual_pixel_to_the_world_point_it_claims() {
        let camera = camera();
        let pattern = |w: [f64; 2]| 128.0 + 100.0 * (w[0] * 3.0).sin() * (w[1] * 2.0).cos();
        let image = plane_textured_image(&camera, pattern);
        let grid = PlaneGrid::covering([-2.2, -0.6], [-0.2, 0.6], 0.01, 0.75);
        let lut = WarpLut::build(&camera, grid);
        let mut out = Vec::new();
        lut.warp(&image, &mut out);
        let mut worst: f64 = 0.0;
        for row in 0..grid.height_px {
            for col in 0..grid.width_px {
                let expected = pattern(grid.world_of(col as f64, row as f64));
                worst = worst.max((f64::from(out[row * grid.width_px + col]) - expected).abs());
            }
        }
        // Quantisation of the source image (0.5) plus bilinear error of a smooth pattern.
        assert!(worst < 2.0, "worst warp error {worst} gray levels");
    }

    #[test]
    fn window_of_a_grid_equals_the_same_region_of_the_full_warp() {
        let camera = camera();
        let image =
            plane_textured_image(&camera, |w| 100.0 + 60.0 * (w[0] * 9.0).sin() + 40.0 * w[1]);
        let grid = PlaneGrid::covering([-2.0, -0.5], [-1.0, 0.5], 0.005, 0.75);
        let lut = WarpLut::build(&camera, grid);
        let mut full = Vec::new();
        lut.warp(&image, &mut full);
        let window = WindowPx {
            col0: 30,
            row0: 40,
            width: 50,
            height: 20,
        };
        let mut part = Vec::new();
        lut.warp_window(&image, window, &mut part);
        for r in 0..20 {
            for c in 0..50 {
                assert_eq!(part[r * 50 + c], full[(r + 40) * grid.width_px + c + 30]);
            }
        }
    }

    #[test]
    fn a_window_grown_about_a_warped_one_equals_the_same_window_warped_afresh() {
        let camera = camera();
        let image =
            plane_textured_image(&camera, |w| 100.0 + 60.0 * (w[0] * 9.0).sin() + 40.0 * w[1]);
        let grid = PlaneGrid::covering([-2.0, -0.5], [-1.0, 0.5], 0.005, 0.75);
        let lut = WarpLut::build(&camera, grid);
        let (inner, outer) = (
            WindowPx {
                col0: 30,
                row0: 40,
                width: 50,
                height: 20,
            },
            // Past the grid's top-left corner too.
            WindowPx {
                col0: -5,
                row0: -3,
                width: 120,
                height: 90,
            },
        );
        let (mut inner_values, mut fresh, mut grown) = (Vec::new(), Vec::new(), Vec::new());
        lut.warp_window(&image, inner, &mut inner_values);
        lut.warp_window(&image, outer, &mut fresh);
        lut.warp_window_around(&image, outer, Some((inner, &inner_values)), &mut grown);
        assert_eq!(grown, fresh);
        // And the inner window's values are what it copies: altered, they show through.
        inner_values.iter_mut().for_each(|v| *v = -1.0);
        lut.warp_window_around(&image, outer, Some((inner, &inner_values)), &mut grown);
        let inside = (40 + 3) * 120 + 30 + 5;
        assert_eq!(
            (grown[inside], grown[inside - 1]),
            (-1.0, fresh[inside - 1])
        );
    }

    #[test]
    fn window_past_the_grid_edge_reads_zero_there() {
        let camera = camera();
        let image = GrayImage::from_pixel(camera.width_px, camera.height_px, image::Luma([200]));
        let grid = PlaneGrid::covering([-2.0, -0.5], [-1.9, -0.4], 0.01, 0.75);
        let lut = WarpLut::build(&camera, grid);
        let mut out = Vec::new();
        lut.warp_window(
            &image,
            WindowPx {
                col0: -2,
                row0: -1,
                width: 4,
                height: 3,
            },
            &mut out,
        );
        assert_eq!(out[0], 0.0);
        assert!((out[4 + 2] - 200.0).abs() < 1e-3);
    }

    #[test]
    fn the_overview_image_has_the_grid_size_and_the_scene() {
        let camera = camera();
        let image = plane_textured_image(&camera, |w| if w[1] > 0.0 { 200.0 } else { 40.0 });
        let grid = PlaneGrid::covering([-2.4, -0.9], [0.3, 0.9], 0.01, 0.75);
        let overview = WarpLut::build(&camera, grid).warp_to_image(&image);
        assert_eq!(
            overview.dimensions(),
            (grid.width_px as u32, grid.height_px as u32)
        );
        let row = grid.height_px as u32 / 2;
        assert!(
            overview.get_pixel(10, row)[0] < 60
                && overview.get_pixel(grid.width_px as u32 - 10, row)[0] > 180
        );
    }

    #[test]
    fn grid_pixel_and_world_coordinates_are_inverse() {
        let grid = PlaneGrid::covering([-2.0, -0.5], [-1.0, 0.5], 0.0025, 0.75);
        let [c, r] = grid.pixel_of(grid.world_of(12.25, 40.5));
        assert!((c - 12.25).abs() < 1e-9 && (r - 40.5).abs() < 1e-9);
    }
}
