//! Issue 2, item 4: contour independence, mirror symmetry, amplitude scaling and the crossover
//! frequency; plus warm starts, bad input and determinism of the electric solver.

use acdep::electric::materials::Material;
use acdep::electric::{
    case_forces, DepLoad, ElectricBoundary, ElectricSolver, StressWindow, WarmStart,
};
use acdep::geometry::Circle;
use acdep::grid::Grid;
use acdep::{Case, CaseConfig};
use nalgebra::{Complex, Vector2};

type C = Complex<f64>;

fn box_solver(cpr: usize) -> ElectricSolver {
    let n = 20 * cpr;
    ElectricSolver::new(
        Grid::centered(n, n, 20.0, 20.0),
        ElectricBoundary::ElectrodeBox,
    )
}

fn loads(s: &ElectricSolver, p: &[Circle]) -> Vec<DepLoad> {
    let mut out = vec![DepLoad::default(); p.len()];
    s.dep_loads(p, &mut out);
    out
}

/// <T> is divergence-free in the fluid: two disjoint weight windows (the inner and the outer
/// part of the gap, i.e. two different families of contours) give the same force and torque to
/// the discretisation error (2% of |F| at 16 cpr, measured ~0.3%).
#[test]
fn force_does_not_depend_on_the_contour() {
    let mut s = box_solver(16);
    let p = [
        Circle::new(Vector2::new(-1.3, -0.9), 1.0),
        Circle::new(Vector2::new(1.2, 0.8), 1.0),
    ];
    let k = [C::new(0.7, -0.3), C::new(-0.4, -0.2)];
    let r: Vec<C> = k.iter().map(|&k| (1.0 + k) / (1.0 - k)).collect();
    s.solve(&p, &r, 1e-10, 200).unwrap();
    s.set_stress_window(StressWindow {
        lambda_in: 0.1,
        lambda_out: 0.45,
        cap: 1.5,
    });
    let inner = loads(&s, &p);
    s.set_stress_window(StressWindow {
        lambda_in: 0.55,
        lambda_out: 0.9,
        cap: 3.0,
    });
    let outer = loads(&s, &p);
    for (a, b) in inner.iter().zip(&outer) {
        let scale = a.force.norm();
        println!(
            "inner {a:?} outer {b:?}: {:.3}%",
            100.0 * (a.force - b.force).norm() / scale
        );
        assert!((a.force - b.force).norm() < 0.02 * scale);
        assert!((a.torque - b.torque).abs() < 0.02 * scale);
    }
}

/// Mirroring the configuration in x = 0 mirrors the forces (Fx -> -Fx) and reverses torques;
/// mirroring in y = 0 (the electrodes swap, the field reverses: forces are quadratic) mirrors
/// Fy. The grid is symmetric, so this holds to the solver tolerance.
#[test]
fn mirror_cases_give_mirror_forces() {
    let mut s = box_solver(8);
    let base = [
        Circle::new(Vector2::new(-1.7, -0.6), 1.0),
        Circle::new(Vector2::new(0.9, 1.1), 1.2),
    ];
    let r = [C::new(3.0, -1.0), C::new(0.4, -0.1)];
    s.solve(&base, &r, 1e-12, 300).unwrap();
    let f = loads(&s, &base);
    for (sx, sy) in [(-1.0, 1.0), (1.0, -1.0)] {
        let m: Vec<Circle> = base
            .iter()
            .map(|c| Circle::new(Vector2::new(sx * c.center.x, sy * c.center.y), c.radius))
            .collect();
        s.solve(&m, &r, 1e-12, 300).unwrap();
        let g = loads(&s, &m);
        for (a, b) in f.iter().zip(&g) {
            assert!((a.force.x - sx * b.force.x).abs() < 1e-8, "{a:?} {b:?}");
            assert!((a.force.y - sy * b.force.y).abs() < 1e-8, "{a:?} {b:?}");
            assert!((a.torque + b.torque).abs() < 1e-8, "{a:?} {b:?}");
        }
    }
}

