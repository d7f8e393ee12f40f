//! The isolated-particle resistance of the `"dipole"` fidelity level, tabulated once per case.
//!
//! In 2D there is no Stokes drag in an unbounded fluid (Stokes paradox): the drag of a cylinder is
//! set by the walls of the box, and depends on where the particle is. The `"dipole"` model
//! therefore uses the box's single-particle resistance `R1(x, y)` (3 x 3, order `ux, uy, omega`,
//! nondimensional in `mu`, `mu a`, `mu a^2`), computed once per distinct radius on a coarse set of
//! centre positions and interpolated bilinearly in between.
//!
//! The box is mirror-symmetric in x and in y, so only the quadrant `x, y >= 0` is tabulated. With
//! the reflection `P = diag(-1, 1, -1)` (x -> -x flips `ux` and `omega`) and `R(-x, y) = P R P`,
//! and likewise `P = diag(1, -1, -1)` for y, the entries at `(x, y)` follow from those at
//! `(|x|, |y|)`:
//! `R_xy = s_x s_y R_xy(|x|,|y|)`, `R_x,omega = s_y R_x,omega(|x|,|y|)`,
//! `R_y,omega = s_x R_y,omega(|x|,|y|)` with `s = sign`, the diagonal unchanged.
//!
//! The tabulation grid is the case's grid coarsened by the largest power of two that keeps at
//! least 4 cells per radius (the isolated-particle drag at 4, 8 and 16 cells per radius agrees to
//! well under 1 %, see `docs/dynamics.md`), and a node is computed (one cold Stokes resistance
//! solve, deterministic) the first time an interpolation needs it, so that a run only pays for the
//! positions its particles visit.
//!
//! Nodes: along each axis the centre's distance to the wall, `g = half_width - r - |x|`, is sampled
//! at `g = g_min 2^k` up to one radius (geometric towards the wall, where the resistance grows
//! fast), then every radius until the box centre, which is always a node. Positions closer to the wall than `g_min` use the node at
//! `g_min` (the contact force keeps particles about a grid cell off the wall).

use crate::error::{Error, Result};
use crate::flow::StokesSolver;
use crate::geometry::Circle;
use crate::grid::Grid;
use crate::stats::SolveStats;
use nalgebra::{DMatrix, Matrix3, Vector2};

/// Relative residual of the tabulation solves.
const TABLE_TOLERANCE: f64 = 1e-6;

/// Single-particle resistance tables, one per distinct radius.
#[derive(Debug)]
pub struct DragTable {
    /// `(radius, table)` pairs.
    tables: Vec<(f64, QuadrantTable)>,
    /// The Stokes solver of the tabulation grid (`None` for a table built from a function).
    solver: Option<StokesSolver>,
    /// Workspace for one 3 x 3 resistance.
    work: DMatrix<f64>,
}

#[derive(Debug, Clone, PartialEq)]
struct QuadrantTable {
    /// Node centre coordinates along x (ascending, from 0).
    xs: Vec<f64>,
    /// Node centre coordinates along y (ascending, from 0).
    ys: Vec<f64>,
    /// Resistance at `(xs[i], ys[j])`, index `j * xs.len() + i`; `None` until first needed.
    values: Vec<Option<Matrix3<f64>>>,
}

/// The case grid coarsened by the largest power of two that keeps `h <= 1/4` (radius 1) and
/// divides both cell counts.
pub fn tabulation_grid(grid: Grid) -> Grid {
    let mut g = grid;
    while g.nx.is_multiple_of(2) && g.ny.is_multiple_of(2) && 2.0 * g.h <= 0.25 + 1e-12 {
        g = Grid {
            nx: g.nx / 2,
            ny: g.ny / 2,
            h: 2.0 * g.h,
            x_min: g.x_min,
            y_min: g.y_min,
        };
    }
    g
}

/// Node coordinates from the box centre (0) to `half - radius - g_min`, geometric in the wall gap.
pub fn quadrant_nodes(half: f64, radius: f64, g_min: f64) -> Vec<f64> {
    let x_max = half - radius - g_min;
    let mut xs = vec![];
    if x_max <= 0.0 {
        return vec![0.0];
    }
    // Geometric in the wall gap up to one radius, then every radius to the centre.
    let mut g = g_min;
    while half - radius - g > 0.0 {
        xs.push(half - radius - g);
        g = if g < 1.0 { (2.0 * g).min(1.0) } else { g + 1.0 };
    }
    xs.push(0.0);
    xs.reverse();
    // Drop a node that would sit closer to the centre node than a quarter of the next interval.
    if xs.len() > 2 && xs[1] < 0.25 * (xs[2] - xs[1]) {
        xs.remove(1);
    }
    xs
}

