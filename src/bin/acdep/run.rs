//! `acdep run`: the main job. Runs a case (the built-in default case without an argument) for
//! `[run] duration`, streaming a trajectory row every `[run] output_interval` (flushed at once,
//! so that an interrupted or killed run keeps every row up to its last), with progress on
//! stderr, and optionally a figure and VTK field frames.
//!
//! Every output path is checked before the first solve. SIGINT, SIGTERM and SIGHUP end the run
//! after the row in progress (the stepper is not stopped inside an output interval: that would
//! change its step sequence), with status 130; a second signal exits at once.

use crate::cli::RunArgs;
use crate::fields::Frames;
use crate::output::{self, case_label, Failure, Outcome, Sink};
use crate::progress::Progress;
use acdep::Simulation;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

/// Exit status of a run stopped by a signal (128 + SIGINT, the shell convention).
const INTERRUPTED: i32 = 130;

/// The CSV header: SI units in every name, angles in degrees (module docs of `cli`).
fn header(n: usize) -> String {
    let mut h = String::from("time_s");
    for i in 0..n {
        for k in [
            "x_m",
            "y_m",
            "angle_deg",
            "u_m_per_s",
            "v_m_per_s",
            "omega_deg_per_s",
            "fx_n_per_m",
            "fy_n_per_m",
            "torque_n",
        ] {
            h.push_str(&format!(",p{i}.{k}"));
        }
    }
    if n == 2 {
        h.push_str(",pair_angle_deg");
    }
    h.push_str(",min_gap_m,active_contacts");
    h.push('\n');
    h
}

/// One CSV row of the simulation's current state (`{:e}`: the shortest text that reads back
/// as the same double).
fn row(sim: &Simulation, line: &mut String) {
    line.clear();
    line.push_str(&format!("{:e}", sim.time()));
    for p in sim.particles() {
        for v in [
            p.x,
            p.y,
            p.angle.to_degrees(),
            p.u,
            p.v,
            p.omega.to_degrees(),
            p.force_x,
            p.force_y,
            p.torque,
        ] {
            line.push_str(&format!(",{v:e}"));
        }
    }
    if let Some(a) = sim.pair_angle_degrees() {
        line.push_str(&format!(",{a:e}"));
    }
    line.push_str(&format!(",{:e},{}", sim.min_gap(), sim.active_contacts()));
    line.push('\n');
}

/// The figure format of a plot path, from its extension.
pub fn plot_format(path: &Path) -> Result<crate::plot::Format, Failure> {
    match path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase())
        .as_deref()
    {
        Some("png") => Ok(crate::plot::Format::Png),
        Some("svg") => Ok(crate::plot::Format::Svg),
        _ => Err(Failure::Usage(format!(
            "--plot {}: the figure must be a .png or a .svg file",
            path.display()
        ))),
    }
}

/// Runs `acdep run`.
pub fn run(args: RunArgs) -> Outcome {
    let label = case_label(args.case.as_deref());
    // Everything the user asked for is checked before the first solve.
    let plot = match &args.plot {
        Some(p) => Some((p.clone(), plot_format(p)?)),
        None => None,
    };
    let case = output::load_case(args.case.as_deref())?;
    if let Some((path, _)) = &plot {
        output::check_file_writable(path)?;
    }
    if let Some(dir) = &args.fields {
        output::prepare_directory(dir)?;
    }
    let mut csv = Sink::create(&args.output)?;
    let to_stdout = matches!(csv, Sink::Stdout(_));
    let n = case.config().particles.len();
    csv.write_all(header(n).as_bytes())?;
    csv.flush()?;

    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = stop.clone();
        ctrlc::set_handler(move || {
            if stop.swap(true, Ordering::SeqCst) {
                output::note("acdep run: stopped at once; the rows written so far stay");
                std::process::exit(INTERRUPTED);
            }
            output::note(
                "acdep run: interrupted: finishing the current row (interrupt again to stop now)",
            );
        })
        .map_err(|e| Failure::Runtime(format!("cannot install the signal handler: {e}")))?;
    }

    let duration = case.config().run.duration;
    let interval = case.config().run.output_interval;
    let started = Instant::now();
    let fail = |sim_time: f64| {
        let label = label.clone();
        move |e: acdep::Error| Failure::Runtime(format!("{label}: at t = {sim_time} s: {e}"))
    };
    let mut sim = Simulation::new(case).map_err(fail(0.0))?;
    let mut frames = args.fields.as_deref().map(|d| Frames::new(d, sim.case()));
    let mut progress = Progress::new(args.progress, duration);
    let mut line = String::new();
    let mut trajectories: Vec<Vec<(f64, f64)>> = vec![Vec::new(); n];
    let mut record = |sim: &Simulation, k: u64, last: bool, csv: &mut Sink| -> Outcome {
        row(sim, &mut line);
        csv.write_all(line.as_bytes())?;
        csv.flush()?;
        for (t, p) in trajectories.iter_mut().zip(sim.particles()) {
            t.push((p.x, p.y));
        }
        if let Some(frames) = &mut frames {
            if k.is_multiple_of(args.fields_every) || last {
                frames.write(sim)?;
            }
        }
        Ok(())
    };
    record(&sim, 0, false, &mut csv)?;
    let rows = (duration / interval).ceil() as u64;
    let mut min_gap = sim.min_gap();
    let mut interrupted = false;
    for k in 1..=rows {
        let t = (k as f64 * interval).min(duration);
        let from = sim.time();
        sim.advance_to_with(t, |s, r| {
            min_gap = min_gap.min(r.min_gap);
            progress.update(s.time(), s.steps_taken());
        })
        .map_err(|e| {
            progress.finish();
            fail(from)(e)
        })?;
        interrupted = stop.load(Ordering::SeqCst);
        if let Err(e) = record(&sim, k, k == rows || interrupted, &mut csv) {
            progress.finish();
            return Err(e);
        }
        if interrupted {
            break;
        }
    }
    progress.finish();
    let wall = started.elapsed().as_secs_f64();
    let angle = sim
        .pair_angle_degrees()
        .map(|a| format!(", final pair angle {a:.2} deg"))
        .unwrap_or_default();
    let particles = if n == 1 { "particle" } else { "particles" };
    let mut summary = vec![format!(
        "acdep run: {n} {particles} ({}), t = {} s in {} steps, {wall:.2} s wall{angle}, \
         smallest gap {min_gap:.3e} m; trajectory in {}",
        sim.model_name(),
        sim.time(),
        sim.steps_taken(),
        csv.label()
    )];
    if let (Some(frames), Some(dir)) = (&frames, &args.fields) {
        let grid = if frames.has_grid() {
            "grid.pvd and particles.pvd"
        } else {
            "particles.pvd (this model has no field: no grid files)"
        };
        summary.push(format!(
            "acdep run: {} field frames in {}: open {grid} in ParaView",
            frames.count(),
            dir.display()
        ));
    }
    if let Some((path, format)) = &plot {
        crate::plot::write(&sim, &trajectories, path, *format)?;
        summary.push(format!("acdep run: plot in {}", path.display()));
    }
    // With the CSV on stdout the summary goes to stderr, so that stdout stays pure CSV.
    let mut stdout = output::Stdout::new();
    for s in &summary {
        if to_stdout {
            output::note(s);
        } else {
            stdout.line(s)?;
        }
    }
    stdout.flush()?;
    if interrupted {
        return Err(Failure::Interrupted(format!(
            "run interrupted at t = {} s of {duration} s: {} complete rows in {}",
            sim.time(),
            trajectories.first().map_or(0, Vec::len),
            csv.label()
        )));
    }
    Ok(())
}
