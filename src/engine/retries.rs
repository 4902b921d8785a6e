//! Retries of a docking before the driver is asked (the paper's "user intervention after two
//! expansions", and the retry-then-recover policy of Nav2's docking server):
//! - the fiducials lost mid-docking, or not found at its start: the tracker re-localises about
//!   the last pose (or the handoff site) every frame; each [`RetryConfig::relocalise_s`] of
//!   continued loss is one failed re-localisation, and after [`RetryConfig::relocalisations`]
//!   of them the driver takes over. When the chair is found again the supervisor resumes, through
//!   recovery when the pose calls for it;
//! - an arrival that fails at the dock (the lock not engaged, the corridor left, no progress):
//!   back off along the docking line to the staging pose and try again, [`RetryConfig::back_offs`]
//!   times;
//! - then a [`StopReason`] whose text tells the driver what to do.
//!
//! A plain struct stepped once per period with what the engine saw; no clock of its own.

use super::reasons::StopReason;
use crate::control::{AbortReason, DockingState};
use serde::Serialize;

/// How persistent a docking is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RetryConfig {
    /// Failed re-localisations allowed before the driver is asked.
    pub relocalisations: u32,
    /// How long one re-localisation searches before it counts as failed, seconds.
    pub relocalise_s: f64,
    /// Back-offs to the staging pose after a failed arrival.
    pub back_offs: u32,
    /// How long to wait at the dock for the lock's report, seconds (over a serial link it comes
    /// with the controller's next status report, 0.1 s apart, plus the link's latency).
    pub lock_report_s: f64,
}

impl Default for RetryConfig {
    fn default() -> Self {
        Self {
            relocalisations: 2,
            relocalise_s: 2.0,
            back_offs: 1,
            lock_report_s: 0.6,
        }
    }
}

/// The retries of the current docking so far.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct RetryCounts {
    pub relocalisations: u32,
    pub back_offs: u32,
}

/// What the engine does about the fiducials this period.
#[derive(Debug, Clone, PartialEq)]
pub enum Sighting {
    /// Seen as before, or still searching within the allowance.
    Carry,
    /// Seen again after a loss: the supervisor should re-plan if the pose calls for it.
    Reacquired,
    /// A re-localisation failed, and more may follow.
    Relocalising,
    /// Lost for good: stop and ask the driver.
    HandOver(StopReason),
}

/// What the engine does about the supervisor's state this period.
#[derive(Debug, Clone, PartialEq)]
pub enum Arrival {
    /// Nothing to do.
    Carry,
    /// Back off to the staging pose and dock again.
    BackOff,
    /// Stop and ask the driver.
    HandOver(StopReason),
}

/// The retry policy of one docking.
#[derive(Debug, Clone)]
pub struct Retries {
    config: RetryConfig,
    counts: RetryCounts,
    /// Time the fiducials have been lost, seconds (0 while seen).
    lost_s: f64,
    /// Whether the chair has been seen since the docking started.
    seen: bool,
    /// Time spent at the dock without the lock, seconds.
    unlocked_at_dock_s: f64,
}

impl Retries {
    pub fn new(config: RetryConfig) -> Self {
        Self {
            config,
            counts: RetryCounts::default(),
            lost_s: 0.0,
            seen: false,
            unlocked_at_dock_s: 0.0,
        }
    }

    /// A new docking (or undocking) starts with every retry available.
    pub fn start(&mut self) {
        *self = Self::new(self.config);
    }

    pub fn counts(&self) -> RetryCounts {
        self.counts
    }

    /// One period of autonomous driving: was the chair seen?
    pub fn sighting(&mut self, seen: bool, dt_s: f64) -> Sighting {
        if seen {
            self.seen = true;
            let was_lost = self.lost_s > 0.0;
            self.lost_s = 0.0;
            return if was_lost {
                Sighting::Reacquired
            } else {
                Sighting::Carry
            };
        }
        let tries_before = (self.lost_s / self.config.relocalise_s).floor();
        self.lost_s += dt_s;
        if (self.lost_s / self.config.relocalise_s).floor() <= tries_before {
            return Sighting::Carry;
        }
        if self.counts.relocalisations >= self.config.relocalisations {
            let tries = self.counts.relocalisations + 1;
            return Sighting::HandOver(if self.seen {
                StopReason::FiducialsLost { tries }
            } else {
                StopReason::ChairNotFound { tries }
            });
        }
        self.counts.relocalisations += 1;
        Sighting::Relocalising
    }

