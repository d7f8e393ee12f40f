//! Exact multiple-scattering (multipole) solution for circular cylinders in an unbounded fluid
//! and a uniform applied field: an independent reference for the finite-volume solver
//! (docs/electric.md, "Verification").
//!
//! With `zeta_k = z - z_k` (complex coordinate about centre `k`), the potential outside all
//! cylinders is
//!
//! ```text
//! phi~ = -E.x + sum_k sum_{n>=1} [ alpha_kn zeta_k^-n + beta_kn conj(zeta_k)^-n ]     (eq. P1)
//! ```
//!
//! (both families are harmonic; `phi~` is complex-valued, so they are independent). A regular
//! incident field `c_n zeta^n + d_n conj(zeta)^n` at a cylinder of radius `a` and CM factor `K`
//! scatters into `-K a^2n (c_n conj(zeta)^-n + d_n zeta^-n)`, which satisfies `[phi~] = 0` and
//! `[eps~ dphi~/dr] = 0` term by term. The incident field at `j` is the applied field plus the
//! re-expansion of every other cylinder's scattered field,
//! `(zeta_j + D)^-n = sum_m (-1)^m C(n+m-1, m) D^(-n-m) zeta_j^m`, `D = z_j - z_k`. The truncated
//! system is solved directly (dense LU); forces come from the Maxwell stress integrated by the
//! (spectrally accurate) trapezoidal rule on a circle around each cylinder.

use super::assembly::C64;
use super::stress::DepLoad;
use crate::error::{Error, Result};
use crate::geometry::Circle;
use nalgebra::{DMatrix, DVector, Vector2};

/// The solved multipole expansion of a set of cylinders in a uniform applied field.
#[derive(Debug, Clone)]
pub struct MultipoleSolution {
    particles: Vec<Circle>,
    field: Vector2<f64>,
    order: usize,
    /// `alpha_kn a_k^-n` and `beta_kn a_k^-n`, index `k * order + (n - 1)`.
    alpha: Vec<C64>,
    beta: Vec<C64>,
}

fn binomial(n: usize, k: usize) -> f64 {
    let mut c = 1.0;
    for i in 0..k {
        c = c * (n - i) as f64 / (i + 1) as f64;
    }
    c
}

fn cpow(z: C64, n: i32) -> C64 {
    z.powi(n)
}

impl MultipoleSolution {
    /// Solves for `particles` with CM factors `cm` in the applied uniform field `field`
    /// (`E = field` far away, `phi~ -> -field.x`), keeping `order` multipoles per cylinder.
    pub fn solve(
        particles: &[Circle],
        cm: &[C64],
        field: Vector2<f64>,
        order: usize,
    ) -> Result<Self> {
        if particles.len() != cm.len() || order == 0 {
            return Err(Error::State(
                "multipole: one CM factor per particle and order >= 1 are required".into(),
            ));
        }
        let (np, m) = (particles.len(), order);
        let size = 2 * np * m;
        // Unknowns: scaled alpha (first np*m), scaled beta (next np*m).
        let mut mat = DMatrix::<C64>::identity(size, size);
        let mut rhs = DVector::<C64>::zeros(size);
        let zc = |c: &Circle| C64::new(c.center.x, c.center.y);
        // Applied field: phi0 = -Ex x - Ey y = c1 zeta + d1 conj(zeta) + const.
        let c1 = C64::new(-0.5 * field.x, 0.5 * field.y);
        let d1 = C64::new(-0.5 * field.x, -0.5 * field.y);
        for j in 0..np {
            let (aj, kj) = (particles[j].radius, cm[j]);
            // beta_j1 = -K a^2 c_1 (scaled by a^-1: -K a c_1); alpha_j1 likewise with d_1.
            rhs[np * m + j * m] = -kj * aj * c1;
            rhs[j * m] = -kj * aj * d1;
            for k in 0..np {
                if k == j {
                    continue;
                }
                let ak = particles[k].radius;
                let dz = zc(&particles[j]) - zc(&particles[k]);
                for mm in 1..=m {
                    for n in 1..=m {
                        // c_jm (scaled by a_j^m) gets A_kn a_k^n (-1)^m C(n+m-1,m) D^(-n-m) a_j^m.
                        let coef = binomial(n + mm - 1, mm)
                            * if mm % 2 == 0 { 1.0 } else { -1.0 }
                            * aj.powi(mm as i32)
                            * ak.powi(n as i32);
                        let t = coef * cpow(dz, -((n + mm) as i32));
                        let tb = coef * cpow(dz.conj(), -((n + mm) as i32));
                        // B_jm = -K_j c~_jm  ->  B_jm + K_j sum t A_kn = ...
                        mat[(np * m + j * m + mm - 1, k * m + n - 1)] += kj * t;
                        // A_jm = -K_j d~_jm, d~ from conj family of k.
                        mat[(j * m + mm - 1, np * m + k * m + n - 1)] += kj * tb;
                    }
                }
            }
        }
        let sol = mat
            .lu()
            .solve(&rhs)
            .ok_or_else(|| Error::Solver("multipole system is singular".into()))?;
        Ok(MultipoleSolution {
            particles: particles.to_vec(),
            field,
            order,
            alpha: sol.as_slice()[..np * m].to_vec(),
            beta: sol.as_slice()[np * m..].to_vec(),
        })
    }

