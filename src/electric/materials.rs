//! Complex permittivities and the Clausius–Mossotti factor of a cylinder.
//!
//! Phasor convention `phi(x, t) = Re[phi~(x) e^{i omega t}]`, so a lossy medium has
//! `eps~ = eps0 eps_r - i sigma / omega` and `Im K < 0` for the default materials.

use crate::config::VACUUM_PERMITTIVITY;
use nalgebra::Complex;

/// Complex permittivity `eps0 eps_r - i sigma / omega` (F/m) at frequency `frequency` (Hz).
pub fn complex_permittivity(
    relative_permittivity: f64,
    conductivity: f64,
    frequency: f64,
) -> Complex<f64> {
    let omega = 2.0 * std::f64::consts::PI * frequency;
    Complex::new(
        VACUUM_PERMITTIVITY * relative_permittivity,
        -conductivity / omega,
    )
}

/// Clausius–Mossotti factor of a circular cylinder (2D): `K = (eps~p - eps~f) / (eps~p + eps~f)`.
pub fn clausius_mossotti(particle: Complex<f64>, fluid: Complex<f64>) -> Complex<f64> {
    (particle - fluid) / (particle + fluid)
}

/// A dielectric with losses: relative permittivity and conductivity (S/m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Material {
    /// Relative permittivity (-).
    pub relative_permittivity: f64,
    /// Conductivity (S/m).
    pub conductivity: f64,
}

impl Material {
    /// Complex permittivity at `frequency` (Hz).
    pub fn permittivity(&self, frequency: f64) -> Complex<f64> {
        complex_permittivity(self.relative_permittivity, self.conductivity, frequency)
    }

    /// CM factor of a cylinder of this material in `fluid` at `frequency` (Hz).
    pub fn cm_factor(&self, fluid: &Material, frequency: f64) -> Complex<f64> {
        clausius_mossotti(self.permittivity(frequency), fluid.permittivity(frequency))
    }

    /// Frequency (Hz) where `Re K` of a cylinder of this material in `fluid` changes sign,
    /// `omega_c = sqrt[(sigma_f^2 - sigma_p^2) / (eps_p^2 - eps_f^2)]`, if there is one.
    ///
    /// ```
    /// use acdep::electric::materials::Material;
    /// let water = Material { relative_permittivity: 78.0, conductivity: 1e-3 };
    /// let a = Material { relative_permittivity: 2.55, conductivity: 1e-2 };
    /// let f_c = a.crossover_frequency(&water).unwrap();
    /// assert!((f_c / 2.294e6 - 1.0).abs() < 1e-3);
    /// assert!(a.cm_factor(&water, 0.99 * f_c).re > 0.0 && a.cm_factor(&water, 1.01 * f_c).re < 0.0);
    /// ```
    pub fn crossover_frequency(&self, fluid: &Material) -> Option<f64> {
        let (ep, ef) = (
            VACUUM_PERMITTIVITY * self.relative_permittivity,
            VACUUM_PERMITTIVITY * fluid.relative_permittivity,
        );
        let omega2 = (fluid.conductivity.powi(2) - self.conductivity.powi(2)) / (ep * ep - ef * ef);
        (omega2.is_finite() && omega2 > 0.0).then(|| omega2.sqrt() / (2.0 * std::f64::consts::PI))
    }
}

/// `K(f)` at `count` log-spaced frequencies from `f_min` to `f_max` (Hz), for plotting a spectrum.
pub fn cm_sweep(
    particle: &Material,
    fluid: &Material,
    f_min: f64,
    f_max: f64,
    count: usize,
) -> Vec<(f64, Complex<f64>)> {
    let (l0, l1) = (f_min.ln(), f_max.ln());
    (0..count)
        .map(|k| {
            let s = if count > 1 {
                k as f64 / (count - 1) as f64
            } else {
                0.0
            };
            let f = (l0 + s * (l1 - l0)).exp();
            (f, particle.cm_factor(fluid, f))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    const WATER: Material = Material {
        relative_permittivity: 78.0,
        conductivity: 1e-3,
    };
    const A: Material = Material {
        relative_permittivity: 2.55,
        conductivity: 1e-2,
    };
    const B: Material = Material {
        relative_permittivity: 2.55,
        conductivity: 2e-4,
    };

    /// Values of `shared/reference/cm-factor.md` (4 decimals given there).
    #[test]
    fn default_materials_match_reference_table() {
        let cases = [
            (A, 1e3, 0.8182, -0.0007),
            (A, 1e5, 0.8153, -0.0714),
            (A, 1e7, -0.8370, -0.4063),
            (B, 1e3, -0.6667, -0.0010),
            (B, 1e5, -0.6997, -0.0885),
        ];
        for (m, f, re, im) in cases {
            let k = m.cm_factor(&WATER, f);
            assert!(
                (k.re - re).abs() < 6e-5 && (k.im - im).abs() < 6e-5,
                "{f}: {k}"
            );
        }
        assert!(B.crossover_frequency(&WATER).is_none());
        let fc = A.crossover_frequency(&WATER).unwrap();
        assert!((fc - 2.294e6).abs() < 0.6e3, "{fc}");
    }

    #[test]
    fn debye_form_agrees() {
        // K(omega) = (K0 + i omega tau Kinf)/(1 + i omega tau), from eps~ = eps - i sigma/omega.
        let f = 3.3e5;
        let w = 2.0 * std::f64::consts::PI * f;
        let (ep, ef) = (
            VACUUM_PERMITTIVITY * A.relative_permittivity,
            VACUUM_PERMITTIVITY * WATER.relative_permittivity,
        );
        let k0 = (A.conductivity - WATER.conductivity) / (A.conductivity + WATER.conductivity);
        let kinf = (ep - ef) / (ep + ef);
        let tau = (ep + ef) / (A.conductivity + WATER.conductivity);
        let iwt = Complex::new(0.0, w * tau);
        let debye = (k0 + iwt * kinf) / (1.0 + iwt);
        assert!((debye - A.cm_factor(&WATER, f)).norm() < 1e-12);
    }

    #[test]
    fn sweep_is_log_spaced() {
        let s = cm_sweep(&A, &WATER, 1e3, 1e7, 5);
        assert_eq!(s.len(), 5);
        assert!((s[2].0 - 1e5).abs() < 1e-6);
    }
}
