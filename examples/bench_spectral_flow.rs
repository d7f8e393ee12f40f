//! Benchmark of the spectral Stokes solver (`acdep::flow::spectral`, `docs/spectral-flow.md`):
//! the per-case set-up (`SpectralStokes::new`: the box bases and their pseudo-inverses) and one
//! grand resistance matrix for the default pair in the 20a box and for 2, 8, 16 and 64 discs in
//! random non-overlapping layouts (gaps >= 0.5a, square box of area fraction 0.15), with the
//! split over the phases, and one mobility solve (`SpectralStokes::mobility`: its time, GMRES
//! iterations and difference from `R^-1 F`); and, in the same run, the immersed-boundary `StokesSolver::resistance`
//! of the default pair at 16 cells per radius (the ratio).
//!
//! `cargo run --release --example bench_spectral_flow [repetitions]` (default 5; the minimum is
//! reported). Times are the thread's CPU time (the `cpu-time` crate), so that a shared machine's
//! waiting for a core does not count.

use acdep::flow::spectral::{Container, SpectralStokes, SpectralStokesOptions};
use acdep::flow::StokesSolver;
use acdep::geometry::Circle;
use acdep::grid::Grid;
use nalgebra::{DMatrix, Vector2};
use std::f64::consts::PI;

fn cpu() -> f64 {
    // The thread's CPU clock (a fresh `ThreadTime` measures from its creation, so keep one).
    thread_local! { static START: cpu_time::ThreadTime = cpu_time::ThreadTime::now(); }
    START.with(|t| t.elapsed().as_secs_f64())
}

/// Random non-overlapping discs (centre distance >= 2.5, i.e. gaps >= 0.5) in a square box of
/// area fraction `phi`; returns the half side and the centres.
fn random_layout(n: usize, phi: f64, seed: u64) -> (f64, Vec<Vector2<f64>>) {
    let half = (n as f64 * PI / phi).sqrt() / 2.0;
    let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut u = || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut c: Vec<Vector2<f64>> = Vec::new();
    while c.len() < n {
        let p = Vector2::new(
            (2.0 * u() - 1.0) * (half - 1.5),
            (2.0 * u() - 1.0) * (half - 1.5),
        );
        if c.iter().all(|q| (p - q).norm() >= 2.5) {
            c.push(p);
        }
    }
    (half, c)
}

/// Set-up time (with every box level's operator), the minimum time of one resistance matrix over
/// `reps` and its phase split.
fn bench(label: &str, half: f64, centers: &[Vector2<f64>], reps: usize) -> f64 {
    let n = centers.len();
    let t0 = cpu();
    let mut s = SpectralStokes::new(
        Container::Box {
            half_width: half,
            half_height: half,
        },
        &vec![1.0; n],
        SpectralStokesOptions::default(),
    )
    .expect("solver");
    // Every box level's operator, which a run builds on its first use, is set-up here: the
    // 64-disc case is timed once, and its first solve would otherwise include the wall and
    // corner levels' factorisations.
    s.build_box_operators().expect("box operators");
    let setup = cpu() - t0;
    let mut r = DMatrix::zeros(3 * n, 3 * n);
    let (mut best, mut phases) = (f64::INFINITY, [0.0; 5]);
    let mut clock = cpu;
    for _ in 0..reps {
        let t = cpu();
        let p = s
            .phase_times(centers, &mut r, &mut clock)
            .expect("resistance");
        let total = cpu() - t;
        if total < best {
            best = total;
            phases = p;
        }
    }
    let max_order = s.orders().iter().max().copied().unwrap_or(0);
    let asym = (&r - r.transpose()).abs().max() / r.abs().max();
    // One mobility solve for loads of every direction (force and torque of unit order, varying
    // from disc to disc), against R^-1 of the same loads.
    let loads: Vec<f64> = (0..3 * n)
        .map(|i| ((i * 7 + 3) % 11) as f64 / 5.5 - 1.0)
        .collect();
    let reference = r
        .clone()
        .lu()
        .solve(&nalgebra::DVector::from_column_slice(&loads))
        .expect("R is regular");
    let mut velocities = vec![0.0; 3 * n];
    let (mut mob_best, mut gmres) = (f64::INFINITY, 0);
    for _ in 0..reps {
        let t = cpu();
        let st = s
            .mobility(centers, &loads, &mut velocities)
            .expect("mobility");
        mob_best = mob_best.min(cpu() - t);
        gmres = st.iterations;
    }
    let scale = reference.amax();
    let mob_err = velocities
        .iter()
        .zip(reference.iter())
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max)
        / scale;
    println!(
        "| {label} | {n} | {:.1} | {:.0} | {:.3} | {:.2} / {:.2} / {:.2} / {:.2} / {:.2} | {max_order} | {} | {asym:.1e} | {:.3} | {gmres} | {mob_err:.1e} |",
        2.0 * half,
        setup * 1e3,
        best * 1e3,
        phases[0] * 1e3,
        phases[1] * 1e3,
        phases[2] * 1e3,
        phases[3] * 1e3,
        phases[4] * 1e3,
        s.low_unknowns(),
        mob_best * 1e3,
    );
    best
}

fn main() {
    let reps: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(5);
    println!("CPU times (ms); phases: plan + images / near clusters / far pairs / box correction / dense solve");
    println!();
    println!("| case | N | box side (a) | set-up | resistance | phases | max order | low unknowns | asymmetry | mobility | GMRES iterations | mobility - R^-1 F |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    let s45 = 0.5f64.sqrt();
    let pair = [
        Vector2::new(-1.5 * s45, -1.5 * s45),
        Vector2::new(1.5 * s45, 1.5 * s45),
    ];
    let spectral_pair = bench("default pair", 10.0, &pair, reps.max(20));
    for n in [2, 8, 16, 64] {
        let (half, c) = random_layout(n, 0.15, 7);
        bench(
            "random, area fraction 0.15",
            half,
            &c,
            if n > 16 { 1 } else { reps },
        );
    }
    // The immersed-boundary solver for the default pair at 16 cells per radius (320^2 cells),
    // tolerance 1e-8, cold start.
    let mut dns = StokesSolver::new(Grid::centered(320, 320, 20.0, 20.0), 2);
    let circles = [Circle::new(pair[0], 1.0), Circle::new(pair[1], 1.0)];
    let mut r = DMatrix::zeros(6, 6);
    let t = cpu();
    dns.resistance(&circles, 1e-8, 500, &mut r).expect("dns");
    let dns_time = cpu() - t;
    println!();
    println!(
        "dns StokesSolver::resistance, default pair, 16 cells per radius: {:.1} ms = {:.0} x the spectral solver",
        dns_time * 1e3,
        dns_time / spectral_pair
    );
}
