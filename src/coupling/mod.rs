//! The coupled DEP particle stepper: the kernel's public face, wrapped as it is by the C ABI and
//! the FMU.
//!
//! A [`Simulation`] owns a validated [`Case`], the solvers and their workspaces (allocated once in
//! [`Simulation::new`]) and the evolving state. Each internal step runs the named phases
//!
//! 1. **potential**: the electric solve for the current positions and frequency (warm-started;
//!    skipped when neither changed),
//! 2. **forces**: the time-averaged DEP force and torque on every particle,
//! 3. **contact**: the short-range repulsion of [`crate::particles::ContactModel`],
//! 4. **mobility**: velocities and angular velocities from the force and torque balance
//!    `R V = F_DEP + F_contact` (the grand resistance matrix `R`, reused while the particles have
//!    hardly moved),
//! 5. **advance**: positions and orientations by a second-order explicit scheme,
//!
//! with an adaptive step. See `docs/dynamics.md` for the equations and the verification.
//!
//! ## Time integration
//! Inertia is negligible (Stokes numbers ~1e-5), so the state is just the configuration `x` and
//! the motion is `dx/dt = s(t) v(x; f)` with `s = (E0 / E_ref)^2` and `v` the velocity at unit
//! amplitude `E_ref` and frequency `f` (DEP and contact forces both scale with `E0^2`; the
//! mobility does not depend on the field). In the field-weighted time `tau = int s dt` this is the
//! autonomous `dx/dtau = v(x; f)`, which we integrate with the variable-step second-order
//! Adams–Bashforth formula
//! `x_{n+1} = x_n + dtau_n [(1 + r/2) v_n - (r/2) v_{n-1}]`, `r = dtau_n / dtau_{n-1}`,
//! one load evaluation per step. A change of amplitude alone changes only `dtau = s dt`, so it
//! keeps the history; the first step and every step after a change of frequency (a new `v`) use
//! Heun's method (explicit trapezoid, two evaluations), so every step is second order.
//!
//! ## Adaptive step
//! `dtau` is the largest value such that (i) no particle centre moves more than
//! `solver.max_displacement_cells` grid spacings, nor a surface point by rotation; (ii) no particle
//! moves more than `solver.max_gap_fraction` of its current smallest gap (to a wall or another
//! particle), so gaps shrink at most geometrically and never close; (iii) it is below the
//! stability limits `0.5 / lambda` with `lambda` the secant estimate `|v_n - v_{n-1}| / |x_n - x_{n-1}|`
//! of the Jacobian of `v`, and `0.2 / (2 k_c m)` with `k_c` the largest contact stiffness and `m`
//! the largest self-mobility; (iv) it at most doubles from one step to the next; (v)
//! `dt = dtau / s` is at most `solver.max_step` (default: [`IDLE_STEP_TIME_UNITS`] time units) and
//! does not pass the `t_end` of [`Simulation::advance_to`], which is hit exactly.

// Index loops over particles read closer to the equations than zipped iterators here.
#![allow(clippy::needless_range_loop)]

mod dipole;
mod drag;
#[allow(dead_code)] // used by the "dns" mobility phase, being wired in
mod linalg;
mod state;

pub use drag::DragTable;

use crate::config::{validate_field, Case, Fidelity, FieldConfig};
use crate::electric::materials::Material;
use crate::error::{Error, Result};
use crate::geometry::Circle;
use crate::grid::Grid;
use crate::particles::{self, BoxDomain, ContactModel};
use crate::stats::SolveStats;
use nalgebra::{Complex, DMatrix, Matrix3, Vector2, Vector3};
use std::sync::Arc;

/// Without `solver.max_step`, the largest internal step, in time units `mu / (eps_f E_ref^2)`.
/// It bounds the step when the particles (nearly) stand still.
pub const IDLE_STEP_TIME_UNITS: f64 = 10.0;

