//! The site's fixed parts (optional `fixed_parts` in site.json): horizontal surfaces bolted to
//! the vehicle, and so to the camera (the lift platform, its rails, the bumper's step). The
//! drift check registers them against a reference view; the ground is not one of them, since
//! the van parks somewhere new every time.

use super::{CalibError, Checker, limits};
use serde::Deserialize;

/// Fixed parts a site may list.
const MAX_FIXED_PARTS: usize = 16;
/// Corners of one part's outline.
const CORNERS: std::ops::RangeInclusive<usize> = 3..=32;
/// Height of a fixed surface, metres.
const SURFACE_HEIGHT_M: std::ops::RangeInclusive<f64> = -0.5..=2.5;
/// The nominal lift platform with its rails (world frame, CONTRACT), used when the site file
/// lists no fixed parts: x from the far edge to the near edge, y across.
const NOMINAL_PLATFORM_M: [[f64; 2]; 4] =
    [[-0.55, -0.45], [0.55, -0.45], [0.55, 0.45], [-0.55, 0.45]];

/// One fixed part: a horizontal polygon at `z_m`.
#[derive(Debug, Clone, PartialEq)]
pub struct FixedPart {
    pub name: String,
    pub z_m: f64,
    /// The outline's corners (world x, y), in order around it.
    pub corners_m: Vec<[f64; 2]>,
}

impl FixedPart {
    /// The nominal lift platform with its rails.
    pub fn nominal_platform() -> Self {
        Self {
            name: "lift platform".into(),
            z_m: 0.0,
            corners_m: NOMINAL_PLATFORM_M.to_vec(),
        }
    }

    /// Whether the world point (x, y) lies inside the outline (even-odd crossings).
    pub fn contains(&self, xy_m: [f64; 2]) -> bool {
        let [x, y] = xy_m;
        let corners = &self.corners_m;
        let mut inside = false;
        for (k, a) in corners.iter().enumerate() {
            let b = corners[(k + 1) % corners.len()];
            if (a[1] > y) != (b[1] > y) && x < a[0] + (y - a[1]) * (b[0] - a[0]) / (b[1] - a[1]) {
                inside = !inside;
            }
        }
        inside
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawFixedPart {
    name: String,
    z_m: f64,
    corners_m: Vec<Vec<f64>>,
}

/// Checks the fixed parts (a name each, 3 to 32 corners on the site); none listed means the
/// nominal platform.
pub(super) fn parse_fixed_parts(
    check: &Checker,
    raw: Option<Vec<RawFixedPart>>,
) -> Result<Vec<FixedPart>, CalibError> {
    const FIELD: &str = "fixed_parts";
    let Some(raw) = raw else {
        return Ok(vec![FixedPart::nominal_platform()]);
    };
    if raw.is_empty() || raw.len() > MAX_FIXED_PARTS {
        return Err(check.fail(
            FIELD,
            format!("must hold 1 to {MAX_FIXED_PARTS} parts, got {}", raw.len()),
        ));
    }
    raw.into_iter()
        .enumerate()
        .map(|(k, part)| {
            let name = part.name.trim().to_owned();
            if name.is_empty() {
                return Err(check.fail(FIELD, format!("entry {k} needs a name")));
            }
            check.within(FIELD, part.z_m, SURFACE_HEIGHT_M)?;
            if !CORNERS.contains(&part.corners_m.len()) {
                return Err(check.fail(
                    FIELD,
                    format!(
                        "`{name}` needs {} to {} corners, got {}",
                        CORNERS.start(),
                        CORNERS.end(),
                        part.corners_m.len()
                    ),
                ));
            }
            let corners_m = part
                .corners_m
                .iter()
                .map(|c| check.array::<2>(FIELD, c))
                .collect::<Result<Vec<_>, _>>()?;
            if corners_m
                .iter()
                .any(|c| c[0].hypot(c[1]) > limits::CAMERA_DISTANCE_M)
            {
                return Err(check.fail(FIELD, format!("`{name}` reaches off the site")));
            }
            Ok(FixedPart {
                name,
                z_m: part.z_m,
                corners_m,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_nominal_platform_contains_the_dock_and_not_the_handoff_site() {
        let platform = FixedPart::nominal_platform();
        assert!(platform.contains([0.0, 0.0]));
        assert!(platform.contains([-0.5, 0.42]));
        assert!(!platform.contains([-1.8, 0.0]));
        assert!(!platform.contains([0.0, 0.5]));
    }
}
