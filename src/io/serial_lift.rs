//! The vehicle's side of the lift controller's serial link: commands out, reports in. A command
//! waits (briefly) for its acknowledgement, so that a refusal comes back as the command's error,
//! with the controller's reason.

use super::protocol::{Decoder, LiftRefusal, Message, encode};
use crate::engine::links::{LiftCommand, LiftLink, LiftPosition, LiftStatus, LinkError};
use serialport::SerialPort;
use std::cell::RefCell;
use std::io::Write;
use std::time::{Duration, Instant};

/// How long a command waits for the controller's acknowledgement.
const ANSWER_TIMEOUT: Duration = Duration::from_millis(200);

/// The serial lift link.
pub struct SerialLiftLink {
    port: RefCell<Box<dyn SerialPort>>,
    decoder: RefCell<Decoder>,
    last: RefCell<LiftStatus>,
    sequence: u16,
}

impl SerialLiftLink {
    pub fn new(port: Box<dyn SerialPort>) -> Self {
        let unknown = LiftStatus {
            position: LiftPosition::Halted,
            height_fraction: 0.0,
            lock_engaged: false,
        };
        Self {
            port: RefCell::new(port),
            decoder: RefCell::new(Decoder::default()),
            last: RefCell::new(unknown),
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
        *self.last.borrow()
    }
}
