//! The fidelity levels behind one interface: what turns a configuration into DEP loads and a
//! grand resistance matrix.
//!
//! Every fidelity solves the same physical problem (`docs/method.md`): the same equations,
//! boundary conditions, units and outputs. They differ in how:
//!
//! | fidelity | DEP loads | resistance | module |
//! |---|---|---|---|
//! | `"dns"` | sharp-interface finite volumes, Maxwell stress | immersed-boundary Stokes on the grid, with the lubrication correction of narrow gaps ([`lubrication`]) | [`dns`] |
//! | `"dipole"` | point dipoles (optionally with their electrode-box images) | tabulated isolated-particle drag (optionally first-reflection interactions) | [`dipole`] |
//! | `"spectral"` | multipoles with the electrode box's images, exact for circles | Goursat multipoles with wall images and a box correction | [`spectral`] |
//!
//! The time stepper in [`crate::coupling`] sees only the [`Model`] trait and names no fidelity:
//! [`for_case`] is the one place that picks the module from `[model] fidelity`. What all
//! fidelities share stays outside them: the box geometry and the contact law
//! ([`crate::particles`]), the 3N algebra and the reuse of the resistance (the stepper).
//!
//! [`initial_dep_loads`] and [`initial_resistance`] evaluate a case's initial configuration by
//! the case's own model and return SI values (what `acdep forces` and `acdep resistance` print),
//! so that a front end needs no fidelity-specific code.
//!
//! Everything else here is nondimensional (`docs/method.md`, "Units"): lengths in the smallest radius
//! `a`, loads at the reference amplitude `E_ref`, the resistance in `mu`, `mu a`, `mu a^2`.

pub mod dipole;
pub mod dns;
pub mod lubrication;
pub mod spectral;

pub use dipole::DragTable;

use crate::config::{Case, Fidelity};
use crate::coupling::state::{Reader, Writer};
use crate::electric::case::case_particles;
use crate::electric::ParticleForce;
use crate::error::Result;
use crate::geometry::Circle;
use crate::grid::Grid;
use crate::particles::ContactModel;
use crate::stats::SolveStats;
use nalgebra::{Complex, DMatrix, Vector3};
use std::any::Any;

/// The electric response of the materials at the current frequency, computed once per frequency
/// by the stepper and shared by every fidelity.
#[derive(Debug, Clone, Copy)]
pub struct MaterialResponse<'a> {
    /// The frequency (Hz) these values belong to.
    pub frequency: f64,
    /// Clausius–Mossotti factor `K = (eps~p - eps~f)/(eps~p + eps~f)` per particle.
    pub cm: &'a [Complex<f64>],
    /// Permittivity ratio `eps~p / eps~f` per particle.
    pub permittivity_ratio: &'a [Complex<f64>],
}

/// Statistics of the two electric phases of one load evaluation.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LoadStats {
    /// The potential (a linear solve; zero iterations for a closed form).
    pub potential: SolveStats,
    /// The DEP force and torque (a quadrature or a closed form).
    pub forces: SolveStats,
}

/// One fidelity level: DEP loads and the grand resistance of a configuration (nondimensional).
///
/// Implementations allocate every workspace when they are built, so that [`Model::dep_loads`] and
/// [`Model::resistance`] allocate nothing, and are deterministic: the same configuration gives
/// bit-identical results. State that makes a result depend on the history (a warm start) is
/// written by [`Model::write_state`], so that a restored simulation continues bit-identically.
pub trait Model: std::fmt::Debug + Send {
    /// The fidelity's name as in case files and outputs: `"dns"`, `"dipole"`.
    fn name(&self) -> &'static str;

    /// The time-averaged DEP force and torque `(Fx, Fy, T)` of every particle (`circles`) at unit
    /// amplitude `E_ref`, for the materials' response `materials`.
    fn dep_loads(
        &mut self,
        circles: &[Circle],
        materials: MaterialResponse<'_>,
        out: &mut [Vector3<f64>],
    ) -> Result<LoadStats>;

    /// The grand resistance matrix (3N x 3N, order `p0.ux, p0.uy, p0.omega, p1.ux, ...`,
    /// symmetric positive definite) of the particles `circles` in the box.
    fn resistance(&mut self, circles: &[Circle], out: &mut DMatrix<f64>) -> Result<SolveStats>;

    /// The velocities `out` (`(u, v, omega)` per particle) of `R out = loads` (`(Fx, Fy, T)`
    /// per particle, what the particles exert on the fluid) by the model's own solve for the
    /// velocities, which does not form R (`[solver] mobility = "direct"`); `None` when the model
    /// has none. As [`Model::resistance`], allocates nothing and is deterministic.
    fn mobility(
        &mut self,
        _circles: &[Circle],
        _loads: &[Vector3<f64>],
        _out: &mut [Vector3<f64>],
    ) -> Option<Result<SolveStats>> {
        None
    }