/// One particle's state and loads, SI units (per unit length where a force or torque).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ParticleState {
    /// Centre x (m).
    pub x: f64,
    /// Centre y (m).
    pub y: f64,
    /// Orientation (rad), counter-clockwise, integrated from the angular velocity.
    pub angle: f64,
    /// Velocity x (m/s).
    pub u: f64,
    /// Velocity y (m/s).
    pub v: f64,
    /// Angular velocity (rad/s).
    pub omega: f64,
    /// DEP force x (N/m).
    pub force_x: f64,
    /// DEP force y (N/m).
    pub force_y: f64,
    /// DEP torque (N).
    pub torque: f64,
    /// Real part of the Clausius–Mossotti factor at the current frequency.
    pub cm_re: f64,
    /// Imaginary part of the Clausius–Mossotti factor.
    pub cm_im: f64,
}

/// Statistics of one internal step, phase by phase.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepReport {
    /// Step size taken (s).
    pub dt: f64,
    /// Electric potential solve (iterations 0 when reused or not needed).
    pub potential: SolveStats,
    /// DEP loads (iterations 0: a quadrature or a closed form).
    pub forces: SolveStats,
    /// Contact phase: iterations = number of particle-particle and particle-wall pairs in range.
    pub contact: SolveStats,
    /// Mobility (Stokes) solve, summed over the resistance solves of the step (0 when reused).
    pub mobility: SolveStats,
    /// Load evaluations in this step: 1 (Adams–Bashforth) or 2 (Heun, after a restart).
    pub evaluations: usize,
    /// Smallest surface gap between any two particles or a particle and a wall, after the step (m).
    pub min_gap: f64,
}

/// Loads and velocities of one configuration at unit amplitude (`E0 = E_ref`), nondimensional.
#[derive(Debug, Clone, PartialEq)]
struct Loads {
    /// DEP force and torque `(Fx, Fy, T)` per particle.
    dep: Vec<Vector3<f64>>,
    /// Contact force per particle (torque 0).
    contact: Vec<Vector3<f64>>,
    /// Velocity `(u, v, omega)` per particle, i.e. `dx/dtau`.
    vel: Vec<Vector3<f64>>,
    /// Largest contact stiffness `|dF/dg|` among the active pairs.
    contact_stiffness: f64,
    /// Largest translational self-mobility (diagonal of `R^-1`).
    mobility: f64,
}

impl Loads {
    fn zeros(n: usize) -> Self {
        Loads {
            dep: vec![Vector3::zeros(); n],
            contact: vec![Vector3::zeros(); n],
            vel: vec![Vector3::zeros(); n],
            contact_stiffness: 0.0,
            mobility: 0.0,
        }
    }
}

/// Per-evaluation statistics.
#[derive(Debug, Clone, Copy, Default)]
struct EvalStats {
    potential: SolveStats,
    forces: SolveStats,
    contact: SolveStats,
    mobility: SolveStats,
}

/// Fidelity-specific solvers and caches.
#[derive(Debug, Clone)]
enum Model {
    /// Point dipoles and the tabulated isolated-particle resistance (shared between clones).
    Dipole { drag: Arc<DragTable> },
}

/// Everything that turns a configuration into loads and velocities: constants, solvers and
/// workspaces (allocated once).
#[derive(Debug, Clone)]
struct Physics {
    grid: Grid,
    domain: BoxDomain,
    radii: Vec<f64>,
    fluid: Material,
    materials: Vec<Material>,
    contact: ContactModel,
    /// CM factors at `cm_frequency`.
    cm: Vec<Complex<f64>>,
    cm_frequency: f64,
    model: Model,
    /// Workspace: circles of the configuration being evaluated.
    circles: Vec<Circle>,
    /// Workspace: right-hand side / solution of the mobility problem (3N).
    #[allow(dead_code)]
    rhs: Vec<f64>,
    /// Workspace: resistance matrix and its Cholesky factor (3N x 3N).
    #[allow(dead_code)]
    factor: DMatrix<f64>,
}

