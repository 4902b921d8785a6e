//! Docking control (PAPER_NOTES, "Control"): unicycle kinematics and limits, the eq. 14 path
//! follower, the recovery mode (eqs. 15-17) and the hybrid supervisor state machine. Pure structs
//! with a `step(estimate, dt) -> Command` shape: the engine, the simulation and the tests run
//! the same code.

pub mod follower;
pub mod fusion;
pub mod kinematics;

pub use follower::{PathFollower, SpeedProfile};
pub use kinematics::{
    ChairLimits, Command, advance, chair_response, integrate_arc, sin_cos_of_sum,
};
pub mod path;
pub mod planner;
pub mod recovery;
pub mod supervisor;

pub use supervisor::{AbortReason, DockingState, Supervisor, SupervisorConfig};
