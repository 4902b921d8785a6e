//! Links to real hardware: the chair's RF serial link and its protocol.

pub mod capture;
pub mod hardware;
pub mod protocol;
pub mod serial_chair;
pub mod serial_lift;
