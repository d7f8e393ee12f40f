//! Electric solver benchmark (issue 2, item 5): cold solve to a relative residual of 1e-8 and a
//! warm re-solve after the particles move by 1% of a radius, for 256^2, 512^2 and 1024^2 cells,
//! in work units (solve time / time of one operator application, both measured in this run).
//!
//! Run with `cargo run --release --example bench_electric`.

use acdep::electric::{ElectricBoundary, ElectricSolver};
use acdep::geometry::Circle;
use acdep::grid::Grid;
use nalgebra::{Complex, Vector2};
use std::time::Instant;

fn pair(shift: f64) -> [Circle; 2] {
    // d = 3a at 30 degrees to the field, in a 20a x 20a electrode box.
    let t = 30f64.to_radians();
    let u = 1.5 * Vector2::new(t.sin(), t.cos());
    let s = Vector2::new(shift, 0.5 * shift);
    [Circle::new(-u + s, 1.0), Circle::new(u - s, 1.0)]
}

fn main() {
    let cases = [
        ("K = 0.5 (eps ratio 3)", Complex::new(3.0, 0.0)),
        ("conductive, ratio 1e4", Complex::new(1e4, 0.0)),
        ("insulating, ratio 1e-4", Complex::new(1e-4, 0.0)),
        ("complex, K = 0.8 - 0.4i", {
            let k = Complex::new(0.8, -0.4);
            (1.0 + k) / (1.0 - k)
        }),
    ];
    println!("| cells | particles | op apply (ms) | cold iters | cold WU | warm iters | warm WU |");
    println!("|---|---|---|---|---|---|---|");
    for n in [256usize, 512, 1024] {
        for (label, ratio) in cases {
            if n > 512 && label != cases[0].0 {
                continue;
            }
            let grid = Grid::centered(n, n, 20.0, 20.0);
            let mut solver = ElectricSolver::new(grid, ElectricBoundary::ElectrodeBox);
            let ratios = [ratio; 2];
            let start = pair(0.0);
            // Assemble once, then time the operator application.
            solver
                .solve(&start, &ratios, 1e-2, 100)
                .expect("warm-up solve");
            let reps = (4_000_000 / (n * n)).max(3);
            let t0 = Instant::now();
            for _ in 0..reps {
                solver.apply_operator_once();
            }
            let op = t0.elapsed().as_secs_f64() / reps as f64;
            let t0 = Instant::now();
            solver
                .solve(&start, &ratios, 1e300, 100)
                .expect("assembly only");
            let asm = t0.elapsed().as_secs_f64();
            if std::env::var("GFM").is_ok() {
                solver.set_scheme(acdep::electric::Scheme::GhostFluid);
            }
            solver.reset();
            let t0 = Instant::now();
            let cold = solver
                .solve(&start, &ratios, 1e-8, 200)
                .unwrap_or_else(|e| {
                    println!("{e}");
                    Default::default()
                });
            let cold_t = t0.elapsed().as_secs_f64();
            let moved = pair(0.01);
            let t0 = Instant::now();
            let warm = solver
                .solve(&moved, &ratios, 1e-8, 200)
                .expect("warm solve");
            let warm_t = t0.elapsed().as_secs_f64();
            println!(
                "| {n}^2 | {label} | {:.3} | {} | {:.1} | {} | {:.1} | asm {:.1}",
                op * 1e3,
                cold.iterations,
                cold_t / op,
                warm.iterations,
                warm_t / op,
                asm / op
            );
        }
    }
}
