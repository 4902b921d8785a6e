//! What is new in a frame: nothing, when the source delivers the frame it delivered last (the
//! same time stamp: a dropped frame seen from a synchronous source), and the engine must not
//! steer by it again; or only its time stamp, when the picture repeats.
//!
//! The frozen-camera watchdog: a live sensor's noise makes no two frames alike, so a picture
//! that repeats exactly, freshly time-stamped, comes from a stuck sensor or driver (or a camera
//! covered so that every pixel clips). The stale-frame watchdog cannot see it, and the tracker
//! would go on reporting the pose of the moment it froze while the chair moves: the engine
//! stops on the first repeat.
//!
//! The fingerprint is a sparse grid of pixels (one in [`GRID_STEP_PX`] each way): a few
//! thousand bytes a frame, microseconds to take, and within every search window the tracker
//! reads (they are wider than the grid's step), so a region-only capture is covered too.

use image::GrayImage;

/// Spacing of the fingerprint's pixels, both ways.
const GRID_STEP_PX: usize = 8;

/// What a frame brings that the last one did not.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameNews {
    /// A new picture.
    New,
    /// The frame delivered last, delivered again (its time stamp unchanged).
    SameFrame,
    /// A later time stamp on the same picture.
    SamePicture,
}

/// Remembers the last frame's time stamp and fingerprint.
#[derive(Debug, Clone, Default)]
pub struct FrozenWatch {
    previous: Vec<u8>,
    previous_timestamp_s: Option<f64>,
    scratch: Vec<u8>,
}

impl FrozenWatch {
    /// What `image`, exposed at `timestamp_s`, brings: its fingerprint against the previous
    /// frame's, unless it is the previous frame.
    pub fn news(&mut self, image: &GrayImage, timestamp_s: f64) -> FrameNews {
        if self.previous_timestamp_s == Some(timestamp_s) {
            return FrameNews::SameFrame;
        }
        self.previous_timestamp_s = Some(timestamp_s);
        self.scratch.clear();
        let width = image.width() as usize;
        let pixels = image.as_raw();
        for row in (GRID_STEP_PX / 2..image.height() as usize).step_by(GRID_STEP_PX) {
            let line = &pixels[row * width..(row + 1) * width];
            self.scratch
                .extend(line.iter().skip(GRID_STEP_PX / 2).step_by(GRID_STEP_PX));
        }
        let repeated = !self.previous.is_empty() && self.previous == self.scratch;
        std::mem::swap(&mut self.previous, &mut self.scratch);
        if repeated {
            FrameNews::SamePicture
        } else {
            FrameNews::New
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_repeated_picture_is_caught_and_a_changed_pixel_on_the_grid_is_not() {
        let mut watch = FrozenWatch::default();
        let mut image = GrayImage::from_fn(64, 48, |x, y| image::Luma([(x * 3 + y) as u8]));
        assert_eq!(
            watch.news(&image, 0.0),
            FrameNews::New,
            "the first has nothing to repeat"
        );
        assert_eq!(watch.news(&image, 0.1), FrameNews::SamePicture);
        image.put_pixel(12, 20, image::Luma([255]));
        assert_eq!(watch.news(&image, 0.2), FrameNews::New);
        assert_eq!(watch.news(&image, 0.3), FrameNews::SamePicture);
    }

    #[test]
    fn the_same_frame_delivered_again_is_no_news_but_not_a_frozen_picture() {
        let mut watch = FrozenWatch::default();
        let image = GrayImage::from_fn(64, 48, |x, y| image::Luma([(x + y) as u8]));
        assert_eq!(watch.news(&image, 1.0), FrameNews::New);
        assert_eq!(watch.news(&image, 1.0), FrameNews::SameFrame);
        assert_eq!(watch.news(&image, 1.1), FrameNews::SamePicture);
    }
}
