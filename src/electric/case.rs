//! DEP forces of a validated [`Case`] in SI units: what `acdep forces` prints.

use super::materials::{clausius_mossotti, complex_permittivity};
use super::solver::{ElectricBoundary, ElectricSolver};
use super::stress::DepLoad;
use crate::config::Case;
use crate::error::Result;
use crate::geometry::Circle;
use crate::stats::SolveStats;
use nalgebra::{Complex, Vector2};

/// DEP load of one particle of a case, SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParticleForce {
    /// Time-averaged DEP force per unit length (N/m).
    pub force: Vector2<f64>,
    /// Time-averaged DEP torque per unit length (N), counter-clockwise positive.
    pub torque: f64,
    /// Clausius–Mossotti factor at the case frequency.
    pub cm_factor: Complex<f64>,
}

/// Result of [`case_forces`].
#[derive(Debug, Clone, PartialEq)]
pub struct CaseForces {
    /// One entry per particle, in case order.
    pub particles: Vec<ParticleForce>,
    /// Electric solve statistics.
    pub solver: SolveStats,
    /// Grid size (cells along x, along y).
    pub cells: (usize, usize),
}

/// The particles of a case in nondimensional units and their permittivity ratios
/// `eps~_p / eps~_f` and CM factors at the case frequency.
pub fn case_particles(case: &Case) -> (Vec<Circle>, Vec<Complex<f64>>, Vec<Complex<f64>>) {
    let c = case.config();
    let a = case.scales().length;
    let f = c.field.frequency;
    let fluid = complex_permittivity(c.fluid.relative_permittivity, c.fluid.conductivity, f);
    let mut circles = Vec::with_capacity(c.particles.len());
    let mut ratios = Vec::with_capacity(c.particles.len());
    let mut cm = Vec::with_capacity(c.particles.len());
    for p in &c.particles {
        circles.push(Circle::new(Vector2::new(p.x / a, p.y / a), p.radius / a));
        let eps = complex_permittivity(p.relative_permittivity, p.conductivity, f);
        ratios.push(eps / fluid);
        cm.push(clausius_mossotti(eps, fluid));
    }
    (circles, ratios, cm)
}

/// Solves the electric problem of `case` in its electrode box and returns the DEP force and
/// torque of every particle in SI: force (N/m) = nondimensional force `* eps_f E0^2 a`, torque
/// (N) = nondimensional torque `* eps_f E0^2 a^2`, `E0` the case's field amplitude.
pub fn case_forces(case: &Case) -> Result<CaseForces> {
    let (circles, ratios, cm) = case_particles(case);
    let mut solver = ElectricSolver::new(case.grid(), ElectricBoundary::ElectrodeBox);
    let s = &case.config().solver;
    let stats = solver.solve(&circles, &ratios, s.electric_tolerance, s.max_iterations)?;
    let mut loads = vec![DepLoad::default(); circles.len()];
    solver.dep_loads(&circles, &mut loads);
    let scales = case.scales();
    // The solve is at unit amplitude E_ref; the forces scale with (E0 / E_ref)^2.
    let amp = case.config().field.amplitude / scales.field;
    let (fs, ts) = (scales.force() * amp * amp, scales.torque() * amp * amp);
    Ok(CaseForces {
        particles: loads
            .iter()
            .zip(&cm)
            .map(|(l, k)| ParticleForce {
                force: l.force * fs,
                torque: l.torque * ts,
                cm_factor: *k,
            })
            .collect(),
        solver: stats,
        cells: case.grid_cells(),
    })
}
