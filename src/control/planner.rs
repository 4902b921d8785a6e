//! The recovery's planner: a short S-curve onto the docking line that the chair can drive within
//! its limits, forwards or (when there is no room ahead) backwards.
//!
//! A plan is an arc from the chair's heading `theta0` to a crossing heading `psi`, a straight
//! line at `psi`, and an arc from `psi` back to heading 0 that ends on the axis (y = 0). Both arcs
//! have the radius `r`; with the segment formulas of [`super::path`] the line's length closes the
//! lateral gap, `L = -(y0 + dy1 + dy2) / (d sin psi) >= 0`. An arc of radius `r` is driven at
//! `v = min(v_max, omega_max r)`, at the turn-rate limit (a correction that needs more turn slows
//! the chair instead, [`super::path::Segment::follow`]), so a tight arc is a slow one: the planner
//! weighs that against the room it saves. It chooses, over a grid
//! of radii and crossing headings, the plan that docks soonest (the plan's time plus the straight
//! run from where it joins the axis), subject to: joining the axis by a given x (the platform
//! edge), and, backwards, not backing beyond the room behind the handoff site. From the joining
//! point the plan runs along the axis up to that x, so that the curve's own follower, not the
//! softer docking follower, settles the chair on the line. When no plan fits, the caller falls
//! back to turning on the spot.

use super::kinematics::ChairLimits;
use super::path::Segment;
use crate::geometry::{Pose, wrap_angle};
use std::f64::consts::FRAC_PI_2;

/// Radii of the arcs tried, metres (at 0.25 rad/s the tightest is driven at 0.06 m/s).
const RADII_M: [f64; 7] = [0.3, 0.4, 0.55, 0.7, 0.9, 1.2, 1.5];
/// Crossing headings tried: every `PSI_STEP_DEG` up to `PSI_MAX_DEG` either side of the axis.
const PSI_STEP_DEG: f64 = 2.0;
const PSI_MAX_DEG: f64 = 80.0;
/// A backwards plan must then stop and drive forwards: the cost of that, seconds.
const REVERSAL_PENALTY_S: f64 = 1.0;

/// Where a plan may go.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanBounds {
    /// A plan must join the axis at or before this world x, and then follows the axis up to it,
    /// metres.
    pub join_before_x_m: f64,
    /// No part of a plan may lie behind this world x, metres.
    pub room_behind_x_m: f64,
    /// Nor further from the axis than this, metres.
    pub max_lateral_m: f64,
    pub limits: ChairLimits,
}

/// A planned recovery: up to four segments (the S-curve, then the axis up to the joining limit),
/// and the time until docked it was chosen for.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    pub segments: Vec<Segment>,
    /// Plan time plus the straight run from the joining point to x = 0, seconds.
    pub time_to_dock_s: f64,
}

impl Plan {
    /// Poses along the plan about every `step_m` metres, from its start to its end.
    pub fn sampled(&self, step_m: f64) -> Vec<Pose> {
        let mut poses: Vec<Pose> = self.segments.first().map(|s| s.start).into_iter().collect();
        for segment in &self.segments {
            let pieces = (segment.length_m / step_m).ceil().max(1.0);
            poses.extend(
                (1..=pieces as usize)
                    .map(|i| segment.pose_at(segment.length_m * i as f64 / pieces)),
            );
        }
        poses
    }

    /// Where the plan ends, on the axis.
    pub fn join(&self) -> Option<Pose> {
        self.segments.last().map(Segment::end)
    }
}

/// The quickest plan from `start` (of either direction, or of `only_direction`), if any fits.
pub fn plan(start: &Pose, bounds: &PlanBounds, only_direction: Option<f64>) -> Option<Plan> {
    let directions = only_direction.map_or(vec![1.0, -1.0], |d| vec![d]);
    let psi_steps = (PSI_MAX_DEG / PSI_STEP_DEG) as i32;
    let mut best: Option<SCurve> = None;
    for &direction in &directions {
        for &radius_m in &RADII_M {
            for step in (-psi_steps..=psi_steps).filter(|s| *s != 0) {
                let psi_rad = (f64::from(step) * PSI_STEP_DEG).to_radians();
                let Some(candidate) = s_curve(start, direction, radius_m, psi_rad, bounds) else {
                    continue;
                };
                if best
                    .as_ref()
                    .is_none_or(|b| candidate.time_to_dock_s < b.time_to_dock_s)
                {
                    best = Some(candidate);
                }
            }
        }
    }
    best.map(|curve| curve.into_plan(bounds))
}

