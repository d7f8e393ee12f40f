//! One load evaluation of the stepper: a configuration in, DEP and contact loads, the resistance
//! and the velocities out, through the phases potential -> forces -> contact -> mobility. The
//! fidelity enters only through [`Model`]; the contact law, the reuse of the electric solution
//! and of the resistance, and the 3N algebra are shared by every fidelity.

// Index loops over particles read closer to the equations than zipped iterators here.
#![allow(clippy::needless_range_loop)]

use super::linalg::SpdFactor;
use super::resistance::ResistanceHistory;
use super::state::{Reader, Writer};
use crate::config::Case;
use crate::electric::materials::Material;
use crate::error::{Error, Result};
use crate::fidelity::{self, MaterialResponse, Model};
use crate::geometry::Circle;
use crate::grid::Grid;
use crate::particles::{self, BoxDomain, ContactModel};
use crate::stats::SolveStats;
use nalgebra::{Complex, DMatrix, Vector2, Vector3};

/// Loads and velocities of one configuration at unit amplitude (`E0 = E_ref`), nondimensional.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Loads {
    /// DEP force and torque `(Fx, Fy, T)` per particle.
    pub dep: Vec<Vector3<f64>>,
    /// Contact force per particle (torque 0).
    pub contact: Vec<Vector3<f64>>,
    /// DEP-driven velocity `R^-1 F_e` per particle.
    pub vel_dep: Vec<Vector3<f64>>,
    /// Total velocity `R^-1 (F_e + F_c)` per particle, `(u, v, omega)` (the read-out).
    pub vel: Vec<Vector3<f64>>,
    /// The resistance matrix used (3N x 3N).
    pub resistance: DMatrix<f64>,
    /// Contact stiffness matrix `K = -dF_c/dx` (3N x 3N).
    pub stiffness: DMatrix<f64>,
    /// Whether `resistance` is this configuration's: false when the velocities came from the
    /// model's direct mobility solve (`[solver] mobility = "direct"`, no active contact), and the
    /// step then needs no matrix.
    pub resistance_formed: bool,
}

impl Loads {
    pub fn zeros(n: usize) -> Self {
        Loads {
            dep: vec![Vector3::zeros(); n],
            contact: vec![Vector3::zeros(); n],
            vel_dep: vec![Vector3::zeros(); n],
            vel: vec![Vector3::zeros(); n],
            resistance: DMatrix::zeros(3 * n, 3 * n),
            stiffness: DMatrix::zeros(3 * n, 3 * n),
            resistance_formed: false,
        }
    }

    pub fn write(&self, w: &mut Writer) {
        w.vec3s(&self.dep);
        w.vec3s(&self.contact);
        w.vec3s(&self.vel_dep);
        w.vec3s(&self.vel);
        w.f64s(self.resistance.as_slice());
        w.f64s(self.stiffness.as_slice());
        w.bool(self.resistance_formed);
    }

    pub fn read(&mut self, r: &mut Reader) -> Result<()> {
        r.vec3s(&mut self.dep)?;
        r.vec3s(&mut self.contact)?;
        r.vec3s(&mut self.vel_dep)?;
        r.vec3s(&mut self.vel)?;
        r.f64s(self.resistance.as_mut_slice())?;
        r.f64s(self.stiffness.as_mut_slice())?;
        self.resistance_formed = r.bool()?;
        Ok(())
    }
}

/// Statistics of one evaluation, phase by phase.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct EvalStats {
    pub potential: SolveStats,
    pub forces: SolveStats,
    pub contact: SolveStats,
    pub mobility: SolveStats,
    /// Wall time (s): potential and forces, mobility, contact.
    pub seconds: [f64; 3],
}

/// The DEP loads of the last evaluation and where they were computed: reused, without asking the
/// model, when neither the positions (bit for bit) nor the frequency changed.
#[derive(Debug, Clone, PartialEq)]
struct DepCache {
    valid: bool,
    pos: Vec<Vector2<f64>>,
    frequency: f64,
    loads: Vec<Vector3<f64>>,
}

