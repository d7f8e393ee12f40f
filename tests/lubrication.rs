//! Near-contact hydrodynamics of the `"dns"` fidelity (issue 13): the lubrication correction of
//! `src/fidelity/lubrication.rs` against an independent reference.
//!
//! The reference is a boundary-integral solution of the same problem (`tests/bim/mod.rs`: rigid
//! circles in the closed box, exact geometry, Gauss-Legendre panels graded into the gap), which
//! shares nothing with acdep's solvers. It is checked here against the published box drag of
//! `shared/reference/stokes.md` (CI), for convergence in its panel order and grading, and against
//! the lubrication limits of eq. L2 as the gap closes (slow tests). Its values for the two
//! configurations of the check (a pair, and a particle near the bottom wall, in a 16a box, at
//! gaps 0.05a to 0.5a) are copied into [`PAIR`] and [`WALL`]; `reference_table_is_reproduced`
//! recomputes them.
//!
//! Modes (quadratic forms `v^T R v` of the grand resistance, `mu = 1`, lengths in `a`): for the
//! pair along x, `squeeze` v = (-1, 0, 0, 1, 0, 0), `shear` (0, -1, 0, 0, 1, 0), `corot`
//! (0, 0, 1, 0, 0, 1), `counter` (0, 0, 1, 0, 0, -1), `cross` the bilinear form of shear and
//! corot; for the particle at the wall the entries `Rxx`, `Ryy` (normal), `Rww`, `Rxw`.

mod bim;

use acdep::config::Fidelity;
use acdep::fidelity::{self, lubrication};
use acdep::flow::StokesSolver;
use acdep::geometry::Circle;
use acdep::{Case, CaseConfig};
use nalgebra::{DMatrix, Vector2};
use std::f64::consts::PI;

/// Box side (in `a`) of the check.
const SIDE: f64 = 16.0;
/// The configurations are shifted off the grid's symmetry lines by this much (in `a`).
const OFFSET: (f64, f64) = (0.0371, 0.0213);
/// The gaps of the check (in `a`).
const GAPS: [f64; 5] = [0.05, 0.1, 0.2, 0.3, 0.5];

/// Boundary-integral reference (`bim::resistance`, order 8, `Resolution::standard` with order 8;
/// converged to 1e-9 relative against order 12 with half the panel lengths, see
/// `reference_table_is_reproduced`): pair modes `[squeeze, shear, corot, counter, cross, R00,
/// R11, R22]` at the gaps of [`GAPS`], centres at `OFFSET -+ (1 + g/2, 0)`.
const PAIR: [[f64; 8]; 5] = [
    [
        1834.675252071,
        65.689697436,
        67.091884246,
        64.068510720,
        -48.040296312,
        462.208382782,
        21.544776700,
        32.793428090,
    ],
    [
        702.299576058,
        48.961115177,
        51.353114460,
        48.931786650,
        -31.840264273,
        179.134595956,
        17.440571338,
        25.074497062,
    ],
    [
        287.011447850,
        36.991066629,
        40.678131308,
        38.963984027,
        -20.564689750,
        75.352770634,
        14.605707280,
        19.913686634,
    ],
    [
        177.781892939,
        31.621118583,
        36.218737797,
        34.930036703,
        -15.679260757,
        48.085516687,
        13.422641710,
        17.790237925,
    ],
    [
        103.264302713,
        26.184382785,
        32.079123119,
        31.270023213,
        -10.916384042,
        29.536195014,
        12.385599095,
        15.840101710,
    ],
];

/// Boundary-integral reference, as [`PAIR`]: one particle at `(OFFSET.0, -SIDE/2 + 1 + g)`,
/// `[Rxx, Ryy, Rww, Rxw]`.
const WALL: [[f64; 4]; 5] = [
    [41.826941262, 1255.038549224, 41.596796653, -0.857929986],
    [30.311408375, 466.110513216, 30.542412928, -0.864323709],
    [22.287457510, 180.776839323, 23.100860568, -0.876106687],
    [18.824388107, 107.212674756, 20.023380328, -0.886551520],
    [15.501854159, 58.178977932, 17.195276972, -0.903439663],
];

fn pair_circles(g: f64) -> Vec<Circle> {
    let d = 2.0 + g;
    let o = Vector2::new(OFFSET.0, OFFSET.1);
    vec![
        Circle::new(o - Vector2::new(0.5 * d, 0.0), 1.0),
        Circle::new(o + Vector2::new(0.5 * d, 0.0), 1.0),
    ]
}

