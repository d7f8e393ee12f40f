//! Verification of the spectral Stokes solver (`acdep::flow::spectral`, `docs/spectral-flow.md`).
//!
//! Reference values, copied here so that the repository stands alone:
//! * `shared/reference/stokes.md`: one cylinder at the centre of a closed 20a x 20a box,
//!   `F/(mu U) = 9.075664` (body-fitted P2 FEM on four nested meshes, estimated error 4e-7
//!   absolute); Faxen (1946) via Happel & Brenner (1965), the cylinder midway in a closed channel
//!   of half-width `l = a/k`, `F/(mu U) = 4 pi / [ln(1/k) - 0.9157 + 1.7244 k^2 - 1.7302 k^4 +
//!   2.4056 k^6 - 4.5913 k^8]`, 8.9507, 16.5328, 29.1626 for k = 0.1, 0.2, 0.3 ("accurate to about
//!   1e-4 relative for k <= 0.3"); concentric cylinders (exact):
//!   `F = 4 pi mu U / [ln(b/a) - (b^2 - a^2)/(b^2 + a^2)]` (34.04502 for a/b = 0.3, 134.9088 for
//!   0.5), `T = 4 pi mu Omega a^2 b^2 / (b^2 - a^2)`.
//! * `shared/reference/dynamics.md`: the 6 x 6 resistance matrix of the default case (two discs
//!   of radius 1 at -(d/2)(sin 45, cos 45) and +(d/2)(sin 45, cos 45), d = 3, box 20a x 20a), from
//!   a Taylor-Hood P2-P1 FEM on the mesh "h", printed to 4 decimals.
//! * Wannier (1950), "A contribution to the hydrodynamics of lubrication", Quart. Appl. Math. 8:
//!   the exact stream function of the rotating eccentric annulus (implemented below).
//! * Lubrication (derived in `docs/spectral-flow.md`): squeeze force `3 sqrt(2) pi (a/g)^(3/2)`
//!   for a cylinder approaching a plane wall, `(3 pi / 2)(a/g)^(3/2)` for two equal cylinders.

use acdep::flow::spectral::{Container, SpectralStokes, SpectralStokesOptions};
use acdep::flow::StokesSolver;
use acdep::geometry::Circle;
use acdep::grid::Grid;
use acdep::Error;
use nalgebra::{DMatrix, Vector2};
use std::f64::consts::PI;

const BOX20: Container = Container::Box {
    half_width: 10.0,
    half_height: 10.0,
};

fn options(tolerance: f64, max_order: usize) -> SpectralStokesOptions {
    SpectralStokesOptions {
        tolerance,
        max_order,
    }
}

fn resistance(
    container: Container,
    radii: &[f64],
    centers: &[Vector2<f64>],
    opts: SpectralStokesOptions,
    order: Option<usize>,
) -> DMatrix<f64> {
    let mut s = SpectralStokes::new(container, radii, opts).expect("solver");
    s.set_order_override(order);
    let n = 3 * radii.len();
    let mut r = DMatrix::zeros(n, n);
    s.resistance(centers, &mut r).expect("resistance");
    r
}

fn max_abs(m: &DMatrix<f64>) -> f64 {
    m.iter().fold(0.0f64, |a, v| a.max(v.abs()))
}

fn asymmetry(r: &DMatrix<f64>) -> f64 {
    max_abs(&(r - r.transpose())) / max_abs(r)
}

/// The default case's discs (dynamics.md): d = 3 at 45 degrees to the field (y) axis.
fn default_pair() -> [Vector2<f64>; 2] {
    let s45 = 0.5f64.sqrt();
    [
        Vector2::new(-1.5 * s45, -1.5 * s45),
        Vector2::new(1.5 * s45, 1.5 * s45),
    ]
}

#[test]
fn single_disc_in_the_20a_box_matches_the_fem_reference() {
    let r = resistance(
        BOX20,
        &[1.0],
        &[Vector2::zeros()],
        SpectralStokesOptions::default(),
        None,
    );
    let (fem, fem_error) = (9.075664, 4e-7);
    let err = (r[(0, 0)] - fem).abs();
    println!(
        "F/(mu U) = {:.9} (FEM {fem}), |difference| {err:.2e}",
        r[(0, 0)]
    );
    // Measured 3.2e-7 (2.9e-7 with the earlier truncated-SVD operator of the box correction):
    // inside the FEM's own error bar (4e-7); the bound adds our measured
    // difference once more for the box basis's floor.
    assert!(err < fem_error + 3e-7, "{}", r[(0, 0)]);
    // By symmetry the translations are equal and decouple from each other and from rotation, up
    // to rounding in the wall data amplified by the regularised least-squares operator (Tikhonov,
    // lambda = 1e-9 sigma_max: gain at most 1 / (2 lambda)): measured 6.9e-9 (3.2e-9 with the
    // truncated SVD of cutoff 1e-10 it replaced).
    let sym = [(0, 1), (0, 2), (1, 2)]
        .iter()
        .fold((r[(0, 0)] - r[(1, 1)]).abs(), |m, &(i, j)| {
            m.max(r[(i, j)].abs()).max(r[(j, i)].abs())
        })
        / r[(0, 0)];
    println!("symmetry defect {sym:.1e}");
    assert!(sym < 1.5e-8, "{r}");
}

fn faxen(k: f64) -> f64 {
    4.0 * PI
        / ((1.0 / k).ln() - 0.9157 + 1.7244 * k.powi(2) - 1.7302 * k.powi(4) + 2.4056 * k.powi(6)
            - 4.5913 * k.powi(8))
}

