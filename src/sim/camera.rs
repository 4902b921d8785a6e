//! The simulated camera: renders the chair where the site says it is, at the site's light,
//! with per-frame sensor noise, either whole frames (the app shows them) or only the regions of
//! the fiducial plane the tracker will read next (headless runs, several times faster).

use super::bump::CameraBump;
use super::render::{Motion, Occluder, PixelRect, Renderer, Scene};
use crate::calib::Calibration;
use crate::camera::exposure::{CameraSettings, NOMINAL_EXPOSURE_S};
use crate::control::Command;
use crate::engine::links::LinkError;
use crate::geometry::Pose;
use crate::vision::search::WorldRect;
use image::GrayImage;
use std::sync::Arc;

/// How one frame is exposed: the site's light, the camera's settings, and the chair's motion
/// meanwhile (it smears the print over a long exposure).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shot {
    pub lux_klux: f64,
    pub settings: CameraSettings,
    /// The chair's speed and turn rate during the exposure.
    pub chair_motion: Command,
    /// Something over part of a print (a bag on the armrest), if anything.
    pub occluder: Option<Occluder>,
}

impl Shot {
    /// `lux_klux` at the nominal settings, the chair still.
    pub fn still(lux_klux: f64) -> Self {
        Self {
            lux_klux,
            settings: CameraSettings::NOMINAL,
            chair_motion: Command::STOP,
            occluder: None,
        }
    }
}

/// The chair's motion from `before` to `after` in `dt_s`: its speed along its heading and
/// its turn rate (a chair pushing against the end stop, commanded but held, does not move and
/// so does not smear).
pub fn motion_between(before: Pose, after: Pose, dt_s: f64) -> Command {
    if dt_s <= 0.0 {
        return Command::STOP;
    }
    let (dx, dy) = (after.x_m - before.x_m, after.y_m - before.y_m);
    let heading = (before.theta_rad + after.theta_rad) / 2.0;
    let along_m = dx * heading.cos() + dy * heading.sin();
    let turned_rad = crate::geometry::wrap_angle(after.theta_rad - before.theta_rad);
    Command::new(along_m / dt_s, turned_rad / dt_s)
}

/// Multiplier that spreads frame numbers of different seeds apart in the noise seed.
const SEED_STRIDE: u64 = 1_000_003;

/// A rendered camera.
pub struct SimulatedCamera {
    renderer: Arc<Renderer>,
    /// Height of the fiducial plane the regions of interest lie in, metres.
    plane_z_m: f64,
    seed: u64,
    full_frames: bool,
    /// The bump the renderer's camera has, against the calibration.
    bump: CameraBump,
}

impl SimulatedCamera {
    pub fn new(renderer: Arc<Renderer>, plane_z_m: f64, seed: u64, full_frames: bool) -> Self {
        Self {
            renderer,
            plane_z_m,
            seed,
            full_frames,
            bump: CameraBump::default(),
        }
    }

    pub fn bump(&self) -> CameraBump {
        self.bump
    }

    /// Renders through `calib`'s camera knocked by `bump` from now on (the site's static
    /// image is cast again, a fraction of a second, only when the bump changes).
    pub fn follow_bump(&mut self, bump: CameraBump, calib: &Calibration) {
        if bump == self.bump {
            return;
        }
        let bumped = Calibration {
            camera: bump.applied_to(&calib.camera),
            ..calib.clone()
        };
        self.renderer = Arc::new(Renderer::new(&bumped));
        self.bump = bump;
    }

    /// Frame number `frame` with the chair at `chair_in_world` (at the end of the exposure),
    /// reading only `regions` (world rectangles on the fiducial plane) when whole frames are not
    /// wanted.
    pub fn capture(
        &self,
        chair_in_world: Pose,
        shot: Shot,
        frame: u64,
        regions: Option<&[WorldRect]>,
    ) -> Result<GrayImage, LinkError> {
        let noise_seed = self.seed.wrapping_mul(SEED_STRIDE).wrapping_add(frame);
        let moving = shot.chair_motion != Command::STOP;
        let scene = Scene {
            exposure_scale: shot.settings.exposure_s / NOMINAL_EXPOSURE_S,
            gain: shot.settings.gain,
            motion: moving.then_some(Motion {
                speed_mps: shot.chair_motion.speed_mps,
                turn_rate_radps: shot.chair_motion.turn_rate_radps,
                exposure_s: shot.settings.exposure_s,
            }),
            occluder: shot.occluder,
            ..Scene::chair_at(chair_in_world, shot.lux_klux, noise_seed)
        };
        let rendered = match self.pixel_regions(regions) {
            Some(rects) if !rects.is_empty() => self.renderer.render_within(&scene, &rects),
            _ => self.renderer.render(&scene),
        };
        rendered.map_err(|e| LinkError::Camera {
            device: "the simulated camera".into(),
            detail: e.to_string(),
        })
    }

    fn pixel_regions(&self, regions: Option<&[WorldRect]>) -> Option<Vec<PixelRect>> {
        let regions = regions.filter(|_| !self.full_frames)?;
        Some(
            regions
                .iter()
                .filter_map(|r| {
                    self.renderer
                        .footprint_of(r.min_xy_m, r.max_xy_m, self.plane_z_m)
                })
                .collect(),
        )
    }
}
