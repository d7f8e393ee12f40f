//! Iteration counts of the electric solver for the bench_electric pair (two unit cylinders 3a
//! apart at 30 degrees in the 20a x 20a electrode box): COCG on the ghost-fluid scheme and
//! BiCGStab (cold and warm after a 1% move) on the default scheme, for the permittivity ratios of
//! the benchmark. Counts are exact (independent of load). `ACDEP_BENCH_SIZES` as in
//! bench_electric. Run with `cargo run --release --example mg_counts`.

use acdep::electric::{ElectricBoundary, ElectricSolver, Scheme};
use acdep::geometry::Circle;
use acdep::grid::Grid;
use nalgebra::{Complex, Vector2};

fn pair(shift: f64) -> [Circle; 2] {
    let t = 30f64.to_radians();
    let u = 1.5 * Vector2::new(t.sin(), t.cos());
    let s = Vector2::new(shift, 0.5 * shift);
    [Circle::new(-u + s, 1.0), Circle::new(u - s, 1.0)]
}

fn main() {
    let cases = [
        ("ratio 3", Complex::new(3.0, 0.0)),
        ("ratio 1e4", Complex::new(1e4, 0.0)),
        ("ratio 1e-4", Complex::new(1e-4, 0.0)),
        ("complex", {
            let k = Complex::new(0.8, -0.4);
            (1.0 + k) / (1.0 - k)
        }),
    ];
    let sizes: Vec<usize> = std::env::var("ACDEP_BENCH_SIZES")
        .ok()
        .map(|v| v.split(',').filter_map(|t| t.trim().parse().ok()).collect())
        .unwrap_or_else(|| vec![256, 512, 1024]);
    println!("| case | sizes | COCG ghost-fluid | BiCGStab cold | BiCGStab warm |");
    println!("|---|---|---|---|---|");
    for (label, ratio) in cases {
        let (mut g, mut c, mut w) = (Vec::new(), Vec::new(), Vec::new());
        for &n in &sizes {
            let ratios = [ratio; 2];
            let grid = Grid::centered(n, n, 20.0, 20.0);
            let mut s = ElectricSolver::new(grid, ElectricBoundary::ElectrodeBox);
            s.set_scheme(Scheme::GhostFluid);
            g.push(
                s.solve(&pair(0.0), &ratios, 1e-8, 500)
                    .expect("cocg")
                    .iterations,
            );
            let mut s = ElectricSolver::new(grid, ElectricBoundary::ElectrodeBox);
            c.push(
                s.solve(&pair(0.0), &ratios, 1e-8, 500)
                    .expect("cold")
                    .iterations,
            );
            let a = s
                .solve(&pair(0.01), &ratios, 1e-8, 500)
                .expect("warm")
                .iterations;
            let b = s
                .solve(&pair(0.0), &ratios, 1e-8, 500)
                .expect("warm")
                .iterations;
            w.push(a.max(b));
        }
        let j = |v: &[usize]| {
            v.iter()
                .map(|x| x.to_string())
                .collect::<Vec<_>>()
                .join(" / ")
        };
        let sz = sizes
            .iter()
            .map(|x| x.to_string())
            .collect::<Vec<_>>()
            .join("/");
        println!("| {label} | {sz} | {} | {} | {} |", j(&g), j(&c), j(&w));
    }
}