impl Physics {
    fn new(case: &Case) -> Result<Self> {
        let cfg = case.config();
        let a = case.scales().length;
        let grid = case.grid();
        let domain = BoxDomain {
            half_width: 0.5 * grid.width(),
            half_height: 0.5 * grid.height(),
        };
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
        let contact = ContactModel::for_grid(grid.h);
        let model =
            match cfg.model.fidelity {
                Fidelity::Dipole => Model::Dipole {
                    drag: Arc::new(temporary_analytic_drag_table(&radii, &domain, grid.h)?),
                },
                Fidelity::Dns => return Err(Error::config(
                    "model.fidelity",
                    "\"dns\" is not available in this build yet (the electric and flow solvers \
                     are being wired in); use \"dipole\"",
                )),
            };
        Ok(Physics {
            grid,
            domain,
            radii,
            fluid,
            materials,
            contact,
            cm: vec![Complex::new(0.0, 0.0); n],
            cm_frequency: f64::NAN,
            model,
            circles: vec![Circle::new(Vector2::zeros(), 1.0); n],
            rhs: vec![0.0; 3 * n],
            factor: DMatrix::zeros(3 * n, 3 * n),
        })
    }

    fn set_frequency(&mut self, frequency: f64) {
        if frequency.to_bits() != self.cm_frequency.to_bits() {
            for (k, m) in self.cm.iter_mut().zip(&self.materials) {
                *k = m.cm_factor(&self.fluid, frequency);
            }
            self.cm_frequency = frequency;
        }
    }

    /// Loads and unit-amplitude velocities of the configuration `pos` at `frequency`.
    fn evaluate(
        &mut self,
        pos: &[Vector2<f64>],
        frequency: f64,
        out: &mut Loads,
    ) -> Result<EvalStats> {
        for ((c, p), r) in self.circles.iter_mut().zip(pos).zip(&self.radii) {
            *c = Circle::new(*p, *r);
        }
        let potential = self.potential(pos, frequency)?;
        let forces = self.forces(pos, out)?;
        let contact = self.contact_phase(out);
        let mobility = self.mobility(pos, out)?;
        Ok(EvalStats {
            potential,
            forces,
            contact,
            mobility,
        })
    }

    /// Phase 1: the electric potential.
    fn potential(&mut self, _pos: &[Vector2<f64>], frequency: f64) -> Result<SolveStats> {
        self.set_frequency(frequency);
        match &mut self.model {
            // The dipole model needs only each particle's K.
            Model::Dipole { .. } => Ok(SolveStats::default()),
        }
    }

    /// Phase 2: DEP force and torque per particle (unit amplitude).
    fn forces(&mut self, pos: &[Vector2<f64>], out: &mut Loads) -> Result<SolveStats> {
        out.dep.iter_mut().for_each(|l| *l = Vector3::zeros());
        match &mut self.model {
            Model::Dipole { .. } => {
                dipole::add_pair_loads(pos, &self.radii, &self.cm, &mut out.dep);
            }
        }
        Ok(SolveStats::default())
    }

    /// Phase 3: short-range contact forces.
    fn contact_phase(&mut self, out: &mut Loads) -> SolveStats {
        out.contact.iter_mut().for_each(|l| *l = Vector3::zeros());
        let report = self
            .contact
            .accumulate(&self.circles, &self.domain, &mut out.contact);
        out.contact_stiffness = report.max_stiffness;
        SolveStats {
            iterations: report.active,
            relative_residual: 0.0,
        }
    }

    /// Phase 4: velocities from `R V = F` (unit amplitude).
    fn mobility(&mut self, pos: &[Vector2<f64>], out: &mut Loads) -> Result<SolveStats> {
        match &self.model {
            Model::Dipole { drag } => {
                // No hydrodynamic interaction: one 3 x 3 system per particle.
                let mut mobility: f64 = 0.0;
                for i in 0..pos.len() {
                    let r = drag.resistance(self.radii[i], pos[i].x, pos[i].y);
                    let inv = r.try_inverse().ok_or_else(|| {
                        Error::Solver(format!("singular single-particle resistance {r}"))
                    })?;
                    out.vel[i] = inv * (out.dep[i] + out.contact[i]);
                    mobility = mobility.max(inv[(0, 0)]).max(inv[(1, 1)]);
                }
                out.mobility = mobility;
                Ok(SolveStats::default())
            }
        }
    }
}

