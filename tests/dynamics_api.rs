//! The public API of the coupled stepper, on the fast `"dipole"` fidelity: exact landing on
//! `advance_to`, save/restore and clone continuing bit-identically, determinism, error handling.

use acdep::config::Fidelity;
use acdep::{Case, CaseConfig, Error, Simulation};

fn dipole_default() -> Case {
    let mut cfg = CaseConfig::default_case();
    cfg.model.fidelity = Fidelity::Dipole;
    Case::new(cfg).unwrap()
}

fn bits(sim: &Simulation) -> Vec<u64> {
    let mut v = vec![sim.time().to_bits(), sim.steps_taken()];
    for p in sim.particles() {
        for x in [
            p.x, p.y, p.angle, p.u, p.v, p.omega, p.force_x, p.force_y, p.torque, p.cm_re, p.cm_im,
        ] {
            v.push(x.to_bits());
        }
    }
    v
}

#[test]
fn advance_to_lands_exactly_and_the_unlike_pair_turns_perpendicular() {
    let mut sim = Simulation::new(dipole_default()).unwrap();
    let mut t = 0.0;
    for k in 1..=100 {
        t = k as f64 * 5e-3;
        sim.advance_to(t).unwrap();
        assert_eq!(sim.time(), t);
    }
    assert_eq!(sim.time(), t);
    let angle = sim.pair_angle_degrees().unwrap();
    eprintln!(
        "steps {} angle {angle} min gap {}",
        sim.steps_taken(),
        sim.min_gap()
    );
    assert!((angle - 90.0).abs() < 2.0, "{angle}");
    assert!(sim.min_gap() > 0.0);
}

/// The default case on the dipole model with the box corrections.
fn dipole_box_default() -> Case {
    let mut cfg = CaseConfig::default_case();
    cfg.model.fidelity = Fidelity::Dipole;
    cfg.model.dipole_interactions = acdep::config::DipoleInteractions::Box;
    Case::new(cfg).unwrap()
}

/// Every case shipped in `examples/cases` validates and builds a simulation.
#[test]
fn shipped_cases_build() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/cases");
    let mut names: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    names.sort();
    assert!(names.len() >= 7, "{names:?}");
    for path in names {
        let mut cfg = CaseConfig::from_file(&path).unwrap();
        // Build on the cheap fidelity (dns set-up is covered elsewhere), box corrections kept.
        if cfg.model.fidelity == Fidelity::Dns {
            cfg.model.fidelity = Fidelity::Dipole;
        }
        let sim = Simulation::new(Case::new(cfg).unwrap());
        assert!(sim.is_ok(), "{}: {:?}", path.display(), sim.err());
    }
}

#[test]
fn save_restore_and_clone_continue_bit_identically() {
    for case in [dipole_default, dipole_box_default] {
        save_restore_and_clone_of(case);
    }
}

fn save_restore_and_clone_of(case: fn() -> Case) {
    let dipole_default = case;
    let mut a = Simulation::new(dipole_default()).unwrap();
    a.advance_to(0.02).unwrap();
    a.set_field(4e4, 1e7).unwrap();
    a.advance_to(0.03).unwrap();
    let blob = a.save_state();
    let mut c = a.clone();
    let mut b = Simulation::new(dipole_default()).unwrap();
    b.restore_state(&blob).unwrap();
    assert_eq!(bits(&a), bits(&b));
    for sim in [&mut a, &mut b, &mut c] {
        sim.advance_to(0.05).unwrap();
        sim.set_field(5e4, 1e5).unwrap();
        sim.advance_to(0.08).unwrap();
    }
    assert_eq!(bits(&a), bits(&b));
    assert_eq!(bits(&a), bits(&c));
    assert_eq!(a.save_state(), b.save_state());
}

#[test]
fn foreign_or_damaged_state_is_rejected() {
    let mut a = Simulation::new(dipole_default()).unwrap();
    a.advance_to(0.01).unwrap();
    let blob = a.save_state();
    let mut cfg = CaseConfig::default_case();
    cfg.model.fidelity = Fidelity::Dipole;
    cfg.particles[1].conductivity = 3e-4;
    let mut other = Simulation::new(Case::new(cfg).unwrap()).unwrap();
    let before = bits(&other);
    assert!(matches!(other.restore_state(&blob), Err(Error::State(_))));
    assert!(matches!(
        other.restore_state(&blob[..blob.len() - 3]),
        Err(Error::State(_))
    ));
    assert!(matches!(
        other.restore_state(b"garbage"),
        Err(Error::State(_))
    ));
    assert_eq!(bits(&other), before);
    let mut same = Simulation::new(dipole_default()).unwrap();
    assert!(matches!(
        same.restore_state(&blob[..blob.len() - 1]),
        Err(Error::State(_))
    ));
    let mut bad = blob.clone();
    bad[8] ^= 1; // format version
    let e = same.restore_state(&bad).unwrap_err().to_string();
    assert!(e.contains("version"), "{e}");
}

/// Landing on a communication point must not shrink the steps after it: a run cut into many short
/// `advance_to` calls takes about one extra (shortened) step per call, not a cascade of small
/// steps regrowing by doubling, and reaches the same state within the time-integration error.
#[test]
fn communication_points_do_not_multiply_internal_steps() {
    let t_end = 0.05;
    let mut whole = Simulation::new(dipole_default()).unwrap();
    whole.advance_to(t_end).unwrap();
    let mut cut = Simulation::new(dipole_default()).unwrap();
    let calls = 50;
    for k in 1..=calls {
        cut.advance_to(t_end * k as f64 / calls as f64).unwrap();
    }
    let (n_whole, n_cut) = (whole.steps_taken(), cut.steps_taken());
    eprintln!("internal steps: one call {n_whole}, {calls} calls {n_cut}");
    assert!(
        n_cut <= n_whole + 2 * calls as u64,
        "{n_cut} internal steps for {calls} communication steps vs {n_whole} in one call"
    );
    // Same trajectory to the time-integration error, estimated from a run with halved step
    // limits: for a second-order scheme |x - x_exact| ~ (4/3)|x - x_halved|, and the cut run's
    // steps are no larger than the whole run's, so |cut - whole| <= ~(8/3)|whole - halved| < 3x.
    let mut cfg = dipole_default().config().clone();
    cfg.solver.max_displacement_cells *= 0.5;
    cfg.solver.max_gap_fraction *= 0.5;
    let mut halved = Simulation::new(Case::new(cfg).unwrap()).unwrap();
    halved.advance_to(t_end).unwrap();
    let dist = |a: &acdep::ParticleState, b: &acdep::ParticleState| {
        ((a.x - b.x).powi(2) + (a.y - b.y).powi(2)).sqrt()
    };
    for ((a, b), c) in whole
        .particles()
        .iter()
        .zip(cut.particles())
        .zip(halved.particles())
    {
        let (d, err) = (dist(a, b), dist(a, c));
        eprintln!("cut vs whole {d:e} m, integration error estimate {err:e} m");
        assert!(
            d <= 3.0 * err,
            "positions differ by {d:e} m, 3x the integration error {err:e} m"
        );
    }
}
