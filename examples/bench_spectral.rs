//! The `"spectral"` fidelity against `"dns"`, in one process (issue 12's benchmark):
//!
//! 1. one configuration: the DEP loads plus the grand resistance matrix, and the DEP loads plus
//!    the velocities by the direct mobility solve, through the fidelity interface
//!    (`acdep::fidelity::Model`), for 2, 8, 16 and 64 particles in random layouts (gaps of at
//!    least 0.5a between particles and to the walls, area fraction about 10 %), the per-case
//!    set-up separately, with the growth of each with N; `"dns"` at 16 cells per radius for 2
//!    and 8 particles;
//! 2. the first steps of a run of the same layouts with `[solver] mobility = "resistance"` and
//!    `"direct"` (thread CPU per step);
//! 3. the default case's whole run (0.5 s simulated) in both fidelities, wall and thread CPU
//!    time, with the set-up (`Simulation::new`) apart.
//!
//! Times are wall-clock medians and, for the one-configuration rows, also the minimum thread CPU
//! time over the repeats (the `cpu-time` crate): on a shared machine the CPU time leaves out the
//! waiting for a core that inflates the wall time, so it is the figure to compare between runs.
//!
//! `cargo run --release --example bench_spectral` (about a minute on 2 idle cores, most of it the
//! `"dns"` run); `-- --quick` leaves out the `"dns"` whole run.

use acdep::config::{Fidelity, MobilitySolve};
use acdep::fidelity::{self, MaterialResponse, Model};
use acdep::geometry::Circle;
use acdep::particles::ContactModel;
use acdep::{Case, CaseConfig, Simulation};
use nalgebra::{Complex, DMatrix, Vector2, Vector3};
use std::time::Instant;

/// Deterministic uniform numbers in [0, 1) (64-bit LCG, top 53 bits).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// A case of `n` particles of radius 5 um ("+" and "-" alternating) at random in a square box
/// with about 10 % area fraction (the default 20a box for 2 particles, with the default pair).
fn case(n: usize, fidelity: Fidelity) -> Case {
    let mut cfg = CaseConfig::default_case();
    cfg.model.fidelity = fidelity;
    let a = cfg.particles[0].radius;
    if n > 2 {
        let half = (std::f64::consts::PI * n as f64 / 0.1).sqrt() * 0.5;
        let half = half.ceil().max(10.0);
        cfg.domain.width = 2.0 * half * a;
        cfg.domain.height = 2.0 * half * a;
        let template = cfg.particles[0].clone();
        let mut rng = Lcg(12345 + n as u64);
        let reach = half - 1.5;
        let mut centers: Vec<Vector2<f64>> = Vec::new();
        while centers.len() < n {
            let p = Vector2::new(
                (2.0 * rng.next() - 1.0) * reach,
                (2.0 * rng.next() - 1.0) * reach,
            );
            if centers.iter().all(|q| (p - q).norm() >= 2.5) {
                centers.push(p);
            }
        }
        cfg.particles = centers
            .iter()
            .enumerate()
            .map(|(k, c)| {
                let mut p = template.clone();
                p.x = c.x * a;
                p.y = c.y * a;
                p.conductivity = if k % 2 == 0 { 1e-2 } else { 2e-4 };
                p
            })
            .collect();
    }
    Case::new(cfg).expect("benchmark case is valid")
}

fn cpu() -> f64 {
    // The thread's CPU clock (a fresh `ThreadTime` measures from its creation, so keep one).
    thread_local! { static START: cpu_time::ThreadTime = cpu_time::ThreadTime::now(); }
    START.with(|t| t.elapsed().as_secs_f64())
}

/// Times of one configuration (DEP loads + resistance) over `reps` repeats.
struct ConfigurationTime {
    /// Set-up (wall).
    setup: f64,
    /// Median wall time of the loads and of loads + resistance.
    loads: f64,
    total: f64,
    /// Minimum thread CPU time of the loads and of loads + resistance.
    loads_cpu: f64,
    total_cpu: f64,
    /// Loads + the direct mobility solve (`Model::mobility`, `"spectral"` only): median wall
    /// time and minimum thread CPU time.
    mobility: Option<(f64, f64)>,
}

