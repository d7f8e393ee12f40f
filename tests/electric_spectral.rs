//! The spectral electric solver (`acdep::electric::spectral`, docs/spectral-electric.md) against
//! the reference tables, the exact unbounded multipole solution, the dns solver, its own
//! convergence, the boundary conditions and its exactness properties.
//!
//! Error measures: force error relative to each particle's reference force magnitude; torque
//! error relative to `|F| a` (a = 1). Every tolerance is a regression guard at about twice the
//! measured error, which is quoted beside it.

mod reference;

use acdep::electric::multipole::MultipoleSolution;
use acdep::electric::spectral::{SpectralDomain, SpectralElectric, SpectralOptions};
use acdep::electric::{DepLoad, ElectricBoundary, ElectricSolver};
use acdep::geometry::Circle;
use acdep::grid::Grid;
use nalgebra::{Complex, Vector2};

type C = Complex<f64>;

/// (K, d/a, t in degrees, F1x, F1y) from box-dep-fem.md ([`reference::BOX_FEM`]).
use reference::BOX_FEM;

/// (K1, K2, d/a, theta in degrees, F_r, F_theta on particle 2), copied from
/// `shared/reference/two-cylinder-dep.md` (exact multipole, unbounded, 6 significant digits):
/// r_hat = (sin theta, cos theta) from 1 to 2, theta_hat = (cos theta, -sin theta).
const UNBOUNDED: [(f64, f64, f64, f64, f64, f64); 27] = [
    (0.5, 0.5, 2.5, 0.0, -0.134301, -0.000000),
    (0.5, 0.5, 2.5, 45.0, -0.028126, -0.101944),
    (0.5, 0.5, 2.5, 90.0, 0.078048, 0.000000),
    (0.5, 0.5, 3.0, 0.0, -0.068559, 0.000000),
    (0.5, 0.5, 3.0, 45.0, -0.009311, -0.058476),
    (0.5, 0.5, 3.0, 90.0, 0.049937, 0.000000),
    (0.5, 0.5, 4.0, 0.0, -0.026513, 0.000000),
    (0.5, 0.5, 4.0, 45.0, -0.001867, -0.024575),
    (0.5, 0.5, 4.0, 90.0, 0.022780, 0.000000),
    (-0.5, -0.5, 2.5, 0.0, -0.078048, 0.000000),
    (-0.5, -0.5, 2.5, 45.0, 0.028126, -0.101944),
    (-0.5, -0.5, 2.5, 90.0, 0.134301, 0.000000),
    (-0.5, -0.5, 3.0, 0.0, -0.049937, -0.000000),
    (-0.5, -0.5, 3.0, 45.0, 0.009311, -0.058476),
    (-0.5, -0.5, 3.0, 90.0, 0.068559, 0.000000),
    (-0.5, -0.5, 4.0, 0.0, -0.022780, 0.000000),
    (-0.5, -0.5, 4.0, 45.0, 0.001867, -0.024575),
    (-0.5, -0.5, 4.0, 90.0, 0.026513, 0.000000),
    (0.5, -0.5, 2.5, 0.0, 0.095200, -0.000000),
    (0.5, -0.5, 2.5, 45.0, 0.000000, 0.099161),
    (0.5, -0.5, 2.5, 90.0, -0.095200, 0.000000),
    (0.5, -0.5, 3.0, 0.0, 0.057127, 0.000000),
    (0.5, -0.5, 3.0, 45.0, -0.000000, 0.057882),
    (0.5, -0.5, 3.0, 90.0, -0.057127, 0.000000),
    (0.5, -0.5, 4.0, 0.0, 0.024441, 0.000000),
    (0.5, -0.5, 4.0, 45.0, -0.000000, 0.024512),
    (0.5, -0.5, 4.0, 90.0, -0.024441, 0.000000),
];

fn box_domain(half: f64) -> SpectralDomain {
    SpectralDomain::ElectrodeBox {
        half_width: half,
        half_height: half,
    }
}

/// Centres of the reference pair: c1 = -(d/2)(sin t, cos t), c2 = -c1.
fn pair(d: f64, t_deg: f64) -> [Vector2<f64>; 2] {
    let t = t_deg.to_radians();
    let u = 0.5 * d * Vector2::new(t.sin(), t.cos());
    [-u, u]
}

fn spectral(
    domain: SpectralDomain,
    radii: &[f64],
    centers: &[Vector2<f64>],
    cm: &[C],
    options: SpectralOptions,
) -> Vec<DepLoad> {
    let mut solver = SpectralElectric::new(domain, radii, options).unwrap();
    solver.solve(centers, cm).unwrap();
    let mut loads = vec![DepLoad::default(); radii.len()];
    solver.dep_loads(&mut loads);
    loads
}

/// Largest force error relative to each particle's reference force, and torque error over it.
fn errors(loads: &[DepLoad], reference: &[DepLoad]) -> (f64, f64) {
    let mut worst = (0.0f64, 0.0f64);
    for (l, r) in loads.iter().zip(reference) {
        let scale = r.force.norm();
        worst.0 = worst.0.max((l.force - r.force).norm() / scale);
        worst.1 = worst.1.max((l.torque - r.torque).abs() / scale);
    }
    worst
}

fn cm_of_ratio(e: C) -> C {
    (e - 1.0) / (e + 1.0)
}

