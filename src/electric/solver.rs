//! [`ElectricSolver`]: the complex potential on a fixed grid for moving particles, with every
//! workspace allocated once (docs/electric.md).

use super::assembly::{CellRegion, Discretisation, Scheme, C64};
use super::multigrid::{FusedOperator, Multigrid};
use super::predictor::MovePredictor;
use super::stress::{self, DepLoad, StressWindow};
use crate::error::{Error, Result};
use crate::geometry::Circle;
use crate::grid::Grid;
use crate::stats::SolveStats;
use nalgebra::Vector2;
use std::sync::Arc;

const ZERO: C64 = C64 { re: 0.0, im: 0.0 };

/// Cells around a particle's bounding box included in the local sweeps of the preconditioner.
const LOCAL_MARGIN: usize = 2;
/// Local sweeps of the full operator over each particle's box before the multigrid cycle of the
/// BiCGStab preconditioner (from zero) and after it (see [`Preconditioner`]).
const PRE_SWEEPS: usize = 2;
const POST_SWEEPS: usize = 2;
/// Cells around a particle's bounding box included in the warm-start sweeps.
const WARM_MARGIN: usize = 8;
/// Gauss-Seidel sweeps over each particle's box that correct a warm start.
const WARM_SWEEPS: usize = 20;

/// A potential prescribed on the outer boundary, as a function of the boundary point (nondim).
pub type BoundaryPotential = Arc<dyn Fn(Vector2<f64>) -> C64 + Send + Sync>;

/// Outer boundary condition of the electric problem.
#[derive(Clone)]
pub enum ElectricBoundary {
    /// The electrode box: `phi~ = +-V/2` on `y = +-H/2` with `V = E0 H` (E0 = 1), so the applied
    /// field `E = -grad phi~` has unit amplitude along `-y`; insulating walls `x = +-W/2`.
    ElectrodeBox,
    /// A prescribed potential on the whole outer boundary (for tests against exact solutions).
    Dirichlet(BoundaryPotential),
}

impl std::fmt::Debug for ElectricBoundary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ElectricBoundary::ElectrodeBox => write!(f, "ElectrodeBox"),
            ElectricBoundary::Dirichlet(_) => write!(f, "Dirichlet(<potential>)"),
        }
    }
}

/// Sharp-interface solver of `div(eps~ grad phi~) = 0` for a set of circular particles.
///
/// ```
/// use acdep::electric::{ElectricBoundary, ElectricSolver, DepLoad};
/// use acdep::geometry::Circle;
/// use acdep::grid::Grid;
/// use nalgebra::{Complex, Vector2};
/// let grid = Grid::centered(80, 80, 20.0, 20.0); // 4 cells per radius
/// let mut solver = ElectricSolver::new(grid, ElectricBoundary::ElectrodeBox);
/// let particles = [Circle::new(Vector2::new(0.0, -1.5), 1.0), Circle::new(Vector2::new(0.0, 1.5), 1.0)];
/// let ratio = [Complex::new(3.0, 0.0); 2]; // K = 0.5
/// let stats = solver.solve(&particles, &ratio, 1e-8, 200).unwrap();
/// assert!(stats.relative_residual <= 1e-8);
/// let mut loads = [DepLoad::default(); 2];
/// solver.dep_loads(&particles, &mut loads);
/// assert!(loads[0].force.y > 0.0 && loads[1].force.y < 0.0); // a like pair attracts along E
/// ```
pub struct ElectricSolver {
    grid: Grid,
    boundary: ElectricBoundary,
    scheme: Scheme,
    window: StressWindow,
    disc: Discretisation,
    mg: Multigrid,
    /// Cell box of each particle, grown by [`LOCAL_MARGIN`] (local sweeps of the preconditioner).
    boxes: Vec<CellRegion>,
    /// Cell box of each particle, grown by [`WARM_MARGIN`] (local correction of a warm start).
    warm_boxes: Vec<CellRegion>,
    /// Local correction of a warm start, and `z0` of the preconditioner's local pre-sweeps (zero
    /// outside [`local_warm_start`](Self::local_warm_start) and [`Preconditioner::apply`]).
    local: Vec<C64>,
    /// Wall values of the Dirichlet faces: x walls (left then right, `ny` each), y walls
    /// (bottom then top, `nx` each).
    wall_x: Vec<C64>,
    wall_y: Vec<C64>,
    /// 1 for the cells whose value of `A p` is final only after the local sweeps and the
    /// corrections (the boxes grown by one cell, the cells the corrections write), listed in
    /// `late_cells`: the inner products fused into the preconditioner skip them, the Krylov loop
    /// adds them afterwards.
    late: Vec<u8>,
    late_cells: Vec<u32>,
    rhs: Vec<C64>,
    phi: Vec<C64>,
    work: [Vec<C64>; 8],
    /// Statistics of the last solve.
    last: SolveStats,
    solved: bool,
    operator_applications: usize,
    /// The configuration of the last solve (what `phi` is the solution for), and the predictor
    /// of the change of `phi` when the particles move (warm starts).
    previous: Vec<Circle>,
    previous_ratios: Vec<C64>,
    predictor: MovePredictor,
}

