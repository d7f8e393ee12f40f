//! Point-dipole DEP loads between pairs of cylinders (the `"dipole"` fidelity level).
//!
//! Nondimensional: lengths in `a`, forces in `eps_f E_ref^2 a`, torques in `eps_f E_ref^2 a^2`,
//! applied field of unit peak amplitude along y. A cylinder of radius `a_i` and CM factor `K_i` in
//! a uniform field `E0` carries the line-dipole moment `p_i = 2 pi eps_f K_i a_i^2 E0` (its outside
//! potential is `-E0 (r - K a^2 / r) cos(theta)`); its field is
//! `E_i(r) = K_i a_i^2 E0 (2 (y.r^) r^ - y^) / r^2`.
//!
//! * Force on `j` from `i`, the time average `(1/2) Re[(p_j . grad) E_i*]`, with `r^ = (s_x, s_y)`
//!   the unit vector from `i` to `j`, `d` the centre distance, `C = 2 pi a_i^2 a_j^2 Re(K_i K_j*) / d^3`:
//!   `F_j = -C (s_x (3 s_y^2 - s_x^2), s_y (s_y^2 - 3 s_x^2))`,
//!   which is the 2D point-dipole law `F_r = -C cos 2 theta`, `F_theta = -C sin 2 theta`
//!   (issue 2, item 2; `shared/reference/two-cylinder-dep.md`) written in Cartesian components, so
//!   that it does not depend on the sense in which theta is counted.
//! * Torque on `j`, `(1/2) Re[p_j x E_loc*]` with `p_j = 2 pi K_j a_j^2 E_loc` in the local field
//!   `E_loc = E0 y^ + E_i(x_j)`, to first order in the neighbour's field:
//!   `T_j = -2 pi a_i^2 a_j^2 Im(K_i) Im(K_j) (2 s_x s_y) / d^2`.
//!   It vanishes for real K (the induced dipole is then parallel to the local field), as the
//!   reference tables state.

use crate::geometry::Circle;
use nalgebra::{Complex, Vector3};
use std::f64::consts::PI;

/// Adds the pairwise point-dipole DEP force and torque on every particle to `out`
/// (`(Fx, Fy, T)` per particle), for unit applied peak field along y.
pub fn add_pair_loads(circles: &[Circle], cm: &[Complex<f64>], out: &mut [Vector3<f64>]) {
    let n = circles.len();
    for i in 0..n {
        for j in (i + 1)..n {
            let r = circles[j].center - circles[i].center;
            let d2 = r.norm_squared();
            let d = d2.sqrt();
            if d == 0.0 {
                continue;
            }
            let (sx, sy) = (r.x / d, r.y / d);
            let (ai, aj) = (circles[i].radius, circles[j].radius);
            let a2a2 = ai * ai * aj * aj;
            let c = 2.0 * PI * a2a2 * (cm[i] * cm[j].conj()).re / (d2 * d);
            let fx = -c * sx * (3.0 * sy * sy - sx * sx);
            let fy = -c * sy * (sy * sy - 3.0 * sx * sx);
            // Force on j; action = reaction for the pair.
            out[j][0] += fx;
            out[j][1] += fy;
            out[i][0] -= fx;
            out[i][1] -= fy;
            // Torque: symmetric in i, j (s_x s_y is even under r^ -> -r^).
            let t = -2.0 * PI * a2a2 * cm[i].im * cm[j].im * 2.0 * sx * sy / d2;
            out[i][2] += t;
            out[j][2] += t;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;

    /// The polar form of issue 2 item 2: F_r = -C cos 2 theta, F_theta = -C sin 2 theta, with
    /// r^ = (sin t, cos t) and theta^ = (cos t, -sin t) for the angle t from the field axis y.
    #[test]
    fn matches_polar_point_dipole_law() {
        let k1 = Complex::new(0.5, -0.1);
        let k2 = Complex::new(-0.4, 0.2);
        let d = 8.0;
        for deg in [0.0f64, 20.0, 45.0, 70.0, 90.0, 135.0, 200.0] {
            let t = deg.to_radians();
            let rhat = Vector2::new(t.sin(), t.cos());
            let that = Vector2::new(t.cos(), -t.sin());
            let c0 = Vector2::new(0.3, -0.2);
            let c = [Circle::new(c0, 1.0), Circle::new(c0 + d * rhat, 1.0)];
            let mut out = [Vector3::zeros(); 2];
            add_pair_loads(&c, &[k1, k2], &mut out);
            let cc = 2.0 * PI * (k1 * k2.conj()).re / d.powi(3);
            let f2 = Vector2::new(out[1][0], out[1][1]);
            assert!(
                (f2.dot(&rhat) + cc * (2.0 * t).cos()).abs() < 1e-15,
                "{deg}"
            );
            assert!(
                (f2.dot(&that) + cc * (2.0 * t).sin()).abs() < 1e-15,
                "{deg}"
            );
            assert!((out[0][0] + out[1][0]).abs() < 1e-16);
        }
    }

    #[test]
    fn real_k_has_no_torque_and_like_pairs_attract_along_the_field() {
        let c = [
            Circle::new(Vector2::new(0.0, -1.5), 1.0),
            Circle::new(Vector2::new(0.0, 1.5), 1.0),
        ];
        let mut out = [Vector3::zeros(); 2];
        let k = Complex::new(0.5, 0.0);
        add_pair_loads(&c, &[k, k], &mut out);
        assert_eq!(out[0][2], 0.0);
        assert!(out[1][1] < 0.0 && out[0][1] > 0.0);
        // Against the reference's point-dipole value at d = 3: F_r = -2 pi 0.25 / 27.
        assert!((out[1][1] + 2.0 * PI * 0.25 / 27.0).abs() < 1e-15);
    }
}
