//! The exported `acdep_*` functions: creation, field control, stepping, read-out, copies, release.
//!
//! Each function checks its pointers, converts its arguments, calls one method of
//! [`Simulation`] and converts the answer; the body runs inside one of the guards of
//! [`super::status`], which catches panics and records the error message.

use std::ffi::{c_char, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::PathBuf;

use crate::config::{Case, CaseConfig};
use crate::coupling::Simulation;

use super::status::{
    guard, guard_sim, guard_sim_mut, thread_error_ptr, write_out, AcdepSim, AcdepStatus, Failure,
    FfiResult,
};
use super::types::{
    AcdepConfig, AcdepParticle, AcdepParticleSpec, AcdepStepReport, ACDEP_MAX_PARTICLES,
};

fn null(name: &str) -> Failure {
    Failure::new(
        AcdepStatus::NullPointer,
        format!("the argument `{name}` is NULL"),
    )
}

/// Reads a NUL-terminated C string argument.
///
/// # Safety
/// `ptr` is NULL or points to a NUL-terminated string that stays alive during the call.
unsafe fn c_str<'a>(ptr: *const c_char, name: &str) -> FfiResult<&'a CStr> {
    if ptr.is_null() {
        return Err(null(name));
    }
    // SAFETY: non-null and NUL-terminated per this function's contract.
    Ok(unsafe { CStr::from_ptr(ptr) })
}

fn utf8<'a>(text: &'a CStr, name: &str) -> FfiResult<&'a str> {
    text.to_str().map_err(|e| {
        Failure::new(
            AcdepStatus::InvalidArgument,
            format!("the argument `{name}` is not valid UTF-8: {e}"),
        )
    })
}

/// Builds a handle from a case, writing it to `*out` (NULL on failure).
///
/// # Safety
/// `out` is NULL or valid for a write of one pointer.
unsafe fn create(
    function: &str,
    out: *mut *mut AcdepSim,
    make: impl FnOnce() -> FfiResult<Case>,
) -> AcdepStatus {
    guard(function, || {
        if out.is_null() {
            return Err(null("out"));
        }
        // SAFETY: non-null and valid for a write per this function's contract. Cleared first so
        // that `*out` is NULL whatever happens below.
        unsafe { out.write(std::ptr::null_mut()) };
        let case = make()?;
        let sim = Simulation::new(case).map_err(Failure::from_kernel)?;
        let handle = Box::into_raw(Box::new(AcdepSim::new(sim)));
        // SAFETY: as above.
        unsafe { out.write(handle) };
        Ok(())
    })
}

/// Creates a simulation of the built-in default case (a dissimilar pair of 5 um particles in
/// water, 15 um apart at 45 degrees to the field, 50 kV/m at 100 kHz, `fidelity = "dns"`).
///
/// On success `*out` is a new handle, released with [`acdep_sim_free`]; on failure `*out` is
/// NULL and [`acdep_last_error`] says why.
///
/// # Safety
/// `out` is NULL or valid for a write of one pointer.
#[no_mangle]
pub unsafe extern "C" fn acdep_sim_create_default(out: *mut *mut AcdepSim) -> AcdepStatus {
    // SAFETY: forwarded contract.
    unsafe { create("acdep_sim_create_default", out, || Ok(Case::default_case())) }
}

/// Creates a simulation from a TOML case (the format of `examples/cases/two_particles.toml`).
///
/// Errors: `ACDEP_STATUS_NULL_POINTER`, `ACDEP_STATUS_INVALID_ARGUMENT` (not UTF-8),
/// `ACDEP_STATUS_INVALID_CONFIG` (malformed TOML, unknown or missing key, value out of range).
/// On failure `*out` is NULL and [`acdep_last_error`] gives the message.
///
/// # Safety
/// `toml` is NULL or a NUL-terminated string; `out` is NULL or valid for a write of one pointer.
#[no_mangle]
pub unsafe extern "C" fn acdep_sim_create_from_toml(
    toml: *const c_char,
    out: *mut *mut AcdepSim,
) -> AcdepStatus {
    // SAFETY: forwarded contract.
    unsafe {
        create("acdep_sim_create_from_toml", out, || {
            let text = utf8(c_str(toml, "toml")?, "toml")?;
            Case::from_toml_str(text).map_err(Failure::from_kernel)
        })
    }
}

