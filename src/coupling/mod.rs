//! The coupled DEP particle stepper: the kernel's public face, wrapped as it is by the C ABI and
//! the FMU.
//!
//! A [`Simulation`] owns a validated [`Case`], the solvers and their workspaces (allocated once in
//! [`Simulation::new`]) and the evolving state. Each internal step runs the named phases
//!
//! 1. **potential**: the electric solve for the current positions and frequency (warm-started by
//!    default; skipped when neither changed),
//! 2. **forces**: the time-averaged DEP force and torque on every particle,
//! 3. **contact**: the short-range repulsion of [`crate::particles::ContactModel`],
//! 4. **mobility**: velocities and angular velocities from the force and torque balance
//!    `R V = F_DEP + F_contact` (the grand resistance matrix `R`, computed when the particles have
//!    moved beyond a tolerance and extrapolated in between; or, with `[solver] mobility` direct
//!    for the fidelity and no active contact, the model's own solve for `V`, which forms no
//!    matrix),
//! 5. **advance**: positions and orientations, second order in the DEP-driven motion,
//!
//! with an adaptive step. See `docs/dynamics.md` for the equations and the verification.
//!
//! ## Time integration
//! Inertia is negligible (Stokes numbers ~1e-5), so the state is the configuration `x` (centres
//! and angles) and `R(x) dx/dt = s(t) [F_e(x; f) + F_c(x)]`, with `s = (E0 / E_ref)^2`, `F_e` the
//! DEP loads and `F_c` the contact forces at unit amplitude `E_ref` (the contact stiffness is
//! scaled with the DEP force scale, so both scale with `E0^2`; `R` does not depend on the field).
//! In the field-weighted time `tau = int s dt` this is autonomous, `R dx/dtau = F_e + F_c`, and a
//! change of amplitude alone only changes `dtau = s dt`. Each step is an IMEX scheme:
//!
//! ```text
//! (R_n + dtau K_n) dx = dtau [R_n w + F_c,n],   w = (1 + r/2) v_n - (r/2) v_{n-1},   r = dtau/dtau_{n-1}
//! ```
//!
//! with `v = R^-1 F_e` the DEP-driven velocity, integrated by the variable-step second-order
//! Adams–Bashforth formula (`w`), and the stiff short-range contact treated linearly implicitly
//! (backward Euler with `K = -dF_c/dx`, the normal contact stiffness, positive semi-definite, so
//! `R + dtau K` is SPD). Without an active contact `K = 0` and the step is plain AB2,
//! `dx = dtau w`, one load evaluation per step; it needs no `R`, so a direct mobility solve
//! (`v = R^-1 F_e` without the matrix) serves it. The contact term is first-order accurate,
//! which only affects how a pair settles on its contact gap; it removes the stability limit `dtau < ~1/(k_c R^-1)` that an
//! explicit treatment of a contact would impose for as long as two particles touch. The first step
//! and the first step after a change of frequency (which changes `F_e`) have no valid history and
//! use `w = v_n` (IMEX Euler) with half the admissible step.
//!
//! ## Adaptive step
//! `dtau` is the largest value such that (i) no particle centre moves more than
//! `solver.max_displacement_cells` grid spacings, nor a surface point by rotation; (ii) no particle
//! moves more than `solver.max_gap_fraction` of its current smallest gap (to a wall or another
//! particle), so gaps shrink at most geometrically and never close; (iii) it is below the
//! stability limit `0.5 / lambda` of AB2, `lambda = |v_n - v_{n-1}| / |x_n - x_{n-1}|` the secant
//! estimate of the Jacobian of the DEP-driven velocity; (iv) it at most doubles from one step to
//! the next; (v) `dt = dtau / s` is at most `solver.max_step` (default: [`IDLE_STEP_TIME_UNITS`]
//! time units) and does not pass the `t_end` of [`Simulation::advance_to`], which is hit exactly.
//! Rules (i) and (ii) are checked again on the actual displacement (which the AB2 extrapolation and
//! the contact correction change), with a tolerance of 25 %, and the step halved if they fail.
//!
//! ## Fidelity
//! The loads and the resistance come from the case's fidelity through
//! [`crate::fidelity::Model`]; the stepper names no fidelity. The model also sets the length unit
//! of rule (i) ([`crate::fidelity::Model::step_length`]: a grid spacing for the grid-based
//! models).
//!
//! ## Reuse
//! * DEP loads: when neither the positions (bit for bit) nor the frequency changed since the last
//!   evaluation, the model is not asked again.
//! * Resistance matrix: computed by the model only when a particle has left its reuse radius
//!   around the last computation, the smaller of `solver.resistance_reuse_distance` radii and
//!   `solver.resistance_reuse_gap_fraction` of the particle's smallest gap at that time (the
//!   resistance varies on the scale of the gap near contact); without these keys, the model's
//!   default ([`crate::fidelity::dns::RESISTANCE_REUSE`] for `"dns"`,
//!   [`crate::fidelity::spectral::reuse_radius`] for `"spectral"`, computed at every evaluation
//!   for `"dipole"`). In between it is extrapolated along the trajectory from the last
//!   computations (`solver.resistance_update`, eq. R1 of `docs/dynamics.md`: quadratic by
//!   default, with an error of third order in the reuse distance where the frozen matrix of
//!   before had one of first order), and computed after all where the estimate is not positive
//!   definite. `docs/dynamics.md` gives the measured accuracy and cost.
//! * Warm starts (`"dns"`: the electric solve by default, the Stokes columns with
//!   `solver.stokes_warm_start`) and the resistance history are part of the saved state, so that a
//!   restored state continues bit-identically in a new process; cold solves start from zero.

