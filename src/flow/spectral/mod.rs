//! The spectral Stokes solver: the grand resistance matrix of rigid discs in a closed no-slip
//! container, exact for circles (method, equations F1-F15 and verification in
//! `docs/spectral-flow.md`).
//!
//! Nondimensional as [`crate::flow`]: lengths in the smallest radius scale, viscosity 1; `R`
//! maps the rigid motions `(p0.ux, p0.uy, p0.omega, p1.ux, ...)` to the force and torque the
//! discs exert on the fluid (the fluid's load on them is `-R V`), the convention of
//! [`StokesSolver::resistance`](crate::flow::StokesSolver::resistance).
//!
//! ## Method
//! * **Representation** (F1-F3): 2D Stokes flow in complex variables,
//!   `u + i v = f(z) - z conj(f'(z)) - conj(g(z))`; per disc a Laurent expansion of `f` and `g`
//!   (a Stokeslet `A ln`, the rotlet and multipoles) whose no-slip condition on the circle is
//!   imposed exactly, Fourier mode by Fourier mode (F7); disc-disc interactions by exact
//!   re-expansion (F4).
//! * **Walls**: each plane wall has an exact finite image system (F5-F6), so every disc carries its
//!   image in each of the four walls; what remains on a wall is the trace of the other walls'
//!   images, smooth except near the corners.
//! * **Box correction** (F10-F12): a regular Stokes flow in a compact Goursat basis fixed per case
//!   (Arnoldi polynomials and lightning poles at the corners), fitted to that remaining wall data
//!   by an explicit regularised least-squares operator (Tikhonov, by a blocked Householder QR);
//!   three basis levels (bulk, near a wall, near a corner) chosen per disc, the corner ones by
//!   reflection symmetry. [`SpectralStokes::new`] sets up every level's matrix and storage; a
//!   level's operator is factorised when a disc first needs it (the bulk level is all a pair
//!   away from the walls ever uses), inside `resistance`, without allocating.
//!   A circular container instead has exact interior conditions (F8).
//! * **Truncation** (F13-F15): each disc's order from the bipolar convergence factor of its
//!   nearest neighbour or wall and the tolerance (R converges like `rho^(2p)`); far
//!   interactions only through low orders.
//! * **Solver**: the high orders of discs in near contact are condensed cluster by cluster onto
//!   the low orders (Schur complement), then one dense LU of the low-order system for the 3N
//!   rigid motions, with the unknowns that R reads and their equations ordered last, so that
//!   the solve touches only the last rows of the factors. Workspaces are allocated in `new`;
//!   [`SpectralStokes::resistance`] allocates nothing.
//! * **Mobility** (F16, `mobility.rs`): for given loads the read-out unknowns are known, and one
//!   solve of the other unknowns, by GMRES preconditioned by the near clusters, gives the
//!   velocities without forming R ([`SpectralStokes::mobility`]): O(N^2) per configuration.

// Index loops over coefficient arrays mirror the equations (c_m, d_m, alpha_n, ...).
#![allow(clippy::needless_range_loop)]

mod boxbasis;
mod dense;
mod goursat;
mod lsq;
mod mobility;
mod system;

use crate::error::{Error, Result};
use crate::stats::SolveStats;
use boxbasis::{BoxBasis, BoxBasisSize, BoxOperator, WALLS};
use dense::{gemm_add, lu_factor, lu_solve, lu_solve_rest, pack_len};
use goursat::{
    interior_circle, l2l, m2m, regular_field, singular_field, wall_image, wall_image_mode, Frame,
    Wall, C64,
};
use lsq::LsqWorkspace;
use nalgebra::{DMatrix, Vector2};
use std::f64::consts::PI;
use system::*;

/// The closed container of the fluid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Container {
    /// The rectangle `[-half_width, half_width] x [-half_height, half_height]`, no slip on all
    /// four walls.
    Box {
        /// Half of the width (along x).
        half_width: f64,
        /// Half of the height (along y).
        half_height: f64,
    },
    /// A fixed circle, no slip.
    Circle {
        /// Centre.
        center: Vector2<f64>,
        /// Radius.
        radius: f64,
    },
}

/// Accuracy controls of [`SpectralStokes`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpectralStokesOptions {
    /// Target relative error of the resistance matrix (relative to its largest entry): the
    /// truncation orders follow from it. The fixed box correction has its own floor, measured
    /// 1e-7 to a few 1e-6 with discs near walls and about 1e-5 near corners
    /// (`docs/spectral-flow.md`), so tolerances below about 1e-8 buy nothing in a box.
    pub tolerance: f64,
    /// Largest expansion order of a disc (a gap of 0.05a needs about 60 at tolerance 1e-6, 0.01a
    /// about 170). Workspaces scale with it.
    pub max_order: usize,
}

impl Default for SpectralStokesOptions {
    fn default() -> Self {
        SpectralStokesOptions {
            tolerance: 1e-6,
            max_order: 64,
        }
    }
}

/// Order overrides for the convergence tests.
#[derive(Debug, Clone, Copy, Default)]
struct Overrides {
    pub order: Option<usize>,
    pub container_order: Option<usize>,
}

/// Constant of the truncation rule (eq. F14): relative error of R about
/// `C0 rho^(2p) / (1 - rho)^4` (measured, with margin: pairs 3-16, disc-wall 46-106).
const C0: f64 = 200.0;
/// Pairs with a convergence factor above this interact through all their modes ("near").
const RHO_NEAR: f64 = 0.3;
/// Smallest disc order.
const P_MIN: usize = 4;
/// A disc whose centre is closer than this many radii to a corner uses that corner's basis.
const CORNER_RADII: f64 = 4.0;
/// A disc whose gap to every wall is at least this many radii uses the bulk basis.
const BULK_GAP_RADII: f64 = 3.0;
/// Discs that can use one corner's basis at once (more, in a box of small discs, use the wall
/// level).
const CORNER_DISCS: usize = 3;
/// Largest order of a disc's coupling to the box correction.
const QBOX_CAP: usize = 32;
/// Polynomial degree of the bulk-level box basis per unit aspect ratio (eq. F11; measured: the
/// single disc at the centre of the 20a box is within 5e-8 of the FEM value with 16 + 4 poles).
const BULK_DEGREE: f64 = 16.0;
/// Polynomial degree of the wall- and corner-level box bases per unit aspect ratio.
const WALL_DEGREE: f64 = 30.0;
/// Chebyshev sample points per unit of polynomial degree on the longer wall (plus 10, plus the
/// points clustered at the corners).
const POINTS_PER_DEGREE: f64 = 1.5;
/// Lightning poles on each side ray of the corner of a corner-level basis.
const SIDE_POLES: usize = 12;
/// Lightning poles on the exterior bisector of the corner of a corner-level basis (6 at the
/// other corners): 12 cut the wall residual of a corner disc 10x against 6 (measured).
const CORNER_BISECTOR: usize = 12;

struct BoxOps {
    /// 0 bulk, 1 wall, 2 + c corner c (bottom-left, bottom-right, top-right, top-left).
    levels: Vec<BoxBasis>,
    /// The least-squares operators of the distinct bases, 0 bulk, 1 wall, 2 corner (shared by
    /// the four corner levels, mirror images of one basis): see [`operator_of`].
    operators: [BoxOperator; 3],
    /// Workspace of the operators' factorisation (sized for the largest).
    lsq: LsqWorkspace,
    walls: [Wall; WALLS],
    corners: [C64; 4],
}

/// The operator of basis level `level` (the corner levels share one).
fn operator_of(level: usize) -> usize {
    level.min(2)
}

enum ContainerOp {
    Box(Box<BoxOps>),
    Circle(Frame),
}

/// One entry of a sparse wall-image map: output `(kind, n, comp)` of the image layout and the
/// value, for one input column of the disc layout.
#[derive(Debug, Clone, Copy, Default)]
struct ImgEntry {
    kind: u8,
    comp: u8,
    n: u16,
    val: f64,
}

/// Maximum entries per input column of an image map (measured 10; margin).
const IMG_ENTRIES: usize = 16;

