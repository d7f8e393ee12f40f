//! Status codes, the last-error messages and the panic guard that every exported function runs in.
//!
//! A failure is a [`Failure`]: a status and a message. The guards ([`guard`], [`guard_sim`],
//! [`guard_sim_mut`]) run the body of an exported function under `catch_unwind`, turn an `Err` or
//! a caught panic into the returned [`AcdepStatus`] and record the message: in the handle (when the
//! call has one) and in this thread's slot (always), read back by `acdep_sim_last_error` and
//! `acdep_last_error`.

use std::cell::{Cell, RefCell};
use std::ffi::{c_char, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};

use crate::coupling::Simulation;
use crate::error::Error;

/// What an `acdep_*` function reports. `ACDEP_STATUS_OK` is 0; every failure has a fixed, never
/// reused value (new statuses get new numbers; retired ones are not recycled). The C type is
/// `int32_t`, so a value added by a newer library is still representable in an older program.
#[repr(i32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AcdepStatus {
    /// Success.
    Ok = 0,
    /// A required pointer argument was NULL.
    NullPointer = 1,
    /// An argument is out of range: a non-finite or negative field amplitude, a non-positive or
    /// non-finite frequency, a target time in the past, a string that is not UTF-8, an unknown
    /// enumeration value, an absurd count.
    InvalidArgument = 2,
    /// The case (TOML text, file contents or configuration struct) is malformed or fails
    /// validation; the message names the offending key and the accepted range.
    InvalidConfig = 3,
    /// A file could not be read.
    Io = 4,
    /// A caller-owned buffer is too small; the size needed is reported where the function has a
    /// size output.
    BufferTooSmall = 5,
    /// The request does not fit the simulation's state: a saved-state blob from another case,
    /// another library version, truncated or corrupt; or a pair angle asked of a simulation that
    /// does not have exactly two particles.
    InvalidState = 6,
    /// A solver failed to converge or produced a non-finite value; the simulation is left at the
    /// last completed step.
    Solver = 7,
    /// The configuration struct's `size` or `version` is not one this library understands.
    UnsupportedVersion = 8,
    /// A bug in acdep (a Rust panic) was caught at the ABI boundary. The handle involved is
    /// poisoned: every later call on it returns this status; free it.
    Internal = 9,
}

impl AcdepStatus {
    /// The status's name as written in the header (`c"ACDEP_STATUS_OK"`, ...).
    pub fn c_name(self) -> &'static CStr {
        match self {
            AcdepStatus::Ok => c"ACDEP_STATUS_OK",
            AcdepStatus::NullPointer => c"ACDEP_STATUS_NULL_POINTER",
            AcdepStatus::InvalidArgument => c"ACDEP_STATUS_INVALID_ARGUMENT",
            AcdepStatus::InvalidConfig => c"ACDEP_STATUS_INVALID_CONFIG",
            AcdepStatus::Io => c"ACDEP_STATUS_IO",
            AcdepStatus::BufferTooSmall => c"ACDEP_STATUS_BUFFER_TOO_SMALL",
            AcdepStatus::InvalidState => c"ACDEP_STATUS_INVALID_STATE",
            AcdepStatus::Solver => c"ACDEP_STATUS_SOLVER",
            AcdepStatus::UnsupportedVersion => c"ACDEP_STATUS_UNSUPPORTED_VERSION",
            AcdepStatus::Internal => c"ACDEP_STATUS_INTERNAL",
        }
    }

    /// The status's name as written in the header (`"ACDEP_STATUS_OK"`, ...).
    pub fn name(self) -> &'static str {
        self.c_name().to_str().unwrap_or("ACDEP_STATUS_UNKNOWN")
    }

    /// Every status, in value order.
    /// cbindgen:ignore
    pub const ALL: [AcdepStatus; 10] = [
        AcdepStatus::Ok,
        AcdepStatus::NullPointer,
        AcdepStatus::InvalidArgument,
        AcdepStatus::InvalidConfig,
        AcdepStatus::Io,
        AcdepStatus::BufferTooSmall,
        AcdepStatus::InvalidState,
        AcdepStatus::Solver,
        AcdepStatus::UnsupportedVersion,
        AcdepStatus::Internal,
    ];
}

/// A failed call: what to return and what to tell the caller.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Failure {
    pub(crate) status: AcdepStatus,
    pub(crate) message: String,
}

impl Failure {
    pub(crate) fn new(status: AcdepStatus, message: impl Into<String>) -> Self {
        Failure {
            status,
            message: message.into(),
        }
    }

