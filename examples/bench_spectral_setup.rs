//! The spectral Stokes solver's per-case set-up (docs/spectral-flow.md "Cost"): thread CPU time
//! of `SpectralStokes::new` for the default case's box and discs, and of the first resistance
//! matrix that uses each box-correction level (bulk, wall, corner, a mirrored corner) against
//! the same matrix again (the difference is that level's first-use cost: zero where `new`
//! factorises every level, as before the lazy levels); then `Simulation::new` of the default
//! spectral case (set-up plus the first evaluation).
//!
//! Uses only the public API, so the same file times any version of the solver.
//! `cargo run --release --example bench_spectral_setup` (a few seconds).

use acdep::config::Fidelity;
use acdep::flow::spectral::{Container, SpectralStokes, SpectralStokesOptions};
use acdep::{Case, CaseConfig, Simulation};
use nalgebra::{DMatrix, Vector2};

fn cpu() -> f64 {
    // The thread's CPU clock (a fresh `ThreadTime` measures from its creation, so keep one).
    thread_local! { static START: cpu_time::ThreadTime = cpu_time::ThreadTime::now(); }
    START.with(|t| t.elapsed().as_secs_f64())
}

fn main() {
    let mut cfg = CaseConfig::default_case();
    cfg.model.fidelity = Fidelity::Spectral;
    let case = Case::new(cfg).expect("default case");
    let a = case.scales().length;
    let domain = case.box_domain();
    let (hw, hh) = (domain.half_width, domain.half_height);
    let cfg = case.config();
    let radii: Vec<f64> = cfg.particles.iter().map(|p| p.radius / a).collect();
    let pair: Vec<Vector2<f64>> = cfg
        .particles
        .iter()
        .map(|p| Vector2::new(p.x / a, p.y / a))
        .collect();
    let options = SpectralStokesOptions {
        tolerance: cfg.solver.spectral_tolerance,
        max_order: cfg.solver.spectral_max_order,
    };
    // Disc 0 moved next to a wall (gap 0.5a, mid-wall), into corner 0 (centre 1.5a from both
    // walls) and into the opposite corner (its basis is the mirror image of corner 0's).
    let near = |z: Vector2<f64>| vec![z, pair[1]];
    let r0 = radii[0];
    let layouts: [(&str, Vec<Vector2<f64>>); 4] = [
        ("bulk (the default pair)", pair.clone()),
        ("wall", near(Vector2::new(0.0, -hh + r0 + 0.5))),
        (
            "corner 0",
            near(Vector2::new(-hw + r0 + 0.5, -hh + r0 + 0.5)),
        ),
        (
            "corner 2 (mirror of 0)",
            near(Vector2::new(hw - r0 - 0.5, hh - r0 - 0.5)),
        ),
    ];
    let reps = 5;
    let n = radii.len();
    let mut r = DMatrix::zeros(3 * n, 3 * n);
    let mut new_cpu = f64::INFINITY;
    let mut cold = [f64::INFINITY; 4];
    let mut warm = [f64::INFINITY; 4];
    for _ in 0..reps {
        let c0 = cpu();
        let mut solver = SpectralStokes::new(
            Container::Box {
                half_width: hw,
                half_height: hh,
            },
            &radii,
            options,
        )
        .expect("solver");
        new_cpu = new_cpu.min(cpu() - c0);
        for (l, (_, centres)) in layouts.iter().enumerate() {
            let c0 = cpu();
            solver.resistance(centres, &mut r).expect("resistance");
            let c1 = cpu();
            solver.resistance(centres, &mut r).expect("resistance");
            let c2 = cpu();
            cold[l] = cold[l].min(c1 - c0);
            warm[l] = warm[l].min(c2 - c1);
        }
    }
    println!(
        "Spectral Stokes set-up, default box ({:.0}a x {:.0}a), {n} discs: thread CPU, minimum of {reps} (ms)",
        2.0 * hw,
        2.0 * hh
    );
    println!("| step | first R (ms) | same R again (ms) | first use (ms) |");
    println!("|---|---|---|---|");
    println!("| SpectralStokes::new | {:.2} | | |", 1e3 * new_cpu);
    for (l, (name, _)) in layouts.iter().enumerate() {
        println!(
            "| R, disc 0 in the {name} | {:.2} | {:.2} | {:.2} |",
            1e3 * cold[l],
            1e3 * warm[l],
            1e3 * (cold[l] - warm[l])
        );
    }
    let mut sim_cpu = f64::INFINITY;
    for _ in 0..reps {
        let c0 = cpu();
        let sim = Simulation::new(case.clone()).expect("simulation");
        sim_cpu = sim_cpu.min(cpu() - c0);
        drop(sim);
    }
    println!(
        "\nSimulation::new of the default spectral case (set-up and the first evaluation): {:.2} ms CPU",
        1e3 * sim_cpu
    );
}
