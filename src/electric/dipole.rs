//! Point-dipole model of the DEP pair forces, the "dipole" fidelity of the dynamics
//! (docs/electric.md, "Point-dipole model").
//!
//! A cylinder of radius `a` and CM factor `K` in a uniform field `E0` scatters
//! `phi~_s = K a^2 E0 cos(theta) / r`, the potential `p cos(theta) / (2 pi eps_f r)` of a line
//! dipole of strength (per unit length)
//!
//! ```text
//! p = 2 pi eps_f K a^2 E0                                                        (eq. D1)
//! ```
//!
//! The field of dipole 1 at distance `d`, `E1 = (2 (p1.r) r - p1)/(2 pi eps_f d^2)`, acts on
//! dipole 2 with the time-averaged force `F2 = (1/2) Re[(p2 . grad) E1*]`, which gives
//!
//! ```text
//! F2 = -(2 pi eps_f a1^2 a2^2 E0^2 Re(K1 K2*) / d^3) (cos 2theta r_hat + sin 2theta theta_hat)
//!    = -(2 pi eps_f a1^2 a2^2 E0^2 Re(K1 K2*) / d^3) (cos 3theta e_hat + sin 3theta v_hat)  (eq. D2)
//! ```
//!
//! with `r_hat` the unit vector from 1 to 2, `theta` its angle from the field direction `e_hat`
//! (towards `v_hat`, `v_hat` perpendicular to `e_hat`), `theta_hat` the direction of increasing
//! `theta`. `F1 = -F2`; point dipoles in a uniform field feel no torque (to this order the
//! dipoles stay parallel to the field). The force on each particle is summed over all others.
//! In nondimensional units `eps_f = E0 = 1` and forces are in `eps_f E0^2 a`.

use super::assembly::C64;
use super::stress::DepLoad;
use crate::geometry::Circle;
use nalgebra::Vector2;

/// Point-dipole force on particle 2 from particle 1 (eq. D2), nondimensional, unit amplitude,
/// field along `field_direction` (its sign does not matter).
pub fn pair_force(
    first: &Circle,
    cm_first: C64,
    second: &Circle,
    cm_second: C64,
    field_direction: Vector2<f64>,
) -> Vector2<f64> {
    let e = field_direction.normalize();
    let v = Vector2::new(e.y, -e.x);
    let r = second.center - first.center;
    let d = r.norm();
    let theta = r.dot(&v).atan2(r.dot(&e));
    let strength = 2.0
        * std::f64::consts::PI
        * (first.radius * first.radius)
        * (second.radius * second.radius)
        * (cm_first * cm_second.conj()).re
        / (d * d * d);
    -strength * ((3.0 * theta).cos() * e + (3.0 * theta).sin() * v)
}

/// Point-dipole loads on every particle from all the others (torques zero).
pub fn dipole_loads(
    particles: &[Circle],
    cm: &[C64],
    field_direction: Vector2<f64>,
    out: &mut [DepLoad],
) {
    for o in out.iter_mut() {
        *o = DepLoad::default();
    }
    for i in 0..particles.len() {
        for j in (i + 1)..particles.len() {
            let f = pair_force(&particles[i], cm[i], &particles[j], cm[j], field_direction);
            out[j].force += f;
            out[i].force -= f;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The point-dipole limit quoted in `shared/reference/two-cylinder-dep.md`:
    /// `F_r = -2 pi Re(K1 K2*) (a/d)^3 cos 2theta`, `F_theta = -2 pi Re(K1 K2*) (a/d)^3 sin 2theta`.
    #[test]
    fn matches_the_polar_form() {
        let (k1, k2) = (C64::new(0.5, -0.2), C64::new(-0.4, 0.3));
        for deg in [0.0f64, 20.0, 45.0, 90.0, 135.0, 200.0, 300.0] {
            let th = deg.to_radians();
            // Field along y, theta measured from +y towards +x.
            let rh = Vector2::new(th.sin(), th.cos());
            let thh = Vector2::new(th.cos(), -th.sin());
            let (a1, a2, d) = (1.0, 1.7, 9.0);
            let p1 = Circle::new(Vector2::new(0.3, -0.2), a1);
            let p2 = Circle::new(p1.center + d * rh, a2);
            let f = pair_force(&p1, k1, &p2, k2, Vector2::new(0.0, -1.0));
            let c =
                -2.0 * std::f64::consts::PI * (k1 * k2.conj()).re * a1 * a1 * a2 * a2 / d.powi(3);
            assert!((f.dot(&rh) - c * (2.0 * th).cos()).abs() < 1e-15, "{deg}");
            assert!((f.dot(&thh) - c * (2.0 * th).sin()).abs() < 1e-15, "{deg}");
        }
    }

    #[test]
    fn newton_third_law_and_superposition() {
        let p = [
            Circle::new(Vector2::new(0.0, 0.0), 1.0),
            Circle::new(Vector2::new(5.0, 3.0), 1.2),
            Circle::new(Vector2::new(-4.0, 6.0), 0.8),
        ];
        let k = [C64::new(0.5, 0.0), C64::new(-0.3, -0.1), C64::new(0.8, 0.2)];
        let mut out = [DepLoad::default(); 3];
        dipole_loads(&p, &k, Vector2::new(0.0, 1.0), &mut out);
        let total = out.iter().fold(Vector2::zeros(), |s, l| s + l.force);
        assert!(total.norm() < 1e-15);
        let f01 = pair_force(&p[0], k[0], &p[1], k[1], Vector2::new(0.0, 1.0));
        let f21 = pair_force(&p[2], k[2], &p[1], k[1], Vector2::new(0.0, 1.0));
        assert!((out[1].force - f01 - f21).norm() < 1e-15);
    }
}
