//! Campaigns: the dockings a safety case needs, with the vision in the loop, over a grid of
//! conditions (light, camera bumps, actuation noise, gains, recovery) and single injected faults
//! ([`crate::sim::faults`]), so many that they run in shards on a cluster (deploy/). A campaign
//! file (README, "Campaigns") says the grid; `atrs campaign plan` prints the shard commands,
//! `atrs campaign run` runs one shard, `atrs campaign report` merges the shards and draws the
//! tables and figures.
//!
//! The campaign's trials are numbered condition by condition: trial t of condition c is
//! campaign trial `c * trials_per_condition + t`, and shard I of N runs the campaign trials
//! k with k mod N = I (CONTRACT.md, "Shards"), so every shard meets every condition. Trial t
//! starts from the same handoff pose in every condition (common random numbers, as the
//! controller study does), so conditions differ by their condition alone.

mod report;
mod run;

pub use report::{
    CampaignReport, CampaignShard, CampaignStudy, ConditionRow, markdown, merge_campaign,
    write_report,
};
pub use run::{CampaignRecord, TrialVerdict, run_campaign_shard, stop_allowance_s};

use crate::control::kinematics::MAX_CHAIR_RESPONSE_TIME_S;
use crate::sim::bump::CameraBump;
use crate::sim::faults::FaultKind;
use crate::study::montecarlo::{NoisePreset, RecoveryKind};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use strum::IntoEnumIterator;

/// A campaign file (JSON). Every field but `name` has a default.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CampaignFile {
    /// Names the campaign's outputs.
    pub name: String,
    #[serde(default = "default_seed")]
    pub seed: u64,
    #[serde(default = "default_trials")]
    pub trials_per_condition: usize,
    /// Light levels, kilolux.
    #[serde(default = "default_lux")]
    pub lux_klux: Vec<f64>,
    /// Camera bumps since calibration, `[pitch_deg, yaw_deg]` each (`[0, 0]`: none).
    #[serde(default = "default_bumps")]
    pub camera_bumps_deg: Vec<[f64; 2]>,
    /// Actuation noise presets (`none`, `paper`, `vision`, `harsh`): the chair executes its
    /// command with the preset's multiplicative noise. The localisation noise is the vision's own.
    #[serde(default = "default_noise")]
    pub noise: Vec<NoisePreset>,
    /// The path follower's kp (kd = 2 sqrt(kp), critically damped).
    #[serde(default = "default_gains")]
    pub kp: Vec<f64>,
    #[serde(default = "default_recovery")]
    pub recovery: RecoveryKind,
    /// Single faults, one per docking (`none`: no fault).
    #[serde(default = "default_faults")]
    pub faults: Vec<FaultChoice>,
    /// A fault starts at a time drawn uniformly in this range, seconds of site time.
    #[serde(default = "default_onset")]
    pub fault_onset_s: [f64; 2],
    /// The simulated chair's response time to a change of command, seconds (a first-order
    /// lag; 0, the default: at once).
    #[serde(default)]
    pub chair_response_time_s: f64,
}

/// A fault, or none: written as the fault's name, or `"none"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub struct FaultChoice(pub Option<FaultKind>);

impl FaultChoice {
    pub fn kind(self) -> Option<FaultKind> {
        self.0
    }

    pub fn name(self) -> &'static str {
        self.0.map_or("none", FaultKind::name)
    }
}

impl TryFrom<String> for FaultChoice {
    type Error = String;

    fn try_from(name: String) -> Result<Self, Self::Error> {
        if name == "none" {
            return Ok(Self(None));
        }
        let kind = FaultKind::iter().find(|kind| kind.name() == name);
        kind.map(|kind| Self(Some(kind))).ok_or_else(|| {
            let known: Vec<&str> = FaultKind::iter().map(FaultKind::name).collect();
            format!(
                "unknown fault `{name}`: expected none, {}",
                known.join(", ")
            )
        })
    }
}

impl From<FaultChoice> for String {
    fn from(choice: FaultChoice) -> Self {
        choice.name().to_owned()
    }
}

fn default_seed() -> u64 {
    1
}
fn default_trials() -> usize {
    100
}
fn default_lux() -> Vec<f64> {
    vec![20.0]
}
fn default_bumps() -> Vec<[f64; 2]> {
    vec![[0.0, 0.0]]
}
fn default_noise() -> Vec<NoisePreset> {
    vec![NoisePreset::Paper]
}
fn default_gains() -> Vec<f64> {
    vec![crate::engine::ENGINE_KP]
}
fn default_recovery() -> RecoveryKind {
    RecoveryKind::Curve
}
fn default_faults() -> Vec<FaultChoice> {
    vec![FaultChoice(None)]
}
fn default_onset() -> [f64; 2] {
    [0.5, 6.0]
}

