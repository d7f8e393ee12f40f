//! Benchmark of the Stokes solver (issue 3, item 5): for 256^2, 512^2 and 1024^2 cells, one solve
//! to relative residual 1e-8 in work units (solve time over the time of one application of the
//! finest-level operator, measured in the same run), the iteration count, and the cost of the
//! grand resistance matrix of 2 and 3 particles as a multiple of one solve.
//!
//! `cargo run --release --example bench_flow [max_cells_per_side]` (default 1024; sides 256, 512,
//! ... up to it), or `BENCH_SIDES=300,320 cargo run ...` for a list of sides.

use acdep::flow::{RigidMotion, StokesSolver};
use acdep::geometry::Circle;
use acdep::grid::Grid;
use nalgebra::{DMatrix, Vector2};
use std::time::Instant;

/// A clock for this thread: its CPU time (`CLOCK_THREAD_CPUTIME_ID` through the `cpu-time` crate,
/// nanosecond resolution; on a shared machine this excludes the time the thread waits for a core,
/// so ratios measured in one run are stable), or the wall clock where it is not available.
/// (`/proc/thread-self/schedstat`, used before, advances only at scheduler ticks of a running
/// thread, 4 ms here, too coarse for the phase split.)
struct Clock {
    start: Instant,
    cpu: Option<cpu_time::ThreadTime>,
}

impl Clock {
    fn now() -> Self {
        Clock {
            start: Instant::now(),
            cpu: cpu_time::ThreadTime::try_now().ok(),
        }
    }

    fn elapsed(&self) -> f64 {
        match &self.cpu {
            Some(t) => t.elapsed().as_secs_f64(),
            None => self.start.elapsed().as_secs_f64(),
        }
    }
}