fn wall_circles(g: f64) -> Vec<Circle> {
    vec![Circle::new(
        Vector2::new(OFFSET.0, -0.5 * SIDE + 1.0 + g),
        1.0,
    )]
}

fn quadratic(r: &DMatrix<f64>, u: &[f64], v: &[f64]) -> f64 {
    let mut acc = 0.0;
    for i in 0..u.len() {
        for j in 0..v.len() {
            acc += u[i] * r[(i, j)] * v[j];
        }
    }
    acc
}

fn pair_modes(r: &DMatrix<f64>) -> [f64; 8] {
    let squeeze = [-1.0, 0.0, 0.0, 1.0, 0.0, 0.0];
    let shear = [0.0, -1.0, 0.0, 0.0, 1.0, 0.0];
    let corot = [0.0, 0.0, 1.0, 0.0, 0.0, 1.0];
    let counter = [0.0, 0.0, 1.0, 0.0, 0.0, -1.0];
    [
        quadratic(r, &squeeze, &squeeze),
        quadratic(r, &shear, &shear),
        quadratic(r, &corot, &corot),
        quadratic(r, &counter, &counter),
        quadratic(r, &shear, &corot),
        r[(0, 0)],
        r[(1, 1)],
        r[(2, 2)],
    ]
}

fn wall_modes(r: &DMatrix<f64>) -> [f64; 4] {
    [r[(0, 0)], r[(1, 1)], r[(2, 2)], r[(0, 2)]]
}

const PAIR_NAMES: [&str; 8] = [
    "squeeze", "shear", "corot", "counter", "cross", "R00", "R11", "R22",
];
const WALL_NAMES: [&str; 4] = ["Rxx", "Ryy", "Rww", "Rxw"];

/// A case for the check's box at `cpr` cells per radius (5 um particles), with `circles`.
fn case(cpr: f64, circles: &[Circle]) -> Case {
    let mut cfg = CaseConfig::default_case();
    let a = cfg.particles[0].radius;
    cfg.model.fidelity = Fidelity::Dns;
    cfg.domain.width = SIDE * a;
    cfg.domain.height = SIDE * a;
    cfg.domain.cells_per_radius = Some(cpr);
    // The resistance does not depend on the contact law; the range only has to be resolvable.
    cfg.model.contact_range = Some(0.25 * a);
    let template = cfg.particles[0].clone();
    cfg.particles = circles
        .iter()
        .map(|c| {
            let mut p = template.clone();
            p.x = c.center.x * a;
            p.y = c.center.y * a;
            p
        })
        .collect();
    Case::new(cfg).unwrap()
}

/// The `"dns"` model's resistance (grid + correction) and the grid's alone.
fn dns_resistance(cpr: f64, circles: &[Circle]) -> (DMatrix<f64>, DMatrix<f64>) {
    let case = case(cpr, circles);
    let n = 3 * circles.len();
    let mut model = fidelity::for_case(&case, 0.25).unwrap();
    let mut corrected = DMatrix::zeros(n, n);
    model.resistance(circles, &mut corrected).unwrap();
    // Still symmetric positive definite with the correction (eq. L5: positive semi-definite terms).
    assert_eq!(corrected, corrected.transpose());
    assert!(corrected.clone().cholesky().is_some());
    let tolerance = case.config().solver.stokes_tolerance;
    let mut solver = StokesSolver::new(case.grid(), circles.len());
    let mut grid = DMatrix::zeros(n, n);
    solver
        .resistance(circles, tolerance, 500, &mut grid)
        .unwrap();
    let grid = 0.5 * (&grid + grid.transpose());
    (corrected, grid)
}

/// Largest errors (relative) of the corrected and of the grid's modes against the reference, and
/// the error of each mode, per configuration.
struct Comparison {
    worst_corrected: f64,
    squeeze_grid_at_smallest_gap: f64,
    squeeze_corrected_at_smallest_gap: f64,
}

