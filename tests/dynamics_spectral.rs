//! The coupled dynamics on the `"spectral"` fidelity: the physics of `"dns"` solved by multipole
//! expansions (electric, `docs/spectral-electric.md`) and Goursat multipoles with a box correction
//! (Stokes, `docs/spectral-flow.md`), behind the same stepper.
//!
//! The independent reference is `shared/reference/dynamics.md`: body-fitted P2 finite elements
//! for the DEP loads and the 6 x 6 resistance of the default case, integrated by RK4; the pair
//! angle goes from 45 to 85 degrees in 57.346 ms (+- 0.01 ms).

mod common;

use acdep::config::{Fidelity, MobilitySolve};
use acdep::{Case, CaseConfig, Simulation};

/// `shared/reference/dynamics.md`: time from 45 to 85 degrees of the default case (s), and its
/// estimated uncertainty.
const REFERENCE_T85: f64 = 57.346e-3;
const REFERENCE_UNCERTAINTY: f64 = 0.01e-3;

fn spectral_default() -> CaseConfig {
    let mut cfg = CaseConfig::default_case();
    cfg.model.fidelity = Fidelity::Spectral;
    cfg
}

#[test]
fn default_case_turns_from_45_to_85_degrees_in_the_reference_time() {
    let sim = Simulation::new(Case::new(spectral_default()).unwrap()).unwrap();
    let t85 = common::time_to_alignment_of(sim);
    let error = t85 / REFERENCE_T85 - 1.0;
    eprintln!(
        "spectral t(85 deg) = {:.4} ms, reference 57.346 ms: {:+.4} %",
        t85 * 1e3,
        100.0 * error
    );
    // Measured -0.017 % (57.3361 ms at the default step limits and tolerances; -0.010 %,
    // 57.3403 ms, at the step limit of 0.1 cells before issue 16), at the reference's own
    // uncertainty (0.017 %). The bound is the reference's uncertainty plus the measured step
    // error of these limits (halving them changes the dns time by 0.015 %, docs/dynamics.md):
    // 0.03 %.
    assert!(
        (t85 - REFERENCE_T85).abs() < REFERENCE_UNCERTAINTY + 1.3e-4 * REFERENCE_T85,
        "t85 = {t85} s against {REFERENCE_T85} s"
    );
}

/// "+": 1e-2 S/m, "-": 2e-4 S/m (relative permittivity 2.55, in water at 100 kHz), as in
/// `dynamics_scenarios.rs`.
const PLUS: f64 = 1e-2;
const MINUS: f64 = 2e-4;

fn pair(s0: f64, s1: f64, d: f64, angle_deg: f64) -> CaseConfig {
    let mut cfg = spectral_default();
    let a = cfg.particles[0].radius;
    let t = angle_deg.to_radians();
    for (k, (p, s)) in cfg.particles.iter_mut().zip([s0, s1]).enumerate() {
        let sign = if k == 0 { -1.0 } else { 1.0 };
        p.x = sign * 0.5 * d * a * t.sin();
        p.y = sign * 0.5 * d * a * t.cos();
        p.conductivity = s;
    }
    cfg
}

/// The paper's pair scenarios: like pairs chain along the field, unlike pairs turn
/// perpendicular to it, in the opposite sense of revolution.
#[test]
fn like_pairs_align_with_the_field_and_unlike_pairs_turn_perpendicular() {
    for (s0, s1, target) in [(PLUS, PLUS, 0.0), (MINUS, MINUS, 0.0), (PLUS, MINUS, 90.0)] {
        let mut sim = Simulation::new(Case::new(pair(s0, s1, 3.0, 45.0)).unwrap()).unwrap();
        let p = sim.particles();
        let rate = (p[1].x - p[0].x) * (p[1].v - p[0].v) - (p[1].y - p[0].y) * (p[1].u - p[0].u);
        sim.advance_to(0.5).unwrap();
        let angle = sim.pair_angle_degrees().unwrap();
        assert!(
            (angle - target).abs() < 2.0,
            "{s0}/{s1}: {angle} deg, expected {target}"
        );
        assert!(sim.min_gap() > 0.0);
        // Counter-clockwise revolution turns the line of centres (at 45 degrees in the first
        // quadrant) towards the field axis.
        assert_eq!(rate > 0.0, target == 0.0, "{s0}/{s1}: sense {rate}");
    }
}

