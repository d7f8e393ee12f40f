//! Issue 2, item 3: two cylinders in the electrode box against the independent body-fitted FEM
//! values, and against the exact unbounded values in a larger box.
//!
//! Reference values copied from `shared/reference/box-dep-fem.md` (curved P2 FEM, estimated error
//! < 1e-5 relative): box [-10a, 10a]^2, electrodes at y = +-10a (field amplitude E0 along -y),
//! insulating x = +-10a; centres c1 = -(d/2)(sin t, cos t), c2 = -c1; force on particle 1 in
//! eps_f E0^2 a. K = 0.5 is eps~p/eps~f = 3, K = -0.4 is 3/7.
//!
//! Tolerances: the acceptance bounds of issue 2 (2% of the reference magnitude at 16 cells per
//! radius, 0.5% at 32) and, per case, regression guards at twice the measured error (issue 15):
//! the scheme is second order (docs/electric.md) and a change of the worst case from 0.35% to
//! 1.5% must fail. Where a value vanishes by symmetry it is asserted at rounding level.

mod reference;

use acdep::electric::{DepLoad, ElectricBoundary, ElectricSolver};
use acdep::geometry::Circle;
use acdep::grid::Grid;
use nalgebra::{Complex, Vector2};

/// (K, d/a, t in degrees, F1x, F1y) from box-dep-fem.md ([`reference::BOX_FEM`]).
use reference::BOX_FEM;

/// Measured per case of `BOX_FEM` (same order): relative error of F1 at 16 and at 32 cells per
/// radius, and |T1| (units eps_f E0^2 a^2; zero in the continuum for real K) at 16 and 32. The
/// regression guards are twice these.
const MEASURED: [(f64, f64, f64, f64); 18] = [
    (0.0003596, 0.0002286, 1.651e-12, 1.58e-12),
    (0.0005214, 0.0001254, 7.859e-13, 6.361e-13),
    (0.001059, 0.0002858, 4.61e-07, 7.517e-06),
    (0.001799, 0.0003728, 0.0001028, 2.401e-05),
    (0.0001157, 2.031e-05, 8.267e-08, 5.344e-09),
    (0.003465, 0.000469, 8.942e-08, 6.42e-09),
    (0.0006055, 0.0002306, 2.47e-12, 2.446e-12),
    (0.00114, 0.0002539, 3.912e-13, 3.419e-13),
    (0.0008191, 0.0001861, 6.825e-06, 7.176e-07),
    (0.001291, 0.0002972, 2.548e-05, 1.079e-05),
    (0.0004104, 5.295e-05, 5.636e-08, 3.642e-09),
    (0.001921, 0.000331, 6.425e-08, 4.553e-09),
    (0.0007722, 0.0002264, 1.282e-12, 1.241e-12),
    (0.001846, 0.000451, 1.31e-14, 1.383e-13),
    (0.0006243, 0.0001665, 2.997e-05, 7.856e-06),
    (0.00108, 0.0003112, 3.696e-05, 7.486e-07),
    (0.0005178, 9.643e-05, 2.806e-08, 1.812e-09),
    (0.001442, 0.000322, 3.278e-08, 2.299e-09),
];

/// Guard on a measured value: twice it, but not below `floor` (rounding-level values).
fn guard(measured: f64, floor: f64) -> f64 {
    (2.0 * measured).max(floor)
}

fn pair(d: f64, t_deg: f64) -> [Circle; 2] {
    let t = t_deg.to_radians();
    let u = 0.5 * d * Vector2::new(t.sin(), t.cos());
    [Circle::new(-u, 1.0), Circle::new(u, 1.0)]
}

fn ratio(k: f64) -> Complex<f64> {
    Complex::new((1.0 + k) / (1.0 - k), 0.0)
}

fn box_forces(cpr: usize, half_width: f64, k: f64, d: f64, t: f64) -> [DepLoad; 2] {
    let n = (2.0 * half_width) as usize * cpr;
    let grid = Grid::centered(n, n, 2.0 * half_width, 2.0 * half_width);
    let mut solver = ElectricSolver::new(grid, ElectricBoundary::ElectrodeBox);
    let p = pair(d, t);
    solver.solve(&p, &[ratio(k); 2], 1e-10, 200).unwrap();
    let mut loads = [DepLoad::default(); 2];
    solver.dep_loads(&p, &mut loads);
    loads
}

