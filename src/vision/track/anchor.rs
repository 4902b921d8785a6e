//! The heading a partly covered fiducial's pose is held to. Half a print at the handoff is a
//! few camera pixels, and a cover's own corner matches it about as well: a match that followed
//! a sliding cover from frame to frame would turn the pose (measured: 3.5 degrees over 7
//! frames). So while one print is covered, the chair's heading must stay near what the frames
//! with both prints whole said it would be: their last heading, turned since by the turns
//! commanded to the chair (when the engine tells them) or else carried on at the turn rate
//! they measured. A chair steered through a cover is then followed; a pose dragged off that
//! course by a cover's edge is refused.

use crate::geometry::wrap_angle;
use std::collections::VecDeque;

/// Without commanded turns, the turn rate is measured over at most this many frames of whole
/// pairs: long enough that a heading's noise (a few hundredths of a degree) hardly moves the
/// rate, short enough to follow a change of turn.
pub const RATE_BASELINE_MAX_FRAMES: u64 = 8;
/// Below this span of whole-pair frames the rate is not trusted and the anchor holds the last
/// heading: over one frame the noise of two headings is the rate's own size at slow turns.
pub const RATE_BASELINE_MIN_FRAMES: u64 = 4;
/// After this many frames (20 s) without a whole pair the anchor expects nothing: what the
/// chair really turned and what it was told drift apart, and its memory stays bounded.
pub const MAX_AGE_FRAMES: u64 = 300;

/// Each covered pose pulls the expected heading this share of the way towards itself: what the
/// chair really turns and what it was told drift apart (measured in covered dockings, paper
/// actuation noise: 1 degree over 5 s, 0.01 degrees a frame, followed within 0.1 degree), while
/// a pose dragged by a sliding cover (0.5 degrees a frame) runs 5 degrees ahead of it.
pub const COVERED_PULL: f64 = 0.1;
/// The covered poses may pull the expected heading at most this far in all: however slowly a
/// cover drags, the pose stays within this plus the covered tolerance of the whole pairs'
/// course.
pub const MAX_COVERED_PULL_RAD: f64 = 0.0175;
/// And beyond it, this share of the turn commanded since the last whole pair: what a chair
/// turns differs from what it is told by a share of the turn (wheel slip, a softer tyre; the
/// simulated chair's actuation noise is 5 % a period), so a long covered stretch through turns
/// drifts off the whole pairs' course. Measured in a covered docking that turned 1.07 rad under
/// cover: the covered poses, within 0.1 degree of the truth, ended 2.0 degrees off the course.
pub const COMMANDED_TURN_UNCERTAINTY: f64 = 0.03;

/// Recent headings measured with both fiducials whole, the rate they turn at, and the turns
/// commanded since.
#[derive(Debug, Clone, Default)]
pub struct HeadingAnchor {
    /// (frame number, heading) of whole-pair frames, oldest first, spanning at most
    /// [`RATE_BASELINE_MAX_FRAMES`].
    whole_rad: VecDeque<(u64, f64)>,
    /// (frame number, turn commanded over the period that ended with that frame), oldest first,
    /// from the first whole-pair frame on.
    commanded_rad: VecDeque<(u64, f64)>,
    /// How far the covered poses since the last whole pair have pulled the expected heading.
    covered_pull_rad: f64,
}

impl HeadingAnchor {
    /// Adds frame `frame`'s heading, measured with both prints whole.
    pub fn record_whole(&mut self, frame: u64, heading_rad: f64) {
        self.whole_rad.push_back((frame, heading_rad));
        self.covered_pull_rad = 0.0;
        while self
            .whole_rad
            .front()
            .is_some_and(|&(first, _)| frame.saturating_sub(first) > RATE_BASELINE_MAX_FRAMES)
        {
            self.whole_rad.pop_front();
        }
        self.prune_commanded();
    }

    /// Adds the turn the chair was commanded over the period ending with frame `frame`.
    pub fn record_commanded(&mut self, frame: u64, turn_rad: f64) {
        self.commanded_rad.push_back((frame, turn_rad));
        self.prune_commanded();
    }

    /// Lets frame `frame`'s accepted covered pose, heading `heading_rad`, pull the expected
    /// heading [`COVERED_PULL`] of the way towards it, up to [`Self::max_pull_rad`] in all.
    pub fn record_covered(&mut self, frame: u64, heading_rad: f64) {
        if let Some(expected_rad) = self.heading_at(frame) {
            let pulled_rad =
                self.covered_pull_rad + COVERED_PULL * wrap_angle(heading_rad - expected_rad);
            let bound_rad = self.max_pull_rad();
            self.covered_pull_rad = pulled_rad.clamp(-bound_rad, bound_rad);
        }
    }

    /// How far the covered poses may pull the expected heading: [`MAX_COVERED_PULL_RAD`] plus
    /// [`COMMANDED_TURN_UNCERTAINTY`] of `sum |c_k|` over the frames since the last whole pair.
    fn max_pull_rad(&self) -> f64 {
        let last_whole = self.whole_rad.back().map_or(0, |&(frame, _)| frame);
        let commanded_rad: f64 = self
            .commanded_rad
            .iter()
            .filter(|&&(at, _)| at > last_whole)
            .map(|&(_, turn_rad)| turn_rad.abs())
            .sum();
        MAX_COVERED_PULL_RAD + COMMANDED_TURN_UNCERTAINTY * commanded_rad
    }

