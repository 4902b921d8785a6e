//! The dock's physics, shared by the simulated site and the emulated one: the end stop at
//! x = 0 (CONTRACT.md world frame), the lock that engages on a square arrival with enough speed,
//! and the lock holding the chair until it reverses off a platform at the ground.

use super::lift::SimLift;
use crate::calib::DockTolerance;
use crate::engine::links::LiftPosition;
use crate::geometry::Pose;

/// The dock lock engages only if the chair arrives at least this fast (the plough needs
/// momentum), m/s.
pub const LOCK_MIN_SPEED_MPS: f64 = 0.1;

/// Whether the lock holds the chair where it is this period, driving at `speed_mps`. Reversing
/// on a platform at the ground pulls the plough out: the lock releases and the chair moves.
pub fn held_by_lock(lift: &mut SimLift, speed_mps: f64) -> bool {
    let reversing = speed_mps < 0.0;
    let at_ground = lift.status().position == LiftPosition::AtGround;
    if lift.lock_engaged && !(reversing && at_ground) {
        return true;
    }
    lift.lock_engaged = false;
    false
}

/// Where a chair that reached x >= 0 at `speed_mps` stops: on the end stop, with the lock engaged
/// if it arrived square (within `tolerance`), fast enough, and the platform is at the ground.
pub fn contact(
    arriving: Pose,
    speed_mps: f64,
    lift: &mut SimLift,
    tolerance: &DockTolerance,
) -> Pose {
    let square =
        arriving.y_m.abs() <= tolerance.y_m && arriving.theta_rad.abs() <= tolerance.theta_rad;
    let at_ground = lift.status().position == LiftPosition::AtGround;
    if square && at_ground && speed_mps >= LOCK_MIN_SPEED_MPS {
        lift.lock_engaged = true;
    }
    Pose {
        x_m: 0.0,
        ..arriving
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TOLERANCE: DockTolerance = DockTolerance {
        y_m: 0.02,
        theta_rad: 0.035,
    };

    #[test]
    fn a_square_fast_arrival_engages_the_lock_on_the_end_stop() {
        let mut lift = SimLift::at_ground();
        let stopped = contact(Pose::new(0.03, 0.01, 0.0), 0.3, &mut lift, &TOLERANCE);
        assert_eq!(stopped.x_m, 0.0);
        assert!(lift.lock_engaged);
    }

    #[test]
    fn a_skewed_or_slow_arrival_does_not_lock() {
        let mut lift = SimLift::at_ground();
        contact(Pose::new(0.0, 0.05, 0.0), 0.3, &mut lift, &TOLERANCE);
        contact(Pose::new(0.0, 0.0, 0.0), 0.05, &mut lift, &TOLERANCE);
        assert!(!lift.lock_engaged);
    }

    #[test]
    fn the_lock_holds_until_the_chair_reverses_at_the_ground() {
        let mut lift = SimLift::at_ground();
        lift.lock_engaged = true;
        assert!(held_by_lock(&mut lift, 0.2), "forward: held");
        assert!(!held_by_lock(&mut lift, -0.2), "reversing: released");
        assert!(!lift.lock_engaged);
    }
}