    /// The length on which the model's loads vary discretely, in `a`: the unit of the stepper's
    /// displacement limit `solver.max_displacement_cells` (a grid spacing for grid-based models).
    fn step_length(&self) -> f64;

    /// The resistance reuse tolerance `(absolute in a, relative to the smallest gap)` used when
    /// the case does not set one: `(0, 0)` recomputes it at every evaluation.
    fn default_resistance_reuse(&self) -> (f64, f64);

    /// `|E|^2 / E_ref^2` of the last load evaluation at the centres of the cells of `grid`
    /// (index `j nx + i`); `false` when this model has no field there.
    fn field_magnitude_squared(&self, grid: &Grid, out: &mut [f64]) -> bool;

    /// The complex potential `phi~ / (E_ref a)` of the last load evaluation at the centres of the
    /// cells of `grid` (index `j nx + i`; the phasor of `docs/method.md`, unit amplitude);
    /// `false` when this model has no potential there. For output only (field files); models
    /// without a field solution keep this default.
    fn potential(&self, _grid: &Grid, _out: &mut [Complex<f64>]) -> bool {
        false
    }

    /// Appends the model's own history (what its next result depends on besides the
    /// configuration) to a saved state.
    fn write_state(&self, w: &mut Writer);

    /// Reads and checks what [`Model::write_state`] wrote; changes nothing (so that a damaged
    /// state leaves the simulation as it was). The result goes to [`Model::apply_state`].
    fn read_state(&self, r: &mut Reader) -> Result<Box<dyn Any + Send>>;

    /// Commits a state read by [`Model::read_state`].
    fn apply_state(&mut self, saved: Box<dyn Any + Send>);
}

/// The model of `[model] fidelity`, with its solvers and workspaces for the case's particles;
/// `contact_range` is the contact law's range (`a`): the gaps of particles in contact are of its
/// order, and a model may refuse a case whose discretisation cannot resolve it (`"dns"`).
pub fn for_case(case: &Case, contact_range: f64) -> Result<Box<dyn Model>> {
    let cfg = case.config();
    Ok(match cfg.model.fidelity {
        Fidelity::Dns => Box::new(dns::DnsModel::new(case, contact_range)?),
        Fidelity::Dipole => Box::new(dipole::DipoleModel::new(case, contact_range)?),
        Fidelity::Spectral => Box::new(spectral::SpectralModel::new(case)?),
    })
}

/// The model of `[model] fidelity` for evaluating one configuration (no time stepping): as
/// [`for_case`] with the case's contact law, except that `"dns"` does not refuse a grid that
/// cannot resolve the contact range, a check that concerns only the dynamics of particles in
/// contact (`docs/dynamics.md`, "Contact model"). Used by [`initial_dep_loads`] and
/// [`initial_resistance`], so `acdep forces` and `acdep resistance` work on any valid grid.
fn for_one_configuration(case: &Case) -> Result<Box<dyn Model>> {
    Ok(match case.config().model.fidelity {
        Fidelity::Dns => Box::new(dns::DnsModel::for_one_configuration(case)),
        _ => for_case(case, ContactModel::for_case(case).range)?,
    })
}

/// The DEP loads of a case's initial configuration by the case's own fidelity, in SI: what
/// `acdep forces` prints. Built by [`initial_dep_loads`].
pub struct InitialLoads {
    /// The fidelity that computed them (`"dns"`, `"dipole"`, ...): [`Model::name`].
    pub model: &'static str,
    /// Per particle, in case order: force (N/m), torque (N) at the case's amplitude, and the
    /// Clausius–Mossotti factor at the case's frequency.
    pub particles: Vec<ParticleForce>,
    /// Statistics of the potential and the force phases.
    pub stats: LoadStats,
    /// The case's grid (cells along x, along y): the grid of [`InitialLoads::potential`].
    pub cells: (usize, usize),
    evaluated: Box<dyn Model>,
    grid: Grid,
    /// `E0 a` (V): the SI unit of the nondimensional potential at the case's amplitude.
    potential_unit: f64,
    /// `E0` (V/m).
    amplitude: f64,
}

impl std::fmt::Debug for InitialLoads {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("InitialLoads")
            .field("model", &self.model)
            .field("particles", &self.particles)
            .field("stats", &self.stats)
            .field("cells", &self.cells)
            .finish_non_exhaustive()
    }
}

impl InitialLoads {
    /// The complex potential (V, peak phasor at the case's amplitude) at the cell centres of the
    /// case's grid (index `j nx + i`); `None` when the model has no potential (`"dipole"`) or
    /// `out` is not one value per cell.
    pub fn potential(&self, out: &mut [Complex<f64>]) -> Option<()> {
        if out.len() != self.grid.cell_count() || !self.evaluated.potential(&self.grid, out) {
            return None;
        }
        out.iter_mut().for_each(|v| *v *= self.potential_unit);
        Some(())
    }