/// Creates a simulation from a TOML case file.
///
/// Errors: as [`acdep_sim_create_from_toml`], and `ACDEP_STATUS_IO` when the file cannot be read.
///
/// # Safety
/// `path` is NULL or a NUL-terminated string; `out` is NULL or valid for a write of one pointer.
#[no_mangle]
pub unsafe extern "C" fn acdep_sim_create_from_file(
    path: *const c_char,
    out: *mut *mut AcdepSim,
) -> AcdepStatus {
    // SAFETY: forwarded contract.
    unsafe {
        create("acdep_sim_create_from_file", out, || {
            let path = c_path(c_str(path, "path")?)?;
            let config = CaseConfig::from_file(path).map_err(Failure::from_kernel)?;
            Case::new(config).map_err(Failure::from_kernel)
        })
    }
}

#[cfg(unix)]
fn c_path(path: &CStr) -> FfiResult<PathBuf> {
    // Paths are bytes on Unix: any non-NUL byte string is a valid path.
    use std::os::unix::ffi::OsStrExt;
    Ok(PathBuf::from(std::ffi::OsStr::from_bytes(path.to_bytes())))
}

#[cfg(not(unix))]
fn c_path(path: &CStr) -> FfiResult<PathBuf> {
    Ok(PathBuf::from(utf8(path, "path")?))
}

/// Fills `*config` with defaults: `size` and `version` of this header, the default case's
/// domain, fluid, field and fidelity, and no particles. `size` is `sizeof *config` as the
/// caller's header declares it.
///
/// Errors: `ACDEP_STATUS_NULL_POINTER`, `ACDEP_STATUS_UNSUPPORTED_VERSION` (a `size` this
/// library does not know; nothing is written then).
///
/// # Safety
/// `config` is NULL or valid for a write of `size` bytes.
#[no_mangle]
pub unsafe extern "C" fn acdep_config_init(config: *mut AcdepConfig, size: usize) -> AcdepStatus {
    guard("acdep_config_init", || {
        if config.is_null() {
            return Err(null("config"));
        }
        let defaults = AcdepConfig {
            size,
            ..AcdepConfig::defaults()
        };
        AcdepConfig::check_header(size, defaults.version)?;
        // SAFETY: non-null, and `size` (checked equal to ours) bytes are writable per the contract.
        unsafe { config.write(defaults) };
        Ok(())
    })
}