#[test]
fn faxen_channel_drag_and_the_end_walls() {
    for (k, table) in [(0.1, 8.9507), (0.2, 16.5328), (0.3, 29.1626)] {
        assert!((faxen(k) - table).abs() < 1e-4 * table, "series as typed");
    }
    for k in [0.1, 0.2, 0.3] {
        let l = 1.0 / k;
        let drag = |aspect: f64| {
            let r = resistance(
                Container::Box {
                    half_width: aspect * l,
                    half_height: l,
                },
                &[1.0],
                &[Vector2::zeros()],
                options(1e-8, 64),
                None,
            );
            r[(0, 0)]
        };
        let (f3, f4) = (drag(3.0), drag(4.0));
        let rel = f3 / faxen(k) - 1.0;
        // The series' own error: its constant 0.9157 is rounded to 5e-5 (relative effect
        // 5e-5 / denominator) and the first omitted term, c k^10 with |c| <= 10 from the pattern of
        // the coefficients (1.72, -1.73, 2.41, -4.59), is 10 k^10 / denominator.
        let denom = 4.0 * PI / faxen(k);
        let series_error = (5e-5 + 10.0 * k.powi(10)) / denom;
        println!("k {k}: F {f3:.7} series {:.7} rel {rel:.2e} (series error {series_error:.1e}); channel 6l vs 8l long: {:.1e}", faxen(k), f4 / f3 - 1.0);
        assert!(rel.abs() < series_error, "k {k}: {rel:e}");
        // The end walls do not matter: a channel 8l long gives the same drag as 6l (the
        // disturbance decays like exp(-2.1 x/l)).
        assert!((f4 / f3 - 1.0).abs() < 1e-6, "{f3} {f4}");
    }
}

#[test]
fn concentric_annulus_is_exact() {
    for ab in [0.3, 0.5] {
        let b: f64 = 1.0 / ab;
        let center = Vector2::new(0.3, -0.2);
        let r = resistance(
            Container::Circle { center, radius: b },
            &[1.0],
            &[center],
            SpectralStokesOptions::default(),
            None,
        );
        let f = 4.0 * PI / (b.ln() - (b * b - 1.0) / (b * b + 1.0));
        let t = 4.0 * PI * b * b / (b * b - 1.0);
        let table = if ab == 0.3 { 34.04502 } else { 134.9088 };
        assert!((f - table).abs() < 1e-6 * table, "exact formula as typed");
        println!(
            "a/b {ab}: F {:.10} exact {f:.10}; T {:.10} exact {t:.10}",
            r[(0, 0)],
            r[(2, 2)]
        );
        // Exact up to rounding (one Fourier mode carries the whole solution).
        assert!((r[(0, 0)] / f - 1.0).abs() < 1e-12 && (r[(1, 1)] / f - 1.0).abs() < 1e-12);
        assert!((r[(2, 2)] / t - 1.0).abs() < 1e-12);
        assert!(r[(0, 2)].abs() < 1e-12 * f && r[(0, 1)].abs() < 1e-12 * f);
    }
}

/// Wannier (1950) stream function of the annulus between an inner cylinder (radius `r1`, centre
/// `(0, -e)`, surface speed `v1`) and an outer one (radius `r2`, centre at the origin, surface
/// speed `v2`), in bipolar form; the velocity is `u = -psi_y`, `v = psi_x`.
fn wannier_psi(x: f64, y: f64, r1: f64, r2: f64, e: f64, v1: f64, v2: f64) -> f64 {
    let d1 = (r2 * r2 - r1 * r1) / (2.0 * e) - 0.5 * e;
    let d2 = d1 + e;
    let s = (d1 * d1 - r1 * r1).sqrt();
    let (l1, l2) = (((d1 + s) / (d1 - s)).ln(), ((d2 + s) / (d2 - s)).ln());
    let q = r1 * v1 + r2 * v2;
    let sum2 = r1 * r1 + r2 * r2;
    let den = sum2 * (l1 - l2) - 4.0 * s * e;
    let shear = r1 * r1 * r2 * r2 * (v1 / r1 - v2 / r2);
    let curl = 2.0 * (d2 * d2 - d1 * d1) * q / (sum2 * den) + shear / (s * sum2 * (d2 - d1));
    let a = -0.5 * (d1 * d2 - s * s) * curl;
    let b = (d1 + s) * (d2 + s) * curl;
    let c = (d1 - s) * (d2 - s) * curl;
    let d = (d1 * l2 - d2 * l1) * q / den
        - 2.0 * s * ((r2 * r2 - r1 * r1) / sum2) * q / den
        - shear / (sum2 * e);
    let ee = 0.5 * (l1 - l2) * q / den;
    let f = e * q / den;
    let y = y + d2;
    let (sp, sm) = (s + y, s - y);
    let (zp, zm) = (x * x + sp * sp, x * x + sm * sm);
    let l = (zp / zm).ln();
    a * l + b * y * sp / zp + c * y * sm / zm + d * y + ee * (x * x + y * y + s * s) + f * y * l
}

/// The velocity of the Wannier flow (inner cylinder rotating at Omega = 1) by fourth-order
/// central differences of the stream function.
fn wannier_velocity(p: Vector2<f64>, r1: f64, r2: f64, e: f64) -> Vector2<f64> {
    let h = 1e-3;
    let psi = |x: f64, y: f64| wannier_psi(x, y, r1, r2, e, r1, 0.0);
    let d =
        |g: &dyn Fn(f64) -> f64| (8.0 * (g(h) - g(-h)) - (g(2.0 * h) - g(-2.0 * h))) / (12.0 * h);
    Vector2::new(-d(&|t| psi(p.x, p.y + t)), d(&|t| psi(p.x + t, p.y)))
}

