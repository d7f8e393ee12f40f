//! Geometric multigrid for the 5-point complex symmetric operator, with operator-dependent
//! coarsening (docs/electric.md, section "Solver").
//!
//! Coarse cells are 2x2 blocks of fine cells (the last block of an odd row or column has one).
//! The coarse face coefficient is the physical series/parallel combination of the fine face
//! coefficients: along each of the fine rows crossing a coarse face, the link from one coarse
//! centre to the next passes through half a fine link, one full fine link and half a fine link
//! in series (eq. M1, `1/G_row = (1/2)/a_1 + 1/a_2 + (1/2)/a_3`); the rows add in parallel.
//! This keeps jumps of the coefficient of many orders of magnitude where they are, which a
//! rediscretisation from a smeared coefficient would not. Where the fine faces that M1 combines
//! differ by more than a factor `GALERKIN_CONTRAST` (next to a conductive or insulating
//! particle), the coarse face gets instead the Galerkin coefficient of `P^T A5 P` lumped to the
//! 5-point form (eq. M1g, `galerkin_crossing`). Prolongation is the tensor product of
//! operator-dependent 1D weights (eq. M2; 3/4, 1/4 in a uniform medium, mirrored at walls with
//! the sign of the wall condition), restriction its transpose, smoothing red-black Gauss-Seidel,
//! reversed after the coarse correction, and the coarsest level is solved exactly: the V-cycle is
//! a complex *symmetric* linear operator, as COCG requires. The cycle exploits its zero initial
//! guess and the red-black ordering (see [`Multigrid::apply`]); a re-solve rebuilds only the part
//! of the hierarchy that depends on changed fine faces ([`Multigrid::set_operator_region`]).

use super::assembly::{CellRegion, C64};

const ZERO: C64 = C64 { re: 0.0, im: 0.0 };

/// Cell flag: the 5-point stencil of the cell is the unit Laplacian (all four faces exactly 1,
/// no wall neighbour), so smoothing and residual need neither coefficients nor the diagonal.
const UNIT: u8 = 1;
/// Cell flag: both prolongation weights are exactly 3/4 and both coarse parents are real cells
/// (no wall mirror), so the transfer uses the constant bilinear weights 9/16, 3/16, 3/16, 1/16.
const STANDARD: u8 = 2;

/// The operator applied to the result of a preconditioner cycle, fused into its last pass:
/// `y = A5 z` (fine level) and, with `dot = Some((w, skip))`, the partial sums
/// `yy = sum |y_c|^2` and `yw = sum conj(y_c) w_c` over the cells with `skip[c] == 0` (the
/// caller adds the others once it has finished `y`), accumulated row by row while `y` is in
/// cache.
pub struct FusedOperator<'a> {
    /// `A5 z`.
    pub y: &'a mut [C64],
    /// The vector `w` of the second sum and the cells left out of both sums.
    pub dot: Option<(&'a [C64], &'a [u8])>,
    /// `sum |y_c|^2` over the cells not skipped.
    pub yy: f64,
    /// `sum conj(y_c) w_c` over the cells not skipped.
    pub yw: C64,
}

impl FusedOperator<'_> {
    /// `y = A5 x` on row `j` of `f`, and its contribution to the sums.
    #[inline]
    fn row(&mut self, f: &Level, x: &[C64], j: usize) {
        f.apply_span(x, self.y, j, 0, f.nx - 1);
        if let Some((w, skip)) = self.dot {
            let row = j * f.nx..(j + 1) * f.nx;
            let (mut yy, mut yw) = (0.0, ZERO);
            for ((y, w), s) in self.y[row.clone()]
                .iter()
                .zip(&w[row.clone()])
                .zip(&skip[row])
            {
                if *s == 0 {
                    yy += y.norm_sqr();
                    yw += y.conj() * w;
                }
            }
            self.yy += yy;
            self.yw += yw;
        }
    }
}

/// One grid level: operator, transfer weights and (coarse levels only) vectors.
#[derive(Debug, Clone)]
struct Level {
    nx: usize,
    ny: usize,
    ax: Vec<C64>,
    ay: Vec<C64>,
    inv_diag: Vec<C64>,
    /// Operator-dependent prolongation weight of the own coarse parent along x / along y for
    /// every cell of this (fine) level (eq. M2); the other parent gets `1 - w`.
    wx: Vec<C64>,
    wy: Vec<C64>,
    /// [`UNIT`] / [`STANDARD`] flags of every cell.
    flags: Vec<u8>,
    /// Solution and right-hand side of the coarse levels (empty on the finest level, whose
    /// vectors are the caller's).
    x: Vec<C64>,
    b: Vec<C64>,
}

impl Level {
    fn new(nx: usize, ny: usize, vectors: bool) -> Self {
        let v = if vectors { nx * ny } else { 0 };
        Level {
            nx,
            ny,
            ax: vec![ZERO; (nx + 1) * ny],
            ay: vec![ZERO; nx * (ny + 1)],
            inv_diag: vec![ZERO; nx * ny],
            wx: vec![C64::new(0.75, 0.0); nx * ny],
            wy: vec![C64::new(0.75, 0.0); nx * ny],
            flags: vec![0; nx * ny],
            x: vec![ZERO; v],
            b: vec![ZERO; v],
        }
    }

    /// Coefficients `(west, east, south, north)` of the four faces of cell `(i, j)`.
    fn face_coefficients(&self, i: usize, j: usize) -> (C64, C64, C64, C64) {
        let (nx, c) = (self.nx, j * self.nx + i);
        (
            self.ax[j * (nx + 1) + i],
            self.ax[j * (nx + 1) + i + 1],
            self.ay[c],
            self.ay[c + nx],
        )
    }

    /// Inverse diagonal and [`UNIT`] flag of the cells of `r`.
    fn update_diagonal(&mut self, r: CellRegion) {
        let (nx, ny) = (self.nx, self.ny);
        let one = C64::new(1.0, 0.0);
        for j in r.j0..=r.j1 {
            for i in r.i0..=r.i1 {
                let c = j * nx + i;
                let (aw, ae, as_, an) = self.face_coefficients(i, j);
                let d = aw + ae + as_ + an;
                self.inv_diag[c] = if d.im == 0.0 && d.re != 0.0 {
                    C64::new(1.0 / d.re, 0.0)
                } else if d.norm() > 0.0 {
                    one / d
                } else {
                    ZERO
                };
                let interior = i > 0 && i + 1 < nx && j > 0 && j + 1 < ny;
                let unit = interior && aw == one && ae == one && as_ == one && an == one;
                self.flags[c] = (self.flags[c] & !UNIT) | if unit { UNIT } else { 0 };
            }
        }
    }

    /// `sum_Q a_PQ x_Q` over the neighbours of cell `(i, j)` (`c = j nx + i`).
    #[inline(always)]
    fn neighbour_sum(&self, x: &[C64], i: usize, j: usize, c: usize) -> C64 {
        let nx = self.nx;
        if self.flags[c] & UNIT != 0 {
            return (x[c - 1] + x[c + 1]) + (x[c - nx] + x[c + nx]);
        }
        let fxr = j * nx + j;
        let mut s = ZERO;
        if i > 0 {
            s += self.ax[fxr + i] * x[c - 1];
        }
        if i + 1 < nx {
            s += self.ax[fxr + i + 1] * x[c + 1];
        }
        if j > 0 {
            s += self.ay[c] * x[c - nx];
        }
        if j + 1 < self.ny {
            s += self.ay[c + nx] * x[c + nx];
        }
        s
    }

