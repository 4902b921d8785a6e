//! The simulated site behind the engine's traits: the rendered camera, the chair (unicycle with
//! actuation noise and its own command watchdog), the RF link (latency, loss, drop-out) and the
//! lift, all in one world that advances one camera period per captured frame.

use super::bump::CameraBump;
use super::camera::{Shot, SimulatedCamera, motion_between};
use super::dock;
use super::faults::{Fault, FaultKind, covered_fiducial_fault};
use super::lift::SimLift;
use super::lock_state;
use super::render::Renderer;
use crate::calib::{Calibration, SiteCalib};
use crate::camera::exposure::CameraSettings;
use crate::control::{Command, chair_response, integrate_arc};
use crate::engine::Outside;
use crate::engine::SiteControl;
use crate::engine::links::{
    ChairCommand, ChairLink, ChairStatus, Clock, Frame, FrameSource, LiftCommand, LiftLink,
    LiftStatus, LinkError, LinkHealth, RealClock,
};
use crate::engine::messages::SimCommand;
use crate::geometry::Pose;
use crate::vision::search::WorldRect;
use rand::{Rng, SeedableRng, rngs::SmallRng};
use rand_distr::{Distribution, StandardNormal};
use std::collections::VecDeque;
use std::sync::{Arc, Mutex};

/// The chair's firmware stops it when no valid command has arrived for this long, seconds.
pub const CHAIR_WATCHDOG_S: f64 = 0.3;
/// The chair's usual actuation noise: multiplicative, on speed and turn rate.
pub const ACTUATION_SIGMA: f64 = 0.03;
/// Commands remembered for the link's loss figure.
const LOSS_WINDOW: usize = 45;
/// Brightest light the site can be set to, kilolux (full sun is about 100).
const MAX_LUX_KLUX: f64 = 150.0;
/// A chair placed further than this from the end stop is out of the lock's reach, metres.
const LOCK_REACH_M: f64 = 0.01;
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
    /// How long the chair takes to follow a change of command, seconds: its speed and turn rate
    /// approach the command executed as a first-order lag with this time constant
    /// ([`chair_response`]; 0: at once, as the paper's model assumes). A real chair ramps.
    pub chair_response_time_s: f64,
    /// Render whole frames (the app shows them) or only the regions the tracker reads.
    pub full_frames: bool,
    /// The camera knocked since it was calibrated, from the start.
    pub bump: CameraBump,
    /// A single fault the site will suffer (fault campaigns).
    pub fault: Option<Fault>,
}

impl SiteConfig {
    pub fn at_handoff(calib: &Calibration) -> Self {
        Self {
            seed: 1,
            lux_klux: 30.0,
            chair: calib.site.handoff_pose,
            rf_latency_frames: 1,
            rf_loss_fraction: 0.01,
            actuation_sigma: ACTUATION_SIGMA,
            chair_response_time_s: 0.0,
            full_frames: true,
            bump: CameraBump::default(),
            fault: None,
        }
    }
}

struct World {
    camera: SimulatedCamera,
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
    /// How far the camera has been knocked since it was calibrated.
    bump: CameraBump,
    /// The last frame delivered, which a dropped or frozen camera delivers again.
    last_frame: Option<Frame>,
    /// What the engine set the camera to.
    camera_settings: CameraSettings,
    /// How the chair moved over the last period (the next frame's motion blur).
    moved: Command,
    /// The speed and turn rate the chair has reached (its command, lagged).
    velocity: Command,
}