/// The grand resistance matrix of discs in a closed container, by the spectral method of the
/// module documentation.
///
/// ```
/// use acdep::flow::spectral::{Container, SpectralStokes, SpectralStokesOptions};
/// use nalgebra::{DMatrix, Vector2};
/// let container = Container::Box { half_width: 10.0, half_height: 10.0 };
/// let mut solver = SpectralStokes::new(container, &[1.0], SpectralStokesOptions::default()).unwrap();
/// let mut r = DMatrix::zeros(3, 3);
/// solver.resistance(&[Vector2::new(0.0, 0.0)], &mut r).unwrap();
/// // The centred disc in the 20a box: F/(mu U) = 9.075664 (body-fitted FEM).
/// assert!((r[(0, 0)] / 9.075664 - 1.0).abs() < 1e-6);
/// ```
pub struct SpectralStokes {
    container: Container,
    op: ContainerOp,
    radii: Vec<f64>,
    options: SpectralStokesOptions,
    overrides: Overrides,
    // Bounds of the preallocated workspaces.
    max_low: usize,
    max_high: usize,
    // The configuration.
    centers: Vec<C64>,
    p: Vec<usize>,
    q: Vec<usize>,
    qbox: Vec<usize>,
    level: Vec<usize>,
    near: Vec<bool>,
    cluster_of: Vec<usize>,
    cluster_discs: Vec<usize>,
    cluster_start: Vec<usize>,
    low_off: Vec<usize>,
    high_off: Vec<usize>,
    clow_off: Vec<usize>,
    cluster_low: Vec<(usize, usize)>,
    cluster_high: Vec<(usize, usize)>,
    x_off: Vec<usize>,
    n_low: usize,
    n_clusters: usize,
    container_order: usize,
    capped: bool,
    // Workspaces.
    s: Vec<f64>,
    s_piv: Vec<usize>,
    /// The place of each low unknown (and of its equation) in the solve order of S, read-out
    /// unknowns last (see [`Self::readout_last`]), and its inverse.
    solve_position: Vec<usize>,
    solve_source: Vec<usize>,
    /// Scratch of the permutation: the read-out columns, and one column.
    readout_columns: Vec<f64>,
    column: Vec<f64>,
    /// The right-hand sides of the 3N rigid motions, then their solutions in the solve order:
    /// the read-out rows after every `resistance`, all rows once `full_solution` is set.
    rhs: Vec<f64>,
    full_solution: bool,
    /// True when the last solve was a `resistance`, whose factors and solutions `flow_at` reads.
    solved_for_field: bool,
    /// The workspaces of [`SpectralStokes::mobility`].
    mobility_work: mobility::MobilityWork,
    h: Vec<f64>,
    h_piv: Vec<usize>,
    /// Scratch of the blocked LU and triangular solves.
    pack: Vec<f64>,
    b: Vec<f64>,
    c: Vec<f64>,
    x: Vec<f64>,
    kernel: Vec<C64>,
    inc: DMatrix<f64>,
    tmp: DMatrix<f64>,
    eq: DMatrix<f64>,
    img: Vec<ImgEntry>,
    img_count: Vec<u8>,
    img_center: Vec<C64>,
    probe_f: Vec<C64>,
    probe_g: Vec<C64>,
    probe_fi: Vec<C64>,
    probe_gi: Vec<C64>,
    modes: Vec<(f64, f64)>,
    img_sparse: Vec<(u16, u16, f64)>,
    e_point: Vec<f64>,
    // Box pathway per level: data E (2 nq x cols), -pinv E (nB x cols), local expansions.
    e_buf: Vec<Vec<f64>>,
    g_buf: Vec<Vec<f64>>,
    level_cols: Vec<usize>,
    src_col: Vec<usize>,
    l_buf: Vec<f64>,
    taylor: Vec<C64>,
    box_inc: DMatrix<f64>,
    box_eq: DMatrix<f64>,
    // Circle pathway: the container's regular coefficients per low unknown, the local
    // expansion of the container field at one disc, and complex scratch.
    y_buf: Vec<f64>,
    l2l_buf: DMatrix<f64>,
    circ_f: Vec<C64>,
    circ_g: Vec<C64>,
    circ_cf: Vec<C64>,
    circ_cg: Vec<C64>,
    circ_of: Vec<C64>,
    circ_og: Vec<C64>,
    circ_inc: DMatrix<f64>,
    circ_eq: DMatrix<f64>,
    beta: Vec<f64>,
    // Field output scratch.
    coef: Vec<f64>,
}

/// Convergence factor of disc 1's expansion next to disc 2 (radii `r1`, `r2`, centre distance
/// `d`): `s / r1`, `s` the distance from disc 1's centre to the limit point of the coaxal
/// (bipolar) system inside it (eq. F13).
pub(crate) fn pair_rate(r1: f64, r2: f64, d: f64) -> f64 {
    let b = d * d + r1 * r1 - r2 * r2;
    let disc = (b * b - 4.0 * d * d * r1 * r1).max(0.0).sqrt();
    let s = 2.0 * d * r1 * r1 / (b + disc);
    s / r1
}

/// Convergence factor of a disc of radius `r` whose centre is `h` from a plane wall: the pair
/// with its mirror image.
pub(crate) fn wall_rate(r: f64, h: f64) -> f64 {
    pair_rate(r, r, 2.0 * h)
}

/// Convergence factors of a disc (radius `r`) at distance `e` from the centre of a circular
/// container of radius `big`: (the disc's, the container's expansion).
pub(crate) fn circle_rates(r: f64, e: f64, big: f64) -> (f64, f64) {
    if e < 1e-14 * big {
        return (0.0, 0.0);
    }
    let s = (r * r + e * e - big * big) / e;
    let disc = (s * s - 4.0 * r * r).max(0.0).sqrt();
    let xp = 2.0 * r * r / (s - disc);
    (xp.abs() / r, (xp - e).abs() / big)
}

/// Largest box coupling order of a disc that is not near a corner (its corner distance is at
/// least `CORNER_RADII` radii): the workspace bound of the bulk and wall levels.
fn qbox_bound(tol: f64) -> usize {
    (tol.ln() / (1.0 / CORNER_RADII).ln()).ceil() as usize + 2
}

/// Factorises a box level's least-squares operator unless it is built already (in the storage of
/// `new`, on first use or from [`SpectralStokes::build_box_operators`]; the same bits either way).
fn build_operator(op: &mut BoxOperator, lsq: &mut LsqWorkspace, level: usize) -> Result<()> {
    if op.is_built() {
        return Ok(());
    }
    op.build(lsq).map_err(|e| {
        Error::Solver(format!(
            "box correction: the least-squares operator of basis level {level} could not be \
             built ({e:?})"
        ))
    })
}

/// Order for a convergence factor `rho` (eq. F14):
/// `p = ceil((ln(tol / C0) + 4 ln(1 - rho)) / (2 ln rho))`.
fn order_for(rho: f64, tol: f64) -> usize {
    if rho <= 1e-3 {
        return P_MIN;
    }
    let rho = rho.min(0.999);
    let p = ((tol / C0).ln() + 4.0 * (1.0 - rho).ln()) / (2.0 * rho.ln());
    (p.ceil().max(0.0) as usize).max(P_MIN)
}