/// Everything that turns a configuration into loads and velocities: constants, the fidelity's
/// model, the caches and the workspaces (allocated once).
#[derive(Debug)]
pub(super) struct Physics {
    /// The case's grid: the output grid of field read-outs.
    pub grid: Grid,
    pub domain: BoxDomain,
    pub radii: Vec<f64>,
    fluid: Material,
    materials: Vec<Material>,
    contact: ContactModel,
    /// CM factors and permittivity ratios at `response_frequency`.
    pub cm: Vec<Complex<f64>>,
    ratio: Vec<Complex<f64>>,
    response_frequency: f64,
    pub model: Box<dyn Model>,
    /// The resistance reuse tolerance `(absolute in a, relative to the smallest gap)`.
    pub reuse: (f64, f64),
    /// `[solver] mobility` is direct for this fidelity: velocities by the model's mobility solve
    /// where no contact is active.
    direct_mobility: bool,
    dep_cache: DepCache,
    resistance: ResistanceHistory,
    /// Workspace: circles of the configuration being evaluated.
    circles: Vec<Circle>,
    /// Workspace: smallest gaps.
    gaps: Vec<f64>,
    /// Workspace: right-hand side / solution of a 3N system.
    pub rhs: Vec<f64>,
    /// Workspace: a 3N vector.
    pub work: Vec<f64>,
    /// Workspace: the Cholesky factor of a 3N x 3N system.
    pub factor: SpdFactor,
}

impl Physics {
    pub fn new(case: &Case) -> Result<Self> {
        let cfg = case.config();
        let a = case.scales().length;
        let grid = case.grid();
        let domain = case.box_domain();
        let radii: Vec<f64> = cfg.particles.iter().map(|p| p.radius / a).collect();
        let n = radii.len();
        let fluid = Material {
            relative_permittivity: cfg.fluid.relative_permittivity,
            conductivity: cfg.fluid.conductivity,
        };
        let materials = cfg
            .particles
            .iter()
            .map(|p| Material {
                relative_permittivity: p.relative_permittivity,
                conductivity: p.conductivity,
            })
            .collect();
        let contact = ContactModel::for_case(case);
        let model = fidelity::for_case(case, contact.range)?;
        let reuse = match (
            cfg.solver.resistance_reuse_distance,
            cfg.solver.resistance_reuse_gap_fraction,
        ) {
            (None, None) => model.default_resistance_reuse(),
            (absolute, relative) => {
                let (a0, r0) = model.default_resistance_reuse();
                (absolute.unwrap_or(a0), relative.unwrap_or(r0))
            }
        };
        Ok(Physics {
            grid,
            domain,
            radii,
            fluid,
            materials,
            contact,
            cm: vec![Complex::new(0.0, 0.0); n],
            ratio: vec![Complex::new(1.0, 0.0); n],
            response_frequency: f64::NAN,
            model,
            reuse,
            direct_mobility: cfg.solver.mobility.is_direct_for(cfg.model.fidelity),
            dep_cache: DepCache {
                valid: false,
                pos: vec![Vector2::zeros(); n],
                frequency: f64::NAN,
                loads: vec![Vector3::zeros(); n],
            },
            resistance: ResistanceHistory::new(n, cfg.solver.resistance_update),
            circles: vec![Circle::new(Vector2::zeros(), 1.0); n],
            gaps: vec![0.0; n],
            rhs: vec![0.0; 3 * n],
            work: vec![0.0; 3 * n],
            factor: SpdFactor::new(3 * n),
        })
    }

    /// The materials' response at `frequency` (recomputed only when it changes).
    pub fn set_frequency(&mut self, frequency: f64) {
        if frequency.to_bits() != self.response_frequency.to_bits() {
            let fluid = self.fluid.permittivity(frequency);
            for ((k, r), m) in self.cm.iter_mut().zip(&mut self.ratio).zip(&self.materials) {
                *k = m.cm_factor(&self.fluid, frequency);
                *r = m.permittivity(frequency) / fluid;
            }
            self.response_frequency = frequency;
        }
    }