#[test]
fn save_restore_and_clone_continue_bit_identically() {
    // Both mobility paths; the like pair at gap 0.3a comes into contact within the first steps,
    // so that the direct path switches to the resistance one in the middle of the run.
    for (cfg, mobility) in [
        (pair(PLUS, MINUS, 3.0, 45.0), MobilitySolve::Auto),
        (pair(PLUS, MINUS, 3.0, 45.0), MobilitySolve::Resistance),
        (pair(PLUS, PLUS, 2.3, 30.0), MobilitySolve::Direct),
    ] {
        let mut cfg = cfg;
        cfg.solver.mobility = mobility;
        let mut a = Simulation::new(Case::new(cfg.clone()).unwrap()).unwrap();
        for _ in 0..5 {
            a.step().unwrap();
        }
        a.set_field(4e4, 2e5).unwrap();
        a.step().unwrap();
        let blob = a.save_state();
        let mut b = Simulation::new(Case::new(cfg.clone()).unwrap()).unwrap();
        b.restore_state(&blob).unwrap();
        let mut c = a.clone();
        for s in [&mut a, &mut b, &mut c] {
            for _ in 0..25 {
                s.step().unwrap();
            }
        }
        assert_eq!(a.save_state(), b.save_state(), "{mobility:?}");
        assert_eq!(a.save_state(), c.save_state(), "{mobility:?}");
        assert_eq!(a.particles(), b.particles());
        // Another fidelity's state is refused.
        let mut dipole = cfg;
        dipole.model.fidelity = Fidelity::Dipole;
        dipole.solver.mobility = MobilitySolve::Auto;
        let mut d = Simulation::new(Case::new(dipole).unwrap()).unwrap();
        assert!(d.restore_state(&blob).is_err());
    }
}

/// `[solver] mobility = "direct"` (the default for `"spectral"`) against the resistance path
/// with the matrix computed at every evaluation: the velocities differ by the mobility solve's
/// GMRES residual (1e-9) and by the symmetrisation of R (its defect, 7e-9 for the default pair),
/// so the trajectories agree to about 1e-9 a. Measured: 3.3e-9 a for the default case over
/// 0.5 s (in contact from about 0.08 s, where both paths factorise the same matrix) and 3.2e-8 a
/// for a like pair that comes into contact at once; the time to 85 degrees (before contact)
/// agrees to 4.6e-10 relative. The like pair's figure moved between 8e-9 and 3.2e-8 with changes
/// of summation order alone (the step control in contact amplifies rounding), so its bound is 3
/// times the largest seen, the others about 10 times; the step's own error is 5e-4 a
/// (`default_resistance_reuse_is_within_the_time_step_error`, halving the step).
#[test]
fn the_direct_mobility_solve_gives_the_trajectory_of_the_resistance_path() {
    const TIMES: [f64; 5] = [0.05, 0.1, 0.15, 0.25, 0.5];
    let a = CaseConfig::default_case().particles[0].radius;
    let run = |mut cfg: CaseConfig, mobility: MobilitySolve| {
        cfg.solver.mobility = mobility;
        cfg.solver.resistance_reuse_distance = Some(0.0);
        cfg.solver.resistance_reuse_gap_fraction = Some(0.0);
        let mut sim = Simulation::new(Case::new(cfg).unwrap()).unwrap();
        let (mut gmres, mut contact_steps) = (0, 0);
        let states = TIMES.map(|t| {
            sim.advance_to_with(t, |s, r| {
                if s.active_contacts() == 0 {
                    gmres += r.mobility.iterations;
                } else {
                    contact_steps += 1;
                }
            })
            .unwrap();
            sim.particles()
                .iter()
                .map(|p| (p.x / a, p.y / a))
                .collect::<Vec<_>>()
        });
        (states, gmres, contact_steps)
    };
    for (label, cfg, bound) in [
        ("default case", spectral_default(), 2.5e-8),
        ("like pair at gap 0.3a", pair(PLUS, PLUS, 2.3, 30.0), 1e-7),
    ] {
        let (direct, iterations, contact) = run(cfg.clone(), MobilitySolve::Direct);
        let (resistance, _, _) = run(cfg, MobilitySolve::Resistance);
        let deviation = direct
            .iter()
            .zip(&resistance)
            .flat_map(|(d, r)| d.iter().zip(r))
            .fold(0.0f64, |m, (d, r)| m.max((d.0 - r.0).hypot(d.1 - r.1)));
        eprintln!(
            "{label}: largest deviation {deviation:.2e} a; {iterations} GMRES iterations outside contact, {contact} steps in contact"
        );
        assert!(deviation < bound, "{label}: {deviation}");
        assert!(contact > 0, "{label}: the run reaches contact");
    }
    let t85 = |mobility: MobilitySolve| {
        let mut cfg = spectral_default();
        cfg.solver.mobility = mobility;
        cfg.solver.resistance_reuse_distance = Some(0.0);
        cfg.solver.resistance_reuse_gap_fraction = Some(0.0);
        common::time_to_alignment_of(Simulation::new(Case::new(cfg).unwrap()).unwrap())
    };
    let (direct, resistance) = (t85(MobilitySolve::Direct), t85(MobilitySolve::Resistance));
    eprintln!("t85: direct {direct:.12e} s, resistance {resistance:.12e} s");
    assert!((direct / resistance - 1.0).abs() < 6e-9);
}

