//! The vehicle's side of the chair's RF serial link: commands out as protocol frames, the
//! chair's reports in, and link health (loss of acknowledgements, silence) for the watchdogs.

use super::protocol::{ChairReport, Decoder, Message, encode};
use crate::control::Command;
use crate::engine::links::{ChairCommand, ChairLink, ChairStatus, LinkError, LinkHealth};
use serialport::SerialPort;
use std::collections::VecDeque;
use std::io::Write;
use std::time::Instant;

/// Commands remembered for the loss figure.
const LOSS_WINDOW: usize = 45;
/// A command not acknowledged after this many newer ones counts as lost.
const ACK_GRACE_COMMANDS: usize = 3;

/// The serial chair link.
pub struct SerialChairLink {
    port: Box<dyn SerialPort>,
    decoder: Decoder,
    opened: Instant,
    last_heard: Option<Instant>,
    /// Recent sequence numbers sent, with whether they were acknowledged.
    recent: VecDeque<(u16, bool)>,
    last_report: Option<ChairReport>,
}

impl SerialChairLink {
    pub fn new(port: Box<dyn SerialPort>) -> Self {
        Self {
            port,
            decoder: Decoder::default(),
            opened: Instant::now(),
            last_heard: None,
            recent: VecDeque::new(),
            last_report: None,
        }
    }

    /// The chair's latest report (sensors included).
    pub fn last_report(&self) -> Option<ChairReport> {
        self.last_report
    }

    fn read_available(&mut self) -> Result<(), LinkError> {
        self.decoder
            .read_from(self.port.as_mut())
            .map_err(|e| LinkError::ChairWrite {
                detail: e.to_string(),
            })
    }
}

impl ChairLink for SerialChairLink {
    fn send(&mut self, command: ChairCommand) -> Result<(), LinkError> {
        let sequence = command.sequence as u16;
        let message = if command.command == Command::STOP {
            Message::Stop
        } else {
            Message::Velocity(command.command)
        };
        self.port
            .write_all(&encode(sequence, &message))
            .map_err(|e| LinkError::ChairWrite {
                detail: e.to_string(),
            })?;
        if self.recent.len() == LOSS_WINDOW {
            self.recent.pop_front();
        }
        self.recent.push_back((sequence, false));
        Ok(())
    }

    fn receive(&mut self) -> Option<ChairStatus> {
        if self.read_available().is_err() {
            return None;
        }
        let mut status = None;
        while let Some(frame) = self.decoder.next_frame() {
            let Message::Report(report) = frame.message else {
                continue;
            };
            self.last_heard = Some(Instant::now());
            if let Some(entry) = self
                .recent
                .iter_mut()
                .find(|(sequence, _)| *sequence == report.acknowledged)
            {
                entry.1 = true;
            }
            self.last_report = Some(report);
            status = Some(ChairStatus {
                executing: Command::new(report.speed_mps, report.turn_rate_radps),
                acknowledged: u32::from(report.acknowledged),
            });
        }
        status
    }

    fn health(&self) -> LinkHealth {
        let settled = self.recent.len().saturating_sub(ACK_GRACE_COMMANDS);
        let lost = self
            .recent
            .iter()
            .take(settled)
            .filter(|(_, acked)| !acked)
            .count();
        let silent_s = self
            .last_heard
            .unwrap_or(self.opened)
            .elapsed()
            .as_secs_f64();
        LinkHealth {
            loss_fraction: lost as f64 / settled.max(1) as f64,
            silent_s,
            connected: self.last_heard.is_some(),
        }
    }
}
