//! Reference tests of the immersed-boundary Stokes solver (issue 3, items 1 and 2).
//!
//! Reference values (copied from `shared/reference/stokes.md`, so that the repository stands
//! alone):
//! * Faxén (1946), as given in Happel & Brenner, *Low Reynolds Number Hydrodynamics* (1965): a
//!   cylinder of radius a midway between two plane walls a distance l from its centre, translating
//!   parallel to them through fluid at rest far up- and downstream (zero net flux),
//!   `F/(mu U) = 4 pi / [ln(1/k) - 0.9157 + 1.7244 k^2 - 1.7302 k^4 + 2.4056 k^6 - 4.5913 k^8]`,
//!   `k = a/l`, accurate to about 1e-4 relative for k <= 0.3: 8.9507 (k = 0.1), 16.5328 (0.2),
//!   29.1626 (0.3).
//! * Concentric cylinders (exact): inner radius a, fixed outer radius b. Translation
//!   `F = 4 pi mu U / [ln(b/a) - (b^2 - a^2)/(b^2 + a^2)]`: 34.04502 (a/b = 0.3), 134.9088 (0.5);
//!   rotation `T = 4 pi mu Omega a^2 b^2 / (b^2 - a^2)`.
//!
//! The closed channel is 10 times longer than high (no-slip ends: zero net flux, as in Faxén's
//! problem). The tolerances are the (2% at 16 cells per radius, 0.5% at 32) and, tighter,
//! the measured accuracy with a margin (see `docs/flow.md` for the tables and observed orders).
//! The 32 and 64 cells-per-radius Faxén runs are behind `ACDEP_SLOW=1`.

use acdep::flow::{RigidMotion, StokesSolver};
use acdep::geometry::Circle;
use acdep::grid::Grid;
use nalgebra::Vector2;
use std::f64::consts::PI;

const TOLERANCE: f64 = 1e-9;

fn slow() -> bool {
    std::env::var("ACDEP_SLOW").is_ok_and(|v| v == "1")
}

/// Faxén's series (Happel & Brenner 1965), F/(mu U).
fn faxen(k: f64) -> f64 {
    4.0 * PI
        / ((1.0 / k).ln() - 0.9157 + 1.7244 * k.powi(2) - 1.7302 * k.powi(4) + 2.4056 * k.powi(6)
            - 4.5913 * k.powi(8))
}

/// Drag F/(mu U) of the unit cylinder at the centre of the closed channel |y| < 1/k, 10 times
/// longer than high, on `ny` cells across.
fn channel_drag(k: f64, ny: usize) -> f64 {
    let height = 2.0 / k;
    let h = height / ny as f64;
    let nx = 10 * ny;
    let grid = Grid::centered(nx, ny, nx as f64 * h, height);
    let mut solver = StokesSolver::new(grid, 1);
    let particle = [Circle::new(Vector2::zeros(), 1.0)];
    let motion = [RigidMotion {
        velocity: Vector2::new(1.0, 0.0),
        angular_velocity: 0.0,
    }];
    let stats = solver
        .solve_motion(&particle, &motion, TOLERANCE, 200)
        .expect("channel solve");
    assert!(stats.iterations <= 12, "{stats:?}");
    let load = solver.loads()[0];
    // By symmetry about y = 0 the lift vanishes; so does the torque.
    assert!(load.force.y.abs() < 1e-6 * load.force.x.abs(), "{load:?}");
    -load.force.x
}

/// Cells across the channel for about `cpr` cells per radius: 2 cpr / k, and for k = 0.3 the
/// nearest multiple of 16 above (112 cells, 16.8 per radius, at "16"), so that the grid coarsens.
fn channel_cells(k: f64, cpr: usize) -> usize {
    if (k - 0.3).abs() < 1e-12 {
        112 * cpr / 16
    } else {
        (2.0 * cpr as f64 / k).round() as usize
    }
}

#[test]
fn faxen_channel_drag_at_16_cells_per_radius() {
    // Reference values of stokes.md, checking the series as typed here.
    for (k, table) in [(0.1, 8.9507), (0.2, 16.5328), (0.3, 29.1626)] {
        assert!((faxen(k) - table).abs() < 1e-4 * table);
    }
    for k in [0.3, 0.2, 0.1] {
        let drag = channel_drag(k, channel_cells(k, 16));
        let error = (drag - faxen(k)) / faxen(k);
        println!(
            "Faxen k = {k}: F/(mu U) = {drag:.5}, series {:.5}, error {error:.2e}",
            faxen(k)
        );
        // Issue bound 2%; measured |error| <= 1.5e-4 (the series itself is good to ~1e-4).
        assert!(error.abs() < 0.02, "k = {k}: error {error}");
        assert!(error.abs() < 1e-3, "k = {k}: error {error}");
    }
}