#[test]
fn direct_mobility_is_refused_for_fidelities_without_it() {
    for fidelity in [Fidelity::Dns, Fidelity::Dipole] {
        let mut cfg = CaseConfig::default_case();
        cfg.model.fidelity = fidelity;
        cfg.solver.mobility = MobilitySolve::Direct;
        let e = Case::new(cfg).unwrap_err().to_string();
        assert!(
            e.contains("solver.mobility") && e.contains("only \"spectral\""),
            "{e}"
        );
    }
}

#[test]
fn runs_are_deterministic_and_grid_keys_do_not_change_them() {
    let run = |cfg: CaseConfig| {
        let mut sim = Simulation::new(Case::new(cfg).unwrap()).unwrap();
        sim.advance_to(0.02).unwrap();
        sim.save_state()
    };
    let cfg = pair(PLUS, PLUS, 3.0, 30.0);
    let first = run(cfg.clone());
    assert_eq!(first, run(cfg.clone()));
    // The grid keys only set the resolution of field outputs.
    let mut coarse = cfg.clone();
    coarse.domain.cells_per_radius = Some(4.0);
    let mut gridless = cfg;
    gridless.domain.cells_per_radius = None;
    let (a, b) = (run(coarse), run(gridless));
    // The blobs differ in their case fingerprint (the header's last 8 bytes); the states do not.
    let header = 8 + 4 + 8;
    assert_eq!(first[header..], a[header..]);
    assert_eq!(first[header..], b[header..]);
}

/// Issue 12, item 3: `"spectral"` against `"dns"` at 32 cells per radius with its resistance
/// recomputed at every evaluation, on the default case's time from 45 degrees to within 5 degrees
/// of 90. Measured on 2026-12-18 (main 4c19d41, 45 min on a loaded 2-core machine): spectral
/// 57.3407 ms, dns 57.3382 ms, +0.0044 % (and dns -0.014 % from the FEM/RK4 reference 57.346 ms).
/// The acceptance bound is the 0.3 %; the regression guard is 0.01 %, about twice the
/// measured difference. Those runs used the step limit of 0.1 cells of before issue 16; at the
/// default 0.4 (run again on 2026-12-18, 282 s): spectral 57.3361 ms, dns 57.3386 ms, -0.0044 %.
#[test]
#[ignore = "slow: dns at 32 cells per radius with 3N Stokes solves per step, about 5 min on 2 cores"]
fn spectral_agrees_with_dns_at_32_cells_per_radius_on_the_time_to_alignment() {
    let spectral = common::time_to_alignment_of(
        Simulation::new(Case::new(spectral_default()).unwrap()).unwrap(),
    );
    let mut cfg = CaseConfig::default_case();
    cfg.domain.cells_per_radius = Some(32.0);
    cfg.solver.resistance_reuse_distance = Some(0.0);
    cfg.solver.resistance_reuse_gap_fraction = Some(0.0);
    let dns = common::time_to_alignment_of(Simulation::new(Case::new(cfg).unwrap()).unwrap());
    let difference = spectral / dns - 1.0;
    eprintln!(
        "t(85 deg): spectral {:.4} ms, dns 32 cpr every step {:.4} ms: {:+.4} %",
        spectral * 1e3,
        dns * 1e3,
        100.0 * difference
    );
    assert!(difference.abs() < 3e-3, "{difference}");
    assert!(difference.abs() < 1e-4, "regression guard: {difference}");
}

