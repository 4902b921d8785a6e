//! Isolated defective pixels (stuck or hot photosites, a dead one lit white) replaced before the
//! warp, in the part of the frame the vision is about to read.
//!
//! At the handoff a print is about 10 x 4 camera pixels; in a 5 kLux frame it differs from the
//! armrest by a few gray levels. One pixel stuck at white on it is some fifty times the print's
//! contrast, and the match's ZNCC falls under the candidates'. Measured on the renderer's
//! stills with 1 % of the pixels stuck white: 0 of 10 found at 5 kLux and 1 of 10 at 20 kLux,
//! against 10 of 10 clean (stuck black: 10 of 10 at each light; 95 kLux: 10 of 10 either way).
//!
//! A sensor's defects are single photosites, after the optics: sharper than anything the lens
//! draws. A pixel is taken for one when it stands clear above its 8 neighbours `n`, above all
//! of them by more than both [`MIN_EXCESS_DN`] and their own spread:
//!
//! `p - max(n) > max(MIN_EXCESS_DN, max(n) - min(n))`,
//!
//! or above all but one, which itself stands so above all its neighbours but the first: two
//! defects side by side. The scene does not pass: the end of a bright line one pixel wide has a
//! neighbour that does not stand clear (the line goes on), the print's light ring is a ring,
//! and sensor noise stays far under the excess. A pixel found is replaced by the median of its
//! 8 neighbours.
//!
//! Only bright defects are repaired. A dark point is what the print's centre dot becomes at the
//! far side of the handoff box (2 cm across, 1-2 camera pixels): taken for a defect by the
//! same test below its neighbours, it was in 7 of 930 stills at 95-120 kLux. Stuck-black pixels
//! did not defeat a print either (1 % of them: 10 of 10 found at 5, 20 and 95 kLux).

use image::GrayImage;
use std::borrow::Cow;

/// Least excess of a defect over its neighbours, gray levels. Sensor noise through a steep
/// response curve's toe stands clear of its neighbours too: on the renderer's stills (0.2-95
/// kLux; linear, sRGB, gamma 0.4 and 0.6; sharp, 1.5 px of defocus, or JPEG q60 with
/// vignetting; 216 frames) by up to 54 gray levels, through gamma 0.4 in the dark (at 95 kLux
/// up to 38). A pixel stuck white stands 100-250 clear of the ground at 5-95 kLux. A hot pixel
/// nearer its neighbours is left: it stays a hazard for a dim print.
pub const MIN_EXCESS_DN: u8 = 64;

/// A rectangle of camera pixels, half open: columns `col0..col1`, rows `row0..row1`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PixelRect {
    pub col0: u32,
    pub row0: u32,
    pub col1: u32,
    pub row1: u32,
}

impl PixelRect {
    /// The whole of `frame`.
    pub fn whole(frame: &GrayImage) -> Self {
        Self {
            col0: 0,
            row0: 0,
            col1: frame.width(),
            row1: frame.height(),
        }
    }

    /// The smallest rectangle holding every point, grown by `margin_px` and cut to a
    /// `width` x `height` frame; `None` without points.
    pub fn bounding(
        points_px: impl IntoIterator<Item = [f64; 2]>,
        margin_px: u32,
        (width, height): (u32, u32),
    ) -> Option<Self> {
        let mut points = points_px.into_iter().peekable();
        points.peek()?;
        let (mut min, mut max) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for point in points {
            for axis in 0..2 {
                min[axis] = min[axis].min(point[axis]);
                max[axis] = max[axis].max(point[axis]);
            }
        }
        let low = |value: f64, limit: u32| {
            (value.floor() as i64 - i64::from(margin_px)).clamp(0, i64::from(limit)) as u32
        };
        let high = |value: f64, limit: u32| {
            (value.ceil() as i64 + 1 + i64::from(margin_px)).clamp(0, i64::from(limit)) as u32
        };
        Some(Self {
            col0: low(min[0], width),
            row0: low(min[1], height),
            col1: high(max[0], width),
            row1: high(max[1], height),
        })
    }

    /// The smallest rectangle holding both.
    pub fn union(self, other: Self) -> Self {
        Self {
            col0: self.col0.min(other.col0),
            row0: self.row0.min(other.row0),
            col1: self.col1.max(other.col1),
            row1: self.row1.max(other.row1),
        }
    }
}

/// `frame` with the isolated defects inside `region` replaced; the frame itself, uncopied, when
/// there are none (the usual case: only the region is read).
pub fn repaired(frame: &GrayImage, region: PixelRect) -> Cow<'_, GrayImage> {
    let defects = isolated_defects(frame, region);
    if defects.is_empty() {
        return Cow::Borrowed(frame);
    }
    let mut copy = frame.clone();
    let width = frame.width() as usize;
    let pixels: &mut [u8] = &mut copy;
    for (index, value) in defects {
        if let Some(pixel) = pixels.get_mut(index[1] as usize * width + index[0] as usize) {
            *pixel = value;
        }
    }
    Cow::Owned(copy)
}

