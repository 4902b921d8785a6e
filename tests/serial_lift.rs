//! The lift controller's serial link over a pseudo-terminal pair: commands go out without
//! waiting, answers are matched when the link is polled, the controller's own interlock refuses
//! raising without the lock and the refusal comes back typed, a controller that never answers
//! is reported (never waited for), and a silent one reads as unknown.
// Test code: a broken set-up should panic with its message.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use atrs::engine::links::{LiftCommand, LiftLink, LiftPosition, LiftRefusal, LinkError};
use atrs::io::serial_lift::SerialLiftLink;
use atrs::sim::lift::SimLift;
use atrs::sim::lift_emulator::LiftEmulator;
use common::engine_kit::ManualClock;
use serialport::{SerialPort, TTYPort};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

type Emulated = (
    SerialLiftLink,
    ManualClock,
    Arc<AtomicBool>,
    std::thread::JoinHandle<()>,
);

/// Runs the emulator on its own thread (fast: 0.2 s of lift motion per real millisecond); the
/// link measures silence and answer times on a manual clock.
fn emulated(lock_engaged: bool) -> Emulated {
    let (vehicle, controller) = TTYPort::pair().expect("a pseudo-terminal pair");
    let mut lift = SimLift::at_ground();
    lift.lock_engaged = lock_engaged;
    let emulator = Arc::new(Mutex::new(LiftEmulator::new(Box::new(controller), lift)));
    let running = Arc::new(AtomicBool::new(true));
    let flag = running.clone();
    let thread = std::thread::spawn(move || {
        while flag.load(Ordering::Relaxed) {
            emulator.lock().unwrap().step(0.2).unwrap();
            std::thread::sleep(Duration::from_millis(1));
        }
    });
    let clock = ManualClock::default();
    let link = SerialLiftLink::with_clock(
        Box::new(vehicle),
        Duration::from_secs(1),
        Box::new(clock.clone()),
    );
    (link, clock, running, thread)
}

/// Polls the link (real time between polls, for the emulator) until `done` or 2 s; every
/// answer seen on the way.
fn poll_until(
    link: &mut SerialLiftLink,
    done: impl Fn(&SerialLiftLink) -> bool,
) -> (bool, Vec<LinkError>) {
    let mut answers = Vec::new();
    for _ in 0..400 {
        answers.extend(link.poll());
        if done(link) {
            return (true, answers);
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    (false, answers)
}

#[test]
fn raising_with_the_lock_engaged_reaches_the_floor() {
    let (mut link, _clock, running, thread) = emulated(true);
    link.send(LiftCommand::Raise).expect("sent");
    let (reached, answers) =
        poll_until(&mut link, |l| l.status().position == LiftPosition::AtFloor);
    running.store(false, Ordering::Relaxed);
    thread.join().unwrap();
    assert!(reached, "the platform reached the vehicle floor");
    assert_eq!(answers, Vec::new(), "accepted without complaint");
}

#[test]
fn the_controller_refuses_to_raise_without_the_lock_and_the_refusal_comes_back_typed() {
    let (mut link, _clock, running, thread) = emulated(false);
    link.send(LiftCommand::Raise).expect("sent");
    let (_, raise) = poll_until(&mut link, |_| false);
    link.send(LiftCommand::Deploy).expect("sent");
    let (_, deploy) = poll_until(&mut link, |_| false);
    assert_eq!(
        link.status().position,
        LiftPosition::AtGround,
        "nothing moved"
    );
    running.store(false, Ordering::Relaxed);
    thread.join().unwrap();
    assert_eq!(
        raise,
        vec![LinkError::LiftRefused {
            command: LiftCommand::Raise,
            refusal: LiftRefusal::NotLocked
        }]
    );
    assert_eq!(
        deploy,
        vec![LinkError::LiftRefused {
            command: LiftCommand::Deploy,
            refusal: LiftRefusal::WrongPosition
        }]
    );
}

#[test]
fn a_controller_that_never_answers_is_reported_by_poll_and_never_waited_for() {
    let (vehicle, _controller) = TTYPort::pair().expect("a pseudo-terminal pair");
    let clock = ManualClock::default();
    let mut link = SerialLiftLink::with_clock(
        Box::new(vehicle),
        Duration::from_secs(1),
        Box::new(clock.clone()),
    );
    // The clock stands still: a send that waited for its answer would never return.
    link.send(LiftCommand::Stop).expect("sent without waiting");
    assert_eq!(link.poll(), Vec::new(), "not overdue yet");
    clock.advance(0.25);
    assert_eq!(
        link.poll(),
        vec![LinkError::LiftNoAnswer {
            command: LiftCommand::Stop,
            timeout_ms: 200
        }]
    );
    assert_eq!(link.poll(), Vec::new(), "reported once");
}

#[test]
fn a_controller_that_stops_reporting_reads_as_unknown() {
    let (mut link, clock, running, thread) = emulated(false);
    let (heard, _) = poll_until(&mut link, |l| l.status().position == LiftPosition::AtGround);
    assert!(heard, "the controller reported");
    running.store(false, Ordering::Relaxed);
    thread.join().unwrap();
    clock.advance(1.1);
    let _ = link.poll();
    assert_eq!(link.status().position, LiftPosition::Unknown);
    assert!(!link.status().lock_engaged);
}

#[test]
fn atrs_emulate_lift_answers_on_a_pseudo_terminal() {
    let (vehicle, controller) = TTYPort::pair().expect("a pseudo-terminal pair");
    let path = controller.name().expect("the pty's device path");
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_atrs"))
        .args([
            "emulate-lift",
            "--port",
            &path,
            "--locked",
            "--seconds",
            "5",
        ])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut link = SerialLiftLink::new(Box::new(vehicle), Duration::from_secs(1));
    // Until the emulator has opened its end it reports nothing; then Raise is accepted.
    let (heard, _) = poll_until(&mut link, |l| l.status().position == LiftPosition::AtGround);
    link.send(LiftCommand::Raise).expect("sent");
    let (raising, answers) =
        poll_until(&mut link, |l| l.status().position == LiftPosition::Raising);
    let _ = child.kill();
    let _ = child.wait();
    drop(controller);
    assert!(heard, "the emulator reported the platform at the ground");
    assert!(
        raising,
        "accepted Raise with the lock engaged and reported the platform raising"
    );
    assert_eq!(answers, Vec::new());
}