/// The default resistance reuse of `"spectral"` (`acdep::fidelity::spectral::reuse_radius`:
/// 0.01 a and 1 % of the gap at the default tolerance 1e-6 with the quadratic update) costs less
/// accuracy than the time integration at the default step: on the default case, against the
/// resistance computed at every evaluation, the largest deviation of the trajectory over the run
/// (particle 0's position and the pair angle at 0.05, 0.1, 0.15, 0.25 and 0.5 s) is far below the
/// largest deviation that halving the step limit causes, and the time to 85 degrees (reached
/// before contact, where a step is longer than the reuse radius) does not move.
///
/// Measured (2026-12-18): largest deviation with the reuse 5.1e-6 a and 2.6e-4 degrees (at
/// 0.25 s, while the pair in contact turns its last tenth of a degree), with half the step
/// 5.0e-4 a and 1.1e-2 degrees (before contact): 100 and 43 times less. The deviation is not monotone in the
/// radius (0.005 a gave 2.3e-5 a, 0.0022 a 6e-7 a: the step sequence changes with it), so the
/// bound is a quarter of the step error, not the measured ratio.
#[test]
fn default_resistance_reuse_is_within_the_time_step_error() {
    const TIMES: [f64; 5] = [0.05, 0.1, 0.15, 0.25, 0.5];
    let a = CaseConfig::default_case().particles[0].radius;
    let run = |reuse: Option<f64>, step_fraction: f64| {
        let mut cfg = spectral_default();
        // The resistance path (the default "auto" solves for the velocities directly, without
        // the matrix, outside contact).
        cfg.solver.mobility = MobilitySolve::Resistance;
        cfg.solver.resistance_reuse_distance = reuse;
        cfg.solver.resistance_reuse_gap_fraction = reuse;
        cfg.solver.max_displacement_cells *= step_fraction;
        let mut sim = Simulation::new(Case::new(cfg).unwrap()).unwrap();
        TIMES.map(|t| {
            sim.advance_to(t).unwrap();
            let p = &sim.particles()[0];
            (p.x / a, p.y / a, sim.pair_angle_degrees().unwrap())
        })
    };
    let every = run(Some(0.0), 1.0);
    let largest_deviation = |s: &[(f64, f64, f64); 5]| {
        s.iter()
            .zip(&every)
            .fold((0.0f64, 0.0f64), |(p, g), (x, e)| {
                (
                    p.max((x.0 - e.0).hypot(x.1 - e.1)),
                    g.max((x.2 - e.2).abs()),
                )
            })
    };
    let (reuse_pos, reuse_angle) = largest_deviation(&run(None, 1.0));
    let (step_pos, step_angle) = largest_deviation(&run(Some(0.0), 0.5));
    eprintln!(
        "largest deviation: reuse {reuse_pos:.3e} a, {reuse_angle:.3e} deg; half step {step_pos:.3e} a, {step_angle:.3e} deg"
    );
    assert!(reuse_pos < 0.25 * step_pos && reuse_angle < 0.25 * step_angle);
    let t85 = |reuse: Option<f64>| {
        let mut cfg = spectral_default();
        cfg.solver.mobility = MobilitySolve::Resistance;
        cfg.solver.resistance_reuse_distance = reuse;
        cfg.solver.resistance_reuse_gap_fraction = reuse;
        common::time_to_alignment_of(Simulation::new(Case::new(cfg).unwrap()).unwrap())
    };
    let (t_reused, t_every) = (t85(None), t85(Some(0.0)));
    eprintln!("t85: reuse {t_reused:.9e} s, every evaluation {t_every:.9e} s");
    assert!((t_reused / t_every - 1.0).abs() < 1e-9);
}
