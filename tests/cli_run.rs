//! `acdep run` end to end: rows streamed as they are produced, a partial CSV and status 130
//! after SIGINT or SIGTERM, complete rows after a kill, VTK frames with their `.pvd` series, and
//! the figure in PNG and SVG.

use acdep::config::DEFAULT_CASE_TOML;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn acdep() -> Command {
    Command::new(env!("CARGO_BIN_EXE_acdep"))
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("acdep-cli-run-{}", std::process::id()));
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

/// The rows of a trajectory CSV: every line must hold as many numbers as the header has names.
fn rows(csv: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(csv).unwrap();
    assert!(text.ends_with('\n'), "a partial last line");
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    let rows: Vec<Vec<f64>> = lines
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            assert_eq!(v.len(), header.len(), "{l}");
            v
        })
        .collect();
    (header, rows)
}

/// Waits until `csv` holds `n` data rows (the run streams them), at most a minute.
fn wait_for_rows(child: &mut Child, csv: &Path, n: usize) {
    let started = Instant::now();
    loop {
        let lines = std::fs::read_to_string(csv)
            .map(|t| t.lines().count())
            .unwrap_or(0);
        if lines > n {
            return;
        }
        assert!(
            child.try_wait().unwrap().is_none(),
            "the run ended before {n} rows"
        );
        assert!(
            started.elapsed() < Duration::from_secs(60),
            "no rows streamed"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn signal(child: &Child, name: &str) {
    let ok = Command::new("kill")
        .args([&format!("-{name}"), &child.id().to_string()])
        .status()
        .unwrap()
        .success();
    assert!(ok);
}

/// A dns run of 0.5 s (several seconds of wall time at least), interrupted after two rows.
fn interrupted_run(name: &str, sig: &str) -> (PathBuf, std::process::Output) {
    let path = case(name, &[]);
    let csv = scratch(&format!("{name}.csv"));
    let mut child = acdep()
        .arg("run")
        .arg(&path)
        .arg("-o")
        .arg(&csv)
        .args(["--progress", "none"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_for_rows(&mut child, &csv, 2);
    signal(&child, sig);
    (csv, child.wait_with_output().unwrap())
}

#[test]
fn an_interrupted_run_keeps_its_rows_and_exits_130() {
    for sig in ["INT", "TERM"] {
        let (csv, out) = interrupted_run(&format!("interrupt-{sig}"), sig);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(130), "SIG{sig}: {err}");
        assert!(err.contains("interrupted"), "{err}");
        assert!(!err.contains("panicked"), "{err}");
        let (header, rows) = rows(&csv);
        assert_eq!(header[0], "time_s");
        assert!(rows.len() >= 2 && rows.len() < 101, "{} rows", rows.len());
        // Rows every output interval (5 ms) from 0, the last one the time the message names.
        for (k, r) in rows.iter().enumerate() {
            assert!(
                (r[0] - 5e-3 * k as f64).abs() < 1e-12,
                "row {k}: t = {}",
                r[0]
            );
        }
        let last = rows.last().unwrap()[0];
        assert!(
            err.contains(&format!("run interrupted at t = {last} s")),
            "{err}"
        );
        assert!(
            err.contains(&format!("{} complete rows", rows.len())),
            "{err}"
        );
        // The summary still names the model.
        assert!(String::from_utf8_lossy(&out.stdout).contains("(dns)"));
    }
}

#[test]
fn a_killed_run_leaves_every_row_up_to_the_last() {
    let path = case("killed", &[]);
    let csv = scratch("killed.csv");
    let mut child = acdep()
        .arg("run")
        .arg(&path)
        .arg("-o")
        .arg(&csv)
        .args(["--progress", "none"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    wait_for_rows(&mut child, &csv, 3);
    child.kill().unwrap();
    child.wait().unwrap();
    let (_, rows) = rows(&csv);
    assert!(rows.len() >= 3, "{} rows", rows.len());
}

#[test]
fn fields_frames_and_series_are_written() {
    let path = case("fields", &[("duration = 0.5", "duration = 0.02")]);
    let dir = scratch("frames");
    let _ = std::fs::remove_dir_all(&dir);
    let out = acdep()
        .arg("run")
        .arg(&path)
        .arg("-o")
        .arg(scratch("fields.csv"))
        .arg("--fields")
        .arg(&dir)
        .args(["--fields-every", "3"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // Rows 0..=4 (0.02 s at 5 ms): frames at rows 0 and 3 and the last row, 4.
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(
        names,
        [
            "grid.pvd",
            "grid_000000.vti",
            "grid_000001.vti",
            "grid_000002.vti",
            "particles.pvd",
            "particles_000000.vtp",
            "particles_000001.vtp",
            "particles_000002.vtp"
        ]
    );
    let pvd = std::fs::read_to_string(dir.join("grid.pvd")).unwrap();
    for t in [
        "timestep=\"0e0\"",
        "timestep=\"1.5e-2\"",
        "timestep=\"2e-2\"",
    ] {
        assert!(pvd.contains(t), "{t} in {pvd}");
    }
    // A dipole run has no field: particle frames only.
    let dipole = case(
        "fields-dipole",
        &[
            ("fidelity = \"dns\"", "fidelity = \"dipole\""),
            ("duration = 0.5", "duration = 0.02"),
        ],
    );
    let dir = scratch("frames-dipole");
    let _ = std::fs::remove_dir_all(&dir);
    let out = acdep()
        .arg("run")
        .arg(&dipole)
        .arg("-o")
        .arg(scratch("fields-dipole.csv"))
        .arg("--fields")
        .arg(&dir)
        .output()
        .unwrap();
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).contains("no grid files"));
    assert!(dir.join("particles_000004.vtp").is_file());
    assert!(!dir.join("grid.pvd").exists());
}

#[test]
fn the_figure_is_a_compressed_png_or_an_svg() {
    for fidelity in ["dns", "dipole"] {
        let path = case(
            &format!("plot-{fidelity}"),
            &[
                ("fidelity = \"dns\"", &format!("fidelity = \"{fidelity}\"")),
                ("duration = 0.5", "duration = 0.01"),
            ],
        );
        let png = scratch(&format!("{fidelity}.png"));
        let svg = scratch(&format!("{fidelity}.svg"));
        for figure in [&png, &svg] {
            let out = acdep()
                .arg("run")
                .arg(&path)
                .arg("-o")
                .arg(scratch("plot.csv"))
                .arg("--plot")
                .arg(figure)
                .output()
                .unwrap();
            assert!(
                out.status.success(),
                "{}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
        let bytes = std::fs::read(&png).unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
        // The raw RGB image is ~2.3 MB (1010 x 760 x 3); deflate brings it under 300 kB
        // (observed about 60 kB for dns, 30 kB for dipole).
        assert!(bytes.len() < 300_000, "{} bytes", bytes.len());
        let svg = std::fs::read_to_string(&svg).unwrap();
        assert!(svg.contains("<svg") && svg.contains("x (µm)") && svg.contains("y (µm)"));
        assert!(svg.contains(&format!("acdep run: {fidelity} model, f = 100 kHz")));
        assert!(svg.contains("E0 = 50 kV/m (peak)"));
        assert_eq!(svg.contains("|E|² (V²/m², peak)"), fidelity == "dns");
        assert_eq!(svg.contains("No field map"), fidelity == "dipole");
    }
}

#[test]
fn rows_end_with_the_smallest_gap_and_the_active_contacts() {
    // The default pair on "spectral" closes to contact within the 0.5 s run.
    let path = case(
        "contacts",
        &[("fidelity = \"dns\"", "fidelity = \"spectral\"")],
    );
    let csv = scratch("contacts.csv");
    let out = acdep()
        .arg("run")
        .arg(&path)
        .arg("-o")
        .arg(&csv)
        .args(["--progress", "none"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (header, rows) = rows(&csv);
    let n = header.len();
    assert_eq!(header[n - 2..], ["min_gap_m", "active_contacts"]);
    assert_eq!(header[n - 3], "pair_angle_deg");
    let radius = 5e-6;
    let (first, last) = (&rows[0], rows.last().unwrap());
    // At the start: centres 3a apart, a gap of 1a, no contact (range 0.25a).
    assert!(
        (first[n - 2] / radius - 1.0).abs() < 1e-9,
        "{}",
        first[n - 2]
    );
    assert_eq!(first[n - 1], 0.0);
    // At the end: one pair in contact, its gap inside the contact range.
    assert_eq!(last[n - 1], 1.0);
    assert!(
        last[n - 2] > 0.0 && last[n - 2] < 0.25 * radius,
        "{}",
        last[n - 2]
    );
    // The count is an integer in every row.
    assert!(rows.iter().all(|r| r[n - 1].fract() == 0.0));
}
