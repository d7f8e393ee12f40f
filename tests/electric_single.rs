//! Issue 2, item 1: a single cylinder in a uniform field against the exact solution
//! `phi~ = -E0 (r - K a^2/r) cos(theta)` outside, `-E0 (1 - K) r cos(theta)` inside (field along
//! `theta = 0`, here +x), with the exact potential imposed on the outer boundary of a 6a x 6a box.
//! Errors of `phi~` (fluid and particle cells) and of `E` on the fluid side of the surface (fluid
//! cells within 3h of it, centred differences where the stencil is in the fluid, one-sided next to
//! the surface) at 8, 16, 32 (and with ACDEP_SLOW=1, 64) cells per radius, with observed orders.
//! Measured orders (docs/electric.md): phi ~2 (max norm), E near the surface ~1 (max norm).

use acdep::electric::stress::cell_field;
use acdep::electric::{DepLoad, ElectricBoundary, ElectricSolver};
use acdep::geometry::Circle;
use acdep::grid::Grid;
use nalgebra::{Complex, Vector2};
use std::sync::Arc;

type C = Complex<f64>;

struct Errors {
    phi_fluid: f64,
    phi_particle: f64,
    field_surface: f64,
    load: DepLoad,
}

fn run(k: C, cpr: usize) -> Errors {
    let half = 3.0;
    let n = 6 * cpr;
    let grid = Grid::centered(n, n, 2.0 * half, 2.0 * half);
    // Off-grid centre so that no symmetry of the grid helps.
    let c0 = Vector2::new(0.0123, -0.0371);
    let exact = move |p: Vector2<f64>| -> C {
        let d = p - c0;
        let r = d.norm();
        if r >= 1.0 {
            -(C::new(r, 0.0) - k / r) * (d.x / r)
        } else {
            -(1.0 - k) * d.x
        }
    };
    let exact_field = move |p: Vector2<f64>| -> [C; 2] {
        let d = p - c0;
        let r = d.norm();
        let (ct, st) = (d.x / r, d.y / r);
        let dphi_dr = -(1.0 + k / (r * r)) * ct;
        let dphi_dt_r = (1.0 - k / (r * r)) * st;
        [
            -(dphi_dr * ct - dphi_dt_r * st),
            -(dphi_dr * st + dphi_dt_r * ct),
        ]
    };
    let mut solver = ElectricSolver::new(grid, ElectricBoundary::Dirichlet(Arc::new(exact)));
    let particles = [Circle::new(c0, 1.0)];
    let ratio = (1.0 + k) / (1.0 - k);
    let stats = solver.solve(&particles, &[ratio], 1e-11, 300).unwrap();
    assert!(stats.relative_residual <= 1e-11);
    let (media, phi) = (solver.media(), solver.potential());
    let mut e = Errors {
        phi_fluid: 0.0,
        phi_particle: 0.0,
        field_surface: 0.0,
        load: DepLoad::default(),
    };
    for j in 0..n {
        for i in 0..n {
            let c = grid.index(i, j);
            let x = grid.cell_center(i, j);
            let err = (phi[c] - exact(x)).norm();
            if media[c] == 0 {
                e.phi_fluid = e.phi_fluid.max(err);
                if (x - c0).norm() < 1.0 + 3.0 * grid.h {
                    let f = cell_field(&grid, phi, media, i, j);
                    let ex = exact_field(x);
                    let fe = ((f[0] - ex[0]).norm_sqr() + (f[1] - ex[1]).norm_sqr()).sqrt();
                    e.field_surface = e.field_surface.max(fe);
                }
            } else {
                e.phi_particle = e.phi_particle.max(err);
            }
        }
    }
    let mut loads = [DepLoad::default()];
    solver.dep_loads(&particles, &mut loads);
    e.load = loads[0];
    e
}

fn order(coarse: f64, fine: f64) -> f64 {
    (coarse / fine).log2()
}

fn convergence(k: C) {
    let slow = std::env::var("ACDEP_SLOW").is_ok();
    let resolutions: &[usize] = if slow { &[8, 16, 32, 64] } else { &[8, 16, 32] };
    let errs: Vec<Errors> = resolutions.iter().map(|&c| run(k, c)).collect();
    for (w, (c, e)) in errs
        .windows(2)
        .zip(resolutions.iter().skip(1).zip(&errs[1..]))
    {
        println!(
            "K = {k}: {c} cpr: |phi| fluid {:.2e} (order {:.2}), particle {:.2e} (order {:.2}), |E| surface {:.2e} (order {:.2}), |F| {:.1e}, T {:.1e}",
            e.phi_fluid,
            order(w[0].phi_fluid, w[1].phi_fluid),
            e.phi_particle,
            order(w[0].phi_particle, w[1].phi_particle),
            e.field_surface,
            order(w[0].field_surface, w[1].field_surface),
            e.load.force.norm(),
            e.load.torque
        );
    }
    // Potential: close to second order in the max norm (measured per halving 1.3-2.3, mean
    // order over 8 -> 64 cpr 1.5-1.9, docs/electric.md); asserted over the 8 -> 32 span, which
    // smooths the cut-cell pattern noise of a single halving.
    let p = order(errs[0].phi_fluid, errs[2].phi_fluid) / 2.0;
    assert!(p > 1.4, "phi fluid order {p}");
    let p = order(errs[0].phi_particle, errs[2].phi_particle) / 2.0;
    assert!(p > 1.4, "phi particle order {p}");
    // Field on the fluid side of the surface: first order (one-sided differences next to the
    // surface), measured ~1 or better.
    let p = order(errs[0].field_surface, errs[2].field_surface) / 2.0;
    assert!(p > 0.8, "surface field order {p}");
    // Absolute size at 16 cpr (potential scale |phi| ~ 3): measured 4e-4 .. 2.5e-3.
    assert!(errs[1].phi_fluid < 4e-3, "{}", errs[1].phi_fluid);
    // No net force or torque on an isolated cylinder in a uniform field; compare with the pair
    // force scale 2 pi |K|^2 ~ 5 (measured |F| <= 2.3e-5, |T| <= 3.3e-4 at 16 cpr).
    for e in &errs[1..] {
        assert!(e.load.force.norm() < 2e-4, "{:?}", e.load);
        assert!(e.load.torque.abs() < 1e-3, "{:?}", e.load);
    }
}

#[test]
fn strongly_polarisable_cylinder_k_plus_0_9() {
    convergence(C::new(0.9, 0.0));
}

#[test]
fn weakly_polarisable_cylinder_k_minus_0_9() {
    convergence(C::new(-0.9, 0.0));
}

#[test]
fn lossy_cylinder_complex_k() {
    convergence(C::new(0.5, -0.4));
}
