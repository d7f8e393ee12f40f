//! "No allocation inside a time step": a counting global allocator around `Simulation::step`,
//! after the set-up (and, for `"dipole"`, after the drag-table nodes the run needs were computed).

use acdep::config::{Fidelity, MobilitySolve};
use acdep::{Case, CaseConfig, Simulation};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

struct Counting;
static COUNT: AtomicUsize = AtomicUsize::new(0);
static ON: AtomicBool = AtomicBool::new(false);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        if ON.load(Ordering::Relaxed) {
            COUNT.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        if ON.load(Ordering::Relaxed) {
            COUNT.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations during `steps` steps, and how many of those steps recomputed the resistance.
fn allocations_in_steps(sim: &mut Simulation, steps: usize) -> (usize, usize) {
    let mut reports = [acdep::coupling::StepReport::default(); 64];
    COUNT.store(0, Ordering::SeqCst);
    ON.store(true, Ordering::SeqCst);
    for r in reports.iter_mut().take(steps) {
        *r = sim.step().unwrap();
    }
    ON.store(false, Ordering::SeqCst);
    let recomputed = reports[..steps]
        .iter()
        .filter(|r| r.mobility.iterations > 0)
        .count();
    (COUNT.load(Ordering::SeqCst), recomputed)
}

/// One test function: the counter is global, so the fidelities run one after the other.
#[test]
fn steps_do_not_allocate() {
    let mut cfg = CaseConfig::default_case();
    cfg.model.fidelity = Fidelity::Dipole;
    let mut sim = Simulation::new(Case::new(cfg).unwrap()).unwrap();
    sim.advance_to(0.1).unwrap(); // computes the drag nodes this run visits
    assert_eq!(allocations_in_steps(&mut sim, 50).0, 0, "dipole");

    // With the box corrections, from the start: the first-reflection fields of new nodes go into
    // slots allocated up front.
    let mut cfg = CaseConfig::default_case();
    cfg.model.fidelity = Fidelity::Dipole;
    cfg.model.dipole_interactions = acdep::config::DipoleInteractions::Box;
    let mut sim = Simulation::new(Case::new(cfg).unwrap()).unwrap();
    assert_eq!(allocations_in_steps(&mut sim, 60).0, 0, "dipole, box");

    let mut cfg = CaseConfig::default_case();
    cfg.domain.cells_per_radius = Some(6.0);
    // Two cells: the least contact range a dns grid accepts (the default 0.25a is 1.5 cells here).
    cfg.model.contact_range = Some(2.0 * cfg.particles[0].radius / 6.0);
    let mut sim = Simulation::new(Case::new(cfg).unwrap()).unwrap();
    sim.step().unwrap();
    // Includes electric solves every step and resistance recomputations.
    let (n, recomputed) = allocations_in_steps(&mut sim, 12);
    assert_eq!(n, 0, "dns: {n} allocations in 12 steps");
    assert!(
        recomputed >= 1,
        "the steps should include a resistance recomputation"
    );

    // "spectral" from the start, through the approach and into contact: expansion orders that
    // grow as the gap closes, near clusters, and the resistance both computed and estimated
    // (its default reuse acts in contact). With the default `[solver] mobility` ("auto": the
    // direct mobility solve outside contact, then the resistance) and with the resistance
    // throughout.
    for mobility in [MobilitySolve::Auto, MobilitySolve::Resistance] {
        let mut cfg = CaseConfig::default_case();
        cfg.model.fidelity = Fidelity::Spectral;
        cfg.solver.mobility = mobility;
        let mut sim = Simulation::new(Case::new(cfg).unwrap()).unwrap();
        let (mut total, mut recomputed, mut steps) = (0, 0, 0);
        while sim.time() < 0.3 {
            let (n, r) = allocations_in_steps(&mut sim, 64);
            total += n;
            recomputed += r;
            steps += 64;
        }
        assert_eq!(
            total, 0,
            "spectral, {mobility:?}: {total} allocations in {steps} steps"
        );
        assert!(
            recomputed >= 1 && recomputed < steps,
            "spectral, {mobility:?}: {recomputed} of {steps} steps solved: both paths are wanted"
        );
        assert!(
            sim.active_contacts() > 0,
            "spectral: the pair should be in contact"
        );
    }
}