/// The starting point of a solver's next solve ([`ElectricSolver::warm_start`]): the last
/// potential and the configuration it solves.
#[derive(Debug, Clone, Copy)]
pub struct WarmStart<'a> {
    /// Cell values of the potential, index `j nx + i`.
    pub potential: &'a [C64],
    /// The particles it was solved for.
    pub particles: &'a [Circle],
    /// Their permittivity ratios.
    pub permittivity_ratio: &'a [C64],
}

impl std::fmt::Debug for ElectricSolver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ElectricSolver")
            .field("grid", &self.grid)
            .field("boundary", &self.boundary)
            .field("scheme", &self.scheme)
            .field("last", &self.last)
            .finish()
    }
}

impl ElectricSolver {
    /// A solver for `grid` (nondimensional, unit length = particle radius scale), allocating
    /// every workspace.
    pub fn new(grid: Grid, boundary: ElectricBoundary) -> Self {
        let n = grid.cell_count();
        let (dx, dy) = match boundary {
            ElectricBoundary::ElectrodeBox => (false, true),
            ElectricBoundary::Dirichlet(_) => (true, true),
        };
        let mut wall_x = vec![ZERO; 2 * grid.ny];
        let mut wall_y = vec![ZERO; 2 * grid.nx];
        match &boundary {
            ElectricBoundary::ElectrodeBox => {
                // phi~ = -V/2 at y = -H/2, +V/2 at y = +H/2, V = E0 H with E0 = 1.
                let half = 0.5 * grid.height();
                for i in 0..grid.nx {
                    wall_y[i] = C64::new(-half, 0.0);
                    wall_y[grid.nx + i] = C64::new(half, 0.0);
                }
            }
            ElectricBoundary::Dirichlet(f) => {
                for j in 0..grid.ny {
                    let y = grid.y_center(j);
                    wall_x[j] = f(Vector2::new(grid.x_min, y));
                    wall_x[grid.ny + j] = f(Vector2::new(grid.x_max(), y));
                }
                for i in 0..grid.nx {
                    let x = grid.x_center(i);
                    wall_y[i] = f(Vector2::new(x, grid.y_min));
                    wall_y[grid.nx + i] = f(Vector2::new(x, grid.y_max()));
                }
            }
        }
        ElectricSolver {
            grid,
            boundary,
            scheme: Scheme::default(),
            window: StressWindow::default(),
            disc: Discretisation::new(grid),
            mg: Multigrid::new(grid.nx, grid.ny, dx, dy),
            boxes: Vec::with_capacity(8),
            warm_boxes: Vec::with_capacity(8),
            wall_x,
            wall_y,
            late: vec![0; n],
            late_cells: Vec::with_capacity(n),
            rhs: vec![ZERO; n],
            phi: vec![ZERO; n],
            local: vec![ZERO; n],
            work: std::array::from_fn(|_| vec![ZERO; n]),
            last: SolveStats::default(),
            solved: false,
            operator_applications: 0,
            previous: Vec::with_capacity(8),
            previous_ratios: Vec::with_capacity(8),
            predictor: MovePredictor::with_capacity(8),
        }
    }

    /// The grid.
    pub fn grid(&self) -> &Grid {
        &self.grid
    }

    /// Chooses the interface treatment (default [`Scheme::TangentialCorrection`]); takes effect
    /// at the next solve.
    pub fn set_scheme(&mut self, scheme: Scheme) {
        self.scheme = scheme;
    }

    /// Chooses the weight window of the Maxwell-stress integration (see [`StressWindow`]).
    pub fn set_stress_window(&mut self, window: StressWindow) {
        self.window = window;
    }

    /// Solves for the potential of `particles` with complex permittivity ratios
    /// `permittivity_ratio[k] = eps~_k / eps~_f` at unit field amplitude, starting from the last
    /// solution, to `||b - A phi|| <= tolerance ||b||`.
    pub fn solve(
        &mut self,
        particles: &[Circle],
        permittivity_ratio: &[C64],
        tolerance: f64,
        max_iterations: usize,
    ) -> Result<SolveStats> {
        self.check_input(particles, permittivity_ratio, tolerance)?;
        self.assemble(particles, permittivity_ratio);
        self.predict_move(particles, permittivity_ratio);
        let result = self.iterate(tolerance, max_iterations);
        // The potential now approximates that of `particles`, converged or not (after a
        // non-finite value it is zero and `solved` false).
        self.previous.clear();
        self.previous.extend_from_slice(particles);
        self.previous_ratios.clear();
        self.previous_ratios.extend_from_slice(permittivity_ratio);
        let stats = result?;
        self.last = stats;
        self.solved = true;
        Ok(stats)
    }

