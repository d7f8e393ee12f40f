//! Sharp-interface finite-volume discretisation of `div(eps~ grad phi~) = 0` on the cell-centred
//! grid (docs/electric.md, section "Discretisation").
//!
//! Every link between two neighbouring cell centres `P -> Q` carries a face coefficient `beta`:
//! the permittivity of the medium when both centres lie in the same medium, and otherwise the
//! exact series ("harmonic") combination along the link,
//!
//! ```text
//! 1/beta = t/eps_P + (1 - t)/eps_Q            (eq. E3, ghost-fluid face coefficient)
//! ```
//!
//! with `t` the exact crossing fraction of the circle on that link ([`Circle::segment_crossing`]).
//! This is exact for a planar interface normal to the link. On an oblique interface the flux jump
//! condition `[eps~ dphi/dn] = 0` together with `[dphi/dt] = 0` gives the extra, tangential term
//!
//! ```text
//! h F_PQ = beta (phi_Q - phi_P) + h (eps_S - beta) (e - (e.n) n) . grad(phi)_S      (eq. E4)
//! ```
//!
//! `eps_S` being the medium of the face (the side of the link midpoint), `grad(phi)_S` the
//! one-sided gradient on that side, estimated by a least-squares fit over the same-medium cells of
//! the 3x3 block around the endpoint on that side. The tangential term is the
//! [`Scheme::TangentialCorrection`]; without it the scheme is the plain ghost-fluid method.

use crate::geometry::Circle;
use crate::grid::Grid;
use nalgebra::{Complex, Vector2};

/// Complex scalar.
pub type C64 = Complex<f64>;

/// Which interface treatment the discretisation uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Scheme {
    /// Ghost-fluid face coefficient only (eq. E3): symmetric, solved by MG-preconditioned COCG.
    GhostFluid,
    /// Ghost-fluid coefficient plus the tangential flux-jump term (eq. E4): non-symmetric, solved
    /// by BiCGStab preconditioned with the ghost-fluid multigrid.
    #[default]
    TangentialCorrection,
}

/// One non-symmetric flux correction on a cut link `p -> q`: `c = sum_k weight_k phi_k` over the
/// entries `start..start+len` of [`Discretisation::corr_entries`]; `(A phi)_p -= c`, `(A phi)_q += c`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkCorrection {
    /// Cell on the `P` side.
    pub p: u32,
    /// Cell on the `Q` side.
    pub q: u32,
    /// First entry.
    pub start: u32,
    /// Number of entries.
    pub len: u32,
}

/// A rectangle of cells `i0..=i1` x `j0..=j1` (inclusive bounds).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CellRegion {
    /// First column.
    pub i0: usize,
    /// Last column.
    pub i1: usize,
    /// First row.
    pub j0: usize,
    /// Last row.
    pub j1: usize,
}

impl CellRegion {
    /// Every cell of an `nx x ny` grid.
    pub fn all(nx: usize, ny: usize) -> Self {
        CellRegion {
            i0: 0,
            i1: nx - 1,
            j0: 0,
            j1: ny - 1,
        }
    }

    /// The smallest rectangle holding both (either may be absent).
    pub fn union(a: Option<Self>, b: Option<Self>) -> Option<Self> {
        match (a, b) {
            (Some(a), Some(b)) => Some(CellRegion {
                i0: a.i0.min(b.i0),
                i1: a.i1.max(b.i1),
                j0: a.j0.min(b.j0),
                j1: a.j1.max(b.j1),
            }),
            (a, None) => a,
            (None, b) => b,
        }
    }

    /// Grown by `m` cells on every side, clipped to an `nx x ny` grid.
    pub fn grown(self, m: usize, nx: usize, ny: usize) -> Self {
        CellRegion {
            i0: self.i0.saturating_sub(m),
            i1: (self.i1 + m).min(nx - 1),
            j0: self.j0.saturating_sub(m),
            j1: (self.j1 + m).min(ny - 1),
        }
    }
}

/// Cells around the particles whose faces can differ from the particle-free operator: the
/// bounding boxes of the particles (cells and grid corners) grown by [`REGION_MARGIN`].
fn particle_region(g: &Grid, particles: &[Circle]) -> Option<CellRegion> {
    let mut region = None;
    for c in particles {
        let (i0, j0) = g.cell_of(c.center - Vector2::new(c.radius, c.radius));
        let (i1, j1) = g.cell_of(c.center + Vector2::new(c.radius, c.radius));
        let r = CellRegion { i0, i1, j0, j1 }.grown(REGION_MARGIN, g.nx, g.ny);
        region = CellRegion::union(region, Some(r));
    }
    region
}

