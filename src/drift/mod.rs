//! The drift check (PAPER_NOTES "Limitations": the liftgate camera gets bumped, and a few
//! pixels of calibration error make the chair miss the lift). Right after calibrating, a
//! reference view keeps patches of the site's fixed parts (the lift platform and its rails:
//! bolted to the vehicle, so they stay put in the image while the camera does). Before a
//! docking each patch is registered in the new frame by masked ZNCC (NID), which ignores the
//! light's gain and offset where SIFT, which the paper tried, did not; a patch crossed by a
//! shadow edge or covered by the chair scores low and is dropped; the rest must agree about
//! one displacement (the median, outliers dropped), and that displacement is `drift_px`.
//! A sensor's stuck pixels are repaired in both images first (`camera::defects`), and a
//! reference pixel at full scale is left out of its patch: defects stay where they are on the
//! sensor while the scene moves, so kept they vouch for no displacement.

mod register;
mod select;

pub use select::PartMask;

use crate::calib::{Calibration, DriftReference, timestamp};
use crate::camera::defects::{self, PixelRect};
use register::{MaskedPatch, Plane};
use serde::Serialize;
use std::fmt;
use std::sync::Arc;
use std::time::SystemTime;

/// The check says "not ok" from this displacement on, pixels (CONTRACT `atrs check`).
pub const DRIFT_LIMIT_PX: f64 = 2.0;
/// Half the side of a reference patch, pixels (41 x 41 patches).
const PATCH_HALF_PX: usize = 20;
/// Full scale: a reference pixel there is left out of its patch.
const SATURATED_DN: f32 = 255.0;
/// Patches a reference keeps at most.
const MAX_PATCHES: usize = 12;
/// A reference needs at least this many patches, and a check this many that agree.
const MIN_PATCHES: usize = 3;
/// The coarse search reaches this far, half-resolution pixels (40 px: a 2 deg bump and a few
/// centimetres of shift).
const COARSE_RADIUS_PX: usize = 20;
/// The fine search covers this far about the coarse result, full-resolution pixels.
const FINE_RADIUS_PX: usize = 2;
/// A patch whose best score is below this is not seen (covered, or crossed by a shadow edge).
const MIN_PATCH_ZNCC: f64 = 0.6;
/// A patch whose second peak comes this close to its best is ambiguous and dropped (ZNCC).
const MIN_PEAK_MARGIN: f64 = 0.05;
/// Patches within this distance of the median displacement agree with it, pixels, or within
/// this fraction of its size when that is larger (a bump moves near and far parts unequally).
const AGREEMENT_PX: f64 = 1.0;
const AGREEMENT_FRACTION: f64 = 0.25;

/// Errors of taking a reference or checking a frame.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum DriftError {
    /// The frame is not the calibrated camera's size.
    #[error(
        "the frame is {width}x{height}, the calibrated camera's is {expected_width}x{expected_height}"
    )]
    FrameSize {
        width: u32,
        height: u32,
        expected_width: u32,
        expected_height: u32,
    },
    /// Too little of the fixed parts is in view, or it is too plain, to check drift against.
    #[error(
        "only {found} usable patches of the site's fixed parts (at least {MIN_PATCHES} needed): \
         clear the lift platform, light it, and take the reference again"
    )]
    TooFewPatches { found: usize },
}

/// What a check concluded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum DriftVerdict {
    /// The fixed parts are where the reference has them.
    Steady,
    /// They have moved by [`DRIFT_LIMIT_PX`] or more.
    Drifted,
    /// Too few patches were seen or agreed (the platform covered, in deep shadow, too dark).
    Unchecked,
    /// The reference belongs to another calibration than the one in use.
    StaleReference,
}

impl DriftVerdict {
    /// The stable reason code (CONTRACT "Reason codes").
    pub fn code(self) -> &'static str {
        match self {
            Self::Steady => "ok",
            Self::Drifted => "calibration_drift",
            Self::Unchecked => "drift_unchecked",
            Self::StaleReference => "reference_stale",
        }
    }
}

/// One check's result.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DriftReport {
    pub verdict: DriftVerdict,
    /// The fixed parts' typical displacement since the reference, pixels (when measured).
    pub drift_px: Option<f64>,
    /// The mean displacement of the agreeing patches (u right, v down), pixels.
    pub shift_px: Option<[f64; 2]>,
    pub patches_total: usize,
    /// Patches seen well enough to register.
    pub patches_matched: usize,
    /// Matched patches that agree with the median displacement.
    pub patches_agreeing: usize,
    pub reference_id: u32,
    pub calibration_id: u32,
}

impl DriftReport {
    pub fn ok(&self) -> bool {
        self.verdict == DriftVerdict::Steady
    }
}

