//! Fiducial vision: template, NID matching, initial localisation and tracking
//! (PAPER_NOTES sections "Fiducial matching", "Initial localisation", "Tracking").
//!
//! [`Vision`] bundles the shared virtual views of a calibration with one user's scratch buffers;
//! [`track::Tracker`] runs it over a 15 Hz sequence.

pub mod composite;
pub mod compression;
pub mod localise;
pub mod nid;
pub mod not_found;
pub mod partial;
pub mod search;
pub mod template;
pub mod track;

use crate::calib::Calibration;
use compression::CompressionFloor;
use image::GrayImage;
pub use localise::{
    DetectConfig, FiducialObservation, Localisation, Localiser, NotFound, Outcome, SearchPrior,
};
use search::{CoarseScan, MatchViews, SearchScratch, ViewConfig};
use std::sync::Arc;
pub use track::{FrameReport, Mode, TrackConfig, Tracker};

/// Errors of the vision pipeline (not-found is an [`Outcome`], not an error).
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum VisionError {
    /// The frame's size differs from the calibrated camera's.
    #[error("frame is {got_width}x{got_height}, the calibration says {width}x{height}")]
    FrameSize {
        width: u32,
        height: u32,
        got_width: u32,
        got_height: u32,
    },
}

/// Localisation with its buffers: one per thread; the views are shared.
#[derive(Debug, Clone)]
pub struct Vision {
    views: Arc<MatchViews>,
    localiser: Localiser,
    scratch: SearchScratch,
    scan: CoarseScan,
}

impl Vision {
    /// Builds the views (tens of milliseconds) and the localiser of a calibration.
    pub fn new(calib: &Calibration) -> Self {
        let views = Arc::new(MatchViews::new(calib, ViewConfig::default()));
        Self::with_views(views, calib, DetectConfig::default())
    }

    /// Another user of already built views.
    pub fn with_views(views: Arc<MatchViews>, calib: &Calibration, config: DetectConfig) -> Self {
        Self {
            views,
            localiser: Localiser::new(&calib.site, config),
            scratch: SearchScratch::default(),
            scan: CoarseScan::default(),
        }
    }

    pub fn views(&self) -> &Arc<MatchViews> {
        &self.views
    }

    /// The site whose chair this vision looks for.
    pub fn site(&self) -> &crate::calib::SiteCalib {
        self.localiser.site()
    }

    /// The first window a search with `prior` scans.
    pub fn search_window(&self, prior: SearchPrior) -> search::WorldRect {
        self.localiser.search_window(prior)
    }

    /// Initial localisation of one still frame.
    pub fn locate(
        &mut self,
        frame: &GrayImage,
        prior: SearchPrior,
    ) -> Result<Outcome, VisionError> {
        self.check_frame(frame)?;
        let compression = self.compression_floor(frame);
        Ok(self.locate_checked(frame, &compression, prior))
    }

    /// The frame's JPEG compression floor at the localiser's steps, read when first asked.
    fn compression_floor<'a>(&self, frame: &'a GrayImage) -> CompressionFloor<'a> {
        CompressionFloor::new(frame, self.localiser.config().min_compression_steps)
    }

    fn locate_checked(
        &mut self,
        frame: &GrayImage,
        compression: &CompressionFloor,
        prior: SearchPrior,
    ) -> Outcome {
        self.localiser.locate(
            &self.views,
            (frame, compression),
            prior,
            &mut self.scratch,
            &mut self.scan,
        )
    }

    fn check_frame(&self, frame: &GrayImage) -> Result<(), VisionError> {
        let (width, height) = (self.views.camera.width_px, self.views.camera.height_px);
        if frame.width() != width || frame.height() != height {
            return Err(VisionError::FrameSize {
                width,
                height,
                got_width: frame.width(),
                got_height: frame.height(),
            });
        }
        Ok(())
    }
}
