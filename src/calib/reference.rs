//! The drift check's reference view (`atrs calibrate reference`), kept beside the calibration:
//! `reference.png`, the camera frame taken right after calibrating, and `reference.json`, the
//! patches of the site's fixed parts chosen in it and the id of the calibration it belongs to.
//! Both are replaced atomically with a timestamped backup, like `camera.json`.

use super::{CalibError, Checker, parse_json, read_limited, replace_with_backup};
use image::GrayImage;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::sync::Arc;
use std::time::SystemTime;

/// The reference's description, in the calibration folder.
pub const REFERENCE_JSON: &str = "reference.json";
/// The reference frame itself (8-bit gray PNG), in the calibration folder.
pub const REFERENCE_PNG: &str = "reference.png";
/// Patches a reference may hold.
const MAX_PATCHES: usize = 64;
/// Side of a patch, pixels (odd).
const PATCH_SIDE_PX: std::ops::RangeInclusive<u32> = 9..=255;

/// One patch of a fixed part in the reference frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferencePatch {
    /// The patch's centre pixel (column, row).
    pub centre_px: [u32; 2],
    /// Which fixed part it shows (site.json `fixed_parts`).
    pub part: String,
}

/// What the drift check compares later frames with.
#[derive(Debug, Clone, PartialEq)]
pub struct DriftReference {
    /// [`super::CameraCalib::id`] of the calibration the reference was taken with.
    pub calibration_id: u32,
    /// When it was taken, `YYYYMMDD-HHMMSS` UTC.
    pub taken_at: String,
    pub patch_side_px: u32,
    pub patches: Vec<ReferencePatch>,
    pub image: Arc<GrayImage>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawReference {
    calibration_id: String,
    taken_at: String,
    image: String,
    patch_side_px: u32,
    patches: Vec<ReferencePatch>,
}

impl DriftReference {
    /// Loads `DIR/reference.json` and its frame; `None` when the folder has no reference. Every
    /// problem names the file and the field (a frame of another size than the camera's, a patch
    /// off the frame).
    pub fn load(dir: &Path, image_size_px: [u32; 2]) -> Result<Option<Self>, CalibError> {
        let path = dir.join(REFERENCE_JSON);
        if !path.exists() {
            return Ok(None);
        }
        let bytes =
            read_limited(&path, super::MAX_FILE_BYTES).map_err(|cause| CalibError::Read {
                path: path.clone(),
                cause,
            })?;
        let raw: RawReference = parse_json(&path, &bytes)?;
        let check = Checker { path: &path };
        let calibration_id = u32::from_str_radix(&raw.calibration_id, 16)
            .map_err(|_| check.fail("calibration_id", "must be 8 hex digits"))?;
        if raw.image.contains(['/', '\\']) {
            return Err(check.fail("image", "must name a file in the same folder"));
        }
        let image = load_frame(&check, &dir.join(&raw.image), image_size_px)?;
        let reference = Self {
            calibration_id,
            taken_at: raw.taken_at,
            patch_side_px: raw.patch_side_px,
            patches: raw.patches,
            image: Arc::new(image),
        };
        reference.validate(&check)?;
        Ok(Some(reference))
    }

    fn validate(&self, check: &Checker) -> Result<(), CalibError> {
        let side = self.patch_side_px;
        if !PATCH_SIDE_PX.contains(&side) || side.is_multiple_of(2) {
            return Err(check.fail(
                "patch_side_px",
                format!("must be odd, 9 to 255, got {side}"),
            ));
        }
        if self.patches.is_empty() || self.patches.len() > MAX_PATCHES {
            return Err(check.fail(
                "patches",
                format!("must hold 1 to {MAX_PATCHES}, got {}", self.patches.len()),
            ));
        }
        let half = side / 2;
        let (width, height) = self.image.dimensions();
        match self.patches.iter().position(|p| {
            let [u, v] = p.centre_px;
            u < half || v < half || u + half >= width || v + half >= height
        }) {
            Some(k) => Err(check.fail("patches", format!("patch {k} lies off the frame"))),
            None => Ok(()),
        }
    }

    /// Writes `DIR/reference.json` and `DIR/reference.png`, each replacing the old file after
    /// backing it up.
    pub fn save(&self, dir: &Path, now: SystemTime) -> Result<(), CalibError> {
        let png_path = dir.join(REFERENCE_PNG);
        let mut png = Vec::new();
        self.image
            .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
            .map_err(|e| CalibError::Read {
                path: png_path.clone(),
                cause: std::io::Error::other(e),
            })?;
        replace_with_backup(&png_path, &png, now)?;
        let raw = RawReference {
            calibration_id: format!("{:08x}", self.calibration_id),
            taken_at: self.taken_at.clone(),
            image: REFERENCE_PNG.into(),
            patch_side_px: self.patch_side_px,
            patches: self.patches.clone(),
        };
        let mut text = serde_json::to_string_pretty(&raw).unwrap_or_default();
        text.push('\n');
        replace_with_backup(&dir.join(REFERENCE_JSON), &text, now)?;
        Ok(())
    }
}

/// Reads the reference frame named by `image`, as gray, checking its size.
fn load_frame(
    check: &Checker,
    path: &Path,
    image_size_px: [u32; 2],
) -> Result<GrayImage, CalibError> {
    crate::io::image_file::read_gray(path, image_size_px[0], image_size_px[1])
        .map_err(|e| check.fail("image", e.to_string()))
}
