//! Exposure control aimed at the fiducials (PAPER_NOTES, "Illumination": a gain control that
//! serves the mean brightness blooms the white ring in sun and buries the black in shade).
//! The loop measures the brightest part (99.5th percentile) of where the fiducials are (tracked) or are searched
//! (localising), and brings it to [`ExposureConfig::target_bright_dn`], below clipping: the
//! white ring as bright as it can be without saturating, so the print's contrast is the most
//! the sensor can give. Exposure time comes first, up to the longest the chair's speed allows
//! without blurring the print; gain only then (it amplifies the noise with the signal).
//!
//! [`ExposureControl`] is a plain struct: `step` takes a frame's [`LightSeen`] and gives the
//! settings for the next frame. The engine hands them to its frame source.

use serde::Serialize;

/// The fixed exposure the simulated camera had before it could be controlled, seconds: a white
/// surface clips at 40 kLux (`sim::render::sensor`). Also the loop's start.
pub const NOMINAL_EXPOSURE_S: f64 = 0.004;
/// The loop's gain: each frame corrects this power of the error ratio. A camera takes a new
/// setting a frame or two late (V4L2 queues its buffers), and a loop that corrected all of the
/// error each frame would ring on such a delay; 0.6 settles in a few frames without it.
const LOOP_GAIN: f64 = 0.6;
/// Over this clipped share the frame is far overexposed (glare): the loop halves at once
/// rather than creep down by what the clipped brightest level tells (at most 255 / 200). It
/// is well above the 0.5 % the measured percentile leaves above it, so it never holds at the
/// target: a few clipped highlights (the chair's white paint, a reflection) must not make the
/// loop cycle between halving and recovering, as a threshold of 0.5 % did.
const CLIPPED_FRACTION: f64 = 0.1;

/// What the camera is set to for a frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CameraSettings {
    pub exposure_s: f64,
    /// Analogue gain, times (1: none).
    pub gain: f64,
}

impl CameraSettings {
    pub const NOMINAL: Self = Self {
        exposure_s: NOMINAL_EXPOSURE_S,
        gain: 1.0,
    };

    /// The light collected and amplified, relative to [`Self::NOMINAL`].
    pub fn relative_exposure(&self) -> f64 {
        self.exposure_s / NOMINAL_EXPOSURE_S * self.gain
    }

    /// "exposure 4.0 ms, gain 1.0x"
    pub fn line(&self) -> String {
        format!(
            "exposure {:.1} ms, gain {:.1}x",
            self.exposure_s * 1e3,
            self.gain
        )
    }
}

/// The loop's target and limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExposureConfig {
    /// Where the brightest 0.5 % of the fiducials' surroundings should sit, gray levels: the
    /// white ring, with headroom under clipping (250) for the noise and a passing cloud.
    pub target_bright_dn: f64,
    pub min_exposure_s: f64,
    /// The longest exposure: the docking's top speed may smear the print by at most
    /// `max_blur_m` in it.
    pub max_exposure_s: f64,
    pub max_gain: f64,
    /// The largest change a frame, times (either way): the loop settles in a few frames
    /// without chasing a frame's noise, and a gamma-encoding camera does not make it
    /// overshoot (the ratio over-corrects a compressed response by less than the step).
    pub max_step: f64,
}

/// The fastest the chair docks, metres per second (the supervisor's limit).
pub const DOCKING_SPEED_MPS: f64 = 0.3;
/// The smear of the print allowed in one exposure, metres: a third of the fiducial's narrowest
/// band (the rings of calib/site.json, radii 30, 21 and 10 mm, make bands of 9-11 mm), so that
/// a band keeps most of its contrast. At the docking speed: 10 ms.
pub const MAX_BLUR_M: f64 = 0.003;

impl Default for ExposureConfig {
    fn default() -> Self {
        Self {
            target_bright_dn: 200.0,
            min_exposure_s: 50e-6,
            max_exposure_s: MAX_BLUR_M / DOCKING_SPEED_MPS,
            max_gain: 16.0,
            max_step: 2.0,
        }
    }
}

/// What a frame showed where the fiducials are or are searched.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LightSeen {
    /// The brightest gray level that is not an outlier (the 99.5th percentile).
    pub bright_dn: f64,
    /// The share of clipped pixels.
    pub saturated_fraction: f64,
}

/// The exposure loop.
#[derive(Debug, Clone)]
pub struct ExposureControl {
    config: ExposureConfig,
    settings: CameraSettings,
}

impl ExposureControl {
    pub fn new(config: ExposureConfig) -> Self {
        Self {
            config,
            settings: CameraSettings::NOMINAL,
        }
    }

    /// The settings the next frame is taken with.
    pub fn settings(&self) -> CameraSettings {
        self.settings
    }