impl SpectralStokes {
    /// Per-case precomputation (the container's operator: the box bases, their least-squares
    /// matrices and the storage of their operators, which are factorised on first use) and every
    /// workspace for `radii.len()` discs. Errors on a tolerance outside (0, 1), `max_order` below
    /// 4, no discs, a radius that is not finite and positive, or a container that is not finite
    /// with positive size.
    pub fn new(
        container: Container,
        radii: &[f64],
        options: SpectralStokesOptions,
    ) -> Result<Self> {
        if !(options.tolerance.is_finite() && options.tolerance > 0.0 && options.tolerance < 1.0) {
            return Err(Error::config(
                "solver.spectral_tolerance",
                format!("must be in (0, 1), got {}", options.tolerance),
            ));
        }
        if options.max_order < P_MIN {
            return Err(Error::config(
                "solver.spectral_max_order",
                format!("must be at least {P_MIN}, got {}", options.max_order),
            ));
        }
        if radii.is_empty() {
            return Err(Error::config("particles", "at least one disc is needed"));
        }
        for (i, &r) in radii.iter().enumerate() {
            if !(r.is_finite() && r > 0.0) {
                return Err(Error::config(
                    format!("particles[{i}].radius"),
                    format!("must be finite and positive, got {r}"),
                ));
            }
        }
        let nd = radii.len();
        let pmax = options.max_order;
        let tol = options.tolerance;
        let q_far = order_for(RHO_NEAR, tol).min(pmax);
        let a_min = radii.iter().copied().fold(f64::INFINITY, f64::min);
        let op = match container {
            Container::Box {
                half_width,
                half_height,
            } => {
                if !(half_width.is_finite()
                    && half_height.is_finite()
                    && half_width > 0.0
                    && half_height > 0.0)
                {
                    return Err(Error::config(
                        "domain",
                        "the box must have finite positive width and height",
                    ));
                }
                ContainerOp::Box(Box::new(BoxOps::new(half_width, half_height, a_min)))
            }
            Container::Circle { center, radius } => {
                if !(center.x.is_finite()
                    && center.y.is_finite()
                    && radius.is_finite()
                    && radius > 0.0)
                {
                    return Err(Error::config(
                        "container",
                        "the circle must have a finite centre and positive radius",
                    ));
                }
                ContainerOp::Circle(Frame {
                    center: C64::new(center.x, center.y),
                    scale: radius,
                })
            }
        };
        // Workspace bounds. Low unknowns: every disc at max(q_far, the box coupling order of a
        // disc away from corners), plus corner discs (at most 3 per corner) up to QBOX_CAP; for
        // the circle every mode is low.
        let qbox_reg = qbox_bound(tol);
        let (max_low, max_high) = match &op {
            ContainerOp::Box(_) => {
                let q_reg = q_far.max(qbox_reg).min(pmax);
                let corner =
                    nd.min(4 * CORNER_DISCS) * 4 * (QBOX_CAP.min(pmax).saturating_sub(q_reg));
                let low = nd * disc_size(q_reg) + corner;
                let high = (nd * 4 * pmax.saturating_sub(q_far)).min(2048);
                (low, high)
            }
            ContainerOp::Circle(_) => (nd * disc_size(pmax), 0),
        };
        let max_cols_level = match &op {
            ContainerOp::Box(b) => (0..b.levels.len())
                .map(|l| {
                    if l < 2 {
                        nd * disc_size(qbox_reg.min(QBOX_CAP).min(pmax))
                    } else {
                        nd.min(CORNER_DISCS) * disc_size(QBOX_CAP.min(pmax))
                    }
                })
                .map(|c| c.min(max_low))
                .collect(),
            ContainerOp::Circle(_) => Vec::new(),
        };
        let (e_buf, g_buf, nb_max) = match &op {
            ContainerOp::Box(b) => {
                let e: Vec<Vec<f64>> = b
                    .levels
                    .iter()
                    .zip(&max_cols_level)
                    .map(|(l, &c)| vec![0.0; 2 * l.points.len() * c])
                    .collect();
                let g: Vec<Vec<f64>> = b
                    .levels
                    .iter()
                    .zip(&max_cols_level)
                    .map(|(l, &c)| vec![0.0; l.n_real * c])
                    .collect();
                let nb = b.levels.iter().map(|l| l.n_real).max().unwrap_or(0);
                (e, g, nb)
            }
            ContainerOp::Circle(_) => (Vec::new(), Vec::new(), 0),
        };
        let qb_max = QBOX_CAP.min(pmax);
        let deg_max = match &op {
            ContainerOp::Box(b) => b.levels.iter().map(|l| l.degree).max().unwrap_or(0),
            ContainerOp::Circle(_) => 0,
        };
        let pc_max = 4 * pmax;
        let circle = matches!(op, ContainerOp::Circle(_));
        Ok(SpectralStokes {
            container,
            radii: radii.to_vec(),
            options,
            overrides: Overrides::default(),
            max_low,
            max_high,
            centers: Vec::with_capacity(nd),
            p: vec![0; nd],
            q: vec![0; nd],
            qbox: vec![0; nd],
            level: vec![0; nd],
            near: vec![false; nd * nd],
            cluster_of: vec![0; nd],
            cluster_discs: vec![0; nd],
            cluster_start: vec![0; nd + 1],
            low_off: vec![0; nd],
            high_off: vec![0; nd],
            clow_off: vec![0; nd],
            cluster_low: vec![(0, 0); nd],
            cluster_high: vec![(0, 0); nd],
            x_off: vec![0; nd],
            n_low: 0,
            n_clusters: 0,
            container_order: 0,
            capped: false,
            s: vec![0.0; max_low * max_low],
            s_piv: vec![0; max_low],
            solve_position: vec![0; max_low],
            solve_source: vec![0; max_low],
            readout_columns: vec![0.0; 3 * nd * max_low],
            column: vec![0.0; max_low],
            rhs: vec![0.0; max_low * 3 * nd],
            full_solution: false,
            solved_for_field: false,
            mobility_work: mobility::MobilityWork::new(nd, max_low),
            h: vec![0.0; max_high * max_high],
            h_piv: vec![0; max_high],
            pack: vec![0.0; pack_len(max_low.max(max_high), 3 * nd)],
            b: vec![0.0; max_high * max_low],
            c: vec![0.0; max_low * max_high],
            x: vec![0.0; max_high * max_low],
            kernel: vec![C64::new(0.0, 0.0); (pmax + 3) * (pmax + 4)],
            inc: DMatrix::zeros(incident_size(pmax), image_size(pmax)),
            tmp: DMatrix::zeros(incident_size(pmax), image_size(pmax)),
            eq: DMatrix::zeros(disc_size(pmax), image_size(pmax)),
            img: vec![
                ImgEntry::default();
                if circle {
                    0
                } else {
                    nd * WALLS * disc_size(pmax) * IMG_ENTRIES
                }
            ],
            img_count: vec![
                0;
                if circle {
                    0
                } else {
                    nd * WALLS * disc_size(pmax)
                }
            ],
            img_center: vec![C64::new(0.0, 0.0); nd * WALLS],
            probe_f: vec![C64::new(0.0, 0.0); pmax + 1],
            probe_g: vec![C64::new(0.0, 0.0); pmax + 1],
            probe_fi: vec![C64::new(0.0, 0.0); pmax + 2],
            probe_gi: vec![C64::new(0.0, 0.0); pmax + 3],
            modes: vec![(0.0, 0.0); image_size(pmax) / 2 + 1],
            img_sparse: vec![(0, 0, 0.0); WALLS * disc_size(qb_max) * IMG_ENTRIES],
            e_point: vec![0.0; 2 * disc_size(qb_max)],
            e_buf,
            g_buf,
            level_cols: vec![0; 6],
            src_col: vec![0; nd],
            l_buf: vec![0.0; incident_size(qb_max) * nb_max],
            taylor: vec![C64::new(0.0, 0.0); (deg_max + 1) * (qb_max + 5)],
            box_inc: DMatrix::zeros(incident_size(qb_max), if circle { 0 } else { max_low }),
            box_eq: DMatrix::zeros(disc_size(qb_max), if circle { 0 } else { max_low }),
            y_buf: vec![
                0.0;
                if circle {
                    2 * (2 * pc_max + 4) * max_low
                } else {
                    0
                }
            ],
            l2l_buf: DMatrix::zeros(
                if circle { incident_size(pmax) } else { 0 },
                if circle { 2 * (2 * pc_max + 4) } else { 0 },
            ),
            circ_f: vec![C64::new(0.0, 0.0); if circle { pc_max + 3 } else { 0 }],
            circ_g: vec![C64::new(0.0, 0.0); if circle { pc_max + 3 } else { 0 }],
            circ_cf: vec![C64::new(0.0, 0.0); if circle { pc_max + 3 } else { 0 }],
            circ_cg: vec![C64::new(0.0, 0.0); if circle { pc_max + 1 } else { 0 }],
            circ_of: vec![C64::new(0.0, 0.0); pmax + 3],
            circ_og: vec![C64::new(0.0, 0.0); pmax + 1],
            circ_inc: DMatrix::zeros(
                if circle { incident_size(pmax) } else { 0 },
                if circle { max_low } else { 0 },
            ),
            circ_eq: DMatrix::zeros(
                if circle { disc_size(pmax) } else { 0 },
                if circle { max_low } else { 0 },
            ),
            beta: vec![0.0; nb_max.max(2 * (2 * pc_max + 4))],
            coef: vec![0.0; nd * disc_size(pmax)],
            op,
        })
    }

    fn check(&self, centers: &[Vector2<f64>]) -> Result<()> {
        if centers.len() != self.radii.len() {
            return Err(Error::State(format!(
                "{} centres given for {} discs",
                centers.len(),
                self.radii.len()
            )));
        }
        for (i, c) in centers.iter().enumerate() {
            if !(c.x.is_finite() && c.y.is_finite()) {
                return Err(Error::State(format!(
                    "disc {i}: centre ({}, {}) is not finite",
                    c.x, c.y
                )));
            }
            let r = self.radii[i];
            match self.container {
                Container::Box {
                    half_width,
                    half_height,
                } => {
                    if c.x.abs() + r >= half_width || c.y.abs() + r >= half_height {
                        return Err(Error::State(format!(
                            "disc {i} at ({}, {}) with radius {r} touches or crosses a wall of the box \
                             [{}, {}] x [{}, {}]",
                            c.x, c.y, -half_width, half_width, -half_height, half_height
                        )));
                    }
                }
                Container::Circle { center, radius } => {
                    if (c - center).norm() + r >= radius {
                        return Err(Error::State(format!(
                            "disc {i} at ({}, {}) with radius {r} touches or crosses the container circle",
                            c.x, c.y
                        )));
                    }
                }
            }
            for (j, d) in centers.iter().enumerate().take(i) {
                if (c - d).norm() <= r + self.radii[j] {
                    return Err(Error::State(format!("discs {j} and {i} overlap or touch")));
                }
            }
        }
        Ok(())
    }

    /// Orders, coupling levels, near pairs, clusters and offsets of the configuration.
    fn plan(&mut self) {
        let nd = self.centers.len();
        let tol = self.options.tolerance;
        let pmax = self.options.max_order;
        let q_far = order_for(RHO_NEAR, tol).min(pmax);
        let mut worst_container: f64 = 0.0;
        for j in 0..nd {
            let r = self.radii[j];
            let mut rho: f64 = 0.0;
            for k in 0..nd {
                if k != j {
                    let d = (self.centers[j] - self.centers[k]).norm();
                    rho = rho.max(pair_rate(r, self.radii[k], d));
                }
            }
            let (level, qbox) = match &self.op {
                ContainerOp::Box(b) => {
                    let mut gap = f64::INFINITY;
                    for wall in &b.walls {
                        let h = wall.distance(self.centers[j]);
                        rho = rho.max(wall_rate(r, h));
                        gap = gap.min(h - r);
                    }
                    let (mut dc, mut cc) = (f64::INFINITY, 0);
                    for (ci, corner) in b.corners.iter().enumerate() {
                        let d = (self.centers[j] - corner).norm();
                        if d < dc {
                            dc = d;
                            cc = ci;
                        }
                    }
                    let level = if dc < CORNER_RADII * r {
                        2 + cc
                    } else if gap < BULK_GAP_RADII * r {
                        1
                    } else {
                        0
                    };
                    // Box coupling order: the box correction is analytic at the disc out to the
                    // nearest corner, and the disc's images reach the other walls no nearer; the
                    // coupling enters R at second order (eq. F14), hence the factor 2.
                    let qb = (tol.ln() / (2.0 * (r / dc).ln())).ceil() as usize + 2;
                    (level, qb.clamp(2, QBOX_CAP))
                }
                ContainerOp::Circle(fr) => {
                    let (rd, rc) = circle_rates(r, (self.centers[j] - fr.center).norm(), fr.scale);
                    rho = rho.max(rd);
                    worst_container = worst_container.max(rc);
                    (0, 0)
                }
            };
            let p = self
                .overrides
                .order
                .unwrap_or_else(|| order_for(rho, tol))
                .clamp(P_MIN, pmax.max(P_MIN));
            self.p[j] = p;
            self.level[j] = level;
            match self.op {
                ContainerOp::Box(_) => {
                    self.qbox[j] = qbox.min(p);
                    self.q[j] = p.min(q_far.max(self.qbox[j]));
                }
                ContainerOp::Circle(_) => {
                    self.qbox[j] = 0;
                    self.q[j] = p;
                }
            }
        }
        // At most CORNER_DISCS discs per corner level (the workspaces of `new`); further discs
        // near the same corner use the wall level.
        for c in 0..4 {
            let mut count = 0;
            for j in 0..nd {
                if self.level[j] == 2 + c {
                    count += 1;
                    if count > CORNER_DISCS {
                        self.level[j] = 1;
                        self.qbox[j] = self.qbox[j].min(qbox_bound(tol));
                    }
                }
            }
        }
        self.container_order = match self.op {
            ContainerOp::Circle(_) => self
                .overrides
                .container_order
                .unwrap_or_else(|| order_for(worst_container, tol) + 4)
                .min(4 * pmax),
            ContainerOp::Box(_) => 0,
        };
        // Near pairs and clusters (connected components, in the order of their first disc).
        for j in 0..nd {
            for k in 0..nd {
                let d = (self.centers[j] - self.centers[k]).norm();
                self.near[j * nd + k] = j != k
                    && (pair_rate(self.radii[j], self.radii[k], d) > RHO_NEAR
                        || pair_rate(self.radii[k], self.radii[j], d) > RHO_NEAR);
            }
        }
        self.capped = false;
        loop {
            self.make_clusters();
            // Budgets: total low and high unknowns.
            let mut high_total = 0;
            let mut low_total = 0;
            for j in 0..nd {
                high_total += 4 * (self.p[j] - self.q[j]);
                low_total += disc_size(self.q[j]);
            }
            if high_total <= self.max_high && low_total <= self.max_low {
                break;
            }
            // Over budget (a very large near-contact cluster or many corner discs): lower the
            // largest order by one and retry; reported by `orders_capped`.
            self.capped = true;
            let (mut jm, mut best) = (0, 0);
            for j in 0..nd {
                let excess = if high_total > self.max_high {
                    self.p[j] - self.q[j]
                } else {
                    self.q[j]
                };
                if excess > best {
                    best = excess;
                    jm = j;
                }
            }
            if high_total > self.max_high {
                self.p[jm] -= 1;
            } else {
                self.q[jm] -= 1;
                self.qbox[jm] = self.qbox[jm].min(self.q[jm]);
            }
        }
    }

