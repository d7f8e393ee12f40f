//! Dipole predictor of the change of the potential when the particles move (warm starts,
//! docs/electric.md, section "Warm start").
//!
//! Outside a cylinder of radius `a` and CM factor `K` in a local field `E` the disturbance of the
//! potential is that of a line dipole, `D(x) = p.(x - c)/|x - c|^2` with `p = K a^2 E`, and inside
//! it `D(x) = p.(x - c)/a^2` (eq. W1; the exact single-cylinder solution of docs/electric.md,
//! item 1 of issue 2: `phi = -E.x + K a^2 E.(x - c)/r^2` outside, `-(1 - K) E.x + const` inside,
//! continuous at `r = a`). The local field of particle `k` is the applied one plus the dipole
//! fields of the others at its centre, evaluated once with the bare moments (first-order mutual
//! polarisation, W2):
//!
//! ```text
//! p_k = K_k a_k^2 (E0 + sum_{j != k} E_j(c_k)),   E_j(x) = 2 (p0_j.r) r/|r|^4 - p0_j/|r|^2,
//! p0_j = K_j a_j^2 E0,  r = x - c_j.                                                      (W2)
//! ```
//!
//! Each particle also responds to the curvature of the others' dipole fields: in complex
//! coordinates `z = (x - c_j) + i (y - c_j,y)` the quadratic Taylor term of the others' `D_k` about
//! `c_j` is `Re[q_j z^2]`, `q_j = sum_{k != j} P_k / d_k^3` (`P_k = p_k,x + i p_k,y`,
//! `d_k = c_j - c_k`; the real and imaginary parts of the phasor moments separately), and a
//! cylinder answers an incident `Re[q z^n]` with `-K Re[q a^2n / conj(z)^n]` outside and
//! `-K Re[q z^n]` inside (continuous at `r = a`; the total inside is `(1 - K)` times the
//! incident field), here for `n = 2` (W2b). The particle's model is `M_j = D_j + Q_j`.
//!
//! When the particles move from the centres `c` to `c'`, the warm start adds to the last potential
//!
//! ```text
//! delta(x) = sum_k w_k(x) [M_k(x; c', p', q') - M_k(x; c, p, q)]                          (W3)
//! ```
//!
//! tapered by `w_k = 1` within `3 a_k` of the old centre, falling smoothly (a cubic in
//! `|x - c_k|^2`) to 0 at `6 a_k`, so that the outer boundary values are not disturbed. The
//! model moves each particle's interior and near field with it, which is what the local
//! Gauss-Seidel correction of the warm start does poorly: it spreads a change over the box only
//! by a few cells per sweep.
//!
//! The model ignores the particles' response to the curvature of each other's fields (their
//! quadrupole and higher moments), and inside a particle that error is weighted by the
//! particle's permittivity. For a near-conductor (`|eps_p/eps_f| > 1e3`) that made the start worse
//! than none (ratio 1e4: residual after the local sweeps 5.4e-3 against 1.3e-4), so cells inside
//! such a particle or within two cells of its surface get no predicted change (measured: ratio
//! 19, 100 and 1e-4 gain from the full model, 1e4 does not).

use super::assembly::C64;
use crate::geometry::Circle;
use crate::grid::Grid;
use nalgebra::Vector2;

/// Taper radii of (W3), in particle radii: full weight within, none beyond.
const TAPER_INNER: f64 = 3.0;
const TAPER_OUTER: f64 = 6.0;
/// Permittivity ratio above which a particle's interior and surface cells are left alone.
const CONDUCTOR_RATIO: f64 = 1e3;

/// Workspace of the predictor (allocated once; reused while the particle count does not grow).
#[derive(Debug, Clone, Default)]
pub struct MovePredictor {
    old_moments: Vec<[C64; 2]>,
    new_moments: Vec<[C64; 2]>,
    old_quad: Vec<[C64; 2]>,
    new_quad: Vec<[C64; 2]>,
}

impl MovePredictor {
    /// Workspace for up to `particles` particles without reallocation.
    pub fn with_capacity(particles: usize) -> Self {
        MovePredictor {
            old_moments: Vec::with_capacity(particles),
            new_moments: Vec::with_capacity(particles),
            old_quad: Vec::with_capacity(particles),
            new_quad: Vec::with_capacity(particles),
        }
    }