#[test]
fn eccentric_annulus_rotation_matches_wannier() {
    let (r1, r2) = (1.0, 2.0);
    for e in [0.5, 0.75] {
        let inner = Vector2::new(0.0, -e);
        // The transcribed formula satisfies its boundary conditions.
        for k in 0..16 {
            let th = 2.0 * PI * k as f64 / 16.0;
            let (er, et) = (
                Vector2::new(th.cos(), th.sin()),
                Vector2::new(-th.sin(), th.cos()),
            );
            assert!((wannier_velocity(inner + r1 * er, r1, r2, e) - r1 * et).norm() < 1e-9);
            assert!(wannier_velocity(r2 * er, r1, r2, e).norm() < 1e-9);
        }
        let mut s = SpectralStokes::new(
            Container::Circle {
                center: Vector2::zeros(),
                radius: r2,
            },
            &[r1],
            options(1e-10, 64),
        )
        .unwrap();
        let mut r = DMatrix::zeros(3, 3);
        s.resistance(&[inner], &mut r).unwrap();
        // Torque on the inner cylinder from the exact field: T = a^2 int sigma_r_theta dtheta,
        // sigma_r_theta = du_theta/dr - u_theta/r on the rigidly rotating circle (u_r = 0 along it),
        // du_theta/dr by a one-sided fourth-order difference, the trapezoid rule in theta.
        let n = 256;
        let mut torque = 0.0;
        for k in 0..n {
            let th = 2.0 * PI * k as f64 / n as f64;
            let (er, et) = (
                Vector2::new(th.cos(), th.sin()),
                Vector2::new(-th.sin(), th.cos()),
            );
            let ut = |rr: f64| wannier_velocity(inner + rr * er, r1, r2, e).dot(&et);
            let h = 2e-3;
            let dudr = (-25.0 * ut(r1) + 48.0 * ut(r1 + h) - 36.0 * ut(r1 + 2.0 * h)
                + 16.0 * ut(r1 + 3.0 * h)
                - 3.0 * ut(r1 + 4.0 * h))
                / (12.0 * h);
            torque += (dudr - ut(r1) / r1) * r1 * r1;
        }
        torque *= -2.0 * PI / n as f64; // torque on the fluid = R_ww Omega
        let mut field: f64 = 0.0;
        for k in 0..40 {
            let th = 0.37 + 0.61 * k as f64;
            let p = inner
                + (1.0 + 0.5 * (r2 - r1 - e) + 0.03 * (k % 3) as f64)
                    * Vector2::new(th.cos(), th.sin());
            let (w, _) = s.flow_at(&[0.0, 0.0, 1.0], p).unwrap();
            field = field.max((w - wannier_velocity(p, r1, r2, e)).norm());
        }
        println!("e {e}: torque {torque:.10} vs R_ww {:.10} (rel {:.1e}); field max diff {field:.1e}; R {r:.6}", r[(2, 2)], r[(2, 2)] / torque - 1.0);
        // Measured 6e-10 and 2e-10 (the finite differences of the exact field: about 1e-10).
        assert!((r[(2, 2)] / torque - 1.0).abs() < 2e-9);
        // Measured 1.3e-6 (the field converges like rho^p, R like rho^2p).
        assert!(field < 3e-6, "{field}");
        // Mirror symmetry about the line of centres (the y axis): u_y does not couple to u_x or
        // Omega.
        assert!(r[(1, 0)].abs() < 1e-10 * r[(1, 1)] && r[(1, 2)].abs() < 1e-10 * r[(1, 1)]);
    }
}

/// The FEM matrix of dynamics.md (mesh h), order p0.ux, p0.uy, p0.omega, p1.ux, p1.uy, p1.omega.
fn fem_default_pair() -> DMatrix<f64> {
    DMatrix::from_row_slice(
        6,
        6,
        &[
            13.3099, 3.6206, -0.1538, -5.3479, -5.1836, -2.1037, //
            3.6206, 13.3099, 0.1538, -5.1836, -5.3479, 2.1037, //
            -0.1538, 0.1538, 14.0551, 2.1037, -2.1037, 0.1287, //
            -5.3479, -5.1836, 2.1037, 13.3099, 3.6205, 0.1538, //
            -5.1836, -5.3479, -2.1037, 3.6205, 13.3099, -0.1538, //
            -2.1037, 2.1037, 0.1287, 0.1538, -0.1538, 14.0551,
        ],
    )
}

#[test]
fn default_pair_matches_the_fem_matrix() {
    let r = resistance(
        BOX20,
        &[1.0, 1.0],
        &default_pair(),
        SpectralStokesOptions::default(),
        None,
    );
    let r_hi = resistance(
        BOX20,
        &[1.0, 1.0],
        &default_pair(),
        options(1e-10, 64),
        None,
    );
    let fem = fem_default_pair();
    let diff = max_abs(&(&r - &fem));
    println!("R =\n{r:.6}max |R - FEM| = {diff:.2e} ({:.1e} of the largest entry); |R(1e-6) - R(1e-10)| {:.1e}; asymmetry {:.1e}", diff / max_abs(&fem), max_abs(&(&r - &r_hi)) / max_abs(&r), asymmetry(&r));
    // The lead's criterion: within 1e-4 of the largest entry (measured 8.5e-5). Entry by entry
    // the FEM's mesh-h values sit 7e-4..1.2e-3 above ours in magnitude; that is the FEM's error:
    // the same FEM family on four nested meshes gives the single disc to 4e-7, where we agree
    // (test above), a conforming FEM bounds the diagonal from above (ours are below), and our
    // R is converged to 1e-9 in order and box basis and satisfies the boundary conditions a
    // posteriori (docs/spectral-flow.md).
    assert!(diff < 1e-4 * max_abs(&fem), "{diff}");
    assert!(max_abs(&(&r - &r_hi)) < 1e-6 * max_abs(&r));
    // The exact symmetries of the configuration (reflection in the line y = x, and the point
    // reflection exchanging the discs): R_xx = R_yy and the pattern of the FEM matrix, up to the
    // rounding floor of the box correction (see the single-disc test).
    let sym = [(0, 0, 1, 1), (0, 0, 3, 3), (2, 2, 5, 5), (0, 3, 1, 4)]
        .iter()
        .fold(0.0f64, |m, &(a, b, c, d)| {
            m.max((r[(a, b)] - r[(c, d)]).abs())
        })
        / max_abs(&r);
    println!("symmetry defect {sym:.1e}");
    // measured 7.7e-9 (6.4e-9 with the truncated-SVD operator)
    assert!(sym < 1.5e-8);
    for i in 0..6 {
        for j in 0..6 {
            // same signs as the FEM (entries of size 0.1 and above)
            if fem[(i, j)].abs() > 0.1 {
                assert!(r[(i, j)].signum() == fem[(i, j)].signum(), "({i},{j})");
            }
        }
    }
}