    fn make_clusters(&mut self) {
        let nd = self.centers.len();
        let unset = usize::MAX;
        self.cluster_of.iter_mut().for_each(|c| *c = unset);
        let mut ncl = 0;
        let mut filled = 0;
        self.cluster_start[0] = 0;
        for seed in 0..nd {
            if self.cluster_of[seed] != unset {
                continue;
            }
            // Breadth-first over the near graph, using cluster_discs as the queue.
            let start = filled;
            self.cluster_of[seed] = ncl;
            self.cluster_discs[filled] = seed;
            filled += 1;
            let mut head = start;
            while head < filled {
                let j = self.cluster_discs[head];
                head += 1;
                for k in 0..nd {
                    if self.near[j * nd + k] && self.cluster_of[k] == unset {
                        self.cluster_of[k] = ncl;
                        self.cluster_discs[filled] = k;
                        filled += 1;
                    }
                }
            }
            ncl += 1;
            self.cluster_start[ncl] = filled;
        }
        // Offsets: low unknowns contiguous per cluster in S; high and cluster-local low offsets.
        let mut low = 0;
        let mut xo = 0;
        for c in 0..ncl {
            let (mut h, mut l) = (0, 0);
            let lo0 = low;
            for &j in &self.cluster_discs[self.cluster_start[c]..self.cluster_start[c + 1]] {
                self.low_off[j] = low;
                self.clow_off[j] = l;
                self.high_off[j] = h;
                low += disc_size(self.q[j]);
                l += disc_size(self.q[j]);
                h += 4 * (self.p[j] - self.q[j]);
            }
            self.cluster_low[c] = (lo0, l);
            self.cluster_high[c] = (0, h);
            self.x_off[c] = xo;
            xo += h * l;
        }
        self.n_low = low;
        self.n_clusters = ncl;
    }

    fn clusters(&self) -> usize {
        self.n_clusters
    }

    fn frame(&self, j: usize) -> Frame {
        Frame {
            center: self.centers[j],
            scale: self.radii[j],
        }
    }

    /// The sparse image maps of every disc in every wall, by probing the exact image formula.
    fn image_maps(&mut self) {
        let ContainerOp::Box(b) = &self.op else {
            return;
        };
        let pmax = self.options.max_order;
        let nd = self.centers.len();
        for k in 0..nd {
            let p = self.p[k];
            for (w, wall) in b.walls.iter().enumerate() {
                self.img_center[k * WALLS + w] = wall.mirror(self.centers[k]);
                for col in 0..disc_size(p) {
                    let (kind, n, comp) = disc_slot(p, col);
                    let unit = if comp == 0 {
                        C64::new(1.0, 0.0)
                    } else {
                        C64::new(0.0, 1.0)
                    };
                    // One mode in, a handful of image orders out (eqs. F5-F6).
                    let (li, lo) = wall_image_mode(
                        wall,
                        self.centers[k],
                        self.radii[k],
                        kind,
                        n,
                        unit,
                        &mut self.probe_fi[..p + 1],
                        &mut self.probe_gi[..p + 2],
                    );
                    let base = ((k * WALLS + w) * disc_size(pmax) + col) * IMG_ENTRIES;
                    let mut cnt = 0;
                    let mut push = |kind: u8, n: usize, v: C64| {
                        for (comp, x) in [(0u8, v.re), (1u8, v.im)] {
                            if x != 0.0 {
                                debug_assert!(cnt < IMG_ENTRIES);
                                self.img[base + cnt] = ImgEntry {
                                    kind,
                                    comp,
                                    n: n as u16,
                                    val: x,
                                };
                                cnt += 1;
                            }
                        }
                    };
                    push(0, 0, li);
                    for m in lo..=lo + 1 {
                        push(1, m, self.probe_fi[m - 1]);
                    }
                    for m in lo..=lo + 2 {
                        push(2, m, self.probe_gi[m - 1]);
                    }
                    self.img_count[(k * WALLS + w) * disc_size(pmax) + col] = cnt as u8;
                }
            }
        }
    }

    /// The equation block of target `j` (order `pj`) from source `k` (order `pk`) into
    /// `self.eq`: the direct multipole-to-local map (k != j), the wall images of `k`, and for
    /// `j == k` at full order the disc's own terms.
    fn block(&mut self, j: usize, k: usize, pj: usize, pk: usize) {
        let pmax = self.options.max_order;
        let (ni, nc) = (incident_size(pj), disc_size(pk));
        let ld = self.inc.nrows();
        {
            let inc = self.inc.as_mut_slice();
            for c in 0..nc {
                inc[c * ld..c * ld + ni].fill(0.0);
            }
        }
        let dst = self.frame(j);
        let tol = self.options.tolerance;
        let full = pj == self.p[j] && pk == self.p[k];
        let nm = |a_src: f64, d: f64| {
            if full {
                usize::MAX / 4
            } else {
                interaction_order(a_src, dst.scale, d, tol)
            }
        };
        if k != j {
            let src = self.frame(k);
            let nm_max = nm(src.scale, (dst.center - src.center).norm());
            add_m2l_block(
                src,
                dst,
                pk,
                pk,
                pj,
                nm_max,
                &mut self.kernel,
                &mut self.inc,
                0,
            );
        }
        if matches!(self.op, ContainerOp::Box(_)) {
            let pkf = self.p[k];
            let ldt = self.tmp.nrows();
            let ns = image_size(pk);
            for w in 0..WALLS {
                {
                    let tmp = self.tmp.as_mut_slice();
                    for c in 0..ns {
                        tmp[c * ldt..c * ldt + ni].fill(0.0);
                    }
                }
                let src = Frame {
                    center: self.img_center[k * WALLS + w],
                    scale: self.radii[k],
                };
                // Truncated by the image's distance (eq. F15) in every block, the full-order
                // near-cluster blocks included: an image lies beyond the wall, as far from the
                // target as the sum of both centres' distances to that wall, so unlike a
                // near-contact partner it needs only the orders its distance needs (about 10 for
                // the default pair in the 20a box at 1e-6, against the pair's 39 at gap 0.1a).
                let nm_max =
                    interaction_order(src.scale, dst.scale, (dst.center - src.center).norm(), tol);
                add_m2l_block(
                    src,
                    dst,
                    pk + 1,
                    pk + 2,
                    pj,
                    nm_max,
                    &mut self.kernel,
                    &mut self.tmp,
                    0,
                );
                // The image map applied to the columns of the image's block. A column of image
                // order n reaches only the target orders m <= nm_max - n (eq. F15): its c rows
                // [0, 2 mc] and d rows from 2 (pj + 3) on.
                let inc = self.inc.as_mut_slice();
                let tmp = self.tmp.as_slice();
                for c in 0..nc {
                    let (kind, n, comp) = disc_slot(pk, c);
                    let full = disc_index(pkf, kind, n, comp);
                    let slot = (k * WALLS + w) * disc_size(pmax) + full;
                    let base = slot * IMG_ENTRIES;
                    let dst_col = &mut inc[c * ld..c * ld + ni];
                    for e in &self.img[base..base + self.img_count[slot] as usize] {
                        let n_img = e.n as usize;
                        if n_img > nm_max {
                            continue;
                        }
                        let top = nm_max - n_img;
                        let oi = image_index(pk, e.kind, n_img, e.comp as usize);
                        let v = e.val;
                        let src_col = &tmp[oi * ldt..oi * ldt + ni];
                        let mc = 2 * (top.min(pj + 2) + 1);
                        for (d, s) in dst_col[..mc].iter_mut().zip(&src_col[..mc]) {
                            *d += v * s;
                        }
                        let d0 = 2 * (pj + 3);
                        let md = d0 + 2 * (top.min(pj) + 1);
                        for (d, s) in dst_col[d0..md].iter_mut().zip(&src_col[d0..md]) {
                            *d += v * s;
                        }
                    }
                }
            }
        }
        equations_from_incident(&self.inc, pj, nc, &mut self.eq);
        if j == k && pj == self.p[j] && pk == self.p[k] {
            add_self_terms(&mut self.eq, pj);
        }
    }

