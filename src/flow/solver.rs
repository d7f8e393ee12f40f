//! The Stokes solver: stationary multigrid (K-cycle, FGMRES fallback) on the immersed-boundary
//! MAC system, the hydrodynamic loads from the discrete energy, and the grand resistance matrix.

// Grid loops index several staggered arrays with one computed index; iterators would obscure it.
#![allow(clippy::needless_range_loop)]

use super::level::{prolong_add, residual_restrict, Body, Level, FREE};
use super::{HydrodynamicLoad, RigidMotion};
use crate::dense::dot;
use crate::error::{Error, Result};
use crate::geometry::Circle;
use crate::grid::Grid;
use crate::stats::SolveStats;
use nalgebra::{DMatrix, Vector2};
use std::f64::consts::PI;

/// Krylov subspace dimension of the restarted flexible GMRES.
const RESTART: usize = 10;
/// Largest coarsest-level system (unknowns) factorised densely; above it the coarsest level is
/// smoothed instead.
const MAX_DENSE: usize = 2400;
/// Relaxation of the multiplicative Vanka sweeps.
const VANKA_RELAXATION: f64 = 1.0;
/// The stationary multigrid iteration hands over to FGMRES when a cycle's rate (its residual over
/// the previous one) exceeds this.
const STALL: f64 = 0.3;
/// Symmetric (forward + backward) Vanka sweeps before and after each coarse correction.
const SMOOTHING_SWEEPS: usize = 1;
/// Pressure regularisation of the coarsest dense system (removes the constant-pressure null
/// space; the right-hand side is projected to be compatible first).
const COARSE_PRESSURE_SHIFT: f64 = 1e-9;

/// Dense LU factorisation (partial pivoting) of the coarsest level, in preallocated storage.
struct CoarseSolver {
    n: usize,
    dense: bool,
    lu: Vec<f64>,
    pivots: Vec<usize>,
    work: Vec<f64>,
}

impl CoarseSolver {
    fn new(n: usize) -> Self {
        let dense = n <= MAX_DENSE;
        CoarseSolver {
            n,
            dense,
            lu: if dense { vec![0.0; n * n] } else { Vec::new() },
            pivots: vec![0; if dense { n } else { 0 }],
            work: vec![0.0; n],
        }
    }

    /// Assembles the coarsest operator column by column (`A e_j`) and factorises it.
    fn factor(&mut self, level: &mut Level) {
        if !self.dense {
            return;
        }
        let n = self.n;
        let oq = level.oq();
        let mut unit = std::mem::take(&mut level.x);
        let mut column = std::mem::take(&mut level.r);
        unit.iter_mut().for_each(|v| *v = 0.0);
        for j in 0..n {
            unit[j] = 1.0;
            level.apply(&unit, &mut column);
            unit[j] = 0.0;
            for i in 0..n {
                self.lu[i * n + j] = column[i];
            }
        }
        for c in 0..level.nx * level.ny {
            if level.active[c] {
                self.lu[(oq + c) * n + oq + c] -= COARSE_PRESSURE_SHIFT;
            }
        }
        level.x = unit;
        level.r = column;
        // Doolittle LU with partial pivoting, row-major, in place.
        let a = &mut self.lu;
        for k in 0..n {
            let mut p = k;
            let mut best = a[k * n + k].abs();
            for i in k + 1..n {
                let v = a[i * n + k].abs();
                if v > best {
                    best = v;
                    p = i;
                }
            }
            self.pivots[k] = p;
            if p != k {
                for j in 0..n {
                    a.swap(k * n + j, p * n + j);
                }
            }
            let pivot = a[k * n + k];
            if pivot == 0.0 {
                continue;
            }
            for i in k + 1..n {
                let l = a[i * n + k] / pivot;
                if l == 0.0 {
                    continue;
                }
                a[i * n + k] = l;
                let (top, bottom) = a.split_at_mut(i * n);
                let row_k = &top[k * n + k + 1..k * n + n];
                let row_i = &mut bottom[k + 1..n];
                for (x, y) in row_i.iter_mut().zip(row_k) {
                    *x -= l * y;
                }
            }
        }
    }

    /// `level.x = A^{-1} level.b` (or many smoothing sweeps when the level is too large).
    fn solve(&mut self, level: &mut Level) {
        if !self.dense {
            level.x.iter_mut().for_each(|v| *v = 0.0);
            for _ in 0..100 {
                level.vanka_sweep(false, VANKA_RELAXATION);
                level.vanka_sweep(true, VANKA_RELAXATION);
            }
            return;
        }
        let y = &mut self.work;
        y.copy_from_slice(&level.b);
        // Compatibility: remove the mean of the continuity right-hand side over each connected
        // component of active cells.
        level.project_compatible(y);
        crate::dense::lu_solve_in_place(&self.lu, &self.pivots, y);
        level.x.copy_from_slice(y);
    }
}

/// Times (seconds) of the phases of one V-cycle, from [`StokesSolver::time_phases`].
#[doc(hidden)]
#[derive(Debug, Clone, Copy, Default)]
pub struct PhaseTimes {
    /// Pre- and post-smoothing on the finest level.
    pub smooth: f64,
    /// Finest residual and its restriction.
    pub residual_restrict: f64,
    /// Prolongation of the correction to the finest level.
    pub prolong: f64,
    /// Everything below the finest level (the coarse-grid correction's V-cycle).
    pub coarse: f64,
    /// One whole V-cycle (the preconditioner, including its copies).
    pub vcycle: f64,
    /// One finest operator application.
    pub apply: f64,
}

/// Workspace of the inner FGMRES of the K-cycle (sized for the first coarse level; a deeper
/// Krylov level uses a prefix of each vector).
struct Inner {
    /// Index of the Krylov level in the hierarchy (0: none, plain V-cycles).
    level: usize,
    basis: Vec<Vec<f64>>,
    z: Vec<Vec<f64>>,
    w: Vec<f64>,
    least_squares: Hessenberg,
}