    /// Gauss-Seidel update of the cells of row `j` with `(i + j) % 2 == color`.
    #[inline]
    fn relax_row(&self, b: &[C64], x: &mut [C64], color: usize, j: usize) {
        self.relax_span(b, x, color, j, 0, self.nx - 1);
    }

    /// Gauss-Seidel update of the cells `i0..=i1` of row `j` with `(i + j) % 2 == color`.
    #[inline]
    fn relax_span(&self, b: &[C64], x: &mut [C64], color: usize, j: usize, i0: usize, i1: usize) {
        let row = j * self.nx;
        let mut i = i0 + (i0 + j + color) % 2;
        while i <= i1 {
            let c = row + i;
            let s = b[c] + self.neighbour_sum(x, i, j, c);
            x[c] = if self.flags[c] & UNIT != 0 {
                0.25 * s
            } else {
                s * self.inv_diag[c]
            };
            i += 2;
        }
    }

    /// `y = A5 x` on the cells `i0..=i1` of row `j`, with the arithmetic of
    /// [`apply_five_point`](super::assembly::apply_five_point) (same operations in the same
    /// order; on [`UNIT`] cells the unit coefficients are not loaded, which changes no value).
    #[inline]
    fn apply_span(&self, x: &[C64], y: &mut [C64], j: usize, i0: usize, i1: usize) {
        let (nx, ny) = (self.nx, self.ny);
        let row = j * nx;
        let fxr = j * (nx + 1);
        for i in i0..=i1 {
            let c = row + i;
            let xc = x[c];
            if self.flags[c] & UNIT != 0 {
                y[c] = 4.0 * xc - x[c - 1] - x[c + 1] - x[c - nx] - x[c + nx];
                continue;
            }
            let (aw, ae) = (self.ax[fxr + i], self.ax[fxr + i + 1]);
            let (as_, an) = (self.ay[c], self.ay[c + nx]);
            let mut v = (aw + ae + as_ + an) * xc;
            if i > 0 {
                v -= aw * x[c - 1];
            }
            if i + 1 < nx {
                v -= ae * x[c + 1];
            }
            if j > 0 {
                v -= as_ * x[c - nx];
            }
            if j + 1 < ny {
                v -= an * x[c + nx];
            }
            y[c] = v;
        }
    }

    /// First half-sweep from a zero guess on the red cells (`(i + j)` even) of row `j`:
    /// `x = D^-1 b`, no neighbours.
    #[inline]
    fn red_from_zero(&self, b: &[C64], x: &mut [C64], j: usize) {
        let row = j * self.nx;
        let mut i = j % 2;
        while i < self.nx {
            let c = row + i;
            x[c] = if self.flags[c] & UNIT != 0 {
                0.25 * b[c]
            } else {
                b[c] * self.inv_diag[c]
            };
            i += 2;
        }
    }

    /// Red-black symmetric Gauss-Seidel sweep (red then black, then reversed), both colours
    /// fused in one pass over the rows (the second colour lags one row behind).
    fn symmetric_sweep(&self, b: &[C64], x: &mut [C64]) {
        for (first, second) in [(0, 1), (1, 0)] {
            for j in 0..=self.ny {
                if j < self.ny {
                    self.relax_row(b, x, first, j);
                }
                if j >= 1 {
                    self.relax_row(b, x, second, j - 1);
                }
            }
        }
    }
}

/// Series conductance of link pieces `(coefficient, length in fine links)`; 0 if any piece is 0.
#[inline]
fn series(pieces: &[(C64, f64)]) -> C64 {
    // Uniform medium (the common case): no complex division needed beyond the total length.
    let first = pieces[0].0;
    if pieces.iter().all(|&(a, _)| a == first) {
        let length: f64 = pieces.iter().map(|&(_, w)| w).sum();
        return first / length;
    }
    let mut resistance = ZERO;
    for &(a, w) in pieces {
        if a.norm() == 0.0 {
            return ZERO;
        }
        resistance += w / a;
    }
    C64::new(1.0, 0.0) / resistance
}

/// Exact solver of the coarsest level: dense LU factorisation with partial pivoting of the
/// `n x n` 5-point matrix (`n <=` [`DIRECT_CELLS`]), factored once per operator.
#[derive(Debug, Clone)]
struct CoarseLu {
    n: usize,
    /// Row-major `L \ U` factors (unit lower triangle implicit).
    lu: Vec<C64>,
    /// Row interchanges of the elimination, in order.
    pivot: Vec<usize>,
}

impl CoarseLu {
    fn new(n: usize) -> Self {
        CoarseLu {
            n,
            lu: vec![ZERO; n * n],
            pivot: vec![0; n],
        }
    }

    fn factor(&mut self, lev: &Level) {
        let (n, nx, ny) = (self.n, lev.nx, lev.ny);
        let a = &mut self.lu;
        a.iter_mut().for_each(|v| *v = ZERO);
        for j in 0..ny {
            for i in 0..nx {
                let c = j * nx + i;
                let (aw, ae, as_, an) = lev.face_coefficients(i, j);
                a[c * n + c] = aw + ae + as_ + an;
                if i > 0 {
                    a[c * n + c - 1] = -aw;
                }
                if i + 1 < nx {
                    a[c * n + c + 1] = -ae;
                }
                if j > 0 {
                    a[c * n + c - nx] = -as_;
                }
                if j + 1 < ny {
                    a[c * n + c + nx] = -an;
                }
            }
        }
        // Band structure: below the diagonal only the `nx` rows after `k` can hold a nonzero in
        // column `k` (pivot rows included), and a pivot row reaches at most `2 nx` columns
        // beyond the diagonal; the loops skip only entries that are exactly zero.
        for k in 0..n {
            let (rows, cols) = ((k + nx + 1).min(n), (k + 2 * nx + 1).min(n));
            let mut p = k;
            for r in k + 1..rows {
                if a[r * n + k].norm_sqr() > a[p * n + k].norm_sqr() {
                    p = r;
                }
            }
            self.pivot[k] = p;
            if p != k {
                for col in 0..n {
                    a.swap(k * n + col, p * n + col);
                }
            }
            let d = a[k * n + k];
            if d.norm() == 0.0 {
                continue;
            }
            let inv = C64::new(1.0, 0.0) / d;
            for r in k + 1..rows {
                let f = a[r * n + k] * inv;
                a[r * n + k] = f;
                if f != ZERO {
                    for col in k + 1..cols {
                        let u = a[k * n + col];
                        a[r * n + col] -= f * u;
                    }
                }
            }
        }
    }

    /// `x = A^-1 b`.
    fn solve(&self, b: &[C64], x: &mut [C64]) {
        x.copy_from_slice(b);
        crate::dense::lu_solve_in_place(&self.lu, &self.pivot, x);
    }
}