/// Creates a simulation from a plain C configuration (see [`AcdepConfig`]). The particle array is
/// read during the call only.
///
/// Errors: `ACDEP_STATUS_NULL_POINTER` (`config`, `out`, or `particles` with a non-zero count),
/// `ACDEP_STATUS_UNSUPPORTED_VERSION` (`size`/`version`), `ACDEP_STATUS_INVALID_ARGUMENT`
/// (unknown fidelity, more than `ACDEP_MAX_PARTICLES` particles), `ACDEP_STATUS_INVALID_CONFIG`
/// (a value out of range, overlapping particles, a particle outside the box, a grid too coarse or
/// too large).
///
/// # Safety
/// `config` is NULL or points to an `AcdepConfig` of at least `config->size` readable bytes whose
/// `particles` array holds `particle_count` elements; `out` is NULL or valid for a write.
#[no_mangle]
pub unsafe extern "C" fn acdep_sim_create_from_config(
    config: *const AcdepConfig,
    out: *mut *mut AcdepSim,
) -> AcdepStatus {
    // SAFETY: forwarded contract.
    unsafe {
        create("acdep_sim_create_from_config", out, || {
            if config.is_null() {
                return Err(null("config"));
            }
            // Read the leading `size` and `version` first: only they are sure to exist in a
            // struct from another header version.
            let size = std::ptr::addr_of!((*config).size).read_unaligned();
            let version = std::ptr::addr_of!((*config).version).read_unaligned();
            AcdepConfig::check_header(size, version)?;
            // SAFETY: the caller's struct has our size, so it is a whole `AcdepConfig`.
            let raw = config.read_unaligned();
            if raw.particle_count > ACDEP_MAX_PARTICLES {
                return Err(Failure::new(
                    AcdepStatus::InvalidArgument,
                    format!(
                        "config.particle_count is {}: at most {ACDEP_MAX_PARTICLES} particles",
                        raw.particle_count
                    ),
                ));
            }
            let particles: &[AcdepParticleSpec] =
                match (raw.particles.is_null(), raw.particle_count) {
                    (_, 0) => &[],
                    (true, _) => return Err(null("config.particles")),
                    // SAFETY: non-null, `particle_count` elements per the contract, count bounded.
                    (false, n) => std::slice::from_raw_parts(raw.particles, n),
                };
            let case_config = raw.case_config(particles)?;
            Case::new(case_config).map_err(Failure::from_kernel)
        })
    }
}

/// Releases a handle. NULL is accepted and ignored. The handle must not be used afterwards.
///
/// # Safety
/// `sim` is NULL or a handle from this library that has not been freed yet.
#[no_mangle]
pub unsafe extern "C" fn acdep_sim_free(sim: *mut AcdepSim) {
    if sim.is_null() {
        return;
    }
    // A panic in a destructor must not unwind into C; there is nothing to report it to.
    let _ = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: a live handle made by `Box::into_raw`, released exactly once per the contract.
        drop(unsafe { Box::from_raw(sim) });
    }));
}

/// Creates an independent copy of a simulation (case, field, time, particles, solver state): both
/// evolve identically from here under the same calls.
///
/// # Safety
/// `sim` is NULL or a live handle; `out` is NULL or valid for a write of one pointer.
#[no_mangle]
pub unsafe extern "C" fn acdep_sim_clone(
    sim: *const AcdepSim,
    out: *mut *mut AcdepSim,
) -> AcdepStatus {
    if !out.is_null() {
        // SAFETY: valid for a write per the contract; NULL until the copy exists.
        unsafe { out.write(std::ptr::null_mut()) };
    }
    // SAFETY: forwarded contract.
    unsafe {
        guard_sim("acdep_sim_clone", sim, |s| {
            if out.is_null() {
                return Err(null("out"));
            }
            let copy = Box::into_raw(Box::new(AcdepSim::new(s.clone())));
            write_out(out, copy, "out")
        })
    }
}

/// Changes the applied field from the next step on: peak amplitude (V/m, finite, >= 0) and
/// frequency (Hz, finite, > 0). On failure the field is unchanged.
///
/// Errors: `ACDEP_STATUS_NULL_POINTER`, `ACDEP_STATUS_INVALID_ARGUMENT`.
///
/// # Safety
/// `sim` is NULL or a live handle.
#[no_mangle]
pub unsafe extern "C" fn acdep_sim_set_field(
    sim: *mut AcdepSim,
    amplitude: f64,
    frequency: f64,
) -> AcdepStatus {
    // SAFETY: forwarded contract.
    unsafe {
        guard_sim_mut("acdep_sim_set_field", sim, |s| {
            s.set_field(amplitude, frequency).map_err(|e| Failure {
                // The kernel reports a bad field as a configuration error; here it is an argument.
                status: AcdepStatus::InvalidArgument,
                ..Failure::from_kernel(e)
            })
        })
    }
}

