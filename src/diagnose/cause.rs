//! Why a frame failed, decided from measurements in the order that explains a failure best:
//! what makes the picture unusable (too dark, clipped) before what it then looks like (hazy,
//! blurred), and those before what the vision made of it (one fiducial hidden, no chair).
//! A dark frame is often also noisy and blurred (a long exposure): it is dark first.

use super::metrics::PictureMetrics;
use serde::Serialize;

/// Under this spread over noise (the 2-98 % spread in noise sigmas) the scene is too dark:
/// the print's contrast drowns. Found frames measured 3.8-4.9 at 1-2 kLux; frames at 0.1-1
/// kLux that failed, 2.5-4.0, whatever the response curve (linear, sRGB, gamma 0.4).
pub const DARK_MAX_SPREAD_OVER_NOISE: f64 = 4.5;
/// Over this noise over mean the frame is shot-noise limited, too little light: the relative
/// noise grows as one over the root of the light, and a response curve rescales it only by its
/// exponent. Dusk frames that failed (0.05-1 kLux, sRGB or gamma 0.4-0.5, raw or JPEG)
/// measured 0.6-1.0; daylight frames 0.1-0.22.
pub const DARK_MIN_NOISE_OVER_MEAN: f64 = 0.3;
/// A frame whose brightest 2 % stay under this gray level (a tenth of full scale) is dark
/// however clean its sensor.
pub const DARK_MAX_BRIGHT_DN: f64 = 24.0;
/// From this share of clipped pixels where the vision searched, a failure is the glare's.
pub const SATURATED_FRACTION: f64 = 0.08;
/// A found frame with this share clipped and a margin under [`WARN_MARGIN`] warns `saturated`.
pub const SATURATED_WARN_FRACTION: f64 = 0.02;
pub const WARN_MARGIN: f64 = 0.1;
/// Under this spread over mean the scene is veiled (haze, glare on the lens, fog): the print's
/// black is lifted towards its white. Veils that defeated the search measured 0.05-0.17, clear
/// frames 0.48-1.5, an empty site (ground only) 0.28-0.69.
pub const VEILED_MAX_SPREAD_OVER_MEAN: f64 = 0.22;
/// From this contrast over the scene's, a match refused only for its modulation is a print under
/// a veil, not texture. Of 10 prints washed out by haze (0.04-0.2 of the light, 5-95 kLux,
/// through defocus and JPEG), 7 stood 4.6-7.5x the scene's contrast, 3 at 1.7-2.7x (these keep
/// the cause they had); the best such refusals of 327 empty sites and 696 stills with one print
/// covered, at most 2.4x.
pub const WASHED_OUT_MIN_CONTRAST_RATIO: f64 = 3.0;
/// Under this edge sharpness the picture is blurred beyond what the matcher tolerates
/// ([`PictureMetrics::sharpness`]).
pub const BLURRED_SHARPNESS: f64 = 0.235;

/// A diagnosis's verdict on one frame (CONTRACT `atrs diagnose`: `cause`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, strum::EnumIter, strum::IntoStaticStr)]
#[serde(rename_all = "snake_case")]
#[strum(serialize_all = "snake_case")]
pub enum Cause {
    /// Found, nothing wrong.
    Ok,
    TooDark,
    Saturated,
    /// The picture is veiled; or a print stands out of the scene but a veil lifted its black
    /// (refused for its modulation alone); or one fiducial is seen and the codec took its
    /// partner's contrast (under the JPEG compression floor).
    LowContrast,
    Blurred,
    /// One fiducial was seen and its partner not: covered (a strap, a bag, a hand).
    Occluded,
    /// Nothing like a fiducial where the search looked.
    OutOfView,
    /// The camera has moved since it was calibrated (the drift check's reference).
    CalibrationDrift,
    Unknown,
}

impl Cause {
    /// The stable code (`"too_dark"`...).
    pub fn code(self) -> &'static str {
        self.into()
    }
}

