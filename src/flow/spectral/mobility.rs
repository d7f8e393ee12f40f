//! The mobility solve: the rigid motions of discs under given forces and torques, with one
//! right-hand side instead of the 3N of the resistance matrix (eq. F16 of
//! `docs/spectral-flow.md`).
//!
//! With the read-out unknowns last ([`SpectralStokes::readout_last`]) the assembled system is
//!
//! ```text
//! [ S_JJ  S_JI ] [ x_J ]   [ 0   ]
//! [ S_IJ  S_II ] [ x_I ] = [ D V ]        D = diag(1, 1, a_i) per disc,
//! ```
//!
//! where `x_I` are the Stokeslet and rotlet coefficients, which are the loads themselves (eq. F3:
//! `F = -8 pi A`, `T = 4 pi a Im beta_1`), and `V` are the rigid motions. R is the inverse of the
//! Schur complement of `S_JJ`, which needs all 3N columns. Given the loads instead, `x_I` is
//! known, and one solve `S_JJ x_J = -S_JI x_I` gives `V = D^-1 (S_IJ x_J + S_II x_I)`. That solve
//! is done by GMRES, right-preconditioned by the LU of the diagonal blocks of `S_JJ`, one per
//! near cluster. Each iteration is one product with `S_JJ` (O(N^2)), where the LU of the
//! resistance is O(N^3).

use super::dense::{gemv_add, lu_factor, lu_solve};
use super::SpectralStokes;
use crate::error::{Error, Result};
use crate::krylov::Gmres;
use crate::stats::SolveStats;
use nalgebra::Vector2;
use std::f64::consts::PI;

/// GMRES restart length (the Krylov vectors kept).
const RESTART: usize = 60;
/// GMRES iteration cap over all restarts.
const MAX_ITERATIONS: usize = 600;
/// The GMRES stopping residual relative to the tolerance of R: the velocities then carry an
/// iteration error about this factor below the truncation error (measured in the tests).
const RESIDUAL_PER_TOLERANCE: f64 = 1e-3;
/// The largest diagonal block of the preconditioner (unknowns), which bounds its storage by
/// `BLOCK_CAP * max_low`: a configuration with a larger near cluster is solved by the dense LU
/// of `S_JJ` instead (the clusters of the 64-disc benchmark layouts stay far below it, and so
/// does a 4 x 4 lattice at gap 0.6a, one cluster; a 5 x 5 one exceeds it).
const BLOCK_CAP: usize = 640;

/// The workspaces of the mobility solve, allocated with the solver.
#[derive(Debug)]
pub(super) struct MobilityWork {
    /// The loads' coefficients `x_I` (3N), then the right-hand side `-S_JI x_I` and the solution
    /// `x_J` (length `max_low`).
    x_readout: Vec<f64>,
    b: Vec<f64>,
    solution: Vec<f64>,
    /// The preconditioner's diagonal blocks `(first unknown, size, offset in factors)` and their
    /// LU factors and pivots.
    blocks: Vec<(usize, usize, usize)>,
    factors: Vec<f64>,
    pivots: Vec<usize>,
    /// The GMRES workspace.
    gmres: Gmres<f64>,
    /// The velocity rows `D V` of the read-out equations (3N).
    rows: Vec<f64>,
}

impl MobilityWork {
    pub fn new(discs: usize, max_low: usize) -> Self {
        MobilityWork {
            x_readout: vec![0.0; 3 * discs],
            b: vec![0.0; max_low],
            solution: vec![0.0; max_low],
            blocks: Vec::with_capacity(discs),
            factors: vec![0.0; BLOCK_CAP.min(max_low) * max_low],
            pivots: vec![0; max_low],
            gmres: Gmres::new(RESTART, max_low),
            rows: vec![0.0; 3 * discs],
        }
    }
}

