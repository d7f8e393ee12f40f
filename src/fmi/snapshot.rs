//! The kernel's state bytes, as embedded in a serialized FMU state.
//!
//! The FMU state carries the case and the kernel's own versioned, self-contained state bytes
//! ([`Simulation::save_state`] / [`Simulation::restore_state`]), so a state restores in another
//! process.

use super::model::CallResult;
use crate::coupling::Simulation;

/// The kernel's state bytes of `sim`.
pub fn save(sim: &Simulation) -> CallResult<Vec<u8>> {
    Ok(sim.save_state())
}

/// Restores `sim` (built from the same case) from [`save`]'s bytes.
pub fn restore(sim: &mut Simulation, bytes: &[u8]) -> CallResult<()> {
    sim.restore_state(bytes).map_err(|e| e.to_string())
}