/// What the vision made of the frame, for the decision.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct VisionVerdict {
    pub found: bool,
    /// Candidates that passed every per-candidate gate (a fiducial seen well).
    pub fiducials_seen: usize,
    /// The tracker lost a pair it held for a reason the picture does not show (the pair's
    /// spacing or look changed).
    pub lost_track: bool,
    pub margin: Option<f64>,
    /// The match that decided the failure (the best one refused, or the one fiducial's
    /// partner) fell under the frame's JPEG compression floor (`vision::compression`): the
    /// codec took its contrast. With a fiducial seen, its partner is then in view, not covered.
    pub compressed: Option<UnderFloor>,
    /// The match that decided the failure (as for `compressed`) stood out of the scene like
    /// print ([`WASHED_OUT_MIN_CONTRAST_RATIO`]) and was refused for its modulation alone: a
    /// veil lifted its black, though the picture as a whole did not read as veiled.
    pub washed_out: Option<WashedOut>,
}

/// A match's modulation (block sigma over mean) and the print-modulation floor that refused it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WashedOut {
    pub modulation: f64,
    pub floor: f64,
}

/// A match's contrast and the compression floor that refused it, gray levels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UnderFloor {
    pub contrast_dn: f64,
    pub floor_dn: f64,
}

/// The drift check's say, when the calibration has a reference.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DriftSay {
    Moved { drift_px: f64 },
    InPlace { drift_px: Option<f64> },
    CannotTell,
}

impl DriftSay {
    /// What a drift check's report says of the camera.
    pub fn of(report: &crate::drift::DriftReport) -> Self {
        match (report.verdict, report.drift_px) {
            (crate::drift::DriftVerdict::Drifted, Some(drift_px)) => Self::Moved { drift_px },
            (crate::drift::DriftVerdict::Steady, drift_px) => Self::InPlace { drift_px },
            _ => Self::CannotTell,
        }
    }
}

/// Decides the cause ([`Cause`]'s order: the module's doc).
pub fn decide(picture: &PictureMetrics, vision: &VisionVerdict, drift: DriftSay) -> Cause {
    if vision.found {
        let thin_margin = vision.margin.is_some_and(|m| m < WARN_MARGIN);
        return match picture.saturated_fraction >= SATURATED_WARN_FRACTION && thin_margin {
            true => Cause::Saturated,
            false => Cause::Ok,
        };
    }
    if picture.saturated_fraction >= SATURATED_FRACTION {
        return Cause::Saturated;
    }
    if is_dark(picture) {
        return Cause::TooDark;
    }
    if let DriftSay::Moved { .. } = drift {
        return Cause::CalibrationDrift;
    }
    if is_veiled(picture) {
        return Cause::LowContrast;
    }
    if picture.sharpness.is_some_and(|s| s < BLURRED_SHARPNESS) {
        return Cause::Blurred;
    }
    match vision.fiducials_seen {
        // A print is in view, washed out: the chair is there.
        0 if vision.washed_out.is_some() => Cause::LowContrast,
        0 => Cause::OutOfView,
        _ if vision.lost_track => Cause::Unknown,
        // The partner is in view: its print lacks contrast for the codec or under a veil, it
        // is not covered.
        _ if vision.compressed.is_some() || vision.washed_out.is_some() => Cause::LowContrast,
        _ => Cause::Occluded,
    }
}

/// Dark: the brightest things dim, or the spread drowned in noise (but not by a veil, which
/// also flattens the spread, and lifts the mean with it).
fn is_dark(picture: &PictureMetrics) -> bool {
    picture.bright_dn < DARK_MAX_BRIGHT_DN
        || picture.noise_dn > DARK_MIN_NOISE_OVER_MEAN * picture.mean_dn
        || (picture.spread_dn < DARK_MAX_SPREAD_OVER_NOISE * picture.noise_dn
            && !is_veiled(picture))
}

fn is_veiled(picture: &PictureMetrics) -> bool {
    picture.spread_dn < VEILED_MAX_SPREAD_OVER_MEAN * picture.mean_dn
}