/// FGMRES steps on the K-cycle's Krylov level (1 step: the stationary rate 0.07 degrades to
/// 0.4 at 256^2; 3 steps: no better than 2).
const INNER_STEPS: usize = 2;
/// The K-cycle's Krylov level is the coarsest level, from the third down, whose spacing is at most
/// this fraction of the smallest body radius, or else the coarsest below the finest with at most
/// [`INNER_RESOLUTION_MIN`]. On coarser levels a particle spans few cells and its rediscretised
/// boundary no longer represents it: the plain V-cycle through them stalls at rates of 0.6-0.8
/// after three cycles (256^2, 16 cells per radius, 7 levels), while with the K-cycle on the level
/// with `h = a/2` it keeps 0.05-0.08 and on `h = a/4` 0.03-0.06 (6 and 5 cycles to 1e-8).
const INNER_RESOLUTION: f64 = 0.25;
/// See [`INNER_RESOLUTION`] (the 80^2 drag-tabulation grid, `h = a/4`, uses its level 1).
const INNER_RESOLUTION_MIN: f64 = 0.5;

/// Restarted flexible GMRES workspace (right preconditioning, preconditioned vectors kept).
struct Krylov {
    basis: Vec<Vec<f64>>,
    z: Vec<Vec<f64>>,
    w: Vec<f64>,
    least_squares: Hessenberg,
}

/// The small least-squares problem of one (F)GMRES cycle of at most `m` steps: the upper
/// Hessenberg matrix `H` (row-major, `(m + 1) x m`), reduced column by column to triangular form
/// by Givens rotations `(cs, sn)` that are also applied to `g = beta e_1`, so that `|g[j + 1]|`
/// is the residual norm after step `j` and `y = R^-1 g` the combination of the directions
/// (Saad 2003, sec. 6.5.3).
struct Hessenberg {
    m: usize,
    h: Vec<f64>,
    cs: Vec<f64>,
    sn: Vec<f64>,
    g: Vec<f64>,
    y: Vec<f64>,
}

impl Hessenberg {
    fn new(m: usize) -> Self {
        Hessenberg {
            m,
            h: vec![0.0; (m + 1) * m],
            cs: vec![0.0; m],
            sn: vec![0.0; m],
            g: vec![0.0; m + 1],
            y: vec![0.0; m],
        }
    }

    /// Starts a cycle from the residual norm `beta`.
    fn start(&mut self, beta: f64) {
        self.g.iter_mut().for_each(|v| *v = 0.0);
        self.g[0] = beta;
    }

    /// Entry `(i, j)` of `H`.
    fn set(&mut self, i: usize, j: usize, value: f64) {
        self.h[i * self.m + j] = value;
    }

    /// Applies the earlier rotations to column `j` (complete up to row `j + 1`), eliminates
    /// `H[j + 1, j]` with a new one, and returns the residual norm `|g[j + 1]|`.
    fn reduce_column(&mut self, j: usize) -> f64 {
        let m = self.m;
        let h = &mut self.h;
        for i in 0..j {
            let (a, b) = (h[i * m + j], h[(i + 1) * m + j]);
            h[i * m + j] = self.cs[i] * a + self.sn[i] * b;
            h[(i + 1) * m + j] = -self.sn[i] * a + self.cs[i] * b;
        }
        let (a, b) = (h[j * m + j], h[(j + 1) * m + j]);
        let r = a.hypot(b);
        let (c, s) = if r > 0.0 { (a / r, b / r) } else { (1.0, 0.0) };
        self.cs[j] = c;
        self.sn[j] = s;
        h[j * m + j] = r;
        h[(j + 1) * m + j] = 0.0;
        self.g[j + 1] = -s * self.g[j];
        self.g[j] *= c;
        self.g[j + 1].abs()
    }

    /// `y = R^-1 g` over the first `used` steps (a zero pivot, a breakdown, gives a zero
    /// coefficient).
    fn solve(&mut self, used: usize) -> &[f64] {
        let m = self.m;
        for i in (0..used).rev() {
            let mut s = self.g[i];
            for l in i + 1..used {
                s -= self.h[i * m + l] * self.y[l];
            }
            let pivot = self.h[i * m + i];
            self.y[i] = if pivot != 0.0 { s / pivot } else { 0.0 };
        }
        &self.y[..used]
    }
}

/// Inertialess flow around rigid circular particles in the closed box of a [`Grid`], by sharp
/// direct forcing on the MAC grid (see the [module documentation](super) and `docs/flow.md`).
///
/// Built once per grid: every workspace (multigrid hierarchy, coarsest factorisation, Krylov basis,
/// warm starts for `3 max_particles` resistance columns) is allocated in [`StokesSolver::new`]; a
/// solve allocates nothing (the lists of cut links grow only when a configuration has more
/// surface than any before it).
///
/// ```
/// use acdep::flow::{mobility, StokesSolver};
/// use acdep::geometry::Circle;
/// use acdep::grid::Grid;
/// use nalgebra::{DMatrix, Vector2};
///
/// // A unit particle (8 cells per radius) in an 8 a x 8 a closed box.
/// let mut solver = StokesSolver::new(Grid::centered(64, 64, 8.0, 8.0), 1);
/// let particle = [Circle::new(Vector2::new(0.5, 0.0), 1.0)];
/// let mut r = DMatrix::zeros(3, 3);
/// let stats = solver.resistance(&particle, 1e-8, 100, &mut r).unwrap();
/// assert!(stats.relative_residual <= 1e-8);
/// assert!((&r - r.transpose()).norm() < 1e-6 * r.norm()); // symmetric
/// // Velocity of the particle under a unit force along x (nondimensional).
/// let mut v = [0.0; 3];
/// mobility(&r, &[1.0, 0.0, 0.0], &mut v).unwrap();
/// assert!(v[0] > 0.0 && v[0] < 1.0);
/// ```
pub struct StokesSolver {
    grid: Grid,
    max_particles: usize,
    levels: Vec<Level>,
    coarse: CoarseSolver,
    krylov: Krylov,
    inner: Inner,
    bodies: Vec<Body>,
    particles: Vec<Circle>,
    container: Option<Circle>,
    configured: bool,
    rhs: Vec<f64>,
    solution: Vec<f64>,
    motions: Vec<RigidMotion>,
    loads: Vec<HydrodynamicLoad>,
    warm: Vec<Vec<f64>>,
    warm_valid: Vec<bool>,
    /// The particle count the warm starts belong to (a column's meaning depends on it).
    warm_particles: usize,
}

