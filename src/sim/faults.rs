//! Single faults the simulated site can suffer mid-docking, for the fault campaigns
//! (`atrs campaign`): the RF link goes quiet, the camera stops delivering frames or delivers
//! the same picture again and again, the lift controller falls silent, or its lock sensor lies.
//! Each is what the vehicle's own hardware can do; the engine must end every one of them docked
//! or in a safe stop, and never drive on a wrong pose.

use super::render::{CoverSide, Occluder};
use serde::{Deserialize, Serialize};
use strum::EnumIter;

/// A kind of single fault.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize, EnumIter,
)]
#[serde(rename_all = "snake_case")]
pub enum FaultKind {
    /// Every command to the chair is lost, and nothing is heard from it, for a burst.
    RfLoss,
    /// The camera delivers no new frame for a burst: the newest frame grows old.
    DroppedFrames,
    /// The camera delivers the same picture again and again, freshly time-stamped (a stuck
    /// sensor or driver), from the onset on.
    FrozenFrames,
    /// The lift controller stops reporting, from the onset on.
    SilentLift,
    /// The lift's lock sensor reads "engaged" from the onset on, whatever the lock does.
    LyingLiftSensor,
    /// A bag hangs over the outer side of the left armrest from the onset on, covering
    /// [`COVERED_FIDUCIAL_FRACTION`] of its print's diameter: not a fault of the vehicle, but
    /// what a docking meets. The chair may dock on the rest of the print, or stop; never move
    /// on a wrong pose.
    CoveredFiducial,
}

/// The share of the print's diameter the bag of [`FaultKind::CoveredFiducial`] covers: 60 % of
/// the print stays in view, the half the vision must find and a margin for the slant.
pub const COVERED_FIDUCIAL_FRACTION: f64 = 0.4;

/// The occluder of [`FaultKind::CoveredFiducial`]: over the left fiducial, from its outer side.
pub fn covered_fiducial_fault() -> Occluder {
    Occluder::flat(0, COVERED_FIDUCIAL_FRACTION, CoverSide::Left)
}

/// How long a burst lasts, seconds: long enough that the engine must notice (the chair link's
/// 0.5 s silence limit, the stale-frame limit of two periods), short enough to end mid-docking.
const RF_LOSS_BURST_S: f64 = 1.0;
const DROPPED_FRAMES_BURST_S: f64 = 0.5;

impl FaultKind {
    /// How long the fault lasts once it starts, seconds (infinite for the lasting ones).
    pub fn duration_s(self) -> f64 {
        match self {
            Self::RfLoss => RF_LOSS_BURST_S,
            Self::DroppedFrames => DROPPED_FRAMES_BURST_S,
            Self::FrozenFrames
            | Self::SilentLift
            | Self::LyingLiftSensor
            | Self::CoveredFiducial => f64::INFINITY,
        }
    }

    /// The snake_case name, as campaign files and reports write it.
    pub fn name(self) -> &'static str {
        match self {
            Self::RfLoss => "rf_loss",
            Self::DroppedFrames => "dropped_frames",
            Self::FrozenFrames => "frozen_frames",
            Self::SilentLift => "silent_lift",
            Self::LyingLiftSensor => "lying_lift_sensor",
            Self::CoveredFiducial => "covered_fiducial",
        }
    }
}

/// One fault of a docking: its kind and when it starts, site time.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Fault {
    pub kind: FaultKind,
    pub onset_s: f64,
}

impl Fault {
    /// Whether the fault is on at site time `time_s`.
    pub fn active(&self, time_s: f64) -> bool {
        time_s >= self.onset_s && time_s < self.onset_s + self.kind.duration_s()
    }

    /// Whether `kind`'s fault is on at `time_s` (for the site's hooks).
    pub fn is(fault: Option<Self>, kind: FaultKind, time_s: f64) -> bool {
        fault.is_some_and(|fault| fault.kind == kind && fault.active(time_s))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use strum::IntoEnumIterator;

    #[test]
    fn a_burst_ends_and_a_lasting_fault_does_not() {
        let burst = Fault {
            kind: FaultKind::RfLoss,
            onset_s: 2.0,
        };
        assert!(!burst.active(1.99) && burst.active(2.0) && burst.active(2.99));
        assert!(!burst.active(3.01));
        let lasting = Fault {
            kind: FaultKind::SilentLift,
            onset_s: 2.0,
        };
        assert!(lasting.active(1e6));
        assert!(!Fault::is(Some(lasting), FaultKind::RfLoss, 3.0));
    }

    #[test]
    fn every_fault_kind_is_named_as_its_json() {
        for kind in FaultKind::iter() {
            let json = serde_json::to_string(&kind).unwrap();
            assert_eq!(json, format!("\"{}\"", kind.name()));
        }
    }
}
