//! # acdep — AC dielectrophoretic motion of several particles in a viscous fluid
//!
//! A 2D solver kernel for rigid circular particles in an AC field, after the method of
//! *Dielectrophoretic motions of multiple particles under an alternating-current electric field*:
//!
//! * [`electric`]: the complex potential `div(eps~ grad phi~) = 0`, `eps~ = eps - i sigma/omega`,
//!   with a sharp jump of `eps~` across each particle surface, by a sharp-interface finite-volume
//!   method; the time-averaged DEP force and torque from the Maxwell stress tensor.
//! * [`flow`]: Stokes flow on a staggered grid with a direct-forcing immersed-boundary method; the
//!   grand resistance matrix of the particles.
//! * [`particles`] and [`coupling`]: contact forces, the mobility problem and the time stepper that
//!   moves the particles under DEP, hydrodynamic and contact forces.
//!
//! The physics core knows nothing of C or FMI; the C ABI ([`ffi`]) and the FMI 2/3 co-simulation
//! layers ([`fmi`]) wrap [`coupling::Simulation`] and hold no physics. All `unsafe` code lives
//! in those two adapters.
//!
//! Units: SI at every boundary (case files, [`config`], read-outs); nondimensional inside
//! (see [`config::Scales`] and `docs/method.md`).
#![deny(missing_docs)]
// The physics core has no `unsafe`: the lint enforces it, allowed only in the two adapters.
#![deny(unsafe_code)]

pub mod config;
pub mod coupling;
mod dense;
pub mod electric;
pub mod error;
pub mod fidelity;
pub mod flow;
pub mod geometry;
pub mod grid;
mod krylov;
pub mod particles;
pub mod stats;

#[allow(unsafe_code)]
pub mod ffi;
#[allow(unsafe_code)]
pub mod fmi;

pub use config::{Case, CaseConfig};
pub use coupling::{ParticleState, Simulation};
pub use error::{Error, Result};
pub use stats::SolveStats;

/// The crate version, from `Cargo.toml`.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
