//! Workspaces are allocated once per grid: after the first solve, re-solving for moved particles
//! and computing the DEP loads allocate nothing (counted with a wrapping global allocator; this
//! test binary holds only this test, so no other thread allocates meanwhile).

use acdep::electric::{DepLoad, ElectricBoundary, ElectricSolver};
use acdep::geometry::Circle;
use acdep::grid::Grid;
use nalgebra::{Complex, Vector2};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn re_solving_allocates_nothing() {
    let grid = Grid::centered(160, 160, 20.0, 20.0);
    let mut solver = ElectricSolver::new(grid, ElectricBoundary::ElectrodeBox);
    let ratios = [Complex::new(3.0, -0.5), Complex::new(1e4, 0.0)];
    let at = |dx: f64| {
        [
            Circle::new(Vector2::new(-1.6 + dx, 0.3), 1.0),
            Circle::new(Vector2::new(1.5, -0.4 + dx), 1.0),
        ]
    };
    let mut loads = [DepLoad::default(); 2];
    solver.solve(&at(0.0), &ratios, 1e-8, 200).unwrap();
    solver.dep_loads(&at(0.0), &mut loads);
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    for step in 1..=5 {
        let p = at(0.03 * step as f64);
        solver.solve(&p, &ratios, 1e-8, 200).unwrap();
        solver.dep_loads(&p, &mut loads);
    }
    let after = ALLOCATIONS.load(Ordering::Relaxed);
    assert_eq!(after - before, 0, "allocations during re-solves");
    assert!(loads[0].force.norm() > 0.0);
}
