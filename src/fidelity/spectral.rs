//! The `"spectral"` fidelity: the physics of `"dns"`, solved exactly for circles.
//!
//! * DEP loads: Fourier–Laurent multipoles on every particle with the electrode box's images
//!   ([`SpectralElectric`], `docs/spectral-electric.md`); the loads in closed form from the
//!   coefficients.
//! * Resistance: Goursat multipoles on every disc, plane-wall images and a precomputed box
//!   correction ([`SpectralStokes`], `docs/spectral-flow.md`).
//!
//! Both choose every particle's expansion order from `[solver] spectral_tolerance` (the target
//! relative error of the loads and of the resistance) and its gaps, capped at
//! `[solver] spectral_max_order`. There is no grid: the case's grid keys only set the resolution
//! of the field read-outs, and the displacement unit of the time step is the fixed length
//! [`STEP_LENGTH`]. The solves are direct functions of the configuration, so the model has no
//! history to save.
//!
//! The stepper reuses the resistance within the radius of [`reuse_radius`] (an estimate, eq. R1
//! of `docs/dynamics.md`, between computations), chosen so that the estimate's error is of the
//! order of the tolerance itself.

use super::{LoadStats, MaterialResponse, Model};
use crate::config::{Case, ResistanceUpdate};
use crate::coupling::state::{Reader, Writer};
use crate::electric::spectral::{SpectralDomain, SpectralElectric, SpectralOptions};
use crate::electric::DepLoad;
use crate::error::Result;
use crate::flow::spectral::{Container, SpectralStokes, SpectralStokesOptions};
use crate::geometry::Circle;
use crate::grid::Grid;
use crate::stats::SolveStats;
use nalgebra::{Complex, DMatrix, Vector2, Vector3};
use std::any::Any;

/// The displacement unit of the stepper's `solver.max_displacement_cells` for `"spectral"`, in
/// smallest radii: the grid spacing of `"dns"` at its customary 16 cells per radius, so that the
/// two fidelities take the same steps on the default case (the default case's time to 85
/// degrees changes by 0.007 % from steps of 0.1 to the default 0.4 units, `docs/dynamics.md`).
pub const STEP_LENGTH: f64 = 1.0 / 16.0;

/// The default resistance reuse radius of `"spectral"` (`a`, and as a fraction of the smallest
/// gap): `tolerance^(1/(p+1))` for an update of polynomial order `p` (`[solver]
/// resistance_update`: frozen 0, linear 1, quadratic 2).
///
/// Why: the estimate of eq. R1 has an error of order `(Delta / l)^(p+1)` relative to `R`, with
/// `Delta` the reuse distance and `l` the length on which `R` varies (about the gap near
/// contact, hence the same fraction of the gap, and about `a` in the far field), so this radius
/// puts that error at the level of the expansions' own truncation error. At the default
/// tolerance 1e-6 and the quadratic update it is 0.01 a and 1 % of the gap. Measured on the
/// default case (`docs/dynamics.md`, "Resistance update"): the trajectory moves by at most 5.1e-6 a
/// and 2.6e-4 degrees against a computation at every evaluation, 100 and 43 times less than
/// halving the default step does, and the time to 85 degrees not at all (to 1e-9); the run's
/// stepping costs 2.3 times less.
pub fn reuse_radius(tolerance: f64, update: ResistanceUpdate) -> f64 {
    let order = match update {
        ResistanceUpdate::Frozen => 0,
        ResistanceUpdate::Linear => 1,
        ResistanceUpdate::Quadratic => 2,
    };
    tolerance.powf(1.0 / f64::from(order + 1))
}

/// Solvers and workspaces of the `"spectral"` fidelity.
pub struct SpectralModel {
    electric: SpectralElectric,
    flow: SpectralStokes,
    /// Workspace: particle centres.
    centers: Vec<Vector2<f64>>,
    /// Workspace: the loads of the electric solver.
    loads: Vec<DepLoad>,
    /// True once the electric solver holds a solution (the field read-outs need one).
    solved: bool,
    /// The default resistance reuse radius ([`reuse_radius`]).
    reuse: f64,
    /// Workspaces of the mobility solve: loads and velocities, 3 per particle.
    flat_loads: Vec<f64>,
    flat_velocities: Vec<f64>,
}

impl std::fmt::Debug for SpectralModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SpectralModel")
            .field("particles", &self.centers.len())
            .field("solved", &self.solved)
            .finish_non_exhaustive()
    }
}

impl SpectralModel {
    /// Precomputes the box's lattice sums (electric) and its correction operator (flow) and
    /// allocates every workspace for the case's particles.
    pub fn new(case: &Case) -> Result<Self> {
        let cfg = case.config();
        let a = case.scales().length;
        let radii: Vec<f64> = cfg.particles.iter().map(|p| p.radius / a).collect();
        let domain = case.box_domain();
        let (half_width, half_height) = (domain.half_width, domain.half_height);
        let (tolerance, max_order) = (cfg.solver.spectral_tolerance, cfg.solver.spectral_max_order);
        let electric = SpectralElectric::new(
            SpectralDomain::ElectrodeBox {
                half_width,
                half_height,
            },
            &radii,
            SpectralOptions {
                tolerance,
                max_order,
            },
        )?;
        let flow = SpectralStokes::new(
            Container::Box {
                half_width,
                half_height,
            },
            &radii,
            SpectralStokesOptions {
                tolerance,
                max_order,
            },
        )?;
        let n = radii.len();
        Ok(SpectralModel {
            electric,
            flow,
            centers: vec![Vector2::zeros(); n],
            loads: vec![DepLoad::default(); n],
            solved: false,
            reuse: reuse_radius(tolerance, cfg.solver.resistance_update),
            flat_loads: vec![0.0; 3 * n],
            flat_velocities: vec![0.0; 3 * n],
        })
    }

