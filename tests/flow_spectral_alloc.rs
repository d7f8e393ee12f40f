//! The spectral Stokes solver's workspaces are allocated once in `new`: after that, resistance
//! matrices and mobility solves for moved configurations allocate nothing, the first use of each box-correction
//! level included (its least-squares operator is factorised then, in storage of `new`) (counted
//! with a wrapping global allocator; this test binary holds only this test, so no other thread
//! allocates meanwhile).

use acdep::flow::spectral::{Container, SpectralStokes, SpectralStokesOptions};
use nalgebra::{DMatrix, Vector2};
mod counting_alloc;
use counting_alloc::allocations;

#[test]
fn resistance_allocates_nothing_after_new() {
    // Box: discs in the bulk, near a wall, near a corner and in near contact (every basis level,
    // clusters with high orders), moving between solves so that orders and clusters change. No
    // level's operator is built before the counted window: the first solve factorises the bulk,
    // wall and corner operators, the last one moves disc 3 to the opposite corner (a mirrored
    // corner level, first used there, sharing corner 0's operator).
    let container = Container::Box {
        half_width: 10.0,
        half_height: 8.0,
    };
    let radii = [1.0, 1.0, 0.8, 1.2];
    let mut solver =
        SpectralStokes::new(container, &radii, SpectralStokesOptions::default()).unwrap();
    let at = |s: f64| {
        [
            Vector2::new(-1.0 + s, 0.5),
            Vector2::new(1.2 + s, 0.5),
            Vector2::new(6.0, -6.5 + 0.5 * s),
            Vector2::new(-7.5 - s, -5.6),
        ]
    };
    let mut r = DMatrix::zeros(12, 12);
    assert_eq!(solver.box_operators_built(), [false; 3]);
    let before = allocations();
    for step in 0..7 {
        let s = 0.05 * step as f64;
        let mut centers = at(s);
        if step == 6 {
            centers[3] = Vector2::new(7.5, 5.6);
        }
        // The mobility solve of the same configuration (GMRES in preallocated storage), then
        // the resistance, which flow_at reads.
        let loads = [
            0.3, -1.0, 0.2, 1.0, 0.5, -0.1, 0.0, 0.7, 0.4, -0.6, 0.2, 0.0,
        ];
        let mut velocities = [0.0; 12];
        solver.mobility(&centers, &loads, &mut velocities).unwrap();
        solver.resistance(&centers, &mut r).unwrap();
        let mut v = [0.0; 12];
        v[step] = 1.0;
        // flow_at is not per time step but allocates nothing either.
        let _ = solver.flow_at(&v, Vector2::new(3.0, 2.0)).unwrap();
    }
    let after = allocations();
    assert_eq!(
        after - before,
        0,
        "allocations during mobility / resistance / flow_at"
    );
    // Bulk, wall and corner operators were all factorised inside the window.
    assert_eq!(solver.box_operators_built(), [true; 3]);
    // The circular container as well.
    let mut circle = SpectralStokes::new(
        Container::Circle {
            center: Vector2::zeros(),
            radius: 3.0,
        },
        &[1.0],
        SpectralStokesOptions::default(),
    )
    .unwrap();
    let mut r3 = DMatrix::zeros(3, 3);
    let before = allocations();
    for step in 0..3 {
        let centers = [Vector2::new(0.2 * step as f64, -0.3)];
        let mut velocities = [0.0; 3];
        circle
            .mobility(&centers, &[1.0, 0.5, -0.2], &mut velocities)
            .unwrap();
        circle.resistance(&centers, &mut r3).unwrap();
    }
    assert_eq!(allocations() - before, 0, "circle container");
    assert!(r[(0, 0)] > 0.0 && r3[(0, 0)] > 0.0);
}
