//! Links to real hardware: the camera (V4L2, behind the `v4l` feature), the chair's RF serial
//! link and the lift controller's serial link with their protocol, `calib/hardware.json`, and
//! frames from image files.

pub mod capture;
pub mod hardware;
pub mod image_file;
pub mod protocol;
pub mod serial_chair;
pub mod serial_lift;
#[cfg(feature = "v4l")]
pub mod v4l_camera;
pub mod vehicle;