/// Reads the applied field: peak amplitude (V/m) and frequency (Hz).
///
/// # Safety
/// `sim` is NULL or a live handle; `amplitude`, `frequency` NULL or valid for a write.
#[no_mangle]
pub unsafe extern "C" fn acdep_sim_get_field(
    sim: *const AcdepSim,
    amplitude: *mut f64,
    frequency: *mut f64,
) -> AcdepStatus {
    // SAFETY: forwarded contract.
    unsafe {
        guard_sim("acdep_sim_get_field", sim, |s| {
            if amplitude.is_null() || frequency.is_null() {
                return Err(null(if amplitude.is_null() {
                    "amplitude"
                } else {
                    "frequency"
                }));
            }
            let field = s.field();
            write_out(amplitude, field.amplitude, "amplitude")?;
            write_out(frequency, field.frequency, "frequency")
        })
    }
}

/// Takes one adaptive internal step. `report` may be NULL; otherwise it receives the step's size
/// and solver statistics.
///
/// Errors: `ACDEP_STATUS_NULL_POINTER` (`sim`), `ACDEP_STATUS_SOLVER`, `ACDEP_STATUS_INVALID_STATE`.
/// On failure the simulation stays at the last completed step.
///
/// # Safety
/// `sim` is NULL or a live handle; `report` is NULL or valid for a write.
#[no_mangle]
pub unsafe extern "C" fn acdep_sim_step(
    sim: *mut AcdepSim,
    report: *mut AcdepStepReport,
) -> AcdepStatus {
    // SAFETY: forwarded contract.
    unsafe {
        guard_sim_mut("acdep_sim_step", sim, |s| {
            let r = s.step().map_err(Failure::from_kernel)?;
            if !report.is_null() {
                write_out(report, AcdepStepReport::from(&r), "report")?;
            }
            Ok(())
        })
    }
}

/// Advances to exactly `t_end` (s) with as many internal steps as needed.
///
/// Errors: `ACDEP_STATUS_NULL_POINTER`, `ACDEP_STATUS_INVALID_ARGUMENT` (`t_end` not finite or
/// before the current time), `ACDEP_STATUS_SOLVER`, `ACDEP_STATUS_INVALID_STATE`. On failure the
/// simulation stays at the last completed internal step.
///
/// # Safety
/// `sim` is NULL or a live handle.
#[no_mangle]
pub unsafe extern "C" fn acdep_sim_advance_to(sim: *mut AcdepSim, t_end: f64) -> AcdepStatus {
    // SAFETY: forwarded contract.
    unsafe {
        guard_sim_mut("acdep_sim_advance_to", sim, |s| {
            if !t_end.is_finite() || t_end < s.time() {
                return Err(Failure::new(
                    AcdepStatus::InvalidArgument,
                    format!(
                        "t_end = {t_end} s is not accepted: must be finite and not before the \
                         current time {} s",
                        s.time()
                    ),
                ));
            }
            s.advance_to(t_end).map_err(Failure::from_kernel)
        })
    }
}

/// Reads the simulated time (s).
///
/// # Safety
/// `sim` is NULL or a live handle; `time` is NULL or valid for a write.
#[no_mangle]
pub unsafe extern "C" fn acdep_sim_time(sim: *const AcdepSim, time: *mut f64) -> AcdepStatus {
    // SAFETY: forwarded contract.
    unsafe { guard_sim("acdep_sim_time", sim, |s| write_out(time, s.time(), "time")) }
}

/// Reads the number of internal steps taken since the start.
///
/// # Safety
/// `sim` is NULL or a live handle; `steps` is NULL or valid for a write.
#[no_mangle]
pub unsafe extern "C" fn acdep_sim_steps_taken(
    sim: *const AcdepSim,
    steps: *mut u64,
) -> AcdepStatus {
    // SAFETY: forwarded contract.
    unsafe {
        guard_sim("acdep_sim_steps_taken", sim, |s| {
            write_out(steps, s.steps_taken(), "steps")
        })
    }
}