/// Margin (cells) around a particle's bounding box: a face differs from the particle-free value
/// only if one of its two cells or its two corners lies in a particle, i.e. within one cell of
/// the box; one more cell of slack.
const REGION_MARGIN: usize = 2;

/// The discretised operator on the fine grid: 5-point symmetric part plus corrections.
///
/// `(A phi)_P = sum_Q beta_PQ (phi_P - phi_Q) + beta_wall phi_P - corrections = b_P`.
#[derive(Debug, Clone)]
pub struct Discretisation {
    /// Grid.
    pub grid: Grid,
    /// Coefficients of the `(nx+1) x ny` vertical faces; face `(i, j)` lies between cells
    /// `(i-1, j)` and `(i, j)`; faces 0 and nx are walls.
    pub ax: Vec<C64>,
    /// Coefficients of the `nx x (ny+1)` horizontal faces; face `(i, j)` between `(i, j-1)` and `(i, j)`.
    pub ay: Vec<C64>,
    /// Medium of every cell: 0 fluid, `k + 1` particle `k`.
    pub medium: Vec<u32>,
    /// Medium of every grid corner `(i, j)` at `(x_face(i), y_face(j))`, index `j (nx+1) + i`.
    corner_medium: Vec<u32>,
    /// Non-symmetric tangential corrections (empty for the ghost-fluid scheme).
    pub corrections: Vec<LinkCorrection>,
    /// `(cell, weight)` entries of the corrections.
    pub corr_entries: Vec<(u32, C64)>,
    /// Permittivity of each medium (fluid first), nondimensional.
    permittivity: Vec<C64>,
    /// Scheme and wall types of the last assembly (`None` before the first one).
    assembled: Option<(Scheme, bool, bool)>,
    /// [`particle_region`] of the last assembly: outside it the operator is particle-free.
    region: Option<CellRegion>,
}

impl Discretisation {
    /// Empty operator for `grid`, workspaces allocated.
    pub fn new(grid: Grid) -> Self {
        let (nx, ny) = (grid.nx, grid.ny);
        Discretisation {
            grid,
            ax: vec![C64::new(0.0, 0.0); (nx + 1) * ny],
            ay: vec![C64::new(0.0, 0.0); nx * (ny + 1)],
            medium: vec![0; nx * ny],
            corner_medium: vec![0; (nx + 1) * (ny + 1)],
            corrections: Vec::with_capacity(64 * (nx + ny)),
            corr_entries: Vec::with_capacity(64 * 9 * (nx + ny)),
            permittivity: Vec::with_capacity(16),
            assembled: None,
            region: None,
        }
    }

    /// Forgets the last assembly: the next one rebuilds every face.
    pub fn invalidate(&mut self) {
        self.assembled = None;
    }

    /// Permittivity of the medium of cell `c`.
    #[inline]
    pub fn cell_permittivity(&self, c: usize) -> C64 {
        self.permittivity[self.medium[c] as usize]
    }

