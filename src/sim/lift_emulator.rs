//! A lift controller emulator behind a serial port: the simulated lift, with the controller's
//! own interlock (raise or stow only with the dock lock confirmed), answering every command
//! with a report that acknowledges it and gives a refusal reason when it does not move, and
//! reporting its status every 0.1 s besides.

use super::lift::SimLift;
use crate::engine::links::LiftCommand;
use crate::io::protocol::{Decoder, LiftRefusal, LiftReport, Message, encode};
use serialport::SerialPort;
use std::io::Write;

/// The controller reports its status at least this often, seconds.
const STATUS_PERIOD_S: f64 = 0.1;

/// The emulated lift controller.
pub struct LiftEmulator {
    port: Box<dyn SerialPort>,
    decoder: Decoder,
    pub lift: SimLift,
    sequence: u16,
    last_acknowledged: u16,
    since_report_s: f64,
}

impl LiftEmulator {
    pub fn new(port: Box<dyn SerialPort>, lift: SimLift) -> Self {
        Self {
            port,
            decoder: Decoder::default(),
            lift,
            sequence: 0,
            last_acknowledged: 0,
            since_report_s: 0.0,
        }
    }

    /// Reads and answers commands, then moves the platform for `dt_s`.
    pub fn step(&mut self, dt_s: f64) -> std::io::Result<()> {
        self.decoder.read_from(self.port.as_mut())?;
        while let Some(frame) = self.decoder.next_frame() {
            let Message::Lift(command) = frame.message else {
                continue;
            };
            let refusal = self.refusal(command);
            self.last_acknowledged = frame.sequence;
            self.report(refusal)?;
        }
        self.lift.advance(dt_s);
        self.since_report_s += dt_s;
        if self.since_report_s >= STATUS_PERIOD_S {
            self.report(None)?;
        }
        Ok(())
    }

    fn report(&mut self, refusal: Option<LiftRefusal>) -> std::io::Result<()> {
        self.since_report_s = 0.0;
        self.sequence = self.sequence.wrapping_add(1);
        let report = LiftReport {
            acknowledged: self.last_acknowledged,
            status: self.lift.status(),
            refusal,
        };
        self.port
            .write_all(&encode(self.sequence, &Message::LiftReport(report)))
    }

    /// The controller's interlock, then the platform's own idea of what is possible.
    fn refusal(&mut self, command: LiftCommand) -> Option<LiftRefusal> {
        if matches!(command, LiftCommand::Raise | LiftCommand::Stow) && !self.lift.lock_engaged {
            return Some(LiftRefusal::NotLocked);
        }
        self.lift
            .command(command)
            .err()
            .map(|_| LiftRefusal::WrongPosition)
    }
}