impl StokesSolver {
    /// A solver for the box of `grid` (nondimensional, lengths in the particle radius scale) and
    /// at most `max_particles` particles. Coarsens by 2 while both cell counts are even and at
    /// least 4 cells would remain along each side; grids with many factors of 2 solve fastest.
    pub fn new(grid: Grid, max_particles: usize) -> Self {
        let mut levels = vec![Level::new(grid, true)];
        let mut g = grid;
        while g.nx.is_multiple_of(2) && g.ny.is_multiple_of(2) && g.nx / 2 >= 4 && g.ny / 2 >= 4 {
            g = Grid {
                nx: g.nx / 2,
                ny: g.ny / 2,
                h: 2.0 * g.h,
                x_min: g.x_min,
                y_min: g.y_min,
            };
            levels.push(Level::new(g, false));
        }
        let n0 = levels[0].n;
        let coarse = CoarseSolver::new(levels.last().map(|l| l.n).unwrap_or(0));
        let m = RESTART;
        let n1 = levels.get(1).map(|l| l.n).unwrap_or(0);
        let mi = INNER_STEPS;
        let inner = Inner {
            level: 0,
            basis: (0..=mi).map(|_| vec![0.0; n1]).collect(),
            z: (0..mi).map(|_| vec![0.0; n1]).collect(),
            w: vec![0.0; n1],
            least_squares: Hessenberg::new(mi),
        };
        StokesSolver {
            inner,
            grid,
            max_particles,
            levels,
            coarse,
            krylov: Krylov {
                basis: (0..=m).map(|_| vec![0.0; n0]).collect(),
                z: (0..m).map(|_| vec![0.0; n0]).collect(),
                w: vec![0.0; n0],
                least_squares: Hessenberg::new(m),
            },
            bodies: Vec::with_capacity(max_particles + 1),
            particles: Vec::with_capacity(max_particles),
            container: None,
            configured: false,
            rhs: vec![0.0; n0],
            solution: vec![0.0; n0],
            motions: Vec::with_capacity(max_particles),
            loads: Vec::with_capacity(max_particles),
            warm: (0..3 * max_particles).map(|_| vec![0.0; n0]).collect(),
            warm_valid: vec![false; 3 * max_particles],
            warm_particles: 0,
        }
    }

    /// The grid.
    pub fn grid(&self) -> &Grid {
        &self.grid
    }

    /// Number of multigrid levels (including the finest).
    pub fn levels(&self) -> usize {
        self.levels.len()
    }

    /// Forgets every initial guess: the next solves start from zero instead of the previous
    /// solution of the same problem (for benchmarks and reproducible cold starts).
    pub fn clear_warm_starts(&mut self) {
        self.solution.iter_mut().for_each(|v| *v = 0.0);
        self.warm_valid.iter_mut().for_each(|v| *v = false);
    }

    /// The initial guess of column `column` of the next [`StokesSolver::resistance`]: that
    /// column's last solution (velocities and pressure of the unit motion, as many values as
    /// [`StokesSolver::unknowns`]), or `None` when the column starts from zero. With
    /// [`StokesSolver::set_warm_start`] it makes the solver's history savable: a solver given the
    /// same initial guesses and the same particles returns a bit-identical resistance matrix.
    pub fn warm_start(&self, column: usize) -> Option<&[f64]> {
        (column < 3 * self.warm_particles && self.warm_valid[column])
            .then(|| self.warm[column].as_slice())
    }

    /// Sets the initial guess of column `column` of the next resistance of `particles` particles:
    /// `Some` values as returned by [`StokesSolver::warm_start`], or `None` for zero. Guesses of
    /// another particle count are forgotten first. A count above the solver's maximum, a column
    /// outside `0..3 particles`, a guess of the wrong length or with a non-finite value are
    /// rejected and leave the solver unchanged.
    pub fn set_warm_start(
        &mut self,
        particles: usize,
        column: usize,
        guess: Option<&[f64]>,
    ) -> Result<()> {
        if particles > self.max_particles || column >= 3 * particles {
            return Err(Error::State(format!(
                "a warm start for column {column} of {particles} particles (this Stokes solver \
                 has at most {} particles, 3 columns each)",
                self.max_particles
            )));
        }
        if let Some(g) = guess {
            if g.len() != self.solution.len() {
                return Err(Error::State(format!(
                    "a Stokes warm start of {} values for {} unknowns",
                    g.len(),
                    self.solution.len()
                )));
            }
            if g.iter().any(|v| !v.is_finite()) {
                return Err(Error::State(
                    "a Stokes warm start with a non-finite value".into(),
                ));
            }
        }
        if particles != self.warm_particles {
            self.warm_valid.iter_mut().for_each(|v| *v = false);
            self.warm_particles = particles;
        }
        match guess {
            Some(g) => {
                self.warm[column].copy_from_slice(g);
                self.warm_valid[column] = true;
            }
            None => self.warm_valid[column] = false,
        }
        Ok(())
    }

    /// Number of unknowns of one solve (velocities on the faces and pressures at the cells of the
    /// finest level): the length of a warm start.
    pub fn unknowns(&self) -> usize {
        self.solution.len()
    }

    /// Adds (or removes, with `None`) a fixed circular container: the fluid is inside it, the
    /// region outside it is solid and at rest. Used by the concentric-cylinder benchmark.
    pub fn set_container(&mut self, container: Option<Circle>) {
        self.container = container;
        self.configured = false;
    }