/// A candidate S-curve (arc, line, arc), kept without allocating while the grid is searched.
#[derive(Debug, Clone, Copy)]
struct SCurve {
    segments: [Segment; 3],
    join: Pose,
    time_to_dock_s: f64,
}

impl SCurve {
    /// The plan: the curve's non-empty segments, then the axis up to the joining limit.
    fn into_plan(self, bounds: &PlanBounds) -> Plan {
        let along_line = Segment {
            start: Pose::new(self.join.x_m, 0.0, 0.0),
            direction: 1.0,
            curvature_per_m: 0.0,
            length_m: bounds.join_before_x_m - self.join.x_m,
            speed_mps: bounds.limits.max_speed_mps,
        };
        Plan {
            segments: self
                .segments
                .into_iter()
                .chain(std::iter::once(along_line))
                .filter(|s| s.length_m > 0.0)
                .collect(),
            time_to_dock_s: self.time_to_dock_s,
        }
    }
}

/// The arc-line-arc curve with crossing heading `psi_rad`, or `None` if it does not fit.
fn s_curve(
    start: &Pose,
    direction: f64,
    radius_m: f64,
    psi_rad: f64,
    bounds: &PlanBounds,
) -> Option<SCurve> {
    let limits = &bounds.limits;
    let arc_speed_mps = (limits.max_turn_rate_radps * radius_m).min(limits.max_speed_mps);
    let first = arc(*start, direction, radius_m, psi_rad, arc_speed_mps);
    let after_first = first.end();
    let second_alone = arc(
        Pose::new(0.0, 0.0, psi_rad),
        direction,
        radius_m,
        0.0,
        arc_speed_mps,
    );
    let second_dy = second_alone.end().y_m;
    let line_length_m = -(after_first.y_m + second_dy) / (direction * psi_rad.sin());
    if !line_length_m.is_finite() || line_length_m < 0.0 {
        return None;
    }
    let line = Segment {
        start: after_first,
        direction,
        curvature_per_m: 0.0,
        length_m: line_length_m,
        speed_mps: limits.max_speed_mps,
    };
    let second = Segment {
        start: line.end(),
        ..second_alone
    };
    let join = second.end();
    let segments = [first, line, second];
    if !fits(&segments, &join, bounds) {
        return None;
    }
    let plan_time_s: f64 = segments.iter().map(Segment::duration_s).sum();
    let run_time_s = -join.x_m / limits.max_speed_mps;
    let reversal_s = if direction < 0.0 {
        REVERSAL_PENALTY_S
    } else {
        0.0
    };
    Some(SCurve {
        segments,
        join,
        time_to_dock_s: plan_time_s + run_time_s + reversal_s,
    })
}

/// The arc of radius `radius_m` from `start` to heading `to_rad`, turning the short way.
fn arc(start: Pose, direction: f64, radius_m: f64, to_rad: f64, speed_mps: f64) -> Segment {
    let turn_rad = wrap_angle(to_rad - start.theta_rad);
    Segment {
        start,
        direction,
        curvature_per_m: turn_rad.signum() / radius_m,
        length_m: turn_rad.abs() * radius_m,
        speed_mps,
    }
}

/// Within the bounds: joins early enough, and every segment inside the room allowed.
fn fits(segments: &[Segment], join: &Pose, bounds: &PlanBounds) -> bool {
    join.x_m <= bounds.join_before_x_m
        && segments.iter().all(|segment| {
            extreme_points(segment).all(|p| {
                p.x_m >= bounds.room_behind_x_m
                    && p.x_m <= bounds.join_before_x_m
                    && p.y_m.abs() <= bounds.max_lateral_m
            })
        })
}