    /// The grand resistance matrix `R` (3N x 3N, order p0.ux, p0.uy, p0.omega, p1.ux, ...; units
    /// `mu`, `mu a`, `mu a^2`) of the discs at `centers` into `out`, which must be 3N x 3N. The
    /// matrix is returned as computed (not symmetrised): its asymmetry is of the order of the
    /// accuracy. Allocates nothing. Errors when the number of centres differs from the radii,
    /// when a centre is not finite, when discs overlap or touch each other or the container, or
    /// (solver failure) when a system is singular. Direct solve: the statistics report 0
    /// iterations and residual 0.
    pub fn resistance(
        &mut self,
        centers: &[Vector2<f64>],
        out: &mut DMatrix<f64>,
    ) -> Result<SolveStats> {
        self.solve_phases(centers, out, |_| {})
    }

    /// Benchmarks and tests only: which of the box correction's least-squares operators (bulk,
    /// wall, corner level) have been factorised so far (each on its first use; all `false` for a
    /// circular container).
    #[doc(hidden)]
    pub fn box_operators_built(&self) -> [bool; 3] {
        match &self.op {
            ContainerOp::Box(b) => [0, 1, 2].map(|l| b.operators[l].is_built()),
            ContainerOp::Circle(_) => [false; 3],
        }
    }

    /// Benchmarks and tests only: factorises every box level's least-squares operator now
    /// instead of on first use (the results are the same bits either way).
    #[doc(hidden)]
    pub fn build_box_operators(&mut self) -> Result<()> {
        if let ContainerOp::Box(b) = &mut self.op {
            for (l, op) in b.operators.iter_mut().enumerate() {
                build_operator(op, &mut b.lsq, l)?;
            }
        }
        Ok(())
    }

    /// Benchmarks only: [`SpectralStokes::resistance`] with the time of each phase by `clock`
    /// (seconds; any monotonic clock): plan and image maps, the near clusters (blocks and their
    /// condensation), the far pairs, the container (box correction or circle), the dense solve.
    #[doc(hidden)]
    pub fn phase_times(
        &mut self,
        centers: &[Vector2<f64>],
        out: &mut DMatrix<f64>,
        clock: &mut dyn FnMut() -> f64,
    ) -> Result<[f64; 5]> {
        let mut times = [0.0; 5];
        let mut last = clock();
        self.solve_phases(centers, out, |phase| {
            let now = clock();
            times[phase] += now - last;
            last = now;
        })?;
        Ok(times)
    }

    /// The solve, calling `tick(phase)` after each of the five phases of [`Self::phase_times`].
    fn solve_phases(
        &mut self,
        centers: &[Vector2<f64>],
        out: &mut DMatrix<f64>,
        mut tick: impl FnMut(usize),
    ) -> Result<SolveStats> {
        self.check(centers)?;
        let nd = centers.len();
        if out.nrows() != 3 * nd || out.ncols() != 3 * nd {
            return Err(Error::State(format!(
                "the resistance matrix must be {0} x {0}",
                3 * nd
            )));
        }
        self.assemble(centers, &mut tick)?;
        let (nl, ld) = (self.n_low, self.max_low);
        let nr = 3 * nd;
        let first = nl - nr;
        self.rhs[..ld * nr].iter_mut().for_each(|v| *v = 0.0);
        for i in 0..nd {
            self.rhs[3 * i * ld + first + 3 * i] = 1.0;
            self.rhs[(3 * i + 1) * ld + first + 3 * i + 1] = 1.0;
            self.rhs[(3 * i + 2) * ld + first + 3 * i + 2] = self.radii[i];
        }
        if let Some(col) = lu_factor(&mut self.s, ld, nl, &mut self.s_piv, &mut self.pack) {
            self.solved_for_field = false;
            return Err(Error::Solver(format!(
                "the spectral Stokes system is singular (column {col})"
            )));
        }
        lu_solve(
            &self.s,
            ld,
            nl,
            &self.s_piv,
            &mut self.rhs,
            ld,
            nr,
            first,
            &mut self.pack,
        );
        self.full_solution = false;
        self.solved_for_field = true;
        // Eq. F3.
        for col in 0..nr {
            for i in 0..nd {
                let off = col * ld + first + 3 * i;
                out[(3 * i, col)] = -8.0 * PI * self.rhs[off];
                out[(3 * i + 1, col)] = -8.0 * PI * self.rhs[off + 1];
                out[(3 * i + 2, col)] = 4.0 * PI * self.radii[i] * self.rhs[off + 2];
            }
        }
        tick(4);
        if out.iter().any(|v| !v.is_finite()) {
            return Err(Error::Solver(
                "the spectral resistance matrix is not finite".into(),
            ));
        }
        Ok(SolveStats {
            iterations: 0,
            relative_residual: 0.0,
        })
    }

    /// Assembles S for the discs at `centers`, already checked by [`Self::check`] (phases 0 to 3
    /// of [`Self::phase_times`], calling `tick` after each): the near clusters condensed onto
    /// their low orders, the far pairs, the container; then the read-out unknowns and their
    /// equations last ([`Self::readout_last`]). Shared by the resistance and the mobility solve.
    fn assemble(&mut self, centers: &[Vector2<f64>], mut tick: impl FnMut(usize)) -> Result<()> {
        let nd = centers.len();
        self.solved_for_field = false;
        self.centers.clear();
        self.centers
            .extend(centers.iter().map(|c| C64::new(c.x, c.y)));
        self.plan();
        self.image_maps();
        tick(0);
        let nl = self.n_low;
        let ld = self.max_low;
        self.s[..ld * nl].iter_mut().for_each(|v| *v = 0.0);
        // Clusters: full blocks of near pairs and of each disc with itself; the high modes are
        // condensed onto the cluster's low modes (Schur complement).
        let ncl = self.clusters();
        for cl in 0..ncl {
            let (l0, lc) = self.cluster_low[cl];
            let (_, hc) = self.cluster_high[cl];
            self.h[..hc * hc].iter_mut().for_each(|v| *v = 0.0);
            self.b[..hc * lc].iter_mut().for_each(|v| *v = 0.0);
            self.c[..lc * hc].iter_mut().for_each(|v| *v = 0.0);
            let (s0, s1) = (self.cluster_start_of(cl), self.cluster_start_of(cl + 1));
            for ji in s0..s1 {
                let j = self.cluster_discs[ji];
                for ki in s0..s1 {
                    let k = self.cluster_discs[ki];
                    if j != k && !self.near[j * nd + k] {
                        continue;
                    }
                    let (pj, pk) = (self.p[j], self.p[k]);
                    self.block(j, k, pj, pk);
                    self.scatter_full(j, k, hc, lc);
                }
            }
            if hc > 0 {
                if let Some(col) = lu_factor(&mut self.h, hc, hc, &mut self.h_piv, &mut self.pack) {
                    return Err(Error::Solver(format!(
                        "the near-field system of cluster {cl} is singular (column {col})"
                    )));
                }
                // X = H^-1 B, kept for the field output; S_cc -= C X.
                let xo = self.x_off[cl];
                self.x[xo..xo + hc * lc].copy_from_slice(&self.b[..hc * lc]);
                lu_solve(
                    &self.h,
                    hc,
                    hc,
                    &self.h_piv,
                    &mut self.x[xo..xo + hc * lc],
                    hc,
                    lc,
                    0,
                    &mut self.pack,
                );
                dense::gemm_sub(
                    lc,
                    hc,
                    lc,
                    &self.c,
                    lc,
                    &self.x[xo..],
                    hc,
                    &mut self.s[l0 * ld + l0..],
                    ld,
                );
            }
        }
        tick(1);
        // Far pairs: low modes only.
        for j in 0..nd {
            for k in 0..nd {
                if j == k || self.near[j * nd + k] {
                    continue;
                }
                let (qj, qk) = (self.q[j], self.q[k]);
                self.block(j, k, qj, qk);
                let (r0, c0) = (self.low_off[j], self.low_off[k]);
                let (nr, lde) = (disc_size(qj), self.eq.nrows());
                let eq = self.eq.as_slice();
                for c in 0..disc_size(qk) {
                    let dst = &mut self.s[(c0 + c) * ld + r0..(c0 + c) * ld + r0 + nr];
                    for (d, v) in dst.iter_mut().zip(&eq[c * lde..c * lde + nr]) {
                        *d += v;
                    }
                }
            }
        }
        tick(2);
        match self.op {
            ContainerOp::Box(_) => self.add_box()?,
            ContainerOp::Circle(_) => self.add_circle(),
        }
        tick(3);
        // The read-out unknowns and their equations last; the right-hand sides of the 3N unit
        // rigid motions are nonzero only in those equations (eq. F7: the rigid velocity enters
        // the no-slip condition of modes 0 and 1), in disc order, so that the forward sweep
        // skips every panel before them and the backward one stops after them: R is read from
        // the inverse of the Schur complement of the other unknowns, without their solution.
        self.readout_last();
        Ok(())
    }

