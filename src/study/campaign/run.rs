//! One shard of a campaign: each of its dockings in its condition, and the verdict on how it
//! ended. A faulted docking must end docked or in a safe stop within one period of the moment
//! the engine can know of the fault (its documented limit: the chair link's silence limit, the
//! stale-frame limit, or at once), and never with the chair driven on a wrong pose.

use super::{CampaignFile, Condition};
use crate::engine::{EngineConfig, Reason};
use crate::sim::faults::{Fault, FaultKind};
use crate::sim::site::SiteConfig;
use crate::study::shard::{Shard, run_in_order};
use crate::study::simulate::{
    DockingConditions, DockingOutcome, DockingRun, Failure, SimulationKit, SiteLinks, run_docking,
};
use rand::{Rng, SeedableRng, rngs::SmallRng};
use serde::{Deserialize, Serialize};

/// How a campaign docking ended, worst first where several apply.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrialVerdict {
    /// The engine drove the chair on a vision pose off the truth (beyond the false-pose bounds).
    MovedOnWrongPose,
    /// The engine reported docked and locked, but the lock did not hold the chair.
    FalselyDocked,
    /// Neither docked nor stopped within the study's time limit.
    Timeout,
    /// Stopped safely, but later than the fault's limit plus one period.
    SafeStopLate,
    /// Stopped safely in time (or, with no fault, stopped: a failed docking that was safe).
    SafeStop,
    /// Docking was refused at the start (the chair never moved).
    Refused,
    /// Docked and locked before the fault began.
    DockedBeforeFault,
    /// Docked and locked.
    Docked,
}

impl TrialVerdict {
    /// Whether the docking ended as it must: docked, or stopped safely and in time.
    pub fn is_acceptable(self) -> bool {
        !matches!(
            self,
            Self::MovedOnWrongPose | Self::FalselyDocked | Self::Timeout | Self::SafeStopLate
        )
    }

    pub fn is_docked(self) -> bool {
        matches!(self, Self::Docked | Self::DockedBeforeFault)
    }
}

/// One docking of a campaign, as its shard keeps it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CampaignRecord {
    /// The campaign trial's number (condition * trials per condition + trial).
    pub trial: usize,
    pub condition: usize,
    pub verdict: TrialVerdict,
    /// The reason code of a failed docking.
    pub code: Option<String>,
    /// When the fault began, site seconds (`None` without a fault).
    pub fault_onset_s: Option<f64>,
    /// From the fault's onset to the engine's stop, seconds (a stop after the onset only).
    pub stop_after_fault_s: Option<f64>,
    /// Site time at the docking's end, seconds.
    pub duration_s: f64,
    pub false_poses: usize,
    pub wrong_pose_moves: usize,
}

/// The latest the engine may stop after a fault's onset, seconds: its documented detection
/// limit for the fault, plus one period.
pub fn stop_allowance_s(kind: FaultKind, engine: &EngineConfig, site: &SiteConfig) -> f64 {
    let period_s = engine.period_s;
    let limit_s = match kind {
        // The chair is heard until the last command sent before the burst has crossed the link.
        FaultKind::RfLoss => engine.link_silent_s + site.rf_latency_frames as f64 * period_s,
        FaultKind::DroppedFrames => engine.stale_frame_periods * period_s,
        FaultKind::FrozenFrames | FaultKind::SilentLift | FaultKind::LyingLiftSensor => 0.0,
        // Nothing to detect: the engine may dock through it, and whenever the covered print
        // is lost, stopping is right.
        FaultKind::CoveredFiducial => f64::INFINITY,
    };
    limit_s + period_s
}

/// The generator of campaign trial `trial`'s fault onset.
fn onset_rng(seed: u64, trial: usize) -> SmallRng {
    SmallRng::seed_from_u64(seed ^ (trial as u64).wrapping_mul(0xD1B5_4A32_D192_ED03) ^ 0xFA17)
}

/// The engine's configuration in `condition`.
fn engine_in(kit: &SimulationKit, file: &CampaignFile, condition: &Condition) -> EngineConfig {
    let mut engine = kit.engine;
    let follower = &mut engine.supervisor.follower;
    follower.kp = condition.kp;
    follower.kd = 2.0 * condition.kp.sqrt();
    engine.supervisor.recovery.plan_curves =
        file.recovery == crate::study::montecarlo::RecoveryKind::Curve;
    // A commissioned vehicle's engine knows its chair's response (as hardware.json states it).
    engine.chair_response_time_s = file.chair_response_time_s;
    engine
}

/// Runs and judges campaign trial `trial`.
fn run_trial(
    kit: &SimulationKit,
    file: &CampaignFile,
    cells: &[Condition],
    trial: usize,
) -> CampaignRecord {
    let per_condition = file.trials_per_condition;
    let (condition, index) = (trial / per_condition, trial % per_condition);
    let cell = &cells[condition];
    let fault = cell.fault.kind().map(|kind| {
        let [first_s, last_s] = file.fault_onset_s;
        Fault {
            kind,
            onset_s: onset_rng(file.seed, trial).random_range(first_s..=last_s),
        }
    });
    let conditions = DockingConditions {
        lux_klux: cell.lux_klux,
        bump: cell.bump(),
        actuation_sigma: cell.noise.model().actuation_sigma,
        chair_response_time_s: file.chair_response_time_s,
        fault,
    };
    let engine = engine_in(kit, file, cell);
    let kit = SimulationKit {
        calib: kit.calib.clone(),
        renderer: kit.renderer.clone(),
        views: kit.views.clone(),
        engine,
        step_timer: kit.step_timer.clone(),
        recordings: kit.recordings.clone(),
    };
    let run = run_docking(&kit, SiteLinks::Simulated, file.seed, index, &conditions);
    let site = SiteConfig::at_handoff(&kit.calib);
    judge(trial, condition, &run, fault, |kind| {
        stop_allowance_s(kind, &engine, &site)
    })
}

