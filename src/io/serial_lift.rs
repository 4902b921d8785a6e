//! The vehicle's side of the lift controller's serial link: commands out, reports in. A command
//! waits (briefly) for its acknowledgement, so that a refusal comes back as the command's error,
//! with the controller's reason. A controller silent for longer than the link's timeout reads
//! as [`LiftStatus::UNKNOWN`], which the interlocks refuse to move anything on.

use super::protocol::{Decoder, LiftRefusal, Message, encode};
use crate::engine::links::{LiftCommand, LiftLink, LiftStatus, LinkError};
use serialport::SerialPort;
use std::cell::{Cell, RefCell};
use std::io::Write;
use std::time::{Duration, Instant};

/// How long a command waits for the controller's acknowledgement.
const ANSWER_TIMEOUT: Duration = Duration::from_millis(200);

/// The serial lift link.
pub struct SerialLiftLink {
    port: RefCell<Box<dyn SerialPort>>,
    decoder: RefCell<Decoder>,
    last: RefCell<LiftStatus>,
    last_heard: Cell<Option<Instant>>,
    /// Silence after which the status is unknown.
    timeout: Duration,
    sequence: u16,
}

impl SerialLiftLink {
    /// A link whose controller counts as silent after `timeout` without a report.
    pub fn new(port: Box<dyn SerialPort>, timeout: Duration) -> Self {
        Self {
            port: RefCell::new(port),
            decoder: RefCell::new(Decoder::default()),
            last: RefCell::new(LiftStatus::UNKNOWN),
            last_heard: Cell::new(None),
            timeout,
            sequence: 0,
        }
    }

    /// Reads what has arrived; returns the refusal of the report acknowledging `sequence`, if seen.
    fn drain(&self, sequence: Option<u16>) -> Option<Option<LiftRefusal>> {
        // A failed read leaves what was decoded before; the caller's timeout reports silence.
        let _ = self
            .decoder
            .borrow_mut()
            .read_from(self.port.borrow_mut().as_mut());
        let mut answer = None;
        while let Some(frame) = self.decoder.borrow_mut().next_frame() {
            if let Message::LiftReport(report) = frame.message {
                *self.last.borrow_mut() = report.status;
                self.last_heard.set(Some(Instant::now()));
                // The command's own answer is the first report acknowledging it; periodic status
                // reports that follow repeat the acknowledgement without the refusal.
                if answer.is_none() && Some(report.acknowledged) == sequence {
                    answer = Some(report.refusal);
                }
            }
        }
        answer
    }
}

impl LiftLink for SerialLiftLink {
    fn send(&mut self, command: LiftCommand) -> Result<(), LinkError> {
        self.sequence = self.sequence.wrapping_add(1);
        let frame = encode(self.sequence, &Message::Lift(command));
        self.port
            .borrow_mut()
            .write_all(&frame)
            .map_err(|e| LinkError::Lift(e.to_string()))?;
        let deadline = Instant::now() + ANSWER_TIMEOUT;
        while Instant::now() < deadline {
            match self.drain(Some(self.sequence)) {
                Some(None) => return Ok(()),
                Some(Some(LiftRefusal::NotLocked)) => {
                    return Err(LinkError::Lift(
                        "the controller refused: chair not docked and locked".into(),
                    ));
                }
                Some(Some(LiftRefusal::WrongPosition)) => {
                    return Err(LinkError::Lift(format!(
                        "the controller refused {command:?} from where the platform is"
                    )));
                }
                None => std::thread::sleep(Duration::from_millis(2)),
            }
        }
        Err(LinkError::Lift(format!(
            "no answer to {command:?} within {} ms",
            ANSWER_TIMEOUT.as_millis()
        )))
    }

    fn status(&self) -> LiftStatus {
        let _ = self.drain(None);
        match self.last_heard.get() {
            Some(heard) if heard.elapsed() <= self.timeout => *self.last.borrow(),
            _ => LiftStatus::UNKNOWN,
        }
    }
}