    /// Checks the particles and, when they differ from the previous call, reclassifies every
    /// level and refactorises the coarsest one.
    fn configure(&mut self, particles: &[Circle]) -> Result<()> {
        if particles.len() > self.max_particles {
            return Err(Error::State(format!(
                "{} particles given, but this Stokes solver was built for at most {}",
                particles.len(),
                self.max_particles
            )));
        }
        let g = &self.grid;
        for (n, p) in particles.iter().enumerate() {
            if !(p.center.x.is_finite() && p.center.y.is_finite() && p.radius.is_finite())
                || p.radius <= 0.0
            {
                return Err(Error::State(format!(
                    "particle {n}: centre ({}, {}) and radius {} must be finite, radius > 0",
                    p.center.x, p.center.y, p.radius
                )));
            }
            if p.center.x - p.radius <= g.x_min
                || p.center.x + p.radius >= g.x_max()
                || p.center.y - p.radius <= g.y_min
                || p.center.y + p.radius >= g.y_max()
            {
                return Err(Error::State(format!(
                    "particle {n} at ({}, {}) with radius {} touches or crosses a wall of the box \
                     [{}, {}] x [{}, {}]",
                    p.center.x,
                    p.center.y,
                    p.radius,
                    g.x_min,
                    g.x_max(),
                    g.y_min,
                    g.y_max()
                )));
            }
            for (m, q) in particles.iter().enumerate().take(n) {
                if p.gap(q) <= 0.0 {
                    return Err(Error::State(format!("particles {m} and {n} overlap")));
                }
            }
        }
        if self.configured && self.particles.as_slice() == particles {
            return Ok(());
        }
        self.particles.clear();
        self.particles.extend_from_slice(particles);
        self.bodies.clear();
        self.bodies.extend(particles.iter().map(|&circle| Body {
            circle,
            solid_inside: true,
        }));
        if let Some(circle) = self.container {
            self.bodies.push(Body {
                circle,
                solid_inside: false,
            });
        }
        let last = self.levels.len() - 1;
        for (l, level) in self.levels.iter_mut().enumerate() {
            level.classify(&self.bodies, l == 0, l == 0 || l == last);
        }
        self.coarse.factor(&mut self.levels[last]);
        let a_min = self
            .bodies
            .iter()
            .map(|b| b.circle.radius)
            .fold(f64::INFINITY, f64::min);
        let resolves = |l: usize, fraction: f64| self.levels[l].grid.h <= fraction * a_min;
        self.inner.level = (2..last)
            .rev()
            .find(|&l| resolves(l, INNER_RESOLUTION))
            .or_else(|| (1..last).rev().find(|&l| resolves(l, INNER_RESOLUTION_MIN)))
            .unwrap_or(0);
        self.configured = true;
        Ok(())
    }

    /// Rigid velocity of body `owner` at `p` under `motions` (zero for the container and walls).
    #[inline]
    fn rigid_velocity(
        motions: &[RigidMotion],
        particles: &[Circle],
        owner: usize,
        p: Vector2<f64>,
    ) -> Vector2<f64> {
        if owner >= particles.len() {
            return Vector2::zeros();
        }
        let m = &motions[owner];
        let r = p - particles[owner].center;
        m.velocity + m.angular_velocity * Vector2::new(-r.y, r.x)
    }

    /// Right-hand side of eqs. (F1, F2) for the given particle motions.
    fn build_rhs(&mut self) {
        self.rhs.iter_mut().for_each(|v| *v = 0.0);
        let l0 = &self.levels[0];
        for link in &l0.cut_links {
            let ub = Self::rigid_velocity(
                &self.motions,
                &self.particles,
                link.owner as usize,
                link.point,
            );
            self.rhs[link.row] -= link.inv_theta * ub[link.comp as usize];
        }
        for face in &l0.solid_faces {
            let us = Self::rigid_velocity(
                &self.motions,
                &self.particles,
                face.owner as usize,
                face.point,
            );
            self.rhs[face.cell] -= face.sign * us[face.comp as usize];
        }
        // Per-component compatibility (only pockets cut off by sub-cell gaps are affected; the
        // loads account for it through the component-mean pressure, eq. F4).
        self.levels[0].project_compatible(&mut self.rhs);
    }

    /// One multigrid V-cycle for `levels[0].b`, starting from `levels[0].x`. The level `k` below
    /// this one (when `inner` is given) is solved by a few FGMRES steps preconditioned by the
    /// V-cycle below it instead of by one V-cycle (a K-cycle, Notay and Vassilevski 2008).
    fn vcycle(
        levels: &mut [Level],
        coarse: &mut CoarseSolver,
        inner: Option<&mut Inner>,
        k: usize,
    ) {
        if k == 0 {
            if let Some(work) = inner {
                Self::inner_solve(levels, coarse, work);
                return;
            }
        }
        let (this, rest) = levels.split_first_mut().expect("a level");
        if rest.is_empty() {
            coarse.solve(this);
            return;
        }
        for _ in 0..SMOOTHING_SWEEPS {
            this.vanka_sweep(false, VANKA_RELAXATION);
            this.vanka_sweep(true, VANKA_RELAXATION);
        }
        let next = &mut rest[0];
        residual_restrict(this, next);
        next.x.iter_mut().for_each(|v| *v = 0.0);
        Self::vcycle(rest, coarse, inner, k.wrapping_sub(1));
        prolong_add(&rest[0], this);
        for _ in 0..SMOOTHING_SWEEPS {
            this.vanka_sweep(true, VANKA_RELAXATION);
            this.vanka_sweep(false, VANKA_RELAXATION);
        }
    }

    /// `levels[0].x ~ A^{-1} levels[0].b` by [`INNER_STEPS`] FGMRES steps from zero, each
    /// preconditioned by one V-cycle of `levels` (the K-cycle's Krylov level).
    fn inner_solve(levels: &mut [Level], coarse: &mut CoarseSolver, k: &mut Inner) {
        let n = levels[0].n;
        let m = INNER_STEPS;
        let beta = norm(&levels[0].b);
        if beta == 0.0 {
            levels[0].x.iter_mut().for_each(|v| *v = 0.0);
            return;
        }
        let inv = 1.0 / beta;
        for (v, b) in k.basis[0][..n].iter_mut().zip(&levels[0].b) {
            *v = b * inv;
        }
        k.least_squares.start(beta);
        let mut used = 0;
        for j in 0..m {
            levels[0].b.copy_from_slice(&k.basis[j][..n]);
            levels[0].x.iter_mut().for_each(|v| *v = 0.0);
            Self::vcycle(levels, coarse, None, usize::MAX);
            k.z[j][..n].copy_from_slice(&levels[0].x);
            levels[0].apply(&k.z[j][..n], &mut k.w[..n]);
            let w = &mut k.w[..n];
            for i in 0..=j {
                let h = dot(w, &k.basis[i][..n]);
                k.least_squares.set(i, j, h);
                for (x, v) in w.iter_mut().zip(&k.basis[i][..n]) {
                    *x -= h * v;
                }
            }
            let h_next = norm(w);
            k.least_squares.set(j + 1, j, h_next);
            if h_next > 0.0 {
                let inv = 1.0 / h_next;
                for (v, x) in k.basis[j + 1][..n].iter_mut().zip(w.iter()) {
                    *v = x * inv;
                }
            }
            k.least_squares.reduce_column(j);
            used = j + 1;
            if h_next == 0.0 {
                break;
            }
        }
        let y = k.least_squares.solve(used);
        let x = &mut levels[0].x;
        x.iter_mut().for_each(|v| *v = 0.0);
        for (yi, z) in y.iter().zip(&k.z) {
            for (x, z) in x.iter_mut().zip(&z[..n]) {
                *x += yi * z;
            }
        }
    }