impl DragTable {
    /// Lazily computed tables for the given radii (nondimensional) in the box of `grid`, nodes down
    /// to the wall gap `g_min` (never below half a cell of the tabulation grid).
    pub fn new(radii: &[f64], grid: Grid, g_min: f64) -> Result<Self> {
        let tab = tabulation_grid(grid);
        let g_min = g_min.max(0.5 * tab.h);
        let mut table = Self::empty(radii, 0.5 * grid.width(), 0.5 * grid.height(), g_min);
        table.solver = Some(StokesSolver::new(tab, 1));
        Ok(table)
    }

    fn empty(radii: &[f64], half_width: f64, half_height: f64, g_min: f64) -> Self {
        let mut tables: Vec<(f64, QuadrantTable)> = vec![];
        for &r in radii {
            if tables.iter().any(|(q, _)| *q == r) {
                continue;
            }
            let xs = quadrant_nodes(half_width, r, g_min);
            let ys = quadrant_nodes(half_height, r, g_min);
            let values = vec![None; xs.len() * ys.len()];
            tables.push((r, QuadrantTable { xs, ys, values }));
        }
        DragTable {
            tables,
            solver: None,
            work: DMatrix::zeros(3, 3),
        }
    }

    /// Builds complete tables from `resistance(radius, x, y)` (for tests and other sources).
    pub fn from_fn(
        radii: &[f64],
        half_width: f64,
        half_height: f64,
        g_min: f64,
        mut resistance: impl FnMut(f64, f64, f64) -> Result<Matrix3<f64>>,
    ) -> Result<Self> {
        let mut table = Self::empty(radii, half_width, half_height, g_min);
        for (r, t) in &mut table.tables {
            let nx = t.xs.len();
            for (k, v) in t.values.iter_mut().enumerate() {
                let m = resistance(*r, t.xs[k % nx], t.ys[k / nx])?;
                check(&m, t.xs[k % nx], t.ys[k / nx])?;
                *v = Some(m);
            }
        }
        Ok(table)
    }

    /// Number of tabulated positions computed so far, over all radii.
    pub fn node_count(&self) -> usize {
        self.tables
            .iter()
            .map(|(_, t)| t.values.iter().filter(|v| v.is_some()).count())
            .sum()
    }

    /// The interpolated resistance of a particle of `radius` centred at `(x, y)`, computing the
    /// nodes it needs on first use (the statistics of those solves are returned).
    pub fn resistance(
        &mut self,
        radius: f64,
        x: f64,
        y: f64,
    ) -> Result<(Matrix3<f64>, SolveStats)> {
        let mut stats = SolveStats::default();
        let ti = self
            .tables
            .iter()
            .position(|(r, _)| *r == radius)
            .ok_or_else(|| Error::State(format!("no drag table for radius {radius}")))?;
        let (i, fx) = locate(&self.tables[ti].1.xs, x.abs());
        let (j, fy) = locate(&self.tables[ti].1.ys, y.abs());
        let nx = self.tables[ti].1.xs.len();
        let i1 = (i + 1).min(nx - 1);
        let j1 = (j + 1).min(self.tables[ti].1.ys.len() - 1);
        for (ii, jj) in [(i, j), (i1, j), (i, j1), (i1, j1)] {
            if self.tables[ti].1.values[jj * nx + ii].is_none() {
                let (nxv, nyv) = (self.tables[ti].1.xs[ii], self.tables[ti].1.ys[jj]);
                let solver = self.solver.as_mut().ok_or_else(|| {
                    Error::State("drag table node missing and no solver to compute it".into())
                })?;
                solver.clear_warm_starts();
                let s = solver.resistance(
                    &[Circle::new(Vector2::new(nxv, nyv), radius)],
                    TABLE_TOLERANCE,
                    1000,
                    &mut self.work,
                )?;
                stats.iterations += s.iterations;
                stats.relative_residual = stats.relative_residual.max(s.relative_residual);
                let w = &self.work;
                // Symmetrise (R is symmetric to the solver tolerance).
                let m = Matrix3::from_fn(|a, b| 0.5 * (w[(a, b)] + w[(b, a)]));
                check(&m, nxv, nyv)?;
                self.tables[ti].1.values[jj * nx + ii] = Some(m);
            }
        }
        let t = &self.tables[ti].1;
        let at = |ii: usize, jj: usize| t.values[jj * nx + ii].expect("node computed above");
        let m = at(i, j) * ((1.0 - fx) * (1.0 - fy))
            + at(i1, j) * (fx * (1.0 - fy))
            + at(i, j1) * ((1.0 - fx) * fy)
            + at(i1, j1) * (fx * fy);
        let (sx, sy) = (sign(x), sign(y));
        let mut r = m;
        r[(0, 1)] = sx * sy * m[(0, 1)];
        r[(1, 0)] = sx * sy * m[(1, 0)];
        r[(0, 2)] = sy * m[(0, 2)];
        r[(2, 0)] = sy * m[(2, 0)];
        r[(1, 2)] = sx * m[(1, 2)];
        r[(2, 1)] = sx * m[(2, 1)];
        Ok((r, stats))
    }
}