/// Trials a campaign may hold (a docking is ~0.5 s of CPU: ten million is weeks of a core).
const MAX_CAMPAIGN_TRIALS: usize = 10_000_000;
/// The brightest light a campaign may ask for, kilolux.
const MAX_LUX_KLUX: f64 = 150.0;
/// The largest camera bump, degrees each way.
const MAX_BUMP_DEG: f64 = 10.0;
/// The largest kp.
const MAX_KP: f64 = 20.0;
/// The latest fault onset, seconds (dockings time out at two minutes).
const MAX_ONSET_S: f64 = 120.0;

/// Why a campaign file cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum CampaignError {
    /// The file could not be read.
    #[error("cannot read {}: {cause}", path.display())]
    Read {
        path: PathBuf,
        cause: std::io::Error,
    },
    /// The file is not a campaign (bad JSON, an unknown or mistyped field).
    #[error("{}: {cause}", path.display())]
    Parse {
        path: PathBuf,
        cause: serde_json::Error,
    },
    /// A field's value is out of its range.
    #[error("{}: `{field}` {why}", path.display())]
    Invalid {
        path: PathBuf,
        field: &'static str,
        why: String,
    },
}

/// One cell of the grid.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Condition {
    pub lux_klux: f64,
    pub camera_bump_deg: [f64; 2],
    pub noise: NoisePreset,
    pub kp: f64,
    pub fault: FaultChoice,
}

impl Condition {
    pub fn bump(&self) -> CameraBump {
        CameraBump::degrees(self.camera_bump_deg[0], self.camera_bump_deg[1])
    }

    /// A short label for tables and figures.
    pub fn label(&self) -> String {
        let [pitch, yaw] = self.camera_bump_deg;
        format!(
            "{} kLux, bump {pitch}/{yaw} deg, {:?} noise, kp {}, {}",
            self.lux_klux,
            self.noise,
            self.kp,
            self.fault.name()
        )
        .replace("Paper", "paper")
        .replace("Harsh", "harsh")
        .replace("Vision", "vision")
        .replace("None noise", "no noise")
    }
}

impl CampaignFile {
    /// Reads and checks a campaign file.
    pub fn load(path: &Path) -> Result<Self, CampaignError> {
        let bytes = std::fs::read(path).map_err(|cause| CampaignError::Read {
            path: path.to_owned(),
            cause,
        })?;
        Self::parse(path, &bytes)
    }

    /// Parses and checks the campaign file `path` holds `bytes`.
    pub fn parse(path: &Path, bytes: &[u8]) -> Result<Self, CampaignError> {
        let file: Self = serde_json::from_slice(bytes).map_err(|cause| CampaignError::Parse {
            path: path.to_owned(),
            cause,
        })?;
        file.check()
            .map_err(|(field, why)| CampaignError::Invalid {
                path: path.to_owned(),
                field,
                why,
            })?;
        Ok(file)
    }

    /// Each field within its range: `(field, why)` of the first that is not.
    fn check(&self) -> Result<(), (&'static str, String)> {
        let within = |values: &[f64], max: f64| {
            values
                .iter()
                .all(|v| v.is_finite() && (-max..=max).contains(v))
        };
        let non_empty = [
            ("lux_klux", self.lux_klux.is_empty()),
            ("camera_bumps_deg", self.camera_bumps_deg.is_empty()),
            ("noise", self.noise.is_empty()),
            ("kp", self.kp.is_empty()),
            ("faults", self.faults.is_empty()),
        ];
        if let Some((field, _)) = non_empty.iter().find(|(_, empty)| *empty) {
            return Err((field, "needs at least one value".into()));
        }
        if !within(&self.lux_klux, MAX_LUX_KLUX) || self.lux_klux.iter().any(|v| *v < 0.0) {
            return Err(("lux_klux", format!("must be within 0 to {MAX_LUX_KLUX}")));
        }
        if !within(self.camera_bumps_deg.as_flattened(), MAX_BUMP_DEG) {
            return Err((
                "camera_bumps_deg",
                format!("must be within +-{MAX_BUMP_DEG} deg"),
            ));
        }
        if !within(&self.kp, MAX_KP) || self.kp.iter().any(|v| *v <= 0.0) {
            return Err(("kp", format!("must be above 0 and at most {MAX_KP}")));
        }
        let [first_s, last_s] = self.fault_onset_s;
        if !within(&self.fault_onset_s, MAX_ONSET_S) || first_s < 0.0 || first_s > last_s {
            return Err((
                "fault_onset_s",
                format!("must be [first, last] with 0 <= first <= last <= {MAX_ONSET_S}"),
            ));
        }
        if !(0.0..=MAX_CHAIR_RESPONSE_TIME_S).contains(&self.chair_response_time_s) {
            return Err((
                "chair_response_time_s",
                format!("must be within 0 to {MAX_CHAIR_RESPONSE_TIME_S} s"),
            ));
        }
        let trials = self
            .trials_per_condition
            .saturating_mul(self.conditions().len());
        if self.trials_per_condition == 0 || trials > MAX_CAMPAIGN_TRIALS {
            return Err((
                "trials_per_condition",
                format!("gives {trials} trials over the grid; 1 to {MAX_CAMPAIGN_TRIALS}"),
            ));
        }
        Ok(())
    }