    /// Builds the operator for `particles` with permittivity ratios `ratios` (fluid = 1).
    /// `wall_x`/`wall_y`: whether the walls `x = +-W/2` / `y = +-H/2` are Dirichlet (coefficient
    /// `2 eps` of the half cell, eq. E5) or insulating (0).
    ///
    /// Returns the cells whose faces may have changed since the last assembly (`None`: none).
    /// Only the faces touching the union of the old and new particle regions are recomputed (the
    /// whole grid on the first call or when the scheme or wall types change); everything outside
    /// is the particle-free operator either way, and the faces are visited in the same order as
    /// a full pass, so the result (corrections included) is bit-identical to a full rebuild.
    pub fn assemble(
        &mut self,
        particles: &[Circle],
        ratios: &[C64],
        scheme: Scheme,
        dirichlet_x: bool,
        dirichlet_y: bool,
    ) -> Option<CellRegion> {
        let g = self.grid;
        let (nx, ny) = (g.nx, g.ny);
        self.permittivity.clear();
        self.permittivity.push(C64::new(1.0, 0.0));
        self.permittivity.extend_from_slice(ratios);
        let config = (scheme, dirichlet_x, dirichlet_y);
        let new_region = particle_region(&g, particles);
        let region = if self.assembled == Some(config) {
            CellRegion::union(self.region, new_region)
        } else {
            Some(CellRegion::all(nx, ny))
        };
        self.assembled = Some(config);
        self.region = new_region;
        self.corrections.clear();
        self.corr_entries.clear();
        let u = region?;
        // Media: reset the region, then rasterise each particle over its bounding box (cell
        // centres strictly inside).
        for j in u.j0..=u.j1 {
            self.medium[j * nx + u.i0..=j * nx + u.i1].fill(0);
        }
        for (k, c) in particles.iter().enumerate() {
            let (i0, j0) = g.cell_of(c.center - Vector2::new(c.radius, c.radius));
            let (i1, j1) = g.cell_of(c.center + Vector2::new(c.radius, c.radius));
            for j in j0..=j1 {
                for i in i0..=i1 {
                    if c.contains(g.cell_center(i, j)) {
                        self.medium[g.index(i, j)] = k as u32 + 1;
                    }
                }
            }
        }
        for j in u.j0..=u.j1 + 1 {
            self.corner_medium[j * (nx + 1) + u.i0..=j * (nx + 1) + u.i1 + 1].fill(0);
        }
        for (k, c) in particles.iter().enumerate() {
            let (i0, j0) = g.cell_of(c.center - Vector2::new(c.radius, c.radius));
            let (i1, j1) = g.cell_of(c.center + Vector2::new(c.radius, c.radius));
            for j in j0..=(j1 + 1).min(ny) {
                for i in i0..=(i1 + 1).min(nx) {
                    if c.contains(Vector2::new(g.x_face(i), g.y_face(j))) {
                        self.corner_medium[j * (nx + 1) + i] = k as u32 + 1;
                    }
                }
            }
        }
        // Vertical faces touching the region.
        for j in u.j0..=u.j1 {
            for i in u.i0..=u.i1 + 1 {
                let f = j * (nx + 1) + i;
                self.ax[f] = if i == 0 || i == nx {
                    let c = g.index(if i == 0 { 0 } else { nx - 1 }, j);
                    if dirichlet_x {
                        2.0 * self.cell_permittivity(c)
                    } else {
                        C64::new(0.0, 0.0)
                    }
                } else {
                    let (p, q) = (g.index(i - 1, j), g.index(i, j));
                    self.link(
                        particles,
                        p,
                        q,
                        (i - 1, j),
                        (i, j),
                        ((i, j), (i, j + 1)),
                        scheme,
                    )
                };
            }
        }
        // Horizontal faces touching the region.
        for j in u.j0..=u.j1 + 1 {
            for i in u.i0..=u.i1 {
                let f = j * nx + i;
                self.ay[f] = if j == 0 || j == ny {
                    let c = g.index(i, if j == 0 { 0 } else { ny - 1 });
                    if dirichlet_y {
                        2.0 * self.cell_permittivity(c)
                    } else {
                        C64::new(0.0, 0.0)
                    }
                } else {
                    let (p, q) = (g.index(i, j - 1), g.index(i, j));
                    self.link(
                        particles,
                        p,
                        q,
                        (i, j - 1),
                        (i, j),
                        ((i, j), (i + 1, j)),
                        scheme,
                    )
                };
            }
        }
        region
    }

