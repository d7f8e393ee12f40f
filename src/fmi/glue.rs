//! The `unsafe` glue shared by the FMI 2 and FMI 3 entry points ([`super::fmi2`],
//! [`super::fmi3`]): reading C arguments and running a call on an instance with panics caught.
//!
//! Both standards number their statuses alike (`OK` 0, `Warning` 1, `Discard` 2, `Error` 3,
//! `Fatal` 4) and pass them as a C `unsigned int`, so one [`with_model`] serves both.

use super::guard;
use super::model::{CallResult, Model, Status};
use super::variables::LogCategory;
use std::ffi::{c_char, c_uint, c_void, CStr};

/// `fmi2Error` / `fmi3Error`.
pub(super) const ERROR: c_uint = 3;
/// `fmi2Fatal` / `fmi3Fatal`.
pub(super) const FATAL: c_uint = 4;

/// A C string argument as UTF-8, `None` when NULL or not UTF-8.
///
/// # Safety
/// `p` is NULL or points to a NUL-terminated string that outlives `'a`.
pub(super) unsafe fn str_arg<'a>(p: *const c_char) -> Option<&'a str> {
    if p.is_null() {
        None
    } else {
        unsafe { CStr::from_ptr(p) }.to_str().ok()
    }
}

/// The `n` values at `p`; an error naming `what` when `p` is NULL but `n > 0`.
///
/// # Safety
/// `p` is NULL or points to `n` initialised values that outlive `'a`.
pub(super) unsafe fn slice<'a, T>(p: *const T, n: usize, what: &str) -> CallResult<&'a [T]> {
    if n == 0 {
        Ok(&[])
    } else if p.is_null() {
        Err(format!("{what} is NULL but {n} values were announced"))
    } else {
        Ok(unsafe { std::slice::from_raw_parts(p, n) })
    }
}

/// The `n` writable values at `p`; an error naming `what` when `p` is NULL but `n > 0`.
///
/// # Safety
/// `p` is NULL or points to `n` values, writable and not aliased, that outlive `'a`.
pub(super) unsafe fn slice_mut<'a, T>(p: *mut T, n: usize, what: &str) -> CallResult<&'a mut [T]> {
    if n == 0 {
        Ok(&mut [])
    } else if p.is_null() {
        Err(format!("{what} is NULL but {n} values were announced"))
    } else {
        Ok(unsafe { std::slice::from_raw_parts_mut(p, n) })
    }
}

/// Runs `f` on the instance behind `instance` (a `*mut Model` handed out at instantiation),
/// turning `Err` into a logged `Error` (or the status the model's failure handling chose) and a
/// panic into a logged `Fatal`; a NULL instance gives `Error` (nothing can be logged).
///
/// # Safety
/// `instance` is NULL or a live instance of this library, not in use by another thread.
pub(super) unsafe fn with_model(
    instance: *mut c_void,
    function: &'static str,
    f: impl FnOnce(&mut Model) -> CallResult<c_uint>,
) -> c_uint {
    if instance.is_null() {
        return ERROR;
    }
    let model = instance.cast::<Model>();
    match guard(|| {
        let m = unsafe { &mut *model };
        m.trace(|| function.to_string());
        match f(m) {
            Ok(s) => s,
            Err(message) => status(m.fail(function, &message)),
        }
    }) {
        Ok(s) => s,
        Err(panic) => {
            let _ = guard(|| {
                let m = unsafe { &*model };
                m.log(
                    Status::Fatal,
                    LogCategory::Error,
                    &format!("{function}: internal error (a bug): {panic}"),
                );
            });
            FATAL
        }
    }
}

/// The C status code of `s` (the same in FMI 2 and FMI 3).
pub(super) fn status(s: Status) -> c_uint {
    s as c_uint
}