fn main() {
    let max_side: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(1024);
    // A 16 a x 16 a box; three unit particles (the first one alone for the single solve).
    let particles = [
        Circle::new(Vector2::new(-2.1, 0.4), 1.0),
        Circle::new(Vector2::new(1.7, -0.9), 1.0),
        Circle::new(Vector2::new(0.6, 3.2), 1.0),
    ];
    let sides: Vec<usize> = match std::env::var("BENCH_SIDES") {
        Ok(list) => list
            .split(',')
            .filter_map(|v| v.trim().parse().ok())
            .collect(),
        Err(_) => std::iter::successors(Some(256), |s| Some(s * 2))
            .take_while(|&s| s <= max_side)
            .collect(),
    };
    let mut phase_rows = vec![];
    println!(
        "Times in work units (WU = one finest operator application). solve_new: one motion of a new \
         configuration (classification, Vanka factors, coarse LU, iterations); solve_it: the \
         iterations alone (configuration reused); R/solve: R(N) over solve_new (R over solve_it)."
    );
    println!(
        "{:>6} {:>6} {:>8} {:>5} {:>9} {:>8} {:>7} {:>8} {:>6} {:>14} {:>8} {:>6} {:>14}",
        "cells",
        "levels",
        "apply_ms",
        "iters",
        "solve_new",
        "solve_it",
        "config",
        "R2_WU",
        "R2_it",
        "R2/solve",
        "R3_WU",
        "R3_it",
        "R3/solve"
    );
    for side in sides {
        let grid = Grid::centered(side, side, 16.0, 16.0);
        let mut solver = StokesSolver::new(grid, 3);
        let motion = [RigidMotion {
            velocity: Vector2::new(1.0, 0.5),
            angular_velocity: 0.3,
        }];
        // Warm-up (page faults of the first classification and factorisation).
        solver
            .solve_motion(&particles[..1], &motion, 1e-8, 200)
            .expect("solve");
        // The machine is shared and noisy: the minimum over interleaved repetitions.
        let reps = (4 * 1024 * 1024 / (side * side)).max(3);
        let (mut apply, mut solve_it, mut solve_new) =
            (f64::INFINITY, f64::INFINITY, f64::INFINITY);
        let (mut r2, mut r3) = (f64::INFINITY, f64::INFINITY);
        let mut checksum = 0.0;
        let mut stats = Default::default();
        let (mut s2, mut s3) = (Default::default(), Default::default());
        for _ in 0..3 {
            let t = Clock::now();
            for _ in 0..reps {
                checksum += solver.apply_operator_once();
            }
            apply = apply.min(t.elapsed() / reps as f64);
            // Iterations only: the configuration of the warm-up is reused.
            solver.clear_warm_starts();
            let t = Clock::now();
            stats = solver
                .solve_motion(&particles[..1], &motion, 1e-8, 200)
                .expect("solve");
            solve_it = solve_it.min(t.elapsed());
            // A new configuration: `set_container` invalidates it, so that the solve classifies
            // and factorises again, as it must for particles that have moved.
            solver.clear_warm_starts();
            solver.set_container(None);
            let t = Clock::now();
            let s = solver
                .solve_motion(&particles[..1], &motion, 1e-8, 200)
                .expect("solve");
            solve_new = solve_new.min(t.elapsed());
            assert_eq!(s.iterations, stats.iterations);
            // R of 2 and 3 particles, cold (new configuration, no warm starts).
            let mut r = DMatrix::zeros(6, 6);
            solver.clear_warm_starts();
            let t = Clock::now();
            s2 = solver
                .resistance(&particles[..2], 1e-8, 200, &mut r)
                .expect("R2");
            r2 = r2.min(t.elapsed());
            let mut r = DMatrix::zeros(9, 9);
            solver.clear_warm_starts();
            let t = Clock::now();
            s3 = solver
                .resistance(&particles, 1e-8, 200, &mut r)
                .expect("R3");
            r3 = r3.min(t.elapsed());
        }
        let stats: acdep::SolveStats = stats;
        let (s2, s3): (acdep::SolveStats, acdep::SolveStats) = (s2, s3);
        println!(
            "{:>6} {:>6} {:>8.2} {:>5} {:>9.1} {:>8.1} {:>7.1} {:>8.1} {:>6} {:>14} {:>8.1} {:>6} {:>14}",
            format!("{side}^2"),
            solver.levels(),
            1e3 * apply,
            stats.iterations,
            solve_new / apply,
            solve_it / apply,
            (solve_new - solve_it) / apply,
            r2 / apply,
            s2.iterations,
            format!("{:.2} ({:.2})", r2 / solve_new, r2 / solve_it),
            r3 / apply,
            s3.iterations,
            format!("{:.2} ({:.2})", r3 / solve_new, r3 / solve_it),
        );
        // Phase split of one iteration, on the single-particle configuration.
        solver
            .solve_motion(&particles[..1], &motion, 1e-8, 200)
            .expect("solve");
        let origin = Clock::now();
        let mut clock = || origin.elapsed();
        let p = solver.time_phases(&mut clock, 3 * reps.min(8));
        let per_iter = solve_it / stats.iterations as f64;
        phase_rows.push((side, p, per_iter, apply));
        std::hint::black_box(checksum);
    }
    println!(
        "\nOne iteration in WU: finest smoothing (all sweeps), finest residual + restriction, \
         prolongation, the levels below the finest (with the K-cycle's inner FGMRES), the whole \
         V-cycle, one operator application (for reference: the stationary iteration needs none \
         per cycle), and the rest of the iteration (solve_it / iterations - V-cycle: the last \
         pre-smoothing and residual, and any FGMRES fallback)."
    );
    println!(
        "{:>6} {:>7} {:>9} {:>8} {:>7} {:>7} {:>6} {:>7} {:>9}",
        "cells", "smooth", "res+restr", "prolong", "coarse", "vcycle", "apply", "rest", "per_iter"
    );
    for (side, p, per_iter, apply) in phase_rows {
        println!(
            "{:>6} {:>7.2} {:>9.2} {:>8.2} {:>7.2} {:>7.2} {:>6.2} {:>7.2} {:>9.2}",
            format!("{side}^2"),
            p.smooth / apply,
            p.residual_restrict / apply,
            p.prolong / apply,
            p.coarse / apply,
            p.vcycle / apply,
            p.apply / apply,
            (per_iter - p.vcycle) / apply,
            per_iter / apply
        );
    }
    small_grid();
}

/// The drag tabulation of the coupled "dipole" runs (`src/coupling/drag.rs`): R of one particle
/// on an 80 x 80 grid, 4 cells per radius, tolerance 1e-6, a new configuration per node.
fn small_grid() {
    let grid = Grid::centered(80, 80, 20.0, 20.0);
    let mut solver = StokesSolver::new(grid, 1);
    let mut r = DMatrix::zeros(3, 3);
    let positions = [(0.0, 0.0), (3.0, 1.0), (7.5, 7.5), (8.5, 0.0)];
    let (mut apply, mut total) = (f64::INFINITY, f64::INFINITY);
    let mut iterations = 0;
    let mut checksum = 0.0;
    for _ in 0..5 {
        let t = Clock::now();
        for _ in 0..200 {
            checksum += solver.apply_operator_once();
        }
        apply = apply.min(t.elapsed() / 200.0);
        let t = Clock::now();
        iterations = 0;
        for &(x, y) in &positions {
            solver.clear_warm_starts();
            let s = solver
                .resistance(&[Circle::new(Vector2::new(x, y), 1.0)], 1e-6, 1000, &mut r)
                .expect("R1");
            iterations += s.iterations;
        }
        total = total.min(t.elapsed());
    }
    std::hint::black_box(checksum);
    let per = total / positions.len() as f64;
    println!(
        "\nDrag tabulation grid 80^2 ({} levels), R of one particle to 1e-6: {:.2} ms = {:.0} WU \
         per position, {:.1} iterations per position (apply {:.1} us)",
        solver.levels(),
        1e3 * per,
        per / apply,
        iterations as f64 / positions.len() as f64,
        1e6 * apply
    );
}
