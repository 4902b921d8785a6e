//! The real camera (pinhole + OpenCV distortion, world <-> pixel) and the virtual overhead camera
//! whose lookup-table warp removes perspective and lens distortion (PAPER_NOTES, "Virtual camera
//! warp"), and the exposure loop that aims at the fiducials.

pub mod defects;
pub mod exposure;
pub mod model;
mod warp;

pub use model::CameraModel;
pub use warp::{PlaneGrid, WarpLut, WindowPx};