    /// `out = M input`: one V-cycle from zero. The vectors are swapped into the finest level's
    /// `b` and `x` and back (the V-cycle only reads the finest `b`), instead of copied.
    fn precondition(
        levels: &mut [Level],
        coarse: &mut CoarseSolver,
        inner: &mut Inner,
        input: &mut Vec<f64>,
        out: &mut Vec<f64>,
    ) {
        out.iter_mut().for_each(|v| *v = 0.0);
        std::mem::swap(&mut levels[0].b, input);
        std::mem::swap(&mut levels[0].x, out);
        let k = inner.level;
        Self::vcycle(levels, coarse, (k > 0).then_some(inner), k);
        std::mem::swap(&mut levels[0].b, input);
        std::mem::swap(&mut levels[0].x, out);
    }

    /// Applies the finest-level operator once to the current solution (the work unit of the
    /// benchmarks); returns a checksum so that the call cannot be optimised away.
    pub fn apply_operator_once(&mut self) -> f64 {
        let l0 = &self.levels[0];
        l0.apply(&self.solution, &mut self.krylov.w);
        self.krylov.w[self.krylov.w.len() / 2]
    }

    /// Times the phases of one V-cycle on the current configuration (call after a solve) with the
    /// caller's `clock` (seconds), the minimum over `reps` repetitions each: for the benchmark's
    /// split of the cost in work units. Overwrites only the multigrid scratch vectors.
    #[doc(hidden)]
    pub fn time_phases(&mut self, clock: &mut dyn FnMut() -> f64, reps: usize) -> PhaseTimes {
        let mut t = PhaseTimes::default();
        let best = |t_best: &mut f64, dt: f64| *t_best = t_best.min(dt);
        t.smooth = f64::INFINITY;
        t.residual_restrict = f64::INFINITY;
        t.prolong = f64::INFINITY;
        t.coarse = f64::INFINITY;
        t.vcycle = f64::INFINITY;
        t.apply = f64::INFINITY;
        for _ in 0..reps {
            let (l0, rest) = self.levels.split_first_mut().expect("a level");
            l0.b.copy_from_slice(&self.rhs);
            l0.x.copy_from_slice(&self.solution);
            let c0 = clock();
            for _ in 0..SMOOTHING_SWEEPS {
                l0.vanka_sweep(false, VANKA_RELAXATION);
                l0.vanka_sweep(true, VANKA_RELAXATION);
            }
            for _ in 0..SMOOTHING_SWEEPS {
                l0.vanka_sweep(true, VANKA_RELAXATION);
                l0.vanka_sweep(false, VANKA_RELAXATION);
            }
            let c1 = clock();
            best(&mut t.smooth, c1 - c0);
            if !rest.is_empty() {
                let c0 = clock();
                residual_restrict(l0, &mut rest[0]);
                let c1 = clock();
                rest[0].x.iter_mut().for_each(|v| *v = 0.0);
                let k = self.inner.level;
                Self::vcycle(
                    rest,
                    &mut self.coarse,
                    (k > 0).then_some(&mut self.inner),
                    k.wrapping_sub(1),
                );
                let c2 = clock();
                prolong_add(&rest[0], l0);
                let c3 = clock();
                best(&mut t.residual_restrict, c1 - c0);
                best(&mut t.coarse, c2 - c1);
                best(&mut t.prolong, c3 - c2);
            }
            let c0 = clock();
            Self::precondition(
                &mut self.levels,
                &mut self.coarse,
                &mut self.inner,
                &mut self.rhs,
                &mut self.krylov.z[0],
            );
            let c1 = clock();
            best(&mut t.vcycle, c1 - c0);
            let c0 = clock();
            self.levels[0].apply(&self.solution, &mut self.krylov.w);
            let c1 = clock();
            best(&mut t.apply, c1 - c0);
        }
        for v in [&mut t.residual_restrict, &mut t.coarse, &mut t.prolong] {
            if !v.is_finite() {
                *v = 0.0;
            }
        }
        t
    }

    /// Solves `A x = rhs` for `self.solution` (initial guess in it): the stationary multigrid
    /// iteration, and flexible GMRES from where it left off if it stalls.
    fn iterate(&mut self, tolerance: f64, max_iterations: usize) -> Result<SolveStats> {
        let (stats, converged) = self.multigrid(tolerance, max_iterations)?;
        if converged {
            return Ok(stats);
        }
        let mut more = self.gmres(tolerance, max_iterations - stats.iterations)?;
        more.iterations += stats.iterations;
        Ok(more)
    }