/// TEMPORARY (until the flow solver's single-particle resistance is wired in): a position-
/// independent isolated-particle resistance from closed forms, Faxén's channel drag
/// `4 pi / [ln(1/k) - 0.9157 + 1.7244 k^2 - 1.7302 k^4 + 2.4056 k^6 - 4.5913 k^8]` with
/// `k = a / (H/2)` for translation and the concentric-cylinder torque `4 pi a^2 b^2 / (b^2 - a^2)`
/// with `b = min(W, H)/2` for rotation.
fn temporary_analytic_drag_table(radii: &[f64], domain: &BoxDomain, h: f64) -> Result<DragTable> {
    DragTable::build(
        radii,
        domain.half_width,
        domain.half_height,
        h,
        |a, _x, _y| {
            let k = (a / domain.half_height).min(0.3);
            let faxen = 4.0 * std::f64::consts::PI
                / ((1.0 / k).ln() - 0.9157 + 1.7244 * k.powi(2) - 1.7302 * k.powi(4)
                    + 2.4056 * k.powi(6)
                    - 4.5913 * k.powi(8));
            let b = domain.half_width.min(domain.half_height);
            let rot = 4.0 * std::f64::consts::PI * a * a * b * b / (b * b - a * a);
            Ok(Matrix3::from_diagonal(&Vector3::new(faxen, faxen, rot)))
        },
    )
}

/// Time-integration history (see the module docs).
#[derive(Debug, Clone, PartialEq)]
struct History {
    /// True when `vel_prev`, `pos_prev`, `dtau_prev` belong to the current frequency.
    valid: bool,
    pos_prev: Vec<Vector2<f64>>,
    vel_prev: Vec<Vector3<f64>>,
    dtau_prev: f64,
}

/// A running simulation: a validated [`Case`] and the evolving state.
///
/// ```
/// use acdep::{Case, CaseConfig, Simulation};
/// use acdep::config::Fidelity;
/// let mut cfg = CaseConfig::default_case();
/// cfg.model.fidelity = Fidelity::Dipole;
/// let mut sim = Simulation::new(Case::new(cfg)?)?;
/// sim.advance_to(0.05)?;
/// assert_eq!(sim.time(), 0.05);
/// // The default dissimilar pair at 100 kHz is unlike: it turns away from the field.
/// assert!(sim.pair_angle_degrees().unwrap() > 45.0);
/// # Ok::<(), acdep::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct Simulation {
    case: Case,
    physics: Physics,
    fingerprint: u64,
    // --- evolving state (everything below is saved by `save_state`) ---
    field: FieldConfig,
    time: f64,
    steps: u64,
    pos: Vec<Vector2<f64>>,
    angle: Vec<f64>,
    /// Loads at `pos` and `field.frequency`.
    loads: Loads,
    history: History,
    // --- workspaces ---
    trial_pos: Vec<Vector2<f64>>,
    trial_angle: Vec<f64>,
    mid_pos: Vec<Vector2<f64>>,
    trial_loads: Loads,
    mid_loads: Loads,
    gap_work: Vec<f64>,
    /// SI read-outs, refreshed after every change of state.
    out: Vec<ParticleState>,
}

impl Simulation {
    /// Sets up the solvers for `case` and computes the loads at t = 0.
    pub fn new(case: Case) -> Result<Self> {
        let mut sim = Self::unevaluated(case)?;
        sim.evaluate_current()?;
        sim.refresh_outputs();
        Ok(sim)
    }

    /// Everything but the initial evaluation (shared by `new`).
    fn unevaluated(case: Case) -> Result<Self> {
        let physics = Physics::new(&case)?;
        let a = case.scales().length;
        let cfg = case.config();
        let n = cfg.particles.len();
        let pos: Vec<Vector2<f64>> = cfg
            .particles
            .iter()
            .map(|p| Vector2::new(p.x / a, p.y / a))
            .collect();
        let angle = cfg.particles.iter().map(|p| p.angle).collect();
        let fingerprint =
            state::fnv1a(&[crate::VERSION.as_bytes(), cfg.to_toml_string().as_bytes()]);
        Ok(Simulation {
            field: cfg.field,
            fingerprint,
            time: 0.0,
            steps: 0,
            angle,
            loads: Loads::zeros(n),
            history: History {
                valid: false,
                pos_prev: pos.clone(),
                vel_prev: vec![Vector3::zeros(); n],
                dtau_prev: 0.0,
            },
            trial_pos: pos.clone(),
            trial_angle: vec![0.0; n],
            mid_pos: pos.clone(),
            trial_loads: Loads::zeros(n),
            mid_loads: Loads::zeros(n),
            gap_work: vec![0.0; n],
            out: vec![ParticleState::default(); n],
            pos,
            physics,
            case,
        })
    }