fn check(m: &Matrix3<f64>, x: f64, y: f64) -> Result<()> {
    if !m.iter().all(|v| v.is_finite()) || m[(0, 0)] <= 0.0 || m[(2, 2)] <= 0.0 {
        return Err(Error::Solver(format!(
            "single-particle resistance at ({x}, {y}) is not positive: {m}"
        )));
    }
    Ok(())
}

fn sign(v: f64) -> f64 {
    if v < 0.0 {
        -1.0
    } else {
        1.0
    }
}

/// Interval `i` with `xs[i] <= v <= xs[i+1]` and the fraction in it; clamped at both ends.
fn locate(xs: &[f64], v: f64) -> (usize, f64) {
    if xs.len() == 1 || v <= xs[0] {
        return (0, 0.0);
    }
    let last = xs.len() - 1;
    if v >= xs[last] {
        return (last, 0.0);
    }
    let i = xs.partition_point(|&x| x <= v) - 1;
    (i, (v - xs[i]) / (xs[i + 1] - xs[i]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nodes_are_geometric_towards_the_wall() {
        let xs = quadrant_nodes(10.0, 1.0, 0.125);
        assert_eq!(xs[0], 0.0);
        assert!((xs.last().unwrap() - 8.875).abs() < 1e-12);
        for w in xs.windows(2) {
            assert!(w[1] > w[0]);
        }
        // Gaps to the wall halve from node to node near the wall, then grow by one radius.
        let n = xs.len();
        let g = |x: f64| 9.0 - x;
        assert!((g(xs[n - 2]) / g(xs[n - 1]) - 2.0).abs() < 1e-12);
        assert!((g(xs[1]) - g(xs[2]) - 1.0).abs() < 1e-12);
    }

    /// A bilinear function is reproduced exactly, and the mirror signs follow the box symmetry.
    #[test]
    fn interpolation_is_exact_for_bilinear_data_and_mirrors() {
        let f =
            |x: f64, y: f64| Matrix3::new(5.0 + x, x * y, y, x * y, 6.0 + y, x, y, x, 20.0 + x * y);
        let mut t = DragTable::from_fn(&[1.0], 10.0, 8.0, 0.25, |_, x, y| Ok(f(x, y))).unwrap();
        // A point inside one interval of each axis is bilinear-exact.
        let xs = quadrant_nodes(10.0, 1.0, 0.25);
        let ys = quadrant_nodes(8.0, 1.0, 0.25);
        let (x, y) = (0.3 * xs[2] + 0.7 * xs[3], 0.6 * ys[1] + 0.4 * ys[2]);
        let m = t.resistance(1.0, x, y).unwrap().0;
        assert!((m - f(x, y)).norm() < 1e-12);
        let mm = t.resistance(1.0, -x, -y).unwrap().0;
        assert_eq!(mm[(0, 0)], m[(0, 0)]);
        assert_eq!(mm[(0, 1)], m[(0, 1)]);
        assert_eq!(mm[(0, 2)], -m[(0, 2)]);
        assert_eq!(mm[(1, 2)], -m[(1, 2)]);
        let mx = t.resistance(1.0, -x, y).unwrap().0;
        assert_eq!(mx[(0, 1)], -m[(0, 1)]);
        assert_eq!(mx[(0, 2)], m[(0, 2)]);
        assert_eq!(mx[(1, 2)], -m[(1, 2)]);
    }
}
