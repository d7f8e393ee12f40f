//! The packaged FMUs loaded by an independent importer, the `fmi` crate (issue 6, item 2): a run
//! that switches the frequency from 10 MHz to 100 kHz across particle A's crossover gives, through
//! FMI 2 and through FMI 3, outputs bit-identical to an in-process `acdep::Simulation` run of the
//! same case driven to the same communication points, and the pair turns from the field direction
//! towards the perpendicular after the switch.
//!
//! The FMUs are packaged here (`acdep::fmi::package`) around the `libacdep.so` that cargo builds
//! next to this test's executable.

use acdep::config::CaseConfig;
use acdep::fmi::package;
use acdep::fmi::variables::{Layout, Quantity, VARIABLES};
use acdep::{Case, Simulation};
use fmi::traits::FmiImport;
use std::path::PathBuf;

const CASE: &str = include_str!("fmu/cases/dipole_pair.toml");
const H: f64 = 0.005;
const STEPS: usize = 24;
const SWITCH_STEP: usize = 12;
const LOW: f64 = 1e5;

/// The outputs whose values are compared, in table order (particle-minor within an entry).
const OUTPUTS: [Quantity; 12] = [
    Quantity::X,
    Quantity::Y,
    Quantity::Angle,
    Quantity::U,
    Quantity::V,
    Quantity::Omega,
    Quantity::ForceX,
    Quantity::ForceY,
    Quantity::Torque,
    Quantity::CmRe,
    Quantity::CmIm,
    Quantity::PairAngle,
];

fn entry(q: Quantity) -> usize {
    VARIABLES.iter().position(|v| v.quantity == q).unwrap()
}

fn library() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let deps = exe.parent().unwrap();
    for candidate in [deps.join("libacdep.so"), deps.join("../libacdep.so")] {
        if candidate.is_file() {
            return candidate;
        }
    }
    panic!("libacdep.so not found next to {}", exe.display());
}

/// Both FMUs, written into a directory of the calling test's own (`test`): the tests run in
/// parallel threads of one process, and one writing the archives while another reads them gave
/// "corrupt deflate stream".
fn fmus(test: &str) -> (PathBuf, PathBuf, CaseConfig) {
    let config = CaseConfig::from_toml_str(CASE).unwrap();
    let dir =
        std::env::temp_dir().join(format!("acdep-fmi-importer-{}-{test}", std::process::id()));
    let lib = std::fs::read(library()).unwrap();
    let [fmi2, fmi3] = package::write_both(&dir, &config, &lib).unwrap();
    (fmi2, fmi3, config)
}

/// The reference: the kernel in-process, from the case text the FMU carries, at the same points.
fn reference(config: &CaseConfig) -> Vec<Vec<f64>> {
    let text = config.to_toml_string();
    let case = Case::new(CaseConfig::from_toml_str(&text).unwrap()).unwrap();
    let mut sim = Simulation::new(case).unwrap();
    let amplitude = sim.field().amplitude;
    let mut rows = vec![flat(&sim)];
    for k in 0..STEPS {
        if k == SWITCH_STEP {
            sim.set_field(amplitude, LOW).unwrap();
        }
        sim.advance_to(k as f64 * H + H).unwrap();
        rows.push(flat(&sim));
    }
    rows
}

fn flat(sim: &Simulation) -> Vec<f64> {
    let p = sim.particles();
    let mut out = Vec::new();
    for q in &OUTPUTS[..11] {
        out.extend(p.iter().map(|s| match q {
            Quantity::X => s.x,
            Quantity::Y => s.y,
            Quantity::Angle => s.angle,
            Quantity::U => s.u,
            Quantity::V => s.v,
            Quantity::Omega => s.omega,
            Quantity::ForceX => s.force_x,
            Quantity::ForceY => s.force_y,
            Quantity::Torque => s.torque,
            Quantity::CmRe => s.cm_re,
            _ => s.cm_im,
        }));
    }
    out.push(sim.pair_angle_degrees().unwrap());
    out
}

fn assert_bitwise(fmu: &[Vec<f64>], reference: &[Vec<f64>], what: &str) {
    assert_eq!(fmu.len(), reference.len());
    for (k, (a, b)) in fmu.iter().zip(reference).enumerate() {
        let same = a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits());
        assert!(
            same,
            "{what}: communication point {k} differs:\n{a:?}\n{b:?}"
        );
    }
}

fn assert_turns(rows: &[Vec<f64>]) {
    let angle: Vec<f64> = rows.iter().map(|r| *r.last().unwrap()).collect();
    assert!((angle[0] - 45.0).abs() < 1e-9);
    // 10 MHz: like pair, turns towards the field (angle falls); 100 kHz: turns perpendicular.
    assert!(angle[SWITCH_STEP] < 40.0, "{angle:?}");
    assert!(angle[STEPS] > angle[SWITCH_STEP] + 3.0, "{angle:?}");
}

