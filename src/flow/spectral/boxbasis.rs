//! The box correction: a Stokes flow regular in the closed rectangle, in a compact Goursat basis
//! fixed per case (eqs. F10-F12 of `docs/spectral-flow.md`).
//!
//! `f` and `g` are each a polynomial of degree `D` in `zeta_B = z / L` in the Arnoldi-orthogonal
//! basis `q_0 .. q_D` of the wall sample points (Vandermonde with Arnoldi: Brubeck, Nakatsukasa &
//! Trefethen 2021), plus `N_p` simple poles per corner on the exterior bisector, exponentially
//! clustered towards the corner (lightning: Gopal & Trefethen 2019; Brubeck & Trefethen 2022).
//! The gauge (`f` constant with `g` its conjugate, `f = r zeta` real `r`) is removed by dropping
//! `q_0` from `f` and the real part of `f`'s `q_1` coefficient. The least-squares fit of wall
//! data at the sample points is an explicit regularised operator ([`BoxOperator`], built by
//! [`super::lsq::tikhonov_operator`] when a disc first needs the basis).

// Index loops over coefficient arrays mirror the equations (c_m, d_m, alpha_n, ...).
#![allow(clippy::needless_range_loop)]

use super::goursat::{Frame, C64, I};
use super::lsq::{tikhonov_operator, LsqFailure, LsqWorkspace};
#[cfg(test)]
use nalgebra::DMatrix;

/// Tikhonov parameter `lambda` of the least-squares operator relative to the largest singular
/// value of the (weighted, column-scaled) matrix. The lightning poles make the basis nearly
/// dependent, and the coefficients of directions far below `lambda` would only amplify rounding
/// in the data. Scanned with `tests/flow_spectral.rs` (docs/spectral-flow.md History): 1e-10
/// (the truncated SVD's cutoff) leaves the soft filter's gain `sigma / lambda^2` on the
/// rounding-level directions below it, and the symmetry defects rise 3-8x (disc on a symmetry
/// line 1.9e-8); 3e-9 and 1e-8 bias the centred disc's drag (+1.4e-7, +2.1e-7 against 1e-10,
/// beyond the FEM's error bar at 1e-8); 1e-9 keeps every guard and the defects of the SVD.
pub(crate) const REGULARISATION: f64 = 1e-9;

/// The four walls in the order bottom, right, top, left.
pub(crate) const WALLS: usize = 4;

/// The compact basis of the box correction (its least-squares operator is a [`BoxOperator`]).
#[derive(Debug, Clone)]
pub(crate) struct BoxBasis {
    /// Half-width and half-height of the box.
    pub half_width: f64,
    pub half_height: f64,
    /// Length scale `L` of `zeta_B = z / L`.
    pub scale: f64,
    /// Polynomial degree.
    pub degree: usize,
    /// Arnoldi Hessenberg matrix, column `n` (0..D) holds `H[k][n]`, `k = 0..=n+1`, at
    /// `hess[n * (D + 1) + k]`.
    hess: Vec<C64>,
    /// Pole positions (scaled, `zeta_B`) and the normalisation (distance to the corner, scaled).
    poles: Vec<(C64, f64)>,
    /// Wall sample points (global coordinates) and the wall of each.
    pub points: Vec<C64>,
    pub point_wall: Vec<u8>,
    /// Number of real basis columns.
    pub n_real: usize,
    /// Scratch: values and derivatives of `q_n` at one point.
    q: Vec<C64>,
    dq: Vec<C64>,
    /// This basis is the mirror image (in x, in y) of the one it was built as: the rectangle's
    /// reflection symmetry gives the other corners' bases without new least-squares problems.
    mirror: (bool, bool),
}

