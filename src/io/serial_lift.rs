//! The vehicle's side of the lift controller's serial link: commands out, reports in. Nothing
//! here waits: a command is written and remembered, and its answer (the first report that
//! acknowledges it, with the controller's refusal if any) is matched when [`LiftLink::poll`]
//! reads the port, once a step. A command unanswered after [`ANSWER_TIMEOUT_S`] is reported as
//! such. A controller silent for longer than the link's timeout reads as
//! [`LiftStatus::UNKNOWN`], which the interlocks refuse to move anything on.

use super::protocol::{Decoder, Message, encode};
use crate::engine::links::{Clock, LiftCommand, LiftLink, LiftStatus, LinkError, RealClock};
use serialport::SerialPort;
use std::collections::VecDeque;
use std::io::Write;
use std::time::Duration;

/// How long a command waits for the controller's acknowledgement, seconds.
pub const ANSWER_TIMEOUT_S: f64 = 0.2;
/// Commands awaiting their answer at most (older ones are reported unanswered).
const MAX_PENDING: usize = 16;

/// A command sent and not yet answered.
#[derive(Debug, Clone, Copy)]
struct Pending {
    sequence: u16,
    command: LiftCommand,
    sent_s: f64,
}

/// The serial lift link.
pub struct SerialLiftLink {
    port: Box<dyn SerialPort>,
    decoder: Decoder,
    clock: Box<dyn Clock>,
    last: LiftStatus,
    last_heard_s: Option<f64>,
    /// Silence after which the status is unknown, seconds.
    timeout_s: f64,
    sequence: u16,
    pending: VecDeque<Pending>,
}

impl SerialLiftLink {
    /// A link whose controller counts as silent after `timeout` without a report.
    pub fn new(port: Box<dyn SerialPort>, timeout: Duration) -> Self {
        Self::with_clock(port, timeout, Box::new(RealClock::default()))
    }

    /// [`Self::new`] on an injected clock (answer timeouts and silence are measured on it).
    pub fn with_clock(port: Box<dyn SerialPort>, timeout: Duration, clock: Box<dyn Clock>) -> Self {
        Self {
            port,
            decoder: Decoder::default(),
            clock,
            last: LiftStatus::UNKNOWN,
            last_heard_s: None,
            timeout_s: timeout.as_secs_f64(),
            sequence: 0,
            pending: VecDeque::new(),
        }
    }

    /// Matches a report's acknowledgement to the pending commands: the acknowledged one is
    /// answered (refused or not), and any sent before it that it overtook are answered too.
    fn answer(
        &mut self,
        acknowledged: u16,
        refusal: Option<super::protocol::LiftRefusal>,
    ) -> Option<LinkError> {
        let index = self
            .pending
            .iter()
            .position(|p| p.sequence == acknowledged)?;
        let answered = self.pending.drain(..=index).next_back()?;
        refusal.map(|refusal| LinkError::LiftRefused {
            command: answered.command,
            refusal,
        })
    }
}

impl LiftLink for SerialLiftLink {
    fn send(&mut self, command: LiftCommand) -> Result<(), LinkError> {
        self.sequence = self.sequence.wrapping_add(1);
        let frame = encode(self.sequence, &Message::Lift(command));
        self.port
            .write_all(&frame)
            .map_err(|e| LinkError::LiftWrite {
                detail: e.to_string(),
            })?;
        if self.pending.len() == MAX_PENDING {
            self.pending.pop_front();
        }
        self.pending.push_back(Pending {
            sequence: self.sequence,
            command,
            sent_s: self.clock.now_s(),
        });
        Ok(())
    }

    fn poll(&mut self) -> Vec<LinkError> {
        // A failed read leaves what was decoded before; silence is reported by the timeout.
        let _ = self.decoder.read_from(self.port.as_mut());
        let now_s = self.clock.now_s();
        let mut answers = Vec::new();
        while let Some(frame) = self.decoder.next_frame() {
            if let Message::LiftReport(report) = frame.message {
                self.last = report.status;
                self.last_heard_s = Some(now_s);
                answers.extend(self.answer(report.acknowledged, report.refusal));
            }
        }
        while let Some(oldest) = self.pending.front().copied() {
            if now_s - oldest.sent_s <= ANSWER_TIMEOUT_S {
                break;
            }
            self.pending.pop_front();
            answers.push(LinkError::LiftNoAnswer {
                command: oldest.command,
                timeout_ms: (ANSWER_TIMEOUT_S * 1e3) as u64,
            });
        }
        answers
    }

    fn status(&self) -> LiftStatus {
        match self.last_heard_s {
            Some(heard_s) if self.clock.now_s() - heard_s <= self.timeout_s => self.last,
            _ => LiftStatus::UNKNOWN,
        }
    }
}