    /// Potential at a point outside every cylinder (eq. P1).
    pub fn potential(&self, p: Vector2<f64>) -> C64 {
        let mut v = C64::new(-self.field.dot(&p), 0.0);
        for (k, c) in self.particles.iter().enumerate() {
            let zeta = C64::new(p.x - c.center.x, p.y - c.center.y) / c.radius;
            let (inv, invb) = (C64::new(1.0, 0.0) / zeta, C64::new(1.0, 0.0) / zeta.conj());
            let (mut zn, mut zbn) = (inv, invb);
            for n in 0..self.order {
                v += self.alpha[k * self.order + n] * zn + self.beta[k * self.order + n] * zbn;
                zn *= inv;
                zbn *= invb;
            }
        }
        v
    }

    /// `E = -grad phi~` at a point outside every cylinder.
    pub fn field(&self, p: Vector2<f64>) -> [C64; 2] {
        // d/dx f(zeta) = f', d/dy f(zeta) = i f'; d/dx g(conj zeta) = g', d/dy = -i g'.
        let (mut fz, mut gz) = (C64::new(0.0, 0.0), C64::new(0.0, 0.0));
        for (k, c) in self.particles.iter().enumerate() {
            let zeta = C64::new(p.x - c.center.x, p.y - c.center.y) / c.radius;
            let (inv, invb) = (C64::new(1.0, 0.0) / zeta, C64::new(1.0, 0.0) / zeta.conj());
            let (mut zn, mut zbn) = (inv * inv, invb * invb);
            for n in 0..self.order {
                let nn = (n + 1) as f64;
                fz -= nn * self.alpha[k * self.order + n] * zn / c.radius;
                gz -= nn * self.beta[k * self.order + n] * zbn / c.radius;
                zn *= inv;
                zbn *= invb;
            }
        }
        let i = C64::new(0.0, 1.0);
        let dx = fz + gz;
        let dy = i * fz - i * gz;
        [
            C64::new(self.field.x, 0.0) - dx,
            C64::new(self.field.y, 0.0) - dy,
        ]
    }

