//! The localiser's and tracker's thresholds ([`DetectConfig`]), each with the measurement that
//! set it.

/// Thresholds of localisation and tracking; defaults measured on rendered scenes (tests/).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DetectConfig {
    /// A coarse peak below this ZNCC is not worth refining.
    pub coarse_candidate_min_zncc: f64,
    /// Absolute acceptance: a fiducial's fine ZNCC must reach this, so that a frame without a
    /// chair is not-found rather than a wrong pose.
    pub accept_min_zncc: f64,
    /// A match's modulation (block sigma / mean) must reach this fraction of the printed design's
    /// (1.88, so 0.15): printed black on gray is deeply modulated in any light, sunlit asphalt is
    /// not. A response curve that lifts the dark tones lowers the print's modulation, so this is
    /// only a floor between the two (measured on fiducials: >= 0.82 linear, >= 0.18 at gamma 0.4
    /// with 1.5 px defocus; sunlit asphalt <= 0.14); the relative tests below do the real work.
    pub min_modulation_fraction: f64,
    /// A candidate's coarse peak must beat every print-like block (one passing the modulation
    /// and contrast tests) in its region by this ZNCC: a competitor close by is most often the
    /// real fiducial the candidate is a piece of (measured: every wrong pose with half-covered
    /// fiducials had a margin below 0.01).
    pub min_margin: f64,
    /// A match's contrast must be this multiple of the window's median block contrast: the
    /// print stands out of the scene's texture and noise at any light level and through any
    /// response curve, because both are measured in the same frame (measured: fiducials >= 1.9).
    pub min_contrast_ratio: f64,
    /// In a JPEG-compressed frame a match's contrast must be this many of the compression's
    /// steps (`vision::compression`): below it the codec, not the scene, drew the pattern
    /// (measured: every wrong pose on 2,400 JPEG stills came from matches of at most 1.8 steps).
    pub min_compression_steps: f64,
    /// |measured spacing - site spacing| allowed for a valid pair, metres.
    pub pair_distance_tolerance_m: f64,
    /// The two fiducials are the same print seen through the same camera: the larger modulation
    /// (sigma / mean) of a pair may be at most this multiple of the smaller. Modulation ignores
    /// the light's gain, so one armrest in shade and one in sun still pair; a power-law response
    /// curve maps both fiducials' print levels alike (measured: without this test, 2 of 96
    /// half-covered frames paired the visible fiducial with texture).
    pub pair_max_modulation_ratio: f64,
    /// A pair's pose may turn this much past the prior box's heading half-width (the chair is
    /// placed at the handoff facing the van, within its tolerance): two look-alikes at the
    /// spacing but crosswise, such as two marks painted on the ground one behind the other,
    /// give a pose a quarter turn off and are no chair (measured: every wrong pose on the
    /// painted-mark site of `tests/vision_field.rs` was 90 degrees off).
    pub prior_heading_slack_rad: f64,
    /// Window expansions (by one subregion on every side) before giving up (the paper: two).
    pub max_expansions: usize,
    /// Poses sampled per axis of the prior box to bound the search window.
    pub window_samples_per_axis: usize,
}

impl Default for DetectConfig {
    fn default() -> Self {
        Self {
            coarse_candidate_min_zncc: 0.45,
            accept_min_zncc: 0.70,
            min_modulation_fraction: 0.08,
            pair_distance_tolerance_m: 0.03,
            min_margin: 0.03,
            min_contrast_ratio: 1.5,
            min_compression_steps: 2.0,
            pair_max_modulation_ratio: 1.6,
            prior_heading_slack_rad: 0.35,
            max_expansions: 2,
            window_samples_per_axis: 7,
        }
    }
}