    /// Warm start after a move: adds the dipole model's change of the potential (eq. W3,
    /// [`MovePredictor`]) to the last solution, if the same particles (radii and permittivity
    /// ratios) have moved in the electrode box. For a 1% move (K = 0.5, 256^2 to 1024^2) the
    /// initial residual drops from 5e-4 to 3.5e-5, and 1.3e-4 after the local sweeps to 6e-7.
    fn predict_move(&mut self, particles: &[Circle], ratios: &[C64]) {
        let same = self.solved
            && matches!(self.boundary, ElectricBoundary::ElectrodeBox)
            && self.previous.len() == particles.len()
            && self.previous_ratios == ratios
            && self
                .previous
                .iter()
                .zip(particles)
                .all(|(a, b)| a.radius == b.radius);
        if same && self.previous != particles {
            // E = -grad phi~ with phi~ = +-V/2 at y = +-H/2: the applied field is -y (E0 = 1).
            self.predictor.add_predicted_change(
                &self.grid,
                &self.previous,
                particles,
                ratios,
                Vector2::new(0.0, -1.0),
                &mut self.phi,
            );
        }
    }

    fn check_input(&self, particles: &[Circle], ratios: &[C64], tolerance: f64) -> Result<()> {
        if particles.len() != ratios.len() {
            return Err(Error::State(format!(
                "{} particles but {} permittivity ratios",
                particles.len(),
                ratios.len()
            )));
        }
        if !(tolerance.is_finite() && tolerance > 0.0) {
            return Err(Error::State(format!(
                "electric tolerance {tolerance} must be a finite number > 0"
            )));
        }
        let g = &self.grid;
        for (k, (c, e)) in particles.iter().zip(ratios).enumerate() {
            if !(e.re.is_finite() && e.im.is_finite() && e.re > 0.0) {
                return Err(Error::State(format!(
                    "particle {k}: permittivity ratio {e} must be finite with a positive real part"
                )));
            }
            let finite = c.center.x.is_finite() && c.center.y.is_finite() && c.radius.is_finite();
            if !finite
                || c.radius <= 0.0
                || c.center.x - c.radius <= g.x_min
                || c.center.x + c.radius >= g.x_max()
                || c.center.y - c.radius <= g.y_min
                || c.center.y + c.radius >= g.y_max()
            {
                return Err(Error::State(format!(
                    "particle {k} (centre {:?}, radius {}) must lie inside the domain",
                    c.center, c.radius
                )));
            }
            for (m, o) in particles.iter().enumerate().take(k) {
                if c.gap(o) <= 0.0 {
                    return Err(Error::State(format!("particles {m} and {k} overlap")));
                }
            }
        }
        Ok(())
    }

    fn assemble(&mut self, particles: &[Circle], ratios: &[C64]) {
        let (dx, dy) = match self.boundary {
            ElectricBoundary::ElectrodeBox => (false, true),
            ElectricBoundary::Dirichlet(_) => (true, true),
        };
        let g = self.grid;
        // Only the faces near the old and new particle positions are rebuilt, on the fine grid
        // and on every coarse level (bit-identical to a full rebuild, tests/electric_incremental.rs).
        let changed = self.disc.assemble(particles, ratios, self.scheme, dx, dy);
        self.mg
            .set_operator_region(&self.disc.ax, &self.disc.ay, changed);
        self.boxes.clear();
        self.warm_boxes.clear();
        for c in particles {
            let (i0, j0) = g.cell_of(c.center - Vector2::new(c.radius, c.radius));
            let (i1, j1) = g.cell_of(c.center + Vector2::new(c.radius, c.radius));
            let u = CellRegion { i0, i1, j0, j1 };
            self.boxes.push(u.grown(LOCAL_MARGIN, g.nx, g.ny));
            self.warm_boxes.push(u.grown(WARM_MARGIN, g.nx, g.ny));
        }
        for &c in &self.late_cells {
            self.late[c as usize] = 0;
        }
        self.late_cells.clear();
        {
            let (late, cells) = (&mut self.late, &mut self.late_cells);
            let mut mark = |c: usize| {
                if late[c] == 0 {
                    late[c] = 1;
                    // At most one entry per cell: within the capacity of `n` (no allocation).
                    cells.push(c as u32);
                }
            };
            for u in &self.boxes {
                let v = u.grown(1, g.nx, g.ny);
                for j in v.j0..=v.j1 {
                    for i in v.i0..=v.i1 {
                        mark(g.index(i, j));
                    }
                }
            }
            for c in &self.disc.corrections {
                mark(c.p as usize);
                mark(c.q as usize);
            }
        }
        // b = sum over Dirichlet wall faces of a_wall phi_wall (eq. E5): nonzero only in the
        // cells next to the walls.
        let (nx, ny) = (g.nx, g.ny);
        for j in 0..ny {
            self.rhs[g.index(0, j)] = ZERO;
            self.rhs[g.index(nx - 1, j)] = ZERO;
        }
        for i in 0..nx {
            self.rhs[g.index(i, 0)] = ZERO;
            self.rhs[g.index(i, ny - 1)] = ZERO;
        }
        for j in 0..ny {
            self.rhs[g.index(0, j)] += self.disc.ax[j * (nx + 1)] * self.wall_x[j];
            self.rhs[g.index(nx - 1, j)] += self.disc.ax[j * (nx + 1) + nx] * self.wall_x[ny + j];
        }
        for i in 0..nx {
            self.rhs[g.index(i, 0)] += self.disc.ay[i] * self.wall_y[i];
            self.rhs[g.index(i, ny - 1)] += self.disc.ay[ny * nx + i] * self.wall_y[nx + i];
        }
    }

