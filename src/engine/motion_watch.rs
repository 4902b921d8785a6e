//! The motion-consistency watchdog: while the chair drives itself, the vision must see it move
//! as it is commanded to.
//!
//! A pose that is not the chair's (a print-like pattern on the ground or on a wall where the
//! fiducials would be, with the chair elsewhere or not in view) is perfectly still, and so is
//! the pose of a chair whose wheels are blocked or whose motors are disengaged. Every other
//! watchdog is content: the frames are fresh and change, the link answers, the pose is
//! confirmed. But the commands integrate to a travel the pose never shows. Over the last
//! [`WINDOW_S`] (judged from [`MIN_JUDGED_S`] on), the travel commanded
//! (`sum (|v| + ARM_M |omega|) dt`) is compared with the travel seen
//! (`|delta p| + ARM_M |delta theta|`); less than [`MIN_SEEN_FRACTION`] of it, once at least
//! [`MIN_COMMANDED_TRAVEL_M`] was commanded, stops the chair (`vision_sees_no_motion`).
//!
//! Half a second is several periods of the chair link's latency and the tracker's (one period
//! each), and the fraction is low, so a chair that obeys is not stopped (measured: no such stop
//! in the test suite, in 100 simulated dockings, in 1,000 faulted ones and in 3,200 over light,
//! noise and gains; README).

use crate::control::kinematics::Command;
use crate::geometry::{Pose, wrap_angle};
use std::collections::VecDeque;

/// The longest window over which commanded and seen travel are compared, seconds.
pub const WINDOW_S: f64 = 1.0;
/// The shortest window judged, seconds.
pub const MIN_JUDGED_S: f64 = 0.5;
/// Travel commanded over the window below which nothing is judged, metres.
pub const MIN_COMMANDED_TRAVEL_M: f64 = 0.06;
/// The share of the commanded travel the vision must see.
pub const MIN_SEEN_FRACTION: f64 = 0.25;
/// Turning is counted as the travel of a point this far from the chair's centre, metres (the
/// fiducials' distance from it, about).
pub const ARM_M: f64 = 0.3;

/// What the watchdog found: the chair commanded to travel `commanded_m` but seen to move
/// `seen_m` over the window.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NoMotionSeen {
    pub commanded_m: f64,
    pub seen_m: f64,
}

/// One period's record: when, the commanded travel up to then, the pose seen.
#[derive(Debug, Clone, Copy)]
struct Sample {
    time_s: f64,
    commanded_travel_m: f64,
    pose: Pose,
}

/// Commanded travel and seen poses over the last window.
#[derive(Debug, Clone, Default)]
pub struct MotionWatch {
    samples: VecDeque<Sample>,
    commanded_travel_m: f64,
    /// The command sent last and when: it acts until the next one.
    last_sent: Option<(f64, Command)>,
}

impl MotionWatch {
    /// Forgets everything: the chair is not driving itself, or a state began in which it is
    /// meant to stand or push (waiting for the lock at the end stop).
    pub fn reset(&mut self) {
        self.samples.clear();
        self.commanded_travel_m = 0.0;
        self.last_sent = None;
    }

    /// Records the command sent at `now_s` (the motion expected of it). When it reverses the
    /// chair's direction the window starts again: the seen travel is the net displacement, which
    /// a chair that backs up within the window brings back towards nothing (a recovery with a
    /// lagging chair: 0.06 m seen against 0.29 m of travel over a second, forwards then back).
    pub fn sent(&mut self, now_s: f64, command: Command) {
        let reverses = self
            .last_sent
            .is_some_and(|(_, last)| last.speed_mps * command.speed_mps < 0.0);
        if reverses {
            self.reset();
        }
        self.accumulate(now_s);
        self.last_sent = Some((now_s, command));
    }

    /// Takes this period's pose (none when the chair is not seen: the window restarts, since
    /// the supervisor holds a chair it does not see) and judges the window.
    pub fn seen(&mut self, now_s: f64, pose: Option<Pose>) -> Option<NoMotionSeen> {
        let Some(pose) = pose else {
            self.reset();
            return None;
        };
        self.accumulate(now_s);
        self.samples.push_back(Sample {
            time_s: now_s,
            commanded_travel_m: self.commanded_travel_m,
            pose,
        });
        while self
            .samples
            .get(1)
            .is_some_and(|next| now_s - next.time_s >= WINDOW_S)
        {
            self.samples.pop_front();
        }
        let oldest = self.samples.front()?;
        if now_s - oldest.time_s < MIN_JUDGED_S {
            return None;
        }
        let commanded_m = self.commanded_travel_m - oldest.commanded_travel_m;
        let seen_m = oldest.pose.distance_m(&pose)
            + ARM_M * wrap_angle(pose.theta_rad - oldest.pose.theta_rad).abs();
        (commanded_m >= MIN_COMMANDED_TRAVEL_M && seen_m < MIN_SEEN_FRACTION * commanded_m)
            .then_some(NoMotionSeen {
                commanded_m,
                seen_m,
            })
    }