/// The multigrid hierarchy and its workspaces, allocated once for a grid.
#[derive(Debug, Clone)]
pub struct Multigrid {
    levels: Vec<Level>,
    /// Exact solver of the coarsest level (if it has at most [`DIRECT_CELLS`] cells).
    direct: Option<CoarseLu>,
    /// Sign of the mirrored ghost value beyond the x walls / y walls: -1 Dirichlet, +1 insulating.
    mirror_x: f64,
    mirror_y: f64,
}

/// Extra post-smoothing sweeps on the coarse levels (not the finest) of the BiCGStab
/// preconditioner: V(1,1) on the finest level, V(1,1 + COARSE_EXTRA_SWEEPS) below it. Measured
/// (cold / warm iterations at 256^2, 512^2, 1024^2), 0 extra: ratio 1e4 6/8/9 cold, ratio 1e-4
/// 6/7/7, K = 0.5 warm 3; 1 extra: 6/7/7, 6/6/6, 3; 2 extra (default): 6/7/7, 6/6/6, 2;
/// 3 and 4 extra: no further iteration saved. Each extra sweep costs about a sixth of a fine
/// sweep over all coarse levels together. (Measured before the lumped Galerkin coarse faces,
/// M1g; with them, cold for ratio 1e4: none 6/6/7, one 5/5/6, two 5/5/5.)
const COARSE_EXTRA_SWEEPS: usize = 2;

/// Coarsening stops at a level of at most this many cells.
const COARSEST_CELLS: usize = 64;
/// The coarsest level is solved exactly (dense LU) up to this many cells, otherwise (very
/// anisotropic grids) by [`COARSEST_SWEEPS`] symmetric Gauss-Seidel sweeps.
const DIRECT_CELLS: usize = 256;
const COARSEST_SWEEPS: usize = 40;

impl Multigrid {
    /// Hierarchy for an `nx x ny` grid; `dirichlet_x`/`dirichlet_y` give the wall types.
    pub fn new(nx: usize, ny: usize, dirichlet_x: bool, dirichlet_y: bool) -> Self {
        let mut levels = vec![Level::new(nx, ny, false)];
        let (mut n, mut m) = (nx, ny);
        while n * m > COARSEST_CELLS && n >= 2 && m >= 2 {
            n = n.div_ceil(2);
            m = m.div_ceil(2);
            levels.push(Level::new(n, m, true));
        }
        let cells = n * m;
        Multigrid {
            levels,
            direct: (cells <= DIRECT_CELLS).then(|| CoarseLu::new(cells)),
            mirror_x: if dirichlet_x { -1.0 } else { 1.0 },
            mirror_y: if dirichlet_y { -1.0 } else { 1.0 },
        }
    }

    /// Number of levels.
    pub fn depth(&self) -> usize {
        self.levels.len()
    }

    /// Sets the fine operator and builds the coarse ones (eqs. M1, M1g).
    pub fn set_operator(&mut self, ax: &[C64], ay: &[C64]) {
        let (nx, ny) = (self.levels[0].nx, self.levels[0].ny);
        self.set_operator_region(ax, ay, Some(CellRegion::all(nx, ny)));
    }

    /// Like [`set_operator`](Self::set_operator) when only the faces touching the cells of
    /// `changed` differ from the operator of the last call (`None`: no face changed): only the
    /// coarse faces, diagonals and weights that depend on them are recomputed, level by level
    /// (a coarse face depends on the fine faces within one coarse cell of it by M1, within
    /// `COARSE_REACH` coarse cells by M1g; a weight on the faces within two cells along its
    /// line), with the same arithmetic as a full rebuild, so the hierarchy is bit-identical to it.
    pub fn set_operator_region(&mut self, ax: &[C64], ay: &[C64], changed: Option<CellRegion>) {
        let Some(mut u) = changed else {
            return;
        };
        {
            let f = &mut self.levels[0];
            let nx = f.nx;
            for j in u.j0..=u.j1 {
                let row = j * (nx + 1);
                f.ax[row + u.i0..=row + u.i1 + 1].copy_from_slice(&ax[row + u.i0..=row + u.i1 + 1]);
            }
            for j in u.j0..=u.j1 + 1 {
                let row = j * nx;
                f.ay[row + u.i0..=row + u.i1].copy_from_slice(&ay[row + u.i0..=row + u.i1]);
            }
            let (nx, ny) = (f.nx, f.ny);
            f.update_diagonal(u.grown(1, nx, ny));
        }
        for l in 1..self.levels.len() {
            let (fine, coarse) = self.levels.split_at_mut(l);
            let (f, c) = (&mut fine[l - 1], &mut coarse[0]);
            let (nxc, nyc) = (c.nx, c.ny);
            prolongation_weights(f, nxc, nyc, u.grown(3, f.nx, f.ny));
            let halved = CellRegion {
                i0: u.i0 / 2,
                i1: u.i1 / 2,
                j0: u.j0 / 2,
                j1: u.j1 / 2,
            };
            u = halved.grown(COARSE_REACH, nxc, nyc);
            coarsen(
                f,
                c,
                u,
                halved.grown(2, nxc, nyc),
                (self.mirror_x, self.mirror_y),
            );
            c.update_diagonal(u.grown(1, nxc, nyc));
        }
        if let Some(lu) = &mut self.direct {
            lu.factor(self.levels.last().expect("at least one level"));
        }
    }

    /// `z = M r`: one V(1,1) cycle from a zero guess (red-black Gauss-Seidel, red first on the
    /// way down, black first on the way up, exact coarsest solve), so `M` is complex symmetric.
    ///
    /// Equivalent, in exact arithmetic, to the textbook cycle, with three savings that follow
    /// from the zero guess and the red-black ordering: the first red half-sweep is `x = D^-1 b`;
    /// after the pre-smoothing the residual vanishes on the black cells (just relaxed), and on
    /// the red cells it is `sum_Q a_PQ x_Q` (their `b - a_PP x_P` is zero), so only red cells
    /// are restricted; on the way up the black half-sweep overwrites the black values, so the
    /// coarse correction is prolonged to the red cells only.
    pub fn apply(&mut self, r: &[C64], z: &mut [C64]) {
        self.cycle(r, z, None, false);
    }

