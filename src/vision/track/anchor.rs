//! The heading a partly covered fiducial's pose is held to. Half a print at the handoff is a
//! few camera pixels, and a cover's own corner matches it about as well: a match that followed
//! a sliding cover from frame to frame would turn the pose (measured: 3.5 degrees over 7
//! frames). So while one print is covered, the chair's heading must stay near what the frames
//! with both prints whole said it would be: their last heading, carried on at the turn rate
//! they measured. A chair turning steadily through a cover is then followed; a pose dragged
//! off that course by a cover's edge is refused.

use crate::geometry::wrap_angle;
use std::collections::VecDeque;

/// The turn rate is measured over at most this many frames of whole pairs: long enough that a
/// heading's noise (a few hundredths of a degree) hardly moves the rate, short enough to follow
/// the controller's changes of turn.
pub const RATE_BASELINE_MAX_FRAMES: u64 = 8;
/// Below this span of whole-pair frames the rate is not trusted and the anchor holds the last
/// heading: over one frame the noise of two headings is the rate's own size at slow turns.
pub const RATE_BASELINE_MIN_FRAMES: u64 = 4;

/// Recent headings measured with both fiducials whole, and the rate they turn at.
#[derive(Debug, Clone, Default)]
pub struct HeadingAnchor {
    /// (frame number, heading) of whole-pair frames, oldest first, spanning at most
    /// [`RATE_BASELINE_MAX_FRAMES`].
    whole_rad: VecDeque<(u64, f64)>,
}

impl HeadingAnchor {
    /// Adds frame `frame`'s heading, measured with both prints whole.
    pub fn record_whole(&mut self, frame: u64, heading_rad: f64) {
        self.whole_rad.push_back((frame, heading_rad));
        while self
            .whole_rad
            .front()
            .is_some_and(|&(first, _)| frame.saturating_sub(first) > RATE_BASELINE_MAX_FRAMES)
        {
            self.whole_rad.pop_front();
        }
    }

    /// Forgets everything: the next covered frame has nothing to be held to.
    pub fn clear(&mut self) {
        self.whole_rad.clear();
    }

    /// Forgets the turn rate but keeps the last heading (a frame was missed, so frame numbers
    /// no longer count time).
    pub fn forget_rate(&mut self) {
        while self.whole_rad.len() > 1 {
            self.whole_rad.pop_front();
        }
    }

    /// The heading expected at `frame`: `theta_last + omega (frame - frame_last)`, with `omega`
    /// the mean turn per frame over the recorded span, or 0 over less than
    /// [`RATE_BASELINE_MIN_FRAMES`].
    pub fn heading_at(&self, frame: u64) -> Option<f64> {
        let &(last_frame, last_rad) = self.whole_rad.back()?;
        let &(first_frame, first_rad) = self.whole_rad.front()?;
        let span_frames = last_frame - first_frame;
        let rate_rad_per_frame = if span_frames >= RATE_BASELINE_MIN_FRAMES {
            wrap_angle(last_rad - first_rad) / span_frames as f64
        } else {
            0.0
        };
        let ahead_frames = frame.saturating_sub(last_frame) as f64;
        Some(wrap_angle(last_rad + rate_rad_per_frame * ahead_frames))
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
    fn forgetting_the_rate_keeps_the_last_heading() {
        let mut anchor = anchor_of(&(0..6).map(|k| (k, 0.01 * k as f64)).collect::<Vec<_>>());
        anchor.forget_rate();
        assert_eq!(anchor.heading_at(9), Some(0.05));
    }
}