fn default_with(edit: impl Fn(&mut CaseConfig)) -> Case {
    let mut c = CaseConfig::default_case();
    c.domain.cells_per_radius = Some(8.0);
    edit(&mut c);
    Case::new(c).unwrap()
}

/// Forces scale with E0^2 (the SI conversion of `case_forces`).
#[test]
fn force_scales_with_amplitude_squared() {
    let one = case_forces(&default_with(|_| {})).unwrap();
    let two = case_forces(&default_with(|c| c.field.amplitude *= 3.0)).unwrap();
    for (a, b) in one.particles.iter().zip(&two.particles) {
        assert!(
            (b.force - 9.0 * a.force).norm() < 1e-6 * b.force.norm(),
            "{a:?} {b:?}"
        );
        assert!((b.torque - 9.0 * a.torque).abs() <= 1e-6 * b.torque.abs() + 1e-30);
    }
    let zero = case_forces(&default_with(|c| c.field.amplitude = 0.0)).unwrap();
    assert!(zero
        .particles
        .iter()
        .all(|p| p.force.norm() == 0.0 && p.torque == 0.0));
}

/// Crossover: particle A (2.55, 1e-2 S/m in water 78, 1e-3 S/m) has
/// f_c = sqrt[(sigma_f^2 - sigma_p^2)/(eps_p^2 - eps_f^2)]/(2 pi) = 2.294 MHz
/// (shared/reference/cm-factor.md). Paired with a non-dispersive partner (eps_r 156, 2e-3 S/m:
/// eps~ ratio 2 at every frequency, K = 1/3 real), the pair's dipolar interaction goes with
/// Re(K_A K*) = Re K_A / 3. The default pair sits at 45 degrees to the field, where the dipolar
/// force is all along theta_hat (F_theta = -2 pi Re(K1 K2*) (a/d)^3 sin 2theta): the DNS force
/// component along theta_hat changes sign across f_c; checked at 0.9 f_c and 1.1 f_c.
#[test]
fn pair_force_changes_sign_at_the_crossover_frequency() {
    let water = Material {
        relative_permittivity: 78.0,
        conductivity: 1e-3,
    };
    let a = Material {
        relative_permittivity: 2.55,
        conductivity: 1e-2,
    };
    let fc = a.crossover_frequency(&water).unwrap();
    assert!((fc / 2.294e6 - 1.0).abs() < 5e-4, "{fc}");
    let along = |f: f64| {
        let case = default_with(|c| {
            c.field.frequency = f;
            c.particles[1].relative_permittivity = 156.0;
            c.particles[1].conductivity = 2e-3;
        });
        let r = case_forces(&case).unwrap();
        let k_partner = r.particles[1].cm_factor;
        assert!((k_partner - C::new(1.0 / 3.0, 0.0)).norm() < 1e-12);
        let p = &case.config().particles;
        let line = Vector2::new(p[1].x - p[0].x, p[1].y - p[0].y).normalize();
        // Field along y, theta from +y towards +x: theta_hat = (cos theta, -sin theta).
        let theta_hat = Vector2::new(line.y, -line.x);
        (
            r.particles[1].force.dot(&theta_hat),
            r.particles[0].cm_factor.re,
        )
    };
    let (below, k_below) = along(0.9 * fc);
    let (above, k_above) = along(1.1 * fc);
    println!("f_c = {fc:.4e} Hz: F_theta(0.9 f_c) = {below:.3e} (Re K_A {k_below:.3}), F_theta(1.1 f_c) = {above:.3e} (Re K_A {k_above:.3})");
    assert!(k_below > 0.0 && k_above < 0.0);
    assert!(below * above < 0.0, "{below} {above}");
}

/// A warm start after a small move needs fewer iterations than a cold one, and repeated solves
/// are bit-identical (determinism).
#[test]
fn warm_start_and_determinism() {
    let mut s = box_solver(16);
    let p = |dx: f64| {
        [
            Circle::new(Vector2::new(-1.5 + dx, 0.2), 1.0),
            Circle::new(Vector2::new(1.5, -0.2), 1.0),
        ]
    };
    let r = [C::new(3.0, 0.0), C::new(1e4, 0.0)];
    let cold = s.solve(&p(0.0), &r, 1e-8, 300).unwrap();
    let warm = s.solve(&p(0.01), &r, 1e-8, 300).unwrap();
    println!("cold {cold:?}, warm {warm:?}");
    assert!(warm.iterations < cold.iterations);
    let mut t = box_solver(16);
    t.solve(&p(0.0), &r, 1e-8, 300).unwrap();
    t.solve(&p(0.01), &r, 1e-8, 300).unwrap();
    assert!(s.potential() == t.potential());
}

