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
//! coordinates of the plane, `z = (x - c_j) + i (y - c_j,y)`, the others' `D_k = Re[P_k / w]`
//! (`P_k = p_k,x + i p_k,y`, `w = z + d_k`, `d_k = c_j - c_k`; the real and imaginary parts of the
//! phasor moments separately) have the Taylor terms `Re[q_n z^n]`,
//! `q_n = sum_{k != j} (-1)^n P_k / d_k^(n+1)`, and a cylinder answers an incident `Re[q z^n]`
//! with `-K Re[q a^2n / conj(z)^n]` outside and `-K Re[q z^n]` inside (continuous at `r = a`; the
//! total inside is `(1 - K)` times the incident field). The model includes `n = 2..=4` (W2b):
//! `M_j = D_j + Q_j`. Residual after the warm start (two particles, 1% move, 256^2 / 512^2):
//! K = 0.5 8.7e-7 / 7.4e-7 with the dipoles only, 5.5e-7 / 5.3e-7 with `n = 2`, 3.2e-7 / 2.7e-7
//! up to 3, 2.9e-7 / 2.1e-7 up to 4, 2.8e-7 / 1.9e-7 up to 6; K = 0.8 - 0.4i 3.5e-6 / 3.1e-6,
//! 2.4e-6 / 2.2e-6, 1.6e-6 / 1.3e-6, 1.5e-6 / 1.1e-6, 1.4e-6 / 1.0e-6.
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
//! The model leaves out the higher orders (and the others' response to each particle's
//! `Q_j`), and inside a particle that error is weighted by the particle's permittivity. For a
//! near-conductor (`|eps_p/eps_f| > 1e3`) that made the start worse than none (dipoles only,
//! ratio 1e4, 256^2: residual after the local sweeps 5.4e-3 against 1.3e-4; with W2b 4.2e-3
//! at 256^2 and 2.4e-3 at 512^2 against 2.8e-4 and 3.0e-3), so cells inside such a particle or
//! within two cells of its surface get no predicted change (measured with the dipoles only:
//! ratios 19, 100 and 1e-4 gain from the full model, 1e4 does not).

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
    old_incident: Vec<Incident>,
    new_incident: Vec<Incident>,
}

/// Highest order `n` of the incident field whose response (W2b) the model includes.
const ORDER: usize = 4;

/// Incident coefficients `q_n`, `n = 2..=ORDER` (W2b), of the real and of the imaginary phasor
/// parts: `[n - 2] = [q of the real parts, q of the imaginary parts]`.
type Incident = [[C64; 2]; ORDER - 1];

impl MovePredictor {
    /// Workspace for up to `particles` particles without reallocation.
    pub fn with_capacity(particles: usize) -> Self {
        MovePredictor {
            old_moments: Vec::with_capacity(particles),
            new_moments: Vec::with_capacity(particles),
            old_incident: Vec::with_capacity(particles),
            new_incident: Vec::with_capacity(particles),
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
        incident_multipoles(old, &self.old_moments, &mut self.old_incident);
        incident_multipoles(new, &self.new_moments, &mut self.new_incident);
        let h = grid.h;
        // Most configurations have no near-conductor: skip the per-cell distance tests then.
        let any_conductor = ratios.iter().any(|r| r.norm() > CONDUCTOR_RATIO);
        let conductor = |x: Vector2<f64>| {
            any_conductor
                && ratios.iter().enumerate().any(|(j, r)| {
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
                    let higher = multipole_response(x, c1, a, &self.new_incident[k])
                        - multipole_response(x, c0, a, &self.old_incident[k]);
                    let change = dipole - cm * higher;
                    phi[grid.index(i, j)] += w * change;
                }
            }
        }
    }
}

/// Incident coefficients `q_n` (W2b) of each particle from the others' dipoles: `D_k =
/// Re[P_k / w]` with `w = x - c_k` and `P_k = p_x + i p_y` as complex numbers of the plane, whose
/// Taylor terms about `c_j` are `Re[(-1)^n P_k z^n / d_k^(n+1)]`; each a complex number of the
/// plane (not a phasor), for the real and the imaginary parts of the phasor moments.
fn incident_multipoles(circles: &[Circle], p: &[[C64; 2]], out: &mut Vec<Incident>) {
    let zero = C64::new(0.0, 0.0);
    out.clear();
    for (j, cj) in circles.iter().enumerate() {
        let mut q = [[zero; 2]; ORDER - 1];
        for (k, ck) in circles.iter().enumerate() {
            if k == j {
                continue;
            }
            // 1/(d + z) = sum_m (-1)^m z^m / d^(m+1)
            let d = C64::new(cj.center.x - ck.center.x, cj.center.y - ck.center.y);
            let inv = C64::new(1.0, 0.0) / d;
            let pre = C64::new(p[k][0].re, p[k][1].re);
            let pim = C64::new(p[k][0].im, p[k][1].im);
            let mut f = -(inv * inv); // (-1)^m / d^(m+1) for m = 1
            for qn in q.iter_mut() {
                f = -f * inv;
                qn[0] += pre * f;
                qn[1] += pim * f;
            }
        }
        out.push(q);
    }
}

/// The response (W2b) of a cylinder to the incident `sum_n Re[q_n z^n]`, without its factor
/// `-K`: `a^2n Re[q_n / conj(z)^n]` outside, `Re[q_n z^n]` inside; the phasor from the two parts.
fn multipole_response(x: Vector2<f64>, c: Vector2<f64>, a: f64, q: &Incident) -> C64 {
    // `z` and `q` are complex numbers of the plane; the result combines the phasor parts.
    let z = C64::new(x.x - c.x, x.y - c.y);
    let one = C64::new(1.0, 0.0);
    let a2 = a * a;
    // Outside: a^2n / conj(z)^n = (a^2 / conj(z))^n; inside: z^n.
    let base = if z.norm_sqr() >= a2 {
        a2 * (one / z.conj())
    } else {
        z
    };
    let mut power = base;
    let (mut re, mut im) = (0.0, 0.0);
    for qn in q {
        power *= base;
        re += (qn[0] * power).re;
        im += (qn[1] * power).re;
    }
    C64::new(re, im)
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
        incident_multipoles(&circles, &p, &mut q);
        // The quadratic part of D_2 about c_1 along a direction u: (1/2) u^T H u, and Re[q (s u)^2].
        let d2 = |x: Vector2<f64>| disturbance(x, circles[1].center, 1.0, p[1]);
        let c = circles[0].center;
        let eps = 1e-3;
        for u in [Vector2::new(1.0, 0.0), Vector2::new(0.6, 0.8)] {
            let second = (d2(c + eps * u) - 2.0 * d2(c) + d2(c - eps * u)) / (eps * eps);
            let z = C64::new(u.x, u.y);
            let model = C64::new((q[0][0][0] * z * z).re, (q[0][0][1] * z * z).re);
            assert!((0.5 * second - model).norm() < 1e-5, "{second} vs {model}");
        }
        // Continuous at the surface.
        for t in [0.3f64, 2.0, 4.0] {
            let e = Vector2::new(t.cos(), t.sin());
            let inside = multipole_response(c + (1.0 - 1e-12) * e, c, 1.0, &q[0]);
            let outside = multipole_response(c + (1.0 + 1e-12) * e, c, 1.0, &q[0]);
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