    fn evaluate_current(&mut self) -> Result<EvalStats> {
        self.physics
            .evaluate(&self.pos, self.field.frequency, &mut self.loads)
    }

    /// The case this simulation was built from.
    pub fn case(&self) -> &Case {
        &self.case
    }

    /// Simulated time (s).
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Internal steps taken since the start.
    pub fn steps_taken(&self) -> u64 {
        self.steps
    }

    /// The applied field now.
    pub fn field(&self) -> FieldConfig {
        self.field
    }

    /// `s = (E0 / E_ref)^2`: the factor on every load and velocity of [`Loads`].
    fn amplitude_factor(&self) -> f64 {
        let e = self.field.amplitude / self.case.scales().field;
        e * e
    }

    /// Changes the applied field from the next step on. Amplitude >= 0 (V/m, peak), frequency > 0
    /// (Hz). A change of amplitude only rescales the loads; a change of frequency re-solves the
    /// potential now (so that the read-outs match the new field) and restarts the time integration.
    /// On error the field is unchanged.
    pub fn set_field(&mut self, amplitude: f64, frequency: f64) -> Result<()> {
        let field = FieldConfig {
            amplitude,
            frequency,
        };
        validate_field(&field)?;
        if frequency.to_bits() != self.field.frequency.to_bits() {
            match self
                .physics
                .evaluate(&self.pos, frequency, &mut self.trial_loads)
            {
                Ok(_) => {
                    std::mem::swap(&mut self.loads, &mut self.trial_loads);
                    self.history.valid = false;
                }
                Err(e) => {
                    // Leave the K of the old frequency in place for the read-outs.
                    self.physics.set_frequency(self.field.frequency);
                    return Err(e);
                }
            }
        }
        self.field = field;
        self.refresh_outputs();
        Ok(())
    }

    /// Takes one adaptive internal step.
    pub fn step(&mut self) -> Result<StepReport> {
        self.step_bounded(f64::INFINITY)
    }

    /// Advances to exactly `t_end` (s) with as many internal steps as needed; the last step is
    /// shortened to land on `t_end`.
    pub fn advance_to(&mut self, t_end: f64) -> Result<()> {
        if !t_end.is_finite() || t_end < self.time {
            return Err(Error::State(format!(
                "cannot advance to t = {t_end} s from t = {} s",
                self.time
            )));
        }
        while self.time < t_end {
            self.step_bounded(t_end)?;
        }
        Ok(())
    }