    /// The cycle of [`apply`](Self::apply); with `Some(y)`, also `y = A5 z` (fine level),
    /// computed in the last pass of the post-smoothing, rows lagging behind the smoothing.
    fn cycle(
        &mut self,
        r: &[C64],
        z: &mut [C64],
        mut y: Option<&mut FusedOperator>,
        coarse_extra: bool,
    ) {
        let last = self.levels.len() - 1;
        if last == 0 {
            self.coarsest(r, z);
            if let Some(y) = y {
                let f = &self.levels[0];
                for j in 0..f.ny {
                    y.row(f, z, j);
                }
            }
            return;
        }
        for l in 0..last {
            let (fine, coarse) = self.levels.split_at_mut(l + 1);
            let (f, c) = (&mut fine[l], &mut coarse[0]);
            c.b.iter_mut().for_each(|v| *v = ZERO);
            if l == 0 {
                pre_smooth_restrict(f, r, z, c, self.mirror_x, self.mirror_y);
            } else {
                let (mut x, b) = (std::mem::take(&mut f.x), std::mem::take(&mut f.b));
                pre_smooth_restrict(f, &b, &mut x, c, self.mirror_x, self.mirror_y);
                (f.x, f.b) = (x, b);
            }
        }
        {
            let lev = &mut self.levels[last];
            let (b, mut x) = (std::mem::take(&mut lev.b), std::mem::take(&mut lev.x));
            self.coarsest(&b, &mut x);
            let lev = &mut self.levels[last];
            (lev.b, lev.x) = (b, x);
        }
        for l in (0..last).rev() {
            let (fine, coarse) = self.levels.split_at_mut(l + 1);
            let (f, c) = (&mut fine[l], &coarse[0]);
            if l == 0 {
                prolong_post_smooth(f, r, z, c, (self.mirror_x, self.mirror_y), 0, y.take());
            } else {
                let (mut x, b) = (std::mem::take(&mut f.x), std::mem::take(&mut f.b));
                let extra = if coarse_extra { COARSE_EXTRA_SWEEPS } else { 0 };
                prolong_post_smooth(
                    f,
                    &b,
                    &mut x,
                    c,
                    (self.mirror_x, self.mirror_y),
                    extra,
                    None,
                );
                (f.x, f.b) = (x, b);
            }
        }
    }

    /// `z = M' r`, the cycle of the BiCGStab preconditioner: the V-cycle of
    /// [`apply`](Self::apply) with `COARSE_EXTRA_SWEEPS` (2) more post-smoothing sweeps on every
    /// coarse level (V(1,1) on the finest, V(1,3) below), and `y = A5 z` (the 5-point part of the
    /// fine operator) with the values of [`apply_five_point`](super::assembly::apply_five_point),
    /// computed in the last pass of the cycle (rows lagging behind the post-smoothing). Saves most
    /// of a separate pass of the operator over `z` and the face coefficients. The local solves
    /// around the particles that complete the preconditioner are the caller's
    /// (`electric::solver`), since they involve the tangential corrections.
    ///
    /// (A second post-smoothing sweep on every level including the finest, V(1,2), saved a
    /// BiCGStab iteration in most cases, but the solves it ends are less mirror-symmetric at a
    /// similar final residual: the mirror defect of the DNS pair in `tests/dynamics_dns.rs` grew
    /// from 5e-9 to 1e-7 after five steps, over that test's limit. Not kept. The extra sweeps on
    /// the coarse levels only cost a fraction of a fine sweep and leave that defect at 3e-9.)
    /// Not symmetric (for BiCGStab, not COCG).
    pub fn apply_with_operator(&mut self, r: &[C64], z: &mut [C64], y: &mut FusedOperator) {
        self.cycle(r, z, Some(y), true);
    }

    /// One half-sweep of red-black Gauss-Seidel of `A5 z = b` on the finest level over the cells
    /// of `u` with `(i + j) % 2 == colour` (the values of `z` around `u` enter as fixed).
    pub fn relax_region(&self, u: CellRegion, b: &[C64], z: &mut [C64], colour: usize) {
        let f = &self.levels[0];
        for j in u.j0..=u.j1 {
            f.relax_span(b, z, colour, j, u.i0, u.i1);
        }
    }

    /// `y = A5 z` on the finest level over the cells of `u`, with the arithmetic of
    /// [`apply_five_point`](super::assembly::apply_five_point).
    pub fn apply_region(&self, u: CellRegion, z: &[C64], y: &mut [C64]) {
        let f = &self.levels[0];
        for j in u.j0..=u.j1 {
            f.apply_span(z, y, j, u.i0, u.i1);
        }
    }

    /// Coarsest-level solve `x = A^-1 b` (exact, or symmetric Gauss-Seidel sweeps from zero).
    fn coarsest(&self, b: &[C64], x: &mut [C64]) {
        let lev = self.levels.last().expect("at least one level");
        if let Some(lu) = &self.direct {
            lu.solve(b, x);
        } else {
            x.iter_mut().for_each(|v| *v = ZERO);
            for _ in 0..COARSEST_SWEEPS {
                lev.symmetric_sweep(b, x);
            }
        }
    }
}

/// Pre-smoothing from a zero guess (red `x = D^-1 b`, then black), then restriction of the
/// residual of the red cells `r_P = sum_Q a_PQ x_Q` to `c.b` (which must be zero on entry).
/// One pass over the rows: red row `j`, black row `j - 1`, residual of row `j - 2`.
fn pre_smooth_restrict(f: &Level, b: &[C64], x: &mut [C64], c: &mut Level, mx: f64, my: f64) {
    let ny = f.ny;
    for j in 0..ny + 2 {
        if j < ny {
            f.red_from_zero(b, x, j);
        }
        if (1..=ny).contains(&j) {
            f.relax_row(b, x, 1, j - 1);
        }
        if j >= 2 {
            restrict_red_row(f, x, j - 2, c, mx, my);
        }
    }
}

/// Residual of the red cells of fine row `jf` after the pre-smoothing, restricted (`P^T`) to
/// `c.b`.
#[inline]
fn restrict_red_row(f: &Level, x: &[C64], jf: usize, c: &mut Level, mx: f64, my: f64) {
    let (nxf, nxc, nyc) = (f.nx, c.nx, c.ny);
    let (j0, j1, sy) = parents(jf, nyc, my);
    let (row0, row1) = (j0 * nxc, j1 * nxc);
    let mut i_f = jf % 2;
    while i_f < nxf {
        let k = jf * nxf + i_f;
        let r = f.neighbour_sum(x, i_f, jf, k);
        if f.flags[k] & STANDARD != 0 {
            let ic = i_f / 2;
            let io = if i_f.is_multiple_of(2) {
                ic - 1
            } else {
                ic + 1
            };
            let (r9, r3, r1) = (0.5625 * r, 0.1875 * r, 0.0625 * r);
            c.b[row0 + ic] += r9;
            c.b[row0 + io] += r3;
            c.b[row1 + ic] += r3;
            c.b[row1 + io] += r1;
        } else {
            let (i0, i1, sx) = parents(i_f, nxc, mx);
            let (wx, wy) = (f.wx[k], f.wy[k]);
            let (ox, oy) = (sx * (1.0 - wx), sy * (1.0 - wy));
            c.b[row0 + i0] += wx * wy * r;
            c.b[row0 + i1] += ox * wy * r;
            c.b[row1 + i0] += wx * oy * r;
            c.b[row1 + i1] += ox * oy * r;
        }
        i_f += 2;
    }
}