type Shared = Arc<Mutex<World>>;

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
        let before = self.chair;
        self.move_chair();
        self.moved = motion_between(before, self.chair, self.period_s);
        self.lift.advance(self.period_s);
    }

    fn move_chair(&mut self) {
        if dock::held_by_lock(&mut self.lift, self.executing.speed_mps) {
            self.velocity = Command::STOP;
            return;
        }
        self.velocity = chair_response(
            self.velocity,
            self.executing,
            self.period_s,
            self.config.chair_response_time_s,
        );
        let velocity = self.velocity;
        let mut noisy = |value: f64| {
            let n: f64 = StandardNormal.sample(&mut self.rng);
            value * (1.0 + self.config.actuation_sigma * n)
        };
        let executed = Command::new(noisy(velocity.speed_mps), noisy(velocity.turn_rate_radps));
        let next = integrate_arc(self.chair, executed, self.period_s);
        self.chair = if next.x_m >= 0.0 {
            let speed_mps = std::mem::replace(&mut self.executing, Command::STOP).speed_mps;
            self.velocity = Command::STOP;
            dock::contact(
                next,
                speed_mps,
                &mut self.lift,
                &self.calib.site.dock_tolerance,
            )
        } else {
            next
        };
    }
}

/// Builds the simulated site: the engine's outside world and the shared renderer.
pub fn simulated_site(calib: &Calibration, renderer: Arc<Renderer>, config: SiteConfig) -> Outside {
    let period_s = 1.0 / 15.0;
    let camera = SimulatedCamera::new(
        renderer,
        calib.site.fiducial_height_m,
        config.seed,
        config.full_frames,
    );
    let world = Arc::new(Mutex::new(World {
        camera,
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
        bump: config.bump,
        config,
        last_frame: None,
        camera_settings: CameraSettings::NOMINAL,
        moved: Command::STOP,
        velocity: Command::STOP,
    }));
    Outside {
        source: Box::new(SimCamera(world.clone())),
        chair: Box::new(SimChairLink(world.clone())),
        lift: Box::new(SimLiftLink(world.clone())),
        clock: Box::new(SimClock(world.clone())),
        timer: Box::new(RealClock::default()),
        site: Some(Box::new(SimSite(world))),
    }
}

struct SimCamera(Shared);

impl FrameSource for SimCamera {
    fn next_frame(&mut self) -> Result<Frame, LinkError> {
        let mut world = lock_state(&self.0);
        world.advance();
        let world = &mut *world;
        let (fault, time_s) = (world.config.fault, world.time_s);
        match &world.last_frame {
            Some(last) if Fault::is(fault, FaultKind::DroppedFrames, time_s) => {
                return Ok(last.clone());
            }
            Some(last) if Fault::is(fault, FaultKind::FrozenFrames, time_s) => {
                let image = last.image.clone();
                return Ok(Frame {
                    image,
                    timestamp_s: time_s,
                });
            }
            _ => {}
        }
        world.camera.follow_bump(world.bump, &world.calib);
        let shot = Shot {
            lux_klux: world.lux_klux,
            settings: world.camera_settings,
            chair_motion: world.moved,
            occluder: Fault::is(fault, FaultKind::CoveredFiducial, time_s)
                .then(covered_fiducial_fault),
        };
        let image =
            world
                .camera
                .capture(world.chair, shot, world.frame, world.regions.as_deref())?;
        let frame = Frame {
            image: Arc::new(image),
            timestamp_s: time_s,
        };
        world.last_frame = Some(frame.clone());
        Ok(frame)
    }

    fn regions_of_interest(&mut self, regions: Option<&[WorldRect]>) {
        lock_state(&self.0).regions = regions.map(<[WorldRect]>::to_vec);
    }

    /// The rendered camera takes any setting at once, from the next frame.
    fn set_camera_settings(&mut self, settings: CameraSettings) -> Option<CameraSettings> {
        lock_state(&self.0).camera_settings = settings;
        Some(settings)
    }
}

struct SimChairLink(Shared);

impl ChairLink for SimChairLink {
    fn send(&mut self, command: ChairCommand) -> Result<(), LinkError> {
        let mut world = lock_state(&self.0);
        let burst = Fault::is(world.config.fault, FaultKind::RfLoss, world.time_s);
        let lost = world.link_dropped
            || world.rng.random::<f64>() < world.config.rf_loss_fraction
            || burst;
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
        let world = lock_state(&self.0);
        (world.last_delivery_s == world.time_s).then_some(ChairStatus {
            executing: world.executing,
            acknowledged: world.acknowledged,
        })
    }

