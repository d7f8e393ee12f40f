//! The incremental set-up of a re-solve (faces, corrections and coarse operators rebuilt only
//! near the old and new particle positions) is bit-identical to a full rebuild: the operator of
//! a reused `Discretisation` equals that of a fresh one, and a reused solver, reset to a zero
//! start, produces the same potential bit for bit as a fresh solver.

use acdep::electric::assembly::Discretisation;
use acdep::electric::{ElectricBoundary, ElectricSolver, Scheme};
use acdep::geometry::Circle;
use acdep::grid::Grid;
use nalgebra::{Complex, Vector2};
use std::sync::Arc;

type C64 = Complex<f64>;

/// A sequence of configurations: small and large moves, changed permittivities, a particle
/// near a wall, the particle count changing.
fn sequence() -> Vec<(Vec<Circle>, Vec<C64>)> {
    let c = |x: f64, y: f64, r: f64| Circle::new(Vector2::new(x, y), r);
    let k = |re: f64, im: f64| Complex::new(re, im);
    vec![
        (
            vec![c(-1.6, 0.3, 1.0), c(1.5, -0.4, 1.0)],
            vec![k(3.0, 0.0), k(1e4, 0.0)],
        ),
        (
            vec![c(-1.59, 0.305, 1.0), c(1.49, -0.405, 1.0)],
            vec![k(3.0, 0.0), k(1e4, 0.0)],
        ),
        (
            vec![c(-1.59, 0.305, 1.0), c(1.49, -0.405, 1.0)],
            vec![k(3.0, -0.5), k(1e-4, 0.0)],
        ),
        (
            vec![c(2.0, 3.0, 1.2), c(-3.0, -2.5, 0.8), c(0.2, 0.1, 1.0)],
            vec![k(0.2, 0.3); 3],
        ),
        // One particle moves next to a fixed one, high contrast (coarse faces of the fixed one
        // near the moved one use the lumped Galerkin coefficient M1g, which reads wider).
        (
            vec![c(-1.15, 0.3, 1.0), c(1.0, -0.2, 1.0)],
            vec![k(1e4, 0.0), k(1e4, 0.0)],
        ),
        (
            vec![c(-1.3, 0.25, 1.0), c(1.0, -0.2, 1.0)],
            vec![k(1e4, 0.0), k(1e4, 0.0)],
        ),
        (vec![c(-4.1, 3.6, 0.8)], vec![k(50.0, -20.0)]),
        (vec![], vec![]),
        (
            vec![c(0.0, -1.5, 1.0), c(0.0, 1.5, 1.0)],
            vec![k(3.0, 0.0); 2],
        ),
    ]
}

fn bits(v: &[C64]) -> Vec<(u64, u64)> {
    v.iter().map(|z| (z.re.to_bits(), z.im.to_bits())).collect()
}

#[test]
fn reused_operator_equals_fresh_operator() {
    let grid = Grid::centered(96, 96, 10.0, 10.0);
    for scheme in [Scheme::TangentialCorrection, Scheme::GhostFluid] {
        let mut reused = Discretisation::new(grid);
        for (step, (p, e)) in sequence().iter().enumerate() {
            reused.assemble(p, e, scheme, false, true);
            let mut fresh = Discretisation::new(grid);
            fresh.assemble(p, e, scheme, false, true);
            assert_eq!(
                bits(&reused.ax),
                bits(&fresh.ax),
                "ax, step {step}, {scheme:?}"
            );
            assert_eq!(
                bits(&reused.ay),
                bits(&fresh.ay),
                "ay, step {step}, {scheme:?}"
            );
            assert_eq!(reused.medium, fresh.medium, "media, step {step}");
            assert_eq!(
                reused.corrections, fresh.corrections,
                "corrections, step {step}"
            );
            let (wr, wf): (Vec<_>, Vec<_>) = (
                reused
                    .corr_entries
                    .iter()
                    .map(|&(k, w)| (k, w.re.to_bits(), w.im.to_bits()))
                    .collect(),
                fresh
                    .corr_entries
                    .iter()
                    .map(|&(k, w)| (k, w.re.to_bits(), w.im.to_bits()))
                    .collect(),
            );
            assert_eq!(wr, wf, "correction entries, step {step}");
            if step == 0 || step == 3 {
                assert!(!fresh.corrections.is_empty() || scheme == Scheme::GhostFluid);
            }
        }
    }
}

#[test]
fn reused_solver_equals_fresh_solver() {
    // 100 x 90: odd coarse sizes on the way down; both boundary kinds; both schemes.
    let grid = Grid::centered(100, 90, 10.0, 9.0);
    let exact: acdep::electric::BoundaryPotential =
        Arc::new(|x: Vector2<f64>| Complex::new(x.y, 0.1 * x.x));
    for boundary in [
        ElectricBoundary::ElectrodeBox,
        ElectricBoundary::Dirichlet(exact),
    ] {
        for scheme in [Scheme::TangentialCorrection, Scheme::GhostFluid] {
            let mut reused = ElectricSolver::new(grid, boundary.clone());
            reused.set_scheme(scheme);
            for (step, (p, e)) in sequence().iter().enumerate() {
                reused.reset();
                let a = reused.solve(p, e, 1e-8, 200).unwrap();
                let mut fresh = ElectricSolver::new(grid, boundary.clone());
                fresh.set_scheme(scheme);
                let b = fresh.solve(p, e, 1e-8, 200).unwrap();
                assert_eq!(
                    a.iterations, b.iterations,
                    "step {step}, {scheme:?}, {boundary:?}"
                );
                assert_eq!(
                    bits(reused.potential()),
                    bits(fresh.potential()),
                    "potential, step {step}, {scheme:?}, {boundary:?}"
                );
                assert!(a.iterations > 0);
            }
        }
    }
}
