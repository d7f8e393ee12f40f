//! Issue 2, item 3: two cylinders in the electrode box against the independent body-fitted FEM
//! values, and against the exact unbounded values in a larger box.
//!
//! Reference values copied from `shared/reference/box-dep-fem.md` (curved P2 FEM, estimated error
//! < 1e-5 relative): box [-10a, 10a]^2, electrodes at y = +-10a (field amplitude E0 along -y),
//! insulating x = +-10a; centres c1 = -(d/2)(sin t, cos t), c2 = -c1; force on particle 1 in
//! eps_f E0^2 a. K = 0.5 is eps~p/eps~f = 3, K = -0.4 is 3/7.
//!
//! Tolerances: the 2% of the reference magnitude at 16 cells per radius and 0.5% at 32
//! (measured maxima 0.35% and 0.05%: the scheme is second order, docs/electric.md).

use acdep::electric::{DepLoad, ElectricBoundary, ElectricSolver};
use acdep::geometry::Circle;
use acdep::grid::Grid;
use nalgebra::{Complex, Vector2};

/// (K, d/a, t in degrees, F1x, F1y) from box-dep-fem.md.
const BOX_FEM: [(f64, f64, f64, f64, f64); 18] = [
    (0.5, 2.5, 0.0, 0.000000, 0.136391),
    (-0.4, 2.5, 0.0, 0.000000, 0.051655),
    (0.5, 2.5, 45.0, 0.093626, -0.053198),
    (-0.4, 2.5, 45.0, 0.035503, -0.055362),
    (0.5, 2.5, 90.0, -0.078973, -0.000000),
    (-0.4, 2.5, 90.0, -0.079617, 0.000000),
    (0.5, 3.0, 0.0, 0.000000, 0.069427),
    (-0.4, 3.0, 0.0, 0.000000, 0.032357),
    (0.5, 3.0, 45.0, 0.048904, -0.035518),
    (-0.4, 3.0, 45.0, 0.022893, -0.029527),
    (0.5, 3.0, 90.0, -0.050412, -0.000000),
    (-0.4, 3.0, 90.0, -0.041686, -0.000000),
    (0.5, 4.0, 0.0, 0.000000, 0.026564),
    (-0.4, 4.0, 0.0, 0.000000, 0.014379),
    (0.5, 4.0, 45.0, 0.019265, -0.016579),
    (-0.4, 4.0, 45.0, 0.010477, -0.011812),
    (0.5, 4.0, 90.0, -0.022752, 0.000000),
    (-0.4, 4.0, 90.0, -0.016252, -0.000000),
];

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

fn check_box(cpr: usize, tolerance: f64) {
    let mut worst: f64 = 0.0;
    for (k, d, t, fx, fy) in BOX_FEM {
        let l = box_forces(cpr, 10.0, k, d, t);
        let reference = Vector2::new(fx, fy);
        let err = (l[0].force - reference).norm() / reference.norm();
        println!(
            "{cpr} cpr K={k:+} d={d} t={t}: F1 = ({:+.6}, {:+.6}) ref ({fx:+.6}, {fy:+.6}) err {:.3}%, F1+F2 {:.1e}, T1 {:.1e}",
            l[0].force.x,
            l[0].force.y,
            100.0 * err,
            (l[0].force + l[1].force).norm(),
            l[0].torque
        );
        worst = worst.max(err);
        assert!(err < tolerance, "K={k} d={d} t={t}: error {err}");
        // Particle 2 carries minus these forces to within the wall effect (~1e-4, reference).
        assert!((l[0].force + l[1].force).norm() < 2e-4 + tolerance * reference.norm());
        // Real K: no torque (scale eps_f E0^2 a^2 ~ |F| a).
        assert!(l[0].torque.abs() < tolerance * reference.norm());
    }
    println!("{cpr} cpr: worst relative error {:.3}%", 100.0 * worst);
}

#[test]
fn box_references_at_16_cells_per_radius_within_2_percent() {
    check_box(16, 0.02);
}

#[test]
fn box_references_at_32_cells_per_radius_within_half_a_percent() {
    check_box(32, 0.005);
}

/// `shared/reference/two-cylinder-dep.md` (exact multipole, unbounded): (K1 = K2, d/a, theta,
/// F_r, F_theta) on particle 2. In a box of L = 40 radii the wall effect, up to 3.5% at L = 20
/// and falling as (a/L)^2, is at most ~0.9%; tolerance 0.9% + 0.5% discretisation at 16 cpr.
#[test]
fn unbounded_references_in_a_larger_box() {
    let cases = [
        (0.5, 2.5, 0.0, -0.134301, 0.0),
        (0.5, 3.0, 45.0, -0.009311, -0.058476),
        (-0.5, 2.5, 90.0, 0.134301, 0.0),
    ];
    for (k, d, t, fr, ft) in cases {
        let l = box_forces(16, 20.0, k, d, t);
        let th = f64::to_radians(t);
        let (rh, thh) = (
            Vector2::new(th.sin(), th.cos()),
            Vector2::new(th.cos(), -th.sin()),
        );
        let reference = fr * rh + ft * thh;
        let err = (l[1].force - reference).norm() / reference.norm();
        println!(
            "40a box, 16 cpr, K={k} d={d} t={t}: F2 = {:?}, ref {:?}, deviation {:.3}%",
            l[1].force,
            reference,
            100.0 * err
        );
        assert!(err < 0.014, "K={k} d={d} t={t}: deviation {err}");
    }
}
