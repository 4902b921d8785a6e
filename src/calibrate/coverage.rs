//! How well the captured views span what the lens model needs, as ROS `camera_calibration`
//! measures it: the board's position across the image (X, Y), its size (near and far views) and
//! its skew (tilted views, which fix the focal length). Each is the spread of the views' values
//! against the spread a good set has, so a bar short of full says which views are still missing.

/// One view's shape: board centre across the image (0 left or top, 1 right or bottom), its size
/// (square root of its area over the image's) and skew (0 square on, 1 tilted 90 degrees).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViewShape {
    pub x: f64,
    pub y: f64,
    pub size: f64,
    pub skew: f64,
}

/// Coverage of a set of views, each from 0 (nothing yet) to 1 (enough).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Coverage {
    pub x: f64,
    pub y: f64,
    pub size: f64,
    pub skew: f64,
}

/// Spreads that make a set full (ROS's: the board seen across 70 % of the image each way, from
/// small to 40 % larger, and tilted by half a right angle).
const FULL_SPREAD: ViewShape = ViewShape {
    x: 0.7,
    y: 0.7,
    size: 0.4,
    skew: 0.5,
};

/// The shape of a view from its board's four outer corners in the image (first row's first and
/// last feature, last row's last and first, in that order round the board).
pub fn view_shape(corners: [[f64; 2]; 4], width_px: u32, height_px: u32) -> ViewShape {
    let (w, h) = (f64::from(width_px), f64::from(height_px));
    let centre = corners
        .iter()
        .fold([0.0, 0.0], |c, p| [c[0] + p[0] / 4.0, c[1] + p[1] / 4.0]);
    // Shoelace area of the quadrilateral.
    let area = (0..4)
        .map(|k| {
            let (a, b) = (corners[k], corners[(k + 1) % 4]);
            a[0] * b[1] - b[0] * a[1]
        })
        .sum::<f64>()
        .abs()
        / 2.0;
    // The angle at the first corner between the top and left edges: 90 degrees square on.
    let top = [corners[1][0] - corners[0][0], corners[1][1] - corners[0][1]];
    let left = [corners[3][0] - corners[0][0], corners[3][1] - corners[0][1]];
    let cosine =
        (top[0] * left[0] + top[1] * left[1]) / (top[0].hypot(top[1]) * left[0].hypot(left[1]));
    let angle = cosine.clamp(-1.0, 1.0).acos();
    let skew = (2.0 * (std::f64::consts::FRAC_PI_2 - angle).abs()).min(1.0);
    ViewShape {
        x: (centre[0] / w).clamp(0.0, 1.0),
        y: (centre[1] / h).clamp(0.0, 1.0),
        size: (area / (w * h)).sqrt().min(1.0),
        skew,
    }
}

/// The shape of a view of `spec`'s board from its features' pixels in OpenCV's order.
pub fn board_view_shape(
    spec: &super::TargetSpec,
    pixels: &[[f64; 2]],
    width_px: u32,
    height_px: u32,
) -> ViewShape {
    let corner = |row: usize, col: usize| pixels[row * spec.cols + col];
    let (last_row, last_col) = (spec.rows - 1, spec.cols - 1);
    view_shape(
        [
            corner(0, 0),
            corner(0, last_col),
            corner(last_row, last_col),
            corner(last_row, 0),
        ],
        width_px,
        height_px,
    )
}

/// Coverage of the views: each measure's spread (max - min) over the full spread, at most 1.
pub fn coverage_of(views: &[ViewShape]) -> Coverage {
    let spread = |value: fn(&ViewShape) -> f64, full: f64| {
        let values = views.iter().map(value);
        let max = values.clone().fold(f64::NEG_INFINITY, f64::max);
        let min = values.fold(f64::INFINITY, f64::min);
        if views.is_empty() {
            0.0
        } else {
            ((max - min) / full).min(1.0)
        }
    };
    Coverage {
        x: spread(|v| v.x, FULL_SPREAD.x),
        y: spread(|v| v.y, FULL_SPREAD.y),
        size: spread(|v| v.size, FULL_SPREAD.size),
        skew: spread(|v| v.skew, FULL_SPREAD.skew),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_square_on_board_has_no_skew_and_a_tilted_one_has_some() {
        let square = view_shape(
            [
                [100.0, 100.0],
                [300.0, 100.0],
                [300.0, 300.0],
                [100.0, 300.0],
            ],
            640,
            480,
        );
        assert!(square.skew.abs() < 1e-9);
        assert!((square.x - 200.0 / 640.0).abs() < 1e-9);
        assert!((square.size - (40_000.0_f64 / (640.0 * 480.0)).sqrt()).abs() < 1e-9);
        let sheared = view_shape(
            [
                [100.0, 100.0],
                [300.0, 100.0],
                [400.0, 300.0],
                [200.0, 300.0],
            ],
            640,
            480,
        );
        assert!(sheared.skew > 0.2);
    }

    #[test]
    fn one_view_covers_nothing_and_views_across_the_image_cover_x() {
        let at = |x: f64| ViewShape {
            x,
            y: 0.5,
            size: 0.3,
            skew: 0.0,
        };
        assert_eq!(coverage_of(&[at(0.5)]).x, 0.0);
        let coverage = coverage_of(&[at(0.1), at(0.5), at(0.9)]);
        assert_eq!(coverage.x, 1.0);
        assert_eq!(coverage.y, 0.0);
        assert_eq!(coverage_of(&[]), Coverage::default());
    }
}
