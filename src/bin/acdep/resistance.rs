//! `acdep resistance [CASE.toml]`: the grand resistance matrix of the case's particles in SI, as
//! JSON on stdout; `acdep flow [CASE.toml] --velocities U0X,U0Y,OMEGA0[,U1X,...] [--output F.csv]`:
//! the velocity and pressure of a prescribed rigid motion (SI) as CSV.

use acdep::flow::{RigidMotion, StokesSolver};
use acdep::geometry::Circle;
use acdep::{Case, CaseConfig};
use nalgebra::{DMatrix, Vector2};
use std::io::Write;

/// The case named by the first non-option argument, or the built-in default case.
fn load_case(args: &[String]) -> Result<Case, String> {
    let path = args.iter().find(|a| !a.starts_with("--"));
    let config = match path {
        Some(p) => CaseConfig::from_file(p).map_err(|e| e.to_string())?,
        None => CaseConfig::default_case(),
    };
    Case::new(config).map_err(|e| e.to_string())
}

/// The particles of a case in nondimensional units (lengths over the smallest radius).
fn particles(case: &Case) -> Vec<Circle> {
    let a = case.scales().length;
    case.config()
        .particles
        .iter()
        .map(|p| Circle::new(Vector2::new(p.x / a, p.y / a), p.radius / a))
        .collect()
}

/// Component names in the order of `R`: p0.ux, p0.uy, p0.omega, p1.ux, ...
fn order(n: usize) -> Vec<String> {
    (0..n)
        .flat_map(|i| ["ux", "uy", "omega"].map(|c| format!("p{i}.{c}")))
        .collect()
}

/// `acdep resistance [CASE.toml]`.
pub fn run(args: &[String]) -> Result<(), String> {
    if let Some(bad) = args.iter().find(|a| a.starts_with("--")) {
        return Err(format!(
            "unknown option `{bad}`; usage: acdep resistance [CASE.toml]"
        ));
    }
    if args.len() > 1 {
        return Err("usage: acdep resistance [CASE.toml] (one case file at most)".into());
    }
    let case = load_case(args)?;
    let circles = particles(&case);
    let n = circles.len();
    let solver_config = &case.config().solver;
    let mut solver = StokesSolver::new(case.grid(), n);
    let mut r = DMatrix::zeros(3 * n, 3 * n);
    let stats = solver
        .resistance(
            &circles,
            solver_config.stokes_tolerance,
            solver_config.max_iterations,
            &mut r,
        )
        .map_err(|e| e.to_string())?;
    // R_SI = R * mu * a^k, k = number of rotational indices (0, 1 or 2): Pa s, Pa s m, N s
    // (per unit length).
    let (mu, a) = (case.scales().viscosity, case.scales().length);
    let rows: Vec<Vec<f64>> = (0..3 * n)
        .map(|i| {
            (0..3 * n)
                .map(|j| {
                    let k = (i % 3 == 2) as i32 + (j % 3 == 2) as i32;
                    r[(i, j)] * mu * a.powi(k)
                })
                .collect()
        })
        .collect();
    if rows.iter().flatten().any(|v| !v.is_finite()) {
        return Err("the resistance matrix is not finite".into());
    }
    let (nx, ny) = case.grid_cells();
    let json = serde_json::json!({
        "resistance": rows,
        "order": order(n),
        "units": {
            "translation": "Pa s (force per length per velocity)",
            "mixed": "Pa s m",
            "rotation": "N s (torque per length per angular velocity)"
        },
        "solver": {
            "iterations": stats.iterations,
            "relative_residual": stats.relative_residual,
            "cells": [nx, ny],
        }
    });
    println!(
        "{}",
        serde_json::to_string_pretty(&json).map_err(|e| e.to_string())?
    );
    Ok(())
}