    /// Loads and unit-amplitude velocities of the configuration `pos` at `frequency`: the phases
    /// potential -> forces -> contact -> mobility.
    pub fn evaluate(
        &mut self,
        pos: &[Vector2<f64>],
        frequency: f64,
        out: &mut Loads,
    ) -> Result<EvalStats> {
        let t0 = std::time::Instant::now();
        for ((c, p), r) in self.circles.iter_mut().zip(pos).zip(&self.radii) {
            *c = Circle::new(*p, *r);
        }
        self.set_frequency(frequency);
        let electric = self.electric_phases(pos, frequency, out)?;
        let t1 = std::time::Instant::now();
        let contact = self.contact_phase(out);
        let t2 = std::time::Instant::now();
        let mobility = if self.direct_mobility && contact.iterations == 0 {
            self.direct_mobility_phase(out)?
        } else {
            self.mobility_phase(pos, out)?
        };
        let t3 = std::time::Instant::now();
        Ok(EvalStats {
            potential: electric.potential,
            forces: electric.forces,
            contact,
            mobility,
            seconds: [
                (t1 - t0).as_secs_f64(),
                (t3 - t2).as_secs_f64(),
                (t2 - t1).as_secs_f64(),
            ],
        })
    }

    /// Phases 1 and 2: the potential and the DEP force and torque (unit amplitude), by the
    /// fidelity's model unless the configuration and frequency are those of the last evaluation.
    fn electric_phases(
        &mut self,
        pos: &[Vector2<f64>],
        frequency: f64,
        out: &mut Loads,
    ) -> Result<fidelity::LoadStats> {
        let cache = &mut self.dep_cache;
        let same = cache.valid
            && cache.frequency.to_bits() == frequency.to_bits()
            && cache
                .pos
                .iter()
                .zip(pos)
                .all(|(a, b)| a.x.to_bits() == b.x.to_bits() && a.y.to_bits() == b.y.to_bits());
        if !same {
            cache.valid = false;
            let response = MaterialResponse {
                frequency,
                cm: &self.cm,
                permittivity_ratio: &self.ratio,
            };
            let stats = self
                .model
                .dep_loads(&self.circles, response, &mut cache.loads)?;
            cache.pos.copy_from_slice(pos);
            cache.frequency = frequency;
            cache.valid = true;
            out.dep.copy_from_slice(&cache.loads);
            return Ok(stats);
        }
        out.dep.copy_from_slice(&cache.loads);
        Ok(fidelity::LoadStats::default())
    }

    /// Phase 3: short-range contact forces and their stiffness.
    fn contact_phase(&mut self, out: &mut Loads) -> SolveStats {
        out.contact.iter_mut().for_each(|l| *l = Vector3::zeros());
        out.stiffness.fill(0.0);
        let report = self.contact.accumulate(
            &self.circles,
            &self.domain,
            &mut out.contact,
            Some(&mut out.stiffness),
        );
        SolveStats {
            iterations: report.active,
            relative_residual: 0.0,
        }
    }

    /// Phase 4: the resistance matrix and the velocities `R^-1 F_e`, `R^-1 (F_e + F_c)`. The
    /// matrix is the model's, computed again only when a particle has left its reuse radius
    /// around the last computation (or the update would extrapolate too far); in between it is
    /// estimated from the last computations (eq. R1, [`ResistanceHistory`]). An estimate that is
    /// not positive definite is replaced by a computation.
    fn mobility_phase(&mut self, pos: &[Vector2<f64>], out: &mut Loads) -> Result<SolveStats> {
        let n = pos.len();
        let mut stats = SolveStats::default();
        let estimated = self.resistance.estimate(pos, &mut out.resistance)
            && self
                .factor
                .factor_with(|m| m.copy_from(&out.resistance))
                .is_ok();
        if !estimated {
            let before = self.resistance.count();
            let matrix = self.resistance.begin(pos);
            stats = self.model.resistance(&self.circles, matrix)?;
            out.resistance.copy_from(matrix);
            particles::gaps(pos, &self.radii, &self.domain, &mut self.gaps);
            let (reuse, gaps) = (self.reuse, &self.gaps);
            self.resistance
                .commit(before, |i| reuse.0.min(reuse.1 * gaps[i].max(0.0)));
            self.factor.factor_with(|m| m.copy_from(&out.resistance))?;
        }
        for i in 0..n {
            for k in 0..3 {
                self.rhs[3 * i + k] = out.dep[i][k];
            }
        }
        self.factor.solve_in_place(&mut self.rhs)?;
        for i in 0..n {
            out.vel_dep[i] =
                Vector3::new(self.rhs[3 * i], self.rhs[3 * i + 1], self.rhs[3 * i + 2]);
            for k in 0..3 {
                self.rhs[3 * i + k] = out.dep[i][k] + out.contact[i][k];
            }
        }
        self.factor.solve_in_place(&mut self.rhs)?;
        for i in 0..n {
            out.vel[i] = Vector3::new(self.rhs[3 * i], self.rhs[3 * i + 1], self.rhs[3 * i + 2]);
        }
        out.resistance_formed = true;
        if out.vel.iter().any(|v| !v.iter().all(|x| x.is_finite())) {
            return Err(Error::Solver(
                "the particle velocities are not finite".into(),
            ));
        }
        Ok(stats)
    }

