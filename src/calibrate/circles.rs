//! Circle-grid detection (symmetric and OpenCV's asymmetric grid) on real photos: dark blobs
//! against the local brightness (so uneven light does not matter), kept when elliptical, centred
//! by their darkness-weighted centroid, then labelled by growing a lattice from the most regular
//! blob, each step predicted from the last one (so barrel distortion and perspective, which bend
//! and shrink the grid smoothly, are followed).

use super::grid::{Labelled, TargetMiss, order_as_board};
use super::target::TargetSpec;
use image::GrayImage;
use std::collections::{HashMap, VecDeque};

/// A pixel belongs to a blob when darker than this share of its neighbourhood's mean (the
/// print is ~7 % of the white; the board's white with its circles averages ~90 %).
const DARK_SHARE_OF_LOCAL_MEAN: f64 = 0.6;
/// The neighbourhood's side is this share of the image's smaller side.
const LOCAL_WINDOW_SHARE: f64 = 1.0 / 6.0;
/// Blobs smaller than this are noise, pixels.
const MIN_BLOB_AREA_PX: usize = 12;
/// Blobs larger than this share of the image are not circles of a grid.
const MAX_BLOB_AREA_SHARE: f64 = 0.02;
/// A blob's area against the ellipse of its second moments (1 for an ellipse).
const ELLIPSE_FILL: std::ops::RangeInclusive<f64> = 0.8..=1.2;
/// Smallest ratio of a blob's minor to major axis (a circle seen at ~80 degrees).
const MIN_AXIS_RATIO: f64 = 0.2;
/// Blobs kept are within this factor of the median blob's area.
const AREA_FACTOR_TO_MEDIAN: f64 = 5.0;
/// A predicted grid position takes the nearest blob within this share of the step.
const STEP_TOLERANCE: f64 = 0.3;
/// The two opposite neighbours of a seed cancel to within this share of their length.
const SEED_OPPOSITION: f64 = 0.25;

/// One dark, elliptical blob.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Blob {
    pub centre: [f64; 2],
    pub area_px: usize,
}

/// Finds the board's circles and returns their centres in OpenCV's order.
pub fn detect_circle_grid(
    image: &GrayImage,
    spec: &TargetSpec,
) -> Result<Vec<[f64; 2]>, TargetMiss> {
    const WHAT: &str = "circles";
    let blobs = similar_sized(find_blobs(image));
    if blobs.len() < spec.feature_count() {
        return Err(TargetMiss::TooFewFeatures {
            what: WHAT,
            found: blobs.len(),
            needed: spec.feature_count(),
        });
    }
    let centres: Vec<[f64; 2]> = blobs.iter().map(|b| b.centre).collect();
    let labelled = grow_lattice(&centres).ok_or(TargetMiss::NoLattice { what: WHAT })??;
    order_as_board(spec, &labelled, WHAT)
}

/// Dark blobs against the local mean, with their weighted centres.
pub fn find_blobs(image: &GrayImage) -> Vec<Blob> {
    let (width, height) = (image.width() as usize, image.height() as usize);
    let integral = integral_image(image);
    let half = ((width.min(height) as f64 * LOCAL_WINDOW_SHARE) as usize / 2).max(7);
    let local_mean = |u: usize, v: usize| {
        let (u0, v0) = (u.saturating_sub(half), v.saturating_sub(half));
        let (u1, v1) = ((u + half + 1).min(width), (v + half + 1).min(height));
        let at = |x: usize, y: usize| integral[y * (width + 1) + x];
        let sum = at(u1, v1) + at(u0, v0) - at(u1, v0) - at(u0, v1);
        sum as f64 / ((u1 - u0) * (v1 - v0)) as f64
    };
    let raw = image.as_raw();
    let mut reference = vec![0.0_f32; width * height];
    let mut dark = vec![false; width * height];
    for v in 0..height {
        for u in 0..width {
            let mean = local_mean(u, v);
            reference[v * width + u] = mean as f32;
            dark[v * width + u] = f64::from(raw[v * width + u]) < DARK_SHARE_OF_LOCAL_MEAN * mean;
        }
    }
    let max_area = (MAX_BLOB_AREA_SHARE * (width * height) as f64) as usize;
    components(&dark, width, height)
        .into_iter()
        .filter(|c| (MIN_BLOB_AREA_PX..=max_area).contains(&c.pixels.len()))
        .filter_map(|c| c.as_blob(raw, &reference, width, height))
        .collect()
}

fn integral_image(image: &GrayImage) -> Vec<u64> {
    let (width, height) = (image.width() as usize, image.height() as usize);
    let raw = image.as_raw();
    let mut integral = vec![0_u64; (width + 1) * (height + 1)];
    for v in 0..height {
        let mut row_sum = 0_u64;
        for u in 0..width {
            row_sum += u64::from(raw[v * width + u]);
            integral[(v + 1) * (width + 1) + u + 1] = integral[v * (width + 1) + u + 1] + row_sum;
        }
    }
    integral
}