/// Sizes of the box basis.
#[derive(Debug, Clone, Copy)]
pub(crate) struct BoxBasisSize {
    /// Polynomial degree `D`.
    pub degree: usize,
    /// Poles per corner.
    pub poles_per_corner: usize,
    /// Chebyshev sample points on the longer wall (the shorter in proportion).
    pub points_long_wall: usize,
    /// Poles on each of the two side rays of a corner (towards the reflections of a disc in
    /// the two walls), geometrically spaced in `[side_min, min(W, H)/2]`.
    pub side_poles: usize,
    /// Smallest distance of a side pole from its corner.
    pub side_min: f64,
    /// Bisector poles at the corner of a corner basis (instead of `poles_per_corner`).
    pub own_bisector: usize,
}

impl BoxBasis {
    /// Builds the basis and its least-squares pseudo-inverse for the box
    /// `[-half_width, half_width] x [-half_height, half_height]`.
    pub fn new(half_width: f64, half_height: f64, size: BoxBasisSize) -> Self {
        Self::build(half_width, half_height, size, None)
    }

    /// As [`BoxBasis::new`], with the side-ray poles only at corner `corner` (0 bottom-left, 1
    /// bottom-right, 2 top-right, 3 top-left): the basis of discs near that corner.
    pub fn new_with_corner(
        half_width: f64,
        half_height: f64,
        size: BoxBasisSize,
        corner: usize,
    ) -> Self {
        Self::build(half_width, half_height, size, Some(corner))
    }

    fn build(
        half_width: f64,
        half_height: f64,
        size: BoxBasisSize,
        only_corner: Option<usize>,
    ) -> Self {
        let scale = half_width.max(half_height);
        let d = size.degree.max(2);
        let corners = [
            C64::new(-half_width, -half_height),
            C64::new(half_width, -half_height),
            C64::new(half_width, half_height),
            C64::new(-half_width, half_height),
        ];
        // Lightning poles: distances ell exp(-sigma (sqrt(N) - sqrt(j))), j = 1..N, sigma = 4, on
        // the exterior bisector of each corner (Gopal & Trefethen 2019).
        let np = size.poles_per_corner;
        let ell = half_width.min(half_height);
        let sigma = 4.0;
        let lightning = |n: usize| -> Vec<f64> {
            (1..=n)
                .map(|j| ell * (-sigma * ((n as f64).sqrt() - (j as f64).sqrt())).exp())
                .collect()
        };
        let pole_dist = lightning(np);
        let own_dist = lightning(size.own_bisector.max(np));
        let ns = size.side_poles;
        let mut side_dist = Vec::with_capacity(ns);
        for j in 0..ns {
            let t = if ns > 1 {
                j as f64 / (ns - 1) as f64
            } else {
                0.0
            };
            side_dist.push(size.side_min * (ell / size.side_min).powf(t));
        }
        let mut poles = Vec::with_capacity(4 * (np + 2 * ns));
        for (ci, c) in corners.iter().enumerate() {
            let out = C64::new(c.re.signum(), c.im.signum()) / 2f64.sqrt();
            let own = only_corner == Some(ci);
            for &dist in if own { &own_dist } else { &pole_dist } {
                poles.push(((c + out * dist) / scale, dist / scale));
            }
            if only_corner.is_some_and(|oc| oc != ci) {
                continue;
            }
            // The side rays, at +-90 degrees from the exterior bisector.
            for rot in [C64::new(0.0, 1.0), C64::new(0.0, -1.0)] {
                for &dist in &side_dist {
                    poles.push(((c + out * rot * dist) / scale, dist / scale));
                }
            }
        }
        // Sample points: Chebyshev (first kind) points on each wall, plus near each corner, on
        // both adjacent walls, points at 0.5, 1 and 2 times each pole distance.
        let mut points = Vec::new();
        let mut point_wall = Vec::new();
        for w in 0..WALLS {
            let (a, b) = (corners[w], corners[(w + 1) % 4]);
            let len = (b - a).norm();
            let n = ((size.points_long_wall as f64) * len / (2.0 * scale))
                .ceil()
                .max(8.0) as usize;
            let mut s_list: Vec<f64> = (0..n)
                .map(|i| {
                    0.5 * (1.0 - (std::f64::consts::PI * (i as f64 + 0.5) / n as f64).cos()) * len
                })
                .collect();
            // Wall w runs from corner w to corner w + 1: clustering at both ends for the bisector
            // poles every corner has, at the own corner's end only for its extra poles.
            let start_own = only_corner == Some(w);
            let end_own = only_corner == Some((w + 1) % 4);
            let extra: &[f64] = if only_corner.is_some() {
                &own_dist
            } else {
                &[]
            };
            for (dist, at_start, at_end) in pole_dist.iter().map(|d| (*d, true, true)).chain(
                side_dist
                    .iter()
                    .chain(extra)
                    .map(|d| (*d, start_own, end_own)),
            ) {
                for f in [0.5, 1.0, 2.0] {
                    let s = f * dist;
                    if s < 0.25 * len {
                        if at_start {
                            s_list.push(s);
                        }
                        if at_end {
                            s_list.push(len - s);
                        }
                    }
                }
            }
            s_list.sort_by(|x, y| x.partial_cmp(y).unwrap());
            s_list.dedup_by(|x, y| (*x - *y).abs() < 1e-12 * len);
            for s in s_list {
                points.push(a + (b - a) * (s / len));
                point_wall.push(w as u8);
            }
        }
        // Arnoldi on the scaled points.
        let nq = points.len();
        let zs: Vec<C64> = points.iter().map(|p| p / scale).collect();
        let mut qs = vec![vec![C64::new(1.0, 0.0); nq]];
        let mut hess = vec![C64::new(0.0, 0.0); d * (d + 1)];
        let inner = |a: &[C64], b: &[C64]| -> C64 {
            a.iter().zip(b).map(|(x, y)| x.conj() * y).sum::<C64>() / nq as f64
        };
        for n in 0..d {
            let mut v: Vec<C64> = qs[n].iter().zip(&zs).map(|(q, z)| q * z).collect();
            // Modified Gram-Schmidt, twice for orthogonality to rounding.
            for _ in 0..2 {
                for k in 0..=n {
                    let h = inner(&qs[k], &v);
                    hess[n * (d + 1) + k] += h;
                    for (vi, qi) in v.iter_mut().zip(&qs[k]) {
                        *vi -= h * qi;
                    }
                }
            }
            let norm = inner(&v, &v).re.sqrt();
            hess[n * (d + 1) + n + 1] = C64::new(norm, 0.0);
            for vi in v.iter_mut() {
                *vi /= norm;
            }
            qs.push(v);
        }
        let n_real = 4 * d + 1 + 4 * poles.len();
        BoxBasis {
            half_width,
            half_height,
            scale,
            degree: d,
            hess,
            poles,
            points,
            point_wall,
            n_real,
            q: vec![C64::new(0.0, 0.0); d + 1],
            dq: vec![C64::new(0.0, 0.0); d + 1],
            mirror: (false, false),
        }
    }