/// Coarse correction prolonged to the red cells, then post-smoothing black then red (the
/// black half-sweep does not read the black values, so their correction is not needed).
/// One pass over the rows: prolongation to row `j`, black row `j - 1`, red row `j - 2`.
///
/// With `Some(y)`, also `y = A5 x` for the final `x`, row `j - 3` (whose neighbour rows are then
/// final), so the operator application that follows the preconditioner in the Krylov loop reads
/// `x` while it is still in cache.
fn prolong_post_smooth(
    f: &Level,
    b: &[C64],
    x: &mut [C64],
    c: &Level,
    (mx, my): (f64, f64),
    extra: usize,
    mut y: Option<&mut FusedOperator>,
) {
    let ny = f.ny;
    // Sweep `s` (0 the first) relaxes black row `j - 1 - 2s` and red row `j - 2 - 2s`.
    let sweeps = 1 + extra;
    let lag = 2 * sweeps + usize::from(y.is_some());
    for j in 0..ny + lag {
        if j < ny {
            prolong_red_row(f, x, j, c, mx, my);
        }
        for s in 0..sweeps {
            let (black, red) = (1 + 2 * s, 2 + 2 * s);
            if (black..ny + black).contains(&j) {
                f.relax_row(b, x, 1, j - black);
            }
            if (red..ny + red).contains(&j) {
                f.relax_row(b, x, 0, j - red);
            }
        }
        if let Some(y) = y.as_deref_mut() {
            if j > 2 * sweeps {
                y.row(f, x, j - 2 * sweeps - 1);
            }
        }
    }
}

/// `x += P x_coarse` on the red cells of fine row `jf` (operator-dependent weights, eq. M2).
#[inline]
fn prolong_red_row(f: &Level, x: &mut [C64], jf: usize, c: &Level, mx: f64, my: f64) {
    let (nxf, nxc, nyc) = (f.nx, c.nx, c.ny);
    let (j0, j1, sy) = parents(jf, nyc, my);
    let (row0, row1) = (j0 * nxc, j1 * nxc);
    let mut i_f = jf % 2;
    while i_f < nxf {
        let k = jf * nxf + i_f;
        if f.flags[k] & STANDARD != 0 {
            let ic = i_f / 2;
            let io = if i_f.is_multiple_of(2) {
                ic - 1
            } else {
                ic + 1
            };
            x[k] += 0.5625 * c.x[row0 + ic]
                + 0.1875 * (c.x[row0 + io] + c.x[row1 + ic])
                + 0.0625 * c.x[row1 + io];
        } else {
            let (i0, i1, sx) = parents(i_f, nxc, mx);
            let (wx, wy) = (f.wx[k], f.wy[k]);
            let (ox, oy) = (sx * (1.0 - wx), sy * (1.0 - wy));
            x[k] += wx * wy * c.x[row0 + i0]
                + ox * wy * c.x[row0 + i1]
                + wx * oy * c.x[row1 + i0]
                + ox * oy * c.x[row1 + i1];
        }
        i_f += 2;
    }
}

/// Coarse face coefficients from fine ones (eq. M1), for the faces touching the cells of `r`.
///
/// M1 reads the fine faces within one coarse cell of a coarse face, the lumped Galerkin
/// coefficient (M1g) farther: `r` holds the cells whose faces may have changed by M1 or M1g,
/// `m1` the smaller region beyond which only the M1g faces can have changed, so between the two
/// only faces with a high contrast (which decides M1g, from the same faces as M1) are rebuilt.
fn coarsen(f: &Level, c: &mut Level, r: CellRegion, m1: CellRegion, mirror: (f64, f64)) {
    let (nxf, nyf) = (f.nx, f.ny);
    let (nxc, nyc) = (c.nx, c.ny);
    let in_m1 = |ic: usize, jc: usize, along_x: bool| {
        let (ei, ej) = if along_x { (1, 0) } else { (0, 1) };
        (m1.i0..=m1.i1 + ei).contains(&ic) && (m1.j0..=m1.j1 + ej).contains(&jc)
    };
    // Number of fine cells in coarse column I / row J.
    let wide = |i: usize, n: usize| 2 * i + 1 < n;
    // Coarse face on coarse line `ic` (of `nc`; `n` fine cells along the axis) from the fine
    // faces `a(row, k)` of the (one or two) fine rows crossing it: M1, or M1g (`galerkin`,
    // given the coarse cell before the face) where M1's faces have a high contrast; `None`
    // if it need not be rebuilt (outside `m1` and M1).
    let face = |ic: usize,
                n: usize,
                nc: usize,
                rows: usize,
                rebuild: bool,
                a: &dyn Fn(usize, usize) -> C64,
                galerkin: &dyn Fn() -> C64|
     -> Option<C64> {
        let mut g = ZERO;
        if ic == 0 || ic == nc {
            if !rebuild {
                return None;
            }
            let (wall, inner) = if ic == 0 { (0, 1) } else { (n, n - 1) };
            for row in 0..rows {
                g += if wide(if ic == 0 { 0 } else { nc - 1 }, n) {
                    series(&[(a(row, wall), 1.0), (a(row, inner), 0.5)])
                } else {
                    series(&[(a(row, wall), 1.0)])
                };
            }
            return Some(g);
        }
        let line = 2 * ic;
        let w = wide(ic, n);
        let mut v = [[ZERO; 3]; 2];
        for (row, v) in v.iter_mut().enumerate().take(rows) {
            v[0] = a(row, line - 1);
            v[1] = a(row, line);
            v[2] = if w { a(row, line + 1) } else { v[1] };
        }
        if high_contrast(&v[..rows]) {
            return Some(galerkin());
        }
        if !rebuild {
            return None;
        }
        for v in &v[..rows] {
            g += if w {
                series(&[(v[0], 0.5), (v[1], 1.0), (v[2], 0.5)])
            } else {
                series(&[(v[0], 0.5), (v[1], 1.0)])
            };
        }
        Some(g)
    };
    // Vertical coarse faces: coarse line I at fine line 2I (or nxf for the right wall).
    for jc in r.j0..=r.j1 {
        let (jf, rows) = (2 * jc, if 2 * jc + 1 < nyf { 2 } else { 1 });
        for ic in r.i0..=r.i1 + 1 {
            let a = |row: usize, i: usize| f.ax[(jf + row) * (nxf + 1) + i];
            let galerkin = || galerkin_crossing(f, (nxc, nyc), mirror, (ic - 1, jc), true);
            if let Some(g) = face(ic, nxf, nxc, rows, in_m1(ic, jc, true), &a, &galerkin) {
                c.ax[jc * (nxc + 1) + ic] = g;
            }
        }
    }
    // Horizontal coarse faces.
    for jc in r.j0..=r.j1 + 1 {
        for ic in r.i0..=r.i1 {
            let (i_f, rows) = (2 * ic, if 2 * ic + 1 < nxf { 2 } else { 1 });
            let a = |col: usize, j: usize| f.ay[j * nxf + i_f + col];
            let galerkin = || galerkin_crossing(f, (nxc, nyc), mirror, (ic, jc - 1), false);
            if let Some(g) = face(jc, nyf, nyc, rows, in_m1(ic, jc, false), &a, &galerkin) {
                c.ay[jc * nxc + ic] = g;
            }
        }
    }
}

/// Contrast of the fine face coefficients (largest over smallest nonzero modulus) above which
/// a coarse face gets the lumped Galerkin coefficient (M1g) instead of the series/parallel one
/// (M1). The benchmark's interfaces have contrasts of about 1e4 (ratios 1e4, 1e-4), 4.1 (the
/// complex case) and 3 (K = 0.5, where M1g on every non-uniform face was worse: COCG 9 -> 10-11
/// iterations). Thresholds 4 and 1000 changed COCG counts by one at most, no BiCGStab cold
/// count; 10 stays well clear of the K = 0.5 contrast.
const GALERKIN_CONTRAST: f64 = 10.0;

