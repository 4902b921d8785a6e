//! The simulated site: a rendered camera, and (later) the chair, the lift and Monte Carlo studies.

pub mod montecarlo;
pub mod render;
pub mod sequences;