/// Relative error against order `p` of R for a configuration, against a reference order.
fn order_errors(
    container: Container,
    radii: &[f64],
    c: &[Vector2<f64>],
    orders: &[usize],
    reference: usize,
) -> Vec<f64> {
    let rref = resistance(
        container,
        radii,
        c,
        options(1e-12, reference),
        Some(reference),
    );
    let scale = max_abs(&rref);
    orders
        .iter()
        .map(|&p| {
            max_abs(&(resistance(container, radii, c, options(1e-12, reference), Some(p)) - &rref))
                / scale
        })
        .collect()
}

/// The bipolar convergence factor of a pair of equal discs at centre distance d (eq. F13).
fn rho(d: f64) -> f64 {
    0.5 * (d - (d * d - 4.0).sqrt())
}

/// A configuration of the convergence studies.
struct Case {
    label: &'static str,
    radii: Vec<f64>,
    centers: Vec<Vector2<f64>>,
}

/// The pair at gaps 1, 0.25, 0.05 and the disc at gaps 0.25, 0.05 from the bottom wall, in the
/// 20a box (off the symmetry lines), with their bipolar factors rho (eq. F13).
fn convergence_cases() -> Vec<(Case, f64)> {
    let pair = |label, gap: f64| {
        let d = 2.0 + gap;
        (
            Case {
                label,
                radii: vec![1.0, 1.0],
                centers: vec![
                    Vector2::new(0.3 - 0.5 * d, 0.2),
                    Vector2::new(0.3 + 0.5 * d, 0.2),
                ],
            },
            rho(d),
        )
    };
    let wall = |label, gap: f64| {
        (
            Case {
                label,
                radii: vec![1.0],
                centers: vec![Vector2::new(0.3, -9.0 + gap)],
            },
            rho(2.0 * (1.0 + gap)),
        )
    };
    vec![
        pair("pair gap 1", 1.0),
        pair("pair gap 0.25", 0.25),
        pair("pair gap 0.05", 0.05),
        wall("wall gap 0.25", 0.25),
        wall("wall gap 0.05", 0.05),
    ]
}

#[test]
fn error_decays_exponentially_in_the_order_at_the_predicted_rate() {
    let orders: [(&[usize], usize); 5] = [
        (&[4, 8, 12], 40),
        (&[8, 16, 24, 32], 60),
        (&[40, 48, 64, 80], 120),
        (&[8, 12, 16, 20], 60),
        (&[24, 32, 40, 48], 100),
    ];
    for ((case, rho), (orders, reference)) in convergence_cases().into_iter().zip(orders) {
        let errors = order_errors(BOX20, &case.radii, &case.centers, orders, reference);
        let (p0, p1) = (orders[0] as f64, orders[orders.len() - 1] as f64);
        let rate = (errors[errors.len() - 1] / errors[0]).ln() / (p1 - p0);
        println!(
            "{}: rho {rho:.4}, errors {:?} at orders {orders:?}: observed factor per order {:.3} = rho^{:.2}",
            case.label,
            errors.iter().map(|e| format!("{e:.1e}")).collect::<Vec<_>>(),
            rate.exp(),
            rate / rho.ln()
        );
        // Exponential convergence at about rho^2 per order (eq. F14): measured exponents 1.79-1.96.
        assert!(rate / rho.ln() > 1.6, "{}: {rate}", case.label);
        for w in errors.windows(2) {
            assert!(w[1] < w[0], "{}: not decreasing {errors:?}", case.label);
        }
    }
}

#[test]
fn the_tolerance_rule_meets_the_tolerance() {
    for tol in [1e-4, 1e-6] {
        for (case, _) in convergence_cases() {
            let mut s = SpectralStokes::new(BOX20, &case.radii, options(tol, 96)).unwrap();
            let n = 3 * case.radii.len();
            let mut r = DMatrix::zeros(n, n);
            s.resistance(&case.centers, &mut r).unwrap();
            let orders = s.orders().to_vec();
            let rref = resistance(
                BOX20,
                &case.radii,
                &case.centers,
                options(1e-12, 140),
                Some(130),
            );
            let err = max_abs(&(&r - &rref)) / max_abs(&rref);
            println!(
                "tol {tol:e} {}: orders {orders:?} error {err:.1e}",
                case.label
            );
            assert!(err < tol, "{}: {err}", case.label);
        }
    }
}