    /// `|E|^2` (V^2/m^2, at the case's amplitude) at the cell centres of the case's grid; `None`
    /// when the model has no field (`"dipole"`) or `out` is not one value per cell.
    pub fn field_magnitude_squared(&self, out: &mut [f64]) -> Option<()> {
        if out.len() != self.grid.cell_count()
            || !self.evaluated.field_magnitude_squared(&self.grid, out)
        {
            return None;
        }
        let e2 = self.amplitude * self.amplitude;
        out.iter_mut().for_each(|v| *v *= e2);
        Some(())
    }
}

/// Builds the case's model (as the stepper does, with [`for_case`], but without the `"dns"`
/// check of the contact range: no particle moves into contact here) and evaluates the DEP loads
/// of the case's initial configuration at the case's field, converted to SI: force (N/m) =
/// nondimensional force `* eps_f E_ref^2 a * (E0/E_ref)^2`, torque (N) likewise with `a^2`
/// (`docs/method.md`, "Units"). Works for every fidelity, so a new one needs no caller changes.
pub fn initial_dep_loads(case: &Case) -> Result<InitialLoads> {
    let (circles, ratios, cm) = case_particles(case);
    let grid = case.grid();
    let mut model = for_one_configuration(case)?;
    let mut loads = vec![Vector3::zeros(); circles.len()];
    let response = MaterialResponse {
        frequency: case.config().field.frequency,
        cm: &cm,
        permittivity_ratio: &ratios,
    };
    let stats = model.dep_loads(&circles, response, &mut loads)?;
    let scales = case.scales();
    let amplitude = case.config().field.amplitude;
    let s = (amplitude / scales.field).powi(2);
    let (force, torque) = (scales.force() * s, scales.torque() * s);
    if loads.iter().any(|l| l.iter().any(|v| !v.is_finite())) {
        return Err(crate::error::Error::Solver(format!(
            "the {} model gave a non-finite DEP load",
            model.name()
        )));
    }
    Ok(InitialLoads {
        model: model.name(),
        particles: loads
            .iter()
            .zip(&cm)
            .map(|(l, k)| ParticleForce {
                force: nalgebra::Vector2::new(l[0], l[1]) * force,
                torque: l[2] * torque,
                cm_factor: *k,
            })
            .collect(),
        stats,
        cells: case.grid_cells(),
        evaluated: model,
        grid,
        potential_unit: amplitude * scales.length,
        amplitude,
    })
}

/// The grand resistance matrix of a case's initial configuration by the case's own fidelity, in
/// SI: what `acdep resistance` prints. Built by [`initial_resistance`].
#[derive(Debug, Clone, PartialEq)]
pub struct InitialResistance {
    /// The fidelity that computed it: [`Model::name`].
    pub model: &'static str,
    /// `3N x 3N`, order `p0.ux, p0.uy, p0.omega, p1.ux, ...`: `R_ij mu a^k` with `k` the number
    /// of rotational indices, so translation-translation entries in Pa s (force per length per
    /// velocity), mixed entries in Pa s m, rotation-rotation entries in N s (torque per length
    /// per angular velocity in rad/s).
    pub matrix: DMatrix<f64>,
    /// Statistics of the model's solves (zero iterations for a closed form or a table).
    pub stats: SolveStats,
    /// The case's grid (cells along x, along y).
    pub cells: (usize, usize),
}

/// Builds the case's model (as [`initial_dep_loads`] does) and computes the grand resistance of
/// the case's initial configuration, converted to SI (see [`InitialResistance::matrix`]).
pub fn initial_resistance(case: &Case) -> Result<InitialResistance> {
    let (circles, _, _) = case_particles(case);
    let n = circles.len();
    let mut model = for_one_configuration(case)?;
    let mut r = DMatrix::zeros(3 * n, 3 * n);
    let stats = model.resistance(&circles, &mut r)?;
    let (mu, a) = (case.scales().viscosity, case.scales().length);
    let matrix = DMatrix::from_fn(3 * n, 3 * n, |i, j| {
        let k = (i % 3 == 2) as i32 + (j % 3 == 2) as i32;
        r[(i, j)] * mu * a.powi(k)
    });
    if matrix.iter().any(|v| !v.is_finite()) {
        return Err(crate::error::Error::Solver(format!(
            "the {} model gave a non-finite resistance matrix",
            model.name()
        )));
    }
    Ok(InitialResistance {
        model: model.name(),
        matrix,
        stats,
        cells: case.grid_cells(),
    })
}