    /// The least-squares problem of this basis (the matrix: cheap, `O(n_points D^2)`) with the
    /// storage of its operator, which [`BoxOperator::build`] fills on first use.
    pub fn operator(&mut self) -> BoxOperator {
        let nq = self.points.len();
        let (rows, cols) = (2 * nq, self.n_real);
        let mut a = vec![0.0; rows * cols];
        let mut w = vec![C64::new(0.0, 0.0); cols];
        // Row weights: sqrt of the local spacing along the wall (a quadrature of the L2 norm).
        let mut rw = vec![1.0; nq];
        for q in 0..nq {
            let wall = self.point_wall[q];
            let prev = if q > 0 && self.point_wall[q - 1] == wall {
                Some(self.points[q - 1])
            } else {
                None
            };
            let next = if q + 1 < nq && self.point_wall[q + 1] == wall {
                Some(self.points[q + 1])
            } else {
                None
            };
            let h = match (prev, next) {
                (Some(a), Some(b)) => 0.5 * (b - a).norm(),
                (Some(a), None) => (self.points[q] - a).norm(),
                (None, Some(b)) => (b - self.points[q]).norm(),
                (None, None) => 1.0,
            };
            rw[q] = h.sqrt();
            self.velocities(self.points[q], &mut w);
            for (c, v) in w.iter().enumerate() {
                a[c * rows + 2 * q] = v.re * rw[q];
                a[c * rows + 2 * q + 1] = v.im * rw[q];
            }
        }
        // Columns scaled to unit norm.
        let mut norms = vec![0.0; cols];
        for (c, nrm) in norms.iter_mut().enumerate() {
            let col = &mut a[c * rows..(c + 1) * rows];
            *nrm = col.iter().map(|v| v * v).sum::<f64>().sqrt();
            col.iter_mut().for_each(|v| *v /= *nrm);
        }
        BoxOperator {
            rows,
            cols,
            matrix: a,
            col_norms: norms,
            point_weights: rw,
            pinv: vec![0.0; rows * cols],
            built: false,
        }
    }

