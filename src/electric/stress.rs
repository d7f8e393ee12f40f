//! Time-averaged Maxwell stress and the DEP force and torque (docs/electric.md, "Force").
//!
//! In the fluid, `<T> = (1/2) Re[E (x) E*] - (1/4)|E|^2 I` (nondimensional, `eps_f = 1`), with
//! `E = -grad phi~` the peak phasor. `<T>` is divergence-free in the fluid, so for any smooth
//! weight `w` equal to 1 on particle `k`, 0 on every other particle and near the walls,
//!
//! ```text
//! F_i = -int_fluid <T>_ij d_j w dA,     M = -int_fluid eps_kl (x - x_k)_k <T>_lj d_j w dA   (eq. S1)
//! ```
//!
//! equals the contour integral `oint <T>.n dl` (resp. its moment) over any closed curve around
//! particle `k` alone: the area form is a weighted average of contour integrals. The weight used
//! here is `w = W(lambda)`, `lambda = d_k / (d_k + D)`, with `d_k` the distance to the surface of
//! particle `k` and `D` a smooth minimum (`D^-4 = sum d_m^-4`) of the distances to the other
//! particles, the walls and a cap `cap * a_k`; `W` falls from 1 to 0 as a C-infinity step
//! between `lambda_in` and `lambda_out`. The transition band thus stays a fixed fraction of every
//! gap away from all surfaces, even for gaps of a few cells. Since `w` is smooth the midpoint
//! rule on the cells is accurate to the smoothness of `w`, and the field is needed only at
//! cells whose centred differences use fluid values: the error is that of the discrete field.

use super::assembly::C64;
use crate::geometry::Circle;
use crate::grid::Grid;
use nalgebra::Vector2;

/// DEP load on one particle, nondimensional: force in `eps_f E0^2 a`, torque in `eps_f E0^2 a^2`
/// (per unit length, unit field amplitude).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DepLoad {
    /// Time-averaged force.
    pub force: Vector2<f64>,
    /// Time-averaged torque about the particle centre (counter-clockwise positive).
    pub torque: f64,
}

/// The weight window of the area-form Maxwell stress integral (eq. S1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StressWindow {
    /// `lambda` where the weight starts to fall from 1.
    pub lambda_in: f64,
    /// `lambda` where it reaches 0.
    pub lambda_out: f64,
    /// Largest distance `D` considered, in radii of the particle.
    pub cap: f64,
}

impl Default for StressWindow {
    fn default() -> Self {
        StressWindow {
            lambda_in: 0.1,
            lambda_out: 0.9,
            cap: 2.0,
        }
    }
}

/// Polynomial step `S(s)`, 0 for `s <= 0`, 1 for `s >= 1`, with `S' = 140 s^3 (1-s)^3` (its
/// first three derivatives vanish at both ends), and its derivative.
fn smooth_step(s: f64) -> (f64, f64) {
    if s <= 0.0 {
        return (0.0, 0.0);
    }
    if s >= 1.0 {
        return (1.0, 0.0);
    }
    let u = s * (1.0 - s);
    let value = s * s * s * s * (35.0 - 84.0 * s + 70.0 * s * s - 20.0 * s * s * s);
    (value, 140.0 * u * u * u)
}

/// `E = -grad phi~` at the centre of cell `(i, j)`: fourth-order centred differences where the
/// two neighbours on each side lie in the same medium, second-order centred where one does,
/// one-sided where only one neighbour is in the same medium, 0 where none is.
pub fn cell_field(g: &Grid, phi: &[C64], medium: &[u32], i: usize, j: usize) -> [C64; 2] {
    let c = g.index(i, j);
    let m = medium[c];
    let zero = C64::new(0.0, 0.0);
    let same = |k: Option<usize>| k.filter(|&k| medium[k] == m);
    // `at(s)`: index of the cell s steps along the axis, if inside the grid.
    let derivative = |at: &dyn Fn(i64) -> Option<usize>| -> C64 {
        match (same(at(-2)), same(at(-1)), same(at(1)), same(at(2))) {
            (Some(a2), Some(a1), Some(b1), Some(b2)) => {
                (phi[a2] - 8.0 * phi[a1] + 8.0 * phi[b1] - phi[b2]) / (12.0 * g.h)
            }
            (_, Some(a), Some(b), _) => (phi[b] - phi[a]) / (2.0 * g.h),
            (_, Some(a), None, _) => (phi[c] - phi[a]) / g.h,
            (_, None, Some(b), _) => (phi[b] - phi[c]) / g.h,
            (_, None, None, _) => zero,
        }
    };
    let (ii, jj, nx, ny) = (i as i64, j as i64, g.nx as i64, g.ny as i64);
    let dx = derivative(&|s| {
        let k = ii + s;
        (k >= 0 && k < nx).then(|| g.index(k as usize, j))
    });
    let dy = derivative(&|s| {
        let k = jj + s;
        (k >= 0 && k < ny).then(|| g.index(i, k as usize))
    });
    [-dx, -dy]
}