    /// The V-cycle as a stationary iteration `x <- x + M (b - A x)` on `self.solution`. The
    /// stopping test needs no operator application of its own: the residual of the pre-smoothed
    /// iterate is computed by the fused residual restriction of the next cycle anyway, so the
    /// test is made there and the pre-smoothed iterate returned. Returns whether it converged;
    /// it gives up (for the caller's FGMRES) when a cycle reduces the residual by less than
    /// [`STALL`] or at `max_iterations`.
    fn multigrid(&mut self, tolerance: f64, max_iterations: usize) -> Result<(SolveStats, bool)> {
        let b_norm = norm(&self.rhs);
        if b_norm == 0.0 {
            self.solution.iter_mut().for_each(|v| *v = 0.0);
            return Ok((SolveStats::default(), true));
        }
        if self.levels.len() < 2 {
            return Ok((SolveStats::default(), false));
        }
        // A warm start may already be converged: then it is returned unchanged (the pre-smoothing
        // would move it within the tolerance). A zero start has the residual `b`.
        if self.solution.iter().any(|&v| v != 0.0) {
            let k = &mut self.krylov;
            self.levels[0].apply(&self.solution, &mut k.w);
            for (r, b) in k.w.iter_mut().zip(&self.rhs) {
                *r = b - *r;
            }
            let relative = norm(&k.w) / b_norm;
            if relative <= tolerance {
                return Ok((
                    SolveStats {
                        iterations: 0,
                        relative_residual: relative,
                    },
                    true,
                ));
            }
        }
        std::mem::swap(&mut self.levels[0].b, &mut self.rhs);
        std::mem::swap(&mut self.levels[0].x, &mut self.solution);
        let mut iterations = 0;
        let mut previous = f64::INFINITY;
        let mut converged = false;
        let mut relative;
        // The last rate predicts convergence during the next pre-smoothing.
        let mut missed = false;
        loop {
            let (l0, rest) = self.levels.split_first_mut().expect("a level");
            if missed && SMOOTHING_SWEEPS == 1 {
                // Near convergence the forward half of the pre-smoothing often suffices (256^2,
                // one particle: 1.06e-7 after four cycles, 1.13e-8 after the fifth
                // post-smoothing, 8.0e-9 after the forward sweep, 6.4e-9 after the backward
                // one): check after it by one residual pass (about 1 WU) before the backward
                // sweep and the fused residual restriction (about 4 WU). The check does not
                // change the iterate, so when it fails the iteration goes on as without it.
                l0.vanka_sweep(false, VANKA_RELAXATION);
                let checked = l0.residual_norm2().sqrt() / b_norm;
                if checked <= tolerance {
                    relative = checked;
                    converged = true;
                    break;
                }
                l0.vanka_sweep(true, VANKA_RELAXATION);
            } else {
                for _ in 0..SMOOTHING_SWEEPS {
                    l0.vanka_sweep(false, VANKA_RELAXATION);
                    l0.vanka_sweep(true, VANKA_RELAXATION);
                }
            }
            missed = false;
            relative = residual_restrict(l0, &mut rest[0]).sqrt() / b_norm;
            if !relative.is_finite() || relative <= tolerance {
                converged = relative.is_finite();
                break;
            }
            if iterations >= max_iterations || relative > STALL * previous {
                break;
            }
            let rate = if previous.is_finite() {
                relative / previous
            } else {
                1.0
            };
            previous = relative;
            rest[0].x.iter_mut().for_each(|v| *v = 0.0);
            let k = self.inner.level;
            Self::vcycle(
                rest,
                &mut self.coarse,
                (k > 0).then_some(&mut self.inner),
                k.wrapping_sub(1),
            );
            prolong_add(&rest[0], l0);
            for _ in 0..SMOOTHING_SWEEPS {
                l0.vanka_sweep(true, VANKA_RELAXATION);
                l0.vanka_sweep(false, VANKA_RELAXATION);
            }
            iterations += 1;
            // When the last rate predicts convergence, check the post-smoothed iterate with one
            // residual pass (about one work unit) instead of the next pre-smoothing and fused
            // residual restriction (about five); if it has not converged, the cycle goes on. (The
            // residual after the post-smoothing is 1.8-2 times the one after the next
            // pre-smoothing, hence the factor 2 in the prediction.)
            if 2.0 * relative * rate <= tolerance {
                let checked = l0.residual_norm2().sqrt() / b_norm;
                if checked <= tolerance {
                    relative = checked;
                    converged = true;
                    break;
                }
                missed = true;
            } else if relative * rate <= tolerance {
                // Predicted to converge in the next pre-smoothing, but not after this
                // post-smoothing: try the forward half of it first.
                missed = true;
            }
        }
        std::mem::swap(&mut self.levels[0].b, &mut self.rhs);
        std::mem::swap(&mut self.levels[0].x, &mut self.solution);
        if !relative.is_finite() {
            return Err(Error::Solver(
                "the Stokes residual is not finite (check the particle geometry)".into(),
            ));
        }
        Ok((
            SolveStats {
                iterations,
                relative_residual: relative,
            },
            converged,
        ))
    }

    /// Solves `A x = rhs` for `self.solution` (initial guess in it) by restarted flexible GMRES
    /// (Saad 1993) with one V-cycle as the right preconditioner.
    fn gmres(&mut self, tolerance: f64, max_iterations: usize) -> Result<SolveStats> {
        let n = self.rhs.len();
        let b_norm = norm(&self.rhs);
        if b_norm == 0.0 {
            self.solution.iter_mut().for_each(|v| *v = 0.0);
            return Ok(SolveStats {
                iterations: 0,
                relative_residual: 0.0,
            });
        }
        let m = RESTART;
        let k = &mut self.krylov;
        let mut iterations = 0;
        let mut relative;
        loop {
            // r = b - A x into basis[0]
            self.levels[0].apply(&self.solution, &mut k.basis[0]);
            for (r, b) in k.basis[0].iter_mut().zip(&self.rhs) {
                *r = b - *r;
            }
            let beta = norm(&k.basis[0]);
            relative = beta / b_norm;
            if !relative.is_finite() {
                return Err(Error::Solver(
                    "the Stokes residual is not finite (check the particle geometry)".into(),
                ));
            }
            if relative <= tolerance || iterations >= max_iterations {
                break;
            }
            k.basis[0].iter_mut().for_each(|v| *v /= beta);
            k.least_squares.start(beta);
            let mut used = 0;
            for j in 0..m {
                Self::precondition(
                    &mut self.levels,
                    &mut self.coarse,
                    &mut self.inner,
                    &mut k.basis[j],
                    &mut k.z[j],
                );
                // Modified Gram-Schmidt, each subtraction fused with the next projection (or,
                // for the last one, with the new norm): j + 2 passes over `w` instead of
                // 2 (j + 1) + 1, the same projections as the textbook loop. (Classical
                // Gram-Schmidt in cache blocks was measured no faster: with a good preconditioner
                // `A z_j` is nearly `v_j`, so it needs its second pass.)
                self.levels[0].apply(&k.z[j], &mut k.w);
                let mut hij = dot(&k.w, &k.basis[0]);
                for i in 0..=j {
                    k.least_squares.set(i, j, hij);
                    let next = (i < j).then(|| k.basis[i + 1].as_slice());
                    hij = subtract_dot(&mut k.w, hij, &k.basis[i], next);
                }
                let h_next = hij.sqrt();
                k.least_squares.set(j + 1, j, h_next);
                if h_next > 0.0 {
                    let inv = 1.0 / h_next;
                    for (v, w) in k.basis[j + 1].iter_mut().zip(&k.w) {
                        *v = w * inv;
                    }
                }
                let estimate = k.least_squares.reduce_column(j) / b_norm;
                iterations += 1;
                used = j + 1;
                if estimate <= tolerance || iterations >= max_iterations || h_next == 0.0 {
                    break;
                }
            }
            // x += Z y, y = R^-1 g
            let y = k.least_squares.solve(used);
            combine(&mut self.solution, &k.z[..used], y);
        }
        debug_assert_eq!(n, self.solution.len());
        if relative > tolerance {
            return Err(Error::Solver(format!(
                "the Stokes solve did not reach the relative residual {tolerance:e} in \
                 {max_iterations} iterations (reached {relative:e})"
            )));
        }
        Ok(SolveStats {
            iterations,
            relative_residual: relative,
        })
    }