/// How far (in coarse cells) a change of the fine faces of a region reaches into the coarse
/// faces: M1 reads the fine faces within one coarse cell, the lumped Galerkin coefficient (M1g)
/// the weights and faces of the fine cells up to 8-9 fine cells from the coarse face (pairs up
/// to two coarse cells apart, supports of four fine cells, weights reading two more).
const COARSE_REACH: usize = 5;

/// Whether the fine face coefficients that M1 combines into an interior coarse face (the
/// faces `line - 1 ..= line + 1` along each of the fine rows crossing it; symmetric about the
/// coarse face, as mirror symmetry needs) differ by more than [`GALERKIN_CONTRAST`].
#[inline]
fn high_contrast(v: &[[C64; 3]]) -> bool {
    let first = v[0][0];
    // Most faces lie in a uniform medium: no moduli needed there.
    if v.iter().flatten().all(|&a| a == first) {
        return false;
    }
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for a in v.iter().flatten() {
        let m = a.norm_sqr();
        if m > 0.0 {
            lo = lo.min(m);
            hi = hi.max(m);
        }
    }
    hi > GALERKIN_CONTRAST * GALERKIN_CONTRAST * lo
}

/// Prolongation entries of fine cell `(i, j)`: its (up to) four coarse parents `(ic, jc)` and
/// weights, as applied by [`prolong_red_row`] (a mirrored parent beyond a wall folded onto the
/// own one, so it appears once); unused slots have `ic == usize::MAX`.
#[inline]
fn prolongation_entries(
    f: &Level,
    nc: (usize, usize),
    mirror: (f64, f64),
    (i, j): (usize, usize),
) -> [((usize, usize), C64); 4] {
    let k = j * f.nx + i;
    let (i0, i1, sx) = parents(i, nc.0, mirror.0);
    let (j0, j1, sy) = parents(j, nc.1, mirror.1);
    let (wx, wy) = (f.wx[k], f.wy[k]);
    let none = ((usize::MAX, usize::MAX), ZERO);
    // Weights of the two parents along each axis (folded: one parent, both weights).
    let (x0, x1) = if i0 == i1 {
        (wx + sx * (1.0 - wx), None)
    } else {
        (wx, Some(1.0 - wx))
    };
    let (y0, y1) = if j0 == j1 {
        (wy + sy * (1.0 - wy), None)
    } else {
        (wy, Some(1.0 - wy))
    };
    [
        ((i0, j0), x0 * y0),
        x1.map_or(none, |x1| ((i1, j0), x1 * y0)),
        y1.map_or(none, |y1| ((i0, j1), x0 * y1)),
        match (x1, y1) {
            (Some(x1), Some(y1)) => ((i1, j1), x1 * y1),
            _ => none,
        },
    ]
}

/// Lumped Galerkin coefficient (eq. M1g) of the interior coarse face between coarse cell `p`
/// and its neighbour `q` one cell further along x (`along_x`) or y.
///
/// The Galerkin operator `A_c = P^T A5 P` of the cell-centred transfer couples coarse cells up
/// to two apart in each direction (25 points). Lumped to the 5-point face form, every link
/// `(K, L)` of `A_c` that crosses the coarse line between `p` and `q` (`K` on the side of `p`,
/// `L` on the side of `q`, at most two cells apart along the axis) and has at least one end in
/// the row of the face contributes `-A_KL d` (`d` its extent along the axis; half if only one
/// end is in the row). This keeps the second moment of the stencil along the axis, the flux of
/// a linear potential, and gives exactly `a` in a uniform medium `a`, like M1.
///
/// With `A5 = sum_faces a (e_h - e_g)(e_h - e_g)^T + sum_walls a e_h e_h^T`, every entry is a sum
/// over fine faces of `a (dP_K)(dP_L)` (`dP` the difference of the prolongation entries across
/// the face, or the entry itself on a wall face); only fine faces between two of the 4 x 6 fine
/// cells around the coarse face (4 along the axis) touch both supports of a crossing pair, so one
/// pass over those faces gathers the whole sum.
fn galerkin_crossing(
    f: &Level,
    nc: (usize, usize),
    mirror: (f64, f64),
    p: (usize, usize),
    along_x: bool,
) -> C64 {
    let (nx, ny) = (f.nx, f.ny);
    // (along, across) coordinates of the face: `p` at `pa`, `q` at `pa + 1`, row `pr`.
    let (pa, pr) = if along_x { p } else { (p.1, p.0) };
    let (na, nr) = if along_x { (nx, ny) } else { (ny, nx) };
    let to_ij = |a: usize, r: usize| if along_x { (a, r) } else { (r, a) };
    // Prolongation entries of the 4 x 6 fine cells around the face, each coarse parent by its
    // local index in the 4 x 5 coarse cells `(pa - 1 ..= pa + 2) x (pr - 2 ..= pr + 2)` (see
    // [`CROSSING_WEIGHTS`]); cell (a0 + x, r0 + y) at `table[y][x]`.
    let (a0, a1) = (2 * pa, (2 * pa + 3).min(na - 1));
    let (r0, r1) = ((2 * pr).saturating_sub(2), (2 * pr + 3).min(nr - 1));
    let mut table = [[[(NO_PARENT, ZERO); 4]; 4]; 6];
    for r in r0..=r1 {
        for a in a0..=a1 {
            let e = prolongation_entries(f, nc, mirror, to_ij(a, r));
            let t = &mut table[r - r0][a - a0];
            for (slot, ((ic, jc), w)) in t.iter_mut().zip(e) {
                if ic != usize::MAX {
                    let (ka, kr) = if along_x { (ic, jc) } else { (jc, ic) };
                    *slot = ((ka + 1 - pa) + 4 * (kr + 2 - pr), w);
                }
            }
        }
    }
    // `sum W(K, L) dK dL` over the pairs of coarse cells whose prolongation entries differ
    // across a fine face (`d` the differences, dense by local index, `touched` the indices).
    let mut d = [ZERO; 20];
    let quadratic = |h: &[(usize, C64); 4], g: Option<&[(usize, C64); 4]>, d: &mut [C64; 20]| {
        let mut touched = [0usize; 8];
        let mut n = 0;
        let mut seen = 0u32;
        let mut add = |k: usize, w: C64, d: &mut [C64; 20]| {
            if k != NO_PARENT {
                if seen & (1 << k) == 0 {
                    seen |= 1 << k;
                    touched[n] = k;
                    n += 1;
                }
                d[k] += w;
            }
        };
        match g {
            Some(g) => {
                for &(k, w) in h {
                    add(k, -w, d);
                }
                for &(k, w) in g {
                    add(k, w, d);
                }
            }
            None => {
                for &(k, w) in h {
                    add(k, w, d);
                }
            }
        }
        let mut s = ZERO;
        for x in 0..n {
            let k = touched[x];
            let row = &CROSSING_WEIGHTS[k];
            let mut t = ZERO;
            for &l in &touched[x + 1..n] {
                if row[l] != 0.0 {
                    t += row[l] * d[l];
                }
            }
            s += d[k] * t;
        }
        for &k in &touched[..n] {
            d[k] = ZERO;
        }
        s
    };
    // Coefficient of the fine face from cell (a, r) to (a + 1, r) / (a, r + 1) in (along,
    // across) coordinates, or of its wall face.
    let face_along = |a: usize, r: usize| {
        let (i, j) = to_ij(a, r);
        if along_x {
            f.ax[j * (nx + 1) + i]
        } else {
            f.ay[j * nx + i]
        }
    };
    let face_across = |a: usize, r: usize| {
        let (i, j) = to_ij(a, r);
        if along_x {
            f.ay[j * nx + i]
        } else {
            f.ax[j * (nx + 1) + i]
        }
    };
    let mut s = ZERO;
    for r in r0..=r1 {
        for a in a0..=a1 {
            let h = &table[r - r0][a - a0];
            if a < a1 {
                let g = &table[r - r0][a + 1 - a0];
                s += face_along(a + 1, r) * quadratic(h, Some(g), &mut d);
            }
            if r < r1 {
                let g = &table[r + 1 - r0][a - a0];
                s += face_across(a, r + 1) * quadratic(h, Some(g), &mut d);
            }
            // Wall faces: the entries themselves.
            let walls = [
                (a == 0).then(|| face_along(0, r)),
                (a + 1 == na).then(|| face_along(na, r)),
                (r == 0).then(|| face_across(a, 0)),
                (r + 1 == nr).then(|| face_across(a, nr)),
            ];
            for wall in walls.into_iter().flatten() {
                s += wall * quadratic(h, None, &mut d);
            }
        }
    }
    -s
}