/// The tolerance holds for many discs, not only for the pairs and walls of the truncation rule:
/// a 4 x 4 lattice at gap 0.6a (one near cluster whose diagonal pairs, centre distance 3.68a and
/// rho 0.295, are far pairs just below `RHO_NEAR`: each disc has up to four far couplings cut
/// at the far order `q_far` at once) and 16 random discs of area fraction 0.15 in their own box,
/// against the same solver at tolerance 1e-10 (orders up to 22). Measured 5.7e-7 and 1.2e-7 at
/// tolerance 1e-6, 9.9e-6 and 3.0e-6 at 1e-4. The lattice is what fixes `q_far`: a far order one lower (9 -> 8, the truncation
/// constant 32 instead of 200 for far pairs) gives 1.7e-6 there (docs/spectral-flow.md,
/// History).
#[test]
fn many_disc_layouts_meet_the_tolerance() {
    let lattice: Vec<Vector2<f64>> = (0..16)
        .map(|k| Vector2::new((k % 4) as f64 * 2.6 - 3.8, (k / 4) as f64 * 2.6 - 3.7))
        .collect();
    let (half, random) = random_layout(16, 0.15, 7);
    let random_box = Container::Box {
        half_width: half,
        half_height: half,
    };
    for (label, container, centers) in [
        ("lattice at gap 0.6a", BOX20, lattice),
        ("random, area fraction 0.15", random_box, random),
    ] {
        let radii = vec![1.0; centers.len()];
        let rref = resistance(container, &radii, &centers, options(1e-10, 96), None);
        for tol in [1e-4, 1e-6] {
            let r = resistance(container, &radii, &centers, options(tol, 64), None);
            let err = max_abs(&(&r - &rref)) / max_abs(&rref);
            println!("{label}: tolerance {tol:e}, error {err:.2e}");
            assert!(err < tol, "{label} at {tol:e}: {err}");
        }
    }
}

/// The mobility solve (eq. F16: one right-hand side, GMRES preconditioned by the near clusters)
/// inverts the resistance of the same assembled system: its velocities for loads of every kind
/// agree with `R^-1 F` from the dense solve. GMRES stops at a relative residual of 1e-3 of the
/// tolerance (1e-9 at the default 1e-6); measured differences 2e-16 (one cluster, where the
/// preconditioner is the exact inverse) to 1.8e-10 relative to the largest velocity, so the
/// bound is the stopping residual times a condition factor of 10. The layouts: the default pair,
/// the 4x4 lattice (one near cluster of 16 discs), 16 random discs (many clusters, far pairs, 11
/// iterations), discs near a wall and a corner (the wall and corner box levels), a circular
/// container, and a 5x5 lattice whose one cluster is larger than the preconditioner's blocks,
/// solved by the dense LU of S_JJ instead (measured 4.2e-15).
#[test]
fn the_mobility_solve_inverts_the_resistance() {
    let s45 = 0.5f64.sqrt();
    let lattice: Vec<Vector2<f64>> = (0..16)
        .map(|k| Vector2::new((k % 4) as f64 * 2.6 - 3.8, (k / 4) as f64 * 2.6 - 3.7))
        .collect();
    let lattice5: Vec<Vector2<f64>> = (0..25)
        .map(|k| Vector2::new((k % 5) as f64 * 2.6 - 5.1, (k / 5) as f64 * 2.6 - 5.0))
        .collect();
    let (half, random) = random_layout(16, 0.15, 7);
    let random_box = Container::Box {
        half_width: half,
        half_height: half,
    };
    let walls = vec![
        Vector2::new(-8.6, 0.0),
        Vector2::new(8.2, -8.3),
        Vector2::new(0.0, 8.7),
        Vector2::new(2.0, 0.5),
    ];
    let circle = Container::Circle {
        center: Vector2::new(0.1, 0.0),
        radius: 4.0,
    };
    for (label, container, centers, radii) in [
        (
            "default pair",
            BOX20,
            vec![
                Vector2::new(-1.5 * s45, -1.5 * s45),
                Vector2::new(1.5 * s45, 1.5 * s45),
            ],
            vec![1.0, 1.0],
        ),
        ("lattice at gap 0.6a", BOX20, lattice, vec![1.0; 16]),
        (
            "random, area fraction 0.15",
            random_box,
            random,
            vec![1.0; 16],
        ),
        (
            "wall and corner discs",
            BOX20,
            walls,
            vec![1.0, 1.2, 0.8, 1.0],
        ),
        (
            "circular container",
            circle,
            vec![Vector2::new(-1.2, 0.3), Vector2::new(1.5, -0.4)],
            vec![1.0, 0.7],
        ),
        ("5x5 lattice at gap 0.6a", BOX20, lattice5, vec![1.0; 25]),
    ] {
        let n = centers.len();
        let mut solver = SpectralStokes::new(container, &radii, options(1e-6, 64)).unwrap();
        let mut r = DMatrix::zeros(3 * n, 3 * n);
        solver.resistance(&centers, &mut r).unwrap();
        let loads: Vec<f64> = (0..3 * n)
            .map(|i| ((i * 7 + 3) % 11) as f64 / 5.5 - 1.0)
            .collect();
        let reference = r
            .clone()
            .lu()
            .solve(&nalgebra::DVector::from_column_slice(&loads))
            .unwrap();
        let mut velocities = vec![0.0; 3 * n];
        let stats = solver.mobility(&centers, &loads, &mut velocities).unwrap();
        let difference = velocities
            .iter()
            .zip(reference.iter())
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()))
            / reference.amax();
        println!(
            "{label}: {} GMRES iterations, residual {:.1e}, |V - R^-1 F| / |V| = {difference:.1e}",
            stats.iterations, stats.relative_residual
        );
        assert!(stats.relative_residual <= 1e-9, "{label}: {stats:?}");
        assert!(difference < 1e-8, "{label}: {difference}");
        // The same call again gives the same bits (no state carried between solves).
        let mut again = vec![0.0; 3 * n];
        solver.mobility(&centers, &loads, &mut again).unwrap();
        assert_eq!(velocities, again, "{label}");
        // flow_at reads the flow of a resistance solve, which a mobility solve does not keep.
        assert!(solver.flow_at(&velocities, Vector2::new(0.0, 3.0)).is_err());
        // Zero loads: zero velocities, no iteration.
        let zero = vec![0.0; 3 * n];
        let stats = solver.mobility(&centers, &zero, &mut again).unwrap();
        assert_eq!(stats.iterations, 0);
        assert!(again.iter().all(|v| *v == 0.0), "{label}");
    }
}