    /// Face coefficient of the link `p -> q` (eq. E3), pushing its tangential correction (eq. E4).
    /// `corner_a`, `corner_b`: the two grid corners bounding the face between the cells.
    #[allow(clippy::too_many_arguments)]
    fn link(
        &mut self,
        particles: &[Circle],
        p: usize,
        q: usize,
        ip: (usize, usize),
        iq: (usize, usize),
        corners: ((usize, usize), (usize, usize)),
        scheme: Scheme,
    ) -> C64 {
        let (mp, mq) = (self.medium[p], self.medium[q]);
        let (ep, eq) = (
            self.permittivity[mp as usize],
            self.permittivity[mq as usize],
        );
        let g = self.grid;
        let (ca, cb) = corners;
        let (ma, mb) = (
            self.corner_medium[ca.1 * (g.nx + 1) + ca.0],
            self.corner_medium[cb.1 * (g.nx + 1) + cb.0],
        );
        if mp == mq && (scheme == Scheme::GhostFluid || (ma == mp && mb == mp)) {
            return ep;
        }
        let (xp, xq) = (g.cell_center(ip.0, ip.1), g.cell_center(iq.0, iq.1));
        let one = C64::new(1.0, 0.0);
        let mut crossing = None;
        let beta = if mp == mq {
            ep
        } else {
            // Crossing fractions from P: leaving P's particle, entering Q's particle.
            let t_exit = if mp > 0 {
                particles[mp as usize - 1]
                    .segment_crossing(xp, xq)
                    .unwrap_or(0.5)
            } else {
                0.0
            };
            let t_enter = if mq > 0 {
                particles[mq as usize - 1]
                    .segment_crossing(xp, xq)
                    .unwrap_or(0.5)
                    .max(t_exit)
            } else {
                1.0
            };
            let resistance = if mp > 0 && mq > 0 {
                t_exit / ep + (t_enter - t_exit) * one + (1.0 - t_enter) / eq
            } else if mp > 0 {
                crossing = Some((xp + t_exit * (xq - xp), mp));
                t_exit / ep + (1.0 - t_exit) * one
            } else {
                crossing = Some((xp + t_enter * (xq - xp), mq));
                t_enter * one + (1.0 - t_enter) / eq
            };
            one / resistance
        };
        if scheme == Scheme::GhostFluid || (mp > 0 && mq > 0 && mp != mq) {
            return beta;
        }
        // Face-averaged permittivity (eq. E4): fractions of the face in each medium.
        let (xa, xb) = (
            Vector2::new(g.x_face(ca.0), g.y_face(ca.1)),
            Vector2::new(g.x_face(cb.0), g.y_face(cb.1)),
        );
        let face_mean = if ma == mb {
            self.permittivity[ma as usize]
        } else {
            let k = ma.max(mb);
            let circle = &particles[k as usize - 1];
            let t = circle.segment_crossing(xa, xb).unwrap_or(0.5);
            // Fraction of the face on corner a's side.
            let (ea, eb) = (
                self.permittivity[ma as usize],
                self.permittivity[mb as usize],
            );
            crossing = Some((xa + t * (xb - xa), k));
            t * ea + (1.0 - t) * eb
        };
        let scale = g.h * (face_mean - beta);
        if scale.norm() <= 1e-12 * beta.norm() {
            return beta;
        }
        let Some((point, k)) = crossing else {
            return beta;
        };
        let circle = &particles[k as usize - 1];
        let n = circle.normal(point);
        let e = (xq - xp) / g.h;
        let tangential = e - e.dot(&n) * n;
        // The tangential derivative is continuous; take it from the medium of larger |eps~|
        // (whose error the factor eps_face - beta multiplies), at the nearest cell of that medium.
        let medium = if self.permittivity[k as usize].norm() >= 1.0 {
            k
        } else {
            0
        };
        // Candidate cells: the 4x3 (or 3x4) block around the link. Every face crossing lies on
        // the perpendicular bisector of the link, so equidistant candidates come in mirror pairs:
        // they share the correction equally, which keeps the scheme mirror-symmetric.
        let (i0, i1) = (
            ip.0.min(iq.0).saturating_sub(1),
            (ip.0.max(iq.0) + 1).min(g.nx - 1),
        );
        let (j0, j1) = (
            ip.1.min(iq.1).saturating_sub(1),
            (ip.1.max(iq.1) + 1).min(g.ny - 1),
        );
        let mut nearest = f64::INFINITY;
        for j in j0..=j1 {
            for i in i0..=i1 {
                if self.medium[g.index(i, j)] == medium {
                    nearest = nearest.min((g.cell_center(i, j) - point).norm_squared());
                }
            }
        }
        if nearest.is_finite() {
            let tie = nearest * (1.0 + 1e-9) + 1e-300;
            let mut ties = [(0usize, 0usize); 4];
            let mut count = 0;
            for j in j0..=j1 {
                for i in i0..=i1 {
                    if self.medium[g.index(i, j)] == medium
                        && (g.cell_center(i, j) - point).norm_squared() <= tie
                        && count < ties.len()
                    {
                        ties[count] = (i, j);
                        count += 1;
                    }
                }
            }
            let share = scale / count as f64;
            for &cell in &ties[..count] {
                self.push_correction(
                    p,
                    q,
                    g.index(cell.0, cell.1),
                    cell,
                    medium,
                    tangential,
                    share,
                );
            }
        }
        beta
    }