    /// Preconditioned Krylov iteration: COCG for the symmetric ghost-fluid operator, BiCGStab
    /// when tangential corrections make it non-symmetric. Both are preconditioned by one V-cycle.
    fn iterate(&mut self, tolerance: f64, max_iterations: usize) -> Result<SolveStats> {
        let b_norm = norm(&self.rhs);
        if b_norm == 0.0 {
            self.phi.iter_mut().for_each(|v| *v = ZERO);
            return Ok(SolveStats {
                iterations: 0,
                relative_residual: 0.0,
            });
        }
        self.residual_into(0);
        if self.solved {
            self.local_warm_start();
        }
        let symmetric = self.disc.corrections.is_empty();
        let stats = if symmetric {
            self.cocg(b_norm, tolerance, max_iterations)
        } else {
            self.bicgstab(b_norm, tolerance, max_iterations)
        };
        if !stats.relative_residual.is_finite()
            || self
                .phi
                .iter()
                .any(|v| !v.re.is_finite() || !v.im.is_finite())
        {
            self.phi.iter_mut().for_each(|v| *v = ZERO);
            self.solved = false;
            return Err(Error::Solver(
                "electric solve produced a non-finite value".into(),
            ));
        }
        if stats.relative_residual > tolerance {
            return Err(Error::Solver(format!(
                "electric solve reached relative residual {:.3e} after {} iterations, tolerance {:.3e}",
                stats.relative_residual, stats.iterations, tolerance
            )));
        }
        Ok(stats)
    }

    /// Local correction of a warm start (the last solution, for particles that have moved):
    /// the residual of the old potential is concentrated next to the moved interfaces, where
    /// cells changed medium and faces changed coefficient. Particle by particle, [`WARM_SWEEPS`]
    /// Gauss-Seidel sweeps of `A d = r` (full operator, [`sweep_full`]) over the particle's box
    /// grown by [`WARM_MARGIN`] cells
    /// from `d = 0`, then `phi += d`, `r -= A d` (5-point part over the box and one cell around
    /// it, corrections wherever they read `d`). Follows the dipole predictor
    /// ([`predict_move`](Self::predict_move)); residuals measured in docs/electric.md ("Warm
    /// start").
    fn local_warm_start(&mut self) {
        let (g, nx, ny) = (self.grid, self.grid.nx, self.grid.ny);
        let [r, .., scratch] = &mut self.work;
        let d = &mut self.local;
        for &u in &self.warm_boxes {
            sweep_full(&self.mg, &self.disc, u, r, d, scratch, WARM_SWEEPS);
            let v = u.grown(1, nx, ny);
            let (ax, ay) = (&self.disc.ax, &self.disc.ay);
            for j in v.j0..=v.j1 {
                for i in v.i0..=v.i1 {
                    let c = g.index(i, j);
                    self.phi[c] += d[c];
                    let fx = j * (nx + 1) + i;
                    let mut ad = (ax[fx] + ax[fx + 1] + ay[c] + ay[c + nx]) * d[c];
                    if i > 0 {
                        ad -= ax[fx] * d[c - 1];
                    }
                    if i + 1 < nx {
                        ad -= ax[fx + 1] * d[c + 1];
                    }
                    if j > 0 {
                        ad -= ay[c] * d[c - nx];
                    }
                    if j + 1 < ny {
                        ad -= ay[c + nx] * d[c + nx];
                    }
                    r[c] -= ad;
                }
            }
            self.disc.subtract_corrections(d, r);
            // Keep `d` zero outside the box being swept.
            for j in u.j0..=u.j1 {
                d[j * nx + u.i0..=j * nx + u.i1].fill(ZERO);
            }
        }
    }

    fn residual_into(&mut self, w: usize) {
        let out = &mut self.work[w];
        self.disc.apply(&self.phi, out);
        for (o, b) in out.iter_mut().zip(&self.rhs) {
            *o = *b - *o;
        }
        self.operator_applications += 1;
    }