    /// Forgets everything: the next covered frame has nothing to be held to.
    pub fn clear(&mut self) {
        self.whole_rad.clear();
        self.commanded_rad.clear();
        self.covered_pull_rad = 0.0;
    }

    /// Forgets the turn rate but keeps the last heading (a frame was missed, so frame numbers
    /// no longer count time).
    pub fn forget_rate(&mut self) {
        while self.whole_rad.len() > 1 {
            self.whole_rad.pop_front();
        }
        self.commanded_rad.clear();
    }

    /// The heading expected at `frame`, from the last whole-pair heading `theta_l` at frame `l`.
    /// When the engine tells the commanded turns: `theta_l + sum over k in (l, frame] of c_k`,
    /// with `c_k` the turn commanded over frame k's period. Else `theta_l + omega (frame - l)`,
    /// with `omega` the mean turn per frame over the whole pairs' span (0 over a span shorter
    /// than [`RATE_BASELINE_MIN_FRAMES`]). Plus the covered poses' pull
    /// ([`Self::record_covered`]).
    ///
    /// The measured rate is not added to the commands: over 8 frames it differs from their mean
    /// by the actuation noise of those frames (5 % a period averages to 2 %), and carried on,
    /// that difference is a constant drift. Measured in a covered docking: 0.02 degrees a frame
    /// left over from a fast turn, 1 degree off the chair 60 frames after the turn had ended.
    /// What the chair turns apart from its commands is left to the covered poses' pull.
    pub fn heading_at(&self, frame: u64) -> Option<f64> {
        let &(last_frame, last_rad) = self.whole_rad.back()?;
        if frame.saturating_sub(last_frame) > MAX_AGE_FRAMES {
            return None;
        }
        let turned_rad = if self.commanded_rad.is_empty() {
            self.measured_rate_rad_per_frame() * frame.saturating_sub(last_frame) as f64
        } else {
            self.commanded_rad
                .iter()
                .filter(|&&(at, _)| at > last_frame && at <= frame)
                .map(|&(_, turn_rad)| turn_rad)
                .sum()
        };
        Some(wrap_angle(last_rad + turned_rad + self.covered_pull_rad))
    }

    /// The mean turn per frame over the whole pairs' span; 0 over a span shorter than
    /// [`RATE_BASELINE_MIN_FRAMES`].
    fn measured_rate_rad_per_frame(&self) -> f64 {
        match (self.whole_rad.front(), self.whole_rad.back()) {
            (Some(&(first_frame, first_rad)), Some(&(last_frame, last_rad)))
                if last_frame - first_frame >= RATE_BASELINE_MIN_FRAMES =>
            {
                wrap_angle(last_rad - first_rad) / (last_frame - first_frame) as f64
            }
            _ => 0.0,
        }
    }