impl fmt::Display for DriftReport {
    /// The plain-language verdict (CONTRACT `atrs check`'s `reason`).
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let drift = self.drift_px.unwrap_or(0.0);
        match self.verdict {
            DriftVerdict::Steady => write!(
                f,
                "the camera is where it was calibrated ({drift:.1} px, {} of {} patches agree)",
                self.patches_agreeing, self.patches_total
            ),
            DriftVerdict::Drifted => write!(
                f,
                "the camera has moved about {drift:.0} px since it was calibrated: recalibrate"
            ),
            DriftVerdict::Unchecked => write!(
                f,
                "the camera's position could not be checked: only {} of {} patches of the lift \
                 platform were seen and agreed (is it covered or in deep shadow?)",
                self.patches_agreeing, self.patches_total
            ),
            DriftVerdict::StaleReference => write!(
                f,
                "the reference view belongs to calibration {:08x}, the camera uses {:08x}: take \
                 a new reference (atrs calibrate reference)",
                self.reference_id, self.calibration_id
            ),
        }
    }
}

/// Takes a reference from a frame of the site just after calibrating `calib`.
pub fn take_reference(
    calib: &Calibration,
    frame: &image::GrayImage,
    now: SystemTime,
) -> Result<DriftReference, DriftError> {
    check_size(calib, frame)?;
    // Repaired whole: a reference is taken once, and its patches may lie anywhere on the
    // fixed parts.
    let plane = Plane::of_image(&defects::repaired(frame, PixelRect::whole(frame)));
    let patches =
        select::choose_patches(calib, &plane, PATCH_HALF_PX, COARSE_RADIUS_PX, MAX_PATCHES);
    if patches.len() < MIN_PATCHES {
        return Err(DriftError::TooFewPatches {
            found: patches.len(),
        });
    }
    Ok(DriftReference {
        calibration_id: calib.camera.id(),
        taken_at: timestamp(now),
        patch_side_px: 2 * PATCH_HALF_PX as u32 + 1,
        patches,
        image: Arc::new(frame.clone()),
    })
}

fn check_size(calib: &Calibration, frame: &image::GrayImage) -> Result<(), DriftError> {
    let expected = (calib.camera.image_width, calib.camera.image_height);
    match frame.dimensions() == expected {
        true => Ok(()),
        false => Err(DriftError::FrameSize {
            width: frame.width(),
            height: frame.height(),
            expected_width: expected.0,
            expected_height: expected.1,
        }),
    }
}

/// A reference's patches at both resolutions, ready to register in frames.
struct PatchPair {
    fine: MaskedPatch,
    coarse: MaskedPatch,
}

/// The check against one reference: a plain struct, no state between frames.
pub struct DriftCheck {
    calib_width_height: (u32, u32),
    reference_id: u32,
    patches: Vec<PatchPair>,
    patches_total: usize,
    /// The pixels registering the patches reads (each patch's side and both searches about
    /// it), where a frame's stuck pixels are repaired first: a pixel stuck white at 5 kLux
    /// outweighs a patch's texture, and with 1 % of them no patch was seen.
    pixels_read: Option<PixelRect>,
}

impl DriftCheck {
    /// Prepares `reference`'s patches, masked to the fixed parts of `calib`.
    pub fn new(calib: &Calibration, reference: &DriftReference) -> Self {
        let mask = PartMask::build(calib);
        let plane = Plane::of_image(&defects::repaired(
            &reference.image,
            PixelRect::whole(&reference.image),
        ));
        let coarse_plane = plane.halved();
        let half = reference.patch_side_px as usize / 2;
        // A pixel at full scale tells nothing of the scene's position, and one the repair left
        // (stuck in a cluster, or on a bright part) is at the same place in every frame: kept,
        // it pulls the registration to no displacement whatever the camera did. Measured with
        // 1 % of the pixels stuck white, a camera knocked 1 degree read as steady at 5 kLux.
        let saturated = |c: usize, r: usize| plane.values[r * plane.width + c] >= SATURATED_DN;
        let patches = reference
            .patches
            .iter()
            .filter_map(|p| {
                let centre = [p.centre_px[0] as usize, p.centre_px[1] as usize];
                let usable = |c: usize, r: usize| mask.contains(c, r) && !saturated(c, r);
                let fine = MaskedPatch::cut(&plane, centre, half, usable)?;
                let coarse_centre = [centre[0] / 2, centre[1] / 2];
                let coarse = MaskedPatch::cut(&coarse_plane, coarse_centre, half / 2, |c, r| {
                    (0..2).all(|dr| (0..2).all(|dc| usable(2 * c + dc, 2 * r + dr)))
                })?;
                Some(PatchPair { fine, coarse })
            })
            .collect();
        let size = (calib.camera.image_width, calib.camera.image_height);
        let reach_px = half + 2 * COARSE_RADIUS_PX + FINE_RADIUS_PX + 1;
        let centres = reference.patches.iter().map(|p| p.centre_px.map(f64::from));
        Self {
            calib_width_height: size,
            reference_id: reference.calibration_id,
            patches,
            patches_total: reference.patches.len(),
            pixels_read: PixelRect::bounding(centres, reach_px as u32, size),
        }
    }