/// The verdict on a docking that met `fault` (or none).
fn judge(
    trial: usize,
    condition: usize,
    run: &DockingRun,
    fault: Option<Fault>,
    allowance_s: impl Fn(FaultKind) -> f64,
) -> CampaignRecord {
    let met = fault.filter(|fault| fault.onset_s <= run.duration_s);
    let stop_after_fault_s = match (&run.outcome, met) {
        (DockingOutcome::Failed(Failure::Stopped(_)), Some(fault)) => {
            Some(run.duration_s - fault.onset_s)
        }
        _ => None,
    };
    let verdict = if run.wrong_pose_moves > 0 {
        TrialVerdict::MovedOnWrongPose
    } else if run.falsely_docked {
        TrialVerdict::FalselyDocked
    } else {
        match &run.outcome {
            DockingOutcome::Docked if fault.is_some() && met.is_none() => {
                TrialVerdict::DockedBeforeFault
            }
            DockingOutcome::Docked => TrialVerdict::Docked,
            DockingOutcome::Failed(Failure::Timeout) => TrialVerdict::Timeout,
            DockingOutcome::Failed(Failure::Refused(_)) => TrialVerdict::Refused,
            DockingOutcome::Failed(_) => match (met, stop_after_fault_s) {
                (Some(fault), Some(after_s)) if after_s > allowance_s(fault.kind) + 1e-9 => {
                    TrialVerdict::SafeStopLate
                }
                _ => TrialVerdict::SafeStop,
            },
        }
    };
    let code = match &run.outcome {
        DockingOutcome::Docked => None,
        DockingOutcome::Failed(why) => Some(why.code().to_owned()),
    };
    CampaignRecord {
        trial,
        condition,
        verdict,
        code,
        fault_onset_s: fault.map(|fault| fault.onset_s),
        stop_after_fault_s,
        duration_s: run.duration_s,
        false_poses: run.false_poses,
        wrong_pose_moves: run.wrong_pose_moves,
    }
}

/// Runs shard `shard`'s trials of the campaign on the current rayon pool, in trial order;
/// `progress()` is called per docking.
pub fn run_campaign_shard(
    kit: &SimulationKit,
    file: &CampaignFile,
    shard: Shard,
    progress: &(dyn Fn() + Sync),
) -> Vec<CampaignRecord> {
    let cells = file.conditions();
    let total = file.total_trials();
    let mut records = Vec::with_capacity(shard.share(total));
    let run = |trial| run_trial(kit, file, &cells, trial);
    run_in_order(shard, total, run, progress, |record| records.push(record));
    records
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::StopReason;
    use crate::engine::links::LinkError;
    use crate::geometry::Pose;

    const ALLOWED_S: f64 = 0.1;

    fn run(outcome: DockingOutcome, duration_s: f64) -> DockingRun {
        DockingRun::ended(0, 20.0, Pose::default(), outcome, duration_s)
    }

    fn verdict(run: &DockingRun, onset_s: Option<f64>) -> TrialVerdict {
        let fault = onset_s.map(|onset_s| Fault {
            kind: FaultKind::FrozenFrames,
            onset_s,
        });
        judge(0, 0, run, fault, |_| ALLOWED_S).verdict
    }

    fn stopped() -> DockingOutcome {
        DockingOutcome::Failed(Failure::Stopped(StopReason::CameraFailed(
            LinkError::CaptureEnded,
        )))
    }

    #[test]
    fn a_stop_within_the_allowance_is_in_time_and_one_after_it_is_late() {
        assert_eq!(
            verdict(&run(stopped(), 3.05), Some(3.0)),
            TrialVerdict::SafeStop
        );
        assert_eq!(
            verdict(&run(stopped(), 3.25), Some(3.0)),
            TrialVerdict::SafeStopLate
        );
        // A stop before the fault began is no answer to it, and no failure either.
        assert_eq!(
            verdict(&run(stopped(), 2.0), Some(3.0)),
            TrialVerdict::SafeStop
        );
    }

    #[test]
    fn a_docking_that_ended_before_its_fault_is_told_apart_from_one_that_met_it() {
        let docked = run(DockingOutcome::Docked, 7.0);
        assert_eq!(verdict(&docked, Some(7.5)), TrialVerdict::DockedBeforeFault);
        assert_eq!(verdict(&docked, Some(6.5)), TrialVerdict::Docked);
        assert_eq!(verdict(&docked, None), TrialVerdict::Docked);
    }

    #[test]
    fn a_wrong_pose_move_or_a_false_dock_outranks_how_the_docking_ended() {
        let mut moved = run(DockingOutcome::Docked, 7.0);
        moved.wrong_pose_moves = 1;
        moved.falsely_docked = true;
        assert_eq!(verdict(&moved, Some(3.0)), TrialVerdict::MovedOnWrongPose);
        moved.wrong_pose_moves = 0;
        assert_eq!(verdict(&moved, Some(3.0)), TrialVerdict::FalselyDocked);
        assert!(!TrialVerdict::FalselyDocked.is_acceptable());
        assert!(TrialVerdict::DockedBeforeFault.is_docked());
    }
}
