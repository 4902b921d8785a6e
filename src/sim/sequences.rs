//! Seeded scene generators shared by the benches, the tests and the studies: random handoff
//! poses and rendered 15 Hz docking approaches.

use crate::calib::SiteCalib;
use crate::geometry::Pose;
use crate::sim::render::Scene;
use rand::{Rng, SeedableRng, rngs::SmallRng};

/// The camera and control rate, Hz.
pub const FRAME_RATE_HZ: f64 = 15.0;
/// Daylight range of the studies, kilolux.
pub const DAYLIGHT_KLUX: [f64; 2] = [5.0, 95.0];
/// Approach speed of a rendered docking sequence, m/s (the paper's v).
pub const APPROACH_SPEED_MPS: f64 = 0.3;

/// `count` poses uniform in the site's handoff tolerance box, each with a light level uniform
/// in daylight.
pub fn random_handoff_poses(site: &SiteCalib, count: usize, seed: u64) -> Vec<(Pose, f64)> {
    let mut rng = SmallRng::seed_from_u64(seed);
    let [tx, ty, tt] = site.handoff_tolerance;
    let h = site.handoff_pose;
    (0..count)
        .map(|_| {
            let pose = Pose::new(
                h.x_m + rng.random_range(-tx..=tx),
                h.y_m + rng.random_range(-ty..=ty),
                h.theta_rad + rng.random_range(-tt..=tt),
            );
            (pose, rng.random_range(DAYLIGHT_KLUX[0]..=DAYLIGHT_KLUX[1]))
        })
        .collect()
}

/// A straight 15 Hz approach from the handoff pose towards the dock at [`APPROACH_SPEED_MPS`],
/// `frames` long, in constant light; each frame has its own noise seed.
pub fn docking_sequence(site: &SiteCalib, frames: usize, lux_klux: f64, seed: u64) -> Vec<Scene> {
    let step_m = APPROACH_SPEED_MPS / FRAME_RATE_HZ;
    let start = site.handoff_pose;
    (0..frames)
        .map(|k| {
            let x = (start.x_m + step_m * k as f64).min(0.0);
            Scene::chair_at(
                Pose::new(x, start.y_m, start.theta_rad),
                lux_klux,
                seed.wrapping_mul(1_000_003).wrapping_add(k as u64),
            )
        })
        .collect()
}