#[test]
fn the_mobility_solve_refuses_bad_loads_with_a_message() {
    let mut solver = SpectralStokes::new(BOX20, &[1.0, 1.0], options(1e-6, 64)).unwrap();
    let centers = [Vector2::new(-2.0, 0.0), Vector2::new(2.0, 0.0)];
    let mut v = [0.0; 6];
    let e = solver
        .mobility(&centers, &[1.0, 0.0, 0.0, f64::NAN, 0.0, 0.0], &mut v)
        .unwrap_err()
        .to_string();
    assert!(e.contains("load 3") && e.contains("disc 1"), "{e}");
    let e = solver
        .mobility(&centers, &[1.0; 5], &mut v)
        .unwrap_err()
        .to_string();
    assert!(e.contains("6 loads"), "{e}");
    // Overlapping discs: the configuration check of `resistance`.
    let e = solver
        .mobility(
            &[Vector2::zeros(), Vector2::new(1.5, 0.0)],
            &[1.0; 6],
            &mut v,
        )
        .unwrap_err()
        .to_string();
    assert!(!e.is_empty());
    assert!(v.iter().all(|x| *x == 0.0));
}

#[test]
fn lubrication_asymptotics() {
    let wall = |g: f64| {
        resistance(
            BOX20,
            &[1.0],
            &[Vector2::new(0.0, -9.0 + g)],
            options(1e-8, 200),
            None,
        )
    };
    let (r1, r2, r3) = (wall(0.01), wall(0.02), wall(0.005));
    // Squeeze (motion normal to the wall): R_yy g^(3/2) = c0 + c1 g + ..., c0 = 3 sqrt(2) pi.
    let (c1, c2) = (
        r1[(1, 1)] * 0.01f64.powf(1.5),
        r2[(1, 1)] * 0.02f64.powf(1.5),
    );
    let c0 = 2.0 * c1 - c2;
    let exact = 3.0 * 2f64.sqrt() * PI;
    // Shear (parallel): R_xx ~ g^(-1/2), local exponent between g = 0.01 and 0.005.
    let shear = (r3[(0, 0)] / r1[(0, 0)]).ln() / (0.5f64).ln();
    let rot = (r3[(2, 2)] / r1[(2, 2)]).ln() / (0.5f64).ln();
    println!("wall squeeze: c(0.01) {c1:.6} c(0.02) {c2:.6} extrapolated {c0:.6} vs 3 sqrt2 pi {exact:.6} (rel {:.1e}); shear exponent {shear:.3}, rotation exponent {rot:.3}", c0 / exact - 1.0);
    // Measured 2.4e-5 (2.1e-5 with the truncated-SVD operator; the next term is quadratic in g).
    // The box correction's floor for a disc 0.01a from a wall scatters it by about 3e-5 with the
    // operator's regularisation (docs/spectral-flow.md History).
    assert!((c0 / exact - 1.0).abs() < 5e-5);
    // Measured -0.494 and -0.493 (the next terms are relatively O(g^(1/2)) there).
    assert!(
        (shear - (-0.5)).abs() < 0.015 && (rot - (-0.5)).abs() < 0.015,
        "{shear} {rot}"
    );
    // Two equal discs approaching along their line of centres: R_00 g^(3/2) -> 3 pi / 2;
    // three-point extrapolation c0 + c1 g + c2 g^2 from g = 0.01, 0.02, 0.04.
    let pair = |g: f64| {
        let d = 2.0 + g;
        resistance(
            BOX20,
            &[1.0, 1.0],
            &[Vector2::new(-0.5 * d, 0.0), Vector2::new(0.5 * d, 0.0)],
            options(1e-8, 200),
            None,
        )
    };
    let gs = [0.01, 0.02, 0.04];
    let cs: Vec<f64> = gs.iter().map(|&g| pair(g)[(0, 0)] * g.powf(1.5)).collect();
    // Lagrange extrapolation to g = 0.
    let mut c0 = 0.0;
    for i in 0..3 {
        let mut w = 1.0;
        for j in 0..3 {
            if j != i {
                w *= gs[j] / (gs[j] - gs[i]);
            }
        }
        c0 += w * cs[i];
    }
    println!(
        "pair squeeze: {cs:?} -> {c0:.6} vs 3 pi / 2 = {:.6} (rel {:.1e})",
        1.5 * PI,
        c0 / (1.5 * PI) - 1.0
    );
    // Measured 2.3e-4 (the extrapolation's own error: the pair's expansion has a g log g term).
    assert!((c0 / (1.5 * PI) - 1.0).abs() < 5e-4, "{c0}");
}

/// R from the immersed-boundary solver on `cpr` cells per radius in the 20a box.
fn dns_resistance(centers: &[Vector2<f64>], cpr: usize) -> DMatrix<f64> {
    let n = 20 * cpr;
    let mut solver = StokesSolver::new(Grid::centered(n, n, 20.0, 20.0), centers.len());
    let circles: Vec<Circle> = centers.iter().map(|c| Circle::new(*c, 1.0)).collect();
    let m = 3 * centers.len();
    let mut r = DMatrix::zeros(m, m);
    solver
        .resistance(&circles, 1e-9, 500, &mut r)
        .expect("dns resistance");
    r
}

