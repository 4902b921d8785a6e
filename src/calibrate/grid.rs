//! From a lattice of detected features, labelled in whatever basis the detector chose, to the
//! board's features in OpenCV's order: the labels are matched to the board's layout under the
//! eight symmetries of the square lattice, mirrored labellings (a board seen from behind) are
//! refused, and a board that is partial or matches ambiguously is refused with its reason.

use super::target::{TargetKind, TargetSpec};
use super::zhang::homography;
use std::collections::HashMap;

/// Why a view's board was not found.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TargetMiss {
    /// Too few candidate features (circles or corners) in the image.
    #[error("only {found} candidate {what} in the image; the board has {needed}")]
    TooFewFeatures {
        what: &'static str,
        found: usize,
        needed: usize,
    },
    /// No feature has the regular neighbourhood a grid starts from.
    #[error("no regular grid of {what} in the image")]
    NoLattice { what: &'static str },
    /// The grid found is smaller than the board: part of it is out of view or hidden.
    #[error("partial board: {found} of its {needed} {what} form a grid")]
    Partial {
        what: &'static str,
        found: usize,
        needed: usize,
    },
    /// The grid found has more features than the board, or a shape that is not the board's.
    #[error("the grid found ({found} {what}, {cols} x {rows}) is not the {needed}-feature board")]
    NotTheBoard {
        what: &'static str,
        found: usize,
        cols: i64,
        rows: i64,
        needed: usize,
    },
    /// Two features claim the same place of the grid.
    #[error("ambiguous grid: two {what} claim one grid position")]
    Ambiguous { what: &'static str },
}

/// A detected feature at a lattice position of the detector's own labelling.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Labelled {
    pub lattice: [i64; 2],
    pub pixel: [f64; 2],
}

/// Largest coefficient of the lattice basis changes tried: a detector may label along a
/// diagonal where perspective made it the shorter step, so that its basis is the board's up to
/// a shear as well as a symmetry.
const BASIS_COEFFICIENT: i64 = 2;

/// Every change of lattice basis (integer matrix `[[a, b], [c, d]]`, det +-1) with coefficients
/// up to [`BASIS_COEFFICIENT`]: the square lattice's eight symmetries and the shears.
fn basis_changes() -> Vec<[i64; 4]> {
    let range = -BASIS_COEFFICIENT..=BASIS_COEFFICIENT;
    let mut changes = Vec::new();
    for a in range.clone() {
        for b in range.clone() {
            for c in range.clone() {
                for d in range.clone() {
                    if (a * d - b * c).abs() == 1 {
                        changes.push([a, b, c, d]);
                    }
                }
            }
        }
    }
    changes
}

/// Orders labelled features as the board's layout (row by row, OpenCV's order), whatever basis
/// the detector labelled its lattice in. On the asymmetric grid the lattice is the diagonal one:
/// in its own basis, label `(a, b)` is board units `(a - b, a + b)`.
pub fn order_as_board(
    spec: &TargetSpec,
    features: &[Labelled],
    what: &'static str,
) -> Result<Vec<[f64; 2]>, TargetMiss> {
    let needed = spec.feature_count();
    let diagonal = spec.kind == TargetKind::AsymmetricCircles;
    if features.len() < needed {
        return Err(TargetMiss::Partial {
            what,
            found: features.len(),
            needed,
        });
    }
    let layout: HashMap<[i64; 2], usize> = spec
        .layout_units()
        .into_iter()
        .enumerate()
        .map(|(k, unit)| (unit, k))
        .collect();
    let candidates: Vec<Vec<[f64; 2]>> = basis_changes()
        .iter()
        .filter_map(|m| reorder(features, m, diagonal, &layout))
        .filter(|ordered| seen_from_the_front(spec, ordered))
        .collect();
    // Of the board's own symmetries, the one that starts nearest the image's top left.
    candidates
        .into_iter()
        .min_by(|a, b| (a[0][0] + a[0][1]).total_cmp(&(b[0][0] + b[0][1])))
        .ok_or_else(|| {
            let span = |axis: usize| {
                let values = features.iter().map(|f| f.lattice[axis]);
                values.clone().max().unwrap_or(0) - values.min().unwrap_or(0) + 1
            };
            TargetMiss::NotTheBoard {
                what,
                found: features.len(),
                cols: span(0),
                rows: span(1),
                needed,
            }
        })
}

/// The features in layout order under one basis change, if it maps them onto the layout exactly.
fn reorder(
    features: &[Labelled],
    m: &[i64; 4],
    diagonal: bool,
    layout: &HashMap<[i64; 2], usize>,
) -> Option<Vec<[f64; 2]>> {
    let mapped: Vec<[i64; 2]> = features
        .iter()
        .map(|f| {
            let [x, y] = f.lattice;
            let [a, b] = [m[0] * x + m[1] * y, m[2] * x + m[3] * y];
            if diagonal { [a - b, a + b] } else { [a, b] }
        })
        .collect();
    let min_x = mapped.iter().map(|p| p[0]).min()?;
    let min_y = mapped.iter().map(|p| p[1]).min()?;
    let mut ordered = vec![None; layout.len()];
    for (p, feature) in mapped.iter().zip(features) {
        let slot = ordered.get_mut(*layout.get(&[p[0] - min_x, p[1] - min_y])?)?;
        if slot.replace(feature.pixel).is_some() {
            return None;
        }
    }
    ordered.into_iter().collect()
}

