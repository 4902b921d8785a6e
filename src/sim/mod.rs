//! The simulated site: the rendered camera, the chair, the RF link and the lift behind the
//! engine's traits, plus the Monte Carlo studies.

pub mod camera;
pub mod chair_emulator;
pub mod dock;
pub mod emulated;
pub mod lift;
pub mod lift_emulator;
pub mod montecarlo;
pub mod render;
pub mod sequences;
pub mod simulate;
pub mod site;