#[test]
fn faxen_channel_drag_at_32_and_64_cells_per_radius() {
    if !slow() {
        eprintln!("skipped: set ACDEP_SLOW=1 for the 32 and 64 cells-per-radius channel runs");
        return;
    }
    for k in [0.3, 0.2, 0.1] {
        let d16 = channel_drag(k, channel_cells(k, 16));
        let d32 = channel_drag(k, channel_cells(k, 32));
        let error = (d32 - faxen(k)) / faxen(k);
        println!("Faxen k = {k}: 16 cpr {d16:.6}, 32 cpr {d32:.6}, error at 32 {error:.2e}");
        assert!(error.abs() < 0.005, "k = {k}: error {error}");
        if k == 0.3 {
            // Against the series the error is at the series' own accuracy (1e-4) at 16, 32 and
            // 64 cells per radius, so no order can be read from it; the grid-to-grid changes
            // are of the same size and not monotone (measured: 29.16203, 29.16732, 29.16487).
            // The observed order of the method comes from the exact annulus (about 1).
            let d64 = channel_drag(k, channel_cells(k, 64));
            let error64 = (d64 - faxen(k)) / faxen(k);
            println!("k = 0.3: 64 cpr {d64:.6}, error {error64:.2e}");
            assert!(error64.abs() < 1e-3);
            assert!((d32 - d64).abs() < 5e-4 * d64 && (d16 - d32).abs() < 5e-4 * d64);
        }
    }
}

/// Translation drag and rotation torque of the unit cylinder inside a fixed cylinder of radius
/// `b`, both centred in a square box of side `width` on `cpr` cells per radius.
fn annulus(b: f64, width: f64, cpr: usize) -> (f64, f64) {
    let n = (width * cpr as f64).round() as usize;
    let grid = Grid::centered(n, n, width, width);
    let mut solver = StokesSolver::new(grid, 1);
    solver.set_container(Some(Circle::new(Vector2::zeros(), b)));
    let particle = [Circle::new(Vector2::zeros(), 1.0)];
    let translate = [RigidMotion {
        velocity: Vector2::new(1.0, 0.0),
        angular_velocity: 0.0,
    }];
    let stats = solver
        .solve_motion(&particle, &translate, TOLERANCE, 200)
        .expect("annulus translation");
    assert!(stats.iterations <= 12, "{stats:?}");
    let drag = -solver.loads()[0].force.x;
    let rotate = [RigidMotion {
        velocity: Vector2::zeros(),
        angular_velocity: 1.0,
    }];
    solver
        .solve_motion(&particle, &rotate, TOLERANCE, 200)
        .expect("annulus rotation");
    let load = solver.loads()[0];
    // By symmetry there is no net force; what remains is the solver tolerance (1e-9 on the
    // residual) amplified by the 1/theta of the cut links nearest the surface.
    assert!(
        load.force.norm() < 1e-5 * load.torque.abs(),
        "rotation in the annulus gives no net force: {load:?}"
    );
    (drag, -load.torque)
}

#[test]
fn concentric_cylinders_translation_and_rotation() {
    // (a/b, exact F/(mu U) from stokes.md, box side in units of a)
    for (ratio, exact_force, width) in [(0.5, 134.9088, 5.0), (0.3, 34.04502, 8.0)] {
        let b: f64 = 1.0 / ratio;
        // The series as typed reproduces the tabulated value.
        let formula = 4.0 * PI / (b.ln() - (b * b - 1.0) / (b * b + 1.0));
        assert!((formula - exact_force).abs() < 1e-6 * exact_force);
        let exact_torque = 4.0 * PI * b * b / (b * b - 1.0);
        let mut errors = Vec::new();
        for cpr in [16, 32, 64] {
            let (drag, torque) = annulus(b, width, cpr);
            let ef = (drag - exact_force) / exact_force;
            let et = (torque - exact_torque) / exact_torque;
            println!(
                "a/b = {ratio}, {cpr} cpr: F {drag:.5} ({ef:+.2e}), T {torque:.5} ({et:+.2e})"
            );
            errors.push((ef, et));
        }
        // Issue bounds 2% at 16 and 0.5% at 32 cells per radius. Measured (docs/flow.md):
        // translation within 9e-4 at every resolution (a first-order term of about +0.05 h/a
        // and a second-order one of opposite sign nearly cancel at 16-32 cells per radius),
        // rotation 3.7e-3 (16), 1.2e-3 (32), 7.9e-4 (64): observed order about 1.1.
        let (e16, e32, e64) = (errors[0], errors[1], errors[2]);
        assert!(e16.0.abs() < 0.02 && e16.1.abs() < 0.02, "{e16:?}");
        assert!(e32.0.abs() < 0.005 && e32.1.abs() < 0.005, "{e32:?}");
        assert!(e16.0.abs() < 1.5e-3 && e32.0.abs() < 1.5e-3 && e64.0.abs() < 1.5e-3);
        assert!(e16.1.abs() < 5e-3 && e32.1.abs() < 2e-3 && e64.1.abs() < 1e-3);
        let torque_order = (e16.1 / e64.1).abs().log2() / 2.0;
        println!("a/b = {ratio}: observed order of the torque error {torque_order:.2}");
        assert!(torque_order > 0.8, "torque order {torque_order}");
    }
}