    fn cocg(&mut self, b_norm: f64, tol: f64, max_it: usize) -> SolveStats {
        // work: 0 r (on entry: the initial residual), 1 z, 2 p, 3 q
        let mut res = norm(&self.work[0]) / b_norm;
        if res <= tol {
            return SolveStats {
                iterations: 0,
                relative_residual: res,
            };
        }
        let [r, z, p, q, ..] = &mut self.work;
        self.mg.apply(r, z);
        p.copy_from_slice(z);
        let mut rho = dot_u(r, z);
        let mut it = 0;
        while it < max_it {
            it += 1;
            self.disc.apply(p, q);
            let pq = dot_u(p, q);
            if pq.norm() == 0.0 || rho.norm() == 0.0 {
                break;
            }
            let alpha = rho / pq;
            let mut rr = 0.0;
            for k in 0..self.phi.len() {
                self.phi[k] += alpha * p[k];
                r[k] -= alpha * q[k];
                rr += r[k].norm_sqr();
            }
            res = rr.sqrt() / b_norm;
            if res <= tol {
                break;
            }
            self.mg.apply(r, z);
            let rho_new = dot_u(r, z);
            let beta = rho_new / rho;
            rho = rho_new;
            for k in 0..p.len() {
                p[k] = z[k] + beta * p[k];
            }
        }
        self.operator_applications += it;
        SolveStats {
            iterations: it,
            relative_residual: res,
        }
    }

    fn bicgstab(&mut self, b_norm: f64, tol: f64, max_it: usize) -> SolveStats {
        // work: 0 r (on entry: the initial residual), 1 r_hat, 2 p, 3 v, 4 p_hat, 5 s_hat, 6 t
        let [r, r_hat, p, v, p_hat, s_hat, t, scratch] = &mut self.work;
        let phi = &mut self.phi;
        let mut precondition = Preconditioner {
            mg: &mut self.mg,
            disc: &self.disc,
            boxes: &self.boxes,
            late_cells: &self.late_cells,
            pre: &mut self.local,
            scratch,
        };
        let (late, late_cells) = (&self.late[..], &self.late_cells);
        // r_hat = r_0, and r_hat^H r_0 = ||r_0||^2 (the imaginary part of conj(a) a is exactly 0).
        let mut rr = 0.0;
        for (h, x) in r_hat.iter_mut().zip(r.iter()) {
            *h = *x;
            rr += x.norm_sqr();
        }
        let mut res = rr.sqrt() / b_norm;
        if res <= tol {
            return SolveStats {
                iterations: 0,
                relative_residual: res,
            };
        }
        let one = C64::new(1.0, 0.0);
        let (mut rho, mut alpha, mut omega) = (one, one, one);
        // The vector updates are fused with the inner products that follow them (one pass
        // each): the arithmetic is that of separate passes, in the same order.
        let mut rho_new = C64::new(rr, 0.0);
        // Iterations since the (re)start: the first direction is p = r = r_hat (p and v start
        // at zero, so the update `p = r + beta (p - omega v)` is not needed), the second is
        // formed from r_hat.
        let mut fresh = 0;
        let mut it = 0;
        while it < max_it {
            it += 1;
            if rho_new.norm() == 0.0 {
                // Breakdown: restart with the current residual as shadow.
                r_hat.copy_from_slice(r);
                rho = one;
                alpha = one;
                omega = one;
                fresh = 0;
                rho_new = dot_c(r_hat, r);
                continue;
            }
            let beta = (rho_new / rho) * (alpha / omega);
            rho = rho_new;
            // v = A p_hat: the 5-point part fused into the preconditioner, and with it
            // r_hat^H v over the cells that are final there; the late ones are added once the
            // local sweeps and the corrections are done.
            let (_, mut vr) = if fresh == 0 {
                precondition.apply(r_hat, p_hat, v, late, Dot::Input)
            } else {
                if fresh == 1 {
                    for k in 0..p.len() {
                        p[k] = r[k] + beta * (r_hat[k] - omega * v[k]);
                    }
                } else {
                    for k in 0..p.len() {
                        p[k] = r[k] + beta * (p[k] - omega * v[k]);
                    }
                }
                precondition.apply(p, p_hat, v, late, Dot::Other(r_hat))
            };
            fresh += 1;
            self.disc.apply_corrections(p_hat, v);
            for &c in late_cells.iter() {
                vr += v[c as usize].conj() * r_hat[c as usize];
            }
            let rv = vr.conj();
            if rv.norm() == 0.0 {
                break;
            }
            alpha = rho / rv;
            // s overwrites r; phi += alpha p_hat is deferred to the second update.
            let mut rr = 0.0;
            for k in 0..r.len() {
                r[k] -= alpha * v[k];
                rr += r[k].norm_sqr();
            }
            res = rr.sqrt() / b_norm;
            if res <= tol {
                for k in 0..phi.len() {
                    phi[k] += alpha * p_hat[k];
                }
                break;
            }
            // t = A s_hat, with t^H t and t^H s fused in the same way.
            let (mut tt, mut tr) = precondition.apply(r, s_hat, t, late, Dot::Input);
            self.disc.apply_corrections(s_hat, t);
            for &c in late_cells.iter() {
                let c = c as usize;
                tt += t[c].norm_sqr();
                tr += t[c].conj() * r[c];
            }
            omega = if tt > 0.0 { tr / tt } else { ZERO };
            let (mut rr, mut hr) = (0.0, ZERO);
            for k in 0..r.len() {
                phi[k] = (phi[k] + alpha * p_hat[k]) + omega * s_hat[k];
                r[k] -= omega * t[k];
                rr += r[k].norm_sqr();
                hr += r_hat[k].conj() * r[k];
            }
            rho_new = hr;
            res = rr.sqrt() / b_norm;
            if res <= tol || omega.norm() == 0.0 {
                break;
            }
        }
        self.operator_applications += 2 * it;
        SolveStats {
            iterations: it,
            relative_residual: res,
        }
    }

