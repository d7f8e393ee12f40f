//! The uniform Cartesian grid shared by the electric and the flow solvers (nondimensional units).
//!
//! Cells are square with side `h`. Cell `(i, j)`, `0 <= i < nx`, `0 <= j < ny`, has its centre at
//! `(x_min + (i + 1/2) h, y_min + (j + 1/2) h)` and linear index `j * nx + i` (x fastest).
//! The staggered (MAC) flow grid uses the same cells: the x-velocity lives on the `(nx + 1) x ny`
//! vertical faces `x = x_min + i h`, the y-velocity on the `nx x (ny + 1)` horizontal faces
//! `y = y_min + j h`, the pressure at cell centres.

use nalgebra::Vector2;

/// A uniform grid of `nx x ny` square cells of side `h`, lower-left corner `(x_min, y_min)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grid {
    /// Cells along x.
    pub nx: usize,
    /// Cells along y.
    pub ny: usize,
    /// Cell side.
    pub h: f64,
    /// Left edge of the domain.
    pub x_min: f64,
    /// Bottom edge of the domain.
    pub y_min: f64,
}

impl Grid {
    /// The grid of `nx x ny` cells covering `[-w/2, w/2] x [-ht/2, ht/2]`; `w/nx` must equal `ht/ny`.
    pub fn centered(nx: usize, ny: usize, w: f64, ht: f64) -> Self {
        debug_assert!(((w / nx as f64) - (ht / ny as f64)).abs() <= 1e-9 * w / nx as f64);
        Grid {
            nx,
            ny,
            h: w / nx as f64,
            x_min: -0.5 * w,
            y_min: -0.5 * ht,
        }
    }

    /// Number of cells.
    pub fn cell_count(&self) -> usize {
        self.nx * self.ny
    }

    /// Linear index of cell `(i, j)`.
    #[inline]
    pub fn index(&self, i: usize, j: usize) -> usize {
        j * self.nx + i
    }

    /// x of the centres of cells in column `i`.
    #[inline]
    pub fn x_center(&self, i: usize) -> f64 {
        self.x_min + (i as f64 + 0.5) * self.h
    }

    /// y of the centres of cells in row `j`.
    #[inline]
    pub fn y_center(&self, j: usize) -> f64 {
        self.y_min + (j as f64 + 0.5) * self.h
    }

    /// Centre of cell `(i, j)`.
    #[inline]
    pub fn cell_center(&self, i: usize, j: usize) -> Vector2<f64> {
        Vector2::new(self.x_center(i), self.y_center(j))
    }

    /// x of the vertical face line `i` (`0..=nx`).
    #[inline]
    pub fn x_face(&self, i: usize) -> f64 {
        self.x_min + i as f64 * self.h
    }

    /// y of the horizontal face line `j` (`0..=ny`).
    #[inline]
    pub fn y_face(&self, j: usize) -> f64 {
        self.y_min + j as f64 * self.h
    }

    /// Right edge of the domain.
    pub fn x_max(&self) -> f64 {
        self.x_min + self.nx as f64 * self.h
    }

    /// Top edge of the domain.
    pub fn y_max(&self) -> f64 {
        self.y_min + self.ny as f64 * self.h
    }

    /// Width of the domain.
    pub fn width(&self) -> f64 {
        self.nx as f64 * self.h
    }

    /// Height of the domain.
    pub fn height(&self) -> f64 {
        self.ny as f64 * self.h
    }

    /// The cell containing point `p`, clamped to the grid.
    pub fn cell_of(&self, p: Vector2<f64>) -> (usize, usize) {
        let clamp = |v: f64, n: usize| (v.floor().max(0.0) as usize).min(n - 1);
        (
            clamp((p.x - self.x_min) / self.h, self.nx),
            clamp((p.y - self.y_min) / self.h, self.ny),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn centred_grid_geometry() {
        let g = Grid::centered(4, 2, 2.0, 1.0);
        assert_eq!(g.h, 0.5);
        assert_eq!(g.cell_center(0, 0), Vector2::new(-0.75, -0.25));
        assert_eq!(g.x_face(4), 1.0);
        assert_eq!(g.y_face(0), -0.5);
        assert_eq!(g.index(3, 1), 7);
        assert_eq!(g.cell_of(Vector2::new(0.99, 0.49)), (3, 1));
        assert_eq!(g.cell_of(Vector2::new(-5.0, 5.0)), (0, 1));
    }
}