    /// DEP force and torque on cylinder `k` (units `eps_f E0^2 a`, `eps_f E0^2 a^2` for a unit
    /// applied field), trapezoidal rule with `points` nodes on the circle of radius
    /// `radius_factor * a_k` (which must enclose no other cylinder).
    pub fn load(&self, k: usize, radius_factor: f64, points: usize) -> DepLoad {
        let c = self.particles[k];
        let r = radius_factor * c.radius;
        let (mut f, mut t) = (Vector2::zeros(), 0.0);
        for q in 0..points {
            let th = 2.0 * std::f64::consts::PI * q as f64 / points as f64;
            let n = Vector2::new(th.cos(), th.sin());
            let e = self.field(c.center + r * n);
            let (exx, eyy, exy) = (e[0].norm_sqr(), e[1].norm_sqr(), (e[0] * e[1].conj()).re);
            let e2 = exx + eyy;
            let tn = Vector2::new(
                (0.5 * exx - 0.25 * e2) * n.x + 0.5 * exy * n.y,
                0.5 * exy * n.x + (0.5 * eyy - 0.25 * e2) * n.y,
            );
            f += tn;
            t += r * (n.x * tn.y - n.y * tn.x);
        }
        let dl = 2.0 * std::f64::consts::PI * r / points as f64;
        DepLoad {
            force: f * dl,
            torque: t * dl,
        }
    }

    /// Loads on every cylinder on the contour halfway across its smallest gap.
    pub fn loads(&self) -> Vec<DepLoad> {
        (0..self.particles.len())
            .map(|k| {
                let c = &self.particles[k];
                let gap = self
                    .particles
                    .iter()
                    .enumerate()
                    .filter(|(m, _)| *m != k)
                    .map(|(_, o)| c.gap(o))
                    .fold(c.radius, f64::min);
                self.load(k, 1.0 + 0.5 * gap / c.radius, 4096)
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `shared/reference/two-cylinder-dep.md` (exact multipole, unbounded): K1 = K2 = 0.5,
    /// d = 2.5, theta = 45: F_r = -0.028126, F_theta = -0.101944 on particle 2;
    /// K1 = 0.5, K2 = -0.5, d = 3, theta = 0: F_r = +0.057127.
    #[test]
    fn reproduces_reference_pair_forces() {
        let cases = [
            (0.5, 0.5, 2.5, 45.0, -0.028126, -0.101944),
            (0.5, -0.5, 3.0, 0.0, 0.057127, 0.0),
            (-0.5, -0.5, 4.0, 45.0, 0.001867, -0.024575),
        ];
        for (k1, k2, d, deg, fr, ft) in cases {
            let th = f64::to_radians(deg);
            // Field along y; r_hat = (sin th, cos th), theta_hat = (cos th, -sin th).
            let rh = Vector2::new(th.sin(), th.cos());
            let thh = Vector2::new(th.cos(), -th.sin());
            let p = [
                Circle::new(-0.5 * d * rh, 1.0),
                Circle::new(0.5 * d * rh, 1.0),
            ];
            let s = MultipoleSolution::solve(
                &p,
                &[C64::new(k1, 0.0), C64::new(k2, 0.0)],
                Vector2::new(0.0, 1.0),
                60,
            )
            .unwrap();
            let l = s.loads();
            assert!((l[1].force.dot(&rh) - fr).abs() < 2e-6, "{:?}", l[1]);
            assert!((l[1].force.dot(&thh) - ft).abs() < 2e-6, "{:?}", l[1]);
            assert!((l[0].force + l[1].force).norm() < 1e-9);
        }
    }

    #[test]
    fn single_cylinder_is_the_textbook_solution() {
        let k = C64::new(0.3, -0.2);
        let s = MultipoleSolution::solve(
            &[Circle::new(Vector2::zeros(), 1.0)],
            &[k],
            Vector2::new(1.0, 0.0),
            4,
        )
        .unwrap();
        // phi = -(r - K a^2/r) cos(theta).
        let p = Vector2::new(1.3, 0.7);
        let r = p.norm();
        let exact: C64 = -(C64::new(r, 0.0) - k / r) * (p.x / r);
        assert!((s.potential(p) - exact).norm() < 1e-14);
    }
}
