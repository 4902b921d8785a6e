//! The simulated site with the vehicle's real serial links in the loop: the engine talks to the
//! chair emulator and the lift emulator over pseudo-terminal pairs, exactly as it would talk to
//! the RF modem and the lift controller, and the rendered camera shows the chair where the chair
//! emulator has driven it. Everything runs in real time: the emulators on the thread
//! `atrs-emulators` at [`EMULATOR_RATE_HZ`], the camera at 15 frames per second.
//!
//! The simulated site ([`super::site`]) models the RF link inside the engine's process; this one
//! exercises the protocol, the serial ports, the vehicle links' health and both emulators'
//! watchdogs and interlocks, at the price of running in real time.

use super::bump::CameraBump;
use super::camera::{Shot, SimulatedCamera, motion_between};
use super::chair_emulator::{ChairEmulator, EMULATOR_RATE_HZ};
use super::dock;
use super::lift::SimLift;
use super::lift_emulator::LiftEmulator;
use super::lock_state;
use super::render::Renderer;
use super::site::{SiteRefs, apply_to_site};
use crate::calib::Calibration;
use crate::camera::exposure::CameraSettings;
use crate::control::Command;
use crate::engine::links::{Clock, Frame, FrameSource, LinkError, RealClock};
use crate::engine::messages::SimCommand;
use crate::engine::{Outside, SiteControl};
use crate::geometry::Pose;
use crate::io::serial_chair::SerialChairLink;
use crate::io::serial_lift::SerialLiftLink;
use crate::vision::search::WorldRect;
use rand::{SeedableRng, rngs::SmallRng};
use serialport::TTYPort;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// The camera's frame period, seconds (15 Hz, as the vehicle's camera).
const FRAME_PERIOD_S: f64 = 1.0 / 15.0;
/// The lift controller counts as silent after this long without a report (as in the committed
/// `calib/hardware.json`).
const LIFT_TIMEOUT: Duration = Duration::from_secs(1);

/// How the emulated site starts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EmulatedConfig {
    pub seed: u64,
    pub lux_klux: f64,
    pub chair: Pose,
    /// Render whole frames (the app shows them) or only the regions the tracker reads.
    pub full_frames: bool,
}

/// The physical site behind the two emulators: chair, lift, dock and light.
struct Physical {
    chair: ChairEmulator,
    lift: LiftEmulator,
    calib: Calibration,
    lux_klux: f64,
    rng: SmallRng,
    /// Where the chair was when the last frame was exposed (the truth that frame shows).
    exposed_pose: Pose,
    /// How far the camera has been knocked since it was calibrated.
    bump: CameraBump,
    /// How the chair moved over the last tick (a frame's motion blur).
    moved: Command,
}

type Shared = Arc<Mutex<Physical>>;

impl Physical {
    /// One emulator tick: both controllers read and answer their ports and move; then the dock
    /// holds, stops or locks the chair, and the chair's lock sensor reads the lock.
    fn step(&mut self, now_s: f64, dt_s: f64) -> std::io::Result<()> {
        let before = self.chair.pose;
        let result = self.step_chair_and_lift(now_s, dt_s, before);
        self.moved = motion_between(before, self.chair.pose, dt_s);
        result
    }

    fn step_chair_and_lift(&mut self, now_s: f64, dt_s: f64, before: Pose) -> std::io::Result<()> {
        self.chair.step(now_s, dt_s)?;
        self.lift.step(dt_s)?;
        let speed_mps = self.chair.executing().speed_mps;
        let lift = &mut self.lift.lift;
        if dock::held_by_lock(lift, speed_mps) {
            self.chair.pose = before;
        } else if self.chair.pose.x_m >= 0.0 {
            let tolerance = &self.calib.site.dock_tolerance;
            self.chair.pose = dock::contact(self.chair.pose, speed_mps, lift, tolerance);
        }
        self.chair.dock_lock_engaged = lift.lock_engaged;
        Ok(())
    }
}

/// Builds the emulated site: two pseudo-terminal pairs, the emulators on their far ends (thread
/// `atrs-emulators`, which ends with the returned [`Outside`]), and the vehicle's serial links
/// on their near ends.
pub fn emulated_site(
    calib: &Calibration,
    renderer: Arc<Renderer>,
    config: EmulatedConfig,
) -> std::io::Result<Outside> {
    let (vehicle_chair, chair_end) = TTYPort::pair()?;
    let (vehicle_lift, lift_end) = TTYPort::pair()?;
    let physical = Arc::new(Mutex::new(Physical {
        chair: ChairEmulator::new(Box::new(chair_end), config.chair),
        lift: LiftEmulator::new(Box::new(lift_end), SimLift::at_ground()),
        calib: calib.clone(),
        lux_klux: config.lux_klux,
        rng: SmallRng::seed_from_u64(config.seed),
        exposed_pose: config.chair,
        bump: CameraBump::default(),
        moved: Command::STOP,
    }));
    let running = Arc::new(AtomicBool::new(true));
    let thread = spawn_emulators(physical.clone(), running.clone())?;
    let clock = RealClock::default();
    let camera = EmulatedCamera {
        camera: SimulatedCamera::new(
            renderer,
            calib.site.fiducial_height_m,
            config.seed,
            config.full_frames,
        ),
        physical: physical.clone(),
        clock,
        next_due_s: 0.0,
        frame: 0,
        settings: CameraSettings::NOMINAL,
        regions: None,
    };
    Ok(Outside {
        source: Box::new(camera),
        chair: Box::new(SerialChairLink::new(Box::new(vehicle_chair))),
        lift: Box::new(SerialLiftLink::new(Box::new(vehicle_lift), LIFT_TIMEOUT)),
        clock: Box::new(clock),
        timer: Box::new(clock),
        site: Some(Box::new(EmulatedSite {
            physical,
            running,
            thread: Some(thread),
        })),
    })
}