    /// Forgets the last solution: the next solve starts from zero (a cold start).
    pub fn reset(&mut self) {
        self.phi.iter_mut().for_each(|v| *v = ZERO);
        self.solved = false;
    }

    /// What the next solve starts from: the last solution and the configuration it solves
    /// (whose move the next solve predicts, eq. W3), or `None` when it starts from zero (a new
    /// solver, after [`ElectricSolver::reset`], or after a solve that produced a non-finite
    /// value). With [`ElectricSolver::set_warm_start`] it makes a solver's history savable: a
    /// solver given the same warm start and the same particles returns bit-identical results.
    pub fn warm_start(&self) -> Option<WarmStart<'_>> {
        self.solved.then_some(WarmStart {
            potential: &self.phi,
            particles: &self.previous,
            permittivity_ratio: &self.previous_ratios,
        })
    }

    /// Sets what the next solve starts from: `Some(warm)` (as returned by
    /// [`ElectricSolver::warm_start`]), or `None` for a cold start. A potential of the wrong
    /// length, a non-finite value, or particles and ratios of different counts are rejected and
    /// leave the solver unchanged.
    pub fn set_warm_start(&mut self, warm: Option<WarmStart>) -> Result<()> {
        let Some(warm) = warm else {
            self.reset();
            return Ok(());
        };
        let phi = warm.potential;
        if phi.len() != self.phi.len() {
            return Err(Error::State(format!(
                "a warm start of {} cells for a grid of {} cells",
                phi.len(),
                self.phi.len()
            )));
        }
        if phi.iter().any(|v| !(v.re.is_finite() && v.im.is_finite())) {
            return Err(Error::State(
                "a warm start with a non-finite potential value".into(),
            ));
        }
        if warm.particles.len() != warm.permittivity_ratio.len() {
            return Err(Error::State(format!(
                "a warm start for {} particles with {} permittivity ratios",
                warm.particles.len(),
                warm.permittivity_ratio.len()
            )));
        }
        let finite = warm.particles.iter().all(|c| {
            c.center.x.is_finite()
                && c.center.y.is_finite()
                && c.radius.is_finite()
                && c.radius > 0.0
        }) && warm
            .permittivity_ratio
            .iter()
            .all(|r| r.re.is_finite() && r.im.is_finite());
        if !finite {
            return Err(Error::State(
                "a warm start with a non-finite particle, a radius <= 0 or a non-finite ratio"
                    .into(),
            ));
        }
        self.phi.copy_from_slice(phi);
        self.previous.clear();
        self.previous.extend_from_slice(warm.particles);
        self.previous_ratios.clear();
        self.previous_ratios
            .extend_from_slice(warm.permittivity_ratio);
        self.solved = true;
        Ok(())
    }

    /// Applies the discrete operator once to the current potential (for work-unit benchmarks).
    pub fn apply_operator_once(&mut self) {
        self.residual_into(7);
    }

    /// Benchmark hook: the set-up of a solve (incremental assembly and hierarchy, right-hand
    /// side) for `particles`, without iterating.
    #[doc(hidden)]
    pub fn bench_setup(&mut self, particles: &[Circle], permittivity_ratio: &[C64]) {
        self.assemble(particles, permittivity_ratio);
    }

    /// Benchmark hook: the next solve rebuilds the operator and the hierarchy on every face.
    #[doc(hidden)]
    pub fn bench_invalidate(&mut self) {
        self.disc.invalidate();
    }

    /// Benchmark hook: a full (not incremental) assembly and hierarchy set-up.
    #[doc(hidden)]
    pub fn bench_full_setup(&mut self, particles: &[Circle], permittivity_ratio: &[C64]) {
        self.disc.invalidate();
        self.assemble(particles, permittivity_ratio);
    }

    /// Benchmark hook: one symmetric V(1,1) cycle `work[1] = M work[0]` (the COCG
    /// preconditioner).
    #[doc(hidden)]
    pub fn bench_vcycle(&mut self) {
        let [r, z, ..] = &mut self.work;
        self.mg.apply(r, z);
    }

    /// Benchmark hook: one application of the BiCGStab preconditioner (V(1,1) cycle with two
    /// extra post-sweeps on the coarse levels, local sweeps around the particles) and of the
    /// operator to its result, fused as in the Krylov loop: `work[1] = M' work[0]`,
    /// `work[2] = A work[1]`.
    #[doc(hidden)]
    pub fn bench_preconditioner(&mut self) {
        let [r, z, y, .., scratch] = &mut self.work;
        Preconditioner {
            mg: &mut self.mg,
            disc: &self.disc,
            boxes: &self.boxes,
            late_cells: &self.late_cells,
            pre: &mut self.local,
            scratch,
        }
        .apply(r, z, y, &self.late, Dot::Input);
        self.disc.apply_corrections(z, y);
    }

    /// Benchmark hook: one vector update pass of the Krylov loop, `work[2] += a work[3]`.
    #[doc(hidden)]
    pub fn bench_vector_pass(&mut self) {
        let [_, _, p, v, ..] = &mut self.work;
        let a = C64::new(1e-3, 0.0);
        for (p, v) in p.iter_mut().zip(v.iter()) {
            *p += a * *v;
        }
    }

    /// Benchmark hook: one inner product of two work vectors.
    #[doc(hidden)]
    pub fn bench_dot(&mut self) -> C64 {
        dot_c(&self.work[2], &self.work[3])
    }

    /// Cell values of the potential `phi~` (nondimensional, units `E0 a`), index `j nx + i`.
    pub fn potential(&self) -> &[C64] {
        &self.phi
    }

    /// Medium of every cell: 0 fluid, `k + 1` inside particle `k` (as last assembled).
    pub fn media(&self) -> &[u32] {
        &self.disc.medium
    }

    /// Statistics of the last solve.
    pub fn last_stats(&self) -> SolveStats {
        self.last
    }

    /// `|E|^2` at every cell centre (central differences of the potential, one-sided next to an
    /// interface or a wall), units `E0^2`, index `j nx + i`; fills `out[..min(out.len(), cells)]`.
    pub fn field_magnitude_squared(&self, out: &mut [f64]) {
        let g = self.grid;
        for (c, o) in out.iter_mut().enumerate().take(g.cell_count()) {
            let e = stress::cell_field(&g, &self.phi, &self.disc.medium, c % g.nx, c / g.nx);
            *o = e[0].norm_sqr() + e[1].norm_sqr();
        }
    }

    /// Time-averaged DEP force and torque on each particle (units `eps_f E0^2 a`, `eps_f E0^2 a^2`,
    /// unit amplitude) from the Maxwell stress of the last solution (see [`stress`]); `particles`
    /// must be those of the last [`solve`](Self::solve). Zero loads before the first successful
    /// solve. Fills `out[..min(out.len(), particles.len())]`.
    pub fn dep_loads(&self, particles: &[Circle], out: &mut [DepLoad]) {
        for (k, o) in out.iter_mut().enumerate().take(particles.len()) {
            *o = if self.solved {
                stress::maxwell_load(
                    &self.grid,
                    &self.phi,
                    &self.disc.medium,
                    particles,
                    k,
                    &self.window,
                )
            } else {
                DepLoad::default()
            };
        }
    }
}