    /// From what the last frame (taken with [`Self::settings`]) showed, the next frame's
    /// settings. The wanted relative exposure is `E' = E * clamp((T / b)^k, 1/s, s)` (`T` the
    /// target, `b` the bright level, `k` the loop gain, `s` the largest step; `1/s` when
    /// clipped), then split:
    /// the exposure time `t = clamp(E' / g_min, t_min, t_max)`, the gain `g = clamp(E' t_n /
    /// t, 1, g_max)` with `t_n` the nominal time.
    pub fn step(&mut self, seen: LightSeen) -> CameraSettings {
        let c = &self.config;
        let ratio = if seen.saturated_fraction > CLIPPED_FRACTION {
            1.0 / c.max_step
        } else {
            (c.target_bright_dn / seen.bright_dn.max(1.0))
                .powf(LOOP_GAIN)
                .clamp(1.0 / c.max_step, c.max_step)
        };
        let wanted = self.settings.relative_exposure() * ratio;
        let exposure_s = (wanted * NOMINAL_EXPOSURE_S).clamp(c.min_exposure_s, c.max_exposure_s);
        let gain = (wanted * NOMINAL_EXPOSURE_S / exposure_s).clamp(1.0, c.max_gain);
        self.settings = CameraSettings { exposure_s, gain };
        self.settings
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A linear camera: the bright level is proportional to the relative exposure, clipping at
    /// 255.
    fn seen_by_linear(settings: CameraSettings, white_dn_at_nominal: f64) -> LightSeen {
        let bright_dn = white_dn_at_nominal * settings.relative_exposure();
        LightSeen {
            bright_dn: bright_dn.min(255.0),
            saturated_fraction: if bright_dn >= 250.0 { 0.3 } else { 0.0 },
        }
    }

    fn settle(white_dn_at_nominal: f64) -> (ExposureControl, CameraSettings) {
        let mut control = ExposureControl::new(ExposureConfig::default());
        let mut settings = control.settings();
        for _ in 0..30 {
            settings = control.step(seen_by_linear(settings, white_dn_at_nominal));
        }
        (control, settings)
    }

    #[test]
    fn in_glare_it_shortens_the_exposure_until_the_white_ring_is_under_clipping() {
        // 100 kLux: white would be 2.5 times full scale at the nominal exposure.
        let (_, settings) = settle(640.0);
        let bright = 640.0 * settings.relative_exposure();
        assert!((bright - 200.0).abs() < 2.0, "{bright}");
        assert_eq!(settings.gain, 1.0, "no gain while there is light to spare");
    }

    #[test]
    fn at_dusk_it_lengthens_the_exposure_to_the_blur_limit_and_then_raises_the_gain() {
        let (_, settings) = settle(2.0);
        let config = ExposureConfig::default();
        assert_eq!(settings.exposure_s, config.max_exposure_s);
        assert!(settings.gain > 1.0 && settings.gain <= config.max_gain);
        assert!(
            settings.exposure_s * DOCKING_SPEED_MPS <= MAX_BLUR_M + 1e-12,
            "the print smears at most {MAX_BLUR_M} m at the docking speed"
        );
    }

    #[test]
    fn in_the_dark_it_stops_at_its_limits() {
        let (_, settings) = settle(0.01);
        let config = ExposureConfig::default();
        assert_eq!(settings.exposure_s, config.max_exposure_s);
        assert_eq!(settings.gain, config.max_gain);
    }

    #[test]
    fn one_frame_changes_the_exposure_by_at_most_the_largest_step() {
        let mut control = ExposureControl::new(ExposureConfig::default());
        let before = control.settings().relative_exposure();
        let after = control
            .step(LightSeen {
                bright_dn: 1.0,
                saturated_fraction: 0.0,
            })
            .relative_exposure();
        assert!((after / before - 2.0).abs() < 1e-9, "{after} / {before}");
        let clipped = control
            .step(LightSeen {
                bright_dn: 255.0,
                saturated_fraction: 0.5,
            })
            .relative_exposure();
        assert!((clipped / after - 0.5).abs() < 1e-9);
    }

    #[test]
    fn a_few_clipped_highlights_do_not_make_the_loop_cycle() {
        // 1.5 % of the measured pixels (white paint brighter than the ring) clip whenever the
        // ring is above half scale.
        let mut control = ExposureControl::new(ExposureConfig::default());
        let mut exposures = Vec::new();
        for _ in 0..40 {
            let bright_dn = (127.0 * control.settings().relative_exposure()).min(255.0);
            let saturated_fraction = if bright_dn > 128.0 { 0.015 } else { 0.0 };
            exposures.push(control.settings().relative_exposure());
            control.step(LightSeen {
                bright_dn,
                saturated_fraction,
            });
        }
        let settled = &exposures[30..];
        let (low, high) = settled
            .iter()
            .fold((f64::MAX, f64::MIN), |(l, h), e| (l.min(*e), h.max(*e)));
        assert!(high / low < 1.01, "{exposures:?}");
        assert!((127.0 * high - 200.0).abs() < 2.0, "{exposures:?}");
    }

    #[test]
    fn a_gamma_camera_settles_without_overshooting_its_target() {
        // out = 255 (E white / 255)^0.45: the ratio over-corrects a compressed response.
        let mut control = ExposureControl::new(ExposureConfig::default());
        let mut brights = Vec::new();
        for _ in 0..40 {
            let linear = (0.2 * control.settings().relative_exposure()).min(1.0);
            let bright_dn = 255.0 * linear.powf(0.45);
            brights.push(bright_dn);
            control.step(LightSeen {
                bright_dn,
                saturated_fraction: 0.0,
            });
        }
        assert!(brights.iter().all(|b| *b <= 200.0 + 1.0), "{brights:?}");
        assert!((brights[39] - 200.0).abs() < 2.0, "{brights:?}");
    }
}
