//! The pose the supervisor steers by: dead reckoning on the commands it sent, corrected by a
//! share of each vision estimate (a complementary filter).
//!
//! `p_k = f(p_(k-1), u_(k-1), dt) + alpha (z_k - f(p_(k-1), u_(k-1), dt))` in y and theta, with
//! `f` eq. 11 integrated over the period, `u` the command sent and `z` the estimate. The
//! estimate's lateral noise reaches the wheels scaled by `alpha`, while a drift of the chair
//! from what it was told (slip, a push) is followed within about `1 / (alpha rate)` seconds. x is
//! the estimate's own: the docking's end is decided on it, and a chair does not reach the speed
//! it is told at once (fused, x ran ahead of the emulated chair, which then stopped short of the
//! lock: 3 back-offs in 100 simulated dockings).

use super::kinematics::{Command, integrate_arc};
use crate::geometry::{Pose, wrap_angle};

/// The fused pose and the command last sent from it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseFusion {
    /// Share of each estimate taken, 0 to 1 (1: the estimate alone).
    gain: f64,
    last: Option<(Pose, Command)>,
}

impl PoseFusion {
    pub fn new(gain: f64) -> Self {
        Self { gain, last: None }
    }

    /// The fused pose for a new estimate `dt_s` after the last (the estimate itself after a
    /// [`Self::reset`]).
    pub fn fuse(&self, measured: &Pose, dt_s: f64) -> Pose {
        let Some((previous, command)) = self.last else {
            return *measured;
        };
        let predicted = integrate_arc(previous, command, dt_s);
        let alpha = self.gain;
        Pose::new(
            measured.x_m,
            predicted.y_m + alpha * (measured.y_m - predicted.y_m),
            predicted.theta_rad + alpha * wrap_angle(measured.theta_rad - predicted.theta_rad),
        )
    }

    /// Keeps the pose steered by and the command sent from it, for the next [`Self::fuse`].
    pub fn sent(&mut self, pose: Pose, command: Command) {
        self.last = Some((pose, command));
    }

    /// Forgets the past: after a lost estimate, or when what the chair is told changes hands.
    pub fn reset(&mut self) {
        self.last = None;
    }

    pub fn pose(&self) -> Option<Pose> {
        self.last.map(|(pose, _)| pose)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fused_pose_moves_with_the_command_and_takes_a_share_of_the_estimate() {
        let mut fusion = PoseFusion::new(0.25);
        let start = Pose::new(-1.8, 0.0, 0.0);
        assert_eq!(fusion.fuse(&start, 0.1), start, "nothing to fuse with yet");
        fusion.sent(start, Command::new(0.3, 0.0));
        // Told to drive straight, seen 4 cm to the left: a quarter of it is taken.
        let fused = fusion.fuse(&Pose::new(-1.77, 0.04, 0.0), 0.1);
        assert!(
            (fused.y_m - 0.01).abs() < 1e-12 && fused.x_m == -1.77,
            "{fused:?}"
        );
        fusion.reset();
        assert_eq!(fusion.pose(), None);
    }
}
