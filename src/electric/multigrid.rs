//! Geometric multigrid for the 5-point complex symmetric operator, with operator-dependent
//! coarsening (docs/electric.md, section "Solver").
//!
//! Coarse cells are 2x2 blocks of fine cells (the last block of an odd row or column has one).
//! The coarse face coefficient is the physical series/parallel combination of the fine face
//! coefficients: along each of the fine rows crossing a coarse face, the link from one coarse
//! centre to the next passes through half a fine link, one full fine link and half a fine link
//! in series (eq. M1, `1/G_row = (1/2)/a_1 + 1/a_2 + (1/2)/a_3`); the rows add in parallel.
//! This keeps jumps of the coefficient of many orders of magnitude where they are, which a
//! rediscretisation from a smeared coefficient would not. Prolongation is cell-centred bilinear
//! (weights 9/16, 3/16, 3/16, 1/16, mirrored at walls with the sign of the wall condition),
//! restriction its transpose, smoothing red-black Gauss-Seidel, reversed after the coarse
//! correction: the V-cycle is a complex *symmetric* linear operator, as COCG requires.

use super::assembly::{apply_five_point, C64};

const ZERO: C64 = C64 { re: 0.0, im: 0.0 };

/// One grid level: operator and vectors.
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
    x: Vec<C64>,
    b: Vec<C64>,
    r: Vec<C64>,
}

impl Level {
    fn new(nx: usize, ny: usize) -> Self {
        Level {
            nx,
            ny,
            ax: vec![ZERO; (nx + 1) * ny],
            ay: vec![ZERO; nx * (ny + 1)],
            inv_diag: vec![ZERO; nx * ny],
            wx: vec![C64::new(0.75, 0.0); nx * ny],
            wy: vec![C64::new(0.75, 0.0); nx * ny],
            x: vec![ZERO; nx * ny],
            b: vec![ZERO; nx * ny],
            r: vec![ZERO; nx * ny],
        }
    }

    fn update_diagonal(&mut self) {
        let (nx, ny) = (self.nx, self.ny);
        for j in 0..ny {
            for i in 0..nx {
                let c = j * nx + i;
                let d = self.ax[j * (nx + 1) + i]
                    + self.ax[j * (nx + 1) + i + 1]
                    + self.ay[c]
                    + self.ay[c + nx];
                self.inv_diag[c] = if d.im == 0.0 && d.re != 0.0 {
                    C64::new(1.0 / d.re, 0.0)
                } else if d.norm() > 0.0 {
                    C64::new(1.0, 0.0) / d
                } else {
                    ZERO
                };
            }
        }
    }

    /// Red-black Gauss-Seidel on the cells of row `j` with `(i + j) % 2 == color`.
    #[inline]
    fn smooth_row(&mut self, color: usize, j: usize) {
        let (nx, ny) = (self.nx, self.ny);
        let (ax, ay, x, b, inv) = (&self.ax, &self.ay, &mut self.x, &self.b, &self.inv_diag);
        let row = j * nx;
        let fxr = j * (nx + 1);
        let mut i = (color + j) % 2;
        while i < nx {
            let c = row + i;
            let mut s = b[c];
            if i > 0 {
                s += ax[fxr + i] * x[c - 1];
            }
            if i + 1 < nx {
                s += ax[fxr + i + 1] * x[c + 1];
            }
            if j > 0 {
                s += ay[c] * x[c - nx];
            }
            if j + 1 < ny {
                s += ay[c + nx] * x[c + nx];
            }
            x[c] = s * inv[c];
            i += 2;
        }
    }

    /// One full red-black sweep, colour `first` then the other, fused in a single pass over the
    /// rows (the second colour lags one row behind, which gives exactly the two-pass result at
    /// half the memory traffic).
    fn smooth(&mut self, first: usize) {
        let second = 1 - first;
        for j in 0..=self.ny {
            if j < self.ny {
                self.smooth_row(first, j);
            }
            if j >= 1 {
                self.smooth_row(second, j - 1);
            }
        }
    }

