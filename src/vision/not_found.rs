//! Why no chair was reported, with the numbers that decided it (reason codes in
//! `engine::reasons`; the diagnosis builds on these fields).

use std::fmt;

/// The per-candidate test that rejected a match (DetectConfig documents each threshold).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Gate {
    /// The fine ZNCC was under the acceptance threshold.
    #[default]
    Score,
    /// The block was not modulated like print (block sigma / mean).
    Modulation,
    /// The block did not stand out of the window's typical contrast.
    Contrast,
    /// Another peak in the candidate's region scored nearly as well (ambiguous).
    Margin,
    /// The block's contrast was within a few of the frame's JPEG steps: the codec's pattern.
    Compression,
}

impl fmt::Display for Gate {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Score => "score",
            Self::Modulation => "print-modulation",
            Self::Contrast => "scene-contrast",
            Self::Margin => "margin",
            Self::Compression => "compression",
        })
    }
}

/// The best candidate that a gate rejected, with its measurements.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Rejected {
    /// Where it matched on the fiducial plane (the diagnosis screen marks it).
    pub world_xy_m: [f64; 2],
    pub zncc: f64,
    /// The matched block's standard deviation, gray levels.
    pub contrast_dn: f64,
    pub modulation: f64,
    /// Its contrast over the window's typical block contrast.
    pub contrast_ratio: f64,
    /// Computed only for a candidate that passed the other gates (it costs a region scan).
    pub margin: Option<f64>,
    pub gate: Gate,
    /// The threshold of that gate.
    pub threshold: f64,
}

impl Rejected {
    /// The highest-scoring of `refused` lying `spacing_m` (within `tolerance_m`) from any of
    /// `found_xy_m`: where a found fiducial's partner would be, so most often the partner
    /// itself, and what refused it.
    pub fn best_at_spacing(
        refused: &[Self],
        found_xy_m: &[[f64; 2]],
        spacing_m: f64,
        tolerance_m: f64,
    ) -> Option<Self> {
        let at_spacing = |r: &&Self| {
            found_xy_m.iter().any(|xy| {
                let distance_m = (xy[0] - r.world_xy_m[0]).hypot(xy[1] - r.world_xy_m[1]);
                (distance_m - spacing_m).abs() <= tolerance_m
            })
        };
        refused
            .iter()
            .filter(at_spacing)
            .max_by(|a, b| a.zncc.total_cmp(&b.zncc))
            .copied()
    }

    /// The measured value the gate compared with its threshold.
    pub fn measured(&self) -> f64 {
        match self.gate {
            Gate::Score => self.zncc,
            Gate::Modulation => self.modulation,
            Gate::Contrast => self.contrast_ratio,
            Gate::Margin => self.margin.unwrap_or(f64::NAN),
            Gate::Compression => self.contrast_dn,
        }
    }
}

/// The best candidate that passed every per-candidate gate (when no pair was found).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Strongest {
    /// Where it matched on the fiducial plane.
    pub world_xy_m: [f64; 2],
    pub zncc: f64,
    pub margin: f64,
    /// The matched block's standard deviation, gray levels.
    pub contrast_dn: f64,
}

/// Why no chair was reported.
#[derive(Debug, Clone, PartialEq, strum::EnumIter)]
pub enum NotFound {
    /// No candidate passed the per-candidate gates; `best` is the highest-scoring one and what
    /// rejected it (`None`: nothing ring-like was in the window at all).
    NoCandidate {
        best: Option<Rejected>,
        expansions: usize,
    },
    /// Candidates passed but no two form a valid pair: none at the site's spacing (the closest
    /// pair's spacing error is given), or the pairs at that spacing differ in modulation (a
    /// fiducial and texture), or they give a pose turned past the prior's heading tolerance
    /// (look-alikes one behind the other).
    NoValidPair {
        candidates: usize,
        /// The highest-scoring candidate that passed the gates.
        strongest: Strongest,
        closest_spacing_error_m: Option<f64>,
        unlike_pairs: usize,
        turned_pairs: usize,
        /// Pairs at the spacing that another candidate outshone: more modulated than either
        /// match, too much so to be the same print.
        outshone_pairs: usize,
        /// The best match a gate refused at the site's spacing from a candidate
        /// ([`Rejected::best_at_spacing`]): why the partner was not taken, when it was seen
        /// (boxed: an outcome is passed by value on every frame).
        partner_refused: Option<Box<Rejected>>,
        expansions: usize,
    },
    /// Tracking: a fiducial's score fell below the threshold (`zncc` is `None` when the window
    /// held no peak at all).
    TrackScoreLow { zncc: Option<f64>, threshold: f64 },
    /// Tracking: a fiducial's match is not modulated like print (washed out, or texture).
    TrackWashedOut { modulation: f64 },
    /// Tracking: the two fiducials are not at the site spacing.
    TrackPairDistance { distance_m: f64 },
    /// Tracking: the two matches differ too much in modulation to be the same print.
    TrackUnlike { modulation: [f64; 2] },
    /// Tracking: a fiducial's match has less contrast than the frame's JPEG compression floor
    /// (`DetectConfig::min_compression_steps` of its quantisation step): the codec's own
    /// patterns, as the localisation's compression gate refuses them.
    TrackCompressed { contrast_dn: f64, floor_dn: f64 },
}