/// The poses where a segment can reach its furthest in x or y: its ends, and on an arc every
/// point where the heading crosses a multiple of 90 deg (`dx/ds = d cos(theta)`,
/// `dy/ds = d sin(theta)` vanish there).
fn extreme_points(segment: &Segment) -> impl Iterator<Item = Pose> + '_ {
    let k = segment.curvature_per_m;
    let (from, to) = {
        let start = segment.start.theta_rad;
        let end = start + k * segment.length_m;
        (start.min(end), start.max(end))
    };
    let quarter = FRAC_PI_2;
    let first = (from / quarter).ceil() as i64;
    let last = if k == 0.0 {
        first - 1
    } else {
        (to / quarter).floor() as i64
    };
    let crossings = (first..=last)
        .map(move |n| segment.pose_at((n as f64 * quarter - segment.start.theta_rad) / k));
    [segment.start, segment.end()].into_iter().chain(crossings)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bounds() -> PlanBounds {
        PlanBounds {
            join_before_x_m: -0.85,
            room_behind_x_m: -2.6,
            max_lateral_m: 1.0,
            limits: ChairLimits::default(),
        }
    }

    #[test]
    fn a_plan_ends_on_the_axis_facing_along_it_before_the_joining_limit() {
        for start in [
            Pose::new(-1.8, 0.2, 0.0),
            Pose::new(-2.3, -0.5, 0.1),
            Pose::new(-1.3, 0.5, -0.2),
            Pose::new(-1.8, 0.3, 1.05),
        ] {
            let plan = plan(&start, &bounds(), None).expect("a plan");
            let join = plan.join().expect("segments");
            assert!(
                join.y_m.abs() < 1e-9 && wrap_angle(join.theta_rad).abs() < 1e-9,
                "{start:?}: {join:?}"
            );
            assert!(join.x_m <= -0.85, "{start:?}: {join:?}");
            let sampled = plan.sampled(0.05);
            assert_eq!(sampled.first(), Some(&start));
            assert_eq!(sampled.last(), Some(&join));
            for pair in plan.segments.windows(2) {
                let (end, next) = (pair[0].end(), pair[1].start);
                assert!((end.x_m - next.x_m).abs() < 1e-9 && (end.y_m - next.y_m).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn a_start_with_no_room_ahead_backs_onto_the_axis() {
        let plan = plan(&Pose::new(-1.3, 0.5, 0.0), &bounds(), None).expect("a plan");
        assert_eq!(plan.segments[0].direction, -1.0, "{plan:?}");
    }

    #[test]
    fn a_start_near_the_axis_curves_forwards() {
        let plan = plan(&Pose::new(-2.0, 0.2, 0.0), &bounds(), None).expect("a plan");
        assert_eq!(plan.segments[0].direction, 1.0, "{plan:?}");
        let straight_s = 2.0 / 0.3;
        assert!(plan.time_to_dock_s < 1.3 * straight_s, "{plan:?}");
    }

    proptest::proptest! {
        #[test]
        fn a_plan_never_leaves_the_limits_or_the_room_it_was_given(
            x_m in -2.6f64..-1.0,
            y_m in -0.9f64..0.9,
            theta_rad in -1.6f64..1.6,
        ) {
            let bounds = bounds();
            let start = Pose::new(x_m, y_m, theta_rad);
            if let Some(plan) = plan(&start, &bounds, None) {
                let limits = &bounds.limits;
                for segment in &plan.segments {
                    let command = segment.nominal_command();
                    proptest::prop_assert!(command.speed_mps.abs() <= limits.max_speed_mps + 1e-12);
                    proptest::prop_assert!(
                        command.turn_rate_radps.abs() <= limits.max_turn_rate_radps + 1e-12
                    );
                    for i in 1..=20 {
                        let p = segment.pose_at(segment.length_m * f64::from(i) / 20.0);
                        proptest::prop_assert!(
                            p.x_m >= bounds.room_behind_x_m - 1e-9
                                && p.x_m <= bounds.join_before_x_m + 1e-9
                                && p.y_m.abs() <= bounds.max_lateral_m + 1e-9,
                            "{:?} leaves the room at {:?}", segment, p
                        );
                    }
                }
                let join = plan.join().expect("a plan has segments");
                proptest::prop_assert!(join.y_m.abs() < 1e-9 && wrap_angle(join.theta_rad).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn no_plan_fits_a_chair_facing_away_with_no_room() {
        let tight = PlanBounds {
            room_behind_x_m: -1.5,
            ..bounds()
        };
        assert!(plan(&Pose::new(-1.4, 0.5, 3.0), &tight, None).is_none());
    }
}