    /// Drops commanded turns from before the whole pairs' span, and those of more than
    /// [`MAX_AGE_FRAMES`] since the last whole pair.
    fn prune_commanded(&mut self) {
        let first_whole = self.whole_rad.front().map_or(u64::MAX, |&(frame, _)| frame);
        while self.commanded_rad.front().is_some_and(|&(frame, _)| {
            frame <= first_whole
                || self.commanded_rad.len() as u64 > RATE_BASELINE_MAX_FRAMES + MAX_AGE_FRAMES
        }) {
            self.commanded_rad.pop_front();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn anchor_of(headings: &[(u64, f64)]) -> HeadingAnchor {
        let mut anchor = HeadingAnchor::default();
        for &(frame, heading) in headings {
            anchor.record_whole(frame, heading);
        }
        anchor
    }

    #[test]
    fn an_empty_anchor_expects_nothing() {
        assert_eq!(HeadingAnchor::default().heading_at(3), None);
    }

    #[test]
    fn a_steady_turn_is_carried_on_past_the_last_whole_frame() {
        let anchor = anchor_of(&(0..6).map(|k| (k, 0.01 * k as f64)).collect::<Vec<_>>());
        let expected = anchor.heading_at(15).unwrap();
        assert!((expected - 0.15).abs() < 1e-12, "{expected}");
    }

    #[test]
    fn a_short_span_holds_the_last_heading() {
        let anchor = anchor_of(&[(0, 0.0), (1, 0.02), (2, 0.04)]);
        assert_eq!(anchor.heading_at(10), Some(0.04));
    }

    #[test]
    fn the_rate_is_measured_over_the_recent_frames_only() {
        // A straight drive, then a turn of 0.01 rad a frame for longer than the baseline.
        let mut headings: Vec<(u64, f64)> = (0..10).map(|k| (k, 0.0)).collect();
        headings.extend((10..20).map(|k| (k, 0.01 * (k - 9) as f64)));
        let anchor = anchor_of(&headings);
        let expected = anchor.heading_at(21).unwrap();
        assert!((expected - 0.12).abs() < 1e-12, "{expected}");
    }

    #[test]
    fn a_turn_through_the_half_turn_is_unwrapped() {
        let step = 0.01;
        let start = std::f64::consts::PI - 2.5 * step;
        let anchor = anchor_of(
            &(0..6)
                .map(|k| (k, wrap_angle(start + step * k as f64)))
                .collect::<Vec<_>>(),
        );
        let expected = anchor.heading_at(6).unwrap();
        assert!(
            wrap_angle(expected - (start + 6.0 * step)).abs() < 1e-9,
            "{expected}"
        );
    }

    #[test]
    fn a_change_of_commanded_turn_is_followed_from_the_last_whole_heading() {
        // Whole pairs turning 0.01 rad a frame as commanded; then the command drops to 0.
        let mut anchor = HeadingAnchor::default();
        for k in 0..6 {
            anchor.record_commanded(k, 0.01);
            anchor.record_whole(k, 0.01 * k as f64);
        }
        for k in 6..10 {
            anchor.record_commanded(k, 0.0);
        }
        let expected = anchor.heading_at(9).unwrap();
        assert!((expected - 0.05).abs() < 1e-12, "{expected}");
    }

    #[test]
    fn a_chair_that_turned_more_than_told_is_not_expected_to_keep_drifting() {
        // The whole pairs turned 5 % more than commanded (actuation noise); then the chair is
        // told to drive straight for 100 frames.
        let mut anchor = HeadingAnchor::default();
        for k in 0..=RATE_BASELINE_MAX_FRAMES {
            anchor.record_commanded(k, 0.01);
            anchor.record_whole(k, 0.0105 * k as f64);
        }
        let last_rad = 0.0105 * RATE_BASELINE_MAX_FRAMES as f64;
        let straight_from = RATE_BASELINE_MAX_FRAMES + 1;
        for k in straight_from..straight_from + 100 {
            anchor.record_commanded(k, 0.0);
        }
        let expected = anchor.heading_at(straight_from + 99).unwrap();
        assert!((expected - last_rad).abs() < 1e-12, "{expected}");
    }

    #[test]
    fn a_short_span_carries_the_heading_on_by_the_commanded_turns() {
        let mut anchor = anchor_of(&[(0, 0.0), (1, 0.0)]);
        for k in 2..5 {
            anchor.record_commanded(k, 0.02);
        }
        let expected = anchor.heading_at(4).unwrap();
        assert!((expected - 0.06).abs() < 1e-12, "{expected}");
    }

    #[test]
    fn an_anchor_too_old_expects_nothing() {
        let anchor = anchor_of(&[(0, 0.0)]);
        assert!(anchor.heading_at(MAX_AGE_FRAMES).is_some());
        assert_eq!(anchor.heading_at(MAX_AGE_FRAMES + 1), None);
    }

    #[test]
    fn the_commanded_turns_kept_are_bounded_however_long_the_cover() {
        let mut anchor = anchor_of(&[(0, 0.0)]);
        for k in 1..5_000 {
            anchor.record_commanded(k, 0.001);
        }
        assert!(anchor.commanded_rad.len() as u64 <= RATE_BASELINE_MAX_FRAMES + MAX_AGE_FRAMES);
    }

    #[test]
    fn covered_poses_pull_the_expected_heading_a_little_and_within_a_bound() {
        let mut anchor = anchor_of(&[(0, 0.0)]);
        anchor.record_covered(1, 0.01);
        let pulled = anchor.heading_at(2).unwrap();
        assert!((pulled - COVERED_PULL * 0.01).abs() < 1e-12, "{pulled}");
        for k in 2..200 {
            anchor.record_covered(k, 1.0);
        }
        assert!((anchor.heading_at(200).unwrap() - MAX_COVERED_PULL_RAD).abs() < 1e-12);
        anchor.record_whole(200, 0.0);
        assert_eq!(anchor.heading_at(201), Some(0.0));
    }

    #[test]
    fn the_turn_commanded_under_cover_lets_the_covered_poses_pull_further() {
        let mut anchor = anchor_of(&[(0, 0.0)]);
        // A radian commanded since the last whole pair, a hundredth a frame.
        for k in 1..=100 {
            anchor.record_commanded(k, 0.01);
        }
        let course_rad = anchor.heading_at(100).unwrap();
        assert!((course_rad - 1.0).abs() < 1e-9, "{course_rad}");
        for _ in 0..200 {
            anchor.record_covered(100, course_rad + 1.0);
        }
        let pulled_rad = anchor.heading_at(100).unwrap() - course_rad;
        let bound_rad = MAX_COVERED_PULL_RAD + COMMANDED_TURN_UNCERTAINTY * 1.0;
        assert!((pulled_rad - bound_rad).abs() < 1e-9, "{pulled_rad}");
    }

    #[test]
    fn forgetting_the_rate_keeps_the_last_heading() {
        let mut anchor = anchor_of(&(0..6).map(|k| (k, 0.01 * k as f64)).collect::<Vec<_>>());
        anchor.forget_rate();
        assert_eq!(anchor.heading_at(9), Some(0.05));
    }
}
