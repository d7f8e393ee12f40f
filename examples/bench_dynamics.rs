//! Timing table of the coupled stepper: steps per second and the cost split of a step (electric
//! solve + Maxwell stress, Stokes resistance, everything else) for 2, 3 and 8 particles at 16 and
//! 32 cells per radius on the `"dns"` fidelity, and the default case's wall time in `"dns"` and
//! `"dipole"`; each `"dns"` row also with `[solver] electric_warm_start`.
//!
//! `cargo run --release --example bench_dynamics` (a few steps per configuration, a few minutes
//! on 2 cores); `-- --quick` only 16 cells per radius; `ACDEP_BENCH_FULL=1` also times the whole
//! default case (0.5 s of simulated time) in `"dns"`.

use acdep::config::{DipoleInteractions, Fidelity};
use acdep::{Case, CaseConfig, Simulation};
use std::time::Instant;

fn layout(n: usize) -> Vec<(f64, f64, f64)> {
    let a = 5e-6;
    match n {
        2 => CaseConfig::default_case()
            .particles
            .iter()
            .map(|p| (p.x, p.y, p.conductivity))
            .collect(),
        3 => vec![
            (-7.5e-6, -4.33e-6, 1e-2),
            (7.5e-6, -4.33e-6, 2e-4),
            (0.0, 8.66e-6, 1e-2),
        ],
        _ => (0..n)
            .map(|k| {
                let (i, j) = ((k % 4) as f64 - 1.5, (k / 4) as f64 - 0.5);
                let s = if k % 2 == 0 { 1e-2 } else { 2e-4 };
                (3.2 * a * i, 3.2 * a * j, s)
            })
            .collect(),
    }
}

fn case(n: usize, cpr: f64, fidelity: Fidelity, warm: bool) -> Case {
    let mut cfg = CaseConfig::default_case();
    cfg.model.fidelity = fidelity;
    cfg.domain.cells_per_radius = Some(cpr);
    cfg.solver.electric_warm_start = warm;
    let template = cfg.particles[0].clone();
    cfg.particles = layout(n)
        .into_iter()
        .map(|(x, y, s)| {
            let mut p = template.clone();
            p.x = x;
            p.y = y;
            p.conductivity = s;
            p
        })
        .collect();
    Case::new(cfg).expect("benchmark case is valid")
}

/// Set-up time, steps per second, the phase split (s) and the resistance reuses of `steps` steps.
struct Timing {
    setup: f64,
    steps_per_second: f64,
    split: [f64; 3],
    reused: usize,
}

fn time_steps(c: Case, steps: usize) -> Timing {
    let t0 = Instant::now();
    let mut sim = Simulation::new(c).expect("set-up");
    let setup = t0.elapsed().as_secs_f64();
    let mut split = [0.0; 3];
    let mut reused = 0;
    let t1 = Instant::now();
    for _ in 0..steps {
        let r = sim.step().expect("step");
        for (acc, s) in split.iter_mut().zip(r.seconds) {
            *acc += s;
        }
        reused += (r.mobility.iterations == 0) as usize;
    }
    Timing {
        setup,
        steps_per_second: steps as f64 / t1.elapsed().as_secs_f64(),
        split,
        reused,
    }
}

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let steps = 4;
    println!("acdep coupled stepper, dns fidelity, {steps} steps after set-up per row");
    println!("(warm: `[solver] electric_warm_start = true`, timed right after the cold row)");
    println!("| particles | cells/radius | grid | set-up (s) | steps/s | electric % | flow % | other % | resistance reuses | warm steps/s | warm / cold |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    let cprs: &[f64] = if quick { &[16.0] } else { &[16.0, 32.0] };
    for &cpr in cprs {
        for n in [2, 3, 8] {
            let c = case(n, cpr, Fidelity::Dns, false);
            let (nx, ny) = c.grid_cells();
            let cold = time_steps(c, steps);
            let warm = time_steps(case(n, cpr, Fidelity::Dns, true), steps);
            let total: f64 = cold.split.iter().sum();
            println!(
                "| {n} | {cpr} | {nx}x{ny} | {:.2} | {:.3} | {:.0} | {:.0} | {:.0} | {}/{steps} | {:.3} | {:.2} |",
                cold.setup,
                cold.steps_per_second,
                100.0 * cold.split[0] / total,
                100.0 * cold.split[1] / total,
                100.0 * cold.split[2] / total,
                cold.reused,
                warm.steps_per_second,
                warm.steps_per_second / cold.steps_per_second
            );
        }
    }
    // The default case to t = 0.5 s.
    let run = |fidelity: Fidelity, interactions: DipoleInteractions, warm: bool| {
        let mut cfg = CaseConfig::default_case();
        cfg.model.fidelity = fidelity;
        cfg.model.dipole_interactions = interactions;
        cfg.solver.electric_warm_start = warm;
        let t0 = Instant::now();
        let mut sim = Simulation::new(Case::new(cfg).unwrap()).unwrap();
        let mut aligned = None;
        while sim.time() < 0.5 {
            sim.step().unwrap();
            if aligned.is_none() && sim.pair_angle_degrees().unwrap() > 88.0 {
                aligned = Some((sim.time(), t0.elapsed().as_secs_f64()));
            }
        }
        (t0.elapsed().as_secs_f64(), sim.steps_taken(), aligned)
    };
    for (label, interactions) in [
        ("dipole", DipoleInteractions::Isolated),
        ("dipole with box corrections", DipoleInteractions::Box),
    ] {
        let (wall, steps, aligned) = run(Fidelity::Dipole, interactions, false);
        println!(
            "default case, {label}: {wall:.3} s wall for 0.5 s ({steps} steps); within 2 deg of 90 at t = {:.4} s after {:.3} s wall",
            aligned.map_or(f64::NAN, |a| a.0),
            aligned.map_or(f64::NAN, |a| a.1)
        );
    }
    if std::env::var("ACDEP_BENCH_FULL").is_ok_and(|v| v == "1") {
        for (label, warm) in [("dns", false), ("dns, electric warm start", true)] {
            let (wall, steps, aligned) = run(Fidelity::Dns, DipoleInteractions::Isolated, warm);
            println!(
                "default case, {label}: {wall:.1} s wall for 0.5 s ({steps} steps); within 2 deg of 90 at t = {:.4} s after {:.1} s wall",
                aligned.map_or(f64::NAN, |a| a.0),
                aligned.map_or(f64::NAN, |a| a.1)
            );
        }
    }
}
