//! Reference values shared by several integration tests, each copied from `../shared/reference/`
//! with its source, so that the repository stands alone.

/// (K, d/a, t in degrees, F1x, F1y), copied from `shared/reference/box-dep-fem.md` (curved P2
/// FEM, estimated error < 1e-5 relative): box [-10a, 10a]^2, electrodes at y = +-10a (field
/// amplitude E0 along -y), insulating x = +-10a; centres c1 = -(d/2)(sin t, cos t), c2 = -c1;
/// force on particle 1 in eps_f E0^2 a. K = 0.5 is eps~p/eps~f = 3, K = -0.4 is 3/7.
pub const BOX_FEM: [(f64, f64, f64, f64, f64); 18] = [
    (0.5, 2.5, 0.0, 0.000000, 0.136391),
    (-0.4, 2.5, 0.0, 0.000000, 0.051655),
    (0.5, 2.5, 45.0, 0.093626, -0.053198),
    (-0.4, 2.5, 45.0, 0.035503, -0.055362),
    (0.5, 2.5, 90.0, -0.078973, -0.000000),
    (-0.4, 2.5, 90.0, -0.079617, 0.000000),
    (0.5, 3.0, 0.0, 0.000000, 0.069427),
    (-0.4, 3.0, 0.0, 0.000000, 0.032357),
    (0.5, 3.0, 45.0, 0.048904, -0.035518),
    (-0.4, 3.0, 45.0, 0.022893, -0.029527),
    (0.5, 3.0, 90.0, -0.050412, -0.000000),
    (-0.4, 3.0, 90.0, -0.041686, -0.000000),
    (0.5, 4.0, 0.0, 0.000000, 0.026564),
    (-0.4, 4.0, 0.0, 0.000000, 0.014379),
    (0.5, 4.0, 45.0, 0.019265, -0.016579),
    (-0.4, 4.0, 45.0, 0.010477, -0.011812),
    (0.5, 4.0, 90.0, -0.022752, 0.000000),
    (-0.4, 4.0, 90.0, -0.016252, -0.000000),
];