fn compare_with_dns(cpr: usize, bound: f64) {
    let near_wall = [Vector2::new(0.4, -8.5)];
    for (label, c) in [
        ("default pair", default_pair().to_vec()),
        ("disc at gap 0.5 from a wall", near_wall.to_vec()),
    ] {
        let spectral = resistance(
            BOX20,
            &vec![1.0; c.len()],
            &c,
            SpectralStokesOptions::default(),
            None,
        );
        let dns = dns_resistance(&c, cpr);
        let rel = max_abs(&(&dns - &spectral)) / max_abs(&spectral);
        println!("{label}, {cpr} cpr: max |R_dns - R_spectral| / max |R| = {rel:.2e}");
        assert!(rel < bound, "{label}: {rel}");
    }
}

#[test]
fn agrees_with_dns_at_16_cells_per_radius() {
    // docs/flow.md: the dns resistance errors at 16 cells per radius are up to 3.7e-3 (annulus
    // torque), first order in h; with 8 cells across a 0.5a gap more (measured 2.4e-3 for the
    // pair, 4.2e-3 near the wall; both fall at 32 cells per radius, the slow test).
    compare_with_dns(16, 6e-3);
}

#[test]
fn agrees_with_dns_at_32_cells_per_radius() {
    // docs/flow.md: up to 1.2e-3 at 32 cells per radius (measured 8.0e-4 for the pair, 6.0e-4
    // near the wall: the differences fall 3-7 times from 16 cells per radius, the dns's order).
    compare_with_dns(32, 1.5e-3);
}

/// Random non-overlapping discs (gaps >= 0.5) in a square box of area fraction `phi`.
fn random_layout(n: usize, phi: f64, seed: u64) -> (f64, Vec<Vector2<f64>>) {
    let half = (n as f64 * PI / phi).sqrt() / 2.0;
    let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut u = || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut c: Vec<Vector2<f64>> = Vec::new();
    while c.len() < n {
        let p = Vector2::new(
            (2.0 * u() - 1.0) * (half - 1.5),
            (2.0 * u() - 1.0) * (half - 1.5),
        );
        if c.iter().all(|q| (p - q).norm() >= 2.5) {
            c.push(p);
        }
    }
    (half, c)
}

#[test]
fn symmetric_positive_definite_and_mirror_symmetric() {
    // Random layouts: symmetric to the accuracy, positive definite.
    for (n, seed) in [(8, 3), (16, 7)] {
        let (half, c) = random_layout(n, 0.15, seed);
        let r = resistance(
            Container::Box {
                half_width: half,
                half_height: half,
            },
            &vec![1.0; n],
            &c,
            SpectralStokesOptions::default(),
            None,
        );
        let a = asymmetry(&r);
        println!("{n} random discs: asymmetry {a:.1e}");
        // Measured 1.6e-6 (8) and 4.6e-6 (16): the box correction's floor with discs near the
        // walls and corners (docs/spectral-flow.md).
        assert!(a < 1e-5, "{a}");
        assert!(
            r.clone().cholesky().is_some(),
            "R must be positive definite"
        );
    }
    // A disc on the vertical symmetry line x = 0 of the box: u_y couples neither to u_x nor to
    // the rotation; and on both lines (the centre) everything decouples.
    let r = resistance(
        BOX20,
        &[1.0],
        &[Vector2::new(0.0, -6.3)],
        SpectralStokesOptions::default(),
        None,
    );
    let defect = r[(1, 0)]
        .abs()
        .max(r[(1, 2)].abs())
        .max(r[(0, 1)].abs())
        .max(r[(2, 1)].abs())
        / r[(1, 1)];
    println!("disc on the symmetry line: coupling defect {defect:.1e}");
    // measured 4.0e-9
    assert!(defect < 1.5e-8, "{r}");
    assert!(
        r[(0, 2)].abs() > 1e-3 * r[(0, 0)],
        "u_x and rotation do couple off the centre"
    );
    // Two discs mirror images of each other in x = 0: R is invariant under the reflection.
    let c = [Vector2::new(-2.2, 1.1), Vector2::new(2.2, 1.1)];
    let r = resistance(
        BOX20,
        &[1.0, 1.3],
        &c,
        SpectralStokesOptions::default(),
        None,
    );
    let c_m = [Vector2::new(2.2, 1.1), Vector2::new(-2.2, 1.1)];
    let r_m = resistance(
        BOX20,
        &[1.0, 1.3],
        &c_m,
        SpectralStokesOptions::default(),
        None,
    );
    // Reflection x -> -x maps (ux, uy, omega) to (-ux, uy, -omega).
    let sign = [-1.0, 1.0, -1.0, -1.0, 1.0, -1.0];
    let mut worst: f64 = 0.0;
    for i in 0..6 {
        for j in 0..6 {
            worst = worst.max((r[(i, j)] - sign[i] * sign[j] * r_m[(i, j)]).abs());
        }
    }
    println!("mirror pair: max deviation {:.1e}", worst / max_abs(&r));
    // measured 1.1e-8 (the rounding floor of the box correction)
    assert!(worst < 2e-8 * max_abs(&r), "{worst}");
}

#[test]
fn repeated_solves_are_bit_identical() {
    let (half, c) = random_layout(6, 0.15, 11);
    let container = Container::Box {
        half_width: half,
        half_height: half,
    };
    let mut s =
        SpectralStokes::new(container, &[1.0; 6], SpectralStokesOptions::default()).unwrap();
    let mut r1 = DMatrix::zeros(18, 18);
    let mut r2 = DMatrix::zeros(18, 18);
    s.resistance(&c, &mut r1).unwrap();
    // A different configuration in between, then the first again.
    let moved: Vec<Vector2<f64>> = c.iter().map(|p| p * 0.97).collect();
    s.resistance(&moved, &mut r2).unwrap();
    s.resistance(&c, &mut r2).unwrap();
    assert!(r1
        .iter()
        .zip(r2.iter())
        .all(|(a, b)| a.to_bits() == b.to_bits()));
    let mut other =
        SpectralStokes::new(container, &[1.0; 6], SpectralStokesOptions::default()).unwrap();
    other.resistance(&c, &mut r2).unwrap();
    assert!(r1
        .iter()
        .zip(r2.iter())
        .all(|(a, b)| a.to_bits() == b.to_bits()));
}

