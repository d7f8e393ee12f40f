//! `acdep forces [CASE.toml]`: the time-averaged DEP force and torque on every particle of a
//! case (the built-in default case without a path), printed as JSON in SI units.

use acdep::electric::case_forces;
use acdep::Case;

/// Runs the subcommand; errors go back to `main`, which prints them to stderr and exits 1.
pub fn run(args: &[String]) -> Result<(), String> {
    let case = match args {
        [] => Case::default_case(),
        [path] => acdep::CaseConfig::from_file(path)
            .and_then(Case::new)
            .map_err(|e| format!("{path}: {e}"))?,
        _ => return Err("usage: acdep forces [CASE.toml]".into()),
    };
    let result = case_forces(&case).map_err(|e| e.to_string())?;
    // Written by hand to keep the documented key order (issue 2):
    // {"particles":[{"force":[Fx,Fy],"torque":Tz,"cm_factor":[ReK,ImK]},...],
    //  "solver":{"iterations":n,"relative_residual":r,"cells":[nx,ny]}}.
    let particles: Vec<String> = result
        .particles
        .iter()
        .map(|p| {
            format!(
                "{{\"force\":[{:e},{:e}],\"torque\":{:e},\"cm_factor\":[{:e},{:e}]}}",
                p.force.x, p.force.y, p.torque, p.cm_factor.re, p.cm_factor.im
            )
        })
        .collect();
    println!(
        "{{\"particles\":[{}],\"solver\":{{\"iterations\":{},\"relative_residual\":{:e},\"cells\":[{},{}]}}}}",
        particles.join(","),
        result.solver.iterations,
        result.solver.relative_residual,
        result.cells.0,
        result.cells.1
    );
    Ok(())
}
