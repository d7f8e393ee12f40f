//! Electric solver benchmark (issue 2, item 5): cold solve to a relative residual of 1e-8 and a
//! warm re-solve after the particles move by 1% of a radius, for 256^2, 512^2 and 1024^2 cells,
//! in work units: solve time (operator assembly, multigrid set-up and iterations) divided by the
//! time of one application of the discrete operator, both measured in this run. Each time is the
//! minimum over several interleaved repetitions (operator, cold solve, warm re-solve back to
//! back; wall clock), which filters out most of the interference of other processes on a shared
//! machine.
//!
//! A second table splits the cost: the first solve of a fresh solver, a full set-up (assembly of
//! the fine operator on every face, whole multigrid hierarchy), the incremental set-up of a warm
//! re-solve (faces and coarse operators near the old and new positions only), one V-cycle, one
//! vector update and one inner product, each in work units.
//!
//! Run with `cargo run --release --example bench_electric`.

use acdep::electric::{ElectricBoundary, ElectricSolver};
use acdep::geometry::Circle;
use acdep::grid::Grid;
use acdep::SolveStats;
use nalgebra::{Complex, Vector2};
use std::time::Instant;

/// Two unit cylinders 3a apart at 30 degrees to the field in the 20a x 20a electrode box;
/// `shift` moves both (by `shift` along x and `shift/2` along y, in radii).
fn pair(shift: f64) -> [Circle; 2] {
    let t = 30f64.to_radians();
    let u = 1.5 * Vector2::new(t.sin(), t.cos());
    let s = Vector2::new(shift, 0.5 * shift);
    [Circle::new(-u + s, 1.0), Circle::new(u - s, 1.0)]
}

const REPEATS: usize = 5;

/// Wall-clock seconds since `clock`.
fn now(clock: Instant) -> f64 {
    clock.elapsed().as_secs_f64()
}

fn main() {
    let clock = Instant::now();
    let cases = [
        ("K = 0.5 (eps ratio 3)", Complex::new(3.0, 0.0)),
        ("conductive, ratio 1e4", Complex::new(1e4, 0.0)),
        ("insulating, ratio 1e-4", Complex::new(1e-4, 0.0)),
        ("complex, K = 0.8 - 0.4i", {
            let k = Complex::new(0.8, -0.4);
            (1.0 + k) / (1.0 - k)
        }),
    ];
    let mut split = Vec::new();
    println!("| cells | particles | operator (ms) | cold iterations | cold WU | cold WU, full set-up | warm iterations | warm WU |");
    println!("|---|---|---|---|---|---|---|---|");
    // ACDEP_BENCH_SIZES="256,512" restricts the grid sizes (default 256, 512, 1024).
    let sizes: Vec<usize> = std::env::var("ACDEP_BENCH_SIZES")
        .ok()
        .map(|v| v.split(',').filter_map(|t| t.trim().parse().ok()).collect())
        .unwrap_or_else(|| vec![256, 512, 1024]);
    for &n in &sizes {
        for (label, ratio) in cases {
            let grid = Grid::centered(n, n, 20.0, 20.0);
            let mut solver = ElectricSolver::new(grid, ElectricBoundary::ElectrodeBox);
            let ratios = [ratio; 2];
            let (start, moved) = (pair(0.0), pair(0.01));
            let t0 = now(clock);
            solver
                .solve(&start, &ratios, 1e-8, 200)
                .expect("first solve");
            let first_t = now(clock) - t0;
            let reps = (8_000_000 / (n * n)).max(4);
            // Interleaved: every repetition times the operator, a cold solve and a warm
            // re-solve back to back, so a burst of load hits all three alike; the minimum of
            // each over the repetitions is reported.
            let (mut op, mut cold_t, mut warm_t) = (f64::INFINITY, f64::INFINITY, f64::INFINITY);
            // Cost split: full set-up (assembly and hierarchy), the incremental set-up of a warm
            // re-solve, V-cycle, vector update, inner product.
            let mut parts = [f64::INFINITY; 5];
            let mut cold_full_t = f64::INFINITY;
            let (mut cold, mut warm) = (SolveStats::default(), SolveStats::default());
            for _ in 0..REPEATS {
                let t0 = now(clock);
                for _ in 0..reps {
                    solver.apply_operator_once();
                }
                op = op.min((now(clock) - t0) / reps as f64);
                solver.reset();
                let t0 = now(clock);
                cold = solver
                    .solve(&start, &ratios, 1e-8, 200)
                    .expect("cold solve");
                cold_t = cold_t.min(now(clock) - t0);
                let t0 = now(clock);
                warm = solver
                    .solve(&moved, &ratios, 1e-8, 200)
                    .expect("warm solve");
                warm_t = warm_t.min(now(clock) - t0);
                solver.reset();
                solver.bench_invalidate();
                let t0 = now(clock);
                solver
                    .solve(&start, &ratios, 1e-8, 200)
                    .expect("cold solve");
                cold_full_t = cold_full_t.min(now(clock) - t0);
                let t0 = now(clock);
                solver.bench_full_setup(&moved, &ratios);
                let t1 = now(clock);
                solver.bench_setup(&start, &ratios);
                let t2 = now(clock);
                let inner = (reps / 4).max(2);
                for _ in 0..inner {
                    solver.bench_vcycle();
                }
                let t3 = now(clock);
                for _ in 0..reps {
                    solver.bench_vector_pass();
                }
                let t4 = now(clock);
                let mut acc = Complex::new(0.0, 0.0);
                for _ in 0..reps {
                    acc += solver.bench_dot();
                }
                let t5 = now(clock);
                std::hint::black_box(acc);
                let times = [
                    t1 - t0,
                    t2 - t1,
                    (t3 - t2) / inner as f64,
                    (t4 - t3) / reps as f64,
                    (t5 - t4) / reps as f64,
                ];
                for (p, t) in parts.iter_mut().zip(times) {
                    *p = p.min(t);
                }
            }
            split.push(format!(
                "| {n}^2 | {label} | {:.0} | {:.1} | {:.1} | {:.2} | {:.2} | {:.2} |",
                first_t / op,
                parts[0] / op,
                parts[1] / op,
                parts[2] / op,
                parts[3] / op,
                parts[4] / op
            ));
            println!(
                "| {n}^2 | {label} | {:.3} | {} | {:.0} | {:.0} | {} | {:.0} |",
                op * 1e3,
                cold.iterations,
                cold_t / op,
                cold_full_t / op,
                warm.iterations,
                warm_t / op
            );
        }
    }
    println!();
    println!(
        "Cost split in WU (min over the repetitions; first solve = fresh solver; set-up = assembly, hierarchy, right-hand side):"
    );
    println!();
    println!("| cells | particles | first solve | full set-up | warm set-up | V-cycle | vector update | inner product |");
    println!("|---|---|---|---|---|---|---|---|");
    for row in split {
        println!("{row}");
    }
}
