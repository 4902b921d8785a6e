//! A chair emulator that behaves as the real firmware must, behind a serial port: it executes
//! velocity commands (limited), stops on a Stop message, stops by itself when no valid command
//! has arrived for [`CHAIR_WATCHDOG_S`], and answers every command with a report that
//! acknowledges its sequence number. Time is injected (`step(now_s, dt_s)`), so tests run it on
//! simulated time; `atrs emulate-chair` runs it in real time.

use super::site::CHAIR_WATCHDOG_S;
use crate::control::{ChairLimits, Command, integrate_arc};
use crate::geometry::Pose;
use crate::io::protocol::{ChairReport, Decoder, Message, encode};
use serialport::SerialPort;
use std::io::Write;

/// The rate emulators run their loop at, Hz (faster than the 15 Hz commands, so the watchdog
/// is sharp).
pub const EMULATOR_RATE_HZ: f64 = 100.0;

/// The emulated chair.
pub struct ChairEmulator {
    port: Box<dyn SerialPort>,
    decoder: Decoder,
    limits: ChairLimits,
    pub pose: Pose,
    executing: Command,
    last_valid_s: f64,
    battery_percent: u8,
    sequence: u16,
    /// Simulated sensors a test may set.
    pub bumper_pressed: bool,
    pub estop_pressed: bool,
    pub dock_lock_engaged: bool,
    /// The radio is out (RF drop-out): bytes arriving are lost and nothing is sent back.
    pub radio_out: bool,
}

impl ChairEmulator {
    pub fn new(port: Box<dyn SerialPort>, pose: Pose) -> Self {
        Self {
            port,
            decoder: Decoder::default(),
            limits: ChairLimits::default(),
            pose,
            executing: Command::STOP,
            last_valid_s: f64::NEG_INFINITY,
            battery_percent: 90,
            sequence: 0,
            bumper_pressed: false,
            estop_pressed: false,
            dock_lock_engaged: false,
            radio_out: false,
        }
    }

    /// What the motors are doing.
    pub fn executing(&self) -> Command {
        self.executing
    }

    /// Frames rejected so far (corrupt bytes on the wire).
    pub fn rejected_frames(&self) -> usize {
        self.decoder.rejected
    }

    /// Reads what has arrived, applies it, runs the watchdog and moves for `dt_s`.
    pub fn step(&mut self, now_s: f64, dt_s: f64) -> std::io::Result<()> {
        self.decoder.read_from(self.port.as_mut())?;
        if self.radio_out {
            while self.decoder.next_frame().is_some() {}
        }
        while let Some(frame) = self.decoder.next_frame() {
            let accepted = match frame.message {
                Message::Velocity(command) if !self.estop_pressed && !self.bumper_pressed => {
                    Some(command.limited(&self.limits))
                }
                Message::Velocity(_) | Message::Stop => Some(Command::STOP),
                Message::Heartbeat | Message::Mode(_) => None,
                Message::Report(_) | Message::Lift(_) | Message::LiftReport(_) => continue,
            };
            if let Some(command) = accepted {
                self.executing = command;
            }
            self.last_valid_s = now_s;
            self.report(frame.sequence)?;
        }
        if now_s - self.last_valid_s > CHAIR_WATCHDOG_S {
            self.executing = Command::STOP;
        }
        self.pose = integrate_arc(self.pose, self.executing, dt_s);
        Ok(())
    }

    fn report(&mut self, acknowledged: u16) -> std::io::Result<()> {
        let report = ChairReport {
            acknowledged,
            speed_mps: self.executing.speed_mps,
            turn_rate_radps: self.executing.turn_rate_radps,
            battery_percent: self.battery_percent,
            bumper_pressed: self.bumper_pressed,
            estop_pressed: self.estop_pressed,
            dock_lock_engaged: self.dock_lock_engaged,
        };
        self.sequence = self.sequence.wrapping_add(1);
        self.port
            .write_all(&encode(self.sequence, &Message::Report(report)))
    }
}
