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
//! Nodes: along each axis the centre's distance to the wall, `g = half_width - r - |x|`, is sampled
//! at `g = g_min 2^k` (geometric towards the wall, where the resistance grows fast) until the box
//! centre, which is always a node. Positions closer to the wall than `g_min` use the node at
//! `g_min` (the contact force keeps particles about a grid cell off the wall).

use crate::error::{Error, Result};
use nalgebra::Matrix3;

/// Single-particle resistance tables, one per distinct radius.
#[derive(Debug, Clone, PartialEq)]
pub struct DragTable {
    /// `(radius, table)` pairs.
    tables: Vec<(f64, QuadrantTable)>,
}

#[derive(Debug, Clone, PartialEq)]
struct QuadrantTable {
    /// Node centre coordinates along x (ascending, from 0).
    xs: Vec<f64>,
    /// Node centre coordinates along y (ascending, from 0).
    ys: Vec<f64>,
    /// Resistance at `(xs[i], ys[j])`, index `j * xs.len() + i`.
    values: Vec<Matrix3<f64>>,
}

/// Node coordinates from the box centre (0) to `half - radius - g_min`, geometric in the wall gap.
pub fn quadrant_nodes(half: f64, radius: f64, g_min: f64) -> Vec<f64> {
    let x_max = half - radius - g_min;
    let mut xs = vec![];
    if x_max <= 0.0 {
        return vec![0.0];
    }
    let mut g = g_min;
    while half - radius - g > 0.0 {
        xs.push(half - radius - g);
        g *= 2.0;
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
    /// Builds the tables for the given particle radii in the box of half sizes `(half_width,
    /// half_height)`, with `resistance(radius, x, y)` giving the resistance of one particle there.
    pub fn build(
        radii: &[f64],
        half_width: f64,
        half_height: f64,
        g_min: f64,
        mut resistance: impl FnMut(f64, f64, f64) -> Result<Matrix3<f64>>,
    ) -> Result<Self> {
        let mut tables: Vec<(f64, QuadrantTable)> = vec![];
        for &r in radii {
            if tables.iter().any(|(q, _)| *q == r) {
                continue;
            }
            let xs = quadrant_nodes(half_width, r, g_min);
            let ys = quadrant_nodes(half_height, r, g_min);
            let mut values = Vec::with_capacity(xs.len() * ys.len());
            for &y in &ys {
                for &x in &xs {
                    let m = resistance(r, x, y)?;
                    if !m.iter().all(|v| v.is_finite()) || m[(0, 0)] <= 0.0 || m[(2, 2)] <= 0.0 {
                        return Err(Error::Solver(format!(
                            "single-particle resistance at ({x}, {y}) is not positive: {m}"
                        )));
                    }
                    values.push(m);
                }
            }
            tables.push((r, QuadrantTable { xs, ys, values }));
        }
        Ok(DragTable { tables })
    }

    /// Number of tabulated positions over all radii.
    pub fn node_count(&self) -> usize {
        self.tables.iter().map(|(_, t)| t.values.len()).sum()
    }

    /// The interpolated resistance of a particle of `radius` centred at `(x, y)`.
    pub fn resistance(&self, radius: f64, x: f64, y: f64) -> Matrix3<f64> {
        let t = &self
            .tables
            .iter()
            .find(|(r, _)| *r == radius)
            .expect("a table exists for every particle radius")
            .1;
        let (i, fx) = locate(&t.xs, x.abs());
        let (j, fy) = locate(&t.ys, y.abs());
        let nx = t.xs.len();
        let at = |ii: usize, jj: usize| &t.values[jj * nx + ii];
        let i1 = (i + 1).min(nx - 1);
        let j1 = (j + 1).min(t.ys.len() - 1);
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
        r
    }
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
        // Gaps to the wall halve from node to node near the wall.
        let n = xs.len();
        let g = |x: f64| 9.0 - x;
        assert!((g(xs[n - 2]) / g(xs[n - 1]) - 2.0).abs() < 1e-12);
    }

    /// A bilinear function is reproduced exactly, and the mirror signs follow the box symmetry.
    #[test]
    fn interpolation_is_exact_for_bilinear_data_and_mirrors() {
        let f =
            |x: f64, y: f64| Matrix3::new(5.0 + x, x * y, y, x * y, 6.0 + y, x, y, x, 20.0 + x * y);
        let t = DragTable::build(&[1.0], 10.0, 8.0, 0.25, |_, x, y| Ok(f(x, y))).unwrap();
        // A point inside one interval of each axis is bilinear-exact.
        let xs = quadrant_nodes(10.0, 1.0, 0.25);
        let ys = quadrant_nodes(8.0, 1.0, 0.25);
        let (x, y) = (0.3 * xs[2] + 0.7 * xs[3], 0.6 * ys[1] + 0.4 * ys[2]);
        let m = t.resistance(1.0, x, y);
        assert!((m - f(x, y)).norm() < 1e-12);
        let mm = t.resistance(1.0, -x, -y);
        assert_eq!(mm[(0, 0)], m[(0, 0)]);
        assert_eq!(mm[(0, 1)], m[(0, 1)]);
        assert_eq!(mm[(0, 2)], -m[(0, 2)]);
        assert_eq!(mm[(1, 2)], -m[(1, 2)]);
        let mx = t.resistance(1.0, -x, y);
        assert_eq!(mx[(0, 1)], -m[(0, 1)]);
        assert_eq!(mx[(0, 2)], m[(0, 2)]);
        assert_eq!(mx[(1, 2)], -m[(1, 2)]);
    }
}