    /// The mirror image of this basis in x (`mx`) and/or y (`my`): the same coefficients
    /// describe the reflected fields, the sample points are reflected (same order), so the
    /// least-squares operator is shared with the sign of the reflected data component flipped.
    pub fn mirrored(&self, mx: bool, my: bool) -> BoxBasis {
        let mut b = self.clone();
        b.mirror = (mx, my);
        for (z, w) in b.points.iter_mut().zip(b.point_wall.iter_mut()) {
            *z = mirror_point(*z, (mx, my));
            if mx && (*w == 1 || *w == 3) {
                *w = 4 - *w;
            }
            if my && (*w == 0 || *w == 2) {
                *w = 2 - *w;
            }
        }
        b
    }

    /// Signs by which the `u`, `v` data of the actual problem enter the least-squares operator.
    pub fn data_sign(&self) -> (f64, f64) {
        (
            if self.mirror.0 { -1.0 } else { 1.0 },
            if self.mirror.1 { -1.0 } else { 1.0 },
        )
    }

    /// The four walls as `(origin, direction)` pairs (fluid on the left): bottom, right, top,
    /// left.
    pub fn walls(&self) -> [super::goursat::Wall; WALLS] {
        use super::goursat::Wall;
        let (w, h) = (self.half_width, self.half_height);
        [
            Wall {
                origin: C64::new(0.0, -h),
                dir: C64::new(1.0, 0.0),
            },
            Wall {
                origin: C64::new(w, 0.0),
                dir: C64::new(0.0, 1.0),
            },
            Wall {
                origin: C64::new(0.0, h),
                dir: C64::new(-1.0, 0.0),
            },
            Wall {
                origin: C64::new(-w, 0.0),
                dir: C64::new(0.0, -1.0),
            },
        ]
    }

    /// Values and derivatives of the Arnoldi polynomials at `zeta_B` into the scratch.
    fn arnoldi_values(&mut self, zeta: C64) {
        let d = self.degree;
        self.q[0] = C64::new(1.0, 0.0);
        self.dq[0] = C64::new(0.0, 0.0);
        for n in 0..d {
            let col = &self.hess[n * (d + 1)..(n + 1) * (d + 1)];
            let mut v = zeta * self.q[n];
            let mut dv = self.q[n] + zeta * self.dq[n];
            for k in 0..=n {
                v -= col[k] * self.q[k];
                dv -= col[k] * self.dq[k];
            }
            let h = col[n + 1].re;
            self.q[n + 1] = v / h;
            self.dq[n + 1] = dv / h;
        }
    }

    /// The velocity of every real basis column at the point `z` (global).
    pub fn velocities(&mut self, z: C64, out: &mut [C64]) {
        let zeta = z / self.scale;
        self.arnoldi_values(zeta);
        let d = self.degree;
        let mut c = 0;
        // f-part: w = c q - zeta conj(c q').
        let fw = |coef: C64, q: C64, dq: C64| coef * q - zeta * (coef * dq).conj();
        out[c] = fw(I, self.q[1], self.dq[1]);
        c += 1;
        for n in 2..=d {
            out[c] = fw(C64::new(1.0, 0.0), self.q[n], self.dq[n]);
            out[c + 1] = fw(I, self.q[n], self.dq[n]);
            c += 2;
        }
        // g-part: w = -conj(c q).
        for n in 0..=d {
            out[c] = -self.q[n].conj();
            out[c + 1] = -(I * self.q[n]).conj();
            c += 2;
        }
        for &(pole, s) in &self.poles {
            let r = (zeta - pole).inv();
            let (q, dq) = (s * r, -s * r * r);
            out[c] = fw(C64::new(1.0, 0.0), q, dq);
            out[c + 1] = fw(I, q, dq);
            c += 2;
        }
        for &(pole, s) in &self.poles {
            let q = s * (zeta - pole).inv();
            out[c] = -q.conj();
            out[c + 1] = -(I * q).conj();
            c += 2;
        }
        debug_assert_eq!(c, self.n_real);
    }