    /// Checks `frame`, taken with the calibration whose id is `calibration_id`.
    pub fn check(
        &self,
        frame: &image::GrayImage,
        calibration_id: u32,
    ) -> Result<DriftReport, DriftError> {
        let (width, height) = self.calib_width_height;
        if frame.dimensions() != (width, height) {
            return Err(DriftError::FrameSize {
                width: frame.width(),
                height: frame.height(),
                expected_width: width,
                expected_height: height,
            });
        }
        let mut report = DriftReport {
            verdict: DriftVerdict::StaleReference,
            drift_px: None,
            shift_px: None,
            patches_total: self.patches_total,
            patches_matched: 0,
            patches_agreeing: 0,
            reference_id: self.reference_id,
            calibration_id,
        };
        if calibration_id != self.reference_id {
            return Ok(report);
        }
        let plane = match self.pixels_read {
            Some(region) => Plane::of_image(&defects::repaired(frame, region)),
            None => Plane::of_image(frame),
        };
        let coarse = plane.halved();
        let shifts: Vec<[f64; 2]> = self
            .patches
            .iter()
            .filter_map(|pair| register_pair(pair, &plane, &coarse))
            .collect();
        report.patches_matched = shifts.len();
        let agreeing = agreeing_shifts(&shifts);
        report.patches_agreeing = agreeing.len();
        if agreeing.len() < MIN_PATCHES || 2 * agreeing.len() <= shifts.len() {
            report.verdict = DriftVerdict::Unchecked;
            return Ok(report);
        }
        let n = agreeing.len() as f64;
        let mean = [
            agreeing.iter().map(|s| s[0]).sum::<f64>() / n,
            agreeing.iter().map(|s| s[1]).sum::<f64>() / n,
        ];
        let drift_px = mean[0].hypot(mean[1]);
        report.shift_px = Some(mean);
        report.drift_px = Some(drift_px);
        report.verdict = if drift_px >= DRIFT_LIMIT_PX {
            DriftVerdict::Drifted
        } else {
            DriftVerdict::Steady
        };
        Ok(report)
    }
}

/// One patch's displacement in the frame, coarse then fine; `None` when it is not seen well
/// (low score) or could sit in two places (a second peak close to the first).
fn register_pair(pair: &PatchPair, plane: &Plane, coarse: &Plane) -> Option<[f64; 2]> {
    let coarse_centre = pair.coarse.centre_px.map(|c| c as isize);
    let grid = pair
        .coarse
        .scores_around(coarse, coarse_centre, COARSE_RADIUS_PX);
    let (best, score) = grid.best();
    if score < MIN_PATCH_ZNCC
        || grid.second_best(select::PEAK_EXCLUSION_COARSE_PX) > score - MIN_PEAK_MARGIN
    {
        return None;
    }
    let centre = pair.fine.centre_px.map(|c| c as isize);
    let guess = [
        centre[0] + 2 * (best[0] - coarse_centre[0]),
        centre[1] + 2 * (best[1] - coarse_centre[1]),
    ];
    let fine = pair.fine.scores_around(plane, guess, FINE_RADIUS_PX);
    if fine.best().1 < MIN_PATCH_ZNCC {
        return None;
    }
    let [u, v] = fine.best_subpixel();
    Some([u - centre[0] as f64, v - centre[1] as f64])
}

/// The shifts that agree with the component-wise median.
fn agreeing_shifts(shifts: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let median = |axis: usize| {
        let mut values: Vec<f64> = shifts.iter().map(|s| s[axis]).collect();
        values.sort_by(f64::total_cmp);
        match values.len() {
            0 => 0.0,
            n if n % 2 == 1 => values[n / 2],
            n => 0.5 * (values[n / 2 - 1] + values[n / 2]),
        }
    };
    let centre = [median(0), median(1)];
    let tolerance = AGREEMENT_PX.max(AGREEMENT_FRACTION * centre[0].hypot(centre[1]));
    shifts
        .iter()
        .copied()
        .filter(|s| (s[0] - centre[0]).hypot(s[1] - centre[1]) <= tolerance)
        .collect()
}

#[cfg(test)]
mod tests;