    /// One step that does not pass `t_end` (s), landing on it exactly when it is within reach.
    fn step_bounded(&mut self, t_end: f64) -> Result<StepReport> {
        let scales = *self.case.scales();
        let s = self.amplitude_factor();
        let solver = self.case.config().solver.clone();
        let h = self.physics.grid.h;
        let dt_cap = solver
            .max_step
            .map(|dt| dt / scales.time())
            .unwrap_or(IDLE_STEP_TIME_UNITS);
        let remaining = (t_end - self.time) / scales.time();

        // Largest dtau allowed by the displacement and stability rules for the current rates.
        particles::gaps(
            &self.pos,
            &self.physics.radii,
            &self.physics.domain,
            &mut self.gap_work,
        );
        let mut dtau = f64::INFINITY;
        for i in 0..self.pos.len() {
            let v = &self.loads.vel[i];
            let speed = v.xy().norm();
            let surface = self.physics.radii[i] * v[2].abs();
            let lim = (solver.max_displacement_cells * h)
                .min(solver.max_gap_fraction * self.gap_work[i].max(0.0));
            if speed > 0.0 {
                dtau = dtau.min(lim / speed);
            }
            if surface > 0.0 {
                dtau = dtau.min(solver.max_displacement_cells * h / surface);
            }
        }
        if self.loads.contact_stiffness > 0.0 && self.loads.mobility > 0.0 {
            dtau = dtau.min(0.2 / (2.0 * self.loads.contact_stiffness * self.loads.mobility));
        }
        if self.history.valid {
            let (mut dv2, mut dx2) = (0.0, 0.0);
            for i in 0..self.pos.len() {
                dv2 += (self.loads.vel[i].xy() - self.history.vel_prev[i].xy()).norm_squared();
                dx2 += (self.pos[i] - self.history.pos_prev[i]).norm_squared();
            }
            if dx2 > 0.0 && dv2 > 0.0 {
                dtau = dtau.min(0.5 * (dx2 / dv2).sqrt());
            }
            dtau = dtau.min(2.0 * self.history.dtau_prev);
        }
        // In (nondimensional) physical time.
        let mut dt = if s > 0.0 { dtau / s } else { f64::INFINITY };
        dt = dt.min(dt_cap);
        let mut lands = false;
        if dt >= remaining {
            dt = remaining;
            lands = true;
        }
        if s == 0.0 {
            // No field: nothing moves, time passes.
            return Ok(self.commit_idle(dt, lands, t_end));
        }

        // Try the step; halve it when the actual displacement breaks a rule (rare).
        for _attempt in 0..40 {
            if let Some(mut report) = self.try_step(s * dt)? {
                self.commit_step(s * dt);
                let dt_si = if lands {
                    t_end - self.time
                } else {
                    dt * scales.time()
                };
                self.time = if lands { t_end } else { self.time + dt_si };
                self.steps += 1;
                report.dt = dt_si;
                report.min_gap = self.refresh_outputs() * scales.length;
                return Ok(report);
            }
            dt *= 0.5;
            lands = false;
        }
        Err(Error::Solver(
            "no admissible time step: the particles are pushed together faster than the \
             displacement rules allow"
                .into(),
        ))
    }

    fn commit_idle(&mut self, dt: f64, lands: bool, t_end: f64) -> StepReport {
        let scales = *self.case.scales();
        let dt_si = if lands {
            t_end - self.time
        } else {
            dt * scales.time()
        };
        self.time = if lands { t_end } else { self.time + dt_si };
        self.steps += 1;
        let min_gap = self.refresh_outputs() * scales.length;
        StepReport {
            dt: dt_si,
            min_gap,
            ..Default::default()
        }
    }

    /// True when moving from `self.pos` to `new` keeps every displacement within 1.25 times its
    /// limit (the step was sized with the current rates; AB2 extrapolation may exceed it a little)
    /// and every gap positive.
    fn admissible(&mut self, new: &[Vector2<f64>]) -> bool {
        let solver = &self.case.config().solver;
        let h = self.physics.grid.h;
        let r = &self.physics.radii;
        let d = &self.physics.domain;
        particles::gaps(&self.pos, r, d, &mut self.gap_work);
        for i in 0..new.len() {
            let lim = (solver.max_displacement_cells * h)
                .min(solver.max_gap_fraction * self.gap_work[i].max(0.0));
            if (new[i] - self.pos[i]).norm() > 1.25 * lim {
                return false;
            }
        }
        particles::gaps(new, r, d, &mut self.gap_work) > 0.0
    }

