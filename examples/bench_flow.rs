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

/// A clock for this thread: its CPU time from `/proc/thread-self/schedstat` (nanoseconds; on a
/// shared machine this excludes the time the thread waits for a core, so ratios measured in one
/// run are stable), or the wall clock where that file does not exist.
struct Clock {
    start: Instant,
    cpu: Option<f64>,
}

fn thread_cpu_seconds() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: f64 = s.split_whitespace().next()?.parse().ok()?;
    Some(1e-9 * ns)
}

impl Clock {
    fn now() -> Self {
        Clock {
            start: Instant::now(),
            cpu: thread_cpu_seconds(),
        }
    }

    fn elapsed(&self) -> f64 {
        match (self.cpu, thread_cpu_seconds()) {
            (Some(a), Some(b)) => b - a,
            _ => self.start.elapsed().as_secs_f64(),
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
    println!(
        "{:>6} {:>7} {:>10} {:>10} {:>6} {:>9} {:>9} {:>9} {:>9} {:>9}",
        "cells",
        "levels",
        "apply_ms",
        "solve_ms",
        "iters",
        "work_u",
        "R2/solve",
        "R2_iters",
        "R3/solve",
        "R3_iters"
    );
    let sides: Vec<usize> = match std::env::var("BENCH_SIDES") {
        Ok(list) => list
            .split(',')
            .filter_map(|v| v.trim().parse().ok())
            .collect(),
        Err(_) => std::iter::successors(Some(256), |s| Some(s * 2))
            .take_while(|&s| s <= max_side)
            .collect(),
    };
    for side in sides {
        let grid = Grid::centered(side, side, 16.0, 16.0);
        let mut solver = StokesSolver::new(grid, 3);
        let motion = [RigidMotion {
            velocity: Vector2::new(1.0, 0.5),
            angular_velocity: 0.3,
        }];
        // Warm-up (classification, coarse factorisation) outside the timings of the solve.
        solver
            .solve_motion(&particles[..1], &motion, 1e-8, 200)
            .expect("solve");
        // The machine is shared and noisy: the minimum over interleaved repetitions.
        let reps = (4 * 1024 * 1024 / (side * side)).max(3);
        let (mut apply, mut solve) = (f64::INFINITY, f64::INFINITY);
        let mut checksum = 0.0;
        let mut stats = Default::default();
        for _ in 0..3 {
            let t = Clock::now();
            for _ in 0..reps {
                checksum += solver.apply_operator_once();
            }
            apply = apply.min(t.elapsed() / reps as f64);
            solver.clear_warm_starts();
            let t = Clock::now();
            stats = solver
                .solve_motion(&particles[..1], &motion, 1e-8, 200)
                .expect("solve");
            solve = solve.min(t.elapsed());
        }
        let stats: acdep::SolveStats = stats;
        let mut r = DMatrix::zeros(6, 6);
        solver.clear_warm_starts();
        let t = Clock::now();
        let s2 = solver
            .resistance(&particles[..2], 1e-8, 200, &mut r)
            .expect("R2");
        let r2 = t.elapsed();
        let mut r = DMatrix::zeros(9, 9);
        solver.clear_warm_starts();
        let t = Clock::now();
        let s3 = solver
            .resistance(&particles, 1e-8, 200, &mut r)
            .expect("R3");
        let r3 = t.elapsed();
        println!(
            "{:>6} {:>7} {:>10.2} {:>10.1} {:>6} {:>9.1} {:>9.2} {:>9} {:>9.2} {:>9}",
            format!("{side}^2"),
            solver.levels(),
            1e3 * apply,
            1e3 * solve,
            stats.iterations,
            solve / apply,
            r2 / solve,
            s2.iterations,
            r3 / solve,
            s3.iterations
        );
        std::hint::black_box(checksum);
    }
}
