//! The chair's RF link protocol (docs/protocol.md): compact binary frames
//! `A5 5A | len | seq (u16 LE) | type | payload (len bytes) | CRC-16 (LE)`, the CRC being
//! CRC-16/CCITT-FALSE over `len .. payload`. The decoder takes bytes as they come, never
//! panics on any input, and after garbage or a bad CRC resynchronises on the next valid frame.

use crate::control::Command;
pub use crate::engine::links::LiftRefusal;
use crate::engine::links::{LiftCommand, LiftPosition, LiftStatus};

/// Start of every frame.
pub const SYNC: [u8; 2] = [0xA5, 0x5A];
/// Bytes before the payload: sync (2), length (1), sequence (2), type (1).
const HEADER_LEN: usize = 6;
/// Bytes after the payload: the CRC.
const TRAILER_LEN: usize = 2;
/// The longest payload any message has; longer lengths are corrupt.
pub const MAX_PAYLOAD: usize = 16;
/// Buffered bytes kept at most while waiting for a frame (older garbage is dropped).
const MAX_BUFFERED: usize = 1024;
/// CRC-16/CCITT-FALSE (polynomial 0x1021, initial 0xFFFF), from the `crc` crate's catalogue.
const CRC16: crc::Crc<u16> = crc::Crc::<u16>::new(&crc::CRC_16_IBM_3740);
/// Velocities travel as integers: millimetres per second and milliradians per second.
const MILLI: f64 = 1000.0;

/// The chair's mode as the vehicle tells it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ChairMode {
    Stopped = 0,
    Manual = 1,
    Autonomous = 2,
}

/// The chair's sensors, sent back with every acknowledgement.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ChairReport {
    /// The last command sequence number received.
    pub acknowledged: u16,
    /// Odometry: speed and turn rate the chair is executing.
    pub speed_mps: f64,
    pub turn_rate_radps: f64,
    pub battery_percent: u8,
    pub bumper_pressed: bool,
    pub estop_pressed: bool,
    pub dock_lock_engaged: bool,
}

/// Every message of the protocol.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Message {
    /// Vehicle -> chair, 15 Hz: the velocity command.
    Velocity(Command),
    /// Vehicle -> chair: the mode.
    Mode(ChairMode),
    /// Vehicle -> chair: stop now.
    Stop,
    /// Vehicle -> chair: keep-alive without a command.
    Heartbeat,
    /// Chair -> vehicle: acknowledgement and sensors.
    Report(ChairReport),
    /// Vehicle -> lift controller: a platform command.
    Lift(LiftCommand),
    /// Lift controller -> vehicle: acknowledgement, position, sensors, and a refusal if any.
    LiftReport(LiftReport),
}

/// The lift controller's sensors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LiftReport {
    pub acknowledged: u16,
    pub status: LiftStatus,
    pub refusal: Option<LiftRefusal>,
}

const TYPE_VELOCITY: u8 = 0x01;
const TYPE_MODE: u8 = 0x02;
const TYPE_STOP: u8 = 0x03;
const TYPE_HEARTBEAT: u8 = 0x04;
const TYPE_REPORT: u8 = 0x81;
const TYPE_LIFT: u8 = 0x10;
const TYPE_LIFT_REPORT: u8 = 0x90;
/// Lift commands and positions on the wire, in this order.
const LIFT_COMMANDS: [LiftCommand; 5] = [
    LiftCommand::Deploy,
    LiftCommand::Stow,
    LiftCommand::Raise,
    LiftCommand::Lower,
    LiftCommand::Stop,
];
const LIFT_POSITIONS: [LiftPosition; 9] = [
    LiftPosition::Stowed,
    LiftPosition::Deploying,
    LiftPosition::AtGround,
    LiftPosition::Raising,
    LiftPosition::AtFloor,
    LiftPosition::Lowering,
    LiftPosition::Stowing,
    LiftPosition::Halted,
    LiftPosition::Unknown,
];
const FLAG_BUMPER: u8 = 1;
const FLAG_ESTOP: u8 = 2;
const FLAG_LOCK: u8 = 4;

/// A decoded frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    pub sequence: u16,
    pub message: Message,
}