    /// Adds the last command's travel up to `now_s`.
    fn accumulate(&mut self, now_s: f64) {
        if let Some((since_s, command)) = self.last_sent {
            let rate_mps = command.speed_mps.abs() + ARM_M * command.turn_rate_radps.abs();
            self.commanded_travel_m += rate_mps * (now_s - since_s).max(0.0);
            self.last_sent = Some((now_s, command));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const PERIOD_S: f64 = 1.0 / 15.0;

    /// Drives the watch for `seconds` at `command`, the seen pose advancing by `seen_speed_mps`
    /// along x; returns the first finding.
    fn drive(command: Command, seen_speed_mps: f64, seconds: f64) -> Option<NoMotionSeen> {
        let mut watch = MotionWatch::default();
        let steps = (seconds / PERIOD_S).round() as usize;
        (0..steps).find_map(|k| {
            let now_s = k as f64 * PERIOD_S;
            let pose = Pose::new(-1.8 + seen_speed_mps * now_s, 0.0, 0.0);
            let finding = watch.seen(now_s, Some(pose));
            watch.sent(now_s, command);
            finding
        })
    }

    #[test]
    fn a_chair_seen_moving_as_commanded_is_left_alone() {
        assert_eq!(drive(Command::new(0.2, 0.0), 0.2, 5.0), None);
    }

    #[test]
    fn a_chair_seen_moving_at_half_the_commanded_speed_is_left_alone() {
        assert_eq!(drive(Command::new(0.2, 0.0), 0.1, 5.0), None);
    }

    #[test]
    fn a_pose_that_stays_put_while_the_chair_is_driven_stops_it_within_the_window() {
        let finding = drive(Command::new(0.2, 0.0), 0.0, 5.0).expect("caught");
        assert!(finding.commanded_m >= MIN_COMMANDED_TRAVEL_M);
        assert!(finding.seen_m < 1e-9);
    }

    #[test]
    fn a_turn_on_the_spot_counts_as_motion_when_the_heading_follows() {
        let mut watch = MotionWatch::default();
        for k in 0..60 {
            let now_s = k as f64 * PERIOD_S;
            let pose = Pose::new(-1.8, 0.0, 0.4 * now_s);
            assert_eq!(watch.seen(now_s, Some(pose)), None, "period {k}");
            watch.sent(now_s, Command::new(0.0, 0.4));
        }
    }

    #[test]
    fn a_chair_seen_backing_up_as_commanded_after_going_forwards_is_left_alone() {
        let mut watch = MotionWatch::default();
        let mut x_m = -0.6;
        for k in 0..30 {
            let now_s = k as f64 * PERIOD_S;
            assert_eq!(
                watch.seen(now_s, Some(Pose::new(x_m, 0.0, 0.0))),
                None,
                "period {k}"
            );
            // Forwards for 0.5 s, then back at the same speed: the net displacement over a
            // second is nothing.
            let speed_mps = if k < 8 { 0.25 } else { -0.25 };
            watch.sent(now_s, Command::new(speed_mps, 0.0));
            x_m += speed_mps * PERIOD_S;
        }
    }

    #[test]
    fn a_pose_that_stays_put_through_a_reversal_is_still_caught() {
        let mut watch = MotionWatch::default();
        let still = Some(Pose::new(-0.6, 0.0, 0.0));
        let caught = (0..40).find_map(|k| {
            let now_s = k as f64 * PERIOD_S;
            let finding = watch.seen(now_s, still);
            watch.sent(now_s, Command::new(if k < 8 { 0.25 } else { -0.25 }, 0.0));
            finding
        });
        assert!(caught.is_some());
    }

    #[test]
    fn a_slow_creep_below_the_commanded_travel_floor_is_not_judged() {
        assert_eq!(drive(Command::new(0.03, 0.0), 0.0, 5.0), None);
    }

    #[test]
    fn losing_sight_of_the_chair_restarts_the_window() {
        let mut watch = MotionWatch::default();
        let still = Pose::new(-1.8, 0.0, 0.0);
        for k in 0..100 {
            let now_s = k as f64 * PERIOD_S;
            // Seen for 0.4 s at a time only: no window is ever long enough to judge.
            let pose = ((k / 6) % 2 == 0).then_some(still);
            assert_eq!(watch.seen(now_s, pose), None, "period {k}");
            watch.sent(now_s, Command::new(0.2, 0.0));
        }
    }
}