    /// Computes the trial state of a step `dtau` into the workspaces; `Ok(None)` when the step
    /// breaks a displacement rule and must be shortened.
    fn try_step(&mut self, dtau: f64) -> Result<Option<StepReport>> {
        let n = self.pos.len();
        let f = self.field.frequency;
        let mut report = StepReport::default();
        if self.history.valid {
            // Variable-step Adams–Bashforth 2.
            let r = dtau / self.history.dtau_prev;
            let (c0, c1) = (dtau * (1.0 + 0.5 * r), -dtau * 0.5 * r);
            for i in 0..n {
                let inc = self.loads.vel[i] * c0 + self.history.vel_prev[i] * c1;
                self.trial_pos[i] = self.pos[i] + inc.xy();
                self.trial_angle[i] = self.angle[i] + inc[2];
            }
            let trial = std::mem::take(&mut self.trial_pos);
            let ok = self.admissible(&trial);
            self.trial_pos = trial;
            if !ok {
                return Ok(None);
            }
            let st = self
                .physics
                .evaluate(&self.trial_pos, f, &mut self.trial_loads)?;
            report.evaluations = 1;
            accumulate(&mut report, &st);
        } else {
            // Heun: Euler predictor, trapezoidal corrector.
            for i in 0..n {
                self.mid_pos[i] = self.pos[i] + self.loads.vel[i].xy() * dtau;
            }
            let mid = std::mem::take(&mut self.mid_pos);
            let ok = self.admissible(&mid);
            self.mid_pos = mid;
            if !ok {
                return Ok(None);
            }
            let st1 = self
                .physics
                .evaluate(&self.mid_pos, f, &mut self.mid_loads)?;
            for i in 0..n {
                let inc = (self.loads.vel[i] + self.mid_loads.vel[i]) * (0.5 * dtau);
                self.trial_pos[i] = self.pos[i] + inc.xy();
                self.trial_angle[i] = self.angle[i] + inc[2];
            }
            let trial = std::mem::take(&mut self.trial_pos);
            let ok = self.admissible(&trial);
            self.trial_pos = trial;
            if !ok {
                return Ok(None);
            }
            let st2 = self
                .physics
                .evaluate(&self.trial_pos, f, &mut self.trial_loads)?;
            report.evaluations = 2;
            accumulate(&mut report, &st1);
            accumulate(&mut report, &st2);
        }
        Ok(Some(report))
    }

    /// Makes the trial state current; the old one becomes the history.
    fn commit_step(&mut self, dtau: f64) {
        std::mem::swap(&mut self.history.pos_prev, &mut self.pos);
        std::mem::swap(&mut self.pos, &mut self.trial_pos);
        std::mem::swap(&mut self.angle, &mut self.trial_angle);
        std::mem::swap(&mut self.history.vel_prev, &mut self.loads.vel);
        std::mem::swap(&mut self.loads, &mut self.trial_loads);
        self.history.dtau_prev = dtau;
        self.history.valid = true;
    }

    /// Recomputes the SI read-outs; returns the smallest gap (nondimensional).
    fn refresh_outputs(&mut self) -> f64 {
        let sc = *self.case.scales();
        let s = self.amplitude_factor();
        for i in 0..self.pos.len() {
            let (l, v, k) = (&self.loads.dep[i], &self.loads.vel[i], &self.physics.cm[i]);
            self.out[i] = ParticleState {
                x: self.pos[i].x * sc.length,
                y: self.pos[i].y * sc.length,
                angle: self.angle[i],
                u: s * v[0] * sc.velocity(),
                v: s * v[1] * sc.velocity(),
                omega: s * v[2] / sc.time(),
                force_x: s * l[0] * sc.force(),
                force_y: s * l[1] * sc.force(),
                torque: s * l[2] * sc.torque(),
                cm_re: k.re,
                cm_im: k.im,
            };
        }
        particles::gaps(
            &self.pos,
            &self.physics.radii,
            &self.physics.domain,
            &mut self.gap_work,
        )
    }

    /// Number of particles.
    pub fn particle_count(&self) -> usize {
        self.pos.len()
    }

    /// Particle states and loads now (SI).
    pub fn particles(&self) -> &[ParticleState] {
        &self.out
    }

    /// Smallest surface gap now between any two particles or a particle and a wall (m).
    pub fn min_gap(&self) -> f64 {
        let mut g = 0.0f64;
        let mut first = true;
        let d = &self.physics.domain;
        let r = &self.physics.radii;
        for i in 0..self.pos.len() {
            let w = d.wall_gap(&Circle::new(self.pos[i], r[i]));
            g = if first { w } else { g.min(w) };
            first = false;
            for j in (i + 1)..self.pos.len() {
                g = g.min((self.pos[i] - self.pos[j]).norm() - r[i] - r[j]);
            }
        }
        g * self.case.scales().length
    }

    /// For two particles: the angle (degrees, 0 to 90) between their line of centres and the field.
    pub fn pair_angle_degrees(&self) -> Option<f64> {
        match self.pos.as_slice() {
            [a, b] => {
                let (dx, dy) = (b.x - a.x, b.y - a.y);
                Some(dx.abs().atan2(dy.abs()).to_degrees())
            }
            _ => None,
        }
    }