/// Why bytes were dropped (the decoder recovers by itself; these are for link statistics).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    /// The CRC did not match.
    #[error("bad CRC")]
    Crc,
    /// A length above [`MAX_PAYLOAD`].
    #[error("impossible payload length {0}")]
    Length(u8),
    /// A type this protocol does not have, or a payload of the wrong size for its type.
    #[error("unknown message type {0:#04x} or wrong payload size")]
    Type(u8),
}

fn to_milli(value: f64) -> [u8; 2] {
    ((value * MILLI)
        .round()
        .clamp(f64::from(i16::MIN), f64::from(i16::MAX)) as i16)
        .to_le_bytes()
}

fn from_milli(bytes: [u8; 2]) -> f64 {
    f64::from(i16::from_le_bytes(bytes)) / MILLI
}

impl Message {
    fn encode_payload(&self) -> (u8, Vec<u8>) {
        match *self {
            Message::Velocity(command) => (
                TYPE_VELOCITY,
                [
                    to_milli(command.speed_mps),
                    to_milli(command.turn_rate_radps),
                ]
                .concat(),
            ),
            Message::Mode(mode) => (TYPE_MODE, vec![mode as u8]),
            Message::Stop => (TYPE_STOP, Vec::new()),
            Message::Heartbeat => (TYPE_HEARTBEAT, Vec::new()),
            Message::Report(r) => {
                let flags = (u8::from(r.bumper_pressed) * FLAG_BUMPER)
                    | (u8::from(r.estop_pressed) * FLAG_ESTOP)
                    | (u8::from(r.dock_lock_engaged) * FLAG_LOCK);
                let payload = [
                    &r.acknowledged.to_le_bytes()[..],
                    &to_milli(r.speed_mps),
                    &to_milli(r.turn_rate_radps),
                    &[r.battery_percent, flags],
                ]
                .concat();
                (TYPE_REPORT, payload)
            }
            Message::Lift(command) => (TYPE_LIFT, vec![index_of(&LIFT_COMMANDS, &command)]),
            Message::LiftReport(r) => {
                let height = ((r.status.height_fraction.clamp(0.0, 1.0) * 1000.0).round() as u16)
                    .to_le_bytes();
                let refusal = r.refusal.map_or(0, |reason| reason as u8);
                let payload = [
                    &r.acknowledged.to_le_bytes()[..],
                    &[index_of(&LIFT_POSITIONS, &r.status.position)],
                    &height,
                    &[u8::from(r.status.lock_engaged), refusal],
                ]
                .concat();
                (TYPE_LIFT_REPORT, payload)
            }
        }
    }

    fn decode_payload(kind: u8, payload: &[u8]) -> Result<Self, DecodeError> {
        let pair = |at: usize| [payload[at], payload[at + 1]];
        Ok(match (kind, payload.len()) {
            (TYPE_VELOCITY, 4) => {
                Message::Velocity(Command::new(from_milli(pair(0)), from_milli(pair(2))))
            }
            (TYPE_MODE, 1) => Message::Mode(match payload[0] {
                1 => ChairMode::Manual,
                2 => ChairMode::Autonomous,
                _ => ChairMode::Stopped,
            }),
            (TYPE_STOP, 0) => Message::Stop,
            (TYPE_HEARTBEAT, 0) => Message::Heartbeat,
            (TYPE_REPORT, 8) => Message::Report(ChairReport {
                acknowledged: u16::from_le_bytes(pair(0)),
                speed_mps: from_milli(pair(2)),
                turn_rate_radps: from_milli(pair(4)),
                battery_percent: payload[6],
                bumper_pressed: payload[7] & FLAG_BUMPER != 0,
                estop_pressed: payload[7] & FLAG_ESTOP != 0,
                dock_lock_engaged: payload[7] & FLAG_LOCK != 0,
            }),
            (TYPE_LIFT, 1) => Message::Lift(
                *LIFT_COMMANDS
                    .get(usize::from(payload[0]))
                    .ok_or(DecodeError::Type(kind))?,
            ),
            (TYPE_LIFT_REPORT, 7) => Message::LiftReport(LiftReport {
                acknowledged: u16::from_le_bytes(pair(0)),
                status: LiftStatus {
                    position: *LIFT_POSITIONS
                        .get(usize::from(payload[2]))
                        .ok_or(DecodeError::Type(kind))?,
                    height_fraction: f64::from(u16::from_le_bytes(pair(3))) / 1000.0,
                    lock_engaged: payload[5] != 0,
                },
                refusal: match payload[6] {
                    1 => Some(LiftRefusal::NotLocked),
                    2 => Some(LiftRefusal::WrongPosition),
                    _ => None,
                },
            }),
            _ => return Err(DecodeError::Type(kind)),
        })
    }
}