    /// Moves the 3N read-out unknowns of R (`A` and `Im beta_1` of every disc, eq. F3) and
    /// their equations (the same indices: S is square in one layout) to the end of S, in disc
    /// order, by a symmetric permutation that keeps the order of the others and the diagonal;
    /// records the permutation in `solve_position` and `solve_source`. In place, column by
    /// column: the read-out columns aside, then every other column to its place (never after
    /// its old one, and every place before it is free by then).
    fn readout_last(&mut self) {
        let nd = self.centers.len();
        let (nl, ld) = (self.n_low, self.max_low);
        let first = nl - 3 * nd;
        self.solve_position[..nl]
            .iter_mut()
            .for_each(|v| *v = usize::MAX);
        for i in 0..nd {
            let off = self.low_off[i];
            for (t, local) in [0, 1, disc_index(self.q[i], 2, 1, 1)]
                .into_iter()
                .enumerate()
            {
                self.solve_position[off + local] = first + 3 * i + t;
            }
        }
        let mut next = 0;
        for r in 0..nl {
            if self.solve_position[r] == usize::MAX {
                self.solve_position[r] = next;
                next += 1;
            }
            self.solve_source[self.solve_position[r]] = r;
        }
        let (s, src) = (&mut self.s, &self.solve_source[..nl]);
        for (t, &c) in src[first..].iter().enumerate() {
            let column = &s[c * ld..c * ld + nl];
            let dst = &mut self.readout_columns[t * ld..t * ld + nl];
            for (d, &r) in dst.iter_mut().zip(src) {
                *d = column[r];
            }
        }
        for (place, &c) in src[..first].iter().enumerate() {
            let column = &s[c * ld..c * ld + nl];
            for (d, &r) in self.column[..nl].iter_mut().zip(src) {
                *d = column[r];
            }
            s[place * ld..place * ld + nl].copy_from_slice(&self.column[..nl]);
        }
        for t in 0..3 * nd {
            s[(first + t) * ld..(first + t) * ld + nl]
                .copy_from_slice(&self.readout_columns[t * ld..t * ld + nl]);
        }
    }

    fn cluster_start_of(&self, cl: usize) -> usize {
        self.cluster_start[cl]
    }

    /// Scatters the full block in `self.eq` (target j, source k, full orders) into S and the
    /// cluster's H, B, C.
    fn scatter_full(&mut self, j: usize, k: usize, hc: usize, lc: usize) {
        let ld = self.max_low;
        let (pj, pk, qj, qk) = (self.p[j], self.p[k], self.q[j], self.q[k]);
        // The layout of order p (A, alpha_1..alpha_p, beta_1..beta_p) as four contiguous runs:
        // (first, end, low?, index of the first in its low or high layout); see `high_index`.
        let runs = |p: usize, q: usize| {
            [
                (0, 2 * q + 2, true, 0),
                (2 * q + 2, 2 * p + 2, false, 0),
                (2 * p + 2, 2 * p + 2 * q + 2, true, 2 * q + 2),
                (2 * p + 2 * q + 2, 4 * p + 2, false, 2 * (p - q)),
            ]
        };
        let (row_runs, col_runs) = (runs(pj, qj), runs(pk, qk));
        let lde = self.eq.nrows();
        let eq = self.eq.as_slice();
        for &(c0, c1, col_low, c_first) in &col_runs {
            for col in c0..c1 {
                let cidx = c_first + col - c0;
                let src = &eq[col * lde..col * lde + disc_size(pj)];
                for &(r0, r1, row_low, r_first) in &row_runs {
                    let (dst, off) = match (row_low, col_low) {
                        (true, true) => (
                            &mut self.s[..],
                            (self.low_off[k] + cidx) * ld + self.low_off[j] + r_first,
                        ),
                        (false, true) => (
                            &mut self.b[..],
                            (self.clow_off[k] + cidx) * hc + self.high_off[j] + r_first,
                        ),
                        (true, false) => (
                            &mut self.c[..],
                            (self.high_off[k] + cidx) * lc + self.clow_off[j] + r_first,
                        ),
                        (false, false) => (
                            &mut self.h[..],
                            (self.high_off[k] + cidx) * hc + self.high_off[j] + r_first,
                        ),
                    };
                    let vals = &src[r0..r1];
                    for (d, v) in dst[off..off + vals.len()].iter_mut().zip(vals) {
                        *d += v;
                    }
                }
            }
        }
    }

    /// The box correction: for each basis level, the wall data of the images of the discs
    /// using it (their modes up to `qbox`), `-pinv E`, and the local expansion at every disc.
    fn add_box(&mut self) -> Result<()> {
        let ContainerOp::Box(bops) = &mut self.op else {
            return Ok(());
        };
        let nd = self.centers.len();
        let pmax = self.options.max_order;
        let ld = self.max_low;
        for lv in 0..bops.levels.len() {
            let basis = &mut bops.levels[lv];
            let nq = basis.points.len();
            let nb = basis.n_real;
            let mut cols = 0;
            for k in 0..nd {
                if self.level[k] == lv {
                    self.src_col[k] = cols;
                    cols += disc_size(self.qbox[k]);
                }
            }
            self.level_cols[lv] = cols;
            if cols == 0 {
                continue;
            }
            let e = &mut self.e_buf[lv];
            // Every entry of E is assigned below (all points, all columns of the level).
            let sign = basis.data_sign();
            for k in 0..nd {
                if self.level[k] != lv {
                    continue;
                }
                let qb = self.qbox[k];
                let pkf = self.p[k];
                let ncol = disc_size(qb);
                // The image maps of the disc's modes up to qb as (column, image mode, value)
                // triples per wall: about 8 per column against the 4 qb + 8 image modes, so
                // that a sample point costs a few multiply-adds per column.
                let stride = disc_size(QBOX_CAP.min(pmax)) * IMG_ENTRIES;
                let mut counts = [0usize; WALLS];
                for w in 0..WALLS {
                    let list = &mut self.img_sparse[w * stride..(w + 1) * stride];
                    let mut cnt = 0;
                    for c in 0..ncol {
                        let (kind, n, comp) = disc_slot(qb, c);
                        let slot =
                            (k * WALLS + w) * disc_size(pmax) + disc_index(pkf, kind, n, comp);
                        let base = slot * IMG_ENTRIES;
                        for en in &self.img[base..base + self.img_count[slot] as usize] {
                            let mode = image_index(qb, en.kind, en.n as usize, en.comp as usize);
                            list[cnt] = (c as u16, mode as u16, en.val);
                            cnt += 1;
                        }
                    }
                    counts[w] = cnt;
                }
                let c0 = self.src_col[k];
                let (eu, ev) = self.e_point.split_at_mut(disc_size(QBOX_CAP.min(pmax)));
                for qp in 0..nq {
                    eu[..ncol].iter_mut().for_each(|v| *v = 0.0);
                    ev[..ncol].iter_mut().for_each(|v| *v = 0.0);
                    for w in 0..WALLS {
                        // A disc and its image in wall w cancel on w (eq. F5).
                        if basis.point_wall[qp] as usize == w {
                            continue;
                        }
                        let fr = Frame {
                            center: self.img_center[k * WALLS + w],
                            scale: self.radii[k],
                        };
                        image_mode_velocities(
                            fr.local(basis.points[qp]),
                            qb + 1,
                            qb + 2,
                            &mut self.modes,
                        );
                        for &(c, mode, val) in &self.img_sparse[w * stride..w * stride + counts[w]]
                        {
                            let (mu, mv) = self.modes[mode as usize];
                            eu[c as usize] += val * mu;
                            ev[c as usize] += val * mv;
                        }
                    }
                    for c in 0..ncol {
                        let col = c0 + c;
                        e[col * 2 * nq + 2 * qp] = sign.0 * eu[c];
                        e[col * 2 * nq + 2 * qp + 1] = sign.1 * ev[c];
                    }
                }
            }
            // -pinv E: the box coefficients are beta = (-pinv E) x. The level's operator is
            // factorised here on its first use (in storage of `new`; the same bits whenever).
            let op = &mut bops.operators[operator_of(lv)];
            build_operator(op, &mut bops.lsq, lv)?;
            let g = &mut self.g_buf[lv];
            g[..nb * cols].iter_mut().for_each(|v| *v = 0.0);
            dense::gemm_sub(
                nb,
                2 * nq,
                cols,
                &op.pinv,
                nb,
                &e[..],
                2 * nq,
                &mut g[..],
                nb,
            );
            // Local expansion at every disc and the equations' rows.
            for j in 0..nd {
                let qbj = self.qbox[j];
                let (mf, mg) = (qbj + 3, qbj + 1);
                let rows = incident_size(qbj);
                let frame = Frame {
                    center: self.centers[j],
                    scale: self.radii[j],
                };
                basis.local_expansions_into(
                    frame,
                    mf,
                    mg,
                    &mut self.taylor,
                    &mut self.l_buf[..rows * nb],
                    rows,
                );
                for c in 0..cols {
                    for r in 0..rows {
                        self.box_inc[(r, c)] = 0.0;
                    }
                }
                let bl = self.box_inc.nrows();
                gemm_add(
                    rows,
                    nb,
                    cols,
                    &self.l_buf,
                    rows,
                    &g[..],
                    nb,
                    self.box_inc.as_mut_slice(),
                    bl,
                );
                equations_from_incident(&self.box_inc, qbj, cols, &mut self.box_eq);
                // The layout of order qb inside that of order q >= qb (eq. F13's ordering: A,
                // alpha_1..alpha_qb, then beta_1..beta_qb): the first 2 qb + 2 entries in place,
                // the betas shifted by 2 (q - qb). Two contiguous runs per column.
                let (lde, eqs) = (self.box_eq.nrows(), self.box_eq.as_slice());
                let (head_r, beta_r) = (2 * qbj + 2, 2 * qbj);
                let row_shift = 2 * (self.q[j] - qbj);
                let r0 = self.low_off[j];
                for k in 0..nd {
                    if self.level[k] != lv {
                        continue;
                    }
                    let qb = self.qbox[k];
                    let col_shift = 2 * (self.q[k] - qb);
                    for c in 0..disc_size(qb) {
                        let scol = self.low_off[k] + if c < 2 * qb + 2 { c } else { c + col_shift };
                        let src = &eqs[(self.src_col[k] + c) * lde..];
                        let dst = &mut self.s[scol * ld + r0..];
                        for (d, v) in dst[..head_r].iter_mut().zip(&src[..head_r]) {
                            *d += v;
                        }
                        let (db, sb) = (&mut dst[head_r + row_shift..], &src[head_r..]);
                        for (d, v) in db[..beta_r].iter_mut().zip(&sb[..beta_r]) {
                            *d += v;
                        }
                    }
                }
            }
        }
        Ok(())
    }