/// The error of a mode relative to its reference; for the couplings (`cross`, `Rxw`) relative to
/// the geometric mean of the two diagonal modes they couple, the scale on which they act.
fn compare(cpr: f64) -> Comparison {
    let mut worst_corrected: f64 = 0.0;
    let (mut sq_grid, mut sq_corr) = (0.0, 0.0);
    for (k, &g) in GAPS.iter().enumerate() {
        // Below half a cell the grid's resistance of a gap depends on where the particles sit on
        // the grid and no correction of eq. L5 applies (measured at 8 cells per radius, 0.4
        // cells: +34 % on the wall's normal resistance after correction); a grid that resolves
        // the contact range (two cells at least) keeps settled gaps above about one cell.
        if g * cpr < 0.75 {
            continue;
        }
        let (corrected, grid) = dns_resistance(cpr, &pair_circles(g));
        let (c, r, e) = (pair_modes(&corrected), pair_modes(&grid), PAIR[k]);
        let mut line = format!("pair {cpr} cpr, gap {g} ({:.1} cells):", g * cpr);
        for m in 0..8 {
            let scale = if m == 4 {
                (e[1] * e[2]).sqrt()
            } else {
                e[m].abs()
            };
            let (ec, eg) = ((c[m] - e[m]) / scale, (r[m] - e[m]) / scale);
            worst_corrected = worst_corrected.max(ec.abs());
            line += &format!(
                " {} {:+.2}%->{:+.2}%",
                PAIR_NAMES[m],
                100.0 * eg,
                100.0 * ec
            );
            if m == 0 && sq_grid == 0.0 {
                // The smallest gap compared.
                (sq_grid, sq_corr) = (eg, ec);
            }
        }
        println!("{line}");
        let (corrected, grid) = dns_resistance(cpr, &wall_circles(g));
        let (c, r, e) = (wall_modes(&corrected), wall_modes(&grid), WALL[k]);
        let mut line = format!("wall {cpr} cpr, gap {g} ({:.1} cells):", g * cpr);
        for m in 0..4 {
            let scale = if m == 3 {
                (e[0] * e[2]).sqrt()
            } else {
                e[m].abs()
            };
            let (ec, eg) = ((c[m] - e[m]) / scale, (r[m] - e[m]) / scale);
            worst_corrected = worst_corrected.max(ec.abs());
            line += &format!(
                " {} {:+.2}%->{:+.2}%",
                WALL_NAMES[m],
                100.0 * eg,
                100.0 * ec
            );
        }
        println!("{line}");
    }
    Comparison {
        worst_corrected,
        squeeze_grid_at_smallest_gap: sq_grid,
        squeeze_corrected_at_smallest_gap: sq_corr,
    }
}

/// The reference itself: the centred cylinder in the 20a box against the independent
/// body-fitted finite-element value of `shared/reference/stokes.md`, F/(mu U) = 9.075664
/// (estimated error 4e-7). Measured: 9.0756641 (order 8, 1192 nodes).
#[test]
fn boundary_integral_reference_reproduces_the_box_drag() {
    let mut res = bim::Resolution::standard();
    res.order = 8;
    let (r, nodes) = bim::resistance(20.0, 20.0, &[(Vector2::new(0.0, 0.0), 1.0)], res);
    println!("centred cylinder, 20a box, {nodes} nodes:\n{r:.8}");
    assert!((r[(0, 0)] - 9.075664).abs() < 1e-6, "{}", r[(0, 0)]);
    assert!((r[(1, 1)] - 9.075664).abs() < 1e-6, "{}", r[(1, 1)]);
    // The rotation: between the unbounded 4 pi and the circular container of radius 10 a,
    // 4 pi b^2 / (b^2 - a^2) = 12.6933 (the square box is a little larger).
    assert!(r[(2, 2)] > 4.0 * PI && r[(2, 2)] < 12.6933, "{}", r[(2, 2)]);
    // Symmetric; no coupling on the symmetry lines.
    for i in 0..3 {
        for j in 0..3 {
            assert!((r[(i, j)] - r[(j, i)]).abs() < 1e-10);
            if i != j {
                assert!(r[(i, j)].abs() < 1e-9, "R[{i}{j}] = {}", r[(i, j)]);
            }
        }
    }
}

/// Item 2 of the issue: the near-field correction against the exact two-cylinder and
/// cylinder-wall resistance at gaps 0.05a to 0.5a, at 16 cells per radius (0.8 to 8 cells).
#[test]
fn near_field_correction_matches_the_exact_resistance_at_16_cells_per_radius() {
    let c = compare(16.0);
    println!(
        "16 cpr: worst corrected error {:.2}%; squeeze at 0.05a {:.1}% -> {:.1}%",
        100.0 * c.worst_corrected,
        100.0 * c.squeeze_grid_at_smallest_gap,
        100.0 * c.squeeze_corrected_at_smallest_gap
    );
    // The grid alone misses a quarter of the squeeze resistance at 0.8 cells ...
    assert!(c.squeeze_grid_at_smallest_gap < -0.2);
    // ... the correction brings every mode within 8.5 %: twice the measured worst error, 4.25 %
    // (the squeeze of the pair at 0.8 cells; -24.4 % uncorrected), the wall's normal resistance
    // from -32.4 % to +0.6 % at 0.8 cells, every mode within 1.8 % from 1.6 cells on.
    assert!(c.worst_corrected < 0.085);
}

