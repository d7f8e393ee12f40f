//! `acdep fmu --out DIR [--case CASE.toml] [--lib LIBRARY]`: writes `DIR/acdep-fmi2.fmu` and
//! `DIR/acdep-fmi3.fmu` for a case (the built-in default case when none is given).

use acdep::config::CaseConfig;
use acdep::fmi::package;
use std::path::{Path, PathBuf};

const USAGE: &str = "usage: acdep fmu --out DIR [--case CASE.toml] [--lib libacdep.so]";

/// The shared library to put in the FMUs: `--lib`, else `libacdep.so` beside this executable
/// (where `cargo build --release` puts both).
fn find_library(explicit: Option<PathBuf>) -> Result<PathBuf, String> {
    if let Some(path) = explicit {
        return Ok(path);
    }
    let exe = std::env::current_exe().map_err(|e| format!("cannot locate this executable: {e}"))?;
    let dir = exe.parent().unwrap_or(Path::new("."));
    for candidate in [dir.join("libacdep.so"), dir.join("../libacdep.so")] {
        if candidate.is_file() {
            return Ok(candidate);
        }
    }
    Err(format!(
        "libacdep.so not found beside {}: build it with `cargo build --release` or pass --lib PATH",
        exe.display()
    ))
}

/// Runs `acdep fmu` with the arguments after `fmu`.
pub fn run(args: &[String]) -> Result<(), String> {
    let (mut out, mut case, mut lib) = (None, None, None);
    let mut it = args.iter();
    while let Some(arg) = it.next() {
        let mut value = || {
            it.next()
                .map(PathBuf::from)
                .ok_or_else(|| format!("{arg} needs a value\n{USAGE}"))
        };
        match arg.as_str() {
            "--out" => out = Some(value()?),
            "--case" => case = Some(value()?),
            "--lib" => lib = Some(value()?),
            other => return Err(format!("unknown argument `{other}`\n{USAGE}")),
        }
    }
    let out = out.ok_or_else(|| format!("--out DIR is required\n{USAGE}"))?;
    let config = match case {
        Some(path) => CaseConfig::from_file(path).map_err(|e| e.to_string())?,
        None => CaseConfig::default_case(),
    };
    let lib = find_library(lib)?;
    let library = std::fs::read(&lib).map_err(|e| format!("cannot read {}: {e}", lib.display()))?;
    let paths = package::write_both(&out, &config, &library).map_err(|e| e.to_string())?;
    for path in paths {
        println!("{}", path.display());
    }
    Ok(())
}