    /// Velocity and pressure of the box field with real coefficients `beta` at `z`.
    pub fn field(&mut self, beta: &[f64], z: C64) -> (C64, f64) {
        let (w, p) = self.field_unmirrored(beta, mirror_point(z, self.mirror));
        (mirror_velocity(w, self.mirror), p)
    }

    fn field_unmirrored(&mut self, beta: &[f64], z: C64) -> (C64, f64) {
        let zeta = z / self.scale;
        self.arnoldi_values(zeta);
        let d = self.degree;
        // Assemble F, F', G as complex sums.
        let (mut f, mut fp, mut g) = (C64::new(0.0, 0.0), C64::new(0.0, 0.0), C64::new(0.0, 0.0));
        let mut c = 0;
        let coef = |b: &[f64], c: usize| C64::new(b[c], b[c + 1]);
        let c1 = I * beta[c];
        f += c1 * self.q[1];
        fp += c1 * self.dq[1];
        c += 1;
        for n in 2..=d {
            let k = coef(beta, c);
            f += k * self.q[n];
            fp += k * self.dq[n];
            c += 2;
        }
        for n in 0..=d {
            g += coef(beta, c) * self.q[n];
            c += 2;
        }
        for &(pole, s) in &self.poles {
            let r = (zeta - pole).inv();
            let k = coef(beta, c);
            f += k * s * r;
            fp -= k * s * r * r;
            c += 2;
        }
        for &(pole, s) in &self.poles {
            g += coef(beta, c) * s * (zeta - pole).inv();
            c += 2;
        }
        let w = f - zeta * fp.conj() - g.conj();
        (w, -4.0 * fp.re / self.scale)
    }