// Index loops over particles read closer to the equations than zipped iterators here.
#![allow(clippy::needless_range_loop)]

mod linalg;
mod physics;
mod resistance;
pub mod state;

pub(crate) use linalg::SpdFactor;

use crate::config::{validate_field, Case, FieldConfig};
use crate::error::{Error, Result};
use crate::geometry::Circle;
use crate::particles;
use crate::stats::SolveStats;
use nalgebra::{Complex, Vector2, Vector3};
use physics::{Loads, Physics};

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
    /// Contact phase: `iterations` is the number of particle-particle and particle-wall pairs in
    /// range after the step ([`Simulation::active_contacts`]).
    pub contact: SolveStats,
    /// Mobility (Stokes) solves of the resistance matrix (iterations 0 when it was reused), or
    /// the iterations of the direct mobility solve (`[solver] mobility`).
    pub mobility: SolveStats,
    /// Load evaluations in this step (1, or 0 when the field is off).
    pub evaluations: usize,
    /// Wall time of the phases, seconds: potential (solve and forces), mobility, everything else.
    pub seconds: [f64; 3],
    /// Smallest surface gap between any two particles or a particle and a wall, after the step (m).
    pub min_gap: f64,
}

/// Time-integration history (see the module docs).
#[derive(Debug, Clone, PartialEq)]
struct History {
    /// True when `vel_prev`, `pos_prev`, `dtau_prev` belong to the current frequency.
    valid: bool,
    pos_prev: Vec<Vector2<f64>>,
    vel_prev: Vec<Vector3<f64>>,
    dtau_prev: f64,
    /// The previous step before it was shortened to land on a communication point: the base of
    /// the at-most-doubling rule, so that landing on `t_end` does not shrink the steps after it.
    dtau_unlanded_prev: f64,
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
#[derive(Debug)]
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
    trial_loads: Loads,
    gap_work: Vec<f64>,
    /// SI read-outs, refreshed after every change of state.
    out: Vec<ParticleState>,
}

impl Clone for Simulation {
    /// A simulation in exactly the same state (it evolves bit-identically), with its own solvers.
    fn clone(&self) -> Self {
        let mut copy = Self::unevaluated(self.case.clone())
            .expect("a case that built one simulation builds another");
        copy.restore_state(&self.save_state())
            .expect("a simulation's own state restores");
        copy
    }
}

impl Simulation {
    /// Sets up the solvers for `case` (allocating every workspace) and computes the loads at t = 0.
    pub fn new(case: Case) -> Result<Self> {
        let mut sim = Self::unevaluated(case)?;
        sim.physics
            .evaluate(&sim.pos, sim.field.frequency, &mut sim.loads)?;
        sim.refresh_outputs();
        Ok(sim)
    }