/// Whether the board's x and y axes appear in the image as the image's own (u right, v down)
/// do, up to a rotation: a mirrored labelling would put the board behind the camera.
fn seen_from_the_front(spec: &TargetSpec, ordered: &[[f64; 2]]) -> bool {
    let board: Vec<[f64; 2]> = spec
        .layout_units()
        .into_iter()
        .map(|[x, y]| [x as f64, y as f64])
        .collect();
    homography(&board, ordered).is_some_and(|h| {
        // Sign of the Jacobian determinant of the mapping at the board's first feature.
        let w = h[(2, 2)];
        let (a, b, d, e) = (h[(0, 0)], h[(0, 1)], h[(1, 0)], h[(1, 1)]);
        let (g, hh) = (h[(2, 0)], h[(2, 1)]);
        let (u, v) = (h[(0, 2)] / w, h[(1, 2)] / w);
        let du_dx = (a - u * g) / w;
        let du_dy = (b - u * hh) / w;
        let dv_dx = (d - v * g) / w;
        let dv_dy = (e - v * hh) / w;
        du_dx * dv_dy - du_dy * dv_dx > 0.0
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(spec: &TargetSpec, transform: impl Fn([i64; 2]) -> [i64; 2]) -> Vec<Labelled> {
        spec.layout_units()
            .into_iter()
            .map(|unit| Labelled {
                lattice: transform(unit),
                pixel: [100.0 + 20.0 * unit[0] as f64, 50.0 + 20.0 * unit[1] as f64],
            })
            .collect()
    }

    #[test]
    fn a_rotated_labelling_is_put_back_in_opencv_order() {
        let spec = TargetSpec::parse("chessboard:5x4:0.03").unwrap();
        let features = grid(&spec, |[x, y]| [-y + 7, x - 2]);
        let ordered = order_as_board(&spec, &features, "corners").unwrap();
        let expected: Vec<[f64; 2]> = grid(&spec, |u| u).iter().map(|f| f.pixel).collect();
        assert_eq!(ordered, expected);
    }

    #[test]
    fn a_mirrored_labelling_is_read_the_right_way_round() {
        let spec = TargetSpec::parse("circles:4x3:0.03").unwrap();
        let features = grid(&spec, |[x, y]| [-x, y]);
        let ordered = order_as_board(&spec, &features, "circles").unwrap();
        assert_eq!(ordered[0], [100.0, 50.0]);
        assert_eq!(ordered[1], [120.0, 50.0]);
    }

    #[test]
    fn the_asymmetric_grid_is_ordered_from_its_diagonal_lattice() {
        let spec = TargetSpec::parse("acircles:4x5:0.02").unwrap();
        // Board units (x, y) = (a - b, a + b): a = (x + y) / 2, b = (y - x) / 2.
        let features = grid(&spec, |[x, y]| [(x + y) / 2, (y - x) / 2]);
        let ordered = order_as_board(&spec, &features, "circles").unwrap();
        let expected: Vec<[f64; 2]> = grid(&spec, |u| u).iter().map(|f| f.pixel).collect();
        assert_eq!(ordered, expected);
    }

    #[test]
    fn a_labelling_along_a_diagonal_step_is_sheared_back() {
        let spec = TargetSpec::parse("circles:5x4:0.03").unwrap();
        // The detector took (1, 1) as its second step: label (a, b) is unit (a + b, b).
        let features = grid(&spec, |[x, y]| [x - y, y]);
        let ordered = order_as_board(&spec, &features, "circles").unwrap();
        let expected: Vec<[f64; 2]> = grid(&spec, |u| u).iter().map(|f| f.pixel).collect();
        assert_eq!(ordered, expected);
    }

    #[test]
    fn a_partial_or_wrong_shaped_grid_is_refused_with_its_reason() {
        let spec = TargetSpec::parse("circles:4x3:0.03").unwrap();
        let mut features = grid(&spec, |u| u);
        features.pop();
        assert!(matches!(
            order_as_board(&spec, &features, "circles"),
            Err(TargetMiss::Partial {
                found: 11,
                needed: 12,
                ..
            })
        ));
        let wide = TargetSpec::parse("circles:6x2:0.03").unwrap();
        let features = grid(&wide, |u| u);
        assert!(matches!(
            order_as_board(&spec, &features, "circles"),
            Err(TargetMiss::NotTheBoard {
                cols: 6,
                rows: 2,
                ..
            })
        ));
    }
}