/// Local index of "no parent" in [`galerkin_crossing`].
const NO_PARENT: usize = usize::MAX;

/// Weights `W(K, L)` of the lumped Galerkin coefficient (M1g) for the 4 x 5 coarse cells around
/// a coarse face, local index `x + 4 y` for the cell `(pa - 1 + x, pr - 2 + y)` in (along,
/// across) coordinates, the face between `x = 1` and `x = 2` in row `y = 2`: the extent `d`
/// along the axis of a link that crosses the face's line (`d <= 2`), times 1 if both ends are in
/// the row, 1/2 if one is, 0 otherwise.
const CROSSING_WEIGHTS: [[f64; 20]; 20] = crossing_weights();

const fn crossing_weights() -> [[f64; 20]; 20] {
    let mut w = [[0.0; 20]; 20];
    let mut k = 0;
    while k < 20 {
        let mut l = 0;
        while l < 20 {
            let (kx, ky, lx, ly) = (k % 4, k / 4, l % 4, l / 4);
            // Order along the axis: `lo` on the side of `p` (x <= 1), `hi` beyond (x >= 2).
            let (lo, hi) = if kx <= lx { (kx, lx) } else { (lx, kx) };
            if lo <= 1 && hi >= 2 && hi - lo <= 2 {
                let d = (hi - lo) as f64;
                w[k][l] = match (ky == 2, ly == 2) {
                    (true, true) => d,
                    (true, false) | (false, true) => 0.5 * d,
                    _ => 0.0,
                };
            }
            l += 1;
        }
        k += 1;
    }
    w
}

/// 1D interpolation weight of the own parent for fine cell `f` on a line with link coefficients
/// `a(k)` (link `k` joins cells `k-1` and `k`), `n` fine cells, `nc` coarse cells: the discrete
/// harmonic (constant-flux) interpolation `w = R_other / (R_other + R_own)`, `R` the series
/// resistance from each coarse centre to the fine centre (eq. M2). Uniform `a` gives 3/4.
fn line_weight(f: usize, n: usize, nc: usize, a: impl Fn(usize) -> C64) -> C64 {
    let half = 0.5;
    let quarter = C64::new(0.75, 0.0);
    let inv = |k: usize| {
        let v = a(k);
        if v.norm() == 0.0 {
            None
        } else {
            Some(C64::new(1.0, 0.0) / v)
        }
    };
    let ic = f / 2;
    if f.is_multiple_of(2) {
        // Own centre at line 2ic+1 (right), other parent ic-1 at line 2ic-1 (left).
        if ic == 0 || 2 * ic + 1 >= n {
            return quarter;
        }
        if a(2 * ic - 1) == a(2 * ic) && a(2 * ic) == a(2 * ic + 1) {
            return quarter;
        }
        match (inv(2 * ic - 1), inv(2 * ic), inv(2 * ic + 1)) {
            (Some(r1), Some(r2), Some(r3)) => {
                let other = half * r1 + r2;
                let own = half * r3;
                other / (other + own)
            }
            _ => quarter,
        }
    } else {
        // Own centre at line 2ic+1 (left), other parent ic+1 at line 2ic+3 (right).
        if ic + 1 >= nc || 2 * ic + 3 > n {
            return quarter;
        }
        if 2 * ic + 3 < n && a(2 * ic + 1) == a(2 * ic + 2) && a(2 * ic + 2) == a(2 * ic + 3) {
            return quarter;
        }
        let far = if 2 * ic + 3 < n {
            inv(2 * ic + 3)
        } else {
            None
        };
        match (inv(2 * ic + 1), inv(2 * ic + 2), far) {
            (Some(r1), Some(r2), Some(r3)) => {
                let own = half * r1;
                let other = r2 + half * r3;
                other / (other + own)
            }
            (Some(r1), Some(r2), None) => {
                let own = half * r1;
                other_only(r2, own)
            }
            _ => quarter,
        }
    }
}

#[inline]
fn other_only(r2: C64, own: C64) -> C64 {
    r2 / (r2 + own)
}

/// Prolongation weights (eq. M2) and [`STANDARD`] flags of the cells of `r`.
fn prolongation_weights(f: &mut Level, nxc: usize, nyc: usize, r: CellRegion) {
    let (nx, ny) = (f.nx, f.ny);
    for j in r.j0..=r.j1 {
        for i in r.i0..=r.i1 {
            let c = j * nx + i;
            let wx = line_weight(i, nx, nxc, |k| f.ax[j * (nx + 1) + k]);
            let wy = line_weight(j, ny, nyc, |k| f.ay[k * nx + i]);
            let quarter = C64::new(0.75, 0.0);
            let inside = |f: usize, nc: usize| {
                let ic = f / 2;
                if f.is_multiple_of(2) {
                    ic >= 1
                } else {
                    ic + 1 < nc
                }
            };
            let standard = wx == quarter && wy == quarter && inside(i, nxc) && inside(j, nyc);
            f.wx[c] = wx;
            f.wy[c] = wy;
            f.flags[c] = (f.flags[c] & !STANDARD) | if standard { STANDARD } else { 0 };
        }
    }
}