/// The wire index of an item of a fixed table (tables are short: it fits a byte).
fn index_of<T: PartialEq>(table: &[T], item: &T) -> u8 {
    table.iter().position(|t| t == item).unwrap_or(0) as u8
}

/// Encodes one frame.
pub fn encode(sequence: u16, message: &Message) -> Vec<u8> {
    let (kind, payload) = message.encode_payload();
    let mut frame = Vec::with_capacity(HEADER_LEN + payload.len() + TRAILER_LEN);
    frame.extend_from_slice(&SYNC);
    frame.push(payload.len() as u8);
    frame.extend_from_slice(&sequence.to_le_bytes());
    frame.push(kind);
    frame.extend_from_slice(&payload);
    let crc = CRC16.checksum(&frame[SYNC.len()..]);
    frame.extend_from_slice(&crc.to_le_bytes());
    frame
}

/// A streaming decoder.
#[derive(Debug, Default, Clone)]
pub struct Decoder {
    buffer: Vec<u8>,
    /// Frames dropped so far (bad CRC, length or type).
    pub rejected: usize,
}

impl Decoder {
    /// Reads whatever a serial port holds right now (without waiting) into the decoder.
    pub fn read_from(&mut self, port: &mut dyn serialport::SerialPort) -> std::io::Result<()> {
        let waiting = port.bytes_to_read().map_err(std::io::Error::other)? as usize;
        if waiting > 0 {
            let mut bytes = vec![0u8; waiting];
            let read = std::io::Read::read(port, &mut bytes)?;
            self.push(&bytes[..read]);
        }
        Ok(())
    }

    /// Appends received bytes.
    pub fn push(&mut self, bytes: &[u8]) {
        self.buffer.extend_from_slice(bytes);
        if self.buffer.len() > MAX_BUFFERED {
            let excess = self.buffer.len() - MAX_BUFFERED;
            self.buffer.drain(..excess);
        }
    }

    /// The next complete, valid frame, if one has arrived. Invalid frames are skipped (counted
    /// in `rejected`) by dropping their first sync byte and searching again.
    pub fn next_frame(&mut self) -> Option<Frame> {
        loop {
            let start = self.buffer.windows(SYNC.len()).position(|w| w == SYNC);
            let Some(start) = start else {
                // Keep a trailing first sync byte: its partner may be in the next read.
                let keep = usize::from(self.buffer.last() == Some(&SYNC[0]));
                self.buffer.drain(..self.buffer.len() - keep);
                return None;
            };
            self.buffer.drain(..start);
            match self.try_frame() {
                Ok(Some((frame, used))) => {
                    self.buffer.drain(..used);
                    return Some(frame);
                }
                Ok(None) => return None,
                Err(_) => {
                    self.rejected += 1;
                    self.buffer.drain(..1);
                }
            }
        }
    }

