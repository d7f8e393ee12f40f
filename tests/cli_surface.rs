//! The command line as a user meets it: help for every subcommand, `--version`, suggestions,
//! exit codes (0 ok, 1 runtime, 2 usage), no panic on a closed stdout, output paths refused
//! before any solve, units and the model in every JSON, units in the CSV headers.

use acdep::config::DEFAULT_CASE_TOML;
use std::io::Read;
use std::path::PathBuf;
use std::process::{Command, Stdio};

fn acdep() -> Command {
    Command::new(env!("CARGO_BIN_EXE_acdep"))
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("acdep-cli-surface-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// The default case on 8 cells per radius with `replace` applied, written to a file.
fn case(name: &str, replace: &[(&str, &str)]) -> PathBuf {
    let mut text = DEFAULT_CASE_TOML.replace("cells_per_radius = 16", "cells_per_radius = 8");
    for (from, to) in replace {
        assert!(text.contains(from), "{from}");
        text = text.replace(from, to);
    }
    let path = scratch(&format!("{name}.toml"));
    std::fs::write(&path, text).unwrap();
    path
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

const SUBCOMMANDS: [&str; 6] = ["run", "forces", "resistance", "flow", "fmu", "completions"];

#[test]
fn every_subcommand_has_help_and_the_tool_a_version() {
    for flag in ["--help", "-h"] {
        let out = acdep().arg(flag).output().unwrap();
        assert_eq!(out.status.code(), Some(0));
        let help = text(&out.stdout);
        for sub in SUBCOMMANDS {
            assert!(
                help.contains(sub),
                "{sub} missing from acdep {flag}:\n{help}"
            );
        }
    }
    for sub in SUBCOMMANDS {
        for args in [vec![sub, "--help"], vec!["help", sub]] {
            let out = acdep().args(&args).output().unwrap();
            assert_eq!(
                out.status.code(),
                Some(0),
                "{args:?}: {}",
                text(&out.stderr)
            );
            let help = text(&out.stdout);
            assert!(
                help.contains(&format!("Usage: acdep {sub}")),
                "{args:?}:\n{help}"
            );
        }
    }
    // Options are documented, with their units where they have one.
    let run = text(&acdep().args(["run", "--help"]).output().unwrap().stdout);
    for option in [
        "--output",
        "--plot",
        "--fields",
        "--fields-every",
        "--progress",
    ] {
        assert!(run.contains(option), "{option}");
    }
    assert!(run.contains("time_s") && run.contains("pair_angle_deg"));
    let flow = text(&acdep().args(["flow", "--help"]).output().unwrap().stdout);
    assert!(flow.contains("--velocities") && flow.contains("rad/s"));
    let out = acdep().args(["completions", "bash"]).output().unwrap();
    assert_eq!(out.status.code(), Some(0));
    let script = text(&out.stdout);
    assert!(script.contains("_acdep()") && script.contains("--fields-every"));
    let out = acdep().arg("--version").output().unwrap();
    assert_eq!(out.status.code(), Some(0));
    assert_eq!(
        text(&out.stdout).trim(),
        format!("acdep {}", env!("CARGO_PKG_VERSION"))
    );
}

#[test]
fn usage_errors_exit_2_with_a_suggestion() {
    let out = acdep().arg("runn").output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = text(&out.stderr);
    assert!(err.contains("unrecognized subcommand 'runn'"), "{err}");
    assert!(err.contains("similar subcommand exists: 'run'"), "{err}");
    let out = acdep().args(["run", "--ouput", "x.csv"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(
        text(&out.stderr).contains("--output"),
        "{}",
        text(&out.stderr)
    );
    for args in [
        vec!["resistance", "--nonsense"],
        vec!["forces", "a.toml", "b.toml"],
        vec!["flow"],
        vec!["fmu"],
        vec!["run", "--fields-every", "0"],
        vec!["completions", "cmd.exe"],
        vec![],
    ] {
        let out = acdep().args(&args).output().unwrap();
        assert_eq!(
            out.status.code(),
            Some(2),
            "{args:?}: {}",
            text(&out.stderr)
        );
        assert!(!text(&out.stderr).contains("panicked"));
    }
    // A malformed value found after parsing is a usage error too.
    let path = case("usage", &[]);
    let out = acdep()
        .args(["flow", path.to_str().unwrap(), "--velocities", "1,2"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("3 values per particle"));
    let out = acdep()
        .args(["run", "--plot", "figure.jpg"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains(".png or a .svg"));
}

#[test]
fn runtime_errors_exit_1_and_name_the_case_file() {
    let bad = case("bad", &[("radius = 5e-6", "radius = -5e-6")]);
    for sub in ["run", "forces", "resistance"] {
        let out = acdep().arg(sub).arg(&bad).output().unwrap();
        assert_eq!(out.status.code(), Some(1), "{sub}");
        let err = text(&out.stderr);
        assert!(err.contains(bad.to_str().unwrap()), "{sub}: {err}");
        assert!(err.contains("particles[0].radius"), "{sub}: {err}");
    }
    let out = acdep()
        .args(["run", "/nonexistent/case.toml"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(text(&out.stderr).contains("cannot read case file /nonexistent/case.toml"));
}

/// Spawns `args` with stdout a pipe whose reader is closed at once, so that the first write
/// meets EPIPE; the process must end cleanly (status 0, no panic).
fn closed_pipe(args: &[&str]) {
    let mut child = acdep()
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let mut err = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    let status = child.wait().unwrap();
    assert!(!err.contains("panicked"), "{args:?}: {err}");
    assert!(!err.contains("Broken pipe"), "{args:?}: {err}");
    assert_eq!(status.code(), Some(0), "{args:?}: {err}");
}

#[test]
fn a_closed_stdout_is_a_clean_end() {
    let small = case("pipe", &[("duration = 0.5", "duration = 0.02")]);
    let small = small.to_str().unwrap();
    let dipole = case(
        "pipe-dipole",
        &[("fidelity = \"dns\"", "fidelity = \"dipole\"")],
    );
    closed_pipe(&["resistance", small]);
    closed_pipe(&["forces", small]);
    closed_pipe(&["flow", small, "--velocities", "1e-6,0,0,0,0,0"]);
    closed_pipe(&[
        "run",
        dipole.to_str().unwrap(),
        "-o",
        "-",
        "--progress",
        "none",
    ]);
    closed_pipe(&["completions", "bash"]);
    closed_pipe(&["--help"]);
    closed_pipe(&["run", "--help"]);
    // `acdep run` with the CSV in a file: its summary line meets the closed pipe.
    let csv = scratch("pipe.csv");
    closed_pipe(&["run", dipole.to_str().unwrap(), "-o", csv.to_str().unwrap()]);
}

/// A case whose first electric solve fails (one iteration allowed): an output error reported
/// instead of the solver failure proves that the path was checked before any solve.
#[test]
fn unwritable_outputs_are_refused_before_any_solve() {
    let unsolvable = case(
        "unsolvable",
        &[(
            "[model]",
            "[solver]\nmax_iterations = 1\nelectric_tolerance = 1e-14\n\n[model]",
        )],
    );
    // The case is valid and its solve does fail.
    let out = acdep().arg("forces").arg(&unsolvable).output().unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(
        text(&out.stderr).contains("solver failure"),
        "{}",
        text(&out.stderr)
    );

    let not_a_dir = scratch("plain-file");
    std::fs::write(&not_a_dir, "x").unwrap();
    let inside_a_file = not_a_dir.join("sub");
    let cases: Vec<(Vec<String>, String)> = vec![
        (
            vec!["run".into(), "-o".into(), "/nonexistent/dir/x.csv".into()],
            "cannot write /nonexistent/dir/x.csv".into(),
        ),
        (
            vec![
                "run".into(),
                "-o".into(),
                scratch("ok.csv").display().to_string(),
                "--plot".into(),
                "/nonexistent/dir/x.png".into(),
            ],
            "cannot write /nonexistent/dir/x.png".into(),
        ),
        (
            vec![
                "run".into(),
                "-o".into(),
                scratch("ok2.csv").display().to_string(),
                "--fields".into(),
                inside_a_file.display().to_string(),
            ],
            format!("cannot write field files into {}", inside_a_file.display()),
        ),
        (
            vec![
                "forces".into(),
                "--fields".into(),
                inside_a_file.display().to_string(),
            ],
            format!("cannot write field files into {}", inside_a_file.display()),
        ),
        (
            vec![
                "flow".into(),
                "--velocities".into(),
                "1e-6,0,0,0,0,0".into(),
                "-o".into(),
                "/nonexistent/dir/f.csv".into(),
            ],
            "cannot write /nonexistent/dir/f.csv".into(),
        ),
    ];
    for (args, expected) in cases {
        let out = acdep().args(&args).arg(&unsolvable).output().unwrap();
        let err = text(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains(&expected), "{args:?}: {err}");
        assert!(!err.contains("solver failure"), "{args:?}: {err}");
    }
}

#[test]
fn forces_and_resistance_honour_the_fidelity_and_state_their_units() {
    let dns = case("units-dns", &[]);
    let dipole = case(
        "units-dipole",
        &[("fidelity = \"dns\"", "fidelity = \"dipole\"")],
    );
    let json = |sub: &str, path: &PathBuf| -> serde_json::Value {
        let out = acdep().arg(sub).arg(path).output().unwrap();
        assert!(out.status.success(), "{sub}: {}", text(&out.stderr));
        serde_json::from_slice(&out.stdout).unwrap()
    };
    let (fd, fp) = (json("forces", &dns), json("forces", &dipole));
    assert_eq!(fd["model"], "dns");
    assert_eq!(fp["model"], "dipole");
    for f in [&fd, &fp] {
        assert_eq!(
            f["units"]["force"].as_str().unwrap().split(' ').next(),
            Some("N/m")
        );
        assert_eq!(
            f["units"]["torque"].as_str().unwrap().split(' ').next(),
            Some("N")
        );
        assert_eq!(f["particles"].as_array().unwrap().len(), 2);
        assert_eq!(f["field"]["frequency"].as_f64(), Some(1e5));
    }
    // The library's own numbers for each fidelity (the CLI adds no physics). The JSON holds
    // shortest round-trip decimals; serde_json's default parser may read them 1 ulp off.
    let same = |a: f64, b: f64| (a - b).abs() <= 4.0 * f64::EPSILON * b.abs();
    for (path, printed) in [(&dns, &fd), (&dipole, &fp)] {
        let c = acdep::Case::new(acdep::CaseConfig::from_file(path).unwrap()).unwrap();
        let loads = acdep::fidelity::initial_dep_loads(&c).unwrap();
        for (p, l) in printed["particles"]
            .as_array()
            .unwrap()
            .iter()
            .zip(&loads.particles)
        {
            assert!(same(p["force"][0].as_f64().unwrap(), l.force.x));
            assert!(same(p["force"][1].as_f64().unwrap(), l.force.y));
            assert!(same(p["torque"].as_f64().unwrap(), l.torque));
        }
    }
    // The two models differ (here by 0.8 % in p0's Fx, isolated point dipoles at d = 3a against
    // the grid solve): forces no longer prints the dns numbers for a dipole case.
    let fx = |f: &serde_json::Value| f["particles"][0]["force"][0].as_f64().unwrap();
    assert_ne!(fx(&fd), fx(&fp));
    assert!((fx(&fd) - fx(&fp)).abs() < 0.2 * fx(&fd).abs());

    let (rd, rp) = (json("resistance", &dns), json("resistance", &dipole));
    assert_eq!(rd["model"], "dns");
    assert_eq!(rp["model"], "dipole");
    for r in [&rd, &rp] {
        assert!(r["units"]["translation"]
            .as_str()
            .unwrap()
            .starts_with("Pa s"));
        assert!(r["units"]["rotation"].as_str().unwrap().starts_with("N s"));
        assert_eq!(r["order"][2], "p0.omega");
    }
    assert!(rp["solver"]["iterations"].as_u64().is_some());
}

#[test]
fn run_csv_headers_carry_units_and_the_summary_the_model() {
    let one = scratch("one-particle.toml");
    let text_case = DEFAULT_CASE_TOML.replace("cells_per_radius = 16", "cells_per_radius = 8");
    // Keep the first particle only, and the dipole model (fast).
    let cut = text_case.rfind("[[particles]]").unwrap();
    let one_text = text_case[..cut]
        .replace("fidelity = \"dns\"", "fidelity = \"dipole\"")
        .replace("duration = 0.5", "duration = 0.01");
    std::fs::write(&one, one_text).unwrap();
    let csv = scratch("one.csv");
    let out = acdep()
        .arg("run")
        .arg(&one)
        .arg("-o")
        .arg(&csv)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out.stderr));
    let summary = text(&out.stdout);
    assert!(summary.contains("1 particle (dipole)"), "{summary}");
    let rows = std::fs::read_to_string(&csv).unwrap();
    assert_eq!(
        rows.lines().next().unwrap(),
        "time_s,p0.x_m,p0.y_m,p0.angle_deg,p0.u_m_per_s,p0.v_m_per_s,p0.omega_deg_per_s,\
         p0.fx_n_per_m,p0.fy_n_per_m,p0.torque_n,min_gap_m,active_contacts"
    );
    // 0.01 s at 5 ms: three rows.
    assert_eq!(rows.lines().count(), 4);
}
