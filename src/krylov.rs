//! Restarted GMRES with right preconditioning, over real or complex scalars, in a workspace
//! allocated once: the Krylov solver of the spectral electric solve (eq. S12 of
//! `docs/spectral-electric.md`) and of the spectral mobility solve (eq. F16 of
//! `docs/spectral-flow.md`).
//!
//! Saad & Schultz, GMRES (SIAM J. Sci. Stat. Comput. 7, 1986): the Arnoldi basis by modified
//! Gram-Schmidt, the small least-squares problem by Givens rotations, each restart from the true
//! residual. Every operation runs in a fixed order, so the same inputs give the same bits.

use crate::stats::SolveStats;
use nalgebra::Complex;
use std::ops::{Add, AddAssign, Div, DivAssign, Mul, Neg, Sub, SubAssign};

/// The scalars GMRES runs on: `f64` and `Complex<f64>`.
pub(crate) trait Scalar:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + Mul<f64, Output = Self>
    + Div<f64, Output = Self>
    + AddAssign
    + SubAssign
    + DivAssign<f64>
{
    /// The real number `v` as a scalar.
    fn real(v: f64) -> Self;
    /// The complex conjugate (the value itself for a real scalar).
    fn conj(self) -> Self;
    /// `|v|^2`.
    fn modulus_squared(self) -> f64;
    /// `|v|`.
    fn modulus(self) -> f64;
}

impl Scalar for f64 {
    fn real(v: f64) -> Self {
        v
    }
    fn conj(self) -> Self {
        self
    }
    fn modulus_squared(self) -> f64 {
        self * self
    }
    fn modulus(self) -> f64 {
        self.abs()
    }
}

impl Scalar for Complex<f64> {
    fn real(v: f64) -> Self {
        Complex::new(v, 0.0)
    }
    fn conj(self) -> Self {
        Complex::conj(&self)
    }
    fn modulus_squared(self) -> f64 {
        self.norm_sqr()
    }
    fn modulus(self) -> f64 {
        self.norm()
    }
}

/// `sum conj(a_i) b_i`, in index order.
fn dot<T: Scalar>(a: &[T], b: &[T]) -> T {
    a.iter()
        .zip(b)
        .fold(T::real(0.0), |s, (x, y)| s + x.conj() * *y)
}

/// The Euclidean norm, in index order.
pub(crate) fn norm<T: Scalar>(a: &[T]) -> f64 {
    a.iter().map(|v| v.modulus_squared()).sum::<f64>().sqrt()
}

/// The workspace of restarted GMRES for systems of up to `n_max` unknowns.
#[derive(Debug, Clone)]
pub(crate) struct Gmres<T> {
    restart: usize,
    /// The Krylov basis: `restart + 1` vectors of `n` (the current size) in a row.
    basis: Vec<T>,
    /// The Hessenberg matrix, row-major, `(restart + 1) x restart`.
    hessenberg: Vec<T>,
    /// The Givens rotations `(c, s)`, `c` real.
    givens: Vec<(f64, T)>,
    /// The rotated right-hand side of the least-squares problem, then its solution.
    g: Vec<T>,
    /// `A M^-1 v` and `M^-1 v`.
    w: Vec<T>,
    z: Vec<T>,
}

impl<T: Scalar> Gmres<T> {
    /// A workspace for `restart` Krylov vectors of up to `n_max` unknowns.
    pub fn new(restart: usize, n_max: usize) -> Self {
        let zero = T::real(0.0);
        Gmres {
            restart,
            basis: vec![zero; (restart + 1) * n_max],
            hessenberg: vec![zero; (restart + 1) * restart],
            givens: vec![(0.0, zero); restart],
            g: vec![zero; restart + 1],
            w: vec![zero; n_max],
            z: vec![zero; n_max],
        }
    }