/// Two gaps of fmi-schema 0.8's strict FMI 3 reader (the FMI 2 reader needs no change): it reads
/// the `BaseUnit` exponents of ampere and kelvin as lower-case attributes `a` and `k`, while
/// `fmi3Unit.xsd` names them `A` and `K` (as FMI 2 does), and it has no `unit` attribute on
/// `Float64` variables (`fmi3Variable.xsd`, RealVariableAttributes, has one). fmpy's validation
/// against the official schemas accepts what we ship. For this importer only, a copy of the
/// shipped FMU gets `A` renamed and the variables' `unit` attributes removed; the binary, the
/// resources, the token and every other part of the description are unchanged.
fn with_fmi_schema_unit_workaround(shipped: &std::path::Path) -> PathBuf {
    use std::io::{Read, Write};
    let mut archive = zip::ZipArchive::new(std::fs::File::open(shipped).unwrap()).unwrap();
    let path = shipped.with_extension("fmi-crate.fmu");
    let mut out = zip::ZipWriter::new(std::fs::File::create(&path).unwrap());
    let options = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated);
    for i in 0..archive.len() {
        let mut file = archive.by_index(i).unwrap();
        let name = file.name().unwrap().to_string();
        if file.is_dir() {
            out.add_directory(name, options).unwrap();
            continue;
        }
        let mut bytes = Vec::new();
        file.read_to_end(&mut bytes).unwrap();
        if name == "modelDescription.xml" {
            let xml = String::from_utf8(bytes).unwrap();
            assert!(xml.contains(" A=\"-1\""));
            bytes = xml
                .replace(" A=\"", " a=\"")
                .lines()
                .map(strip_variable_unit)
                .collect::<Vec<_>>()
                .join("\n")
                .into_bytes();
        }
        out.start_file(name, options).unwrap();
        out.write_all(&bytes).unwrap();
    }
    out.finish().unwrap();
    path
}

/// Removes ` unit="..."` from a `<Float64 .../>` variable line (not from `<Unit name=...>`).
fn strip_variable_unit(line: &str) -> String {
    if !line.trim_start().starts_with("<Float64 ") {
        return line.to_string();
    }
    match line.find(" unit=\"") {
        Some(start) => {
            let rest = &line[start + 7..];
            let end = rest.find('"').unwrap();
            format!("{}{}", &line[..start], &rest[end + 1..])
        }
        None => line.to_string(),
    }
}

#[test]
fn fmi2_through_the_fmi_crate_matches_the_kernel_bit_for_bit() {
    use fmi::fmi2::import::Fmi2Import;
    use fmi::fmi2::instance::{CoSimulation, Common};
    let (path, _, config) = fmus("fmi2");
    let reference = reference(&config);
    let import: Fmi2Import = fmi::import::from_path(&path).unwrap();
    let mut cs = import.instantiate_cs("importer", false, false).unwrap();
    let layout = Layout::new(2);
    let vr_of = |e: usize, i: usize| {
        layout
            .fmi2_scalars()
            .iter()
            .position(|s| s.entry == e && s.element == i)
            .unwrap() as u32
    };
    let mut vrs = Vec::new();
    for q in OUTPUTS {
        let e = entry(q);
        vrs.extend((0..layout.len(e)).map(|i| vr_of(e, i)));
    }
    let freq = vr_of(entry(Quantity::FieldFrequency), 0);
    cs.setup_experiment(None, 0.0, None).unwrap();
    cs.enter_initialization_mode().unwrap();
    cs.exit_initialization_mode().unwrap();
    let mut values = vec![0.0; vrs.len()];
    cs.get_real(&vrs, &mut values).unwrap();
    let mut rows = vec![values.clone()];
    for k in 0..STEPS {
        if k == SWITCH_STEP {
            cs.set_real(&[freq], &[LOW]).unwrap();
        }
        cs.do_step(k as f64 * H, H, true).unwrap();
        cs.get_real(&vrs, &mut values).unwrap();
        rows.push(values.clone());
    }
    // an invalid input is refused with an error status through this importer too
    assert!(cs.set_real(&[freq], &[f64::NAN]).is_err());
    assert_bitwise(&rows, &reference, "FMI 2");
    assert_turns(&rows);
}

#[test]
fn fmi3_through_the_fmi_crate_matches_the_kernel_bit_for_bit() {
    use fmi::fmi3::import::Fmi3Import;
    use fmi::fmi3::{CoSimulation, Common, Fmi3Model, GetSet};
    let (_, shipped, config) = fmus("fmi3");
    let reference = reference(&config);
    let path = with_fmi_schema_unit_workaround(&shipped);
    let import: Fmi3Import = fmi::import::from_path(&path).unwrap();
    assert_eq!(import.model_description().fmi_version, "3.0");
    let mut cs = import
        .instantiate_cs("importer", false, false, false, false, &[])
        .unwrap();
    let vrs: Vec<u32> = OUTPUTS.iter().map(|&q| entry(q) as u32).collect();
    let n_values = 11 * 2 + 1;
    let freq = entry(Quantity::FieldFrequency) as u32;
    cs.enter_initialization_mode(None, 0.0, None).unwrap();
    cs.exit_initialization_mode().unwrap();
    let mut values = vec![0.0; n_values];
    cs.get_float64(&vrs, &mut values).unwrap();
    let mut rows = vec![values.clone()];
    let (mut event, mut terminate, mut early, mut last) = (false, false, false, 0.0);
    for k in 0..STEPS {
        if k == SWITCH_STEP {
            cs.set_float64(&[freq], &[LOW]).unwrap();
        }
        let t = k as f64 * H;
        cs.do_step(
            t,
            H,
            true,
            &mut event,
            &mut terminate,
            &mut early,
            &mut last,
        )
        .unwrap();
        assert!(!event && !terminate && !early);
        assert_eq!(last, t + H);
        cs.get_float64(&vrs, &mut values).unwrap();
        rows.push(values.clone());
    }
    assert!(cs.set_float64(&[freq], &[-1.0]).is_err());
    assert_bitwise(&rows, &reference, "FMI 3");
    assert_turns(&rows);
}