/// As above at 32 cells per radius (1.6 to 16 cells) and at 8 (0.8 to 4 cells: the gap of 0.05a
/// is 0.4 cells there, below what any correction can repair, and skipped).
#[test]
#[ignore = "slow: 18 grand resistances, 10 on 512^2 cells (several minutes)"]
fn near_field_correction_matches_the_exact_resistance_at_8_and_32_cells_per_radius() {
    for cpr in [32.0, 8.0] {
        let c = compare(cpr);
        println!(
            "{cpr} cpr: worst corrected error {:.2}%; squeeze at 0.05a {:.1}% -> {:.1}%",
            100.0 * c.worst_corrected,
            100.0 * c.squeeze_grid_at_smallest_gap,
            100.0 * c.squeeze_corrected_at_smallest_gap
        );
        assert!(c.worst_corrected < 0.10);
    }
}

/// The leading-order coefficients of eq. L2 are the small-gap limit of the exact resistance:
/// `R / lubrication -> 1` as the gap closes. The remainder (the far field and the next terms of
/// the thin-film expansion) is O(1) against the squeeze's `g^-3/2` and the tangential `g^-1/2`,
/// so the ratio approaches 1 like `g` (squeeze) and `g^1/2` (tangential): measured, the excess
/// over 1 halves (2.01x) and falls by 1.46x (against sqrt 2 = 1.41x) from 0.01a to 0.005a.
/// Extrapolated to zero gap with those orders from 0.005a and 0.01a.
#[test]
#[ignore = "slow: four boundary-integral solves with panels graded to 0.005a (about ten minutes)"]
fn lubrication_coefficients_are_the_small_gap_limit_of_the_exact_resistance() {
    let mut res = bim::Resolution::standard();
    res.order = 8;
    res.min_panel = 5e-4;
    let ratio = |g: f64| {
        let (pair, _) = bim::resistance(
            SIDE,
            SIDE,
            &pair_circles(g)
                .iter()
                .map(|c| (c.center, c.radius))
                .collect::<Vec<_>>(),
            res,
        );
        let (wall, _) = bim::resistance(SIDE, SIDE, &[(wall_circles(g)[0].center, 1.0)], res);
        let p = pair_modes(&pair);
        // Pair: squeeze V_n = 2; co-rotation Delta = -2 (eq. L3), so 4 c_S.
        let squeeze = p[0] / (4.0 * lubrication::squeeze_coefficient(0.5, g));
        let corot = p[2] / (4.0 * lubrication::tangential_coefficient(0.5, g));
        // Wall: normal V_n^2 = 1; translation S^2 = Delta^2 = 1, so 2 c_S.
        let normal = wall[(1, 1)] / lubrication::squeeze_coefficient(1.0, g);
        let tangential = wall[(0, 0)] / (2.0 * lubrication::tangential_coefficient(1.0, g));
        [squeeze, corot, normal, tangential]
    };
    let (g1, g2) = (0.005, 0.01);
    let (r1, r2) = (ratio(g1), ratio(g2));
    let modes = [
        ("pair squeeze", 1.0),
        ("pair co-rotation", 0.5),
        ("wall normal", 1.0),
        ("wall tangential", 0.5),
    ];
    for (k, (name, order)) in modes.iter().enumerate() {
        let (w1, w2) = (f64::powf(g1, *order), f64::powf(g2, *order));
        let limit = (r1[k] * w2 - r2[k] * w1) / (w2 - w1);
        println!(
            "{name}: exact / lubrication = {:.5} at {g1}a, {:.5} at {g2}a, extrapolated \
             (remainder ~ g^{order}) {limit:.5}",
            r1[k], r2[k]
        );
        assert!((limit - 1.0).abs() < 0.01, "{name}: {limit}");
    }
}