    /// Least-squares gradient at `cell` over same-medium cells of its 3x3 block; pushes
    /// `c = scale * tangential . grad(phi)` as a correction of link `p -> q`.
    #[allow(clippy::too_many_arguments)]
    fn push_correction(
        &mut self,
        p: usize,
        q: usize,
        cell: usize,
        index: (usize, usize),
        medium: u32,
        tangential: Vector2<f64>,
        scale: C64,
    ) {
        let g = self.grid;
        let (i, j) = (index.0 as i64, index.1 as i64);
        // Normal matrix G = sum d d^T of offsets in cell units.
        let mut m = [[0.0f64; 2]; 2];
        let mut count = 0;
        for dj in -1i64..=1 {
            for di in -1i64..=1 {
                if di == 0 && dj == 0 {
                    continue;
                }
                let (ii, jj) = (i + di, j + dj);
                if ii < 0 || jj < 0 || ii >= g.nx as i64 || jj >= g.ny as i64 {
                    continue;
                }
                if self.medium[g.index(ii as usize, jj as usize)] != medium {
                    continue;
                }
                let (dx, dy) = (di as f64, dj as f64);
                m[0][0] += dx * dx;
                m[0][1] += dx * dy;
                m[1][1] += dy * dy;
                count += 1;
            }
        }
        let det = m[0][0] * m[1][1] - m[0][1] * m[0][1];
        if count < 2 || det < 0.5 {
            return;
        }
        // w_k = tangential . G^{-1} d_k / h (offsets in cells -> gradient per unit length).
        let inv = [
            [m[1][1] / det, -m[0][1] / det],
            [-m[0][1] / det, m[0][0] / det],
        ];
        let ta = [
            tangential.x * inv[0][0] + tangential.y * inv[1][0],
            tangential.x * inv[0][1] + tangential.y * inv[1][1],
        ];
        let start = self.corr_entries.len() as u32;
        let mut centre_weight = 0.0;
        for dj in -1i64..=1 {
            for di in -1i64..=1 {
                if di == 0 && dj == 0 {
                    continue;
                }
                let (ii, jj) = (i + di, j + dj);
                if ii < 0 || jj < 0 || ii >= g.nx as i64 || jj >= g.ny as i64 {
                    continue;
                }
                let k = g.index(ii as usize, jj as usize);
                if self.medium[k] != medium {
                    continue;
                }
                let w = (ta[0] * di as f64 + ta[1] * dj as f64) / g.h;
                centre_weight -= w;
                self.corr_entries.push((k as u32, scale * w));
            }
        }
        self.corr_entries.push((cell as u32, scale * centre_weight));
        let len = self.corr_entries.len() as u32 - start;
        self.corrections.push(LinkCorrection {
            p: p as u32,
            q: q as u32,
            start,
            len,
        });
    }

    /// `y = A x` (5-point part and corrections).
    pub fn apply(&self, x: &[C64], y: &mut [C64]) {
        apply_five_point(self.grid.nx, self.grid.ny, &self.ax, &self.ay, x, y);
        self.apply_corrections(x, y);
    }

    /// The value `sum_k weight_k x_k` of the correction `c` for the vector `x`.
    #[inline]
    pub fn correction_value(&self, c: &LinkCorrection, x: &[C64]) -> C64 {
        let mut v = C64::new(0.0, 0.0);
        for &(k, w) in &self.corr_entries[c.start as usize..(c.start + c.len) as usize] {
            v += w * x[k as usize];
        }
        v
    }

    /// Adds the non-symmetric corrections of `x` to `y` (`y += C x`, the corrections' part of
    /// `A x`).
    pub fn apply_corrections(&self, x: &[C64], y: &mut [C64]) {
        for c in &self.corrections {
            let v = self.correction_value(c, x);
            y[c.p as usize] -= v;
            y[c.q as usize] += v;
        }
    }

    /// `y -= C x` (see [`apply_corrections`](Self::apply_corrections)).
    pub fn subtract_corrections(&self, x: &[C64], y: &mut [C64]) {
        for c in &self.corrections {
            let v = self.correction_value(c, x);
            y[c.p as usize] += v;
            y[c.q as usize] -= v;
        }
    }
}

/// `y = A5 x` for the 5-point operator with face coefficients `ax`, `ay` (wall faces included):
/// `y_P = sum_faces a (x_P - x_Q)`, with `x_Q = 0` beyond a wall.
pub fn apply_five_point(nx: usize, ny: usize, ax: &[C64], ay: &[C64], x: &[C64], y: &mut [C64]) {
    for j in 0..ny {
        let row = j * nx;
        let fxr = j * (nx + 1);
        for i in 0..nx {
            let c = row + i;
            let (aw, ae) = (ax[fxr + i], ax[fxr + i + 1]);
            let (as_, an) = (ay[c], ay[c + nx]);
            let xc = x[c];
            let mut v = (aw + ae + as_ + an) * xc;
            if i > 0 {
                v -= aw * x[c - 1];
            }
            if i + 1 < nx {
                v -= ae * x[c + 1];
            }
            if j > 0 {
                v -= as_ * x[c - nx];
            }
            if j + 1 < ny {
                v -= an * x[c + nx];
            }
            y[c] = v;
        }
    }
}