    /// Solves for the flow of prescribed rigid motions of `particles` (walls, and the container if
    /// any, at rest). Then [`StokesSolver::loads`] gives the hydrodynamic force and torque on each
    /// particle and [`StokesSolver::write_fields`] the velocity and pressure.
    pub fn solve_motion(
        &mut self,
        particles: &[Circle],
        velocities: &[RigidMotion],
        tolerance: f64,
        max_iterations: usize,
    ) -> Result<SolveStats> {
        if velocities.len() != particles.len() {
            return Err(Error::State(format!(
                "{} rigid motions given for {} particles",
                velocities.len(),
                particles.len()
            )));
        }
        if velocities.iter().any(|m| {
            !(m.velocity.x.is_finite()
                && m.velocity.y.is_finite()
                && m.angular_velocity.is_finite())
        }) {
            return Err(Error::State(
                "a prescribed rigid motion is not finite".into(),
            ));
        }
        self.loads.clear();
        check_tolerance(tolerance)?;
        self.configure(particles)?;
        self.motions.clear();
        self.motions.extend_from_slice(velocities);
        self.build_rhs();
        zero_fixed(&self.levels[0], &mut self.solution);
        let stats = self.iterate(tolerance, max_iterations)?;
        self.levels[0].component_means(&self.solution);
        let mut q = [0.0; 3];
        for i in 0..particles.len() {
            self.energy_gradient_one(i, &mut q);
            let a = particles[i].radius;
            self.loads.push(HydrodynamicLoad {
                force: Vector2::new(-q[0], -q[1]),
                // Torque from the true (symmetric) stress: T = T_pseudo - 2 pi a^2 Omega (eq. F5).
                torque: -q[2] - 2.0 * PI * a * a * velocities[i].angular_velocity,
            });
        }
        Ok(stats)
    }

    /// `Q = dE*/dV`: the derivative of the discrete dissipation functional with respect to the
    /// rigid-motion components (x, y translation, rotation) of `particle`, from the current
    /// solution (eq. F4 of `docs/flow.md`):
    /// `Q_k = sum_{cut links} (U_b - u_P)/theta w_k(x_b) - sum_{fixed faces s of active cells c}
    /// q_c sign_s w_k(x_s)`, `w_k` the unit rigid motion `k` of the particle.
    fn energy_gradient_one(&self, particle: usize, out: &mut [f64; 3]) {
        *out = [0.0; 3];
        let l0 = &self.levels[0];
        let oq = l0.oq();
        let x = &self.solution;
        let centre = self.particles[particle].center;
        for link in &l0.cut_links {
            if link.owner as usize != particle {
                continue;
            }
            let c = link.comp as usize;
            let ub = Self::rigid_velocity(&self.motions, &self.particles, particle, link.point)[c];
            let flux = (ub - x[link.row]) * link.inv_theta;
            let r = link.point - centre;
            out[c] += flux;
            out[2] += flux * if c == 0 { -r.y } else { r.x };
        }
        for face in &l0.solid_faces {
            if face.owner as usize != particle {
                continue;
            }
            let c = face.comp as usize;
            // The pressure relative to its component mean: the derivative of the projected
            // constraint of `build_rhs` (zero change for a compatible component).
            let component = l0.component[face.cell - oq] as usize;
            let s = (x[face.cell] - l0.component_sum[component]) * face.sign;
            let r = face.point - centre;
            out[c] -= s;
            out[2] -= s * if c == 0 { -r.y } else { r.x };
        }
    }

    /// The grand resistance matrix `R` (3N x 3N, order p0.ux, p0.uy, p0.omega, p1.ux, ...) of
    /// `particles` in the box: the hydrodynamic force and torque on the particles moving with
    /// `V` through fluid at rest at the walls are `-R V`. Nondimensional: in units of `mu`
    /// (force/velocity), `mu a` (mixed) and `mu a^2` (torque/angular velocity). One solve per
    /// column, all sharing the classification and coarse factorisation, each warm-started from
    /// that column's previous solution. `out` is resized to 3N x 3N if needed. The returned
    /// statistics are the total iterations and the largest final relative residual.
    pub fn resistance(
        &mut self,
        particles: &[Circle],
        tolerance: f64,
        max_iterations: usize,
        out: &mut DMatrix<f64>,
    ) -> Result<SolveStats> {
        check_tolerance(tolerance)?;
        self.configure(particles)?;
        let np = particles.len();
        let n3 = 3 * np;
        if out.nrows() != n3 || out.ncols() != n3 {
            *out = DMatrix::zeros(n3, n3);
        }
        if np != self.warm_particles {
            // The columns of another particle count are no guesses for these.
            self.warm_valid.iter_mut().for_each(|v| *v = false);
            self.warm_particles = np;
        }
        let mut total = SolveStats::default();
        for col in 0..n3 {
            self.motions.clear();
            for i in 0..np {
                let mut m = RigidMotion::default();
                if i == col / 3 {
                    match col % 3 {
                        0 => m.velocity.x = 1.0,
                        1 => m.velocity.y = 1.0,
                        _ => m.angular_velocity = 1.0,
                    }
                }
                self.motions.push(m);
            }
            self.build_rhs();
            if self.warm_valid[col] {
                self.solution.copy_from_slice(&self.warm[col]);
            } else {
                self.solution.iter_mut().for_each(|v| *v = 0.0);
            }
            zero_fixed(&self.levels[0], &mut self.solution);
            let stats = self.iterate(tolerance, max_iterations)?;
            self.levels[0].component_means(&self.solution);
            self.warm[col].copy_from_slice(&self.solution);
            self.warm_valid[col] = true;
            total.iterations += stats.iterations;
            total.relative_residual = total.relative_residual.max(stats.relative_residual);
            for i in 0..np {
                let mut q = [0.0; 3];
                self.energy_gradient_one(i, &mut q);
                for k in 0..3 {
                    out[(3 * i + k, col)] = q[k];
                }
            }
            if col % 3 == 2 {
                let a = particles[col / 3].radius;
                out[(col, col)] += 2.0 * PI * a * a;
            }
        }
        Ok(total)
    }