    /// Everything but the initial evaluation.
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
                dtau_unlanded_prev: 0.0,
            },
            trial_pos: pos.clone(),
            trial_angle: vec![0.0; n],
            trial_loads: Loads::zeros(n),
            gap_work: vec![0.0; n],
            out: vec![ParticleState::default(); n],
            pos,
            physics,
            case,
        })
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
    /// (Hz). A change of amplitude only rescales the loads; a change of frequency re-evaluates
    /// the loads now (so that the read-outs match the new field) and restarts the time
    /// integration. On error the field and the state are unchanged.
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
                    self.physics.set_frequency(self.field.frequency);
                    return Err(e);
                }
            }
        }
        self.field = field;
        self.refresh_outputs();
        Ok(())
    }

    /// Changes the reuse tolerance of the resistance matrix (module docs, "Reuse"):
    /// `absolute` in particle radii, `relative` as a fraction of the smallest gap; `(0, 0)`
    /// recomputes it at every evaluation. For convergence studies; it takes effect at the next
    /// recomputation. Errors for negative or non-finite values.
    pub fn set_resistance_reuse(&mut self, absolute: f64, relative: f64) -> Result<()> {
        if !(absolute.is_finite() && relative.is_finite() && absolute >= 0.0 && relative >= 0.0) {
            return Err(Error::State(format!(
                "resistance reuse tolerance ({absolute}, {relative}) must be finite and >= 0"
            )));
        }
        self.physics.reuse = (absolute, relative);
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

    /// Like [`Simulation::advance_to`], calling `on_step` after every internal step.
    pub fn advance_to_with(
        &mut self,
        t_end: f64,
        mut on_step: impl FnMut(&Simulation, &StepReport),
    ) -> Result<()> {
        if !t_end.is_finite() || t_end < self.time {
            return Err(Error::State(format!(
                "cannot advance to t = {t_end} s from t = {} s",
                self.time
            )));
        }
        while self.time < t_end {
            let r = self.step_bounded(t_end)?;
            on_step(self, &r);
        }
        Ok(())
    }

    /// One step that does not pass `t_end` (s), landing on it exactly when it is within reach.
    fn step_bounded(&mut self, t_end: f64) -> Result<StepReport> {
        let started = std::time::Instant::now();
        let scales = *self.case.scales();
        let s = self.amplitude_factor();
        let solver = &self.case.config().solver;
        let (max_disp, gap_fraction) = (solver.max_displacement_cells, solver.max_gap_fraction);
        let h = self.physics.model.step_length();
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
            let lim = (max_disp * h).min(gap_fraction * self.gap_work[i].max(0.0));
            if speed > 0.0 {
                dtau = dtau.min(lim / speed);
            }
            if surface > 0.0 {
                dtau = dtau.min(max_disp * h / surface);
            }
        }
        if self.history.valid {
            let (mut dv2, mut dx2) = (0.0, 0.0);
            for i in 0..self.pos.len() {
                dv2 += (self.loads.vel_dep[i].xy() - self.history.vel_prev[i].xy()).norm_squared();
                dx2 += (self.pos[i] - self.history.pos_prev[i]).norm_squared();
            }
            // Below ~1e-9 a of motion the secant quotient is rounding noise, not a Jacobian.
            if dx2 > 1e-18 && dv2 > 0.0 {
                dtau = dtau.min(0.5 * (dx2 / dv2).sqrt());
            }
            dtau = dtau.min(2.0 * self.history.dtau_unlanded_prev);
        } else {
            dtau *= 0.5;
        }
        let mut dt = if s > 0.0 { dtau / s } else { f64::INFINITY };
        dt = dt.min(dt_cap);
        let mut lands = false;
        let mut dt_unlanded = dt;
        if dt >= remaining {
            dt = remaining;
            lands = true;
        }
        if s == 0.0 {
            // No field: nothing moves, time passes.
            let dt_si = if lands {
                t_end - self.time
            } else {
                dt * scales.time()
            };
            self.time = if lands { t_end } else { self.time + dt_si };
            self.steps += 1;
            let min_gap = self.refresh_outputs() * scales.length;
            return Ok(StepReport {
                dt: dt_si,
                min_gap,
                ..Default::default()
            });
        }

        // Try the step; halve it when the actual displacement breaks a rule (rare).
        for _attempt in 0..60 {
            if let Some(mut report) = self.try_step(s * dt)? {
                let dt_si = if lands {
                    t_end - self.time
                } else {
                    dt * scales.time()
                };
                self.commit_step(s * dt);
                self.history.dtau_unlanded_prev = s * if lands { dt_unlanded } else { dt };
                self.time = if lands { t_end } else { self.time + dt_si };
                self.steps += 1;
                report.dt = dt_si;
                report.min_gap = self.refresh_outputs() * scales.length;
                let total = started.elapsed().as_secs_f64();
                report.seconds[2] = (total - report.seconds[0] - report.seconds[1]).max(0.0);
                return Ok(report);
            }
            dt *= 0.5;
            dt_unlanded = dt;
            lands = false;
        }
        Err(Error::Solver(
            "no admissible time step: the particles are pushed together faster than the \
             displacement rules allow"
                .into(),
        ))
    }

    /// True when moving from `self.pos` to `new` keeps every displacement within 1.25 times its
    /// limit and every gap positive.
    fn admissible(&mut self, new: &[Vector2<f64>]) -> bool {
        let solver = &self.case.config().solver;
        let h = self.physics.model.step_length();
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

    /// Computes the trial state of a step `dtau` (the IMEX formula of the module docs) into the
    /// workspaces and evaluates its loads; `Ok(None)` when the step breaks a displacement rule.
    fn try_step(&mut self, dtau: f64) -> Result<Option<StepReport>> {
        let n = self.pos.len();
        let (c0, c1) = if self.history.valid {
            let r = dtau / self.history.dtau_prev;
            (1.0 + 0.5 * r, -0.5 * r)
        } else {
            (1.0, 0.0)
        };
        // rhs = dtau (R w + F_c), matrix = R + dtau K.
        let ph = &mut self.physics;
        for i in 0..n {
            let w = self.loads.vel_dep[i] * c0 + self.history.vel_prev[i] * c1;
            for k in 0..3 {
                ph.work[3 * i + k] = w[k];
            }
        }
        let m = 3 * n;
        if self.loads.resistance_formed {
            let (r, kc) = (&self.loads.resistance, &self.loads.stiffness);
            for row in 0..m {
                let mut acc = 0.0;
                for col in 0..m {
                    acc += r[(row, col)] * ph.work[col];
                }
                ph.rhs[row] = dtau * (acc + self.loads.contact[row / 3][row % 3]);
            }
            ph.factor.factor_with(|a| {
                for col in 0..m {
                    for row in 0..m {
                        a[(row, col)] = r[(row, col)] + dtau * kc[(row, col)];
                    }
                }
            })?;
            ph.factor.solve_in_place(&mut ph.rhs)?;
        } else {
            // The direct mobility solve (no active contact: F_c = 0, K = 0): dx = dtau w.
            for row in 0..m {
                ph.rhs[row] = dtau * ph.work[row];
            }
        }
        for i in 0..n {
            let dx = Vector3::new(ph.rhs[3 * i], ph.rhs[3 * i + 1], ph.rhs[3 * i + 2]);
            self.trial_pos[i] = self.pos[i] + dx.xy();
            self.trial_angle[i] = self.angle[i] + dx[2];
        }
        let trial = std::mem::take(&mut self.trial_pos);
        let ok = self.admissible(&trial);
        self.trial_pos = trial;
        if !ok {
            return Ok(None);
        }
        let f = self.field.frequency;
        let st = self
            .physics
            .evaluate(&self.trial_pos, f, &mut self.trial_loads)?;
        Ok(Some(StepReport {
            potential: st.potential,
            forces: st.forces,
            contact: st.contact,
            mobility: st.mobility,
            evaluations: 1,
            seconds: st.seconds,
            ..Default::default()
        }))
    }

    /// Makes the trial state current; the old one becomes the history.
    fn commit_step(&mut self, dtau: f64) {
        std::mem::swap(&mut self.history.pos_prev, &mut self.pos);
        std::mem::swap(&mut self.pos, &mut self.trial_pos);
        std::mem::swap(&mut self.angle, &mut self.trial_angle);
        // v_{n-1} <- v_n (DEP-driven velocity), then the trial loads become current.
        self.history.vel_prev.copy_from_slice(&self.loads.vel_dep);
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
        let d = &self.physics.domain;
        let r = &self.physics.radii;
        let mut g = f64::INFINITY;
        for i in 0..self.pos.len() {
            g = g.min(d.wall_gap(&Circle::new(self.pos[i], r[i])));
            for j in (i + 1)..self.pos.len() {
                g = g.min((self.pos[i] - self.pos[j]).norm() - r[i] - r[j]);
            }
        }
        g * self.case.scales().length
    }

    /// The number of particle-particle and particle-wall pairs now within the contact range
    /// (`[model] contact_range`): the contacts whose repulsion acts. While a contact holds, the
    /// step size is set by the motion along it (the rules of the module docs, "Adaptive step"),
    /// not by the contact's stiffness, which the step treats implicitly.
    pub fn active_contacts(&self) -> usize {
        self.physics.active_contacts(&self.pos)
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

    /// `|E|^2` (V^2/m^2, at the current amplitude) at the centres of the `nx x ny` cells of the
    /// last electric solve (index `j nx + i`), for plotting; `None` for the `"dipole"` fidelity,
    /// which has no field solution. `out.len()` must be the number of cells.
    pub fn field_magnitude_squared(&self, out: &mut [f64]) -> Option<()> {
        if out.len() != self.physics.grid.cell_count() || !self.physics.field_magnitude_squared(out)
        {
            return None;
        }
        let e2 = self.field.amplitude * self.field.amplitude;
        out.iter_mut().for_each(|v| *v *= e2);
        Some(())
    }

    /// The complex potential (V, the peak phasor of `docs/method.md` at the current amplitude)
    /// at the centres of the `nx x ny` cells of the last electric solve (index `j nx + i`), for
    /// field output; `None` for a model without a potential (`"dipole"`). `out.len()` must be
    /// the number of cells.
    pub fn potential(&self, out: &mut [Complex<f64>]) -> Option<()> {
        if out.len() != self.physics.grid.cell_count() || !self.physics.potential(out) {
            return None;
        }
        let unit = self.field.amplitude * self.case.scales().length;
        out.iter_mut().for_each(|v| *v *= unit);
        Some(())
    }

    /// The name of the case's fidelity model (`"dns"`, `"dipole"`, ...), as in case files.
    pub fn model_name(&self) -> &'static str {
        self.physics.model.name()
    }

    /// The evolving state as self-contained, versioned bytes: restoring them (in this or a new
    /// process, into a simulation of the same case and acdep version) and continuing gives results
    /// bit-identical to an uninterrupted run. It holds the time, step count, field, positions,
    /// angles, the loads and velocities, the resistance and contact-stiffness matrices in use, the
    /// integrator history, the cached DEP loads and resistance matrix with their reuse data, and
    /// the fidelity model's own history (`"dns"` with `[solver] electric_warm_start`: the last
    /// electric solution, the next solve's initial guess). Cold solves start from zero, so they
    /// carry no hidden state.
    pub fn save_state(&self) -> Vec<u8> {
        let mut w = state::Writer::with_header(self.fingerprint);
        w.f64(self.time);
        w.u64(self.steps);
        w.f64(self.field.amplitude);
        w.f64(self.field.frequency);
        w.vec2s(&self.pos);
        w.f64s(&self.angle);
        self.loads.write(&mut w);
        w.bool(self.history.valid);
        w.vec2s(&self.history.pos_prev);
        w.vec3s(&self.history.vel_prev);
        w.f64(self.history.dtau_prev);
        w.f64(self.history.dtau_unlanded_prev);
        self.physics.write_state(&mut w);
        w.bytes
    }

    /// Restores a state written by [`Simulation::save_state`] of a simulation of the same case.
    /// A blob of another case, another format version or a damaged one is rejected with
    /// [`Error::State`] and leaves this simulation unchanged.
    pub fn restore_state(&mut self, bytes: &[u8]) -> Result<()> {
        let n = self.pos.len();
        let mut r = state::Reader::new(bytes, self.fingerprint)?;
        let time = r.f64()?;
        let steps = r.u64()?;
        let field = FieldConfig {
            amplitude: r.f64()?,
            frequency: r.f64()?,
        };
        validate_field(&field).map_err(|e| Error::State(format!("saved field: {e}")))?;
        let mut pos = vec![Vector2::zeros(); n];
        r.vec2s(&mut pos)?;
        let mut angle = vec![0.0; n];
        r.f64s(&mut angle)?;
        let mut loads = Loads::zeros(n);
        loads.read(&mut r)?;
        let mut history = self.history.clone();
        history.valid = r.bool()?;
        r.vec2s(&mut history.pos_prev)?;
        r.vec3s(&mut history.vel_prev)?;
        history.dtau_prev = r.f64()?;
        history.dtau_unlanded_prev = r.f64()?;
        let physics = self.physics.read_state(&mut r)?;
        r.finish()?;
        let finite = time.is_finite()
            && pos.iter().all(|p| p.x.is_finite() && p.y.is_finite())
            && angle.iter().all(|a| a.is_finite());
        if !finite {
            return Err(Error::State("saved state holds non-finite values".into()));
        }
        // Commit.
        self.time = time;
        self.steps = steps;
        self.field = field;
        self.pos = pos;
        self.angle = angle;
        self.loads = loads;
        self.history = history;
        self.physics.apply_state(physics);
        self.physics.set_frequency(self.field.frequency);
        self.refresh_outputs();
        Ok(())
    }
}
