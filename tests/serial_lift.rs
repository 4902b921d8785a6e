//! The lift controller's serial link over a pseudo-terminal pair: commands are acknowledged,
//! the controller's own interlock refuses raising without the lock, and the refusal's reason
//! comes back to the vehicle.

use atrs::engine::links::{LiftCommand, LiftLink, LiftPosition};
use atrs::io::serial_lift::SerialLiftLink;
use atrs::sim::lift::SimLift;
use atrs::sim::lift_emulator::LiftEmulator;
use serialport::{SerialPort, TTYPort};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// Runs the emulator on its own thread (fast: 0.2 s of lift motion per real millisecond).
fn emulated(lock_engaged: bool) -> (SerialLiftLink, Arc<AtomicBool>, std::thread::JoinHandle<()>) {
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
    let link = SerialLiftLink::new(Box::new(vehicle), Duration::from_secs(1));
    (link, running, thread)
}

#[test]
fn raising_with_the_lock_engaged_reaches_the_floor() {
    let (mut link, running, thread) = emulated(true);
    link.send(LiftCommand::Raise).expect("accepted");
    let reached = (0..200).any(|_| {
        std::thread::sleep(Duration::from_millis(5));
        link.status().position == LiftPosition::AtFloor
    });
    running.store(false, Ordering::Relaxed);
    thread.join().unwrap();
    assert!(reached, "the platform reached the vehicle floor");
}

#[test]
fn the_controller_refuses_to_raise_without_the_lock_and_says_why() {
    let (mut link, running, thread) = emulated(false);
    let error = link.send(LiftCommand::Raise).unwrap_err();
    assert!(
        error.to_string().contains("chair not docked and locked"),
        "{error}"
    );
    let stow = link.send(LiftCommand::Deploy).unwrap_err();
    assert!(stow.to_string().contains("refused Deploy"), "{stow}");
    std::thread::sleep(Duration::from_millis(20));
    assert_eq!(
        link.status().position,
        LiftPosition::AtGround,
        "nothing moved"
    );
    running.store(false, Ordering::Relaxed);
    thread.join().unwrap();
}

#[test]
fn a_silent_controller_is_an_error_not_a_hang() {
    let (vehicle, _controller) = TTYPort::pair().expect("a pseudo-terminal pair");
    let mut link = SerialLiftLink::new(Box::new(vehicle), Duration::from_secs(1));
    let error = link.send(LiftCommand::Stop).unwrap_err();
    assert!(error.to_string().contains("no answer"), "{error}");
}

#[test]
fn a_controller_that_stops_reporting_reads_as_unknown() {
    let (link, running, thread) = emulated(false);
    let heard = (0..200).any(|_| {
        std::thread::sleep(Duration::from_millis(5));
        link.status().position == LiftPosition::AtGround
    });
    assert!(heard, "the controller reported");
    running.store(false, Ordering::Relaxed);
    thread.join().unwrap();
    std::thread::sleep(Duration::from_millis(1100));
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
    // The first commands may go out before the emulator has opened its end.
    let accepted = (0..20).any(|_| link.send(LiftCommand::Raise).is_ok());
    let raising = (0..100).any(|_| {
        std::thread::sleep(Duration::from_millis(10));
        link.status().position == LiftPosition::Raising
    });
    let _ = child.kill();
    let _ = child.wait();
    drop(controller);
    assert!(
        accepted,
        "the emulator accepted Raise with the lock engaged"
    );
    assert!(raising, "and reported the platform raising");
}