/// A connected set of dark pixels (4-connected).
struct Component {
    pixels: Vec<usize>,
    touches_border: bool,
}

fn components(dark: &[bool], width: usize, height: usize) -> Vec<Component> {
    let mut seen = vec![false; dark.len()];
    let mut found = Vec::new();
    let mut stack = Vec::new();
    for start in 0..dark.len() {
        if !dark[start] || seen[start] {
            continue;
        }
        seen[start] = true;
        stack.push(start);
        let mut component = Component {
            pixels: Vec::new(),
            touches_border: false,
        };
        while let Some(k) = stack.pop() {
            component.pixels.push(k);
            let (u, v) = (k % width, k / width);
            component.touches_border |= u == 0 || v == 0 || u + 1 == width || v + 1 == height;
            let neighbours = [
                (u > 0).then(|| k - 1),
                (u + 1 < width).then(|| k + 1),
                (v > 0).then(|| k - width),
                (v + 1 < height).then(|| k + width),
            ];
            for n in neighbours.into_iter().flatten() {
                if dark[n] && !seen[n] {
                    seen[n] = true;
                    stack.push(n);
                }
            }
        }
        found.push(component);
    }
    found
}

impl Component {
    /// The blob, if the component is an ellipse clear of the border: its centre is the centroid
    /// weighted by darkness `clamp(1 - I / white, 0, 1)` over its box grown by a quarter, with
    /// `white` the board's level about it. Each blurred rim pixel counts as much as the light it
    /// lost, so no threshold decides where the circle ends. (Against the neighbourhood's mean
    /// instead of its white, the faint outer rim was cut off: 0.035 px RMS on the OpenCV
    /// fixture against OpenCV's 0.021; now 0.020.)
    fn as_blob(&self, raw: &[u8], reference: &[f32], width: usize, height: usize) -> Option<Blob> {
        if self.touches_border {
            return None;
        }
        let n = self.pixels.len() as f64;
        let (mut su, mut sv, mut suu, mut svv, mut suv) = (0.0, 0.0, 0.0, 0.0, 0.0);
        let (mut u0, mut v0, mut u1, mut v1) = (usize::MAX, usize::MAX, 0, 0);
        for &k in &self.pixels {
            let (u, v) = (k % width, k / width);
            (u0, v0, u1, v1) = (u0.min(u), v0.min(v), u1.max(u), v1.max(v));
            let (x, y) = (u as f64, v as f64);
            (su, sv, suu, svv, suv) = (su + x, sv + y, suu + x * x, svv + y * y, suv + x * y);
        }
        let (mu, mv) = (su / n, sv / n);
        let (cuu, cvv, cuv) = (suu / n - mu * mu, svv / n - mv * mv, suv / n - mu * mv);
        let spread = ((cuu - cvv).powi(2) + 4.0 * cuv * cuv).sqrt();
        let (major, minor) = ((cuu + cvv + spread) / 2.0, (cuu + cvv - spread) / 2.0);
        if minor <= 0.0 || (minor / major).sqrt() < MIN_AXIS_RATIO {
            return None;
        }
        let ellipse_area = 4.0 * std::f64::consts::PI * (major * minor).sqrt();
        if !ELLIPSE_FILL.contains(&(n / ellipse_area)) {
            return None;
        }
        let grow_u = (u1 - u0) / 4 + 1;
        let grow_v = (v1 - v0) / 4 + 1;
        let rows = v0.saturating_sub(grow_v)..=(v1 + grow_v).min(height - 1);
        let cols = u0.saturating_sub(grow_u)..=(u1 + grow_u).min(width - 1);
        // The board's white about this blob: the mean of the box's pixels brighter than the
        // neighbourhood's mean (which the dark circles pull down).
        let (mut white_sum, mut white_count) = (0.0, 0.0);
        for v in rows.clone() {
            for u in cols.clone() {
                let k = v * width + u;
                if f64::from(raw[k]) > f64::from(reference[k]) {
                    (white_sum, white_count) = (white_sum + f64::from(raw[k]), white_count + 1.0);
                }
            }
        }
        let white = if white_count > 0.0 {
            white_sum / white_count
        } else {
            return None;
        };
        let (mut weight, mut wu, mut wv) = (0.0, 0.0, 0.0);
        for v in rows {
            for u in cols.clone() {
                let w = (1.0 - f64::from(raw[v * width + u]) / white).clamp(0.0, 1.0);
                (weight, wu, wv) = (weight + w, wu + w * u as f64, wv + w * v as f64);
            }
        }
        (weight > 0.0).then(|| Blob {
            centre: [wu / weight, wv / weight],
            area_px: self.pixels.len(),
        })
    }
}

