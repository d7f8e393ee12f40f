//! FMI 2.0 and FMI 3.0 co-simulation interfaces over [`crate::coupling::Simulation`]: no physics here.
//!
//! * [`variables`]: the one table of variables that drives both model descriptions and the
//!   get/set dispatch.
//! * [`model`]: the version-independent instance (state machine, parameters, inputs, steps,
//!   FMU states), in safe Rust.
//! * [`fmi2`] and [`fmi3`]: the exported C functions (`fmi2*`, `fmi3*`; the two prefixes let one
//!   shared library serve both FMUs), over the argument and instance glue they share (`glue`).
//!   All `unsafe` FMI code is in these three files; every exported function catches panics
//!   ([`guard`]) and never prints to stdout or stderr.
//! * [`model_description`] and [`package`]: the `modelDescription.xml` files and the `.fmu`
//!   archives written by `acdep fmu`.
//!
//! Behaviour common to both versions (documented in the FMUs' `documentation/index.html`):
//! errors are always passed to the logger, even with logging off; invalid inputs (NaN, negative
//! frequency or amplitude) and setting a parameter after initialization return `Error` with a
//! message and leave the instance unchanged; a failed step returns `Error` and leaves the
//! instance in a state from which a saved FMU state can be restored (rollback).

pub mod fmi2;
pub mod fmi3;
mod glue;
pub mod model;
pub mod model_description;
pub mod package;
mod snapshot;
pub mod variables;

use std::cell::{Cell, RefCell};
use std::panic::AssertUnwindSafe;
use std::path::PathBuf;
use std::sync::Once;

thread_local! {
    /// Depth of FMI calls on this thread: panics inside are reported through the FMI logger only.
    static IN_FMI_CALL: Cell<u32> = const { Cell::new(0) };
    /// Message of the last panic caught on this thread.
    static LAST_PANIC: RefCell<String> = const { RefCell::new(String::new()) };
}

static PANIC_HOOK: Once = Once::new();

/// Installs (once per process) a panic hook that keeps panics inside FMI calls off stderr,
/// recording their message for the FMI logger instead; other panics go to the previous hook.
fn install_panic_hook() {
    PANIC_HOOK.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if IN_FMI_CALL.with(Cell::get) > 0 {
                let message = match info.payload().downcast_ref::<&str>() {
                    Some(s) => (*s).to_string(),
                    None => info
                        .payload()
                        .downcast_ref::<String>()
                        .cloned()
                        .unwrap_or_else(|| "unknown panic".into()),
                };
                let location = info
                    .location()
                    .map(|l| format!(" at {}:{}", l.file(), l.line()))
                    .unwrap_or_default();
                LAST_PANIC.with(|p| *p.borrow_mut() = format!("{message}{location}"));
            } else {
                previous(info);
            }
        }));
    });
}

/// Runs `f`, catching any panic: `Err(message)` when it panicked. Every exported FMI function
/// runs its body through this, so no panic unwinds into the importer.
pub fn guard<R>(f: impl FnOnce() -> R) -> Result<R, String> {
    install_panic_hook();
    IN_FMI_CALL.with(|c| c.set(c.get() + 1));
    let result = std::panic::catch_unwind(AssertUnwindSafe(f));
    IN_FMI_CALL.with(|c| c.set(c.get() - 1));
    result.map_err(|_| LAST_PANIC.with(|p| std::mem::take(&mut *p.borrow_mut())))
}

/// The resources directory named by an FMI 2 `fmuResourceLocation` URI: `file:///abs/path`,
/// `file://localhost/abs/path` or `file:/abs/path`, percent-decoded (RFC 3986 section 2.1).
pub fn resource_dir_from_uri(uri: &str) -> Result<PathBuf, String> {
    let rest = if let Some(r) = uri.strip_prefix("file://localhost/") {
        format!("/{r}")
    } else if let Some(r) = uri.strip_prefix("file:///") {
        format!("/{r}")
    } else if let Some(r) = uri.strip_prefix("file:/") {
        if r.starts_with('/') {
            return Err(format!(
                "resource location `{uri}` names a remote host; only local file URIs are supported"
            ));
        }
        format!("/{r}")
    } else {
        return Err(format!(
            "resource location `{uri}` is not a file URI (expected file:///path or file:/path)"
        ));
    };
    let bytes = rest.as_bytes();
    let mut decoded = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' {
            let hex = bytes
                .get(i + 1..i + 3)
                .and_then(|h| std::str::from_utf8(h).ok())
                .and_then(|h| u8::from_str_radix(h, 16).ok())
                .ok_or_else(|| format!("resource location `{uri}` has a malformed %-escape"))?;
            decoded.push(hex);
            i += 3;
        } else {
            decoded.push(bytes[i]);
            i += 1;
        }
    }
    use std::os::unix::ffi::OsStringExt;
    Ok(PathBuf::from(std::ffi::OsString::from_vec(decoded)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn file_uris_of_both_forms_are_percent_decoded() {
        let p = resource_dir_from_uri("file:///tmp/a%20b/res/").unwrap();
        assert_eq!(p, PathBuf::from("/tmp/a b/res/"));
        let p = resource_dir_from_uri("file:/tmp/x%25y/").unwrap();
        assert_eq!(p, PathBuf::from("/tmp/x%y/"));
        let p = resource_dir_from_uri("file://localhost/tmp/r").unwrap();
        assert_eq!(p, PathBuf::from("/tmp/r"));
        assert!(resource_dir_from_uri("http://x/").is_err());
        assert!(resource_dir_from_uri("file://host/x").is_err());
        assert!(resource_dir_from_uri("file:///bad%zz").is_err());
    }

    #[test]
    fn guard_turns_a_panic_into_its_message() {
        let r: Result<(), String> = guard(|| panic!("boom"));
        assert!(r.unwrap_err().contains("boom"));
        assert_eq!(guard(|| 3), Ok(3));
    }
}