#[test]
fn bad_input_gives_clear_errors() {
    let opts = SpectralStokesOptions::default();
    let key = |e: Error| match e {
        Error::Config { key, .. } => key,
        other => panic!("expected a configuration error, got {other}"),
    };
    assert_eq!(
        key(SpectralStokes::new(BOX20, &[1.0], options(0.0, 64))
            .err()
            .unwrap()),
        "solver.spectral_tolerance"
    );
    assert_eq!(
        key(SpectralStokes::new(BOX20, &[1.0], options(f64::NAN, 64))
            .err()
            .unwrap()),
        "solver.spectral_tolerance"
    );
    assert_eq!(
        key(SpectralStokes::new(BOX20, &[1.0], options(1e-6, 2))
            .err()
            .unwrap()),
        "solver.spectral_max_order"
    );
    assert_eq!(
        key(SpectralStokes::new(BOX20, &[1.0, -1.0], opts)
            .err()
            .unwrap()),
        "particles[1].radius"
    );
    assert!(SpectralStokes::new(
        Container::Box {
            half_width: 0.0,
            half_height: 1.0
        },
        &[1.0],
        opts
    )
    .is_err());
    let mut s = SpectralStokes::new(BOX20, &[1.0, 1.0], opts).unwrap();
    let mut r = DMatrix::zeros(6, 6);
    let msg = |e: Error| e.to_string();
    let overlap = s
        .resistance(&[Vector2::new(0.0, 0.0), Vector2::new(1.5, 0.0)], &mut r)
        .unwrap_err();
    assert!(msg(overlap).contains("overlap"));
    let outside = s
        .resistance(&[Vector2::new(0.0, 0.0), Vector2::new(9.5, 0.0)], &mut r)
        .unwrap_err();
    assert!(msg(outside).contains("wall"));
    let nan = s
        .resistance(
            &[Vector2::new(f64::NAN, 0.0), Vector2::new(3.0, 0.0)],
            &mut r,
        )
        .unwrap_err();
    assert!(msg(nan).contains("not finite"));
    let count = s.resistance(&[Vector2::new(0.0, 0.0)], &mut r).unwrap_err();
    assert!(msg(count).contains("centres"));
    let mut wrong = DMatrix::zeros(5, 5);
    assert!(s
        .resistance(
            &[Vector2::new(-2.0, 0.0), Vector2::new(2.0, 0.0)],
            &mut wrong
        )
        .is_err());
    // flow_at before any solve, with the wrong number of velocities, outside the box.
    let mut fresh = SpectralStokes::new(BOX20, &[1.0], opts).unwrap();
    assert!(fresh.flow_at(&[0.0; 3], Vector2::zeros()).is_err());
    s.resistance(&[Vector2::new(-2.0, 0.0), Vector2::new(2.0, 0.0)], &mut r)
        .unwrap();
    assert!(s.flow_at(&[0.0; 3], Vector2::zeros()).is_err());
    assert!(s.flow_at(&[0.0; 6], Vector2::new(11.0, 0.0)).is_err());
}

#[test]
fn the_flow_field_satisfies_the_boundary_conditions() {
    let c = [Vector2::new(-3.0, -7.6), Vector2::new(0.4, -7.1)];
    let mut s = SpectralStokes::new(BOX20, &[1.0, 1.0], SpectralStokesOptions::default()).unwrap();
    let mut r = DMatrix::zeros(6, 6);
    s.resistance(&c, &mut r).unwrap();
    let v = [0.3, -1.0, 0.5, 0.0, 0.7, -0.2];
    // On the discs: the rigid motion; on the walls: rest.
    let mut disc: f64 = 0.0;
    for (k, ck) in c.iter().enumerate() {
        for m in 0..48 {
            let th = 2.0 * PI * m as f64 / 48.0;
            let n = Vector2::new(th.cos(), th.sin());
            let (w, _) = s.flow_at(&v, ck + (1.0 + 1e-9) * n).unwrap();
            let rigid =
                Vector2::new(v[3 * k], v[3 * k + 1]) + v[3 * k + 2] * Vector2::new(-n.y, n.x);
            disc = disc.max((w - rigid).norm());
        }
    }
    let mut wall: f64 = 0.0;
    for m in 0..400 {
        let t = -10.0 + 20.0 * (m as f64 + 0.5) / 400.0;
        for p in [
            Vector2::new(t, -10.0),
            Vector2::new(t, 10.0),
            Vector2::new(-10.0, t),
            Vector2::new(10.0, t),
        ] {
            wall = wall.max(s.flow_at(&v, p).unwrap().0.norm());
        }
    }
    // Inside a disc: its rigid motion.
    let (w, p) = s.flow_at(&v, c[1] + Vector2::new(0.2, 0.1)).unwrap();
    let rigid: Vector2<f64> = Vector2::new(0.0, 0.7) - 0.2 * Vector2::new(-0.1, 0.2);
    assert!((w - rigid).norm() < 1e-14 && p == 0.0);
    println!("max velocity error on the discs {disc:.1e}, on the walls {wall:.1e}");
    // Measured 1.6e-4 on the discs (the field converges like rho^p, R like rho^2p: about the
    // square root of the tolerance 1e-6, here with gaps 0.4a and 0.9a to the wall) and 1.1e-5
    // on the walls (the box correction's residual, largest at the corners).
    assert!(disc < 3.5e-4 && wall < 2.5e-5, "{disc} {wall}");
}