    /// Phase 4 by the model's own mobility solve (`[solver] mobility = "direct"`) for a
    /// configuration without active contacts: `v = R^-1 F_e` without forming R, and the total
    /// velocity is the same (`F_c = 0`). The resistance history is left as it is.
    fn direct_mobility_phase(&mut self, out: &mut Loads) -> Result<SolveStats> {
        let stats = self
            .model
            .mobility(&self.circles, &out.dep, &mut out.vel_dep)
            .ok_or_else(|| {
                Error::Solver(format!(
                    "the \"{}\" fidelity has no direct mobility solve",
                    self.model.name()
                ))
            })??;
        out.vel.copy_from_slice(&out.vel_dep);
        out.resistance_formed = false;
        Ok(stats)
    }

    /// The number of particle-particle and particle-wall pairs within the contact range at `pos`.
    pub fn active_contacts(&self, pos: &[Vector2<f64>]) -> usize {
        self.contact.active_pairs(pos, &self.radii, &self.domain)
    }

    /// `|E|^2 / E_ref^2` at the cell centres of the case's grid from the last evaluation.
    pub fn field_magnitude_squared(&self, out: &mut [f64]) -> bool {
        self.dep_cache.valid && self.model.field_magnitude_squared(&self.grid, out)
    }

    /// `phi~ / (E_ref a)` at the cell centres of the case's grid from the last evaluation.
    pub fn potential(&self, out: &mut [Complex<f64>]) -> bool {
        self.dep_cache.valid && self.model.potential(&self.grid, out)
    }

    /// Appends the caches and the model's history to a saved state.
    pub fn write_state(&self, w: &mut Writer) {
        w.u64(super::state::fnv1a(&[self.model.name().as_bytes()]));
        let d = &self.dep_cache;
        w.bool(d.valid);
        w.vec2s(&d.pos);
        w.f64(d.frequency);
        w.vec3s(&d.loads);
        self.resistance.write(w);
        w.f64(self.reuse.0);
        w.f64(self.reuse.1);
        self.model.write_state(w);
    }

    /// Reads and checks what [`Physics::write_state`] wrote; commits nothing.
    pub fn read_state(&self, r: &mut Reader) -> Result<SavedPhysics> {
        let n = self.radii.len();
        if r.u64()? != super::state::fnv1a(&[self.model.name().as_bytes()]) {
            return Err(Error::State("saved state is of another fidelity".into()));
        }
        let mut dep = DepCache {
            valid: r.bool()?,
            pos: vec![Vector2::zeros(); n],
            frequency: 0.0,
            loads: vec![Vector3::zeros(); n],
        };
        r.vec2s(&mut dep.pos)?;
        dep.frequency = r.f64()?;
        r.vec3s(&mut dep.loads)?;
        let resistance = self.resistance.read(r)?;
        let reuse = (r.f64()?, r.f64()?);
        let model = self.model.read_state(r)?;
        let finite = dep.pos.iter().all(|p| p.x.is_finite() && p.y.is_finite())
            && dep.loads.iter().all(|l| l.iter().all(|v| v.is_finite()))
            && reuse.0.is_finite()
            && reuse.1.is_finite();
        if !finite {
            return Err(Error::State(
                "saved state holds a non-finite cached load or resistance".into(),
            ));
        }
        Ok(SavedPhysics {
            dep,
            resistance,
            reuse,
            model,
        })
    }

    /// Commits a state read by [`Physics::read_state`].
    pub fn apply_state(&mut self, saved: SavedPhysics) {
        self.dep_cache = saved.dep;
        self.resistance = saved.resistance;
        self.reuse = saved.reuse;
        self.model.apply_state(saved.model);
    }
}

/// The stepper-side part of a saved state, read and checked before any of it is committed.
pub(super) struct SavedPhysics {
    dep: DepCache,
    resistance: ResistanceHistory,
    reuse: (f64, f64),
    model: Box<dyn std::any::Any + Send>,
}