impl SpectralStokes {
    /// The rigid motions `velocities` (`p0.ux, p0.uy, p0.omega, p1.ux, ...`) of the discs at
    /// `centers` under the loads `loads` they exert on the fluid (`Fx, Fy, T` per disc, the
    /// convention of [`SpectralStokes::resistance`]: `R velocities = loads`), by one solve with a
    /// single right-hand side (eq. F16): the same assembled system as `resistance`, without
    /// forming R. The velocities agree with `R^-1 loads` to the GMRES residual, 1e-3 of the
    /// tolerance (`tests/flow_spectral.rs`: 2e-16 to 1.8e-10 relative at tolerance 1e-6).
    /// Allocates nothing; returns the GMRES iterations and final residual (one iteration and
    /// residual 0 where a near cluster too large for the preconditioner takes the dense LU).
    /// Afterwards [`SpectralStokes::flow_at`] needs a `resistance` solve of its own.
    pub fn mobility(
        &mut self,
        centers: &[Vector2<f64>],
        loads: &[f64],
        velocities: &mut [f64],
    ) -> Result<SolveStats> {
        self.check(centers)?;
        let nd = self.radii.len();
        if loads.len() != 3 * nd || velocities.len() != 3 * nd {
            return Err(Error::State(format!(
                "mobility: {} loads and velocities expected (3 per disc), got {} and {}",
                3 * nd,
                loads.len(),
                velocities.len()
            )));
        }
        if let Some(i) = loads.iter().position(|v| !v.is_finite()) {
            return Err(Error::State(format!(
                "mobility: load {i} (disc {}) is not finite",
                i / 3
            )));
        }
        self.assemble(centers, |_| {})?;
        let (nl, ld) = (self.n_low, self.max_low);
        let first = nl - 3 * nd;
        // x_I from the loads (eq. F3).
        let mw = &mut self.mobility_work;
        for i in 0..nd {
            mw.x_readout[3 * i] = -loads[3 * i] / (8.0 * PI);
            mw.x_readout[3 * i + 1] = -loads[3 * i + 1] / (8.0 * PI);
            mw.x_readout[3 * i + 2] = loads[3 * i + 2] / (4.0 * PI * self.radii[i]);
        }
        // b = -S_JI x_I.
        mw.b[..first].iter_mut().for_each(|v| *v = 0.0);
        gemv_add(
            first,
            3 * nd,
            -1.0,
            &self.s[first * ld..],
            ld,
            &mw.x_readout,
            &mut mw.b[..first],
        );
        // The preconditioner: one block per near cluster. The clusters' low unknowns are
        // contiguous in S, and so are those left of them in S_JJ, since the read-out
        // permutation keeps the order of the others: three per disc before the cluster moved
        // out.
        mw.blocks.clear();
        let mut offset = 0;
        let mut direct = false;
        for cl in 0..self.n_clusters {
            let (d0, d1) = (self.cluster_start[cl], self.cluster_start[cl + 1]);
            let (l0, lc) = self.cluster_low[cl];
            let (start, size) = (l0 - 3 * d0, lc - 3 * (d1 - d0));
            direct |= size > BLOCK_CAP;
            mw.blocks.push((start, size, offset));
            offset += size * size;
        }
        let target = RESIDUAL_PER_TOLERANCE * self.options.tolerance;
        let mut stats = None;
        if loads.iter().all(|v| *v == 0.0) {
            // No load, no motion: nothing to solve.
            mw.solution[..first].iter_mut().for_each(|v| *v = 0.0);
            stats = Some(SolveStats::default());
        } else if !direct {
            for &(start, size, off) in &mw.blocks {
                let block = &mut mw.factors[off..off + size * size];
                for c in 0..size {
                    let column = (start + c) * ld + start;
                    block[c * size..(c + 1) * size].copy_from_slice(&self.s[column..column + size]);
                }
                if let Some(col) =
                    lu_factor(block, size, size, &mut mw.pivots[start..], &mut self.pack)
                {
                    return Err(Error::Solver(format!(
                        "the spectral mobility preconditioner is singular (unknown {})",
                        start + col
                    )));
                }
            }
            let MobilityWork {
                b,
                solution,
                blocks,
                factors,
                pivots,
                gmres,
                ..
            } = mw;
            let (s, pack) = (&self.s, &mut self.pack);
            let solved = gmres.solve(
                &b[..first],
                &mut solution[..first],
                target,
                MAX_ITERATIONS,
                |v, out| {
                    out.iter_mut().for_each(|o| *o = 0.0);
                    gemv_add(first, first, 1.0, s, ld, v, out);
                },
                |v| precondition(blocks, factors, pivots, pack, v),
            );
            stats = (solved.relative_residual <= target).then_some(solved);
        }
        let stats = match stats {
            Some(stats) => stats,
            None => {
                // A near cluster larger than the preconditioner's blocks (many discs in near
                // contact, whose coupling a disc-by-disc preconditioner leaves to GMRES: 600
                // iterations do not suffice for an 8 x 8 lattice at gap 0.05a), or GMRES not
                // converged: the dense LU of S_JJ, which S still holds intact. O(N^3) as R, but
                // with one right-hand side.
                if let Some(col) =
                    lu_factor(&mut self.s, ld, first, &mut self.s_piv, &mut self.pack)
                {
                    return Err(Error::Solver(format!(
                        "the spectral Stokes system is singular (column {col})"
                    )));
                }
                mw.solution[..first].copy_from_slice(&mw.b[..first]);
                lu_solve(
                    &self.s,
                    ld,
                    first,
                    &self.s_piv,
                    &mut mw.solution[..first],
                    ld,
                    1,
                    0,
                    &mut self.pack,
                );
                SolveStats {
                    iterations: 1,
                    relative_residual: 0.0,
                }
            }
        };
        // D V = S_IJ x_J + S_II x_I: the read-out rows (from `first` on) of S times the whole
        // solution.
        let rows = &mut mw.rows[..3 * nd];
        rows.iter_mut().for_each(|v| *v = 0.0);
        gemv_add(3 * nd, first, 1.0, &self.s[first..], ld, &mw.solution, rows);
        gemv_add(
            3 * nd,
            3 * nd,
            1.0,
            &self.s[first * ld + first..],
            ld,
            &mw.x_readout,
            rows,
        );
        for i in 0..nd {
            velocities[3 * i] = rows[3 * i];
            velocities[3 * i + 1] = rows[3 * i + 1];
            velocities[3 * i + 2] = rows[3 * i + 2] / self.radii[i];
        }
        if velocities.iter().any(|v| !v.is_finite()) {
            return Err(Error::Solver(
                "the spectral mobility solve gave velocities that are not finite".into(),
            ));
        }
        Ok(stats)
    }
}

/// Applies the block-diagonal preconditioner in place on `v` (the first `n` unknowns of S_JJ;
/// every unknown belongs to one block).
fn precondition(
    mw_blocks: &[(usize, usize, usize)],
    factors: &[f64],
    pivots: &[usize],
    pack: &mut [f64],
    v: &mut [f64],
) {
    for &(start, size, off) in mw_blocks {
        lu_solve(
            &factors[off..off + size * size],
            size,
            size,
            &pivots[start..start + size],
            &mut v[start..start + size],
            size,
            1,
            0,
            pack,
        );
    }
}