/// The isolated defects inside `region` (the frame's outermost pixels excepted): each pixel's
/// column and row with the median of its neighbours.
pub fn isolated_defects(frame: &GrayImage, region: PixelRect) -> Vec<([u32; 2], u8)> {
    let (width, height) = frame.dimensions();
    let cols = region.col0.max(1) as usize..region.col1.min(width.saturating_sub(1)) as usize;
    let rows = region.row0.max(1)..region.row1.min(height.saturating_sub(1));
    let stride = width as usize;
    let pixels = frame.as_raw();
    let mut defects = Vec::new();
    if cols.is_empty() {
        return defects;
    }
    for row in rows {
        let line = |r: u32| &pixels[r as usize * stride..][..stride];
        let lines = [line(row - 1), line(row), line(row + 1)];
        if !outstanding(lines, cols.clone()).fold(false, |any, out| any | out) {
            continue;
        }
        for (col, out) in cols.clone().zip(outstanding(lines, cols.clone())) {
            let at = [col as u32, row];
            if let Some(median) = out.then(|| defect_repair(frame, at)).flatten() {
                defects.push((at, median));
            }
        }
    }
    defects
}

/// For each pixel of `cols` in the middle row, whether it clears [`MIN_EXCESS_DN`] over one of
/// each pair of its 4-neighbours: necessary for a defect (of two neighbours across it, at most
/// one is its partner), and cheap enough to scan every row the warp reads (a map over zipped
/// slices, which the compiler runs 16 lanes at a time).
fn outstanding(
    [above, here, below]: [&[u8]; 3],
    cols: std::ops::Range<usize>,
) -> impl Iterator<Item = bool> {
    let shifted = |line, by| shifted(line, &cols, by);
    let across = shifted(here, -1)
        .iter()
        .zip(shifted(here, 1))
        .map(|(l, r)| *l.min(r));
    let along = shifted(above, 0)
        .iter()
        .zip(shifted(below, 0))
        .map(|(u, d)| *u.min(d));
    shifted(here, 0)
        .iter()
        .zip(across.zip(along))
        .map(|(p, (across, along))| p.saturating_sub(MIN_EXCESS_DN) > across.max(along))
}

/// The pixels of `line` at `cols` moved by `by` (one each way at most: `cols` leaves the row's
/// first and last pixel out).
fn shifted<'a>(line: &'a [u8], cols: &std::ops::Range<usize>, by: isize) -> &'a [u8] {
    let start = cols.start.saturating_add_signed(by);
    &line[start..start + cols.len()]
}

/// The median of the 8 neighbours of the pixel `at` when it is a defect (the module's test): it
/// clears all 8, or all but its brightest neighbour, which clears all its own but it.
fn defect_repair(frame: &GrayImage, at: [u32; 2]) -> Option<u8> {
    let p = frame.get_pixel(at[0], at[1]).0[0];
    let mut around = neighbours(frame, at)?;
    around.sort_unstable_by_key(|&(_, value)| value);
    let values = around.map(|(_, value)| value);
    let (partner, partner_value) = around[7];
    let partner_clears = || {
        neighbours(frame, partner).is_some_and(|theirs| {
            // Its own neighbours but the pixel itself, for which another of them stands in
            // (a repeated value moves neither their highest nor their spread).
            let stand_in = if theirs[0].0 == at {
                theirs[1].1
            } else {
                theirs[0].1
            };
            let others = theirs.map(|(q, value)| if q == at { stand_in } else { value });
            clears_above(partner_value, &others)
        })
    };
    let defect = clears_above(p, &values) || (clears_above(p, &values[..7]) && partner_clears());
    defect.then(|| (u16::from(values[3]) + u16::from(values[4])).div_ceil(2) as u8)
}

/// Whether a value stands above all of `others` by more than [`MIN_EXCESS_DN`] and their own
/// spread.
fn clears_above(value: u8, others: &[u8]) -> bool {
    let (low, high) = others
        .iter()
        .fold((u8::MAX, u8::MIN), |(lo, hi), &v| (lo.min(v), hi.max(v)));
    let excess = MIN_EXCESS_DN.max(high.saturating_sub(low));
    value.saturating_sub(high) > excess
}

/// The 8 neighbours of `at` with their values; `None` on the frame's outermost pixels.
fn neighbours(frame: &GrayImage, at: [u32; 2]) -> Option<[([u32; 2], u8); 8]> {
    let [col, row] = at;
    if col == 0 || row == 0 || col + 1 >= frame.width() || row + 1 >= frame.height() {
        return None;
    }
    const OFFSETS: [[i32; 2]; 8] = [
        [-1, -1],
        [0, -1],
        [1, -1],
        [-1, 0],
        [1, 0],
        [-1, 1],
        [0, 1],
        [1, 1],
    ];
    Some(OFFSETS.map(|[dc, dr]| {
        let q = [col.wrapping_add_signed(dc), row.wrapping_add_signed(dr)];
        (q, frame.get_pixel(q[0], q[1]).0[0])
    }))
}

#[cfg(test)]
#[path = "defects_tests.rs"]
mod tests;