/// `sweeps` red-black Gauss-Seidel sweeps (black first) of the full operator, `A z = b`
/// (5-point part and tangential corrections), over the cells of `u`; the values of `z` around
/// `u` enter as fixed. The corrections lag by one half-sweep: before each half-sweep they are
/// evaluated once and moved to the right-hand side (`scratch`, written on the cells of `u`
/// only), and the half-sweep relaxes the 5-point part with its own diagonal. (Relaxing the
/// corrections too, with the diagonal of the full row, gave the same iteration counts;
/// the 5-point diagonal cannot be made small by a correction of the other sign.)
fn sweep_full(
    mg: &Multigrid,
    disc: &Discretisation,
    u: CellRegion,
    b: &[C64],
    z: &mut [C64],
    scratch: &mut [C64],
    sweeps: usize,
) {
    let nx = disc.grid.nx;
    let inside = |k: u32| {
        let (i, j) = (k as usize % nx, k as usize / nx);
        (u.i0..=u.i1).contains(&i) && (u.j0..=u.j1).contains(&j)
    };
    for _ in 0..sweeps {
        for colour in [1, 0] {
            for j in u.j0..=u.j1 {
                let row = j * nx + u.i0..=j * nx + u.i1;
                scratch[row.clone()].copy_from_slice(&b[row]);
            }
            // (A z)_p -= c and (A z)_q += c (LinkCorrection): b - C z on the cells of u.
            for c in &disc.corrections {
                let (at_p, at_q) = (inside(c.p), inside(c.q));
                if !at_p && !at_q {
                    continue;
                }
                let v = disc.correction_value(c, z);
                if at_p {
                    scratch[c.p as usize] += v;
                }
                if at_q {
                    scratch[c.q as usize] -= v;
                }
            }
            mg.relax_region(u, scratch, z, colour);
        }
    }
}