/// Force and torque on particle `k` by eq. S1.
pub fn maxwell_load(
    g: &Grid,
    phi: &[C64],
    medium: &[u32],
    particles: &[Circle],
    k: usize,
    window: &StressWindow,
) -> DepLoad {
    let me = particles[k];
    let cap = window.cap * me.radius;
    let (l0, l1) = (window.lambda_in, window.lambda_out);
    // Outside d_k > l1/(1-l1) cap the weight is 0.
    let reach = me.radius + l1 / (1.0 - l1) * cap + g.h;
    let (i0, j0) = g.cell_of(me.center - Vector2::new(reach, reach));
    let (i1, j1) = g.cell_of(me.center + Vector2::new(reach, reach));
    let (mut fx, mut fy, mut torque) = (0.0, 0.0, 0.0);
    const P: i32 = 4;
    for j in j0..=j1 {
        for i in i0..=i1 {
            let c = g.index(i, j);
            if medium[c] != 0 {
                continue;
            }
            let x = g.cell_center(i, j);
            let rel = x - me.center;
            let r = rel.norm();
            let dk = r - me.radius;
            if dk <= 0.0 {
                continue;
            }
            let grad_dk = rel / r;
            // Smooth minimum D of the other distances (eq. S1 text): D^-P = sum d^-P.
            let mut sum = cap.powi(-P);
            let mut grad_sum = Vector2::zeros(); // sum d^{-P-1} grad d
            let mut add = |d: f64, grad: Vector2<f64>| {
                let d = d.max(1e-300);
                sum += d.powi(-P);
                grad_sum += d.powi(-P - 1) * grad;
            };
            for (m, o) in particles.iter().enumerate() {
                if m == k {
                    continue;
                }
                let ro = x - o.center;
                let n = ro.norm();
                add(n - o.radius, ro / n);
            }
            add(x.x - g.x_min, Vector2::new(1.0, 0.0));
            add(g.x_max() - x.x, Vector2::new(-1.0, 0.0));
            add(x.y - g.y_min, Vector2::new(0.0, 1.0));
            add(g.y_max() - x.y, Vector2::new(0.0, -1.0));
            let dd = sum.powf(-1.0 / P as f64);
            let grad_dd = dd.powi(P + 1) * grad_sum;
            let lambda = dk / (dk + dd);
            if lambda <= l0 || lambda >= l1 {
                continue;
            }
            let grad_lambda = (dd * grad_dk - dk * grad_dd) / ((dk + dd) * (dk + dd));
            let (_, ds) = smooth_step((lambda - l0) / (l1 - l0));
            // w = 1 - S(s): grad w = -S'(s) grad(lambda) / (l1 - l0).
            let grad_w = -ds / (l1 - l0) * grad_lambda;
            let e = cell_field(g, phi, medium, i, j);
            let (exx, eyy, exy) = (e[0].norm_sqr(), e[1].norm_sqr(), (e[0] * e[1].conj()).re);
            let e2 = exx + eyy;
            // <T> = (1/2) Re[E E*] - (1/4)|E|^2 I.
            let (txx, tyy, txy) = (0.5 * exx - 0.25 * e2, 0.5 * eyy - 0.25 * e2, 0.5 * exy);
            let tw = Vector2::new(
                txx * grad_w.x + txy * grad_w.y,
                txy * grad_w.x + tyy * grad_w.y,
            );
            fx -= tw.x;
            fy -= tw.y;
            torque -= rel.x * tw.y - rel.y * tw.x;
        }
    }
    let area = g.h * g.h;
    DepLoad {
        force: Vector2::new(fx * area, fy * area),
        torque: torque * area,
    }
}