    /// The circular container: singular expansions of all discs re-expanded about its centre,
    /// its regular field from the exact interior conditions (eq. F8), and the local expansion at
    /// every disc.
    fn add_circle(&mut self) {
        let ContainerOp::Circle(fr) = self.op else {
            return;
        };
        let nd = self.centers.len();
        let pc = self.container_order;
        let ny = 2 * (2 * pc + 4);
        let nl = self.n_low;
        let ld = self.max_low;
        for k in 0..nd {
            let p = self.q[k];
            let src = Frame {
                center: self.centers[k],
                scale: self.radii[k],
            };
            for col in 0..disc_size(p) {
                let (kind, n, comp) = disc_slot(p, col);
                let unit = if comp == 0 {
                    C64::new(1.0, 0.0)
                } else {
                    C64::new(0.0, 1.0)
                };
                let (f, g) = (&mut self.probe_f[..p], &mut self.probe_g[..p]);
                f.iter_mut().for_each(|v| *v = C64::new(0.0, 0.0));
                g.iter_mut().for_each(|v| *v = C64::new(0.0, 0.0));
                let mut log = C64::new(0.0, 0.0);
                match kind {
                    0 => log = unit,
                    1 => f[n - 1] = unit,
                    _ => g[n - 1] = unit,
                }
                let (mf, mg) = (&mut self.circ_f[..pc], &mut self.circ_g[..pc]);
                mf.iter_mut().for_each(|v| *v = C64::new(0.0, 0.0));
                mg.iter_mut().for_each(|v| *v = C64::new(0.0, 0.0));
                let (f0, g0) = m2m(src, fr, log, f, g, mf, mg);
                let (cf, cg) = (&mut self.circ_cf[..pc + 3], &mut self.circ_cg[..pc + 1]);
                interior_circle(log, f0, g0, mf, mg, cf, cg);
                let yc = (self.low_off[k] + col) * ny;
                for (i, v) in cf.iter().enumerate() {
                    self.y_buf[yc + 2 * i] = v.re;
                    self.y_buf[yc + 2 * i + 1] = v.im;
                }
                for (i, v) in cg.iter().enumerate() {
                    self.y_buf[yc + 2 * (pc + 3 + i)] = v.re;
                    self.y_buf[yc + 2 * (pc + 3 + i) + 1] = v.im;
                }
            }
        }
        for j in 0..nd {
            let pj = self.q[j];
            let dst = Frame {
                center: self.centers[j],
                scale: self.radii[j],
            };
            let rows = incident_size(pj);
            for col in 0..ny {
                let unit = if col % 2 == 0 {
                    C64::new(1.0, 0.0)
                } else {
                    C64::new(0.0, 1.0)
                };
                let slot = col / 2;
                let (fb, gb) = (&mut self.circ_f[..pc + 3], &mut self.circ_g[..pc + 1]);
                fb.iter_mut().for_each(|v| *v = C64::new(0.0, 0.0));
                gb.iter_mut().for_each(|v| *v = C64::new(0.0, 0.0));
                if slot < pc + 3 {
                    fb[slot] = unit;
                } else {
                    gb[slot - pc - 3] = unit;
                }
                let (of, og) = (&mut self.circ_of[..pj + 3], &mut self.circ_og[..pj + 1]);
                of.iter_mut().for_each(|v| *v = C64::new(0.0, 0.0));
                og.iter_mut().for_each(|v| *v = C64::new(0.0, 0.0));
                l2l(fr, dst, fb, gb, of, og);
                for (i, v) in of.iter().enumerate() {
                    self.l2l_buf[(2 * i, col)] = v.re;
                    self.l2l_buf[(2 * i + 1, col)] = v.im;
                }
                for (i, v) in og.iter().enumerate() {
                    self.l2l_buf[(2 * (pj + 3 + i), col)] = v.re;
                    self.l2l_buf[(2 * (pj + 3 + i) + 1, col)] = v.im;
                }
            }
            let ni = self.circ_inc.nrows();
            for c in 0..nl {
                self.circ_inc.as_mut_slice()[c * ni..c * ni + rows]
                    .iter_mut()
                    .for_each(|v| *v = 0.0);
            }
            let li = self.l2l_buf.nrows();
            gemm_add(
                rows,
                ny,
                nl,
                self.l2l_buf.as_slice(),
                li,
                &self.y_buf,
                ny,
                self.circ_inc.as_mut_slice(),
                ni,
            );
            equations_from_incident(&self.circ_inc, pj, nl, &mut self.circ_eq);
            for c in 0..nl {
                for r in 0..disc_size(pj) {
                    self.s[c * ld + self.low_off[j] + r] += self.circ_eq[(r, c)];
                }
            }
        }
    }

    /// Unknowns of the dense low-order system of the last [`SpectralStokes::resistance`] (its LU
    /// is most of the cost of many discs; `docs/spectral-flow.md`, "Solver").
    pub fn low_unknowns(&self) -> usize {
        self.n_low
    }

    /// Whether the last configuration needed more unknowns than the workspaces preallocated in
    /// [`SpectralStokes::new`] hold (a near-contact cluster of many discs), so that some orders
    /// were lowered below what the tolerance asks for.
    pub fn orders_capped(&self) -> bool {
        self.capped
    }

    /// The expansion order of each disc in the last solve.
    pub fn orders(&self) -> &[usize] {
        &self.p[..self.centers.len()]
    }

    /// Convergence studies only: every disc at this order (`None`: the tolerance rule), clamped
    /// to `[4, max_order]`.
    #[doc(hidden)]
    pub fn set_order_override(&mut self, order: Option<usize>) {
        self.overrides.order = order;
    }

    /// The full coefficients of every disc for the rigid motions `v` into `self.coef`; completes
    /// the solve of the 3N rigid motions to every low unknown first (`resistance` solves only
    /// for the read-out ones).
    fn coefficients(&mut self, v: &[f64]) {
        let nd = self.centers.len();
        let ld = self.max_low;
        if !self.full_solution {
            let (nl, nr) = (self.n_low, 3 * nd);
            lu_solve_rest(
                &self.s,
                ld,
                nl,
                &mut self.rhs,
                ld,
                nr,
                nl - nr,
                &mut self.pack,
            );
            self.full_solution = true;
        }
        let pmax = self.options.max_order;
        for j in 0..nd {
            let (p, q) = (self.p[j], self.q[j]);
            let base = j * disc_size(pmax);
            for i in 0..disc_size(p) {
                let (kind, n, comp) = disc_slot(p, i);
                self.coef[base + i] = if kind == 0 || n <= q {
                    let r = self.solve_position[self.low_off[j] + disc_index(q, kind, n, comp)];
                    (0..3 * nd).map(|c| self.rhs[c * ld + r] * v[c]).sum()
                } else {
                    // x_h = -X x_l of the disc's cluster.
                    let cl = self.cluster_of[j];
                    let (l0, lc) = self.cluster_low[cl];
                    let (_, hc) = self.cluster_high[cl];
                    let hr = self.high_off[j] + high_index(p, q, kind, n, comp);
                    let xo = self.x_off[cl];
                    let mut s = 0.0;
                    for lcol in 0..lc {
                        let r = self.solve_position[l0 + lcol];
                        let xl: f64 = (0..3 * nd).map(|c| self.rhs[c * ld + r] * v[c]).sum();
                        s -= self.x[xo + lcol * hc + hr] * xl;
                    }
                    s
                };
            }
        }
    }