/// `acdep flow [CASE.toml] --velocities ... [--output F.csv]`.
pub fn run_flow(args: &[String]) -> Result<(), String> {
    let usage = "usage: acdep flow [CASE.toml] --velocities U0X,U0Y,OMEGA0[,U1X,U1Y,OMEGA1,...] \
                 [--output FIELDS.csv]  (m/s, rad/s)";
    let mut rest = Vec::new();
    let (mut velocities, mut output) = (None, None);
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--velocities" => velocities = Some(it.next().ok_or(usage)?.clone()),
            "--output" => output = Some(it.next().ok_or(usage)?.clone()),
            s if s.starts_with("--") => return Err(format!("unknown option `{s}`; {usage}")),
            _ => rest.push(a.clone()),
        }
    }
    if rest.len() > 1 {
        return Err(usage.into());
    }
    let case = load_case(&rest)?;
    let circles = particles(&case);
    let n = circles.len();
    let values: Vec<f64> = velocities
        .ok_or(usage)?
        .split(',')
        .map(|s| {
            s.trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| format!("--velocities: `{s}` is not a finite number"))
        })
        .collect::<Result<_, _>>()?;
    if values.len() != 3 * n {
        return Err(format!(
            "--velocities needs 3 values per particle (ux, uy in m/s, omega in rad/s): {} given for {n} particles",
            values.len()
        ));
    }
    // Velocities in U = 1 m/s (any scale works: Stokes flow is linear); omega a is a velocity.
    let a = case.scales().length;
    let motions: Vec<RigidMotion> = values
        .chunks(3)
        .map(|c| RigidMotion {
            velocity: Vector2::new(c[0], c[1]),
            angular_velocity: c[2] * a,
        })
        .collect();
    let grid = case.grid();
    let mut solver = StokesSolver::new(grid, n);
    let s = &case.config().solver;
    let stats = solver
        .solve_motion(&circles, &motions, s.stokes_tolerance, s.max_iterations)
        .map_err(|e| e.to_string())?;
    let (nx, ny) = (grid.nx, grid.ny);
    let mut u = vec![0.0; (nx + 1) * ny];
    let mut v = vec![0.0; nx * (ny + 1)];
    let mut p = vec![0.0; nx * ny];
    solver
        .write_fields(&mut u, &mut v, &mut p)
        .map_err(|e| e.to_string())?;
    let mu = case.scales().viscosity;
    let mut out: Box<dyn Write> = match &output {
        Some(path) => Box::new(std::io::BufWriter::new(
            std::fs::File::create(path).map_err(|e| format!("cannot write {path}: {e}"))?,
        )),
        None => Box::new(std::io::BufWriter::new(std::io::stdout())),
    };
    // Cell-centred values: face velocities averaged to the centre; p in Pa (p_nondim mu U / a).
    let io = |e: std::io::Error| format!("write failed: {e}");
    writeln!(out, "x_m,y_m,u_m_per_s,v_m_per_s,p_pa").map_err(io)?;
    for j in 0..ny {
        for i in 0..nx {
            let c = grid.cell_center(i, j);
            let uc = 0.5 * (u[j * (nx + 1) + i] + u[j * (nx + 1) + i + 1]);
            let vc = 0.5 * (v[j * nx + i] + v[(j + 1) * nx + i]);
            writeln!(
                out,
                "{:e},{:e},{:e},{:e},{:e}",
                c.x * a,
                c.y * a,
                uc,
                vc,
                p[j * nx + i] * mu / a
            )
            .map_err(io)?;
        }
    }
    out.flush().map_err(io)?;
    let loads: Vec<String> = solver
        .loads()
        .iter()
        .enumerate()
        .map(|(i, l)| {
            format!(
                "p{i}: F = ({:e}, {:e}) N/m, T = {:e} N",
                l.force.x * mu,
                l.force.y * mu,
                l.torque * mu * a
            )
        })
        .collect();
    eprintln!(
        "acdep flow: {} iterations, relative residual {:e}; {}",
        stats.iterations,
        stats.relative_residual,
        loads.join("; ")
    );
    Ok(())
}
