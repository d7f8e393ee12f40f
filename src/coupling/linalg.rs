//! Allocation-free Cholesky factorisation of the small symmetric positive definite systems of a
//! step (the 3N x 3N grand resistance matrix, plus `dtau` times the contact stiffness), on
//! nalgebra's `Cholesky`. nalgebra takes the matrix by value and hands it back with `unpack_dirty`,
//! so one buffer travels between the two forever and a factorisation allocates nothing.

use crate::error::{Error, Result};
use nalgebra::{Cholesky, DMatrix, DVectorViewMut, Dyn};

/// The Cholesky factor of an n x n SPD matrix, refactorised in place.
#[derive(Debug, Clone)]
pub struct SpdFactor {
    n: usize,
    /// The buffer while no factor is held.
    buffer: Option<DMatrix<f64>>,
    /// The factor of the last successful [`SpdFactor::factor_with`].
    cholesky: Option<Cholesky<f64, Dyn>>,
}

impl SpdFactor {
    /// A workspace for n x n systems.
    pub fn new(n: usize) -> Self {
        SpdFactor {
            n,
            buffer: Some(DMatrix::zeros(n, n)),
            cholesky: None,
        }
    }

    /// Factorises the matrix that `fill` writes into the buffer (all entries must be written;
    /// nalgebra reads the lower triangle). A matrix that is not positive definite is an error and
    /// leaves no factor.
    pub fn factor_with(&mut self, fill: impl FnOnce(&mut DMatrix<f64>)) -> Result<()> {
        let mut m = match (self.buffer.take(), self.cholesky.take()) {
            (Some(b), _) => b,
            (None, Some(c)) => c.unpack_dirty(),
            // Only after a failed factorisation, which ends the step anyway.
            (None, None) => DMatrix::zeros(self.n, self.n),
        };
        fill(&mut m);
        if m.iter().any(|v| !v.is_finite()) {
            self.buffer = Some(m);
            return Err(Error::Solver(
                "the mobility matrix has non-finite entries".into(),
            ));
        }
        self.cholesky = Some(Cholesky::new(m).ok_or_else(|| {
            Error::Solver("the resistance matrix is not positive definite".into())
        })?);
        Ok(())
    }

    /// Solves `A x = b` in place (`b` becomes `x`) with the last factor.
    pub fn solve_in_place(&self, b: &mut [f64]) -> Result<()> {
        let chol = self
            .cholesky
            .as_ref()
            .ok_or_else(|| Error::Solver("no valid factor of the mobility matrix".into()))?;
        let n = b.len();
        chol.solve_mut(&mut DVectorViewMut::from_slice(b, n));
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_an_spd_system_repeatedly_and_rejects_an_indefinite_one() {
        let a = DMatrix::from_row_slice(3, 3, &[4.0, 1.0, 0.5, 1.0, 3.0, 0.2, 0.5, 0.2, 2.0]);
        let x = [1.0, -2.0, 0.5];
        let mut f = SpdFactor::new(3);
        for scale in [1.0, 2.0] {
            f.factor_with(|m| m.copy_from(&(&a * scale))).unwrap();
            let mut b: Vec<f64> = (0..3)
                .map(|i| (0..3).map(|j| scale * a[(i, j)] * x[j]).sum())
                .collect();
            f.solve_in_place(&mut b).unwrap();
            for i in 0..3 {
                assert!((b[i] - x[i]).abs() < 1e-14);
            }
        }
        let bad = DMatrix::from_row_slice(3, 3, &[1.0, 2.0, 0.0, 2.0, 1.0, 0.0, 0.0, 0.0, 1.0]);
        assert!(f.factor_with(|m| m.copy_from(&bad)).is_err());
        assert!(f.solve_in_place(&mut [0.0; 3]).is_err());
        f.factor_with(|m| m.copy_from(&a)).unwrap();
    }
}