/// A warm start handed to a fresh solver (`warm_start` -> `set_warm_start`, as the dynamics'
/// saved states do) continues bit-identically; malformed ones are rejected.
#[test]
fn a_transplanted_warm_start_continues_bit_identically() {
    let p = |dx: f64| {
        [
            Circle::new(Vector2::new(-1.5 + dx, 0.2), 1.0),
            Circle::new(Vector2::new(1.5, -0.2), 1.0),
        ]
    };
    let r = [C::new(3.0, 0.0), C::new(0.2, -0.5)];
    let mut s = box_solver(8);
    assert!(s.warm_start().is_none());
    s.solve(&p(0.0), &r, 1e-8, 300).unwrap();
    let warm = s.warm_start().unwrap();
    let saved = warm.potential.to_vec();
    let (particles, ratios) = (warm.particles.to_vec(), warm.permittivity_ratio.to_vec());
    assert!(
        particles == p(0.0) && ratios == r,
        "the configuration of the last solve"
    );
    fn with<'a>(potential: &'a [C], particles: &'a [Circle], ratios: &'a [C]) -> WarmStart<'a> {
        WarmStart {
            potential,
            particles,
            permittivity_ratio: ratios,
        }
    }
    let mut t = box_solver(8);
    assert!(t
        .set_warm_start(Some(with(&saved[1..], &particles, &ratios)))
        .is_err());
    let mut bad = saved.clone();
    bad[7].im = f64::INFINITY;
    assert!(t
        .set_warm_start(Some(with(&bad, &particles, &ratios)))
        .is_err());
    assert!(t
        .set_warm_start(Some(WarmStart {
            potential: &saved,
            particles: &particles,
            permittivity_ratio: &ratios[1..],
        }))
        .is_err());
    let mut far = particles.clone();
    far[1].center.x = f64::NAN;
    assert!(t
        .set_warm_start(Some(WarmStart {
            potential: &saved,
            particles: &far,
            permittivity_ratio: &ratios,
        }))
        .is_err());
    assert!(
        t.warm_start().is_none(),
        "a rejected warm start leaves the solver cold"
    );
    t.set_warm_start(Some(with(&saved, &particles, &ratios)))
        .unwrap();
    let a = s.solve(&p(0.01), &r, 1e-8, 300).unwrap();
    let b = t.solve(&p(0.01), &r, 1e-8, 300).unwrap();
    assert_eq!(a.iterations, b.iterations);
    assert!(s.potential() == t.potential());
    t.set_warm_start(None).unwrap();
    assert!(t.warm_start().is_none());
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let mut s = box_solver(4);
    let ok = Circle::new(Vector2::new(0.0, 0.0), 1.0);
    let r = [C::new(2.0, 0.0)];
    assert!(s.solve(&[ok], &[], 1e-8, 10).is_err());
    assert!(s.solve(&[ok], &[C::new(-1.0, 0.0)], 1e-8, 10).is_err());
    assert!(s.solve(&[ok], &[C::new(f64::NAN, 0.0)], 1e-8, 10).is_err());
    assert!(s
        .solve(&[Circle::new(Vector2::new(9.5, 0.0), 1.0)], &r, 1e-8, 10)
        .is_err());
    assert!(s.solve(&[ok, ok], &[r[0], r[0]], 1e-8, 10).is_err());
    assert!(s.solve(&[ok], &r, 0.0, 10).is_err());
    // Not converged within the iteration cap: a clear solver error.
    let e = s.solve(&[ok], &r, 1e-14, 1).unwrap_err().to_string();
    assert!(e.contains("residual"), "{e}");
}