impl fmt::Display for Rejected {
    /// "failed the G test (measured < threshold; ZNCC, modulation, contrast[, margin])".
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (measured, threshold) = (self.measured(), self.threshold);
        // Two decimals, or three where two would print a refusal as "2.50 < 2.50".
        let decimals = if format!("{measured:.2}") == format!("{threshold:.2}") {
            3
        } else {
            2
        };
        write!(
            f,
            "failed the {} test ({measured:.decimals$} < {threshold:.decimals$}; ZNCC {:.2}, modulation {:.2}, contrast {:.1}x the scene's",
            self.gate, self.zncc, self.modulation, self.contrast_ratio,
        )?;
        if let Some(margin) = self.margin {
            write!(f, ", margin {margin:.2}")?;
        }
        write!(f, ")")
    }
}

impl fmt::Display for NotFound {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NoCandidate {
                best: Some(best),
                expansions,
            } => {
                write!(f, "no fiducial candidate: the best match {best}")?;
                write!(f, " after {expansions} window expansions")
            }
            Self::NoCandidate {
                best: None,
                expansions,
            } => write!(
                f,
                "no fiducial candidate: nothing ring-like in the search window after {expansions} window expansions"
            ),
            Self::NoValidPair {
                candidates,
                closest_spacing_error_m,
                unlike_pairs,
                turned_pairs,
                outshone_pairs,
                partner_refused,
                expansions,
                ..
            } => {
                let plural = if *candidates == 1 { "" } else { "s" };
                write!(
                    f,
                    "{candidates} fiducial candidate{plural} but no valid pair"
                )?;
                if let Some(error_m) = closest_spacing_error_m {
                    write!(f, " (closest spacing {:.0} mm off", 1000.0 * error_m)?;
                    if *unlike_pairs > 0 {
                        write!(
                            f,
                            "; {unlike_pairs} at the spacing too unalike in modulation"
                        )?;
                    }
                    if *outshone_pairs > 0 {
                        write!(
                            f,
                            "; {outshone_pairs} at the spacing outshone by a more print-like match elsewhere"
                        )?;
                    }
                    if *turned_pairs > 0 {
                        write!(
                            f,
                            "; {turned_pairs} at the spacing facing too far from the expected heading"
                        )?;
                    }
                    write!(f, ")")?;
                }
                if let Some(partner) = partner_refused {
                    let which = if *candidates == 1 {
                        "it"
                    } else {
                        "one of them"
                    };
                    write!(
                        f,
                        "; at the site spacing from {which}, the best match {partner}"
                    )?;
                }
                write!(f, " after {expansions} window expansions")
            }
            Self::TrackScoreLow {
                zncc: Some(zncc),
                threshold,
            } => write!(
                f,
                "track lost: fiducial score ZNCC {zncc:.2} < {threshold:.2}"
            ),
            Self::TrackScoreLow {
                zncc: None,
                threshold: _,
            } => write!(f, "track lost: no fiducial peak in the tracking window"),
            Self::TrackWashedOut { modulation } => write!(
                f,
                "track lost: fiducial washed out (modulation {modulation:.2})"
            ),
            Self::TrackPairDistance { distance_m } => write!(
                f,
                "track lost: fiducials {distance_m:.3} m apart, not at the site spacing"
            ),
            Self::TrackUnlike { modulation } => write!(
                f,
                "track lost: the two matches differ in modulation ({:.2} and {:.2}), not the same print",
                modulation[0], modulation[1]
            ),
            Self::TrackCompressed {
                contrast_dn,
                floor_dn,
            } => write!(
                f,
                "track lost: fiducial contrast {contrast_dn:.1} gray levels under the JPEG compression floor {floor_dn:.1}"
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_rejected_candidate_is_told_with_its_gate_and_numbers() {
        let reason = NotFound::NoCandidate {
            best: Some(Rejected {
                world_xy_m: [1.0, 0.2],
                zncc: 0.81,
                contrast_dn: 12.0,
                modulation: 0.4,
                contrast_ratio: 1.2,
                margin: None,
                gate: Gate::Contrast,
                threshold: 1.5,
            }),
            expansions: 2,
        }
        .to_string();
        assert!(
            reason.contains("scene-contrast test (1.20 < 1.50"),
            "{reason}"
        );
        assert!(reason.contains("ZNCC 0.81"), "{reason}");
        assert!(!reason.contains("-1.00"), "no sentinel scores: {reason}");
    }

    #[test]
    fn a_refusal_just_under_its_threshold_is_not_printed_as_equal_to_it() {
        let said = refused_at([0.0, 0.0], 0.9);
        let just_under = Rejected {
            contrast_dn: 2.497,
            ..said
        };
        assert!(
            just_under.to_string().contains("(2.497 < 2.500;"),
            "{just_under}"
        );
        assert!(said.to_string().contains("(2.40 < 2.50;"), "{said}");
    }

    #[test]
    fn a_window_without_a_ring_says_so_instead_of_a_sentinel_score() {
        let reason = NotFound::NoCandidate {
            best: None,
            expansions: 2,
        }
        .to_string();
        assert!(reason.contains("nothing ring-like"), "{reason}");
    }

    #[test]
    fn an_unpaired_candidate_set_gives_the_closest_spacing_error() {
        let reason = NotFound::NoValidPair {
            candidates: 3,
            strongest: Strongest::default(),
            closest_spacing_error_m: Some(0.052),
            unlike_pairs: 1,
            turned_pairs: 2,
            outshone_pairs: 3,
            partner_refused: None,
            expansions: 0,
        }
        .to_string();
        assert!(reason.contains("52 mm off"), "{reason}");
        assert!(reason.contains("1 at the spacing too unalike"), "{reason}");
        assert!(
            reason.contains("2 at the spacing facing too far from the expected heading"),
            "{reason}"
        );
        assert!(reason.contains("3 at the spacing outshone"), "{reason}");
    }

    fn refused_at(world_xy_m: [f64; 2], zncc: f64) -> Rejected {
        Rejected {
            world_xy_m,
            zncc,
            contrast_dn: 2.4,
            gate: Gate::Compression,
            threshold: 2.5,
            ..Rejected::default()
        }
    }

    #[test]
    fn the_partner_refused_is_the_best_refusal_at_the_spacing_not_the_best_anywhere() {
        let refused = [
            refused_at([0.0, 0.3], 0.95),
            refused_at([0.6, 0.02], 0.82),
            refused_at([0.0, -0.6], 0.88),
            refused_at([0.45, 0.0], 0.99),
        ];
        let partner = Rejected::best_at_spacing(&refused, &[[0.0, 0.0]], 0.6, 0.03);
        assert_eq!(partner, Some(refused[2]));
        assert_eq!(
            Rejected::best_at_spacing(&refused[..1], &[[0.0, 0.0]], 0.6, 0.03),
            None
        );
    }

    #[test]
    fn a_lone_candidate_says_which_test_refused_its_partner_and_by_how_much() {
        let reason = NotFound::NoValidPair {
            candidates: 1,
            strongest: Strongest::default(),
            closest_spacing_error_m: None,
            unlike_pairs: 0,
            turned_pairs: 0,
            outshone_pairs: 0,
            partner_refused: Some(Box::new(refused_at([0.6, 0.0], 0.91))),
            expansions: 2,
        }
        .to_string();
        assert!(
            reason
                .starts_with("1 fiducial candidate but no valid pair; at the site spacing from it"),
            "{reason}"
        );
        assert!(
            reason.contains("compression test (2.40 < 2.50; ZNCC 0.91"),
            "{reason}"
        );
    }
}