    /// One period of docking, after the supervisor's step: its state and the lock sensor.
    pub fn arrival(&mut self, state: DockingState, lock_engaged: bool, dt_s: f64) -> Arrival {
        let failed = match state {
            DockingState::Docked if !lock_engaged => {
                self.unlocked_at_dock_s += dt_s;
                if self.unlocked_at_dock_s <= self.config.lock_report_s {
                    return Arrival::Carry;
                }
                StopReason::LockNotEngaged {
                    tries: self.counts.back_offs + 1,
                }
            }
            DockingState::Aborted(AbortReason::RecoveryTimeout) => {
                return Arrival::HandOver(StopReason::DockingAborted(AbortReason::RecoveryTimeout));
            }
            DockingState::Aborted(reason) => StopReason::DockingAborted(reason),
            _ => {
                self.unlocked_at_dock_s = 0.0;
                return Arrival::Carry;
            }
        };
        if self.counts.back_offs >= self.config.back_offs {
            return Arrival::HandOver(failed);
        }
        self.counts.back_offs += 1;
        self.unlocked_at_dock_s = 0.0;
        Arrival::BackOff
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const PERIOD_S: f64 = 1.0 / 15.0;

    fn retries() -> Retries {
        Retries::new(RetryConfig::default())
    }

    /// Steps `periods` lost periods; returns the decisions that were not `Carry`.
    fn lose(retries: &mut Retries, periods: usize) -> Vec<Sighting> {
        (0..periods)
            .map(|_| retries.sighting(false, PERIOD_S))
            .filter(|s| *s != Sighting::Carry)
            .collect()
    }

    #[test]
    fn a_short_loss_is_carried_and_reacquisition_resumes() {
        let mut retries = retries();
        assert_eq!(retries.sighting(true, PERIOD_S), Sighting::Carry);
        assert!(lose(&mut retries, 10).is_empty());
        assert_eq!(retries.sighting(true, PERIOD_S), Sighting::Reacquired);
        assert_eq!(retries.counts(), RetryCounts::default());
    }

    #[test]
    fn a_lasting_loss_relocalises_twice_then_hands_over_to_the_driver() {
        let mut retries = retries();
        retries.sighting(true, PERIOD_S);
        // Two seconds a try: two failed re-localisations, then the third try ends it.
        let decisions = lose(&mut retries, 15 * 6 + 1);
        assert_eq!(
            decisions,
            vec![
                Sighting::Relocalising,
                Sighting::Relocalising,
                Sighting::HandOver(StopReason::FiducialsLost { tries: 3 })
            ]
        );
        assert_eq!(retries.counts().relocalisations, 2);
    }

    #[test]
    fn a_chair_never_seen_is_not_found_rather_than_lost() {
        let mut retries = retries();
        let decisions = lose(&mut retries, 15 * 6 + 1);
        assert_eq!(
            decisions.last(),
            Some(&Sighting::HandOver(StopReason::ChairNotFound { tries: 3 }))
        );
    }

    #[test]
    fn an_arrival_without_the_lock_backs_off_once_then_hands_over() {
        let mut retries = retries();
        let wait = |retries: &mut Retries| {
            (0..15)
                .map(|_| retries.arrival(DockingState::Docked, false, PERIOD_S))
                .find(|a| *a != Arrival::Carry)
        };
        assert_eq!(wait(&mut retries), Some(Arrival::BackOff));
        assert_eq!(
            retries.arrival(DockingState::BackingOff, false, PERIOD_S),
            Arrival::Carry
        );
        assert_eq!(
            wait(&mut retries),
            Some(Arrival::HandOver(StopReason::LockNotEngaged { tries: 2 }))
        );
    }

    #[test]
    fn the_lock_reported_in_time_needs_no_retry() {
        let mut retries = retries();
        for _ in 0..8 {
            assert_eq!(
                retries.arrival(DockingState::Docked, false, PERIOD_S),
                Arrival::Carry
            );
        }
        assert_eq!(
            retries.arrival(DockingState::Docked, true, PERIOD_S),
            Arrival::Carry
        );
        assert_eq!(retries.counts().back_offs, 0);
    }

    #[test]
    fn leaving_the_corridor_backs_off_but_a_recovery_timeout_does_not() {
        let corridor = DockingState::Aborted(AbortReason::LeftCorridor {
            y_m: 0.08,
            theta_rad: 0.0,
        });
        assert_eq!(
            retries().arrival(corridor, false, PERIOD_S),
            Arrival::BackOff
        );
        let timeout = DockingState::Aborted(AbortReason::RecoveryTimeout);
        assert_eq!(
            retries().arrival(timeout, false, PERIOD_S),
            Arrival::HandOver(StopReason::DockingAborted(AbortReason::RecoveryTimeout))
        );
    }

    #[test]
    fn a_new_docking_has_every_retry_again() {
        let mut retries = retries();
        retries.arrival(
            DockingState::Aborted(AbortReason::NoProgress),
            false,
            PERIOD_S,
        );
        assert_eq!(retries.counts().back_offs, 1);
        retries.start();
        assert_eq!(retries.counts(), RetryCounts::default());
    }
}