    /// Adds (W3) to `phi`, the potential of the configuration `old` (same radii and permittivity
    /// ratios as `new`) in the applied field `applied` (nondimensional), for the particles now at
    /// `new`.
    pub fn add_predicted_change(
        &mut self,
        grid: &Grid,
        old: &[Circle],
        new: &[Circle],
        ratios: &[C64],
        applied: Vector2<f64>,
        phi: &mut [C64],
    ) {
        debug_assert!(old.len() == new.len() && new.len() == ratios.len());
        moments(old, ratios, applied, &mut self.old_moments);
        moments(new, ratios, applied, &mut self.new_moments);
        quadrupoles(old, &self.old_moments, &mut self.old_quad);
        quadrupoles(new, &self.new_moments, &mut self.new_quad);
        let h = grid.h;
        let conductor = |x: Vector2<f64>| {
            ratios.iter().enumerate().any(|(j, r)| {
                r.norm() > CONDUCTOR_RATIO && {
                    let reach = new[j].radius + 2.0 * h;
                    (x - new[j].center).norm_squared() < reach * reach
                        || (x - old[j].center).norm_squared() < reach * reach
                }
            })
        };
        let (inner2, outer2) = (TAPER_INNER * TAPER_INNER, TAPER_OUTER * TAPER_OUTER);
        for k in 0..new.len() {
            let cm = (ratios[k] - 1.0) / (ratios[k] + 1.0);
            let (c0, c1, a) = (old[k].center, new[k].center, old[k].radius);
            let (p0, p1) = (self.old_moments[k], self.new_moments[k]);
            let reach = TAPER_OUTER * a;
            let (i0, j0) = grid.cell_of(c0 - Vector2::new(reach, reach));
            let (i1, j1) = grid.cell_of(c0 + Vector2::new(reach, reach));
            for j in j0..=j1 {
                for i in i0..=i1 {
                    let x = Vector2::new(grid.x_center(i), grid.y_center(j));
                    let rho2 = (x - c0).norm_squared() / (a * a);
                    if rho2 >= outer2 || conductor(x) {
                        continue;
                    }
                    let w = if rho2 <= inner2 {
                        1.0
                    } else {
                        let s = (rho2 - inner2) / (outer2 - inner2);
                        1.0 - s * s * (3.0 - 2.0 * s)
                    };
                    let dipole = disturbance(x, c1, a, p1) - disturbance(x, c0, a, p0);
                    let quadrupole = quad_response(x, c1, a, self.new_quad[k])
                        - quad_response(x, c0, a, self.old_quad[k]);
                    let change = dipole - cm * quadrupole;
                    phi[grid.index(i, j)] += w * change;
                }
            }
        }
    }
}

/// Incident quadratic coefficients (W2b) of each particle from the others' dipoles: `D_k =
/// Re[P_k / w]` with `w = x - c_k` and `P_k = p_x + i p_y` as complex numbers of the plane, whose
/// quadratic Taylor term about `c_j` is `Re[P_k z^2 / d_k^3]`; `[q of the real parts of the
/// phasor moments, q of their imaginary parts]`, each a complex number of the plane (not a
/// phasor).
fn quadrupoles(circles: &[Circle], p: &[[C64; 2]], out: &mut Vec<[C64; 2]>) {
    out.clear();
    for (j, cj) in circles.iter().enumerate() {
        let (mut cre, mut cim) = (C64::new(0.0, 0.0), C64::new(0.0, 0.0));
        for (k, ck) in circles.iter().enumerate() {
            if k == j {
                continue;
            }
            let d = C64::new(cj.center.x - ck.center.x, cj.center.y - ck.center.y);
            let d3 = d * d * d;
            let pre = C64::new(p[k][0].re, p[k][1].re);
            let pim = C64::new(p[k][0].im, p[k][1].im);
            cre += pre / d3;
            cim += pim / d3;
        }
        out.push([cre, cim]);
    }
}

/// The response (W2b) of a cylinder to the incident `Re[q z^2]`, without its factor `-K`:
/// `a^4 Re[q / conj(z)^2]` outside, `Re[q z^2]` inside; the phasor from the two parts of `q`.
fn quad_response(x: Vector2<f64>, c: Vector2<f64>, a: f64, q: [C64; 2]) -> C64 {
    let z = C64::new(x.x - c.x, x.y - c.y);
    let r2 = z.norm_sqr();
    // `z` and `q` are complex numbers of the plane; the result combines the phasor parts.
    let g = |cc: C64| {
        if r2 >= a * a {
            let zb = z.conj();
            (cc / (zb * zb)).re * a.powi(4)
        } else {
            (cc * z * z).re
        }
    };
    C64::new(g(q[0]), g(q[1]))
}

/// (W1): `p.(x - c)/max(|x - c|^2, a^2)`.
fn disturbance(x: Vector2<f64>, c: Vector2<f64>, a: f64, p: [C64; 2]) -> C64 {
    let r = x - c;
    (p[0] * r.x + p[1] * r.y) / r.norm_squared().max(a * a)
}

