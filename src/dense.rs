//! Small dense kernels shared by the solvers (the exact coarsest-level solves of the electric
//! and Stokes multigrids, the dot product of the Stokes Krylov solver and of the spectral box
//! correction's least-squares set-up).

use std::ops::{Div, Mul, Sub};

/// Solves `A x = b` in place (`x` holds `b` on entry) from a row-major `n x n` LU factorisation
/// with partial pivoting: `lu` holds `U` on and above the diagonal and the multipliers of the
/// unit lower triangle `L` below it, `pivots[k]` the row interchanged with row `k` at step `k`.
/// A zero pivot (a singular direction of the coarse operator) gives a zero component.
pub(crate) fn lu_solve_in_place<T>(lu: &[T], pivots: &[usize], x: &mut [T])
where
    T: Copy + PartialEq + Default + Sub<Output = T> + Mul<Output = T> + Div<Output = T>,
{
    let n = x.len();
    debug_assert!(lu.len() == n * n && pivots.len() == n);
    for (k, &p) in pivots.iter().enumerate() {
        x.swap(k, p);
    }
    for r in 1..n {
        let mut s = x[r];
        for c in 0..r {
            s = s - lu[r * n + c] * x[c];
        }
        x[r] = s;
    }
    for r in (0..n).rev() {
        let mut s = x[r];
        for c in r + 1..n {
            s = s - lu[r * n + c] * x[c];
        }
        let d = lu[r * n + r];
        x[r] = if d == T::default() {
            T::default()
        } else {
            s / d
        };
    }
}

/// `a . b` over the first `min(a.len(), b.len())` entries, in eight interleaved partial sums (a
/// fixed order, so the same bits on every run): a single running sum is bound by the latency of
/// the floating-point add (one element per 4 cycles), eight independent ones by memory bandwidth.
/// Compiled for the baseline and for AVX2 without FMA (`multiversion`): each partial sum takes
/// the same multiplies and adds in the same order in both copies, so both give the same bits.
#[multiversion::multiversion(targets("x86_64+avx2"))]
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for l in 0..8 {
            acc[l] += x[l] * y[l];
        }
    }
    let mut tail = 0.0;
    for (x, y) in ra.iter().zip(rb) {
        tail += x * y;
    }
    ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7])) + tail
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 3 x 3 system that needs a row interchange: the factors by hand, the solution exact.
    #[test]
    fn solves_a_pivoted_system() {
        // A = [[0, 2, 1], [1, 1, 0], [2, 0, 3]]; pivoting row 2 first.
        // Step 0: swap rows 0 and 2 -> [[2, 0, 3], [1, 1, 0], [0, 2, 1]], l10 = 0.5, l20 = 0
        //   -> row 1: [1, -1.5]; step 1: |2| > |1| so swap rows 1 and 2 -> rows [2, 1], [1, -1.5]
        //   with l21 = 0.5 -> u22 = -1.5 - 0.5 = -2.
        let lu = [2.0, 0.0, 3.0, 0.0, 2.0, 1.0, 0.5, 0.5, -2.0];
        let pivots = [2, 2, 2];
        let x_true = [1.0, -2.0, 0.5];
        let a = [[0.0, 2.0, 1.0], [1.0, 1.0, 0.0], [2.0, 0.0, 3.0]];
        let mut x: Vec<f64> = a
            .iter()
            .map(|row| row.iter().zip(&x_true).map(|(p, q)| p * q).sum())
            .collect();
        lu_solve_in_place(&lu, &pivots, &mut x);
        for (got, want) in x.iter().zip(&x_true) {
            assert!((got - want).abs() < 1e-15, "{x:?}");
        }
    }

    /// Integer-valued entries make every partial sum exact, so the result is the exact dot
    /// product whatever the grouping: lengths below, at and above the eight lanes, and unequal
    /// lengths (the shorter counts).
    #[test]
    fn dot_is_the_exact_sum_on_integers() {
        for n in [0, 1, 7, 8, 9, 16, 23] {
            let a: Vec<f64> = (0..n).map(|i| (i as f64) - 3.0).collect();
            let b: Vec<f64> = (0..n + 2).map(|i| 2.0 * i as f64 + 1.0).collect();
            let exact: f64 = (0..n)
                .map(|i| ((i as f64) - 3.0) * (2.0 * i as f64 + 1.0))
                .sum();
            assert_eq!(dot(&a, &b), exact, "n {n}");
            assert_eq!(dot(&b, &a), exact, "n {n}");
        }
    }
}