/// The plain-language hint for the field engineer and the driver: what was measured and what
/// to do.
pub fn hint(
    cause: Cause,
    picture: &PictureMetrics,
    vision: &VisionVerdict,
    drift: DriftSay,
) -> String {
    match (cause, vision.compressed) {
        (Cause::TooDark, Some(under)) => format!(
            "The scene is too dark for the fiducials (mean {:.0} of 255), and the camera's JPEG compression took what contrast was left (the best match: {}): switch on the liftgate light, raise the camera's JPEG quality, or dock in Manual.",
            picture.mean_dn,
            under.said()
        ),
        (Cause::LowContrast, Some(under)) => format!(
            "One fiducial is seen, and the camera's JPEG compression took its partner's contrast ({}): raise the camera's JPEG quality or the light, or dock in Manual.",
            under.said()
        ),
        (Cause::LowContrast, None) => match vision.washed_out {
            Some(washed) => format!(
                "A fiducial is in view but washed out: its modulation is {:.2}, under the print's floor of {:.2}, as when a veil (a dirty or fogged camera window, glare on it) lifts the print's black: clean the camera's window, shade it, or dock in Manual.",
                washed.modulation, washed.floor
            ),
            None => plain_hint(cause, picture, drift),
        },
        _ => plain_hint(cause, picture, drift),
    }
}

impl UnderFloor {
    fn said(self) -> String {
        format!(
            "{:.1} gray levels of contrast, under its floor of {:.1}",
            self.contrast_dn, self.floor_dn
        )
    }
}

