//! The engine's side of the exposure loop (`camera::exposure`): after each frame's vision, the
//! light where the fiducials are (tracked) or are searched (localising) sets the next frame's
//! exposure and gain, which the frame source is asked to take.

use super::core::Engine;
use crate::camera::exposure::CameraSettings;
use crate::diagnose::metrics::{Region, light_in};
use crate::vision::search::WorldRect;
use image::GrayImage;

impl Engine {
    /// Steps the exposure loop on `image`, measured in `windows` (those the vision read), and
    /// gives the camera the result; returns what the camera was set to.
    pub(super) fn steer_exposure(
        &mut self,
        image: &GrayImage,
        windows: &[WorldRect],
    ) -> Option<CameraSettings> {
        let control = self.exposure.as_mut()?;
        let camera = &self.tracker.vision().views().camera;
        let plane_z_m = self.tracker.vision().site().fiducial_height_m;
        let regions: Vec<Region> = windows
            .iter()
            .filter_map(|w| Region::seeing(camera, w, plane_z_m))
            .collect();
        if regions.is_empty() {
            // Nothing of the windows in view: no measure to act on.
            return self.camera_settings;
        }
        let next = control.step(light_in(image, &regions));
        self.outside.source.set_camera_settings(next)
    }
}
