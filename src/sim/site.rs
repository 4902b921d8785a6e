//! The simulated site behind the engine's traits: the rendered camera, the chair (unicycle with
//! actuation noise and its own command watchdog), the RF link (latency, loss, drop-out) and the
//! lift, all in one world that advances one camera period per captured frame.

use super::lift::SimLift;
use super::render::{PixelRect, Renderer, Scene};
use crate::calib::Calibration;
use crate::control::{Command, integrate_arc};
use crate::engine::Outside;
use crate::engine::SiteControl;
use crate::engine::links::{
    ChairCommand, ChairLink, ChairStatus, Clock, Frame, FrameSource, LiftCommand, LiftLink,
    LiftPosition, LiftStatus, LinkError, LinkHealth,
};
use crate::engine::messages::SimCommand;
use crate::geometry::Pose;
use crate::vision::search::WorldRect;
use rand::{Rng, SeedableRng, rngs::SmallRng};
use rand_distr::{Distribution, StandardNormal};
use std::collections::VecDeque;
use std::sync::{Arc, Mutex, MutexGuard};

/// The chair's firmware stops it when no valid command has arrived for this long, seconds.
pub const CHAIR_WATCHDOG_S: f64 = 0.3;
/// The dock lock engages only if the chair arrives at least this fast (the plough needs
/// momentum), m/s.
pub const LOCK_MIN_SPEED_MPS: f64 = 0.1;
/// Commands remembered for the link's loss figure.
const LOSS_WINDOW: usize = 45;
/// Size of the gross error `InjectPoseError` applies: sideways (m) and turned (rad).
const INJECTED_ERROR: (f64, f64) = (0.4, 1.05);

/// How the simulated site starts.
#[derive(Debug, Clone, PartialEq)]
pub struct SiteConfig {
    pub seed: u64,
    pub lux_klux: f64,
    pub chair: Pose,
    pub rf_latency_frames: usize,
    pub rf_loss_fraction: f64,
    pub actuation_sigma: f64,
    /// Render whole frames (the app shows them) or only the regions the tracker reads.
    pub full_frames: bool,
}

impl SiteConfig {
    pub fn at_handoff(calib: &Calibration) -> Self {
        Self {
            seed: 1,
            lux_klux: 30.0,
            chair: calib.site.handoff_pose,
            rf_latency_frames: 1,
            rf_loss_fraction: 0.01,
            actuation_sigma: 0.03,
            full_frames: true,
        }
    }
}

struct World {
    renderer: Arc<Renderer>,
    calib: Calibration,
    period_s: f64,
    time_s: f64,
    frame: u64,
    chair: Pose,
    executing: Command,
    last_delivery_s: f64,
    acknowledged: u32,
    lux_klux: f64,
    rng: SmallRng,
    link_dropped: bool,
    in_flight: VecDeque<(u64, ChairCommand)>,
    recent_losses: VecDeque<bool>,
    lift: SimLift,
    regions: Option<Vec<WorldRect>>,
    config: SiteConfig,
}

type Shared = Arc<Mutex<World>>;

fn lock(world: &Shared) -> MutexGuard<'_, World> {
    world
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

impl World {
    /// One camera period: deliver due commands, run the chair's watchdog and motion, the dock
    /// contact and the lift.
    fn advance(&mut self) {
        self.time_s += self.period_s;
        self.frame += 1;
        while self
            .in_flight
            .front()
            .is_some_and(|(due, _)| *due <= self.frame)
        {
            if let Some((_, message)) = self.in_flight.pop_front() {
                self.executing = message.command;
                self.acknowledged = message.sequence;
                self.last_delivery_s = self.time_s;
            }
        }
        if self.time_s - self.last_delivery_s > CHAIR_WATCHDOG_S {
            self.executing = Command::STOP;
        }
        self.move_chair();
        self.lift.advance(self.period_s);
    }

    fn move_chair(&mut self) {
        let reversing = self.executing.speed_mps < 0.0;
        if self.lift.lock_engaged
            && !(reversing && self.lift.status().position == LiftPosition::AtGround)
        {
            return;
        }
        self.lift.lock_engaged = false;
        let mut noisy = |value: f64| {
            let n: f64 = StandardNormal.sample(&mut self.rng);
            value * (1.0 + self.config.actuation_sigma * n)
        };
        let executed = Command::new(
            noisy(self.executing.speed_mps),
            noisy(self.executing.turn_rate_radps),
        );
        let next = integrate_arc(self.chair, executed, self.period_s);
        self.chair = if next.x_m >= 0.0 {
            self.dock_contact(next)
        } else {
            next
        };
    }

    /// The dock's end stop at x = 0; the lock engages on a square, fast enough arrival.
    fn dock_contact(&mut self, arriving: Pose) -> Pose {
        let tolerance = self.calib.site.dock_tolerance;
        let square =
            arriving.y_m.abs() <= tolerance.y_m && arriving.theta_rad.abs() <= tolerance.theta_rad;
        let at_ground = self.lift.status().position == LiftPosition::AtGround;
        if square && at_ground && self.executing.speed_mps >= LOCK_MIN_SPEED_MPS {
            self.lift.lock_engaged = true;
        }
        self.executing = Command::STOP;
        Pose {
            x_m: 0.0,
            ..arriving
        }
    }

    fn scene(&self) -> Scene {
        Scene::chair_at(
            self.chair,
            self.lux_klux,
            self.config
                .seed
                .wrapping_mul(1_000_003)
                .wrapping_add(self.frame),
        )
    }