    /// The regular expansion about the disc frame `frame` of every real basis column: for column
    /// `col`, the complex coefficients `c_m` (`m < mf`) and `d_m` (`m < mg`) are written to
    /// `out[(2m, col)], out[(2m+1, col)]` and `out[(2(mf+m), col)], ...` (eq. F12).
    /// `taylor` is scratch of at least `(D + 1) (mf + 1)` entries.
    pub fn local_expansions_into(
        &self,
        frame: Frame,
        mf: usize,
        mg: usize,
        taylor: &mut [C64],
        out: &mut [f64],
        ld: usize,
    ) {
        let d = self.degree;
        let frame = Frame {
            center: mirror_point(frame.center, self.mirror),
            scale: frame.scale,
        };
        let z0 = frame.center / self.scale;
        let h = frame.scale / self.scale;
        let mt = mf.max(mg + 1); // Taylor terms needed: c up to mf-1, F' up to mg-1 needs mg
        let t = |n: usize, m: usize| n * mt + m;
        // Taylor coefficients of q_n(z0 + h tau) by the Arnoldi recurrence.
        for v in taylor[..(d + 1) * mt].iter_mut() {
            *v = C64::new(0.0, 0.0);
        }
        taylor[t(0, 0)] = C64::new(1.0, 0.0);
        for n in 0..d {
            let col = &self.hess[n * (d + 1)..(n + 1) * (d + 1)];
            let hn = col[n + 1].re;
            for m in 0..mt {
                let mut v = z0 * taylor[t(n, m)];
                if m >= 1 {
                    v += h * taylor[t(n, m - 1)];
                }
                for k in 0..=n {
                    v -= col[k] * taylor[t(k, m)];
                }
                taylor[t(n + 1, m)] = v / hn;
            }
        }
        let lam = frame.center.conj() / frame.scale; // conj(c_j)/a_j: d_m += lam c (m+1) t_{m+1}
        let set = |out: &mut [f64], row: usize, col: usize, v: C64| {
            out[col * ld + 2 * row] = v.re;
            out[col * ld + 2 * row + 1] = v.im;
        };
        for col in 0..self.n_real {
            out[col * ld..col * ld + 2 * (mf + mg)]
                .iter_mut()
                .for_each(|v| *v = 0.0);
        }
        let mut col = 0;
        // f-columns.
        let fcol = |out: &mut [f64], col: usize, coef: C64, tay: &dyn Fn(usize) -> C64| {
            for m in 0..mf {
                set(out, m, col, coef * tay(m));
            }
            for m in 0..mg {
                set(out, mf + m, col, lam * coef * ((m + 1) as f64) * tay(m + 1));
            }
        };
        {
            let tay = |m: usize| taylor[t(1, m)];
            fcol(out, col, I, &tay);
            col += 1;
        }
        for n in 2..=d {
            let tay = |m: usize| taylor[t(n, m)];
            fcol(out, col, C64::new(1.0, 0.0), &tay);
            fcol(out, col + 1, I, &tay);
            col += 2;
        }
        for n in 0..=d {
            for m in 0..mg {
                let v = taylor[t(n, m)];
                set(out, mf + m, col, v);
                set(out, mf + m, col + 1, I * v);
            }
            col += 2;
        }
        let pole_taylor = |pole: C64, s: f64, m: usize| -> C64 {
            let r = (z0 - pole).inv();
            s * r * (-h * r).powi(m as i32)
        };
        for &(pole, s) in &self.poles {
            let tay = |m: usize| pole_taylor(pole, s, m);
            fcol(out, col, C64::new(1.0, 0.0), &tay);
            fcol(out, col + 1, I, &tay);
            col += 2;
        }
        for &(pole, s) in &self.poles {
            for m in 0..mg {
                let v = pole_taylor(pole, s, m);
                set(out, mf + m, col, v);
                set(out, mf + m, col + 1, I * v);
            }
            col += 2;
        }
        debug_assert_eq!(col, self.n_real);
        // Reflected fields: x-mirror c_m -> -(-1)^m conj(c_m), y-mirror c_m -> conj(c_m) (the
        // same for d_m), applied to the coefficients about the reflected centre.
        if self.mirror != (false, false) {
            for col in 0..self.n_real {
                for row in 0..mf + mg {
                    let m = if row < mf { row } else { row - mf };
                    let i = col * ld + 2 * row;
                    let mut v = C64::new(out[i], out[i + 1]);
                    if self.mirror.0 {
                        v = -v.conj() * if m % 2 == 0 { 1.0 } else { -1.0 };
                    }
                    if self.mirror.1 {
                        v = v.conj();
                    }
                    out[i] = v.re;
                    out[i + 1] = v.im;
                }
            }
        }
    }
}

/// The least-squares operator of a box basis: the weighted, column-scaled matrix `A` (kept from
/// [`BoxBasis::operator`]) and, once [`BoxOperator::build`] has run, the explicit operator
/// `pinv = C^-1 (A^T A + lambda^2 I)^-1 A^T W` (`C` the column norms, `W` the row weights),
/// `n_real x 2 n_points`: rows `2q`, `2q+1` of the data are the `u`, `v` data at point `q`.
#[derive(Debug, Clone)]
pub(crate) struct BoxOperator {
    rows: usize,
    cols: usize,
    matrix: Vec<f64>,
    col_norms: Vec<f64>,
    point_weights: Vec<f64>,
    /// The operator (column-major, leading dimension `n_real`); zeros until built.
    pub pinv: Vec<f64>,
    built: bool,
}

impl BoxOperator {
    /// Rows (`2 n_points`) and columns (`n_real`) of the least-squares matrix.
    pub fn shape(&self) -> (usize, usize) {
        (self.rows, self.cols)
    }

