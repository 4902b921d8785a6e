//! ATRS Dock: vision-guided docking of an autonomous wheelchair onto a vehicle lift.
//!
//! The data path, photon to wheel command, is described in ARCHITECTURE.md.

pub mod calib;
pub mod calibrate;
pub mod camera;
pub mod cli;
pub mod control;
pub mod diagnose;
pub mod drift;
pub mod engine;
pub mod geometry;
pub mod inputs;
pub mod io;
pub mod plots;
pub mod record;
pub mod sim;
pub mod sites;
pub mod study;
#[cfg(feature = "gui")]
pub mod ui;
pub mod vision;
