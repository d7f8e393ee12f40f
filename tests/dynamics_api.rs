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

#[test]
fn save_restore_and_clone_continue_bit_identically() {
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
