//! The chair's RF serial link over pseudo-terminal pairs: the vehicle's link and the chair
//! emulator talk the protocol; the emulated chair stops by itself when commands stop arriving,
//! whatever is lost or delayed on the way.
// Test code: a broken set-up should panic with its message.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use atrs::control::Command;
use atrs::engine::links::{ChairCommand, ChairLink};
use atrs::geometry::Pose;
use atrs::io::protocol::{Message, encode};
use atrs::io::serial_chair::SerialChairLink;
use atrs::sim::chair_emulator::ChairEmulator;
use atrs::sim::site::CHAIR_WATCHDOG_S;
use rand::{Rng, SeedableRng, rngs::SmallRng};
use serialport::{SerialPort, TTYPort};
use std::io::Write;
use std::time::Duration;

const PERIOD_S: f64 = 1.0 / 15.0;

fn pair() -> (Box<dyn SerialPort>, Box<dyn SerialPort>) {
    let (vehicle, chair) = TTYPort::pair().expect("a pseudo-terminal pair");
    (Box::new(vehicle), Box::new(chair))
}

/// Lets bytes cross the pseudo-terminal (generously: tests run side by side).
fn settle() {
    std::thread::sleep(Duration::from_millis(20));
}

/// The chair's next report, waiting up to a second for it to cross.
fn next_report(link: &mut SerialChairLink) -> Option<atrs::engine::links::ChairStatus> {
    (0..200).find_map(|_| {
        let status = link.receive();
        if status.is_none() {
            std::thread::sleep(Duration::from_millis(5));
        }
        status
    })
}

fn command(sequence: u32, speed_mps: f64) -> ChairCommand {
    ChairCommand {
        command: Command::new(speed_mps, 0.1),
        sequence,
    }
}

#[test]
fn a_command_reaches_the_chair_and_is_acknowledged() {
    let (vehicle, chair) = pair();
    let mut link = SerialChairLink::new(vehicle);
    let mut emulator = ChairEmulator::new(chair, Pose::new(-1.8, 0.0, 0.0));
    link.send(command(41, 0.2)).unwrap();
    settle();
    emulator.step(0.0, PERIOD_S).unwrap();
    assert_eq!(emulator.executing(), Command::new(0.2, 0.1));
    let status = next_report(&mut link).expect("the chair's report");
    assert_eq!(status.acknowledged, 41);
    assert_eq!(status.executing, Command::new(0.2, 0.1));
    assert!(link.health().connected && link.health().silent_s < 0.5);
}

#[test]
fn the_chair_stops_by_itself_when_commands_stop_arriving() {
    let (vehicle, chair) = pair();
    let mut link = SerialChairLink::new(vehicle);
    let mut emulator = ChairEmulator::new(chair, Pose::new(-1.8, 0.0, 0.0));
    link.send(command(1, 0.3)).unwrap();
    settle();
    let dt = 0.01;
    let mut stopped_at = None;
    for step in 0..100 {
        let now = step as f64 * dt;
        emulator.step(now, dt).unwrap();
        if emulator.executing() == Command::STOP && stopped_at.is_none() {
            stopped_at = Some(now);
        }
    }
    let stopped_at = stopped_at.expect("the chair stopped");
    assert!(
        stopped_at > CHAIR_WATCHDOG_S - dt && stopped_at <= CHAIR_WATCHDOG_S + dt,
        "stopped at {stopped_at} s"
    );
}

#[test]
fn with_loss_and_jitter_the_chair_is_never_moving_on_a_stale_command() {
    let (vehicle, chair) = pair();
    let mut link = SerialChairLink::new(vehicle);
    let mut emulator = ChairEmulator::new(chair, Pose::new(-1.8, 0.0, 0.0));
    let mut rng = SmallRng::seed_from_u64(7);
    let mut last_delivered_s = f64::NEG_INFINITY;
    let mut checked = 0;
    for step in 0..300u32 {
        let now = f64::from(step) * PERIOD_S;
        // 40 % loss, bursts from 8 s on; delivered commands arrive up to half a period late.
        let burst = (120..150).contains(&step);
        let delivered = !burst && rng.random::<f64>() > 0.4;
        if delivered {
            link.send(command(step, 0.25)).unwrap();
            settle();
        }
        let jitter = if delivered {
            rng.random_range(0.0..0.5) * PERIOD_S
        } else {
            0.0
        };
        emulator.step(now + jitter, PERIOD_S).unwrap();
        if delivered {
            last_delivered_s = now + jitter;
        }
        if now - last_delivered_s > CHAIR_WATCHDOG_S {
            assert_eq!(
                emulator.executing(),
                Command::STOP,
                "still moving {:.2} s after the last command",
                now - last_delivered_s
            );
            checked += 1;
        }
    }
    assert!(
        checked >= 20,
        "the burst made the watchdog act ({checked} checks)"
    );
    let _ = link.receive();
    assert!(
        link.health().loss_fraction < 0.05,
        "delivered commands are all acknowledged"
    );
}

#[test]
fn garbage_on_the_wire_does_not_stop_valid_commands() {
    let (mut vehicle, chair) = pair();
    let mut emulator = ChairEmulator::new(chair, Pose::new(-1.8, 0.0, 0.0));
    let mut bytes = vec![0xA5, 0x5A, 0xFF, 0x13, 0x37, 0xA5];
    bytes.extend(encode(5, &Message::Velocity(Command::new(0.1, 0.0))));
    vehicle.write_all(&bytes).unwrap();
    settle();
    emulator.step(0.0, PERIOD_S).unwrap();
    assert_eq!(emulator.executing(), Command::new(0.1, 0.0));
    assert!(emulator.rejected_frames() >= 1);
}

#[test]
fn the_emulated_chair_refuses_to_move_with_its_emergency_stop_pressed() {
    let (vehicle, chair) = pair();
    let mut link = SerialChairLink::new(vehicle);
    let mut emulator = ChairEmulator::new(chair, Pose::new(-1.8, 0.0, 0.0));
    emulator.estop_pressed = true;
    link.send(command(1, 0.3)).unwrap();
    settle();
    emulator.step(0.0, PERIOD_S).unwrap();
    assert_eq!(emulator.executing(), Command::STOP);
    assert!(next_report(&mut link).is_some());
    assert!(link.last_report().is_some_and(|r| r.estop_pressed));
}

#[test]
fn atrs_emulate_chair_answers_on_a_pseudo_terminal() {
    let (vehicle, chair) = TTYPort::pair().expect("a pseudo-terminal pair");
    let path = chair.name().expect("the pty's device path");
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_atrs"))
        .args(["emulate-chair", "--port", &path, "--seconds", "3"])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(500));
    let mut link = SerialChairLink::new(Box::new(vehicle));
    let mut heard = None;
    for sequence in 1..40 {
        link.send(command(sequence, 0.2)).unwrap();
        std::thread::sleep(Duration::from_millis(50));
        if let Some(status) = link.receive() {
            heard = Some(status);
            break;
        }
    }
    let _ = child.kill();
    let _ = child.wait();
    drop(chair);
    let status = heard.expect("the emulator acknowledged a command");
    assert_eq!(status.executing, Command::new(0.2, 0.1));
}