/// The hint from the picture and the drift check alone.
fn plain_hint(cause: Cause, picture: &PictureMetrics, drift: DriftSay) -> String {
    match cause {
        Cause::Ok => "The fiducials were found: nothing to do.".to_owned(),
        Cause::TooDark => format!(
            "The scene is too dark for the fiducials (mean {:.0} of 255): switch on the liftgate light, or dock in Manual.",
            picture.mean_dn
        ),
        Cause::Saturated => format!(
            "Glare: {:.0} % of the search area is clipped white: shade the site or turn the van out of the sun, or dock in Manual.",
            100.0 * picture.saturated_fraction
        ),
        Cause::LowContrast => format!(
            "The picture is veiled (spread {:.0} on a mean of {:.0}): clean the camera's window, wait for the fog or glare to pass, or dock in Manual.",
            picture.spread_dn, picture.mean_dn
        ),
        Cause::Blurred => format!(
            "The picture is blurred (edge sharpness {:.2}; sharp frames measure 0.3-0.45): clean the lens, check its focus, or drive the chair slower.",
            picture.sharpness.unwrap_or(f64::NAN)
        ),
        Cause::Occluded => "One fiducial is seen and its partner is not: uncover both armrests (a bag, a strap or a coat over a ring).".to_owned(),
        Cause::OutOfView => "No fiducial where the search looked: bring the chair to the handoff area behind the van, facing the lift.".to_owned(),
        Cause::CalibrationDrift => match drift {
            DriftSay::Moved { drift_px } => format!(
                "The camera has moved about {drift_px:.1} px since it was calibrated: recalibrate (the technician's screen)."
            ),
            _ => "The camera has moved since it was calibrated: recalibrate.".to_owned(),
        },
        Cause::Unknown => "Not found, and nothing measured explains why: keep this recording for the engineers, and dock in Manual.".to_owned(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn picture(mean_dn: f64, spread_dn: f64) -> PictureMetrics {
        PictureMetrics {
            mean_dn,
            saturated_fraction: 0.0,
            spread_dn,
            bright_dn: mean_dn + spread_dn / 2.0,
            noise_dn: 1.0,
            sharpness: Some(0.45),
        }
    }

    fn lost() -> VisionVerdict {
        VisionVerdict::default()
    }

    #[test]
    fn a_dark_blurred_frame_is_dark_first() {
        let dark_and_soft = PictureMetrics {
            sharpness: Some(0.1),
            ..picture(8.0, 10.0)
        };
        assert_eq!(
            decide(&dark_and_soft, &lost(), DriftSay::CannotTell),
            Cause::TooDark
        );
    }

    #[test]
    fn a_found_frame_is_ok_unless_glare_thins_its_margin() {
        let found = VisionVerdict {
            found: true,
            fiducials_seen: 2,
            margin: Some(0.05),
            ..lost()
        };
        let glare = PictureMetrics {
            saturated_fraction: 0.2,
            ..picture(200.0, 150.0)
        };
        assert_eq!(
            decide(&glare, &found, DriftSay::InPlace { drift_px: None }),
            Cause::Saturated
        );
        let clear = VisionVerdict {
            margin: Some(0.3),
            ..found
        };
        assert_eq!(
            decide(&glare, &clear, DriftSay::InPlace { drift_px: None }),
            Cause::Ok
        );
    }

    #[test]
    fn a_moved_camera_is_named_before_what_its_wrong_window_shows() {
        let moved = DriftSay::Moved { drift_px: 6.0 };
        assert_eq!(
            decide(&picture(120.0, 140.0), &lost(), moved),
            Cause::CalibrationDrift
        );
        assert!(
            hint(
                Cause::CalibrationDrift,
                &picture(120.0, 140.0),
                &lost(),
                moved
            )
            .contains("6.0 px")
        );
    }

    #[test]
    fn one_fiducial_seen_is_an_occlusion_and_none_is_out_of_view() {
        let one = VisionVerdict {
            fiducials_seen: 1,
            ..lost()
        };
        let fine = picture(120.0, 140.0);
        assert_eq!(
            decide(&fine, &one, DriftSay::InPlace { drift_px: None }),
            Cause::Occluded
        );
        assert_eq!(
            decide(&fine, &lost(), DriftSay::InPlace { drift_px: None }),
            Cause::OutOfView
        );
    }

    #[test]
    fn a_partner_under_the_compression_floor_is_low_contrast_and_the_hint_names_the_codec() {
        let one = VisionVerdict {
            fiducials_seen: 1,
            ..lost()
        };
        let compressed = VisionVerdict {
            compressed: Some(UnderFloor {
                contrast_dn: 2.3,
                floor_dn: 2.5,
            }),
            ..one
        };
        let (fine, steady) = (picture(120.0, 140.0), DriftSay::InPlace { drift_px: None });
        assert_eq!(decide(&fine, &one, steady), Cause::Occluded);
        assert_eq!(decide(&fine, &compressed, steady), Cause::LowContrast);
        let said = hint(Cause::LowContrast, &fine, &compressed, steady);
        assert!(said.contains("JPEG quality"), "{said}");
        assert!(
            said.contains("2.3 gray levels of contrast, under its floor of 2.5"),
            "{said}"
        );
        let dark = picture(5.0, 4.0);
        assert_eq!(decide(&dark, &compressed, steady), Cause::TooDark);
        assert!(hint(Cause::TooDark, &dark, &compressed, steady).contains("JPEG quality"));
        assert!(!hint(Cause::TooDark, &dark, &one, steady).contains("JPEG"));
    }

    #[test]
    fn a_print_refused_only_for_a_veils_modulation_is_low_contrast_not_out_of_view() {
        let washed_out = Some(WashedOut {
            modulation: 0.12,
            floor: 0.15,
        });
        let (fine, steady) = (picture(120.0, 140.0), DriftSay::InPlace { drift_px: None });
        for fiducials_seen in [0, 1] {
            let seen = VisionVerdict {
                fiducials_seen,
                ..lost()
            };
            let washed = VisionVerdict { washed_out, ..seen };
            assert_ne!(decide(&fine, &seen, steady), Cause::LowContrast);
            assert_eq!(decide(&fine, &washed, steady), Cause::LowContrast);
            let said = hint(Cause::LowContrast, &fine, &washed, steady);
            assert!(
                said.contains("washed out: its modulation is 0.12"),
                "{said}"
            );
            assert!(said.contains("camera's window"), "{said}");
        }
        // The plain veil's hint when the picture itself reads as veiled.
        assert!(hint(Cause::LowContrast, &fine, &lost(), steady).contains("veiled (spread"));
    }

    #[test]
    fn every_cause_has_a_snake_case_code_and_a_hint() {
        use strum::IntoEnumIterator;
        for cause in Cause::iter() {
            let code = cause.code();
            assert!(
                code.chars().all(|c| c.is_ascii_lowercase() || c == '_'),
                "{code}"
            );
            assert!(!hint(cause, &picture(50.0, 50.0), &lost(), DriftSay::CannotTell).is_empty());
        }
        assert_eq!(Cause::TooDark.code(), "too_dark");
        assert_eq!(Cause::OutOfView.code(), "out_of_view");
    }
}