/// The reference values of [`PAIR`] and [`WALL`] are what `bim::resistance` gives, and they are
/// converged: order 12 with half the panel lengths changes them by less than 1e-7.
#[test]
#[ignore = "slow: 12 boundary-integral solves, two at order 12 (most of an hour on a shared machine)"]
fn reference_table_is_reproduced() {
    let mut res = bim::Resolution::standard();
    res.order = 8;
    for (k, &g) in GAPS.iter().enumerate() {
        let pair: Vec<_> = pair_circles(g)
            .iter()
            .map(|c| (c.center, c.radius))
            .collect();
        let (r, _) = bim::resistance(SIDE, SIDE, &pair, res);
        let m = pair_modes(&r);
        for j in 0..8 {
            assert!(
                (m[j] - PAIR[k][j]).abs() < 1e-7 * PAIR[k][j].abs().max(1.0),
                "{g} {j}"
            );
        }
        let (r, _) = bim::resistance(SIDE, SIDE, &[(wall_circles(g)[0].center, 1.0)], res);
        let m = wall_modes(&r);
        for j in 0..4 {
            assert!(
                (m[j] - WALL[k][j]).abs() < 1e-7 * WALL[k][j].abs().max(1.0),
                "{g} {j}"
            );
        }
    }
    let mut fine = res;
    fine.order = 12;
    fine.alpha = 0.5;
    let pair: Vec<_> = pair_circles(0.05)
        .iter()
        .map(|c| (c.center, c.radius))
        .collect();
    let m = pair_modes(&bim::resistance(SIDE, SIDE, &pair, fine).0);
    for j in 0..8 {
        let e = (m[j] - PAIR[0][j]).abs() / PAIR[0][j].abs();
        println!(
            "pair 0.05a {}: order 12, alpha 0.5 {:.9} ({e:.1e})",
            PAIR_NAMES[j], m[j]
        );
        assert!(e < 1e-7);
    }
    let m =
        wall_modes(&bim::resistance(SIDE, SIDE, &[(wall_circles(0.05)[0].center, 1.0)], fine).0);
    for j in 0..4 {
        let e = (m[j] - WALL[0][j]).abs() / WALL[0][j].abs();
        println!(
            "wall 0.05a {}: order 12, alpha 0.5 {:.9} ({e:.1e})",
            WALL_NAMES[j], m[j]
        );
        assert!(e < 1e-7);
    }
}

/// The two exact references agree: the `"spectral"` fidelity's grand resistance (Goursat
/// multipoles with wall images and a box correction, `docs/spectral-flow.md`, on main since this
/// test was written) against the boundary-integral table above, for every mode of the pair and
/// the wall configurations at gaps 0.05a to 0.5a. Two independent constructions of the same
/// resistance, so the correction's reference is not one solver's artefact. About 15 s.
#[test]
fn spectral_resistance_matches_the_boundary_integral_reference() {
    let mut worst: f64 = 0.0;
    for (k, &g) in GAPS.iter().enumerate() {
        for (wall, circles) in [(false, pair_circles(g)), (true, wall_circles(g))] {
            let mut cfg = case(16.0, &circles).config().clone();
            cfg.model.fidelity = Fidelity::Spectral;
            let case = Case::new(cfg).unwrap();
            let n = 3 * circles.len();
            let mut model = fidelity::for_case(&case, 0.25).unwrap();
            let mut r = DMatrix::zeros(n, n);
            model.resistance(&circles, &mut r).unwrap();
            let (got, exact, names): (Vec<f64>, Vec<f64>, &[&str]) = if wall {
                (wall_modes(&r).to_vec(), WALL[k].to_vec(), &WALL_NAMES)
            } else {
                (pair_modes(&r).to_vec(), PAIR[k].to_vec(), &PAIR_NAMES)
            };
            let mut line = format!("{} gap {g}:", if wall { "wall" } else { "pair" });
            for m in 0..got.len() {
                let scale = match (wall, m) {
                    (false, 4) => (exact[1] * exact[2]).sqrt(),
                    (true, 3) => (exact[0] * exact[2]).sqrt(),
                    _ => exact[m].abs(),
                };
                let e = (got[m] - exact[m]) / scale;
                worst = worst.max(e.abs());
                line += &format!(" {} {:+.2e}", names[m], e);
            }
            println!("{line}");
        }
    }
    println!("worst relative difference {worst:.2e}");
    // Measured: 8.1e-7 now (the wall's normal mode at 0.05a), 8.9e-7 with the truncated-SVD box
    // operator and 1.22e-6 with earlier truncation rules (every pair mode within 1.6e-7): the
    // order of the spectral tolerance (1e-6); asserted at about twice the largest of these.
    assert!(worst < 2.5e-6, "{worst}");
}