/// Set-up time and the times of one configuration (DEP loads + resistance) over `reps`.
fn configuration_time(case: &Case, reps: usize) -> ConfigurationTime {
    let cfg = case.config();
    let a = case.scales().length;
    let f = cfg.field.frequency;
    let fluid = acdep::electric::materials::Material {
        relative_permittivity: cfg.fluid.relative_permittivity,
        conductivity: cfg.fluid.conductivity,
    };
    let circles: Vec<Circle> = cfg
        .particles
        .iter()
        .map(|p| Circle::new(Vector2::new(p.x / a, p.y / a), p.radius / a))
        .collect();
    let materials: Vec<_> = cfg
        .particles
        .iter()
        .map(|p| acdep::electric::materials::Material {
            relative_permittivity: p.relative_permittivity,
            conductivity: p.conductivity,
        })
        .collect();
    let cm: Vec<Complex<f64>> = materials.iter().map(|m| m.cm_factor(&fluid, f)).collect();
    let ratio: Vec<Complex<f64>> = materials
        .iter()
        .map(|m| m.permittivity(f) / fluid.permittivity(f))
        .collect();
    let n = circles.len();
    let t0 = Instant::now();
    let mut model: Box<dyn Model> =
        fidelity::for_case(case, ContactModel::for_case(case).range).expect("model builds");
    let setup = t0.elapsed().as_secs_f64();
    let mut loads = vec![Vector3::zeros(); n];
    let mut r = DMatrix::zeros(3 * n, 3 * n);
    let mut velocities = vec![Vector3::zeros(); n];
    let (mut electric, mut total, mut mobility) = (Vec::new(), Vec::new(), Vec::new());
    let (mut electric_cpu, mut total_cpu, mut mobility_cpu) =
        (f64::INFINITY, f64::INFINITY, f64::INFINITY);
    let response = MaterialResponse {
        frequency: f,
        cm: &cm,
        permittivity_ratio: &ratio,
    };
    for _ in 0..reps {
        let (t0, c0) = (Instant::now(), cpu());
        model
            .dep_loads(&circles, response, &mut loads)
            .expect("loads");
        let (t1, c1) = (Instant::now(), cpu());
        model.resistance(&circles, &mut r).expect("resistance");
        let (t2, c2) = (Instant::now(), cpu());
        electric.push((t1 - t0).as_secs_f64());
        total.push((t2 - t0).as_secs_f64());
        electric_cpu = electric_cpu.min(c1 - c0);
        total_cpu = total_cpu.min(c2 - c0);
        // The same configuration again, its velocities by the direct mobility solve instead
        // (the loads are evaluated again, so that both totals include them).
        let (t0, c0) = (Instant::now(), cpu());
        model
            .dep_loads(&circles, response, &mut loads)
            .expect("loads");
        if let Some(solved) = model.mobility(&circles, &loads, &mut velocities) {
            solved.expect("mobility");
            mobility.push((t0.elapsed().as_secs_f64(), cpu() - c0));
        }
    }
    let mobility = (!mobility.is_empty()).then(|| {
        mobility_cpu = mobility.iter().map(|m| m.1).fold(mobility_cpu, f64::min);
        let mut wall: Vec<f64> = mobility.iter().map(|m| m.0).collect();
        wall.sort_by(f64::total_cmp);
        (wall[wall.len() / 2], mobility_cpu)
    });
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    ConfigurationTime {
        setup,
        loads: median(&mut electric),
        total: median(&mut total),
        loads_cpu: electric_cpu,
        total_cpu,
        mobility,
    }
}

/// Times of the default case's whole run (0.5 s simulated).
struct WholeRun {
    /// Wall and thread CPU time (s) of `Simulation::new` (the set-up and the first evaluation).
    setup: f64,
    setup_cpu: f64,
    /// Wall and thread CPU time (s) of the whole run, set-up included (the solvers are
    /// single-threaded, so the CPU time is the work without the waiting for a core).
    total: f64,
    total_cpu: f64,
    steps: u64,
}