    fn set_centers(&mut self, circles: &[Circle]) {
        for (c, circle) in self.centers.iter_mut().zip(circles) {
            *c = circle.center;
        }
    }

    /// Evaluates `f` at the centre of every cell of `grid` (index `j nx + i`).
    fn on_grid<T>(grid: &Grid, out: &mut [T], mut f: impl FnMut(Vector2<f64>) -> T) {
        for j in 0..grid.ny {
            for i in 0..grid.nx {
                out[grid.index(i, j)] = f(grid.cell_center(i, j));
            }
        }
    }
}

impl Model for SpectralModel {
    fn name(&self) -> &'static str {
        "spectral"
    }

    fn dep_loads(
        &mut self,
        circles: &[Circle],
        materials: MaterialResponse<'_>,
        out: &mut [Vector3<f64>],
    ) -> Result<LoadStats> {
        self.set_centers(circles);
        self.solved = false;
        let potential = self.electric.solve(&self.centers, materials.cm)?;
        self.solved = true;
        self.electric.dep_loads(&mut self.loads);
        for (o, l) in out.iter_mut().zip(&self.loads) {
            *o = Vector3::new(l.force.x, l.force.y, l.torque);
        }
        Ok(LoadStats {
            potential,
            forces: SolveStats::default(),
        })
    }

    fn resistance(&mut self, circles: &[Circle], out: &mut DMatrix<f64>) -> Result<SolveStats> {
        self.set_centers(circles);
        // One direct solve: reported as one iteration, so that a step report tells a computed
        // resistance (1) from a reused one (0), as for the iterative `"dns"`.
        let stats = SolveStats {
            iterations: 1,
            ..self.flow.resistance(&self.centers, out)?
        };
        // Symmetric to the solver's accuracy (reciprocal theorem); exactly so for the Cholesky
        // factorisation of the stepper, which reads one triangle.
        let m = out.nrows();
        for i in 0..m {
            for j in 0..i {
                let s = 0.5 * (out[(i, j)] + out[(j, i)]);
                out[(i, j)] = s;
                out[(j, i)] = s;
            }
        }
        Ok(stats)
    }

    fn mobility(
        &mut self,
        circles: &[Circle],
        loads: &[Vector3<f64>],
        out: &mut [Vector3<f64>],
    ) -> Option<Result<SolveStats>> {
        self.set_centers(circles);
        for (f, l) in self.flat_loads.chunks_exact_mut(3).zip(loads) {
            f.copy_from_slice(l.as_slice());
        }
        let solved = self
            .flow
            .mobility(&self.centers, &self.flat_loads, &mut self.flat_velocities);
        for (o, v) in out.iter_mut().zip(self.flat_velocities.chunks_exact(3)) {
            *o = Vector3::new(v[0], v[1], v[2]);
        }
        Some(solved)
    }

    fn step_length(&self) -> f64 {
        STEP_LENGTH
    }

    fn default_resistance_reuse(&self) -> (f64, f64) {
        (self.reuse, self.reuse)
    }

    fn field_magnitude_squared(&self, grid: &Grid, out: &mut [f64]) -> bool {
        if !self.solved || out.len() != grid.cell_count() {
            return false;
        }
        Self::on_grid(grid, out, |p| {
            let e = self.electric.field(p);
            e[0].norm_sqr() + e[1].norm_sqr()
        });
        true
    }

    fn potential(&self, grid: &Grid, out: &mut [Complex<f64>]) -> bool {
        if !self.solved || out.len() != grid.cell_count() {
            return false;
        }
        Self::on_grid(grid, out, |p| self.electric.potential(p));
        true
    }

    fn write_state(&self, _w: &mut Writer) {
        // Direct solves of the configuration: no history.
    }

    fn read_state(&self, _r: &mut Reader) -> Result<Box<dyn Any + Send>> {
        Ok(Box::new(()))
    }

    fn apply_state(&mut self, _saved: Box<dyn Any + Send>) {}
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reuse_radius_puts_the_estimate_error_at_the_tolerance() {
        // (Delta)^(p+1) = tolerance for every update order.
        for tol in [1e-4, 1e-6, 1e-8] {
            for (update, order) in [
                (ResistanceUpdate::Frozen, 1),
                (ResistanceUpdate::Linear, 2),
                (ResistanceUpdate::Quadratic, 3),
            ] {
                let r = reuse_radius(tol, update);
                assert!(
                    (r.powi(order) / tol - 1.0).abs() < 1e-12,
                    "{tol} {update:?}"
                );
            }
        }
        assert!((reuse_radius(1e-6, ResistanceUpdate::Quadratic) - 0.01).abs() < 1e-15);
    }
}
