//! The composite template (the paper's way, PAPER_NOTES "Fiducial matching"), kept beside the
//! calibration as `template.json` once built (`atrs template build`): the fiducial as real
//! frames showed it, at the fine and the coarse matching scales, with an id like the
//! calibration's. Without the file the vision matches the printed design as the camera sees it.

use super::{CalibError, Checker, parse_json, read_limited, replace_with_backup};
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::time::SystemTime;

/// The composite template, in the calibration folder.
pub const TEMPLATE_JSON: &str = "template.json";
/// A template's side, pixels (odd).
const SIDE_PX: std::ops::RangeInclusive<usize> = 3..=255;
/// Scale of a template, metres per pixel.
const METRES_PER_PX: std::ops::RangeInclusive<f64> = 0.0005..=0.05;
/// Crops a template averages (at least one).
const MAX_CROPS: usize = 1_000_000;
/// A template file holds two of 255 x 255 values at most; it is larger than a calibration file.
const MAX_TEMPLATE_BYTES: u64 = 8 << 20;

/// One scale of the composite: a square of values, row-major (rows along world x).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TemplateImage {
    pub metres_per_px: f64,
    pub side_px: usize,
    pub values: Vec<f32>,
}

/// The composite of aligned crops of real frames.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CompositeTemplate {
    pub fine: TemplateImage,
    pub coarse: TemplateImage,
    /// Crops averaged (two fiducials a frame).
    pub crops: usize,
    /// When it was built, `YYYYMMDD-HHMMSS` UTC.
    pub built_at: String,
}

impl CompositeTemplate {
    /// A short id: the CRC-32 of its values (the dashboard and `--json` outputs show it in hex).
    pub fn id(&self) -> u32 {
        let crc = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);
        let mut digest = crc.digest();
        for image in [&self.fine, &self.coarse] {
            digest.update(&image.metres_per_px.to_le_bytes());
            for value in &image.values {
                digest.update(&value.to_le_bytes());
            }
        }
        digest.finalize()
    }

    /// Loads `DIR/template.json`; `None` when the folder has none.
    pub fn load(dir: &Path) -> Result<Option<Self>, CalibError> {
        let path = dir.join(TEMPLATE_JSON);
        if !path.exists() {
            return Ok(None);
        }
        let bytes = read_limited(&path, MAX_TEMPLATE_BYTES).map_err(|cause| CalibError::Read {
            path: path.clone(),
            cause,
        })?;
        let template: Self = parse_json(&path, &bytes)?;
        let check = Checker { path: &path };
        check_image(&check, "fine", &template.fine)?;
        check_image(&check, "coarse", &template.coarse)?;
        if !(1..=MAX_CROPS).contains(&template.crops) {
            return Err(check.fail("crops", "must be at least 1"));
        }
        Ok(Some(template))
    }

    /// Writes `DIR/template.json`, backing the old one up.
    pub fn save(&self, dir: &Path, now: SystemTime) -> Result<(), CalibError> {
        let mut text = serde_json::to_string(self).unwrap_or_default();
        text.push('\n');
        replace_with_backup(&dir.join(TEMPLATE_JSON), &text, now)?;
        Ok(())
    }
}

fn check_image(
    check: &Checker,
    field: &'static str,
    image: &TemplateImage,
) -> Result<(), CalibError> {
    check.within(field, image.metres_per_px, METRES_PER_PX)?;
    let side = image.side_px;
    if !SIDE_PX.contains(&side) || side.is_multiple_of(2) {
        return Err(check.fail(field, format!("side_px must be odd, 3 to 255, got {side}")));
    }
    if image.values.len() != side * side {
        return Err(check.fail(
            field,
            format!(
                "holds {} values, side_px {side} needs {}",
                image.values.len(),
                side * side
            ),
        ));
    }
    if image.values.iter().any(|v| !v.is_finite()) {
        return Err(check.fail(field, "must hold finite numbers"));
    }
    Ok(())
}
