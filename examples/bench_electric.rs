//! Electric solver benchmark (issue 2, item 5): cold solve to a relative residual of 1e-8 and a
//! warm re-solve after the particles move by 1% of a radius, for 256^2, 512^2 and 1024^2 cells,
//! in work units: solve time (operator assembly, multigrid set-up and iterations) divided by the
//! time of one application of the discrete operator, both measured in this run. Times are wall
//! clock, the minimum over interleaved repetitions (every repetition times each quantity once,
//! back to back; the operator as the mean of a short batch), which filters out preemption by
//! other processes on a shared machine. (The thread's CPU time from `/proc/thread-self/schedstat`
//! advances in 4 ms scheduler ticks here, too coarse for single solves.) A cold solve is `reset` (zero start) and `solve` on a reused
//! solver, whose set-up is incremental (particles at the same place: faces near them rebuilt);
//! "full set-up" also forces the rebuild of every face and of the whole hierarchy (what the first
//! solve of a fresh solver does). The warm batch alternates the two positions, so every call is a
//! re-solve after a move of 1% of a radius.
//!
//! A second table splits the cost: a full set-up (assembly of
//! the fine operator on every face, whole multigrid hierarchy), the incremental set-up of a warm
//! re-solve (faces and coarse operators near the old and new positions only), one symmetric
//! V(1,1) cycle (the COCG preconditioner), one application of the BiCGStab preconditioner
//! (V(1,1) on the finest level, V(1,3) on the coarse ones, local sweeps around the particles)
//! together with the operator applied to its result (fused into the cycle's last pass, as in
//! the Krylov loop), one vector update and one inner product, each in work units.
//!
//! Run with `cargo run --release --example bench_electric`.

use acdep::electric::{ElectricBoundary, ElectricSolver};
use acdep::geometry::Circle;
use acdep::grid::Grid;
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

/// Repetitions: at least this many, and more until a case has taken [`CASE_SECONDS`].
const REPEATS: usize = 5;
const CASE_SECONDS: f64 = 4.0;

/// Wall-clock seconds since `clock`.
fn now(clock: Instant) -> f64 {
    clock.elapsed().as_secs_f64()
}

/// Wall time of one `f(call)` (the mean over `calls` calls).
fn batch(clock: Instant, calls: usize, mut f: impl FnMut(usize)) -> f64 {
    let t0 = now(clock);
    for k in 0..calls {
        f(k);
    }
    (now(clock) - t0) / calls as f64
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
            let positions = [pair(0.0), pair(0.01)];
            let (start, moved) = (&positions[0], &positions[1]);
            let cold = {
                solver.reset();
                solver.solve(start, &ratios, 1e-8, 200).expect("cold solve")
            };
            // Warm iterations: the larger of the two directions of the move.
            let warm = {
                let a = solver.solve(moved, &ratios, 1e-8, 200).expect("warm solve");
                let b = solver.solve(start, &ratios, 1e-8, 200).expect("warm solve");
                a.iterations.max(b.iterations)
            };
            // Interleaved: every repetition times all batches back to back, so a burst of load
            // hits them alike; the minimum of each over the repetitions is reported.
            // Times: operator, cold, cold with full set-up, warm, full set-up, warm set-up,
            // V(1,1) cycle, BiCGStab preconditioner with the operator, vector update, inner product.
            let mut t = [f64::INFINITY; 10];
            // Operator, vector update and inner product: batches of about 2 ms.
            let reps = (500_000 / (n * n)).max(1) * 4;
            let case_start = now(clock);
            let mut repeat = 0;
            while repeat < REPEATS || now(clock) - case_start < CASE_SECONDS {
                repeat += 1;
                let m = [
                    batch(clock, reps, |_| solver.apply_operator_once()),
                    batch(clock, 1, |_| {
                        solver.reset();
                        solver.solve(start, &ratios, 1e-8, 200).expect("cold solve");
                    }),
                    batch(clock, 1, |_| {
                        solver.reset();
                        solver.bench_invalidate();
                        solver.solve(start, &ratios, 1e-8, 200).expect("cold solve");
                    }),
                    batch(clock, 2, |k| {
                        let p = &positions[(k + 1) % 2];
                        solver.solve(p, &ratios, 1e-8, 200).expect("warm solve");
                    }),
                    batch(clock, 1, |_| solver.bench_full_setup(start, &ratios)),
                    batch(clock, 2, |k| {
                        solver.bench_setup(&positions[(k + 1) % 2], &ratios)
                    }),
                    batch(clock, 2, |_| solver.bench_vcycle()),
                    batch(clock, 2, |_| solver.bench_preconditioner()),
                    batch(clock, reps, |_| solver.bench_vector_pass()),
                    batch(clock, reps, |_| {
                        std::hint::black_box(solver.bench_dot());
                    }),
                ];
                for (t, m) in t.iter_mut().zip(m) {
                    *t = t.min(m);
                }
                // Leave the solver solved at `start` for the next repetition.
                solver.solve(start, &ratios, 1e-8, 200).expect("re-solve");
            }
            let op = t[0];
            println!(
                "| {n}^2 | {label} | {:.3} | {} | {:.0} | {:.0} | {} | {:.0} |",
                op * 1e3,
                cold.iterations,
                t[1] / op,
                t[2] / op,
                warm,
                t[3] / op
            );
            split.push(format!(
                "| {n}^2 | {label} | {:.1} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} |",
                t[4] / op,
                t[5] / op,
                t[6] / op,
                t[7] / op,
                t[8] / op,
                t[9] / op
            ));
        }
    }
    println!();
    println!("Cost split in WU (set-up = assembly, hierarchy, right-hand side; warm set-up = incremental, after a 1% move):");
    println!();
    println!("| cells | particles | full set-up | warm set-up | V(1,1) cycle | BiCGStab preconditioner + operator | vector update | inner product |");
    println!("|---|---|---|---|---|---|---|---|");
    for row in split {
        println!("{row}");
    }
}
