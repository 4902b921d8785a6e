//! Landmarks of the site (optional `landmarks` in site.json): points of known world position
//! that the technician marks in a camera frame for the extrinsic calibration, picked from a
//! list instead of typed in (lift platform corners, marks painted on the ground).

use super::{CalibError, Checker, limits};
use serde::Deserialize;

/// Landmarks a site may list.
const MAX_LANDMARKS: usize = 64;
/// Side of a painted mark, metres.
const PAINTED_SIDE_M: std::ops::RangeInclusive<f64> = 0.01..=1.0;
/// Characters in a landmark's name.
const MAX_NAME_CHARS: usize = 80;

/// One landmark: its name for the technician and where it is.
#[derive(Debug, Clone, PartialEq)]
pub struct Landmark {
    pub name: String,
    pub world_m: [f64; 3],
    /// A square painted on the ground centred on the landmark, this many metres a side (the
    /// simulated site draws it); `None` for a landmark the site has anyway (a platform corner).
    pub painted_side_m: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawLandmark {
    name: String,
    world_m: Vec<f64>,
    #[serde(default)]
    painted_side_m: Option<f64>,
}

/// Checks the landmarks: a name each (1 to 80 characters, no two alike) and a world position
/// on the site.
pub(super) fn parse_landmarks(
    check: &Checker,
    raw: Vec<RawLandmark>,
) -> Result<Vec<Landmark>, CalibError> {
    const FIELD: &str = "landmarks";
    if raw.len() > MAX_LANDMARKS {
        return Err(check.fail(
            FIELD,
            format!("holds {} landmarks (at most {MAX_LANDMARKS})", raw.len()),
        ));
    }
    let mut landmarks: Vec<Landmark> = Vec::with_capacity(raw.len());
    for (k, landmark) in raw.into_iter().enumerate() {
        let name = landmark.name.trim().to_owned();
        if name.is_empty() || name.chars().count() > MAX_NAME_CHARS {
            return Err(check.fail(
                FIELD,
                format!("entry {k} needs a name of 1 to {MAX_NAME_CHARS} characters"),
            ));
        }
        if landmarks.iter().any(|l| l.name == name) {
            return Err(check.fail(FIELD, format!("names `{name}` twice")));
        }
        let world_m = check.array::<3>(FIELD, &landmark.world_m)?;
        if let Some(far) = world_m.iter().find(|v| v.abs() > limits::CAMERA_DISTANCE_M) {
            return Err(check.fail(
                FIELD,
                format!(
                    "puts `{name}` at {far} m, off the site (at most {} m)",
                    limits::CAMERA_DISTANCE_M
                ),
            ));
        }
        if let Some(side) = landmark.painted_side_m {
            check.within(FIELD, side, PAINTED_SIDE_M)?;
        }
        landmarks.push(Landmark {
            name,
            world_m,
            painted_side_m: landmark.painted_side_m,
        });
    }
    Ok(landmarks)
}
