//! The engine's threads and messages: STOP preempts a frame source that is blocked, a lift
//! controller that never answers does not hold up the chair's commands, a slow UI sees the
//! newest telemetry (never an old one), and events are not lost.
// Test code: a broken set-up should panic with its message.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use atrs::control::Command;
use atrs::engine::links::{Frame, FrameSource, LiftCommand, LinkError};
use atrs::engine::reasons::Action;
use atrs::engine::{
    DriveMode, EngineCommand, EngineConfig, EngineEvent, Pacing, Refusal, RefusalReason, spawn,
};
use atrs::io::protocol::{LiftReport, Message, encode};
use atrs::io::serial_lift::SerialLiftLink;
use common::engine_kit::{ManualClock, Rig};
use serialport::TTYPort;
use std::io::Write;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

const PERIOD_S: f64 = 1.0 / 15.0;
/// A silence timeout no test reaches on the link's manual clock.
const NEVER_SILENT: Duration = Duration::from_secs(24 * 3600);
/// How long a test waits for something that must happen (a limit, not a timing assertion).
const PATIENCE: Duration = Duration::from_secs(30);

/// Passes the frames of another source through, one per token released by the test; says
/// whether it is blocked waiting for one.
struct Gated {
    inner: Box<dyn FrameSource>,
    tokens: Arc<Mutex<mpsc::Receiver<()>>>,
    blocked: Arc<AtomicBool>,
}

impl FrameSource for Gated {
    fn next_frame(&mut self) -> Result<Frame, LinkError> {
        self.blocked.store(true, Ordering::SeqCst);
        let token = self.tokens.lock().unwrap().recv();
        self.blocked.store(false, Ordering::SeqCst);
        token.map_err(|_| LinkError::CaptureEnded)?;
        self.inner.next_frame()
    }
}

fn wait_until(what: &str, mut done: impl FnMut() -> bool) {
    let deadline = Instant::now() + PATIENCE;
    while !done() {
        assert!(Instant::now() < deadline, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(1));
    }
}

#[test]
fn stop_reaches_the_chair_while_the_frame_source_is_still_blocked() {
    let (release, tokens) = mpsc::channel();
    let blocked = Arc::new(AtomicBool::new(false));
    let gate_blocked = blocked.clone();
    let rig = Rig::with(
        |_| {},
        move |mut outside| {
            outside.source = Box::new(Gated {
                inner: outside.source,
                tokens: Arc::new(Mutex::new(tokens)),
                blocked: gate_blocked,
            });
            outside
        },
        EngineConfig::headless,
    );
    let sent = rig.sent.clone();
    let handle = spawn(
        rig.engine,
        Pacing::ByCamera,
        PERIOD_S,
        Arc::new(|| {}),
        None,
    )
    .unwrap();
    assert!(handle.send(EngineCommand::SetMode(DriveMode::Dock)));
    // Dock until the chair is commanded to move.
    let moving = || {
        sent.lock()
            .unwrap()
            .last()
            .is_some_and(|c| c.command.speed_mps > 0.2)
    };
    while !moving() {
        release.send(()).unwrap();
        handle.next_telemetry(PATIENCE).expect("telemetry");
    }
    // The camera now hangs (no token): the engine must not wait for it to stop the chair.
    wait_until("the frame source to block", || {
        blocked.load(Ordering::SeqCst)
    });
    let before = sent.lock().unwrap().len();
    assert!(handle.send(EngineCommand::Stop));
    wait_until("the stop on the chair link", || {
        sent.lock().unwrap().len() > before
    });
    assert!(
        blocked.load(Ordering::SeqCst),
        "the frame source is still blocked"
    );
    let after: Vec<Command> = sent.lock().unwrap()[before..]
        .iter()
        .map(|c| c.command)
        .collect();
    assert_eq!(
        after,
        vec![Command::STOP],
        "the stop, and nothing else, went out"
    );
    drop(release);
}