    /// True once [`BoxOperator::build`] has filled the operator.
    pub fn is_built(&self) -> bool {
        self.built
    }

    /// Factorises the problem into the explicit operator (eq. F11), in the storage allocated by
    /// [`BoxBasis::operator`] and the workspace `ws`: allocates nothing. The result depends only
    /// on the matrix, never on when this runs.
    pub fn build(&mut self, ws: &mut LsqWorkspace) -> Result<(), LsqFailure> {
        let (m, n) = (self.rows, self.cols);
        tikhonov_operator(&self.matrix, m, n, REGULARISATION, ws, &mut self.pinv)?;
        for q in 0..m {
            let wq = self.point_weights[q / 2];
            let col = &mut self.pinv[q * n..(q + 1) * n];
            for (v, nrm) in col.iter_mut().zip(&self.col_norms) {
                *v = *v / nrm * wq;
            }
        }
        self.built = true;
        Ok(())
    }
}

/// The reflection of a point in x (`m.0`) and/or y (`m.1`).
fn mirror_point(z: C64, m: (bool, bool)) -> C64 {
    let mut z = z;
    if m.0 {
        z = -z.conj();
    }
    if m.1 {
        z = z.conj();
    }
    z
}

/// The reflection of a velocity `u + i v`.
fn mirror_velocity(w: C64, m: (bool, bool)) -> C64 {
    let mut w = w;
    if m.0 {
        w = -w.conj();
    }
    if m.1 {
        w = w.conj();
    }
    w
}

#[cfg(test)]
pub(crate) mod tests {
    use super::super::goursat::{regular_field, singular_field, tests::Rng};
    use super::*;

    /// The local expansion of a basis field about an interior frame reproduces it.
    #[test]
    fn local_expansions_reproduce_the_basis_fields() {
        let mut b = BoxBasis::new(
            5.0,
            3.0,
            BoxBasisSize {
                degree: 12,
                poles_per_corner: 4,
                points_long_wall: 40,
                side_poles: 0,
                side_min: 1.0,
                own_bisector: 0,
            },
        );
        let mut rng = Rng::new(2);
        let beta: Vec<f64> = (0..b.n_real).map(|_| rng.uniform()).collect();
        let frame = Frame {
            center: C64::new(3.1, -1.2),
            scale: 0.9,
        };
        let (mf, mg) = (40, 38);
        let mut taylor = vec![C64::new(0.0, 0.0); (b.degree + 1) * (mf + 1)];
        let mut l = DMatrix::zeros(2 * (mf + mg), b.n_real);
        b.local_expansions_into(frame, mf, mg, &mut taylor, l.as_mut_slice(), 2 * (mf + mg));
        let coefs = &l * nalgebra::DVector::from_column_slice(&beta);
        let cf: Vec<C64> = (0..mf)
            .map(|m| C64::new(coefs[2 * m], coefs[2 * m + 1]))
            .collect();
        let cg: Vec<C64> = (0..mg)
            .map(|m| C64::new(coefs[2 * (mf + m)], coefs[2 * (mf + m) + 1]))
            .collect();
        let z = frame.center + C64::new(0.3, 0.4);
        let (w_ref, p_ref) = b.field(&beta, z);
        let (w, p) = regular_field(frame, &cf, &cg, z);
        assert!(
            (w - w_ref).norm() < 1e-9 * (1.0 + w_ref.norm()),
            "{w} {w_ref}"
        );
        assert!(
            (p - p_ref).abs() < 1e-9 * (1.0 + p_ref.abs()),
            "{p} {p_ref}"
        );
        let _ = singular_field;
    }

