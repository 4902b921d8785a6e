//! The simulated world: the site, the rendered camera, the chair, the RF link and the lift
//! behind the engine's traits. The studies that run on it are in [`crate::study`].

pub mod board_bench;
pub mod bump;
pub mod camera;
pub mod chair_emulator;
pub mod dock;
pub mod emulated;
pub mod faults;
pub mod lift;
pub mod lift_emulator;
pub mod render;
pub mod sequences;
pub mod site;

/// Locks simulated state shared between threads. A thread that panicked while holding it left
/// state that is still a valid simulation (every update is a whole assignment), so the others
/// carry on with it rather than panic in turn.
pub(crate) fn lock_state<T>(state: &std::sync::Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    state
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}