/// The moments (W2) of the particles `circles` in the applied field `applied`.
fn moments(circles: &[Circle], ratios: &[C64], applied: Vector2<f64>, out: &mut Vec<[C64; 2]>) {
    let cm = |r: C64| (r - 1.0) / (r + 1.0);
    let bare = |j: usize| cm(ratios[j]) * (circles[j].radius * circles[j].radius);
    out.clear();
    for (k, ck) in circles.iter().enumerate() {
        let mut field = [C64::new(applied.x, 0.0), C64::new(applied.y, 0.0)];
        for (j, cj) in circles.iter().enumerate() {
            if j == k {
                continue;
            }
            let r = ck.center - cj.center;
            let r2 = r.norm_squared();
            let f = bare(j);
            let (px, py) = (f * applied.x, f * applied.y);
            let pr = px * r.x + py * r.y;
            field[0] += (2.0 * pr * r.x / r2 - px) / r2;
            field[1] += (2.0 * pr * r.y / r2 - py) / r2;
        }
        let f = bare(k);
        out.push([f * field[0], f * field[1]]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// For one cylinder in a uniform field the model (W1) is the exact solution, so the
    /// predicted change is the exact change of the potential: the difference of the exact
    /// solutions at the two positions (where the taper is 1).
    #[test]
    fn one_cylinder_prediction_is_the_exact_change() {
        let grid = Grid::centered(64, 64, 16.0, 16.0);
        let ratio = C64::new(3.0, -0.5);
        let k = (ratio - 1.0) / (ratio + 1.0);
        let e = Vector2::new(0.3, -1.0);
        let exact = |x: Vector2<f64>, c: Vector2<f64>| {
            let r = x - c;
            let s = if r.norm_squared() >= 1.0 {
                1.0 / r.norm_squared()
            } else {
                1.0
            };
            -C64::new(e.dot(&x), 0.0) + k * (e.dot(&r) * s)
        };
        let (c0, c1) = (Vector2::new(0.1, 0.2), Vector2::new(0.13, 0.18));
        let mut phi: Vec<C64> = (0..grid.cell_count())
            .map(|c| exact(grid.cell_center(c % 64, c / 64), c0))
            .collect();
        let mut predictor = MovePredictor::with_capacity(1);
        predictor.add_predicted_change(
            &grid,
            &[Circle::new(c0, 1.0)],
            &[Circle::new(c1, 1.0)],
            &[ratio],
            e,
            &mut phi,
        );
        for j in 0..64 {
            for i in 0..64 {
                let x = grid.cell_center(i, j);
                if (x - c0).norm() < 2.9 {
                    let d = (phi[grid.index(i, j)] - exact(x, c1)).norm();
                    assert!(d < 1e-13, "cell ({i}, {j}): {d:e}");
                }
            }
        }
    }

    /// (W2b): the quadratic Taylor term of the other's dipole potential about a centre, checked
    /// against a central second difference of `D_k` itself, and the continuity of the response.
    #[test]
    fn quadratic_term_of_a_neighbour_dipole() {
        let circles = [
            Circle::new(Vector2::new(0.3, -0.2), 1.0),
            Circle::new(Vector2::new(2.1, 1.7), 1.0),
        ];
        let p = [[C64::new(0.3, -0.1), C64::new(-0.7, 0.4)]; 2];
        let mut q = Vec::new();
        quadrupoles(&circles, &p, &mut q);
        // The quadratic part of D_2 about c_1 along a direction u: (1/2) u^T H u, and Re[q (s u)^2].
        let d2 = |x: Vector2<f64>| disturbance(x, circles[1].center, 1.0, p[1]);
        let c = circles[0].center;
        let eps = 1e-3;
        for u in [Vector2::new(1.0, 0.0), Vector2::new(0.6, 0.8)] {
            let second = (d2(c + eps * u) - 2.0 * d2(c) + d2(c - eps * u)) / (eps * eps);
            let z = C64::new(u.x, u.y);
            let model = C64::new((q[0][0] * z * z).re, (q[0][1] * z * z).re);
            assert!((0.5 * second - model).norm() < 1e-5, "{second} vs {model}");
        }
        // Continuous at the surface.
        for t in [0.3f64, 2.0, 4.0] {
            let e = Vector2::new(t.cos(), t.sin());
            let inside = quad_response(c + (1.0 - 1e-12) * e, c, 1.0, q[0]);
            let outside = quad_response(c + (1.0 + 1e-12) * e, c, 1.0, q[0]);
            assert!((inside - outside).norm() < 1e-10);
        }
    }

    /// First-order mutual polarisation (W2) of two equal cylinders on the field axis: each sees
    /// the applied field plus the other's dipole field, `p0 / d^2` on the axis of a 2D dipole
    /// (`-grad (p.r/r^2)` at `r` parallel to `p`).
    #[test]
    fn mutual_polarisation_of_a_pair_on_the_field_axis() {
        let ratio = C64::new(3.0, 0.0);
        let k = 0.5;
        let d = 4.0;
        let circles = [
            Circle::new(Vector2::new(0.0, -d / 2.0), 1.0),
            Circle::new(Vector2::new(0.0, d / 2.0), 1.0),
        ];
        let mut out = Vec::new();
        moments(&circles, &[ratio; 2], Vector2::new(0.0, -1.0), &mut out);
        let expected = k * (-1.0 - k / (d * d));
        for p in &out {
            assert!(p[0].norm() < 1e-15);
            assert!((p[1].re - expected).abs() < 1e-15 && p[1].im == 0.0);
        }
    }
}