fn whole_run(fidelity: Fidelity) -> WholeRun {
    let (t0, c0) = (Instant::now(), cpu());
    let mut sim = Simulation::new(case(2, fidelity)).expect("default case");
    let (t1, c1) = (Instant::now(), cpu());
    sim.advance_to(0.5).expect("run");
    WholeRun {
        setup: (t1 - t0).as_secs_f64(),
        setup_cpu: c1 - c0,
        total: t0.elapsed().as_secs_f64(),
        total_cpu: cpu() - c0,
        steps: sim.steps_taken(),
    }
}

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    println!(
        "One configuration (DEP loads + grand resistance, or DEP loads + direct mobility solve): \
         wall time, median of repeats, and thread CPU time, minimum of repeats (ms)"
    );
    println!("| fidelity | particles | set-up (ms) | loads (ms) | loads + resistance (ms) | loads + mobility (ms) | loads CPU (ms) | loads + resistance CPU (ms) | loads + mobility CPU (ms) |");
    println!("|---|---|---|---|---|---|---|---|---|");
    let mut spectral = Vec::new();
    for n in [2usize, 8, 16, 64] {
        let reps = if n <= 16 { 21 } else { 5 };
        let t = configuration_time(&case(n, Fidelity::Spectral), reps);
        let (mobility, mobility_cpu) = t.mobility.expect("spectral has a mobility solve");
        spectral.push((n, t.total, t.total_cpu, mobility_cpu));
        println!(
            "| spectral | {n} | {:.1} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} |",
            1e3 * t.setup,
            1e3 * t.loads,
            1e3 * t.total,
            1e3 * mobility,
            1e3 * t.loads_cpu,
            1e3 * t.total_cpu,
            1e3 * mobility_cpu,
        );
    }
    for n in [2usize, 8] {
        let t = configuration_time(&case(n, Fidelity::Dns), 3);
        let row = spectral.iter().find(|r| r.0 == n).expect("row");
        println!(
            "| dns 16 cpr | {n} | {:.1} | {:.1} | {:.1} (x{:.0} spectral) | - | {:.1} | {:.1} (x{:.0} spectral) | - |",
            1e3 * t.setup,
            1e3 * t.loads,
            1e3 * t.total,
            t.total / row.1,
            1e3 * t.loads_cpu,
            1e3 * t.total_cpu,
            t.total_cpu / row.2
        );
    }
    let growth = |a: usize, b: usize, time: fn(&(usize, f64, f64, f64)) -> f64| {
        let (ta, tb) = (time(&spectral[a]), time(&spectral[b]));
        let ratio = tb / ta;
        let exponent = ratio.ln() / (spectral[b].0 as f64 / spectral[a].0 as f64).ln();
        format!("x{ratio:.1} (N^{exponent:.2})")
    };
    for (label, time) in [
        (
            "loads + resistance",
            (|r| r.2) as fn(&(usize, f64, f64, f64)) -> f64,
        ),
        ("loads + mobility", |r| r.3),
    ] {
        println!(
            "\nGrowth of the CPU time of {label}: 2 -> 64 particles {}, 8 -> 16 {}, 16 -> 64 {} \
             (quadratic: x16; the layouts' box grows with N)",
            growth(0, 3, time),
            growth(1, 2, time),
            growth(2, 3, time),
        );
    }
    println!(
        "\nSteps of the dynamics, [solver] mobility = \"resistance\" (the matrix computed, reused \
         and extrapolated) against \"direct\", the same random layouts: thread CPU time per step \
         after the set-up (ms), over the first steps"
    );
    println!("| particles | steps | resistance (ms per step) | direct (ms per step) | resistance / direct |");
    println!("|---|---|---|---|---|");
    for (n, steps) in [(2usize, 125), (8, 40), (16, 40), (64, 10)] {
        let per_step = |mobility: MobilitySolve| {
            let mut cfg = case(n, Fidelity::Spectral).config().clone();
            cfg.solver.mobility = mobility;
            let mut sim = Simulation::new(Case::new(cfg).expect("valid")).expect("case");
            let c0 = cpu();
            for _ in 0..steps {
                sim.step().expect("step");
            }
            (cpu() - c0) / steps as f64
        };
        let (r, d) = (
            per_step(MobilitySolve::Resistance),
            per_step(MobilitySolve::Direct),
        );
        println!(
            "| {n} | {steps} | {:.2} | {:.2} | {:.2} |",
            1e3 * r,
            1e3 * d,
            r / d
        );
    }
    println!(
        "\nDefault case, 0.5 s simulated, whole run (s): wall and thread CPU, set-up \
         (Simulation::new) included"
    );
    println!("| fidelity | wall | CPU | set-up wall | set-up CPU | steps | CPU per step after set-up (ms) |");
    println!("|---|---|---|---|---|---|---|");
    let row = |name: &str, r: &WholeRun| {
        println!(
            "| {name} | {:.3} | {:.3} | {:.3} | {:.3} | {} | {:.3} |",
            r.total,
            r.total_cpu,
            r.setup,
            r.setup_cpu,
            r.steps,
            1e3 * (r.total_cpu - r.setup_cpu) / r.steps as f64
        )
    };
    let s = whole_run(Fidelity::Spectral);
    row("spectral", &s);
    if !quick {
        let d = whole_run(Fidelity::Dns);
        row("dns 16 cpr", &d);
        println!(
            "dns / spectral: x{:.0} (wall), x{:.0} (CPU)",
            d.total / s.total,
            d.total_cpu / s.total_cpu
        );
    }
}