    /// A kernel error, classified by its kind. Configuration errors are [`AcdepStatus::InvalidConfig`];
    /// callers that validate a single argument remap them (see `acdep_sim_set_field`).
    pub(crate) fn from_kernel(error: Error) -> Self {
        let status = match &error {
            Error::Config { .. } => AcdepStatus::InvalidConfig,
            Error::Solver(_) => AcdepStatus::Solver,
            Error::State(_) => AcdepStatus::InvalidState,
            Error::Io(_) => AcdepStatus::Io,
        };
        Failure::new(status, error.to_string())
    }
}

/// Result of the body of an exported function.
pub(crate) type FfiResult<T> = Result<T, Failure>;

/// A message as a C string: interior NULs (impossible in our messages, but cheap to rule out)
/// become `?`.
fn c_message(message: &str) -> CString {
    CString::new(message.replace('\0', "?")).unwrap_or_default()
}

thread_local! {
    /// The message of the last failed `acdep_*` call on this thread. Thread-local, so no handle
    /// and no global is shared between threads.
    static LAST_ERROR: RefCell<CString> = RefCell::new(CString::default());
}

fn record_thread_error(message: &CString) {
    LAST_ERROR.with(|slot| *slot.borrow_mut() = message.clone());
}

/// Pointer to this thread's last error message (valid until the next failure on this thread).
pub(crate) fn thread_error_ptr() -> *const c_char {
    LAST_ERROR.with(|slot| slot.borrow().as_ptr())
}

/// The message carried by a caught panic.
fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "(no message)".to_string()
    }
}

fn internal(function: &str, payload: &(dyn std::any::Any + Send)) -> Failure {
    Failure::new(
        AcdepStatus::Internal,
        format!(
            "{function}: internal error (a bug in acdep, please report it): {}",
            panic_message(payload)
        ),
    )
}

/// Runs the body of a function without a handle (constructors, free functions). A failure is
/// recorded in this thread's slot.
pub(crate) fn guard(function: &str, body: impl FnOnce() -> FfiResult<()>) -> AcdepStatus {
    let outcome =
        catch_unwind(AssertUnwindSafe(body)).unwrap_or_else(|p| Err(internal(function, &*p)));
    match outcome {
        Ok(()) => AcdepStatus::Ok,
        Err(failure) => {
            let message = c_message(&prefixed(function, &failure.message));
            record_thread_error(&message);
            failure.status
        }
    }
}

fn prefixed(function: &str, message: &str) -> String {
    if message.starts_with(function) {
        message.to_string()
    } else {
        format!("{function}: {message}")
    }
}

/// The opaque simulation handle behind `AcdepSim *`.
///
/// One handle must not be used from two threads at the same time without a lock: even the
/// functions that take `const AcdepSim *` record their last error in it. Separate handles are
/// fully independent and may be used from different threads at once.
pub struct AcdepSim {
    pub(crate) sim: Simulation,
    /// Message of the last failed call on this handle.
    last_error: RefCell<CString>,
    /// Set when a panic was caught while this handle was being used.
    poisoned: Cell<bool>,
}

impl AcdepSim {
    pub(crate) fn new(sim: Simulation) -> Self {
        AcdepSim {
            sim,
            last_error: RefCell::new(CString::default()),
            poisoned: Cell::new(false),
        }
    }

    /// Pointer to this handle's last error message (valid until the next failure on the handle or
    /// its release).
    pub(crate) fn error_ptr(&self) -> *const c_char {
        self.last_error.borrow().as_ptr()
    }

    fn fail(&self, function: &str, failure: Failure) -> AcdepStatus {
        let message = c_message(&prefixed(function, &failure.message));
        record_thread_error(&message);
        *self.last_error.borrow_mut() = message;
        failure.status
    }

    fn poisoned_failure(function: &str) -> Failure {
        Failure::new(
            AcdepStatus::Internal,
            format!(
                "{function}: this handle is unusable after an earlier internal error; free it with \
                 acdep_sim_free"
            ),
        )
    }
}

fn null_handle(function: &str) -> Failure {
    Failure::new(
        AcdepStatus::NullPointer,
        format!("{function}: the simulation handle is NULL"),
    )
}

