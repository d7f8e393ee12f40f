//! Small dense kernels shared by the solvers (the exact coarsest-level solves of the electric
//! and Stokes multigrids).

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
}