/// The BiCGStab preconditioner `z = M r`, with `y = A5 z` fused into it (the caller adds the
/// corrections `C z`): a multigrid cycle of the 5-point part `A5` between two local solves of
/// the full operator `A = A5 + C` around the particles,
/// 1. `z0`: [`PRE_SWEEPS`] sweeps of `A z0 = r` over each particle's box, from zero;
/// 2. `rb = r - A z0`;
/// 3. `z = M5 rb`, the cycle ([`Multigrid::apply_with_operator`]), with `y = A5 z`;
/// 4. `z += z0`, then [`POST_SWEEPS`] sweeps of `A z = r` over each box;
/// 5. `y = A5 z` again over each box grown by one cell (where step 4 changed it).
///
/// Why: the cycle approximates `A5^-1`, but the corrections are not small where they act. With an
/// (almost) exact `A5^-1` as preconditioner BiCGStab still needs 3 iterations (cold, 256^2 and
/// 512^2; ratio 1e4 and 1e-4, K = 0.5), with an exact `A^-1` one. The geometric coarse grids also
/// represent a particle only roughly once their cells approach its size (ratios of orders of
/// magnitude), and the error this leaves sits next to and inside the particle. Local sweeps of
/// `A` over a few per cent of the cells remove most of both: measured in docs/electric.md.
struct Preconditioner<'a> {
    mg: &'a mut Multigrid,
    disc: &'a Discretisation,
    /// Cell box of each particle, grown by [`LOCAL_MARGIN`].
    boxes: &'a [CellRegion],
    /// The boxes grown by one cell and the cells the corrections write, each once: the cells
    /// where `z0` and `A z0` can be nonzero.
    late_cells: &'a [u32],
    /// `z0`, zero outside the boxes on entry and on exit.
    pre: &'a mut [C64],
    /// `rb`, then the right-hand side of the local sweeps.
    scratch: &'a mut [C64],
}

/// The vector of the inner products fused into the preconditioner (see [`FusedOperator`]).
enum Dot<'a> {
    /// The preconditioner's input vector itself.
    Input,
    /// Another vector.
    Other(&'a [C64]),
}

impl Preconditioner<'_> {
    /// `z = M r` and `y = A5 z`, with the sums of `y` against the vector `dot` over the cells
    /// that are not late: returns `(sum |y|^2, sum conj(y) w)`. `r` is modified on the late cells
    /// while the cycle runs (there it holds `rb = r - A z0`, which differs from `r` only there)
    /// and restored bit for bit from a copy, which saves a copy of the whole vector.
    fn apply(
        &mut self,
        r: &mut [C64],
        z: &mut [C64],
        y: &mut [C64],
        late: &[u8],
        dot: Dot,
    ) -> (f64, C64) {
        let (nx, ny) = (self.disc.grid.nx, self.disc.grid.ny);
        for &u in self.boxes {
            sweep_full(self.mg, self.disc, u, r, self.pre, self.scratch, PRE_SWEEPS);
        }
        // r -> rb = r - A z0 on the late cells (the original values kept in `scratch`), with z
        // as the scratch of A5 z0 (the cycle overwrites all of z).
        for &c in self.late_cells {
            let c = c as usize;
            self.scratch[c] = r[c];
            z[c] = ZERO;
        }
        for &u in self.boxes {
            self.mg.apply_region(u.grown(1, nx, ny), self.pre, z);
        }
        for &c in self.late_cells {
            r[c as usize] -= z[c as usize];
        }
        self.disc.subtract_corrections(self.pre, r);
        let sums = {
            let w = match dot {
                Dot::Input => &*r,
                Dot::Other(w) => w,
            };
            let mut op = FusedOperator {
                y,
                dot: Some((w, late)),
                yy: 0.0,
                yw: ZERO,
            };
            self.mg.apply_with_operator(r, z, &mut op);
            (op.yy, op.yw)
        };
        for &c in self.late_cells {
            let c = c as usize;
            r[c] = self.scratch[c];
            z[c] += self.pre[c];
            self.pre[c] = ZERO;
        }
        for &u in self.boxes {
            sweep_full(self.mg, self.disc, u, r, z, self.scratch, POST_SWEEPS);
        }
        for &u in self.boxes {
            self.mg.apply_region(u.grown(1, nx, ny), z, y);
        }
        sums
    }
}

fn norm(v: &[C64]) -> f64 {
    v.iter().map(|x| x.norm_sqr()).sum::<f64>().sqrt()
}

/// Unconjugated bilinear form `x^T y` (COCG).
fn dot_u(x: &[C64], y: &[C64]) -> C64 {
    x.iter().zip(y).map(|(a, b)| a * b).sum()
}

/// Conjugated inner product `x^H y` (BiCGStab).
fn dot_c(x: &[C64], y: &[C64]) -> C64 {
    x.iter().zip(y).map(|(a, b)| a.conj() * b).sum()
}
