//! Calibration targets (CONTRACT.md, `atrs calibrate intrinsics --target SPEC`): the three kinds
//! of flat board, their feature layout in the board's own frame (OpenCV's conventions, so that a
//! board printed for OpenCV works unchanged) and the parsing of a SPEC string.

use std::fmt;

/// Board sides, in features, that the detector accepts (a 2 x 2 board is too small to tell the
/// lens from the pose; 64 a side is already a dense chessboard).
const FEATURES_PER_SIDE: std::ops::RangeInclusive<usize> = 2..=64;
/// Square side, circle pitch or grid size, metres.
const SPACING_M: std::ops::RangeInclusive<f64> = 0.001..=1.0;

/// The board the technician's screen expects: OpenCV's 4 x 11 asymmetric circle grid, 20 mm
/// (the simulated site shows it too).
pub const DEFAULT_BOARD: TargetSpec = TargetSpec {
    kind: TargetKind::AsymmetricCircles,
    cols: 4,
    rows: 11,
    spacing_m: 0.02,
};

/// What is printed on the board.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TargetKind {
    /// Black and white squares; the features are the inner corners.
    Chessboard,
    /// Dark circles on a regular square grid.
    Circles,
    /// OpenCV's asymmetric circle grid: odd rows shifted by half a column pitch.
    AsymmetricCircles,
}

/// A board: its kind, its pattern size (OpenCV's `patternSize`: features per row, rows) and the
/// spacing that scales it to metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TargetSpec {
    pub kind: TargetKind,
    pub cols: usize,
    pub rows: usize,
    pub spacing_m: f64,
}

impl TargetSpec {
    /// Parses `chessboard:COLSxROWS:SQUARE_M`, `circles:COLSxROWS:PITCH_M` or
    /// `acircles:COLSxROWS:SIZE_M`.
    pub fn parse(text: &str) -> Result<Self, String> {
        let parts: Vec<&str> = text.trim().split(':').collect();
        let [kind, size, spacing] = parts.as_slice() else {
            return Err(format!(
                "`{text}` is not KIND:COLSxROWS:SPACING_M (e.g. acircles:4x11:0.02)"
            ));
        };
        let kind = match kind.to_ascii_lowercase().as_str() {
            "chessboard" => TargetKind::Chessboard,
            "circles" => TargetKind::Circles,
            "acircles" => TargetKind::AsymmetricCircles,
            other => {
                return Err(format!(
                    "unknown target kind `{other}`: chessboard, circles or acircles"
                ));
            }
        };
        let (cols, rows) = size
            .to_ascii_lowercase()
            .split_once('x')
            .and_then(|(c, r)| Some((c.parse::<usize>().ok()?, r.parse::<usize>().ok()?)))
            .ok_or_else(|| format!("pattern size `{size}` is not COLSxROWS (e.g. 9x6)"))?;
        for (name, value) in [("columns", cols), ("rows", rows)] {
            if !FEATURES_PER_SIDE.contains(&value) {
                return Err(format!(
                    "{value} {name}: a board has {} to {} features a side",
                    FEATURES_PER_SIDE.start(),
                    FEATURES_PER_SIDE.end()
                ));
            }
        }
        let spacing_m: f64 = spacing
            .parse()
            .map_err(|e| format!("spacing `{spacing}` is not a number ({e})"))?;
        if !spacing_m.is_finite() || !SPACING_M.contains(&spacing_m) {
            return Err(format!(
                "spacing {spacing} m is outside {} to {} m",
                SPACING_M.start(),
                SPACING_M.end()
            ));
        }
        Ok(Self {
            kind,
            cols,
            rows,
            spacing_m,
        })
    }

    /// Features on the board.
    pub fn feature_count(&self) -> usize {
        self.cols * self.rows
    }

    /// The feature at row `i`, column `j`, in board units (multiples of the spacing):
    /// `(j, i)` on the square grids, `(2 j + i mod 2, i)` on the asymmetric one (CONTRACT).
    pub fn feature_units(&self, row: usize, col: usize) -> [i64; 2] {
        let (i, j) = (row as i64, col as i64);
        match self.kind {
            TargetKind::Chessboard | TargetKind::Circles => [j, i],
            TargetKind::AsymmetricCircles => [2 * j + i % 2, i],
        }
    }

    /// Every feature in OpenCV's order (row by row), in board units.
    pub fn layout_units(&self) -> Vec<[i64; 2]> {
        (0..self.rows)
            .flat_map(|i| (0..self.cols).map(move |j| (i, j)))
            .map(|(i, j)| self.feature_units(i, j))
            .collect()
    }

    /// Every feature in OpenCV's order, in metres on the board's plane z = 0.
    pub fn object_points_m(&self) -> Vec<[f64; 2]> {
        self.layout_units()
            .into_iter()
            .map(|[x, y]| [x as f64 * self.spacing_m, y as f64 * self.spacing_m])
            .collect()
    }

    /// Circle radius as printed by OpenCV's pattern generator for this board, metres: a fifth of
    /// the square grid's pitch, a quarter of the asymmetric grid's size; for a chessboard, none.
    pub fn circle_radius_m(&self) -> Option<f64> {
        match self.kind {
            TargetKind::Chessboard => None,
            TargetKind::Circles => Some(0.2 * self.spacing_m),
            TargetKind::AsymmetricCircles => Some(0.25 * self.spacing_m),
        }
    }
}

impl fmt::Display for TargetSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let kind = match self.kind {
            TargetKind::Chessboard => "chessboard",
            TargetKind::Circles => "circles",
            TargetKind::AsymmetricCircles => "acircles",
        };
        write!(f, "{kind}:{}x{}:{}", self.cols, self.rows, self.spacing_m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_three_contract_specs_parse_and_print_back() {
        for text in [
            "chessboard:9x6:0.025",
            "circles:7x5:0.03",
            "acircles:4x11:0.02",
        ] {
            let spec = TargetSpec::parse(text).unwrap();
            assert_eq!(spec.to_string(), text);
        }
    }

    #[test]
    fn bad_specs_are_refused_with_the_part_that_is_wrong() {
        let cases = [
            ("hexagons:4x4:0.02", "unknown target kind"),
            ("circles:4by4:0.02", "pattern size"),
            ("circles:1x4:0.02", "1 columns"),
            ("circles:4x4:-1", "outside"),
            ("circles:4x4:NaN", "outside"),
            ("circles:4x4", "KIND:COLSxROWS"),
        ];
        for (text, expected) in cases {
            let error = TargetSpec::parse(text).unwrap_err();
            assert!(error.contains(expected), "{text}: {error}");
        }
    }

    #[test]
    fn the_asymmetric_grid_shifts_odd_rows_by_one_unit_as_opencv_does() {
        let spec = TargetSpec::parse("acircles:4x11:0.02").unwrap();
        let layout = spec.layout_units();
        assert_eq!(layout.len(), 44);
        assert_eq!(layout[0], [0, 0]);
        assert_eq!(layout[1], [2, 0]);
        assert_eq!(layout[4], [1, 1]);
        assert_eq!(layout[39], [7, 9]);
        assert_eq!(layout[43], [6, 10]);
        let points = spec.object_points_m();
        assert!((points[4][0] - 0.02).abs() < 1e-12 && (points[4][1] - 0.02).abs() < 1e-12);
    }
}
