//! Shared set-up of the engine tests: the simulated site behind the engine, with the chair link
//! recorded and the frame source wrapped so that a test can make frames late, blank or blocked.

use atrs::calib::Calibration;
use atrs::control::Command;
use atrs::engine::links::{
    ChairCommand, ChairLink, ChairStatus, Clock, Frame, FrameSource, LinkError, LinkHealth,
};
use atrs::engine::{Engine, EngineConfig, Outside};
use atrs::sim::render::Renderer;
use atrs::sim::site::{SiteConfig, simulated_site};
use image::GrayImage;
use std::sync::{Arc, Mutex};

/// A clock the test moves by hand (copies share the time).
#[derive(Clone, Default)]
pub struct ManualClock(Arc<Mutex<f64>>);

impl ManualClock {
    pub fn advance(&self, seconds: f64) {
        *self.0.lock().unwrap() += seconds;
    }
}

impl Clock for ManualClock {
    fn now_s(&self) -> f64 {
        *self.0.lock().unwrap()
    }
    fn wait_until(&mut self, _time_s: f64) {}
}

/// Every command the engine sent to the chair, in order.
pub type SentLog = Arc<Mutex<Vec<ChairCommand>>>;

/// Wraps a chair link and records every command sent through it.
pub struct Recording {
    pub inner: Box<dyn ChairLink>,
    pub sent: SentLog,
}

impl ChairLink for Recording {
    fn send(&mut self, command: ChairCommand) -> Result<(), LinkError> {
        self.sent.lock().unwrap().push(command);
        self.inner.send(command)
    }
    fn receive(&mut self) -> Option<ChairStatus> {
        self.inner.receive()
    }
    fn health(&self) -> LinkHealth {
        self.inner.health()
    }
}

/// What the wrapped camera does to the frames of the site's.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FrameFault {
    #[default]
    None,
    /// Frames arrive 0.2 s old (three periods).
    Late,
    /// Frames show nothing (the lens covered: a mid-gray image with the sensor's noise, new in
    /// every frame as a live sensor's is; an exactly repeated picture is the frozen-camera
    /// watchdog's, tests/faults.rs).
    Blank,
}

/// The switch a test flips to make the camera misbehave.
pub type FaultSwitch = Arc<Mutex<FrameFault>>;

/// Applies the current [`FrameFault`] to the frames of another source.
pub struct Faulty {
    pub inner: Box<dyn FrameSource>,
    pub fault: FaultSwitch,
}

/// The lag of [`FrameFault::Late`], seconds.
pub const LATE_S: f64 = 0.2;
/// The gray of [`FrameFault::Blank`] frames, and the spread of their noise.
const BLANK_GRAY: u8 = 128;
const BLANK_NOISE: u32 = 5;

impl FrameSource for Faulty {
    fn next_frame(&mut self) -> Result<Frame, LinkError> {
        let mut frame = self.inner.next_frame()?;
        match *self.fault.lock().unwrap() {
            FrameFault::None => {}
            FrameFault::Late => frame.timestamp_s -= LATE_S,
            FrameFault::Blank => {
                let (w, h) = frame.image.dimensions();
                // A hash of pixel and time stamp: noise that differs from frame to frame.
                let seed = frame.timestamp_s.to_bits();
                frame.image = Arc::new(GrayImage::from_fn(w, h, |x, y| {
                    let mut h = seed ^ (u64::from(x) << 32 | u64::from(y));
                    h = (h ^ (h >> 33)).wrapping_mul(0xFF51_AFD7_ED55_8CCD);
                    h ^= h >> 29;
                    let noise = (h % u64::from(2 * BLANK_NOISE + 1)) as u8;
                    image::Luma([BLANK_GRAY - BLANK_NOISE as u8 + noise])
                }));
            }
        }
        Ok(frame)
    }

    fn set_camera_settings(
        &mut self,
        settings: atrs::camera::exposure::CameraSettings,
    ) -> Option<atrs::camera::exposure::CameraSettings> {
        self.inner.set_camera_settings(settings)
    }
}

/// The simulated site (regions of interest only), adjusted by `site`.
pub fn site_outside(calib: &Calibration, site: impl FnOnce(&mut SiteConfig)) -> Outside {
    let mut config = SiteConfig {
        full_frames: false,
        ..SiteConfig::at_handoff(calib)
    };
    site(&mut config);
    simulated_site(calib, Arc::new(Renderer::new(calib)), config)
}

/// Asks the engine to dock and steps it for `periods`.
pub fn dock_for(engine: &mut Engine, periods: usize) {
    engine.handle(atrs::engine::EngineCommand::SetMode(
        atrs::engine::DriveMode::Dock,
    ));
    for _ in 0..periods {
        engine.step();
    }
}

/// A headless engine on the simulated site with its chair link recorded and its camera faulty
/// on demand. Its steps over budget are counted, not stopped on (`EngineConfig::headless`), so
/// that the tests of other protections do not depend on how busy the host is;
/// `an_engine_overrun_stops_the_chair` (tests/engine.rs) tests the overrun stop itself.
pub struct Rig {
    pub engine: Engine,
    pub sent: SentLog,
    pub fault: FaultSwitch,
}

impl Rig {
    pub fn new(site: impl FnOnce(&mut SiteConfig)) -> Self {
        Self::with(site, |outside| outside, EngineConfig::headless)
    }

    /// A rig whose outside world `wrap` may change further, with the engine configured by
    /// `config`.
    pub fn with(
        site: impl FnOnce(&mut SiteConfig),
        wrap: impl FnOnce(Outside) -> Outside,
        config: impl FnOnce(&Calibration) -> EngineConfig,
    ) -> Self {
        let calib = Calibration::nominal().unwrap();
        let mut outside = site_outside(&calib, site);
        let sent = SentLog::default();
        outside.chair = Box::new(Recording {
            inner: outside.chair,
            sent: sent.clone(),
        });
        let fault = FaultSwitch::default();
        outside.source = Box::new(Faulty {
            inner: outside.source,
            fault: fault.clone(),
        });
        let outside = wrap(outside);
        let engine = Engine::new(&calib, config(&calib), outside);
        Self {
            engine,
            sent,
            fault,
        }
    }

    pub fn set_fault(&self, fault: FrameFault) {
        *self.fault.lock().unwrap() = fault;
    }

    pub fn last_sent(&self) -> Command {
        self.sent.lock().unwrap().last().unwrap().command
    }

    pub fn sent_count(&self) -> usize {
        self.sent.lock().unwrap().len()
    }
}