/// Runs the body of a read-only handle function.
///
/// # Safety
/// `sim` is NULL or a live handle from an `acdep_sim_create_*`/`acdep_sim_clone` call, not in use
/// by another thread.
pub(crate) unsafe fn guard_sim(
    function: &str,
    sim: *const AcdepSim,
    body: impl FnOnce(&Simulation) -> FfiResult<()>,
) -> AcdepStatus {
    // SAFETY: per this function's contract `sim` is NULL (handled) or a live, unshared handle.
    let Some(handle) = (unsafe { sim.as_ref() }) else {
        return guard(function, || Err(null_handle(function)));
    };
    if handle.poisoned.get() {
        return handle.fail(function, AcdepSim::poisoned_failure(function));
    }
    match catch_unwind(AssertUnwindSafe(|| body(&handle.sim))) {
        Ok(Ok(())) => AcdepStatus::Ok,
        Ok(Err(failure)) => handle.fail(function, failure),
        Err(payload) => {
            handle.poisoned.set(true);
            handle.fail(function, internal(function, &*payload))
        }
    }
}

/// Runs the body of a handle function that changes the simulation.
///
/// # Safety
/// As [`guard_sim`], and no reference into the handle is alive elsewhere.
pub(crate) unsafe fn guard_sim_mut(
    function: &str,
    sim: *mut AcdepSim,
    body: impl FnOnce(&mut Simulation) -> FfiResult<()>,
) -> AcdepStatus {
    // SAFETY: per this function's contract `sim` is NULL (handled) or a live, unshared handle.
    let Some(handle) = (unsafe { sim.as_mut() }) else {
        return guard(function, || Err(null_handle(function)));
    };
    if handle.poisoned.get() {
        return handle.fail(function, AcdepSim::poisoned_failure(function));
    }
    match catch_unwind(AssertUnwindSafe(|| body(&mut handle.sim))) {
        Ok(Ok(())) => AcdepStatus::Ok,
        Ok(Err(failure)) => handle.fail(function, failure),
        Err(payload) => {
            handle.poisoned.set(true);
            handle.fail(function, internal(function, &*payload))
        }
    }
}

/// Writes `value` through an output pointer, or fails with [`AcdepStatus::NullPointer`].
///
/// # Safety
/// `out` is NULL or valid for a write of one `T`.
pub(crate) unsafe fn write_out<T>(out: *mut T, value: T, name: &str) -> FfiResult<()> {
    if out.is_null() {
        return Err(Failure::new(
            AcdepStatus::NullPointer,
            format!("the output pointer `{name}` is NULL"),
        ));
    }
    // SAFETY: non-null, and valid for a write per this function's contract; `write` does not read
    // or drop the (possibly uninitialised) old value.
    unsafe { out.write(value) };
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn status_values_are_fixed() {
        // These numbers are ABI: changing one breaks every compiled program.
        let values: Vec<i32> = AcdepStatus::ALL.iter().map(|&s| s as i32).collect();
        assert_eq!(values, (0..10).collect::<Vec<_>>());
        assert_eq!(AcdepStatus::Internal.name(), "ACDEP_STATUS_INTERNAL");
    }

    #[test]
    fn a_panic_in_a_handle_function_poisons_the_handle() {
        let case =
            crate::config::Case::from_toml_str(include_str!("../../tests/abi/dipole_pair.toml"))
                .expect("the dipole test case is valid");
        let sim = Simulation::new(case).expect("the dipole test case sets up");
        let handle = Box::into_raw(Box::new(AcdepSim::new(sim)));
        // SAFETY: a live handle, used from this thread only, freed below.
        unsafe {
            let status = guard_sim_mut("acdep_test_mut", handle, |_| panic!("kaput"));
            assert_eq!(status, AcdepStatus::Internal);
            let message = std::ffi::CStr::from_ptr((*handle).error_ptr());
            assert!(message.to_str().unwrap().contains("kaput"));
            // Every later call on the handle is refused, read-only ones included.
            let status = guard_sim("acdep_test_read", handle, |_| Ok(()));
            assert_eq!(status, AcdepStatus::Internal);
            let message = std::ffi::CStr::from_ptr((*handle).error_ptr());
            assert!(
                message.to_str().unwrap().contains("unusable"),
                "{message:?}"
            );
            drop(Box::from_raw(handle));
        }
    }

    #[test]
    fn a_panic_becomes_a_status_and_a_message() {
        let status = guard("acdep_test", || panic!("boom"));
        assert_eq!(status, AcdepStatus::Internal);
        // SAFETY: the thread slot holds a valid NUL-terminated string.
        let message = unsafe { std::ffi::CStr::from_ptr(thread_error_ptr()) };
        let message = message.to_str().unwrap();
        assert!(
            message.starts_with("acdep_test: internal error"),
            "{message}"
        );
        assert!(message.contains("boom"), "{message}");
    }
}