    /// Solves `A x = b` (`n = b.len()` unknowns) from `x = 0` by GMRES(`restart`),
    /// right-preconditioned: `apply(v, out)` sets `out = A v`, `precondition(v)` replaces `v` by
    /// `M^-1 v`. Stops when the residual is at most `tolerance |b|` or after `max_iterations`
    /// (over all restarts) and returns the iterations and the relative residual (the true one
    /// at a restart, the rotated one within a cycle); the caller checks it against its target.
    pub fn solve(
        &mut self,
        b: &[T],
        x: &mut [T],
        tolerance: f64,
        max_iterations: usize,
        mut apply: impl FnMut(&[T], &mut [T]),
        mut precondition: impl FnMut(&mut [T]),
    ) -> SolveStats {
        let n = b.len();
        let zero = T::real(0.0);
        let x = &mut x[..n];
        x.iter_mut().for_each(|v| *v = zero);
        let b_norm = norm(b);
        if b_norm == 0.0 {
            return SolveStats::default();
        }
        let m = self.restart;
        let (w, z) = (&mut self.w[..n], &mut self.z[..n]);
        let mut iterations = 0;
        let mut residual;
        // r = b - A x = b (x = 0).
        self.basis[..n].copy_from_slice(b);
        let mut beta = b_norm;
        loop {
            for v in &mut self.basis[..n] {
                *v /= beta;
            }
            self.g.iter_mut().for_each(|v| *v = zero);
            self.g[0] = T::real(beta);
            let mut steps = 0;
            for i in 0..m {
                // w = A M^-1 v_i, orthogonalised against v_0 .. v_i.
                z.copy_from_slice(&self.basis[i * n..(i + 1) * n]);
                precondition(z);
                apply(z, w);
                for l in 0..=i {
                    let v = &self.basis[l * n..(l + 1) * n];
                    let h = dot(v, w);
                    self.hessenberg[l * m + i] = h;
                    for (wi, vi) in w.iter_mut().zip(v) {
                        *wi -= h * *vi;
                    }
                }
                let hn = norm(w);
                self.hessenberg[(i + 1) * m + i] = T::real(hn);
                if hn > 0.0 {
                    let next = &mut self.basis[(i + 1) * n..(i + 2) * n];
                    for (v, wi) in next.iter_mut().zip(w.iter()) {
                        *v = *wi / hn;
                    }
                }
                // The previous rotations, then a new one that zeroes H[i + 1, i].
                for l in 0..i {
                    let (c, s) = self.givens[l];
                    let (h0, h1) = (self.hessenberg[l * m + i], self.hessenberg[(l + 1) * m + i]);
                    self.hessenberg[l * m + i] = h0 * c + s * h1;
                    self.hessenberg[(l + 1) * m + i] = -(s.conj() * h0) + h1 * c;
                }
                let (h0, h1) = (self.hessenberg[i * m + i], self.hessenberg[(i + 1) * m + i]);
                let r = (h0.modulus_squared() + h1.modulus_squared()).sqrt();
                let (c, s) = if h0.modulus() == 0.0 {
                    (0.0, T::real(1.0))
                } else {
                    (h0.modulus() / r, (h0 / h0.modulus()) * h1.conj() / r)
                };
                self.givens[i] = (c, s);
                self.hessenberg[i * m + i] = h0 * c + s * h1;
                self.hessenberg[(i + 1) * m + i] = zero;
                let g0 = self.g[i];
                self.g[i] = g0 * c;
                self.g[i + 1] = -(s.conj() * g0);
                steps = i + 1;
                iterations += 1;
                residual = self.g[i + 1].modulus();
                if residual <= tolerance * b_norm || hn == 0.0 || iterations >= max_iterations {
                    break;
                }
            }
            // y = H^-1 g, x += M^-1 (V y).
            for i in (0..steps).rev() {
                let mut s = self.g[i];
                for l in i + 1..steps {
                    s -= self.hessenberg[i * m + l] * self.g[l];
                }
                self.g[i] = s / self.hessenberg[i * m + i];
            }
            z.iter_mut().for_each(|v| *v = zero);
            for l in 0..steps {
                let y = self.g[l];
                for (zi, vi) in z.iter_mut().zip(&self.basis[l * n..(l + 1) * n]) {
                    *zi += y * *vi;
                }
            }
            precondition(z);
            for (xi, zi) in x.iter_mut().zip(z.iter()) {
                *xi += *zi;
            }
            // The true residual, the start of the next cycle.
            apply(x, w);
            for ((r, bi), wi) in self.basis[..n].iter_mut().zip(b).zip(w.iter()) {
                *r = *bi - *wi;
            }
            beta = norm(&self.basis[..n]);
            residual = beta;
            if beta <= tolerance * b_norm || iterations >= max_iterations {
                break;
            }
        }
        SolveStats {
            iterations,
            relative_residual: residual / b_norm,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A nonsymmetric, diagonally dominant tridiagonal test matrix `A` (real or complex
    /// entries), applied matrix-free.
    fn tridiagonal<T: Scalar>(diag: T, off: T, v: &[T], out: &mut [T]) {
        let n = v.len();
        for i in 0..n {
            let mut s = diag * v[i];
            if i > 0 {
                s += off * v[i - 1];
            }
            if i + 1 < n {
                s -= off.conj() * v[i + 1] * 0.5;
            }
            out[i] = s;
        }
    }

    /// Converges to the tolerance on real and complex systems, with restarts (a restart shorter
    /// than the iterations needed) and a Jacobi preconditioner, and the returned residual is the
    /// true one: `|b - A x| / |b|` recomputed here.
    #[test]
    fn solves_real_and_complex_systems_to_the_tolerance() {
        let n = 200;
        let real_b: Vec<f64> = (0..n).map(|i| ((i * 37 % 17) as f64) - 8.0).collect();
        let mut x = vec![0.0; n];
        let mut gmres = Gmres::<f64>::new(8, n);
        let stats = gmres.solve(
            &real_b,
            &mut x,
            1e-12,
            500,
            |v, out| tridiagonal(3.0, 1.2, v, out),
            |v| v.iter_mut().for_each(|e| *e /= 3.0),
        );
        let mut ax = vec![0.0; n];
        tridiagonal(3.0, 1.2, &x, &mut ax);
        let true_residual = norm(
            &ax.iter()
                .zip(&real_b)
                .map(|(a, b)| b - a)
                .collect::<Vec<_>>(),
        ) / norm(&real_b);
        assert!(stats.iterations > 8, "{stats:?}: a restart happened");
        assert!(true_residual <= 1e-12, "{true_residual}");
        assert!((stats.relative_residual - true_residual).abs() <= 1e-13);

        let c = |re: f64, im: f64| Complex::new(re, im);
        let complex_b: Vec<Complex<f64>> = real_b.iter().map(|&v| c(v, 0.5 * v - 1.0)).collect();
        let mut x = vec![c(0.0, 0.0); n];
        let mut gmres = Gmres::<Complex<f64>>::new(8, n);
        let (diag, off) = (c(2.5, 1.0), c(0.7, -0.9));
        let stats = gmres.solve(
            &complex_b,
            &mut x,
            1e-12,
            500,
            |v, out| tridiagonal(diag, off, v, out),
            |v| v.iter_mut().for_each(|e| *e /= diag),
        );
        let mut ax = vec![c(0.0, 0.0); n];
        tridiagonal(diag, off, &x, &mut ax);
        let r: Vec<Complex<f64>> = ax.iter().zip(&complex_b).map(|(a, b)| b - a).collect();
        assert!(norm(&r) / norm(&complex_b) <= 1e-12, "{stats:?}");
        // Zero right-hand side: zero solution, no iteration.
        let stats = gmres.solve(&vec![c(0.0, 0.0); n], &mut x, 1e-12, 500, |_, _| {}, |_| {});
        assert_eq!(stats.iterations, 0);
        assert!(x.iter().all(|v| *v == c(0.0, 0.0)));
    }

    /// The iteration cap stops it and the residual it returns says it did not converge.
    #[test]
    fn reports_the_residual_when_the_cap_stops_it() {
        let n = 100;
        let b = vec![1.0; n];
        let mut x = vec![0.0; n];
        let stats = Gmres::<f64>::new(5, n).solve(
            &b,
            &mut x,
            1e-14,
            3,
            |v, out| tridiagonal(1.0, 2.0, v, out),
            |_| {},
        );
        assert_eq!(stats.iterations, 3);
        assert!(stats.relative_residual > 1e-6, "{stats:?}");
    }
}