/// The configurations beyond the tables (docs/spectral-electric.md, "Beyond the tables").
/// A labelled configuration: radii, centres, CM factors.
type Case = (&'static str, Vec<f64>, Vec<Vector2<f64>>, Vec<C>);

fn beyond_cases() -> Vec<Case> {
    let two = vec![1.0, 1.0];
    vec![
        (
            "complex K pair d=3 t=30",
            two.clone(),
            pair(3.0, 30.0).to_vec(),
            vec![C::new(0.8, -0.4), C::new(-0.5, 0.2)],
        ),
        (
            "K=+0.9 pair d=2.5 t=20",
            two.clone(),
            pair(2.5, 20.0).to_vec(),
            vec![C::new(0.9, 0.0); 2],
        ),
        (
            "K=-0.9 pair d=2.5 t=70",
            two.clone(),
            pair(2.5, 70.0).to_vec(),
            vec![C::new(-0.9, 0.0); 2],
        ),
        (
            "sigma ratio 1e4 pair d=3 t=45",
            two.clone(),
            pair(3.0, 45.0).to_vec(),
            vec![cm_of_ratio(C::new(1e4, 0.0)); 2],
        ),
        (
            "sigma ratio 1e-4 pair d=3 t=45",
            two.clone(),
            pair(3.0, 45.0).to_vec(),
            vec![cm_of_ratio(C::new(1e-4, 0.0)); 2],
        ),
        (
            "1e4 with 1e-4, d=3 t=45",
            two.clone(),
            pair(3.0, 45.0).to_vec(),
            vec![
                cm_of_ratio(C::new(1e4, 0.0)),
                cm_of_ratio(C::new(1e-4, 0.0)),
            ],
        ),
        (
            "three unequal particles, complex K",
            vec![1.0, 1.3, 0.8],
            vec![
                Vector2::new(-2.2, -1.4),
                Vector2::new(0.6, -0.3),
                Vector2::new(0.9, 2.3),
            ],
            vec![C::new(0.6, -0.2), C::new(-0.4, -0.3), C::new(0.85, 0.1)],
        ),
        (
            "gap 0.25a, K=0.5, t=0",
            two.clone(),
            pair(2.25, 0.0).to_vec(),
            vec![C::new(0.5, 0.0); 2],
        ),
        (
            "gap 0.25a, K=-0.4, t=60",
            two.clone(),
            pair(2.25, 60.0).to_vec(),
            vec![C::new(-0.4, 0.0); 2],
        ),
        (
            "gap 0.05a, complex K, t=30",
            two,
            pair(2.05, 30.0).to_vec(),
            vec![C::new(0.7, -0.3), C::new(0.6, 0.2)],
        ),
    ]
}

/// Item 1: all 18 cases of box-dep-fem.md with the default options. Measured: max relative
/// error 2.0e-5 (K = -0.4, d = 4, 90 deg, |F| = 0.016) and max absolute deviation 4.3e-7: the
/// rounding of the table's 6 decimals (up to 5e-7, i.e. 3e-5 of the smallest forces) plus the
/// FEM's own error (< 1e-5). The torques of these real-K cases vanish to 1e-16, F1 + F2 to 1e-16
/// (point-symmetric pairs). (Against the self-converged spectral values the default options are
/// accurate to about 1e-7: `convergence_is_exponential_in_the_order`.)
#[test]
fn box_fem_references_all_18_cases() {
    let mut solver =
        SpectralElectric::new(box_domain(10.0), &[1.0, 1.0], SpectralOptions::default()).unwrap();
    let (mut worst, mut worst_abs): (f64, f64) = (0.0, 0.0);
    let mut loads = [DepLoad::default(); 2];
    for (k, d, t, fx, fy) in BOX_FEM {
        solver.solve(&pair(d, t), &[C::new(k, 0.0); 2]).unwrap();
        solver.dep_loads(&mut loads);
        let reference = Vector2::new(fx, fy);
        let dev = (loads[0].force - reference).norm();
        let err = dev / reference.norm();
        worst_abs = worst_abs.max(dev);
        assert!(dev < 6e-7, "K={k} d={d} t={t}: deviation {dev}");
        println!(
            "K={k:+} d={d} t={t}: F1 = ({:+.7}, {:+.7}) ref ({fx:+.6}, {fy:+.6}) err {err:.2e}, orders {:?}",
            loads[0].force.x,
            loads[0].force.y,
            solver.orders()
        );
        worst = worst.max(err);
        assert!(err < 3e-5, "K={k} d={d} t={t}: error {err}");
        assert!(loads[0].torque.abs() < 1e-12 && loads[1].torque.abs() < 1e-12);
        assert!((loads[0].force + loads[1].force).norm() < 1e-12);
    }
    println!("max error against the FEM: {worst:.2e} relative, {worst_abs:.2e} absolute");
}

/// Item 1: the 27 rows of two-cylinder-dep.md in unbounded mode agree to the table's 6 decimals
/// (measured max deviation 5.0e-7 = the rounding of the 6th decimal).
#[test]
fn unbounded_references_all_27_rows() {
    let mut solver = SpectralElectric::new(
        SpectralDomain::Unbounded,
        &[1.0, 1.0],
        SpectralOptions::default(),
    )
    .unwrap();
    let mut loads = [DepLoad::default(); 2];
    let mut worst: f64 = 0.0;
    for (k1, k2, d, deg, fr, ft) in UNBOUNDED {
        let th = deg.to_radians();
        let (rh, thh) = (
            Vector2::new(th.sin(), th.cos()),
            Vector2::new(th.cos(), -th.sin()),
        );
        solver
            .solve(&pair(d, deg), &[C::new(k1, 0.0), C::new(k2, 0.0)])
            .unwrap();
        solver.dep_loads(&mut loads);
        let dev = (loads[1].force.dot(&rh) - fr)
            .abs()
            .max((loads[1].force.dot(&thh) - ft).abs());
        worst = worst.max(dev);
        assert!(
            dev < 6e-7,
            "K1={k1} K2={k2} d={d} theta={deg}: deviation {dev}"
        );
        // Newton's third law in the unbounded fluid, to rounding.
        assert!((loads[0].force + loads[1].force).norm() < 1e-15);
    }
    println!("max deviation from the 6-decimal table: {worst:.2e}");
}

/// Item 1: the wall effect. The box values approach the unbounded ones as (a/L)^2: measured
/// relative deviation of F1 for K = 0.5, d = 2.5, t = 45 of 1.83e-2 (20a), 4.11e-3 (40a),
/// 1.00e-3 (80a): ratios 4.44 and 4.11 per doubling (tending to 4).
#[test]
fn wall_effect_falls_as_inverse_square_of_the_box() {
    let k = [C::new(0.5, 0.0); 2];
    let p = pair(2.5, 45.0);
    let free = spectral(
        SpectralDomain::Unbounded,
        &[1.0, 1.0],
        &p,
        &k,
        SpectralOptions::default(),
    );
    let mut devs = Vec::new();
    for half in [10.0, 20.0, 40.0] {
        let boxed = spectral(
            box_domain(half),
            &[1.0, 1.0],
            &p,
            &k,
            SpectralOptions::default(),
        );
        let dev = (boxed[0].force - free[0].force).norm() / free[0].force.norm();
        println!("box {}a: deviation from unbounded {dev:.3e}", 2.0 * half);
        devs.push(dev);
    }
    for w in devs.windows(2) {
        let ratio = w[0] / w[1];
        assert!((3.9..4.6).contains(&ratio), "ratio per doubling {ratio}");
    }
}

/// Item 1: the configurations beyond the tables against the exact multipole solution of
/// `multipole.rs` (unbounded, 120 multipoles, trapezoidal Maxwell stress on a contour: an
/// independent computation of the loads). Measured with the default options (tolerance 1e-6):
/// force errors 2.2e-9 (complex pair) to 3.7e-7 (K = +-0.9), torque errors <= 9.4e-9; with
/// tolerance 1e-10: <= 5.2e-12 and 2.7e-13. Asserted: within the tolerance, and below 1e-10 at
/// tolerance 1e-10.
#[test]
fn beyond_the_tables_against_the_exact_multipole_solution() {
    for (label, radii, centers, cm) in beyond_cases() {
        let circles: Vec<Circle> = radii
            .iter()
            .zip(&centers)
            .map(|(&a, &c)| Circle::new(c, a))
            .collect();
        let exact = MultipoleSolution::solve(&circles, &cm, Vector2::new(0.0, -1.0), 120)
            .unwrap()
            .loads();
        for tolerance in [1e-6, 1e-10] {
            let options = SpectralOptions {
                tolerance,
                ..SpectralOptions::default()
            };
            let loads = spectral(SpectralDomain::Unbounded, &radii, &centers, &cm, options);
            let (ef, et) = errors(&loads, &exact);
            println!(
                "{label}, tolerance {tolerance:.0e}: force error {ef:.2e}, torque error {et:.2e}"
            );
            assert!(ef < tolerance && et < tolerance, "{label}: {ef} {et}");
        }
    }
}

/// Item 1: the same configurations in the 20a electrode box against a self-convergence
/// reference (tolerance 1e-13, orders up to 128): the default options are within 3.0e-7 (gap
/// 0.05a, complex K; measured), tolerance 1e-10 within 1e-11.
#[test]
fn beyond_the_tables_in_the_box_self_convergence() {
    for (label, radii, centers, cm) in beyond_cases() {
        let reference = spectral(
            box_domain(10.0),
            &radii,
            &centers,
            &cm,
            SpectralOptions {
                tolerance: 1e-13,
                max_order: 128,
            },
        );
        for tolerance in [1e-6, 1e-10] {
            let options = SpectralOptions {
                tolerance,
                ..SpectralOptions::default()
            };
            let loads = spectral(box_domain(10.0), &radii, &centers, &cm, options);
            let (ef, et) = errors(&loads, &reference);
            println!("{label}, box, tolerance {tolerance:.0e}: force error {ef:.2e}, torque error {et:.2e}");
            assert!(ef < tolerance && et < tolerance, "{label}: {ef} {et}");
        }
    }
}

/// Errors of a pair at `gap` (complex K, 30 deg, 20a box) with every order fixed at `order`,
/// against orders 128.
fn pair_error_at_order(gap: f64, order: usize) -> (f64, f64) {
    let k = [C::new(0.7, -0.3), C::new(0.6, 0.2)];
    let p = pair(2.0 + gap, 30.0);
    let fixed = |max_order: usize| {
        spectral(
            box_domain(10.0),
            &[1.0, 1.0],
            &p,
            &k,
            SpectralOptions {
                tolerance: 1e-14,
                max_order,
            },
        )
    };
    let reference = fixed(128);
    errors(&fixed(order), &reference)
}

/// Item 2: spectral convergence. With `lambda` the bipolar convergence ratio of the pair
/// (eq. S9; 0.382, 0.610, 0.800 for gaps 1, 0.25, 0.05) the load error falls as `lambda^(2M)`:
/// measured factors per order 0.146, 0.36, 0.62 against `lambda^2` = 0.146, 0.372, 0.640
/// (the table of docs/spectral-electric.md). Asserted: the fitted factor within 10 % of
/// `lambda^2` (on orders where the error is above 1e-13).
#[test]
fn convergence_is_exponential_in_the_order() {
    for (gap, m0, m1) in [(1.0, 6, 12), (0.25, 12, 24), (0.05, 24, 48)] {
        let d = 2.0 + gap;
        let c = ((0.5 * d) * (0.5 * d) - 1.0f64).sqrt();
        let lambda = 0.5 * d - c;
        let (e0, t0) = pair_error_at_order(gap, m0);
        let (e1, t1) = pair_error_at_order(gap, m1);
        let rate = (e1 / e0).powf(1.0 / (m1 - m0) as f64);
        let rate_t = (t1 / t0).powf(1.0 / (m1 - m0) as f64);
        println!(
            "gap {gap}: M {m0} -> {m1}: force {e0:.2e} -> {e1:.2e}, torque {t0:.2e} -> {t1:.2e}; factor per order {rate:.3} (torque {rate_t:.3}), lambda^2 {:.3}",
            lambda * lambda
        );
        assert!(
            (rate / (lambda * lambda) - 1.0).abs() < 0.1,
            "gap {gap}: {rate}"
        );
        assert!(
            (rate_t / (lambda * lambda) - 1.0).abs() < 0.1,
            "gap {gap}: {rate_t}"
        );
    }
}

/// Item 2: the truncation rule delivers the tolerance: for gaps 1, 0.25, 0.05 and tolerances
/// 1e-4 .. 1e-12 the load error stays below the tolerance (measured 1.2 to 500 times below)
/// and below the solver's own estimate `truncation_estimate()` times 2.
#[test]
fn truncation_rule_meets_the_tolerance() {
    let k = [C::new(0.7, -0.3), C::new(0.6, 0.2)];
    for gap in [1.0, 0.25, 0.05] {
        let p = pair(2.0 + gap, 30.0);
        let reference = spectral(
            box_domain(10.0),
            &[1.0, 1.0],
            &p,
            &k,
            SpectralOptions {
                tolerance: 1e-14,
                max_order: 128,
            },
        );
        for tolerance in [1e-4, 1e-6, 1e-8, 1e-10, 1e-12] {
            let options = SpectralOptions {
                tolerance,
                max_order: 128,
            };
            let mut solver = SpectralElectric::new(box_domain(10.0), &[1.0, 1.0], options).unwrap();
            solver.solve(&p, &k).unwrap();
            let mut loads = vec![DepLoad::default(); 2];
            solver.dep_loads(&mut loads);
            let (ef, et) = errors(&loads, &reference);
            let estimate = solver.truncation_estimate();
            println!(
                "gap {gap} tolerance {tolerance:.0e}: orders {:?}, estimate {estimate:.1e}, force error {ef:.2e}, torque error {et:.2e}",
                solver.orders()
            );
            assert!(ef < tolerance && et < tolerance);
            assert!(ef < 2.0 * estimate + 1e-14);
        }
    }
}

/// dns loads of a configuration in the 20a electrode box at `cpr` cells per radius.
fn dns(radii: &[f64], centers: &[Vector2<f64>], cm: &[C], cpr: usize) -> Vec<DepLoad> {
    let n = 20 * cpr;
    let mut solver = ElectricSolver::new(
        Grid::centered(n, n, 20.0, 20.0),
        ElectricBoundary::ElectrodeBox,
    );
    let circles: Vec<Circle> = radii
        .iter()
        .zip(centers)
        .map(|(&a, &c)| Circle::new(c, a))
        .collect();
    let ratios: Vec<C> = cm.iter().map(|k| (1.0 + k) / (1.0 - k)).collect();
    solver.solve(&circles, &ratios, 1e-10, 300).unwrap();
    let mut loads = vec![DepLoad::default(); radii.len()];
    solver.dep_loads(&circles, &mut loads);
    loads
}

/// The dns comparison cases: the three worst FEM cases of the dns at 16 cpr
/// (docs/electric.md), the complex pair (torques) and the three unequal particles.
fn dns_cases() -> Vec<Case> {
    let mut v = vec![
        (
            "K=-0.4 d=2.5 t=90",
            vec![1.0, 1.0],
            pair(2.5, 90.0).to_vec(),
            vec![C::new(-0.4, 0.0); 2],
        ),
        (
            "K=-0.4 d=3 t=90",
            vec![1.0, 1.0],
            pair(3.0, 90.0).to_vec(),
            vec![C::new(-0.4, 0.0); 2],
        ),
        (
            "K=-0.4 d=4 t=0",
            vec![1.0, 1.0],
            pair(4.0, 0.0).to_vec(),
            vec![C::new(-0.4, 0.0); 2],
        ),
    ];
    let beyond = beyond_cases();
    v.push(beyond[0].clone());
    v.push(beyond[6].clone());
    v
}

fn check_dns(cpr: usize, force_tol: f64, torque_tol: f64) {
    for (label, radii, centers, cm) in dns_cases() {
        let exact = spectral(
            box_domain(10.0),
            &radii,
            &centers,
            &cm,
            SpectralOptions::default(),
        );
        let d = dns(&radii, &centers, &cm, cpr);
        let (ef, et) = errors(&d, &exact);
        println!("{label}: dns at {cpr} cpr against spectral: force {ef:.3e}, torque {et:.3e}");
        assert!(ef < force_tol && et < torque_tol, "{label}: {ef} {et}");
    }
}

/// Item 3, CI variant: dns at 16 cells per radius against spectral in the 20a box. Measured
/// max 0.347 % force (K = -0.4, d = 2.5, 90 deg: exactly the dns error against the FEM in
/// docs/electric.md) and 0.16 % torque (three particles); asserted: force 0.5 % (the dns error
/// of docs/electric.md is 0.35 % for the FEM cases and up to 0.85 % for three particles in the
/// 12a box), torque 0.4 %.
#[test]
fn agrees_with_dns_at_16_cells_per_radius() {
    check_dns(16, 5e-3, 4e-3);
}

/// Item 3: dns at 32 cells per radius (docs/electric.md: 0.047 % for the FEM cases, 0.27 % for
/// three particles in the 12a box). Measured against spectral: force <= 0.047 % (K = -0.4,
/// d = 2.5, 90 deg), torque <= 0.024 % (complex pair); asserted 0.1 % / 0.1 %.
#[test]
fn agrees_with_dns_at_32_cells_per_radius() {
    check_dns(32, 1e-3, 1e-3);
}

/// A three-particle configuration with complex K, unequal radii and a particle 0.3a from an
/// electrode and one 0.4a from an insulating wall.
fn near_wall_case() -> (Vec<f64>, Vec<Vector2<f64>>, Vec<C>) {
    (
        vec![1.0, 1.3, 0.8],
        vec![
            Vector2::new(-2.0, 8.7),
            Vector2::new(8.3, -1.0),
            Vector2::new(0.5, 0.4),
        ],
        vec![C::new(0.8, -0.3), C::new(-0.6, 0.2), C::new(0.9, -0.1)],
    )
}

/// Item 4: the boundary conditions of eq. S1, in the square 20a box (three particles 0.3a and
/// 0.4a from the walls) and in a wide 30a x 12a and a tall 8a x 24a box (other near sets,
/// eq. S7). On 401 points of each electrode the potential is `+-H/2` to 1.2e-16 .. 9.3e-16
/// (measured, `|phi|` up to 12), on each insulating wall `E_x` vanishes to 1.1e-16 .. 2.8e-16;
/// asserted 1e-12.
#[test]
fn electrode_potential_and_wall_normal_field() {
    let (radii, centers, cm) = near_wall_case();
    // Wide box: particle 0 0.7a from the top electrode, particle 1 0.5a from the right wall;
    // tall box: particle 0 0.6a from the left wall, particle 1 0.5a from the bottom electrode.
    let wide = vec![
        Vector2::new(-3.0, 4.3),
        Vector2::new(13.2, -1.0),
        Vector2::new(2.0, -0.5),
    ];
    let tall = vec![
        Vector2::new(-2.4, 9.0),
        Vector2::new(1.5, -10.2),
        Vector2::new(0.5, 0.4),
    ];
    let boxes = [
        (10.0, 10.0, centers.clone()),
        (15.0, 6.0, wide),
        (4.0, 12.0, tall),
    ];
    for (hw, hh, c) in boxes {
        let domain = SpectralDomain::ElectrodeBox {
            half_width: hw,
            half_height: hh,
        };
        let mut solver = SpectralElectric::new(domain, &radii, SpectralOptions::default()).unwrap();
        solver.solve(&c, &cm).unwrap();
        let (mut potential_error, mut normal_field): (f64, f64) = (0.0, 0.0);
        for i in 0..=400 {
            let u = -1.0 + 0.005 * i as f64;
            potential_error = potential_error
                .max((solver.potential(Vector2::new(u * hw, hh)) - hh).norm())
                .max((solver.potential(Vector2::new(u * hw, -hh)) + hh).norm());
            normal_field = normal_field
                .max(solver.field(Vector2::new(hw, u * hh))[0].norm())
                .max(solver.field(Vector2::new(-hw, u * hh))[0].norm());
        }
        println!(
            "box {}a x {}a, orders {:?}: electrode potential error {potential_error:.2e}, wall normal field {normal_field:.2e}",
            2.0 * hw,
            2.0 * hh,
            solver.orders()
        );
        assert!(potential_error < 1e-12 && normal_field < 1e-12);
    }
}

/// Item 4: continuity on the particle surfaces: `[phi] = 0` and `[eps~ dphi/dn] = 0` at 64
/// points of each circle (just inside / just outside, r = a (1 -+ 1e-13)), relative to the
/// surface values (at least 1). The truncated expansion satisfies both exactly (eq. S2); the
/// measured jumps are the incident modes above `M_j`, which the interior (built from the
/// truncated incident expansion) leaves out and the exterior (all modes of the other particles)
/// keeps. They fall as `lambda^M ~ sqrt(tolerance)`, not as the loads (`lambda^2M`, eq. S9): in
/// this configuration (particles 0.6a from their electrode image, 0.8a from each other) measured
/// [phi] 8.9e-6, 3.9e-9, 3.6e-10 and flux 1.1e-4, 1.0e-7, 1.0e-8 at tolerances 1e-6, 1e-12,
/// 1e-14 (max order 128). Asserted at twice those.
#[test]
fn continuity_of_potential_and_flux_on_the_surfaces() {
    let (radii, centers, cm) = near_wall_case();
    for (tolerance, limit_phi, limit_flux) in [
        (1e-6, 2e-5, 2.2e-4),
        (1e-12, 8e-9, 2e-7),
        (1e-14, 8e-10, 2e-8),
    ] {
        let options = SpectralOptions {
            tolerance,
            max_order: 128,
        };
        let mut solver = SpectralElectric::new(box_domain(10.0), &radii, options).unwrap();
        solver.solve(&centers, &cm).unwrap();
        let (mut jump, mut flux): (f64, f64) = (0.0, 0.0);
        for j in 0..radii.len() {
            let ratio = (1.0 + cm[j]) / (1.0 - cm[j]); // eps~p / eps~f
            for q in 0..64 {
                let th = 2.0 * std::f64::consts::PI * q as f64 / 64.0;
                let n = Vector2::new(th.cos(), th.sin());
                let inner = centers[j] + radii[j] * (1.0 - 1e-13) * n;
                let outer = centers[j] + radii[j] * (1.0 + 1e-13) * n;
                let (pi, po) = (solver.potential(inner), solver.potential(outer));
                let (ei, eo) = (solver.field(inner), solver.field(outer));
                let (ni, no) = (ei[0] * n.x + ei[1] * n.y, eo[0] * n.x + eo[1] * n.y);
                jump = jump.max((pi - po).norm() / po.norm().max(1.0));
                flux = flux.max((ratio * ni - no).norm() / no.norm().max(1.0));
            }
        }
        println!("tolerance {tolerance:.0e}: [phi] {jump:.2e}, [eps dphi/dn] {flux:.2e}");
        assert!(jump < limit_phi && flux < limit_flux, "{jump} {flux}");
    }
}

/// Item 5: a single cylinder in the unbounded fluid is the textbook solution
/// `phi = y (1 - K a^2 / r^2)` outside, `(1 - K) y` inside, with zero force and torque.
/// Measured: potential and field to 4e-16; loads exactly 0.
#[test]
fn single_cylinder_is_the_textbook_solution() {
    let k = C::new(0.3, -0.7);
    let a = 1.7;
    let c = Vector2::new(0.4, -0.9);
    let mut solver =
        SpectralElectric::new(SpectralDomain::Unbounded, &[a], SpectralOptions::default()).unwrap();
    solver.solve(&[c], &[k]).unwrap();
    let mut worst: f64 = 0.0;
    for p in [
        Vector2::new(2.5, 0.3),
        Vector2::new(-1.9, -2.2),
        Vector2::new(0.8, 0.1),
        Vector2::new(-0.3, -1.5),
    ] {
        let r = p - c;
        let r2 = r.norm_squared();
        let y = p.y;
        let (phi, e) = if r2 > a * a {
            // phi = y - K a^2 (y - yc) / r^2 (the potential of the box convention, E0 along -y)
            let phi = C::new(y, 0.0) - k * a * a * r.y / r2;
            // E = -grad phi
            let ex = -k * a * a * 2.0 * r.x * r.y / (r2 * r2);
            let ey = C::new(-1.0, 0.0) + k * a * a * (r2 - 2.0 * r.y * r.y) / (r2 * r2);
            (phi, [ex, ey])
        } else {
            let phi = C::new(c.y, 0.0) + (1.0 - k) * r.y;
            (phi, [C::new(0.0, 0.0), -(1.0 - k)])
        };
        worst = worst
            .max((solver.potential(p) - phi).norm())
            .max((solver.field(p)[0] - e[0]).norm())
            .max((solver.field(p)[1] - e[1]).norm());
    }
    println!("single cylinder: max deviation {worst:.2e}");
    assert!(worst < 1e-14);
    let mut loads = [DepLoad::default()];
    solver.dep_loads(&mut loads);
    assert!(loads[0].force.norm() < 1e-15 && loads[0].torque.abs() < 1e-15);
}

/// Item 5: mirror symmetry. Mirroring a configuration across x = 0 mirrors the forces
/// (`F_x -> -F_x`) and reverses the torques; across y = 0 (which also reverses the applied
/// field, irrelevant for the quadratic loads) `F_y -> -F_y` and the torques reverse. Measured
/// to 3e-17 (rounding); asserted 1e-14 of the force scale.
#[test]
fn mirrored_configurations_give_mirrored_loads() {
    let (radii, centers, cm) = near_wall_case();
    let loads = spectral(
        box_domain(10.0),
        &radii,
        &centers,
        &cm,
        SpectralOptions::default(),
    );
    for (sx, sy) in [(-1.0, 1.0), (1.0, -1.0)] {
        let mirrored: Vec<Vector2<f64>> = centers
            .iter()
            .map(|c| Vector2::new(sx * c.x, sy * c.y))
            .collect();
        let m = spectral(
            box_domain(10.0),
            &radii,
            &mirrored,
            &cm,
            SpectralOptions::default(),
        );
        let mut worst: f64 = 0.0;
        for (l, lm) in loads.iter().zip(&m) {
            worst = worst
                .max((lm.force.x - sx * l.force.x).abs())
                .max((lm.force.y - sy * l.force.y).abs())
                .max((lm.torque + l.torque).abs());
        }
        println!("mirror ({sx}, {sy}): max deviation {worst:.2e}");
        assert!(worst < 1e-14);
    }
}

/// Item 5: the total force. Unbounded: sum of the forces 0 to rounding (measured 1.1e-16 for the
/// three unequal particles, asserted 1e-15). In the box the sum is not zero (the particle 0.3a
/// from the electrode is pulled by its image: the sum is 1.18 times the largest particle force)
/// and equals the Maxwell-stress integral over the box boundary computed from `field` (measured
/// agreement to 7 digits printed; asserted 1e-7 of the largest force).
#[test]
fn total_force_is_the_force_on_the_walls() {
    let (label, radii, centers, cm) = beyond_cases().swap_remove(6);
    let free = spectral(
        SpectralDomain::Unbounded,
        &radii,
        &centers,
        &cm,
        SpectralOptions::default(),
    );
    let sum: Vector2<f64> = free.iter().map(|l| l.force).sum();
    println!("{label}, unbounded: sum of forces {:.2e}", sum.norm());
    assert!(sum.norm() < 1e-15);

    let (radii, centers, cm) = near_wall_case();
    let mut solver =
        SpectralElectric::new(box_domain(10.0), &radii, SpectralOptions::default()).unwrap();
    solver.solve(&centers, &cm).unwrap();
    let mut loads = vec![DepLoad::default(); 3];
    solver.dep_loads(&mut loads);
    let sum: Vector2<f64> = loads.iter().map(|l| l.force).sum();
    // Force of the field on the fluid inside the box boundary, outward normals: the particles'
    // total equals oint_box <T>.n dl (the stress is divergence-free in the fluid).
    let stress = |p: Vector2<f64>, n: Vector2<f64>| {
        let e = solver.field(p);
        let (exx, eyy, exy) = (e[0].norm_sqr(), e[1].norm_sqr(), (e[0] * e[1].conj()).re);
        let e2 = exx + eyy;
        Vector2::new(
            (0.5 * exx - 0.25 * e2) * n.x + 0.5 * exy * n.y,
            0.5 * exy * n.x + (0.5 * eyy - 0.25 * e2) * n.y,
        )
    };
    let points = 4000;
    let h = 20.0 / points as f64;
    let mut boundary = Vector2::zeros();
    for q in 0..points {
        let s = -10.0 + (q as f64 + 0.5) * h;
        boundary += h * stress(Vector2::new(10.0, s), Vector2::new(1.0, 0.0));
        boundary += h * stress(Vector2::new(-10.0, s), Vector2::new(-1.0, 0.0));
        boundary += h * stress(Vector2::new(s, 10.0), Vector2::new(0.0, 1.0));
        boundary += h * stress(Vector2::new(s, -10.0), Vector2::new(0.0, -1.0));
    }
    let scale = loads.iter().fold(0.0f64, |m, l| m.max(l.force.norm()));
    println!(
        "box: sum of particle forces ({:+.6e}, {:+.6e}) = {:.2e} of the largest; box-boundary stress ({:+.6e}, {:+.6e}); difference {:.1e} of the largest",
        sum.x,
        sum.y,
        sum.norm() / scale,
        boundary.x,
        boundary.y,
        (sum - boundary).norm() / scale
    );
    assert!((sum - boundary).norm() < 1e-7 * scale);
}

/// Twelve unit particles on a perturbed lattice (gaps 0.5a to 1.5a) with complex K: more than
/// 96 unknowns, so the GMRES path (eq. S12).
fn many_particles() -> (Vec<f64>, Vec<Vector2<f64>>, Vec<C>) {
    let mut centers = Vec::new();
    let mut cm = Vec::new();
    for i in 0..12 {
        let (gx, gy) = ((i % 4) as f64, (i / 4) as f64);
        let jitter = 0.25 * ((i * 7 % 5) as f64 / 4.0 - 0.5);
        centers.push(Vector2::new(
            -4.5 + 3.0 * gx + jitter,
            -3.0 + 3.0 * gy - jitter,
        ));
        let sign = if i % 2 == 0 { 1.0 } else { -1.0 };
        cm.push(C::new(
            sign * (0.4 + 0.04 * i as f64),
            -0.05 * (i % 3) as f64,
        ));
    }
    (vec![1.0; 12], centers, cm)
}

/// The GMRES path against the exact multipole solution (unbounded, 60 multipoles; 12
/// particles): measured force error 2.5e-7, torque 5.1e-9 at the default tolerance, with 9
/// GMRES iterations; asserted below the tolerance and at most 20 iterations.
#[test]
fn gmres_path_against_the_exact_multipole_solution() {
    let (radii, centers, cm) = many_particles();
    let circles: Vec<Circle> = centers.iter().map(|&c| Circle::new(c, 1.0)).collect();
    let exact = MultipoleSolution::solve(&circles, &cm, Vector2::new(0.0, -1.0), 60)
        .unwrap()
        .loads();
    let mut solver = SpectralElectric::new(
        SpectralDomain::Unbounded,
        &radii,
        SpectralOptions::default(),
    )
    .unwrap();
    let stats = solver.solve(&centers, &cm).unwrap();
    let mut loads = vec![DepLoad::default(); radii.len()];
    solver.dep_loads(&mut loads);
    let (ef, et) = errors(&loads, &exact);
    println!(
        "12 particles: {} GMRES iterations, residual {:.1e}, orders {:?}, force error {ef:.2e}, torque error {et:.2e}",
        stats.iterations,
        stats.relative_residual,
        solver.orders()
    );
    assert!(stats.iterations > 1 && stats.iterations <= 20);
    assert!(ef < 1e-6 && et < 1e-6);
}

/// Item 6: determinism. The same inputs give bit-identical loads, field and potential, also
/// after a solve of another configuration in between (nothing carries over between solves).
#[test]
fn repeated_solves_are_bit_identical() {
    let (radii, centers, cm) = many_particles();
    let mut solver =
        SpectralElectric::new(box_domain(10.0), &radii, SpectralOptions::default()).unwrap();
    let probe = Vector2::new(0.3, 1.6);
    let mut first = vec![DepLoad::default(); radii.len()];
    let mut again = vec![DepLoad::default(); radii.len()];
    solver.solve(&centers, &cm).unwrap();
    solver.dep_loads(&mut first);
    let (phi, e) = (solver.potential(probe), solver.field(probe));
    let moved: Vec<Vector2<f64>> = centers.iter().map(|c| c * 1.01).collect();
    solver.solve(&moved, &cm).unwrap();
    solver.solve(&centers, &cm).unwrap();
    solver.dep_loads(&mut again);
    assert_eq!(first, again);
    assert_eq!(phi, solver.potential(probe));
    assert_eq!(e, solver.field(probe));
}

/// Bad input: clear errors naming what was wrong, and no result from the failed solve.
#[test]
fn bad_input_gives_clear_errors() {
    let options = SpectralOptions::default();
    let err = |r: acdep::Result<SpectralElectric>| r.unwrap_err().to_string();
    assert!(err(SpectralElectric::new(box_domain(10.0), &[], options)).contains("at least one"));
    assert!(err(SpectralElectric::new(
        box_domain(10.0),
        &[1.0, -1.0],
        options
    ))
    .contains("particles[1].radius"));
    assert!(err(SpectralElectric::new(box_domain(f64::NAN), &[1.0], options)).contains("finite"));
    assert!(err(SpectralElectric::new(box_domain(0.5), &[1.0], options)).contains("cannot hold"));
    let bad_tol = SpectralOptions {
        tolerance: 0.0,
        ..options
    };
    assert!(
        err(SpectralElectric::new(box_domain(10.0), &[1.0], bad_tol))
            .contains("spectral_tolerance")
    );
    let bad_order = SpectralOptions {
        max_order: 0,
        ..options
    };
    assert!(
        err(SpectralElectric::new(box_domain(10.0), &[1.0], bad_order))
            .contains("spectral_max_order")
    );

    let mut solver = SpectralElectric::new(box_domain(10.0), &[1.0, 1.0], options).unwrap();
    let k = [C::new(0.5, 0.0); 2];
    let msg = |r: acdep::Result<acdep::SolveStats>| r.unwrap_err().to_string();
    let overlap = [Vector2::new(0.0, 0.0), Vector2::new(1.5, 0.0)];
    assert!(msg(solver.solve(&overlap, &k)).contains("overlap"));
    let outside = [Vector2::new(9.5, 0.0), Vector2::new(0.0, 0.0)];
    assert!(msg(solver.solve(&outside, &k)).contains("not strictly inside"));
    let nan = [Vector2::new(f64::NAN, 0.0), Vector2::new(0.0, 3.0)];
    assert!(msg(solver.solve(&nan, &k)).contains("non-finite"));
    let fine = [Vector2::new(0.0, -3.0), Vector2::new(0.0, 3.0)];
    assert!(msg(solver.solve(&fine, &[C::new(1.5, 0.0), k[1]])).contains("|K| <= 1"));
    assert!(msg(solver.solve(&fine, &[C::new(f64::INFINITY, 0.0), k[1]])).contains("finite"));
    assert!(msg(solver.solve(&fine[..1], &k[..1])).contains("2 particles"));
    // After a failed solve, no stale result is reported.
    let mut loads = [DepLoad {
        force: Vector2::new(1.0, 1.0),
        torque: 1.0,
    }; 2];
    solver.dep_loads(&mut loads);
    assert_eq!(loads, [DepLoad::default(); 2]);
    assert_eq!(solver.potential(Vector2::new(0.0, 0.0)), C::new(0.0, 0.0));
    // And a good solve works again.
    solver.solve(&fine, &k).unwrap();
}

/// The truncation rule near contact with `|K| -> 1` (conductivity ratios 1e4 / 1e-4 give
/// `|K| = 0.9998`): the image strengths no longer decay, the coefficients carry an extra slowly
/// growing factor and the load error exceeds the tolerance by up to the printed ratio
/// (measured at gap 0.05a: 2.9 and 2.2 at tolerances 1e-6 and 1e-8 for K = +0.9998, 2.8 and
/// 2.1 for -0.9998; at gap 0.25a 0.4 to 0.9). Asserted: within 5 times the tolerance.
#[test]
fn near_perfect_conductors_near_contact() {
    for k in [0.9998, -0.9998] {
        for gap in [0.25, 0.05] {
            let p = pair(2.0 + gap, 30.0);
            let cm = [C::new(k, 0.0); 2];
            let reference = spectral(
                box_domain(10.0),
                &[1.0, 1.0],
                &p,
                &cm,
                SpectralOptions {
                    tolerance: 1e-14,
                    max_order: 128,
                },
            );
            for tolerance in [1e-6, 1e-8] {
                let options = SpectralOptions {
                    tolerance,
                    max_order: 128,
                };
                let loads = spectral(box_domain(10.0), &[1.0, 1.0], &p, &cm, options);
                let (ef, et) = errors(&loads, &reference);
                println!(
                    "K {k} gap {gap} tolerance {tolerance:.0e}: force error {ef:.2e} ({:.1} x tolerance), torque {et:.1e}",
                    ef / tolerance
                );
                assert!(ef < 5.0 * tolerance && et < 5.0 * tolerance);
            }
        }
    }
}

/// Item 3 in a non-square box: the wide 30a x 12a configuration of
/// `electrode_potential_and_wall_normal_field` (particles 0.7a from an electrode and 0.5a from
/// an insulating wall, unequal radii, complex K) against dns at 16 cells per radius (480 x 192).
/// Measured: force 0.096 %, torque 0.115 %; asserted 0.5 % / 0.4 % as in the square box.
#[test]
fn agrees_with_dns_in_a_wide_box_at_16_cells_per_radius() {
    let (radii, _, cm) = near_wall_case();
    let centers = [
        Vector2::new(-3.0, 4.3),
        Vector2::new(13.2, -1.0),
        Vector2::new(2.0, -0.5),
    ];
    let domain = SpectralDomain::ElectrodeBox {
        half_width: 15.0,
        half_height: 6.0,
    };
    let exact = spectral(domain, &radii, &centers, &cm, SpectralOptions::default());
    let mut solver = ElectricSolver::new(
        Grid::centered(480, 192, 30.0, 12.0),
        ElectricBoundary::ElectrodeBox,
    );
    let circles: Vec<Circle> = radii
        .iter()
        .zip(&centers)
        .map(|(&a, &c)| Circle::new(c, a))
        .collect();
    let ratios: Vec<C> = cm.iter().map(|k| (1.0 + k) / (1.0 - k)).collect();
    solver.solve(&circles, &ratios, 1e-10, 300).unwrap();
    let mut d = vec![DepLoad::default(); 3];
    solver.dep_loads(&circles, &mut d);
    let (ef, et) = errors(&d, &exact);
    println!("wide box: dns at 16 cpr against spectral: force {ef:.3e}, torque {et:.3e}\n spectral {exact:?}\n dns {d:?}");
    assert!(ef < 5e-3 && et < 4e-3, "{ef} {et}");
}