    fn pixel_regions(&self) -> Option<Vec<PixelRect>> {
        let regions = self.regions.as_ref().filter(|_| !self.config.full_frames)?;
        let plane = self.calib.site.fiducial_height_m;
        Some(
            regions
                .iter()
                .filter_map(|r| self.renderer.footprint_of(r.min_xy_m, r.max_xy_m, plane))
                .collect(),
        )
    }
}

/// Builds the simulated site: the engine's outside world and the shared renderer.
pub fn simulated_site(calib: &Calibration, renderer: Arc<Renderer>, config: SiteConfig) -> Outside {
    let period_s = 1.0 / 15.0;
    let world = Arc::new(Mutex::new(World {
        renderer,
        calib: calib.clone(),
        period_s,
        time_s: 0.0,
        frame: 0,
        chair: config.chair,
        executing: Command::STOP,
        last_delivery_s: 0.0,
        acknowledged: 0,
        lux_klux: config.lux_klux,
        rng: SmallRng::seed_from_u64(config.seed),
        link_dropped: false,
        in_flight: VecDeque::new(),
        recent_losses: VecDeque::new(),
        lift: SimLift::at_ground(),
        regions: None,
        config,
    }));
    Outside {
        source: Box::new(SimCamera(world.clone())),
        chair: Box::new(SimChairLink(world.clone())),
        lift: Box::new(SimLiftLink(world.clone())),
        clock: Box::new(SimClock(world.clone())),
        site: Some(Box::new(SimSite(world))),
    }
}

struct SimCamera(Shared);

impl FrameSource for SimCamera {
    fn next_frame(&mut self) -> Result<Frame, LinkError> {
        let mut world = lock(&self.0);
        world.advance();
        let scene = world.scene();
        let rendered = match world.pixel_regions() {
            Some(rects) if !rects.is_empty() => world.renderer.render_within(&scene, &rects),
            _ => world.renderer.render(&scene),
        };
        let image = rendered.map_err(|e| LinkError::Camera(e.to_string()))?;
        Ok(Frame {
            image: Arc::new(image),
            timestamp_s: world.time_s,
        })
    }

    fn regions_of_interest(&mut self, regions: Option<&[WorldRect]>) {
        lock(&self.0).regions = regions.map(<[WorldRect]>::to_vec);
    }
}

struct SimChairLink(Shared);

impl ChairLink for SimChairLink {
    fn send(&mut self, command: ChairCommand) -> Result<(), LinkError> {
        let mut world = lock(&self.0);
        let lost = world.link_dropped || world.rng.random::<f64>() < world.config.rf_loss_fraction;
        if world.recent_losses.len() == LOSS_WINDOW {
            world.recent_losses.pop_front();
        }
        world.recent_losses.push_back(lost);
        if !lost {
            let due = world.frame + world.config.rf_latency_frames as u64;
            world.in_flight.push_back((due, command));
        }
        Ok(())
    }

    fn receive(&mut self) -> Option<ChairStatus> {
        let world = lock(&self.0);
        (world.last_delivery_s == world.time_s).then_some(ChairStatus {
            executing: world.executing,
            acknowledged: world.acknowledged,
        })
    }

    fn health(&self) -> LinkHealth {
        let world = lock(&self.0);
        let lost = world.recent_losses.iter().filter(|l| **l).count();
        LinkHealth {
            loss_fraction: lost as f64 / world.recent_losses.len().max(1) as f64,
            silent_s: world.time_s - world.last_delivery_s,
            connected: !world.link_dropped,
        }
    }
}

struct SimLiftLink(Shared);

impl LiftLink for SimLiftLink {
    fn send(&mut self, command: LiftCommand) -> Result<(), LinkError> {
        lock(&self.0).lift.command(command).map_err(LinkError::Lift)
    }

    fn status(&self) -> LiftStatus {
        lock(&self.0).lift.status()
    }
}

/// The site's time: it advances one period per captured frame.
struct SimClock(Shared);

impl Clock for SimClock {
    fn now_s(&self) -> f64 {
        lock(&self.0).time_s
    }

    fn wait_until(&mut self, _time_s: f64) {}
}

struct SimSite(Shared);

impl SiteControl for SimSite {
    fn apply(&mut self, command: SimCommand) {
        let mut world = lock(&self.0);
        match command {
            SimCommand::SetLight { lux_klux } => world.lux_klux = lux_klux.clamp(0.0, 150.0),
            SimCommand::PlaceChair(pose) => world.chair = pose,
            SimCommand::PlaceChairAtRandom => {
                let seed = world.rng.random();
                world.chair =
                    super::sequences::random_handoff_poses(&world.calib.site, 1, seed)[0].0;
            }
            SimCommand::InjectPoseError => {
                let (sideways_m, turn_rad) = INJECTED_ERROR;
                let side = if world.chair.y_m >= 0.0 { 1.0 } else { -1.0 };
                world.chair.y_m += side * sideways_m;
                world.chair.theta_rad += side * turn_rad;
            }
            SimCommand::DropLink(dropped) => world.link_dropped = dropped,
        }
        world.lift.lock_engaged &= world.chair.x_m >= -0.01;
    }

    fn true_pose(&self) -> Option<Pose> {
        Some(lock(&self.0).chair)
    }

    fn lux_klux(&self) -> f64 {
        lock(&self.0).lux_klux
    }
}