    /// Parses a frame at the start of the buffer: `Ok(None)` if it is not complete yet.
    fn try_frame(&self) -> Result<Option<(Frame, usize)>, DecodeError> {
        let Some(&length) = self.buffer.get(SYNC.len()) else {
            return Ok(None);
        };
        if usize::from(length) > MAX_PAYLOAD {
            return Err(DecodeError::Length(length));
        }
        let total = HEADER_LEN + usize::from(length) + TRAILER_LEN;
        let Some(frame) = self.buffer.get(..total) else {
            return Ok(None);
        };
        let body = &frame[SYNC.len()..total - TRAILER_LEN];
        let crc = u16::from_le_bytes([frame[total - 2], frame[total - 1]]);
        if CRC16.checksum(body) != crc {
            return Err(DecodeError::Crc);
        }
        let sequence = u16::from_le_bytes([frame[3], frame[4]]);
        let message = Message::decode_payload(frame[5], &frame[HEADER_LEN..total - TRAILER_LEN])?;
        Ok(Some((Frame { sequence, message }, total)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn all_messages() -> Vec<Message> {
        vec![
            Message::Velocity(Command::new(0.3, -0.25)),
            Message::Mode(ChairMode::Autonomous),
            Message::Stop,
            Message::Heartbeat,
            Message::Report(ChairReport {
                acknowledged: 65_000,
                speed_mps: -0.123,
                turn_rate_radps: 0.2,
                battery_percent: 87,
                bumper_pressed: true,
                estop_pressed: false,
                dock_lock_engaged: true,
            }),
        ]
    }

    fn decode_all(bytes: &[u8]) -> Vec<Frame> {
        let mut decoder = Decoder::default();
        decoder.push(bytes);
        std::iter::from_fn(|| decoder.next_frame()).collect()
    }

    #[test]
    fn every_message_round_trips() {
        for (sequence, message) in all_messages().into_iter().enumerate() {
            let frames = decode_all(&encode(sequence as u16, &message));
            assert_eq!(
                frames,
                [Frame {
                    sequence: sequence as u16,
                    message
                }]
            );
        }
    }

    #[test]
    fn velocities_travel_to_the_millimetre() {
        let frames = decode_all(&encode(
            1,
            &Message::Velocity(Command::new(0.2996, -0.0004)),
        ));
        assert_eq!(frames[0].message, Message::Velocity(Command::new(0.3, 0.0)));
    }

    #[test]
    fn a_frame_split_across_reads_is_decoded_once_complete() {
        let bytes = encode(7, &Message::Stop);
        let mut decoder = Decoder::default();
        decoder.push(&bytes[..3]);
        assert_eq!(decoder.next_frame(), None);
        decoder.push(&bytes[3..]);
        assert_eq!(decoder.next_frame().map(|f| f.sequence), Some(7));
    }

    #[test]
    fn a_corrupted_frame_is_rejected_and_the_next_one_decoded() {
        let mut bytes = encode(1, &Message::Velocity(Command::new(0.3, 0.0)));
        bytes[7] ^= 0x40;
        bytes.extend(encode(2, &Message::Stop));
        let mut decoder = Decoder::default();
        decoder.push(&bytes);
        assert_eq!(
            decoder.next_frame(),
            Some(Frame {
                sequence: 2,
                message: Message::Stop
            })
        );
        assert_eq!(decoder.rejected, 1);
    }

    proptest! {
        #[test]
        fn random_bytes_never_panic_the_decoder(bytes in proptest::collection::vec(any::<u8>(), 0..600)) {
            let _ = decode_all(&bytes);
        }

        #[test]
        fn after_any_garbage_the_next_valid_frame_is_found(garbage in proptest::collection::vec(any::<u8>(), 0..80), sequence in any::<u16>()) {
            let mut bytes = garbage;
            // Garbage may end in a prefix of a frame; a clean sync pair after it resynchronises.
            bytes.extend(encode(sequence, &Message::Heartbeat));
            let frames = decode_all(&bytes);
            prop_assert_eq!(frames.last().copied(), Some(Frame { sequence, message: Message::Heartbeat }));
        }

        #[test]
        fn truncated_frames_decode_to_nothing(cut in 0usize..15) {
            let bytes = encode(3, &Message::Report(ChairReport::default()));
            let cut = cut.min(bytes.len() - 1);
            prop_assert!(decode_all(&bytes[..cut]).is_empty());
        }

        #[test]
        fn a_flipped_bit_never_yields_a_different_message(bit in 0usize..(12 * 8)) {
            let message = Message::Velocity(Command::new(0.25, 0.1));
            let mut bytes = encode(9, &message);
            bytes[bit / 8] ^= 1 << (bit % 8);
            for frame in decode_all(&bytes) {
                prop_assert_eq!(frame, Frame { sequence: 9, message });
            }
        }
    }
}