/// The (up to) two coarse cells that a fine index along one axis interpolates from, with weights
/// 3/4 and 1/4, and the mirror sign when the second one lies beyond a wall.
#[inline]
fn parents(f: usize, nc: usize, mirror: f64) -> (usize, usize, f64) {
    let ic = f / 2;
    let other = if f.is_multiple_of(2) {
        ic as i64 - 1
    } else {
        ic as i64 + 1
    };
    if other < 0 || other >= nc as i64 {
        (ic, ic, mirror)
    } else {
        (ic, other as usize, 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // Reference: the Galerkin entries one at a time, `(P e_K)^T A5 (P e_L)` summed over the
    // fine faces, and the lumped crossing sum (M1g) from them.
    fn pweight(
        f: &Level,
        nc: (usize, usize),
        m: (f64, f64),
        i: usize,
        j: usize,
        ic: usize,
        jc: usize,
    ) -> C64 {
        let k = j * f.nx + i;
        let (i0, i1, sx) = parents(i, nc.0, m.0);
        let (j0, j1, sy) = parents(j, nc.1, m.1);
        let (wx, wy) = (f.wx[k], f.wy[k]);
        let mut x = ZERO;
        if ic == i0 {
            x += wx;
        }
        if ic == i1 {
            x += sx * (1.0 - wx);
        }
        if x == ZERO {
            return ZERO;
        }
        let mut y = ZERO;
        if jc == j0 {
            y += wy;
        }
        if jc == j1 {
            y += sy * (1.0 - wy);
        }
        x * y
    }

    fn reference(
        f: &Level,
        nc: (usize, usize),
        m: (f64, f64),
        k: (usize, usize),
        l: (usize, usize),
    ) -> C64 {
        let (nx, ny) = (f.nx, f.ny);
        // Support of a coarse cell along one axis: fine cells 2I-1 ..= 2I+2.
        let lo = |a: usize, b: usize| (2 * a.max(b)).saturating_sub(1);
        let hi = |a: usize, b: usize, n: usize| (2 * a.min(b) + 2).min(n);
        // A face contributes if it joins a cell of each support (or lies in both): both its cells
        // lie in the overlap grown by one.
        let (gi0, gi1) = (
            lo(k.0, l.0).saturating_sub(1),
            (hi(k.0, l.0, nx) + 1).min(nx - 1),
        );
        let (gj0, gj1) = (
            lo(k.1, l.1).saturating_sub(1),
            (hi(k.1, l.1, ny) + 1).min(ny - 1),
        );
        if gi0 > gi1 || gj0 > gj1 {
            return ZERO;
        }
        let p = |i: usize, j: usize, c: (usize, usize)| pweight(f, nc, m, i, j, c.0, c.1);
        let mut s = ZERO;
        for j in gj0..=gj1 {
            for i in gi0..=gi1 {
                let (pk, pl) = (p(i, j, k), p(i, j, l));
                // East face (or right wall).
                let ae = f.ax[j * (nx + 1) + i + 1];
                if i + 1 < nx {
                    if i < gi1 {
                        let (qk, ql) = (p(i + 1, j, k), p(i + 1, j, l));
                        s += ae * (pk - qk) * (pl - ql);
                    }
                } else {
                    s += ae * pk * pl;
                }
                if i == 0 {
                    s += f.ax[j * (nx + 1)] * pk * pl;
                }
                let an = f.ay[(j + 1) * nx + i];
                if j + 1 < ny {
                    if j < gj1 {
                        let (qk, ql) = (p(i, j + 1, k), p(i, j + 1, l));
                        s += an * (pk - qk) * (pl - ql);
                    }
                } else {
                    s += an * pk * pl;
                }
                if j == 0 {
                    s += f.ay[i] * pk * pl;
                }
            }
        }
        s
    }

    fn reference_crossing(
        f: &Level,
        nc: (usize, usize),
        m: (f64, f64),
        p: (usize, usize),
        along_x: bool,
    ) -> C64 {
        // Work in (along, across) coordinates.
        let (na, nr) = if along_x { (nc.0, nc.1) } else { (nc.1, nc.0) };
        let (pa, pr) = if along_x { (p.0, p.1) } else { (p.1, p.0) };
        let cell = |a: i64, r: i64| -> Option<(usize, usize)> {
            if a < 0 || r < 0 || a >= na as i64 || r >= nr as i64 {
                None
            } else if along_x {
                Some((a as usize, r as usize))
            } else {
                Some((r as usize, a as usize))
            }
        };
        let (pa, pr) = (pa as i64, pr as i64);
        let mut g = ZERO;
        for (ka, la) in [(pa, pa + 1), (pa, pa + 2), (pa - 1, pa + 1)] {
            let d = (la - ka) as f64;
            for dr in -2i64..=2 {
                // K in the row, L in row + dr; and K in row + dr, L in the row.
                let w = if dr == 0 { 1.0 } else { 0.5 };
                let pairs: &[(i64, i64)] = if dr == 0 {
                    &[(0, 0)]
                } else {
                    &[(0, dr), (dr, 0)]
                };
                for &(rk, rl) in pairs {
                    if let (Some(k), Some(l)) = (cell(ka, pr + rk), cell(la, pr + rl)) {
                        g -= w * d * reference(f, nc, m, k, l);
                    }
                }
            }
        }
        g
    }

    /// Level with face coefficients from a deterministic pseudo-random sequence (complex,
    /// moduli spanning 1e-4 .. 1e4) and its prolongation weights.
    fn level(nx: usize, ny: usize, spread: f64) -> Level {
        let mut f = Level::new(nx, ny, false);
        let mut state = 12345u64;
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        for v in f.ax.iter_mut().chain(f.ay.iter_mut()) {
            let m = 10f64.powf(spread * (2.0 * next() - 1.0));
            *v = C64::from_polar(m, 0.5 * (next() - 0.5));
        }
        prolongation_weights(
            &mut f,
            nx.div_ceil(2),
            ny.div_ceil(2),
            CellRegion::all(nx, ny),
        );
        f
    }

    #[test]
    fn galerkin_crossing_matches_entrywise_sum() {
        for (nx, ny) in [(12, 10), (11, 9)] {
            let f = level(nx, ny, 4.0);
            let nc = (nx.div_ceil(2), ny.div_ceil(2));
            for mirror in [(-1.0, -1.0), (1.0, -1.0)] {
                for jc in 0..nc.1 {
                    for ic in 0..nc.0 {
                        for along_x in [true, false] {
                            if (along_x && ic + 1 >= nc.0) || (!along_x && jc + 1 >= nc.1) {
                                continue;
                            }
                            let g = galerkin_crossing(&f, nc, mirror, (ic, jc), along_x);
                            let r = reference_crossing(&f, nc, mirror, (ic, jc), along_x);
                            assert!((g - r).norm() <= 1e-12 * r.norm().max(1.0), "{g} {r}");
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn galerkin_crossing_of_a_uniform_medium_is_its_coefficient() {
        let a = C64::new(2.5, -0.5);
        let mut f = Level::new(16, 12, false);
        f.ax.iter_mut().chain(f.ay.iter_mut()).for_each(|v| *v = a);
        prolongation_weights(&mut f, 8, 6, CellRegion::all(16, 12));
        // Away from the walls (there the mirrored weights make it differ, as M1 does not).
        for p in [(2, 2), (3, 2), (4, 3)] {
            for along_x in [true, false] {
                let g = galerkin_crossing(&f, (8, 6), (-1.0, 1.0), p, along_x);
                assert!((g - a).norm() < 1e-14, "{g}");
            }
        }
    }
}