/// The blobs within [`AREA_FACTOR_TO_MEDIAN`] of the median blob's area.
fn similar_sized(mut blobs: Vec<Blob>) -> Vec<Blob> {
    if blobs.is_empty() {
        return blobs;
    }
    let mut areas: Vec<usize> = blobs.iter().map(|b| b.area_px).collect();
    areas.sort_unstable();
    let median = areas[areas.len() / 2] as f64;
    blobs.retain(|b| {
        let ratio = b.area_px as f64 / median;
        (1.0 / AREA_FACTOR_TO_MEDIAN..=AREA_FACTOR_TO_MEDIAN).contains(&ratio)
    });
    blobs
}

fn distance(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

fn nearest(points: &[[f64; 2]], to: [f64; 2]) -> Option<(usize, f64)> {
    points
        .iter()
        .map(|p| distance(*p, to))
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(&b.1))
}

/// The seed: the blob nearest the blobs' centroid whose four nearest neighbours form two opposite
/// pairs, and its two lattice steps.
fn seed(points: &[[f64; 2]]) -> Option<(usize, [[f64; 2]; 2])> {
    let n = points.len() as f64;
    let centroid = points
        .iter()
        .fold([0.0, 0.0], |c, p| [c[0] + p[0] / n, c[1] + p[1] / n]);
    let mut order: Vec<usize> = (0..points.len()).collect();
    order.sort_by(|&a, &b| distance(points[a], centroid).total_cmp(&distance(points[b], centroid)));
    order.into_iter().find_map(|k| {
        let p = points[k];
        let mut others: Vec<[f64; 2]> = points
            .iter()
            .filter(|q| **q != p)
            .map(|q| [q[0] - p[0], q[1] - p[1]])
            .collect();
        others.sort_by(|a, b| a[0].hypot(a[1]).total_cmp(&b[0].hypot(b[1])));
        let four = others.get(..4)?;
        let opposite = |a: [f64; 2], b: [f64; 2]| {
            (a[0] + b[0]).hypot(a[1] + b[1]) < SEED_OPPOSITION * a[0].hypot(a[1])
        };
        let partner = (1..4).find(|&j| opposite(four[0], four[j]))?;
        let rest: Vec<usize> = (1..4).filter(|&j| j != partner).collect();
        opposite(four[rest[0]], four[rest[1]]).then_some((k, [four[0], four[rest[0]]]))
    })
}

/// Labels the blobs by lattice growth from the seed; `None` without a seed, `Some(Err)` when two
/// blobs claim one position.
fn grow_lattice(points: &[[f64; 2]]) -> Option<Result<Vec<Labelled>, TargetMiss>> {
    let (start, steps) = seed(points)?;
    let mut label_of: HashMap<usize, [i64; 2]> = HashMap::from([(start, [0, 0])]);
    let mut at_label: HashMap<[i64; 2], usize> = HashMap::from([([0, 0], start)]);
    // Each labelled blob keeps the last step seen along each lattice axis.
    let mut steps_of: HashMap<usize, [[f64; 2]; 2]> = HashMap::from([(start, steps)]);
    let mut queue = VecDeque::from([start]);
    while let Some(k) = queue.pop_front() {
        let label = label_of[&k];
        for (axis, sign) in [(0, 1), (0, -1), (1, 1), (1, -1)] {
            let mut next = label;
            next[axis] += sign;
            if at_label.contains_key(&next) {
                continue;
            }
            let mut behind = label;
            behind[axis] -= sign;
            let step = match at_label.get(&behind) {
                Some(&b) => [points[k][0] - points[b][0], points[k][1] - points[b][1]],
                None => steps_of[&k][axis].map(|s| s * sign as f64),
            };
            let predicted = [points[k][0] + step[0], points[k][1] + step[1]];
            let Some((found, off)) = nearest(points, predicted) else {
                continue;
            };
            if off > STEP_TOLERANCE * step[0].hypot(step[1]) {
                continue;
            }
            if label_of.contains_key(&found) {
                return Some(Err(TargetMiss::Ambiguous { what: "circles" }));
            }
            let mut inherited = steps_of[&k];
            let actual = [
                points[found][0] - points[k][0],
                points[found][1] - points[k][1],
            ];
            inherited[axis] = actual.map(|s| s * sign as f64);
            label_of.insert(found, next);
            at_label.insert(next, found);
            steps_of.insert(found, inherited);
            queue.push_back(found);
        }
    }
    let mut labelled: Vec<Labelled> = label_of
        .into_iter()
        .map(|(k, lattice)| Labelled {
            lattice,
            pixel: points[k],
        })
        .collect();
    labelled.sort_by_key(|l| (l.lattice[1], l.lattice[0]));
    Some(Ok(labelled))
}