    /// A mirrored basis fits the mirrored data to the same coefficients, and its fields and
    /// local expansions are the reflections of the prototype's.
    #[test]
    fn mirrored_bases_reflect_fields_and_expansions() {
        let proto = BoxBasis::new(
            4.0,
            3.0,
            BoxBasisSize {
                degree: 12,
                poles_per_corner: 3,
                points_long_wall: 40,
                side_poles: 2,
                side_min: 1.0,
                own_bisector: 5,
            },
        );
        let mut rng = Rng::new(4);
        let beta: Vec<f64> = (0..proto.n_real).map(|_| rng.uniform()).collect();
        for m in [(true, false), (false, true), (true, true)] {
            let mut b = proto.mirrored(m.0, m.1);
            let mut p = proto.clone();
            let z = C64::new(1.3, -0.7);
            let (w, pr) = b.field(&beta, z);
            let (w0, p0) = p.field(&beta, mirror_point(z, m));
            assert!((w - mirror_velocity(w0, m)).norm() < 1e-13 && (pr - p0).abs() < 1e-13);
            // Local expansion of the mirrored field about a frame reproduces it nearby.
            let frame = Frame {
                center: C64::new(-2.1, 1.2),
                scale: 0.8,
            };
            let (mf, mg) = (30, 28);
            let mut taylor = vec![C64::new(0.0, 0.0); (b.degree + 1) * (mf + 1)];
            let mut l = DMatrix::zeros(2 * (mf + mg), b.n_real);
            b.local_expansions_into(frame, mf, mg, &mut taylor, l.as_mut_slice(), 2 * (mf + mg));
            let coefs = &l * nalgebra::DVector::from_column_slice(&beta);
            let cf: Vec<C64> = (0..mf)
                .map(|k| C64::new(coefs[2 * k], coefs[2 * k + 1]))
                .collect();
            let cg: Vec<C64> = (0..mg)
                .map(|k| C64::new(coefs[2 * (mf + k)], coefs[2 * (mf + k) + 1]))
                .collect();
            let zz = frame.center + C64::new(0.2, -0.3);
            let (we, pe) = regular_field(frame, &cf, &cg, zz);
            let (wr, prr) = b.field(&beta, zz);
            assert!(
                (we - wr).norm() < 1e-9 * (1.0 + wr.norm()),
                "{m:?}: {we} {wr}"
            );
            assert!((pe - prr).abs() < 1e-9 * (1.0 + prr.abs()));
        }
    }

    /// The least-squares fit reproduces the wall trace of a smooth Stokes flow (a Stokeslet
    /// outside the box) inside the box.
    #[test]
    fn fit_reproduces_a_regular_flow() {
        let mut b = BoxBasis::new(
            4.0,
            4.0,
            BoxBasisSize {
                degree: 30,
                poles_per_corner: 8,
                points_long_wall: 90,
                side_poles: 0,
                side_min: 1.0,
                own_bisector: 0,
            },
        );
        let src = Frame {
            center: C64::new(7.0, 2.0),
            scale: 1.0,
        };
        let (log, f, g) = (
            C64::new(0.3, -0.2),
            [C64::new(0.1, 0.05)],
            [C64::new(0.0, 0.2)],
        );
        let nq = b.points.len();
        let mut data = nalgebra::DVector::zeros(2 * nq);
        for q in 0..nq {
            let (w, _) = singular_field(src, log, &f, &g, b.points[q]);
            data[2 * q] = w.re;
            data[2 * q + 1] = w.im;
        }
        let mut op = b.operator();
        let (m, n) = op.shape();
        op.build(&mut LsqWorkspace::new(m, n)).unwrap();
        let beta = DMatrix::from_column_slice(n, m, &op.pinv) * data;
        let mut worst: f64 = 0.0;
        for z in [
            C64::new(0.0, 0.0),
            C64::new(3.5, 3.5),
            C64::new(-3.9, 1.0),
            C64::new(2.0, -3.99),
        ] {
            let (w_ref, _) = singular_field(src, log, &f, &g, z);
            let (w, _) = b.field(beta.as_slice(), z);
            worst = worst.max((w - w_ref).norm());
        }
        // Measured 1.3e-8 with the truncated-SVD pseudo-inverse (cutoff 1e-10) and weighted rows,
        // 8.3e-9 with the Tikhonov operator (lambda = 1e-9 sigma_max) that replaced it.
        assert!(worst < 2e-8, "worst {worst}");
    }
}