    fn health(&self) -> LinkHealth {
        let world = lock_state(&self.0);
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
    /// A silent controller hears nothing either.
    fn send(&mut self, command: LiftCommand) -> Result<(), LinkError> {
        let mut world = lock_state(&self.0);
        if Fault::is(world.config.fault, FaultKind::SilentLift, world.time_s) {
            return Ok(());
        }
        world
            .lift
            .command(command)
            .map_err(|refusal| LinkError::LiftRefused { command, refusal })
    }

    /// The simulated controller answers at once, through `send`.
    fn poll(&mut self) -> Vec<LinkError> {
        Vec::new()
    }

    fn status(&self) -> LiftStatus {
        let world = lock_state(&self.0);
        let (fault, time_s) = (world.config.fault, world.time_s);
        let status = world.lift.status();
        if Fault::is(fault, FaultKind::SilentLift, time_s) {
            LiftStatus::UNKNOWN
        } else if Fault::is(fault, FaultKind::LyingLiftSensor, time_s) {
            LiftStatus {
                lock_engaged: true,
                ..status
            }
        } else {
            status
        }
    }
}

/// The site's time: it advances one period per captured frame.
struct SimClock(Shared);

impl Clock for SimClock {
    fn now_s(&self) -> f64 {
        lock_state(&self.0).time_s
    }

    fn wait_until(&mut self, _time_s: f64) {}
}

struct SimSite(Shared);

impl SiteControl for SimSite {
    fn apply(&mut self, command: SimCommand) {
        let world = &mut *lock_state(&self.0);
        let site = SiteRefs {
            chair: &mut world.chair,
            lux_klux: &mut world.lux_klux,
            link_dropped: &mut world.link_dropped,
            lift: &mut world.lift,
            bump: &mut world.bump,
        };
        apply_to_site(command, site, &world.calib.site, &mut world.rng);
    }

    fn true_pose(&self) -> Option<Pose> {
        Some(lock_state(&self.0).chair)
    }

    fn lux_klux(&self) -> f64 {
        lock_state(&self.0).lux_klux
    }

    fn camera_bump(&self) -> CameraBump {
        lock_state(&self.0).bump
    }

    fn true_lock_engaged(&self) -> Option<bool> {
        Some(lock_state(&self.0).lift.lock_engaged)
    }
}

/// What simulation commands change, in the simulated or the emulated site.
pub(crate) struct SiteRefs<'a> {
    pub chair: &'a mut Pose,
    pub lux_klux: &'a mut f64,
    pub link_dropped: &'a mut bool,
    pub lift: &'a mut SimLift,
    pub bump: &'a mut CameraBump,
}

/// Applies a simulation command (the lock lets go of a chair moved off the dock).
pub(crate) fn apply_to_site(
    command: SimCommand,
    site: SiteRefs,
    calib: &SiteCalib,
    rng: &mut impl Rng,
) {
    let chair = site.chair;
    match command {
        SimCommand::SetLight { lux_klux } => *site.lux_klux = lux_klux.clamp(0.0, MAX_LUX_KLUX),
        SimCommand::PlaceChair(pose) => *chair = pose,
        SimCommand::PlaceChairAtRandom => {
            *chair = super::sequences::random_handoff_poses(calib, 1, rng.random())[0].0;
        }
        SimCommand::InjectPoseError => {
            let (sideways_m, turn_rad) = INJECTED_ERROR;
            let side = if chair.y_m >= 0.0 { 1.0 } else { -1.0 };
            chair.y_m += side * sideways_m;
            chair.theta_rad += side * turn_rad;
        }
        SimCommand::DropLink(dropped) => *site.link_dropped = dropped,
        SimCommand::BumpCamera(bump) => *site.bump = bump,
    }
    site.lift.lock_engaged &= chair.x_m >= -LOCK_REACH_M;
}