    /// Velocity and pressure at `point` of the flow of the rigid motions `velocities` (order
    /// p0.ux, p0.uy, p0.omega, ...; the walls at rest) in the configuration of the last
    /// [`SpectralStokes::resistance`]. Inside a disc: its rigid velocity and pressure 0. The
    /// pressure is defined up to a constant (the representation's gauge, no mean removed). The
    /// velocity is accurate to about the square root of the tolerance close to the boundaries (R
    /// converges at twice the rate of the field). Errors before the first solve, on a wrong
    /// number of velocities or values that are not finite, and for a point outside the container.
    pub fn flow_at(
        &mut self,
        velocities: &[f64],
        point: Vector2<f64>,
    ) -> Result<(Vector2<f64>, f64)> {
        let nd = self.centers.len();
        if nd == 0 || !self.solved_for_field {
            return Err(Error::State(
                "flow_at: no resistance solve of the configuration yet (a mobility solve does \
                 not keep the flow)"
                    .into(),
            ));
        }
        if velocities.len() != 3 * nd || velocities.iter().any(|v| !v.is_finite()) {
            return Err(Error::State(format!(
                "flow_at: {} finite velocities expected (3 per disc), got {}",
                3 * nd,
                velocities.len()
            )));
        }
        if !(point.x.is_finite() && point.y.is_finite()) {
            return Err(Error::State("flow_at: the point is not finite".into()));
        }
        let outside = match self.container {
            Container::Box {
                half_width,
                half_height,
            } => point.x.abs() > half_width || point.y.abs() > half_height,
            Container::Circle { center, radius } => (point - center).norm() > radius,
        };
        if outside {
            return Err(Error::State(format!(
                "flow_at: ({}, {}) is outside the container",
                point.x, point.y
            )));
        }
        for k in 0..nd {
            let d = Vector2::new(point.x - self.centers[k].re, point.y - self.centers[k].im);
            if d.norm() < self.radii[k] {
                let (u, om) = (
                    Vector2::new(velocities[3 * k], velocities[3 * k + 1]),
                    velocities[3 * k + 2],
                );
                return Ok((u + om * Vector2::new(-d.y, d.x), 0.0));
            }
        }
        self.coefficients(velocities);
        let z = C64::new(point.x, point.y);
        let pmax = self.options.max_order;
        let (mut w, mut pr) = (C64::new(0.0, 0.0), 0.0);
        for k in 0..nd {
            let p = self.p[k];
            let base = k * disc_size(pmax);
            let cplx = |i: usize| C64::new(self.coef[base + i], self.coef[base + i + 1]);
            let log = cplx(0);
            for m in 1..=p {
                self.probe_f[m - 1] = cplx(disc_index(p, 1, m, 0));
                self.probe_g[m - 1] = cplx(disc_index(p, 2, m, 0));
            }
            let (dw, dp) = singular_field(
                self.frame(k),
                log,
                &self.probe_f[..p],
                &self.probe_g[..p],
                z,
            );
            w += dw;
            pr += dp;
            if let ContainerOp::Box(b) = &self.op {
                for (wi, wall) in b.walls.iter().enumerate() {
                    let li = wall_image(
                        wall,
                        self.centers[k],
                        self.radii[k],
                        log,
                        &self.probe_f[..p],
                        &self.probe_g[..p],
                        &mut self.probe_fi[..p + 1],
                        &mut self.probe_gi[..p + 2],
                    );
                    let fr = Frame {
                        center: self.img_center[k * WALLS + wi],
                        scale: self.radii[k],
                    };
                    let (dw, dp) =
                        singular_field(fr, li, &self.probe_fi[..p + 1], &self.probe_gi[..p + 2], z);
                    w += dw;
                    pr += dp;
                }
            }
        }
        match &mut self.op {
            ContainerOp::Box(b) => {
                for lv in 0..b.levels.len() {
                    let cols = self.level_cols[lv];
                    if cols == 0 {
                        continue;
                    }
                    let basis = &mut b.levels[lv];
                    let nb = basis.n_real;
                    let beta = &mut self.beta[..nb];
                    beta.iter_mut().for_each(|v| *v = 0.0);
                    for k in 0..nd {
                        if self.level[k] != lv {
                            continue;
                        }
                        let qb = self.qbox[k];
                        for c in 0..disc_size(qb) {
                            let (kind, n, comp) = disc_slot(qb, c);
                            let xv = self.coef
                                [k * disc_size(pmax) + disc_index(self.p[k], kind, n, comp)];
                            let gcol = (self.src_col[k] + c) * nb;
                            for (bb, gv) in beta.iter_mut().zip(&self.g_buf[lv][gcol..gcol + nb]) {
                                *bb += gv * xv;
                            }
                        }
                    }
                    let (dw, dp) = basis.field(beta, z);
                    w += dw;
                    pr += dp;
                }
            }
            ContainerOp::Circle(fr) => {
                let pc = self.container_order;
                let ny = 2 * (2 * pc + 4);
                let yv = &mut self.beta[..ny];
                yv.iter_mut().for_each(|v| *v = 0.0);
                for k in 0..nd {
                    let q = self.q[k];
                    for col in 0..disc_size(q) {
                        let xv = self.coef[k * disc_size(pmax) + col];
                        let yc = (self.low_off[k] + col) * ny;
                        for (y, b) in yv.iter_mut().zip(&self.y_buf[yc..yc + ny]) {
                            *y += b * xv;
                        }
                    }
                }
                for i in 0..pc + 3 {
                    self.circ_cf[i] = C64::new(yv[2 * i], yv[2 * i + 1]);
                }
                for i in 0..pc + 1 {
                    self.circ_cg[i] = C64::new(yv[2 * (pc + 3 + i)], yv[2 * (pc + 3 + i) + 1]);
                }
                let (dw, dp) =
                    regular_field(*fr, &self.circ_cf[..pc + 3], &self.circ_cg[..pc + 1], z);
                w += dw;
                pr += dp;
            }
        }
        Ok((Vector2::new(w.re, w.im), pr))
    }
}

/// Index of a high unknown `(kind, n, comp)` (n > q) of a disc of order `p`, low order `q`.
#[inline]
fn high_index(p: usize, q: usize, kind: u8, n: usize, comp: usize) -> usize {
    if kind == 1 {
        2 * (n - q - 1) + comp
    } else {
        2 * (p - q) + 2 * (n - q - 1) + comp
    }
}

impl BoxOps {
    fn new(half_width: f64, half_height: f64, a_min: f64) -> Self {
        let aspect = half_width.max(half_height) / half_width.min(half_height);
        let deg = |base: f64| (base * aspect).ceil() as usize;
        let (db, dw) = (BULK_DEGREE, WALL_DEGREE);
        let pts = |d: usize| (POINTS_PER_DEGREE * d as f64) as usize + 10;
        let bulk = BoxBasisSize {
            degree: deg(db),
            poles_per_corner: 4,
            points_long_wall: pts(deg(db)),
            side_poles: 0,
            side_min: a_min,
            own_bisector: 0,
        };
        let wall = BoxBasisSize {
            degree: deg(dw),
            poles_per_corner: 6,
            points_long_wall: pts(deg(dw)),
            side_poles: 0,
            side_min: a_min,
            own_bisector: 0,
        };
        let mut levels = vec![
            BoxBasis::new(half_width, half_height, bulk),
            BoxBasis::new(half_width, half_height, wall),
        ];
        // Corner 0 (bottom-left) and its reflections: corner 1 = x-mirror, 2 = both, 3 = y-mirror.
        let corner = BoxBasisSize {
            degree: deg(dw),
            poles_per_corner: 6,
            points_long_wall: pts(deg(dw)),
            side_poles: SIDE_POLES,
            side_min: a_min,
            own_bisector: CORNER_BISECTOR,
        };
        let c0 = BoxBasis::new_with_corner(half_width, half_height, corner, 0);
        let c1 = c0.mirrored(true, false);
        let c2 = c0.mirrored(true, true);
        let c3 = c0.mirrored(false, true);
        levels.extend([c0, c1, c2, c3]);
        // The least-squares matrices and the operators' storage now; the factorisations on
        // first use (`add_box`).
        let operators = [0, 1, 2].map(|l| levels[l].operator());
        let (m_max, n_max) = operators.iter().fold((0, 0), |(m, n), op| {
            let (r, c) = op.shape();
            (m.max(r), n.max(c))
        });
        let b = &levels[0];
        let walls = b.walls();
        let (w, h) = (half_width, half_height);
        BoxOps {
            levels,
            operators,
            lsq: LsqWorkspace::new(m_max, n_max),
            walls,
            corners: [
                C64::new(-w, -h),
                C64::new(w, -h),
                C64::new(w, h),
                C64::new(-w, h),
            ],
        }
    }
}

/// Velocities of the real modes of a singular expansion with `np` alphas and `nq` betas
/// (layout `[A, alpha.., beta..]`, each as coefficient 1 then i) at local `zeta`, as `(u, v)`.
fn image_mode_velocities(zeta: C64, np: usize, nq: usize, out: &mut [(f64, f64)]) {
    let inv = zeta.inv();
    let zc = zeta.conj();
    let i = C64::new(0.0, 1.0);
    let mut put = |col: usize, w: C64| out[col] = (w.re, w.im);
    let l2 = 2.0 * zeta.norm().ln();
    let ratio = zeta / zc;
    put(0, C64::new(l2, 0.0) - ratio);
    put(1, i * l2 + i * ratio);
    let mut pw = inv;
    for n in 1..=np {
        let x = pw;
        let y = n as f64 * zeta * (pw * inv).conj();
        put(2 * n, x + y);
        put(2 * n + 1, i * x - i * y);
        pw *= inv;
    }
    let mut pw = inv;
    for n in 1..=nq {
        let y = -pw.conj();
        put(2 * np + 2 * n, y);
        put(2 * np + 2 * n + 1, -i * y);
        pw *= inv;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The box levels' operators are factorised on first use, and the matrices do not depend on
    /// when: a solver that met the bulk, wall and corner levels one after the other (the corner
    /// through a mirrored level first) gives the bits of one whose operators were all built
    /// before its first solve.
    #[test]
    fn lazily_built_levels_give_the_bits_of_eagerly_built_ones() {
        let container = Container::Box {
            half_width: 9.0,
            half_height: 7.0,
        };
        let radii = [1.0, 0.9];
        let bulk = [Vector2::new(-1.2, 0.3), Vector2::new(1.3, 0.1)];
        let wall = [Vector2::new(-1.2, 0.3), Vector2::new(2.0, -5.4)];
        // Disc 1 within 4a of the top-right corner: corner level 2, the mirror of corner 0.
        let corner = [Vector2::new(-1.2, 0.3), Vector2::new(6.8, 4.9)];
        let mut lazy =
            SpectralStokes::new(container, &radii, SpectralStokesOptions::default()).unwrap();
        assert_eq!(lazy.box_operators_built(), [false; 3]);
        let mut r_lazy = [
            DMatrix::zeros(6, 6),
            DMatrix::zeros(6, 6),
            DMatrix::zeros(6, 6),
        ];
        for (layout, (centers, built)) in [
            (&bulk, [true, false, false]),
            (&wall, [true, true, false]),
            (&corner, [true, true, true]),
        ]
        .into_iter()
        .enumerate()
        {
            lazy.resistance(centers, &mut r_lazy[layout]).unwrap();
            assert_eq!(lazy.box_operators_built(), built, "layout {layout}");
        }
        let mut eager =
            SpectralStokes::new(container, &radii, SpectralStokesOptions::default()).unwrap();
        eager.build_box_operators().unwrap();
        assert_eq!(eager.box_operators_built(), [true; 3]);
        // In the other order, to show that the order does not matter either.
        for (layout, centers) in [(2, &corner), (1, &wall), (0, &bulk)] {
            let mut r = DMatrix::zeros(6, 6);
            eager.resistance(centers, &mut r).unwrap();
            let same = r
                .iter()
                .zip(r_lazy[layout].iter())
                .all(|(a, b)| a.to_bits() == b.to_bits());
            assert!(same, "layout {layout}: {r} against {}", r_lazy[layout]);
        }
    }
}