    /// Hydrodynamic force and torque on each particle from the last [`StokesSolver::solve_motion`]
    /// (nondimensional: force per length in `mu U`, torque per length in `mu U a`).
    pub fn loads(&self) -> &[HydrodynamicLoad] {
        &self.loads
    }

    /// The velocity and pressure of the last solve: `u` on the `(nx+1) x ny` vertical faces,
    /// `v` on the `nx x (ny+1)` horizontal faces (rigid velocities inside the particles, zero at
    /// the walls), `p` at the `nx ny` cell centres (nondimensional, `mu U / a`; zero mean over the
    /// fluid cells, NaN-free: 0 inside the particles). Errors if a slice has the wrong length.
    pub fn write_fields(&self, u: &mut [f64], v: &mut [f64], p: &mut [f64]) -> Result<()> {
        let l0 = &self.levels[0];
        let (nx, ny) = (l0.nx, l0.ny);
        if u.len() != l0.nu || v.len() != l0.nv || p.len() != nx * ny {
            return Err(Error::State(format!(
                "field buffers must hold {} u, {} v and {} p values",
                l0.nu,
                l0.nv,
                nx * ny
            )));
        }
        for k in 0..l0.nu + l0.nv {
            let value = if l0.flags[k] & FREE != 0 {
                self.solution[k]
            } else {
                let o = l0.owner[k] as usize;
                let vel = if self.configured && o < self.particles.len() && o < self.motions.len() {
                    Self::rigid_velocity(&self.motions, &self.particles, o, l0.node_pos(k))
                } else {
                    Vector2::zeros()
                };
                if k < l0.nu {
                    vel.x
                } else {
                    vel.y
                }
            };
            if k < l0.nu {
                u[k] = value;
            } else {
                v[k - l0.nu] = value;
            }
        }
        let oq = l0.oq();
        let (mut sum, mut count) = (0.0, 0usize);
        for c in 0..nx * ny {
            if l0.active[c] {
                sum += self.solution[oq + c];
                count += 1;
            }
        }
        let mean = if count > 0 { sum / count as f64 } else { 0.0 };
        for c in 0..nx * ny {
            p[c] = if l0.active[c] {
                (self.solution[oq + c] - mean) / l0.grid.h
            } else {
                0.0
            };
        }
        Ok(())
    }
}

impl std::fmt::Debug for StokesSolver {
    /// A summary (the workspaces are large): grid, levels, capacity and current particles.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("StokesSolver")
            .field("grid", &self.grid)
            .field("levels", &self.levels.len())
            .field("max_particles", &self.max_particles)
            .field("particles", &self.particles)
            .field("container", &self.container)
            .field("unknowns", &self.rhs.len())
            .finish_non_exhaustive()
    }
}

fn check_tolerance(tolerance: f64) -> Result<()> {
    if tolerance.is_finite() && tolerance > 0.0 && tolerance < 1.0 {
        Ok(())
    } else {
        Err(Error::State(format!(
            "Stokes tolerance {tolerance} must lie in (0, 1)"
        )))
    }
}

fn zero_fixed(level: &Level, x: &mut [f64]) {
    for k in 0..level.nu + level.nv {
        if level.flags[k] & FREE == 0 {
            x[k] = 0.0;
        }
    }
    let oq = level.oq();
    for c in 0..level.nx * level.ny {
        if !level.active[c] {
            x[oq + c] = 0.0;
        }
    }
}

#[inline]
fn norm(a: &[f64]) -> f64 {
    dot(a, a).sqrt()
}

/// `w -= h v`, then `w . next` (`w . w` for `None`), in one pass, with the lanes of [`dot`].
fn subtract_dot(w: &mut [f64], h: f64, v: &[f64], next: Option<&[f64]>) -> f64 {
    let mut acc = [0.0; 8];
    let n = w.len();
    let full = n - n % 8;
    let (w, v) = (&mut w[..n], &v[..n]);
    match next {
        Some(next) => {
            let next = &next[..n];
            for e in (0..full).step_by(8) {
                for l in 0..8 {
                    let x = w[e + l] - h * v[e + l];
                    w[e + l] = x;
                    acc[l] += x * next[e + l];
                }
            }
            for (l, e) in (full..n).enumerate() {
                let x = w[e] - h * v[e];
                w[e] = x;
                acc[l] += x * next[e];
            }
        }
        None => {
            for e in (0..full).step_by(8) {
                for l in 0..8 {
                    let x = w[e + l] - h * v[e + l];
                    w[e + l] = x;
                    acc[l] += x * x;
                }
            }
            for (l, e) in (full..n).enumerate() {
                let x = w[e] - h * v[e];
                w[e] = x;
                acc[l] += x * x;
            }
        }
    }
    ((acc[0] + acc[4]) + (acc[2] + acc[6])) + ((acc[1] + acc[5]) + (acc[3] + acc[7]))
}

/// Block length of the fused solution update (64 KiB: a block of `x` stays in L2 while the
/// preconditioned vectors stream past it).
const BLOCK: usize = 8192;

/// `x += sum_i y_i z_i` with `x` read and written once (per block) instead of once per `z_i`.
fn combine(x: &mut [f64], z: &[Vec<f64>], y: &[f64]) {
    for (b, xb) in x.chunks_mut(BLOCK).enumerate() {
        let start = b * BLOCK;
        for (&yi, zi) in y.iter().zip(z) {
            for (x, v) in xb
                .iter_mut()
                .zip(&zi[start..start + BLOCK.min(zi.len() - start)])
            {
                *x += yi * v;
            }
        }
    }
}
