//! A recording as a frame source (`atrs app --replay FILE`): the recorded frames, in order, one
//! per frame of the source it wraps, which keeps the time (the simulated site's world advances
//! a period per frame, and the engine's watchdogs see the frames on time).

use super::RecordedFrame;
use crate::engine::Outside;
use crate::engine::links::{Frame, FrameSource, LinkError};
use crate::vision::search::WorldRect;
use std::sync::Arc;

/// Recorded frames in place of `inner`'s pictures.
pub struct ReplaySource {
    inner: Box<dyn FrameSource>,
    frames: std::vec::IntoIter<RecordedFrame>,
}

impl ReplaySource {
    pub fn new(inner: Box<dyn FrameSource>, frames: Vec<RecordedFrame>) -> Self {
        Self {
            inner,
            frames: frames.into_iter(),
        }
    }
}

impl FrameSource for ReplaySource {
    /// The next recorded frame, stamped with the time `inner` delivers its own at; the end of
    /// the recording ends the capture.
    fn next_frame(&mut self) -> Result<Frame, LinkError> {
        let timestamp_s = self.inner.next_frame()?.timestamp_s;
        let recorded = self.frames.next().ok_or(LinkError::CaptureEnded)?;
        Ok(Frame {
            image: Arc::new(recorded.image),
            timestamp_s,
        })
    }

    fn regions_of_interest(&mut self, regions: Option<&[WorldRect]>) {
        self.inner.regions_of_interest(regions);
    }
}

/// Puts the recorded frames in place of `outside`'s camera pictures.
pub fn replay_into(outside: &mut Outside, frames: Vec<RecordedFrame>) {
    let live = std::mem::replace(&mut outside.source, Box::new(Ended));
    outside.source = Box::new(ReplaySource::new(live, frames));
}

/// A source with nothing left (held only while the live one is moved).
struct Ended;

impl FrameSource for Ended {
    fn next_frame(&mut self) -> Result<Frame, LinkError> {
        Err(LinkError::CaptureEnded)
    }
}
