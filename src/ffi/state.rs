//! Saving and restoring a simulation's evolving state through caller-owned byte buffers.

use super::status::{guard_sim, guard_sim_mut, write_out, AcdepSim, AcdepStatus, Failure};

/// Writes the simulation's evolving state (time, field, particles, solver state; not the case)
/// into the caller's buffer, as a versioned blob that [`acdep_sim_restore_state`] accepts on a
/// simulation of the same case and library version.
///
/// Size query first: with `buffer == NULL` and `capacity == 0`, only `*size` is set (to the bytes
/// needed) and the status is `ACDEP_STATUS_OK`. With a buffer of `capacity` bytes, `*size` is set
/// to the bytes needed and the blob is written if it fits, else `ACDEP_STATUS_BUFFER_TOO_SMALL` is
/// returned and nothing is written.
///
/// Errors: `ACDEP_STATUS_NULL_POINTER` (`sim`, `size`, or `buffer` with `capacity > 0`),
/// `ACDEP_STATUS_BUFFER_TOO_SMALL`.
///
/// # Safety
/// `sim` is NULL or a live handle; `buffer` is NULL or valid for writes of `capacity` bytes;
/// `size` is NULL or valid for a write.
#[no_mangle]
pub unsafe extern "C" fn acdep_sim_save_state(
    sim: *const AcdepSim,
    buffer: *mut u8,
    capacity: usize,
    size: *mut usize,
) -> AcdepStatus {
    // SAFETY: forwarded contract.
    unsafe {
        guard_sim("acdep_sim_save_state", sim, |s| {
            if size.is_null() {
                return Err(Failure::new(
                    AcdepStatus::NullPointer,
                    "the argument `size` is NULL",
                ));
            }
            if buffer.is_null() && capacity > 0 {
                return Err(Failure::new(
                    AcdepStatus::NullPointer,
                    format!("the argument `buffer` is NULL but capacity is {capacity}"),
                ));
            }
            let blob = s.save_state();
            write_out(size, blob.len(), "size")?;
            if buffer.is_null() {
                return Ok(()); // the size query
            }
            if capacity < blob.len() {
                return Err(Failure::new(
                    AcdepStatus::BufferTooSmall,
                    format!(
                        "the buffer holds {capacity} bytes but the state needs {} (query the size \
                         with buffer = NULL, capacity = 0)",
                        blob.len()
                    ),
                ));
            }
            // SAFETY: `capacity >= blob.len()` bytes are writable per the contract; a Rust-owned
            // Vec cannot overlap the caller's buffer.
            std::ptr::copy_nonoverlapping(blob.as_ptr(), buffer, blob.len());
            Ok(())
        })
    }
}

/// Restores a state written by [`acdep_sim_save_state`]: the simulation continues exactly (bit for
/// bit) as the saved one would have. The blob must come from a simulation of the same case and
/// library version; otherwise, or when it is truncated or corrupt, `ACDEP_STATUS_INVALID_STATE` is
/// returned and the simulation is unchanged.
///
/// Errors: `ACDEP_STATUS_NULL_POINTER`, `ACDEP_STATUS_INVALID_ARGUMENT` (`size` larger than any
/// object can be), `ACDEP_STATUS_INVALID_STATE`.
///
/// # Safety
/// `sim` is NULL or a live handle; `buffer` is NULL or valid for reads of `size` bytes.
#[no_mangle]
pub unsafe extern "C" fn acdep_sim_restore_state(
    sim: *mut AcdepSim,
    buffer: *const u8,
    size: usize,
) -> AcdepStatus {
    // SAFETY: forwarded contract.
    unsafe {
        guard_sim_mut("acdep_sim_restore_state", sim, |s| {
            if buffer.is_null() {
                return Err(Failure::new(
                    AcdepStatus::NullPointer,
                    "the argument `buffer` is NULL",
                ));
            }
            if size > isize::MAX as usize {
                return Err(Failure::new(
                    AcdepStatus::InvalidArgument,
                    format!("size = {size} bytes is larger than any object can be"),
                ));
            }
            // SAFETY: non-null, `size` readable bytes per the contract, size <= isize::MAX.
            let blob = std::slice::from_raw_parts(buffer, size);
            s.restore_state(blob).map_err(|e| Failure {
                // Whatever the kernel's reason (wrong magic, case, version, length), the blob does
                // not fit this simulation.
                status: AcdepStatus::InvalidState,
                ..Failure::from_kernel(e)
            })
        })
    }
}