/// Relative F1 errors of every case at `cpr` cells per radius, after asserting the acceptance
/// bound `tolerance`, the per-case guards of `MEASURED` at this resolution,
/// F1 + F2 = 0 and the stated worst case.
fn check_box(cpr: usize, tolerance: f64, stated_worst: f64) -> Vec<f64> {
    let mut errors = Vec::new();
    for (case, (k, d, t, fx, fy)) in BOX_FEM.into_iter().enumerate() {
        let l = box_forces(cpr, 10.0, k, d, t);
        let reference = Vector2::new(fx, fy);
        let err = (l[0].force - reference).norm() / reference.norm();
        let (m_err, m_torque) = match cpr {
            16 => (MEASURED[case].0, MEASURED[case].2),
            _ => (MEASURED[case].1, MEASURED[case].3),
        };
        println!(
            "{cpr} cpr K={k:+} d={d} t={t}: F1 = ({:+.6}, {:+.6}) ref ({fx:+.6}, {fy:+.6}) err {err:.3e} (guard {:.2e}), F1+F2 {:.1e}, T1 {:.3e} (guard {:.2e})",
            l[0].force.x,
            l[0].force.y,
            guard(m_err, 0.0),
            (l[0].force + l[1].force).norm(),
            l[0].torque,
            guard(m_torque, 1e-11),
        );
        assert!(err < tolerance, "K={k} d={d} t={t}: error {err}");
        assert!(
            err < guard(m_err, 0.0),
            "K={k} d={d} t={t}: error {err}, measured {m_err}"
        );
        // The configurations are point-symmetric about the box centre, as is the grid: F1 = -F2
        // to rounding (measured <= 1.1e-13).
        assert!((l[0].force + l[1].force).norm() < 1e-12, "{l:?}");
        // Real K: no torque in the continuum. At t = 0 (both centres on the field axis) it
        // vanishes by the x -> -x mirror symmetry (measured <= 2.5e-12), at t = 90 by the y -> -y
        // one with the field reversed (measured <= 8.9e-8: the iterative solve is not bitwise
        // symmetric), at t = 45 it is the discretisation error (measured <= 1.0e-4 at 16).
        assert!(
            l[0].torque.abs() < guard(m_torque, 1e-11),
            "K={k} d={d} t={t}: torque {}, measured {m_torque}",
            l[0].torque
        );
        errors.push(err);
    }
    let worst = errors.iter().cloned().fold(0.0, f64::max);
    println!("{cpr} cpr: worst relative error {:.3}%", 100.0 * worst);
    // docs/method.md states the worst case (K = -0.4, d = 2.5, t = 90 at both resolutions).
    assert!(
        worst <= stated_worst,
        "worst {worst} above the stated {stated_worst}"
    );
    errors
}

#[test]
fn box_references_at_16_and_32_cells_per_radius_and_the_observed_order() {
    let e16 = check_box(16, 0.02, 0.0035);
    let e32 = check_box(32, 0.005, 0.00047);
    // Observed order of the force error where it is well above the other error sources at 32
    // cells per radius (error above 0.1 % at 16): measured 1.80-2.88 (docs/electric.md); below
    // 0.1 % the error at 32 is 1e-4-2e-4 whatever the 16 cpr error was (the quadrature, the
    // FEM reference's 1e-5), and the order is not meaningful.
    let mut orders = Vec::new();
    for (case, (a, b)) in e16.iter().zip(&e32).enumerate() {
        if *a > 1e-3 {
            let order = (a / b).log2();
            let (k, d, t, _, _) = BOX_FEM[case];
            println!("K={k:+} d={d} t={t}: order {order:.2} ({a:.3e} -> {b:.3e})");
            orders.push(order);
        }
    }
    let (lo, hi) = orders
        .iter()
        .fold((f64::MAX, f64::MIN), |(l, h), &o| (l.min(o), h.max(o)));
    println!(
        "observed force order over {} cases: {lo:.2} to {hi:.2}",
        orders.len()
    );
    assert!(orders.len() >= 9, "{orders:?}");
    assert!(lo > 1.7, "force order {lo}");
}

/// `shared/reference/two-cylinder-dep.md` (exact multipole, unbounded): (K1 = K2, d/a, theta,
/// F_r, F_theta) on particle 2, and the measured deviation. In a box of L = 40 radii the wall
/// effect, up to 3.5% at L = 20 and falling as (a/L)^2, is at most ~0.9%; acceptance 0.9% + 0.5%
/// discretisation at 16 cpr; regression guards at twice the measured deviation.
#[test]
fn unbounded_references_in_a_larger_box() {
    let cases = [
        (0.5, 2.5, 0.0, -0.134301, 0.0, 4.546e-3),
        (0.5, 3.0, 45.0, -0.009311, -0.058476, 4.453e-3),
        (-0.5, 2.5, 90.0, 0.134301, 0.0, 8.879e-4),
    ];
    for (k, d, t, fr, ft, measured) in cases {
        let l = box_forces(16, 20.0, k, d, t);
        let th = f64::to_radians(t);
        let (rh, thh) = (
            Vector2::new(th.sin(), th.cos()),
            Vector2::new(th.cos(), -th.sin()),
        );
        let reference = fr * rh + ft * thh;
        let err = (l[1].force - reference).norm() / reference.norm();
        println!(
            "40a box, 16 cpr, K={k} d={d} t={t}: F2 = {:?}, ref {:?}, deviation {err:.3e}",
            l[1].force, reference
        );
        assert!(err < 0.014, "K={k} d={d} t={t}: deviation {err}");
        assert!(
            err < guard(measured, 0.0),
            "K={k} d={d} t={t}: deviation {err}, measured {measured}"
        );
    }
}
