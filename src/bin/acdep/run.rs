//! `acdep run [CASE.toml] [--output FILE.csv] [--plot FILE.png]`: the main job. Runs a case (the
//! built-in default case without an argument) for `[run] duration`, writing a trajectory row every
//! `[run] output_interval`, with a progress bar on stderr when it is a terminal.

use acdep::{Case, CaseConfig, Simulation};
use std::io::{IsTerminal, Write};
use std::time::Instant;

const USAGE: &str = "usage: acdep run [CASE.toml] [--output FILE.csv] [--plot FILE.png]";

/// Parses the arguments, runs the case and writes the outputs.
pub fn run(args: &[String]) -> Result<(), String> {
    let mut case_path = None;
    let mut output = String::from("trajectory.csv");
    let mut plot = None;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--output" | "-o" => output = it.next().ok_or(USAGE)?.clone(),
            "--plot" => plot = Some(it.next().ok_or(USAGE)?.clone()),
            "--help" | "-h" => {
                println!("{USAGE}");
                return Ok(());
            }
            s if s.starts_with('-') => return Err(format!("unknown option {s}\n{USAGE}")),
            s if case_path.is_none() => case_path = Some(s.to_string()),
            s => return Err(format!("unexpected argument {s}\n{USAGE}")),
        }
    }
    let config = match &case_path {
        Some(p) => CaseConfig::from_file(p).map_err(|e| e.to_string())?,
        None => CaseConfig::default_case(),
    };
    let case = Case::new(config).map_err(|e| e.to_string())?;
    let duration = case.config().run.duration;
    let interval = case.config().run.output_interval;
    let started = Instant::now();
    let mut sim = Simulation::new(case).map_err(|e| e.to_string())?;
    let n = sim.particle_count();

    let mut csv = String::new();
    csv.push_str("time");
    for i in 0..n {
        for k in ["x", "y", "angle", "u", "v", "omega", "fx", "fy", "torque"] {
            csv.push_str(&format!(",p{i}.{k}"));
        }
    }
    if n == 2 {
        csv.push_str(",pair_angle");
    }
    csv.push('\n');
    let mut trajectories: Vec<Vec<(f64, f64)>> = vec![vec![]; n];
    let mut row = |sim: &Simulation, csv: &mut String| {
        csv.push_str(&format!("{:e}", sim.time()));
        for (i, p) in sim.particles().iter().enumerate() {
            for v in [
                p.x, p.y, p.angle, p.u, p.v, p.omega, p.force_x, p.force_y, p.torque,
            ] {
                csv.push_str(&format!(",{v:e}"));
            }
            trajectories[i].push((p.x, p.y));
        }
        if let Some(a) = sim.pair_angle_degrees() {
            csv.push_str(&format!(",{a}"));
        }
        csv.push('\n');
    };
    row(&sim, &mut csv);
    let progress = std::io::stderr().is_terminal();
    let rows = (duration / interval).ceil() as u64;
    let mut min_gap = sim.min_gap();
    for k in 1..=rows {
        let t = (k as f64 * interval).min(duration);
        sim.advance_to_with(t, |s, r| {
            min_gap = min_gap.min(r.min_gap);
            let _ = s;
        })
        .map_err(|e| format!("at t = {} s: {e}", sim.time()))?;
        row(&sim, &mut csv);
        if progress {
            let done = t / duration;
            let elapsed = started.elapsed().as_secs_f64();
            let left = if done > 0.0 {
                elapsed * (1.0 - done) / done
            } else {
                0.0
            };
            let width = 30;
            let filled = (done * width as f64).round() as usize;
            eprint!(
                "\r[{}{}] {:5.1}%  t = {:.4} s  steps {}  ETA {:.0} s ",
                "#".repeat(filled),
                " ".repeat(width - filled.min(width)),
                100.0 * done,
                t,
                sim.steps_taken(),
                left
            );
            let _ = std::io::stderr().flush();
        }
    }
    if progress {
        eprintln!();
    }
    std::fs::write(&output, csv).map_err(|e| format!("cannot write {output}: {e}"))?;
    let wall = started.elapsed().as_secs_f64();
    let angle = sim
        .pair_angle_degrees()
        .map(|a| format!(", final pair angle {a:.2} deg"))
        .unwrap_or_default();
    println!(
        "acdep run: {} particles, t = {} s in {} steps, {wall:.2} s wall{angle}, smallest gap {:.3e} m; trajectory in {output}",
        n,
        sim.time(),
        sim.steps_taken(),
        min_gap
    );
    if let Some(png) = plot {
        super::plot::write(&sim, &trajectories, &png)?;
        println!("acdep run: plot in {png}");
    }
    Ok(())
}