    /// The evolving state as self-contained, versioned bytes: restoring them (in this or a new
    /// process, into a simulation of the same case and acdep version) and continuing gives results
    /// bit-identical to an uninterrupted run.
    pub fn save_state(&self) -> Vec<u8> {
        let mut w = state::Writer::with_header(self.fingerprint);
        w.f64(self.time);
        w.u64(self.steps);
        w.f64(self.field.amplitude);
        w.f64(self.field.frequency);
        w.vec2s(&self.pos);
        w.f64s(&self.angle);
        w.vec3s(&self.loads.dep);
        w.vec3s(&self.loads.contact);
        w.vec3s(&self.loads.vel);
        w.f64(self.loads.contact_stiffness);
        w.f64(self.loads.mobility);
        w.bool(self.history.valid);
        w.vec2s(&self.history.pos_prev);
        w.vec3s(&self.history.vel_prev);
        w.f64(self.history.dtau_prev);
        match &self.physics.model {
            Model::Dipole { .. } => w.u32(0),
        }
        w.bytes
    }

    /// Restores a state written by [`Simulation::save_state`] of a simulation of the same case.
    /// A blob of another case, another format version or a damaged one is rejected with
    /// [`Error::State`] and leaves this simulation unchanged.
    pub fn restore_state(&mut self, bytes: &[u8]) -> Result<()> {
        let mut r = state::Reader::new(bytes, self.fingerprint)?;
        let mut next = self.clone_state_buffers();
        next.time = r.f64()?;
        next.steps = r.u64()?;
        next.field.amplitude = r.f64()?;
        next.field.frequency = r.f64()?;
        validate_field(&next.field).map_err(|e| Error::State(format!("saved field: {e}")))?;
        r.vec2s(&mut next.pos)?;
        r.f64s(&mut next.angle)?;
        r.vec3s(&mut next.loads.dep)?;
        r.vec3s(&mut next.loads.contact)?;
        r.vec3s(&mut next.loads.vel)?;
        next.loads.contact_stiffness = r.f64()?;
        next.loads.mobility = r.f64()?;
        next.history.valid = r.bool()?;
        r.vec2s(&mut next.history.pos_prev)?;
        r.vec3s(&mut next.history.vel_prev)?;
        next.history.dtau_prev = r.f64()?;
        let model_tag = r.u32()?;
        match (&self.physics.model, model_tag) {
            (Model::Dipole { .. }, 0) => {}
            _ => return Err(Error::State("saved state is of another fidelity".into())),
        }
        r.finish()?;
        let values = [next.time, next.history.dtau_prev];
        if !values.iter().all(|v| v.is_finite())
            || next.pos.iter().any(|p| !p.iter().all(|v| v.is_finite()))
        {
            return Err(Error::State("saved state holds non-finite values".into()));
        }
        // Commit.
        self.time = next.time;
        self.steps = next.steps;
        self.field = next.field;
        self.pos = next.pos;
        self.angle = next.angle;
        self.loads = next.loads;
        self.history = next.history;
        self.physics.set_frequency(self.field.frequency);
        self.refresh_outputs();
        Ok(())
    }

    fn clone_state_buffers(&self) -> SavedParts {
        SavedParts {
            time: self.time,
            steps: self.steps,
            field: self.field,
            pos: self.pos.clone(),
            angle: self.angle.clone(),
            loads: self.loads.clone(),
            history: self.history.clone(),
        }
    }
}

/// The parts of the state read by `restore_state` before they are committed.
struct SavedParts {
    time: f64,
    steps: u64,
    field: FieldConfig,
    pos: Vec<Vector2<f64>>,
    angle: Vec<f64>,
    loads: Loads,
    history: History,
}

fn add_stats(a: &mut SolveStats, b: &SolveStats) {
    a.iterations += b.iterations;
    a.relative_residual = a.relative_residual.max(b.relative_residual);
}

fn accumulate(report: &mut StepReport, st: &EvalStats) {
    add_stats(&mut report.potential, &st.potential);
    add_stats(&mut report.forces, &st.forces);
    report.contact.iterations = report.contact.iterations.max(st.contact.iterations);
    add_stats(&mut report.mobility, &st.mobility);
}