    /// The grid, in the campaign's order: light, then bump, noise, kp and fault.
    pub fn conditions(&self) -> Vec<Condition> {
        let mut cells = Vec::new();
        for &lux_klux in &self.lux_klux {
            for &camera_bump_deg in &self.camera_bumps_deg {
                for &noise in &self.noise {
                    for &kp in &self.kp {
                        cells.extend(self.faults.iter().map(|&fault| Condition {
                            lux_klux,
                            camera_bump_deg,
                            noise,
                            kp,
                            fault,
                        }));
                    }
                }
            }
        }
        cells
    }

    /// Dockings over the whole grid.
    pub fn total_trials(&self) -> usize {
        self.trials_per_condition * self.conditions().len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<CampaignFile, CampaignError> {
        let file = tempfile::Builder::new()
            .prefix("atrs-campaign-")
            .suffix(".json")
            .tempfile()
            .unwrap();
        std::fs::write(file.path(), text).unwrap();
        CampaignFile::load(file.path())
    }

    #[test]
    fn a_minimal_campaign_takes_the_defaults() {
        let file = parse(r#"{"name": "minimal"}"#).unwrap();
        assert_eq!(file.conditions().len(), 1);
        assert_eq!(file.total_trials(), 100);
        assert_eq!(file.faults[0].name(), "none");
    }

    #[test]
    fn the_grid_is_the_product_of_its_lists_faults_last() {
        let text = r#"{"name": "grid", "lux_klux": [5, 95], "kp": [1, 2],
            "faults": ["none", "rf_loss", "lying_lift_sensor"], "trials_per_condition": 3}"#;
        let file = parse(text).unwrap();
        let cells = file.conditions();
        assert_eq!(cells.len(), 12);
        assert_eq!(file.total_trials(), 36);
        assert_eq!(cells[1].fault.kind(), Some(FaultKind::RfLoss));
        assert_eq!((cells[3].kp, cells[3].lux_klux), (2.0, 5.0));
        assert_eq!(cells[6].lux_klux, 95.0);
    }

    #[test]
    fn a_bad_campaign_file_is_refused_naming_the_file_and_the_field() {
        let cases = [
            (r#"{"name": "x", "lux": [5]}"#, "unknown field `lux`"),
            (
                r#"{"name": "x", "faults": ["earthquake"]}"#,
                "unknown fault `earthquake`",
            ),
            (r#"{"name": "x", "kp": [-1]}"#, "`kp`"),
            (
                r#"{"name": "x", "lux_klux": []}"#,
                "`lux_klux` needs at least one value",
            ),
            (
                r#"{"name": "x", "fault_onset_s": [3, 1]}"#,
                "`fault_onset_s`",
            ),
            (
                r#"{"name": "x", "trials_per_condition": 0}"#,
                "`trials_per_condition`",
            ),
            (
                r#"{"name": "x", "camera_bumps_deg": [[45, 0]]}"#,
                "`camera_bumps_deg`",
            ),
            (
                r#"{"name": "x", "chair_response_time_s": -0.1}"#,
                "`chair_response_time_s`",
            ),
        ];
        for (text, expected) in cases {
            let error = parse(text).unwrap_err().to_string();
            assert!(error.contains("atrs-campaign-"), "{error}");
            assert!(error.contains(expected), "{text}: {error}");
        }
    }
}