    fn residual(&mut self) {
        apply_five_point(self.nx, self.ny, &self.ax, &self.ay, &self.x, &mut self.r);
        for (r, b) in self.r.iter_mut().zip(&self.b) {
            *r = *b - *r;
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

/// The multigrid hierarchy and its workspaces, allocated once for a grid.
#[derive(Debug, Clone)]
pub struct Multigrid {
    levels: Vec<Level>,
    /// Sign of the mirrored ghost value beyond the x walls / y walls: -1 Dirichlet, +1 insulating.
    mirror_x: f64,
    mirror_y: f64,
}

/// Coarsest level: at most this many cells, solved by symmetric Gauss-Seidel sweeps.
const COARSEST_CELLS: usize = 64;
const COARSEST_SWEEPS: usize = 40;

impl Multigrid {
    /// Hierarchy for an `nx x ny` grid; `dirichlet_x`/`dirichlet_y` give the wall types.
    pub fn new(nx: usize, ny: usize, dirichlet_x: bool, dirichlet_y: bool) -> Self {
        let mut levels = vec![Level::new(nx, ny)];
        let (mut n, mut m) = (nx, ny);
        while n * m > COARSEST_CELLS && n >= 2 && m >= 2 {
            n = n.div_ceil(2);
            m = m.div_ceil(2);
            levels.push(Level::new(n, m));
        }
        Multigrid {
            levels,
            mirror_x: if dirichlet_x { -1.0 } else { 1.0 },
            mirror_y: if dirichlet_y { -1.0 } else { 1.0 },
        }
    }

    /// Number of levels.
    pub fn depth(&self) -> usize {
        self.levels.len()
    }

    /// Sets the fine operator and builds the coarse ones (eq. M1).
    pub fn set_operator(&mut self, ax: &[C64], ay: &[C64]) {
        self.levels[0].ax.copy_from_slice(ax);
        self.levels[0].ay.copy_from_slice(ay);
        self.levels[0].update_diagonal();
        for l in 1..self.levels.len() {
            let (fine, coarse) = self.levels.split_at_mut(l);
            coarsen(&fine[l - 1], &mut coarse[0]);
            prolongation_weights(&mut fine[l - 1], coarse[0].nx, coarse[0].ny);
            coarse[0].update_diagonal();
        }
    }

    /// `z = M r`: one V(1,1) cycle from a zero guess.
    pub fn apply(&mut self, r: &[C64], z: &mut [C64]) {
        self.levels[0].b.copy_from_slice(r);
        self.cycle(0);
        z.copy_from_slice(&self.levels[0].x);
    }

    fn cycle(&mut self, l: usize) {
        let last = self.levels.len() - 1;
        let lev = &mut self.levels[l];
        lev.x.iter_mut().for_each(|v| *v = ZERO);
        if l == last {
            for _ in 0..COARSEST_SWEEPS {
                lev.smooth(0);
                lev.smooth(1);
            }
            return;
        }
        lev.smooth(0);
        lev.residual();
        {
            let (fine, coarse) = self.levels.split_at_mut(l + 1);
            restrict(&fine[l], &mut coarse[0], self.mirror_x, self.mirror_y);
        }
        self.cycle(l + 1);
        {
            let (fine, coarse) = self.levels.split_at_mut(l + 1);
            prolong_add(&coarse[0], &mut fine[l], self.mirror_x, self.mirror_y);
        }
        let lev = &mut self.levels[l];
        lev.smooth(1);
    }
}

/// Coarse face coefficients from fine ones (eq. M1).
fn coarsen(f: &Level, c: &mut Level) {
    let (nxf, nyf) = (f.nx, f.ny);
    let (nxc, nyc) = (c.nx, c.ny);
    // Number of fine cells in coarse column I / row J.
    let wide = |i: usize, n: usize| 2 * i + 1 < n;
    // Vertical coarse faces: coarse line I at fine line 2I (or nxf for the right wall).
    for jc in 0..nyc {
        for ic in 0..=nxc {
            let mut g = ZERO;
            for jf in [2 * jc, 2 * jc + 1] {
                if jf >= nyf {
                    continue;
                }
                let fx = |i: usize| f.ax[jf * (nxf + 1) + i];
                g += if ic == 0 {
                    if wide(0, nxf) {
                        series(&[(fx(0), 1.0), (fx(1), 0.5)])
                    } else {
                        series(&[(fx(0), 1.0)])
                    }
                } else if ic == nxc {
                    if wide(nxc - 1, nxf) {
                        series(&[(fx(nxf), 1.0), (fx(nxf - 1), 0.5)])
                    } else {
                        series(&[(fx(nxf), 1.0)])
                    }
                } else {
                    let line = 2 * ic;
                    if wide(ic, nxf) {
                        series(&[(fx(line - 1), 0.5), (fx(line), 1.0), (fx(line + 1), 0.5)])
                    } else {
                        series(&[(fx(line - 1), 0.5), (fx(line), 1.0)])
                    }
                };
            }
            c.ax[jc * (nxc + 1) + ic] = g;
        }
    }
    // Horizontal coarse faces.
    for jc in 0..=nyc {
        for ic in 0..nxc {
            let mut g = ZERO;
            for i_f in [2 * ic, 2 * ic + 1] {
                if i_f >= nxf {
                    continue;
                }
                let fy = |j: usize| f.ay[j * nxf + i_f];
                g += if jc == 0 {
                    if wide(0, nyf) {
                        series(&[(fy(0), 1.0), (fy(1), 0.5)])
                    } else {
                        series(&[(fy(0), 1.0)])
                    }
                } else if jc == nyc {
                    if wide(nyc - 1, nyf) {
                        series(&[(fy(nyf), 1.0), (fy(nyf - 1), 0.5)])
                    } else {
                        series(&[(fy(nyf), 1.0)])
                    }
                } else {
                    let line = 2 * jc;
                    if wide(jc, nyf) {
                        series(&[(fy(line - 1), 0.5), (fy(line), 1.0), (fy(line + 1), 0.5)])
                    } else {
                        series(&[(fy(line - 1), 0.5), (fy(line), 1.0)])
                    }
                };
            }
            c.ay[jc * nxc + ic] = g;
        }
    }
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

fn prolongation_weights(f: &mut Level, nxc: usize, nyc: usize) {
    let (nx, ny) = (f.nx, f.ny);
    for j in 0..ny {
        for i in 0..nx {
            let c = j * nx + i;
            f.wx[c] = line_weight(i, nx, nxc, |k| f.ax[j * (nx + 1) + k]);
            f.wy[c] = line_weight(j, ny, nyc, |k| f.ay[k * nx + i]);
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

/// `x_fine += P x_coarse`, cell-centred bilinear.
fn prolong_add(c: &Level, f: &mut Level, mirror_x: f64, mirror_y: f64) {
    let (nxf, nyf, nxc, nyc) = (f.nx, f.ny, c.nx, c.ny);
    for jf in 0..nyf {
        let (j0, j1, sy) = parents(jf, nyc, mirror_y);
        for i_f in 0..nxf {
            let (i0, i1, sx) = parents(i_f, nxc, mirror_x);
            let k = jf * nxf + i_f;
            let (wx, wy) = (f.wx[k], f.wy[k]);
            let (c00, c01, c10, c11) = (
                c.x[j0 * nxc + i0],
                c.x[j0 * nxc + i1],
                c.x[j1 * nxc + i0],
                c.x[j1 * nxc + i1],
            );
            // Real weights (uniform media, real permittivities) take the cheaper real path.
            let v = if wx.im == 0.0 && wy.im == 0.0 {
                let (wx, wy) = (wx.re, wy.re);
                let (ox, oy) = (sx * (1.0 - wx), sy * (1.0 - wy));
                (wx * wy) * c00 + (ox * wy) * c01 + (wx * oy) * c10 + (ox * oy) * c11
            } else {
                let (ox, oy) = (sx * (1.0 - wx), sy * (1.0 - wy));
                wx * wy * c00 + ox * wy * c01 + wx * oy * c10 + ox * oy * c11
            };
            f.x[k] += v;
        }
    }
}

/// `b_coarse = P^T r_fine`.
fn restrict(f: &Level, c: &mut Level, mirror_x: f64, mirror_y: f64) {
    let (nxf, nyf, nxc, nyc) = (f.nx, f.ny, c.nx, c.ny);
    c.b.iter_mut().for_each(|v| *v = ZERO);
    for jf in 0..nyf {
        let (j0, j1, sy) = parents(jf, nyc, mirror_y);
        for i_f in 0..nxf {
            let (i0, i1, sx) = parents(i_f, nxc, mirror_x);
            let k = jf * nxf + i_f;
            let r = f.r[k];
            let (wx, wy) = (f.wx[k], f.wy[k]);
            if wx.im == 0.0 && wy.im == 0.0 {
                let (wx, wy) = (wx.re, wy.re);
                let (ox, oy) = (sx * (1.0 - wx), sy * (1.0 - wy));
                c.b[j0 * nxc + i0] += (wx * wy) * r;
                c.b[j0 * nxc + i1] += (ox * wy) * r;
                c.b[j1 * nxc + i0] += (wx * oy) * r;
                c.b[j1 * nxc + i1] += (ox * oy) * r;
            } else {
                let (ox, oy) = (sx * (1.0 - wx), sy * (1.0 - wy));
                c.b[j0 * nxc + i0] += wx * wy * r;
                c.b[j0 * nxc + i1] += ox * wy * r;
                c.b[j1 * nxc + i0] += wx * oy * r;
                c.b[j1 * nxc + i1] += ox * oy * r;
            }
        }
    }
}