/// A lift controller that reports its status every 20 ms but never acknowledges a command.
fn controller_that_never_answers(port: TTYPort, running: Arc<AtomicBool>) {
    let mut port = port;
    let status = atrs::sim::lift::SimLift::at_ground().status();
    let mut sequence = 0u16;
    while running.load(Ordering::Relaxed) {
        sequence = sequence.wrapping_add(1);
        let report = LiftReport {
            acknowledged: 0,
            status,
            refusal: None,
        };
        let _ = port.write_all(&encode(sequence, &Message::LiftReport(report)));
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn a_lift_controller_that_never_acknowledges_does_not_hold_up_the_chair() {
    let (vehicle, controller) = TTYPort::pair().expect("a pseudo-terminal pair");
    let running = Arc::new(AtomicBool::new(true));
    let still_running = running.clone();
    let controller =
        std::thread::spawn(move || controller_that_never_answers(controller, still_running));
    // The link's clock moves a period per step: a send that waited on it for an answer would
    // never return, and unanswered commands come due after three periods.
    let link_clock = ManualClock::default();
    let clock = link_clock.clone();
    let mut rig = Rig::with(
        |_| {},
        |mut outside| {
            // Heard once, the controller stays heard: silence is not what this test is about,
            // and the link's verdict must not hang on when the controller thread gets a core.
            outside.lift = Box::new(SerialLiftLink::with_clock(
                Box::new(vehicle),
                NEVER_SILENT,
                Box::new(clock),
            ));
            outside
        },
        EngineConfig::headless,
    );
    // The link hears the controller's status before docking may start.
    wait_until("the controller's first report", || {
        std::thread::sleep(Duration::from_millis(5));
        rig.engine.step();
        rig.engine.handle(EngineCommand::SetMode(DriveMode::Dock));
        rig.engine.mode() == DriveMode::Dock
    });
    let unanswered = |events: &[EngineEvent]| {
        events
            .iter()
            .filter(|event| {
                matches!(
                    event,
                    EngineEvent::Refused(Refusal {
                        action: Action::Lift(LiftCommand::Stop),
                        reason: RefusalReason::Link(LinkError::LiftNoAnswer { .. }),
                    })
                )
            })
            .count()
    };
    let mut events = Vec::new();
    let mut periods = 0;
    while periods < 30 {
        // A lift command every period, none of them ever answered.
        rig.engine.handle(EngineCommand::Lift(LiftCommand::Stop));
        let before = rig.sent_count();
        let telemetry = rig.engine.step().telemetry;
        assert_eq!(
            rig.sent_count(),
            before + 1,
            "one chair command this period"
        );
        assert_eq!(telemetry.mode, DriveMode::Dock, "{}", telemetry.status);
        assert_eq!(telemetry.safe_stop, None);
        events.extend(rig.engine.take_events());
        periods += 1;
        link_clock.advance(PERIOD_S);
    }
    running.store(false, Ordering::Relaxed);
    controller.join().unwrap();
    assert!(rig.last_sent().speed_mps > 0.0, "still docking");
    // Every command but the last few came due unanswered, each reported, typed, once.
    assert!(unanswered(&events) >= 26, "{events:?}");
}

#[test]
fn a_slow_ui_sees_the_newest_telemetry_and_every_event() {
    let rig = Rig::new(|_| {});
    let handle = spawn(
        rig.engine,
        Pacing::AsFastAsPossible,
        PERIOD_S,
        Arc::new(|| {}),
        None,
    )
    .unwrap();
    let first = handle.next_telemetry(PATIENCE).expect("telemetry");
    // Three refusals while the UI does not look (the lift cannot raise with no chair docked).
    for _ in 0..3 {
        assert!(handle.send(EngineCommand::Lift(LiftCommand::Raise)));
    }
    // The UI is busy for a while; the engine keeps stepping.
    let deadline = Instant::now() + PATIENCE;
    let newest = loop {
        std::thread::sleep(Duration::from_millis(200));
        let newest = handle.next_telemetry(PATIENCE).expect("telemetry");
        if newest.time_s > first.time_s + 1.5 * PERIOD_S || Instant::now() > deadline {
            break newest;
        }
    };
    assert!(
        newest.time_s > first.time_s + 1.5 * PERIOD_S,
        "the UI got the newest state ({} s), not the next one after {} s",
        newest.time_s,
        first.time_s
    );
    let refused = handle
        .drain_events()
        .into_iter()
        .filter(|e| matches!(e, EngineEvent::Refused(r) if r.reason == RefusalReason::NotDockedAndLocked))
        .count();
    assert_eq!(refused, 3, "every refusal arrived as an event");
}