/// Reads the number of particles.
///
/// # Safety
/// `sim` is NULL or a live handle; `count` is NULL or valid for a write.
#[no_mangle]
pub unsafe extern "C" fn acdep_sim_particle_count(
    sim: *const AcdepSim,
    count: *mut usize,
) -> AcdepStatus {
    // SAFETY: forwarded contract.
    unsafe {
        guard_sim("acdep_sim_particle_count", sim, |s| {
            write_out(count, s.particle_count(), "count")
        })
    }
}

/// Copies the particle states and DEP loads (SI) into the caller's array of `capacity` elements,
/// in the order of the case's particles.
///
/// Errors: `ACDEP_STATUS_NULL_POINTER`, `ACDEP_STATUS_BUFFER_TOO_SMALL` (`capacity` below
/// [`acdep_sim_particle_count`]; nothing is written).
///
/// # Safety
/// `sim` is NULL or a live handle; `out` is NULL or valid for writes of `capacity` elements.
#[no_mangle]
pub unsafe extern "C" fn acdep_sim_get_particles(
    sim: *const AcdepSim,
    out: *mut AcdepParticle,
    capacity: usize,
) -> AcdepStatus {
    // SAFETY: forwarded contract.
    unsafe {
        guard_sim("acdep_sim_get_particles", sim, |s| {
            if out.is_null() {
                return Err(null("out"));
            }
            let particles = s.particles();
            if capacity < particles.len() {
                return Err(Failure::new(
                    AcdepStatus::BufferTooSmall,
                    format!(
                        "the array holds {capacity} particles but the simulation has {}",
                        particles.len()
                    ),
                ));
            }
            for (n, p) in particles.iter().enumerate() {
                // SAFETY: n < particles.len() <= capacity elements are writable.
                out.add(n).write(AcdepParticle::from(p));
            }
            Ok(())
        })
    }
}

/// Reads the angle (degrees, 0 to 90) between the line of centres of a two-particle simulation and
/// the field direction.
///
/// Errors: `ACDEP_STATUS_NULL_POINTER`, `ACDEP_STATUS_INVALID_STATE` (not exactly two particles).
///
/// # Safety
/// `sim` is NULL or a live handle; `degrees` is NULL or valid for a write.
#[no_mangle]
pub unsafe extern "C" fn acdep_sim_pair_angle(
    sim: *const AcdepSim,
    degrees: *mut f64,
) -> AcdepStatus {
    // SAFETY: forwarded contract.
    unsafe {
        guard_sim("acdep_sim_pair_angle", sim, |s| {
            if degrees.is_null() {
                return Err(null("degrees"));
            }
            let angle = s.pair_angle_degrees().ok_or_else(|| {
                Failure::new(
                    AcdepStatus::InvalidState,
                    format!(
                        "the pair angle needs exactly 2 particles; this simulation has {}",
                        s.particle_count()
                    ),
                )
            })?;
            write_out(degrees, angle, "degrees")
        })
    }
}

/// The message of the last failed call on this handle ("" if none): valid until the next failed
/// call on the handle or its release. For a NULL handle, the message of this thread's last failure.
///
/// # Safety
/// `sim` is NULL or a live handle.
#[no_mangle]
pub unsafe extern "C" fn acdep_sim_last_error(sim: *const AcdepSim) -> *const c_char {
    // SAFETY: NULL or a live handle per the contract.
    let ptr = catch_unwind(AssertUnwindSafe(|| match unsafe { sim.as_ref() } {
        Some(handle) => handle.error_ptr(),
        None => thread_error_ptr(),
    }));
    ptr.unwrap_or(c"acdep_sim_last_error: internal error".as_ptr())
}

/// The message of the last failed `acdep_*` call on the calling thread ("" if none), in particular
/// of a constructor that returned no handle: valid until the next failed call on this thread.
#[no_mangle]
pub extern "C" fn acdep_last_error() -> *const c_char {
    catch_unwind(thread_error_ptr).unwrap_or(c"acdep_last_error: internal error".as_ptr())
}