/// Runs both emulators in real time until `running` is cleared or a port fails (then the vehicle
/// hears nothing more and its silent-link watchdog stops the chair).
fn spawn_emulators(physical: Shared, running: Arc<AtomicBool>) -> std::io::Result<JoinHandle<()>> {
    std::thread::Builder::new()
        .name("atrs-emulators".into())
        .spawn(move || {
            let period = Duration::from_secs_f64(1.0 / EMULATOR_RATE_HZ);
            let start = Instant::now();
            let mut last_s = 0.0;
            while running.load(Ordering::Relaxed) {
                let now_s = start.elapsed().as_secs_f64();
                let stepped = lock_state(&physical).step(now_s, now_s - last_s);
                if let Err(error) = stepped {
                    log::error!("a serial port failed ({error}); emulators stopped");
                    return;
                }
                last_s = now_s;
                std::thread::sleep(period);
            }
        })
}

/// The rendered camera, showing the chair where the chair emulator has it, at 15 frames per
/// second of wall-clock time.
struct EmulatedCamera {
    camera: SimulatedCamera,
    physical: Shared,
    clock: RealClock,
    next_due_s: f64,
    frame: u64,
    regions: Option<Vec<WorldRect>>,
    /// What the engine set the camera to.
    settings: CameraSettings,
}

impl FrameSource for EmulatedCamera {
    fn next_frame(&mut self) -> Result<Frame, LinkError> {
        Clock::wait_until(&mut self.clock, self.next_due_s);
        let exposed_s = self.clock.now_s();
        // A consumer that fell behind gets the next frame a period from now, not a burst.
        self.next_due_s = (self.next_due_s + FRAME_PERIOD_S).max(exposed_s);
        self.frame += 1;
        let (chair, shot, bump) = {
            let mut site = lock_state(&self.physical);
            site.exposed_pose = site.chair.pose;
            let shot = Shot {
                lux_klux: site.lux_klux,
                settings: self.settings,
                chair_motion: site.moved,
                occluder: None,
            };
            (site.chair.pose, shot, site.bump)
        };
        if bump != self.camera.bump() {
            // Cast outside the lock: the emulators keep their real time meanwhile.
            let calib = lock_state(&self.physical).calib.clone();
            self.camera.follow_bump(bump, &calib);
        }
        let image = self
            .camera
            .capture(chair, shot, self.frame, self.regions.as_deref())?;
        Ok(Frame {
            image: Arc::new(image),
            timestamp_s: exposed_s,
        })
    }

    fn regions_of_interest(&mut self, regions: Option<&[WorldRect]>) {
        self.regions = regions.map(<[WorldRect]>::to_vec);
    }

    fn set_camera_settings(&mut self, settings: CameraSettings) -> Option<CameraSettings> {
        self.settings = settings;
        Some(settings)
    }
}

/// The site's own controls; owns the emulator thread, which it stops when dropped.
struct EmulatedSite {
    physical: Shared,
    running: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl SiteControl for EmulatedSite {
    fn apply(&mut self, command: SimCommand) {
        let physical = &mut *lock_state(&self.physical);
        let site = SiteRefs {
            chair: &mut physical.chair.pose,
            lux_klux: &mut physical.lux_klux,
            link_dropped: &mut physical.chair.radio_out,
            lift: &mut physical.lift.lift,
            bump: &mut physical.bump,
        };
        apply_to_site(command, site, &physical.calib.site, &mut physical.rng);
    }

    /// The pose the newest frame shows (the chair has moved on a little since).
    fn true_pose(&self) -> Option<Pose> {
        Some(lock_state(&self.physical).exposed_pose)
    }

    fn lux_klux(&self) -> f64 {
        lock_state(&self.physical).lux_klux
    }

    fn camera_bump(&self) -> CameraBump {
        lock_state(&self.physical).bump
    }
}

impl Drop for EmulatedSite {
    fn drop(&mut self) {
        self.running.store(false, Ordering::Relaxed);
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}
