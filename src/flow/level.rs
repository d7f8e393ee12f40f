//! One level of the multigrid hierarchy: the immersed-boundary classification of the MAC unknowns
//! on that level's grid, the scaled Stokes operator, the Vanka box smoother and the transfers to
//! the next coarser level.
//!
//! Unknown vector layout on every level: `[u | v | q]` with `u` on the `(nx+1) x ny` vertical
//! faces (index `j (nx+1) + i`), `v` on the `nx x (ny+1)` horizontal faces (index `j nx + i`) and
//! the scaled pressure `q = p h / mu` at cell centres (index `j nx + i`); see `docs/flow.md`.
//!
//! Scaled equations (multiplied by `h^2 / mu` and `h` respectively, so that every coefficient is
//! O(1) on every level):
//! * free velocity node `P`: `sum_{fluid nb} u_nb - d_P u_P - (q_E - q_W) = -sum_{cut} U_b / theta`
//!   with `d_P = (number of fluid neighbours) + sum_{cut links} 1/theta`          (eq. F1)
//! * active cell `c`: `u_e - u_w + v_n - v_s = -(fluxes of the fixed faces)`     (eq. F2)
//! * fixed node or inactive cell: identity row, value 0 (the data live in the right-hand side).

use crate::geometry::Circle;
use crate::grid::Grid;
use nalgebra::Vector2;

/// Bit flags of a velocity node.
pub(crate) const FREE: u8 = 1;
pub(crate) const NB_E: u8 = 2;
pub(crate) const NB_W: u8 = 4;
pub(crate) const NB_N: u8 = 8;
pub(crate) const NB_S: u8 = 16;

/// Smallest crossing fraction used in a cut link: a surface closer than `THETA_MIN h` to a node is
/// treated as `THETA_MIN h` away (a shift of at most 1e-3 h), which bounds `1/theta`.
pub(crate) const THETA_MIN: f64 = 1e-3;

/// An immersed boundary as seen by the classification: a circle that is solid inside (a particle)
/// or solid outside (a fixed container).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Body {
    pub circle: Circle,
    pub solid_inside: bool,
}

impl Body {
    #[inline]
    pub fn is_solid(&self, p: Vector2<f64>) -> bool {
        self.circle.contains(p) == self.solid_inside
    }
}

/// Owner of a node: `FREE_OWNER` for fluid, `WALL` for a box wall, otherwise a body index.
pub(crate) const FREE_OWNER: u32 = u32::MAX;
pub(crate) const WALL: u32 = u32::MAX - 1;

/// A link from a free velocity node to a node inside a body, cut by the body's surface.
#[derive(Debug, Clone, Copy)]
pub(crate) struct CutLink {
    /// Index of the free node in the level vector.
    pub row: usize,
    /// Velocity component of the node: 0 = u, 1 = v.
    pub comp: u8,
    /// `1 / theta`, `theta h` the distance from the node to the exact crossing point.
    pub inv_theta: f64,
    /// The exact crossing point on the surface.
    pub point: Vector2<f64>,
    /// Body index.
    pub owner: u32,
}

/// A fixed (inside-a-body) face of an active cell: its rigid velocity enters that cell's
/// continuity equation as data.
#[derive(Debug, Clone, Copy)]
pub(crate) struct SolidFace {
    /// Index of the cell's `q` in the level vector.
    pub cell: usize,
    /// +1 for the east / north face of the cell, -1 for the west / south face.
    pub sign: f64,
    /// 0 = u face, 1 = v face.
    pub comp: u8,
    /// Face position.
    pub point: Vector2<f64>,
    /// Body index.
    pub owner: u32,
}

pub(crate) struct Level {
    pub grid: Grid,
    pub nx: usize,
    pub ny: usize,
    pub nu: usize,
    pub nv: usize,
    pub n: usize,
    pub flags: Vec<u8>,
    pub diag: Vec<f64>,
    pub active: Vec<bool>,
    /// Owner of every velocity node (`u` then `v`).
    pub owner: Vec<u32>,
    pub x: Vec<f64>,
    pub b: Vec<f64>,
    pub r: Vec<f64>,
    pub cut_links: Vec<CutLink>,
    pub solid_faces: Vec<SolidFace>,
    /// The distinct factor sets of the local Vanka systems (most cells, away from the bodies and
    /// walls, share one), `VANKA_STRIDE` entries each; at most one per cell, preallocated.
    pub vanka: Vec<[f64; VANKA_STRIDE]>,
    /// Index into `vanka` of every cell's factors (a 4-byte index instead of 88 bytes of factors
    /// per cell: the sweeps stream a quarter of the memory).
    pub vanka_index: Vec<u32>,
    /// Cells whose four faces are free with all four neighbours free and the diagonal 4 (the
    /// interior of the fluid): their rows and factors are the same for all, so the sweeps take a
    /// path without flags, diagonals or factor look-ups for them.
    pub regular: Vec<bool>,
    /// The factor set of every regular cell.
    pub regular_factors: [f64; VANKA_STRIDE],
    /// Connected component (through free faces) of every active cell; `u32::MAX` if inactive.
    pub component: Vec<u32>,
    /// Number of active cells of each component.
    pub component_size: Vec<usize>,
    /// Per-component accumulator (sums of a cell field).
    pub component_sum: Vec<f64>,
    /// Breadth-first-search queue of the component labelling.
    queue: Vec<usize>,
}

impl Level {
    pub fn new(grid: Grid, finest: bool) -> Self {
        let (nx, ny) = (grid.nx, grid.ny);
        let nu = (nx + 1) * ny;
        let nv = nx * (ny + 1);
        let n = nu + nv + nx * ny;
        let perimeter_guess = 64 * (nx + ny);
        Level {
            grid,
            nx,
            ny,
            nu,
            nv,
            n,
            flags: vec![0; nu + nv],
            diag: vec![0.0; nu + nv],
            active: vec![false; nx * ny],
            owner: vec![FREE_OWNER; nu + nv],
            x: vec![0.0; n],
            b: vec![0.0; n],
            r: vec![0.0; n],
            cut_links: Vec::with_capacity(if finest { perimeter_guess } else { 0 }),
            solid_faces: Vec::with_capacity(if finest { perimeter_guess } else { 0 }),
            vanka: Vec::with_capacity(nx * ny + 1),
            vanka_index: vec![0; nx * ny],
            regular: vec![false; nx * ny],
            regular_factors: [0.0; VANKA_STRIDE],
            component: vec![u32::MAX; nx * ny],
            // Every component holds at least one cell: with room for one per cell, labelling
            // never allocates, however many pockets sub-cell gaps cut off (16 bytes per cell;
            // the solver holds about 27 vectors of 8-byte unknowns, three per cell).
            component_size: Vec::with_capacity(nx * ny),
            component_sum: Vec::with_capacity(nx * ny),
            queue: Vec::with_capacity(nx * ny),
        }
    }

    #[inline]
    pub fn oq(&self) -> usize {
        self.nu + self.nv
    }

    #[inline]
    fn u_pos(&self, i: usize, j: usize) -> Vector2<f64> {
        Vector2::new(self.grid.x_face(i), self.grid.y_center(j))
    }

    #[inline]
    fn v_pos(&self, i: usize, j: usize) -> Vector2<f64> {
        Vector2::new(self.grid.x_center(i), self.grid.y_face(j))
    }

    /// Position of velocity node `k` (`k < nu`: u node, else v node).
    pub fn node_pos(&self, k: usize) -> Vector2<f64> {
        if k < self.nu {
            let w = self.nx + 1;
            self.u_pos(k % w, k / w)
        } else {
            let k = k - self.nu;
            self.v_pos(k % self.nx, k / self.nx)
        }
    }

    /// Classifies every unknown for the given bodies (eq. F1/F2): free or fixed velocity nodes,
    /// diagonal coefficients with the cut links' `1/theta`, active cells; on the finest level also
    /// the owner of every node, the cut links and the solid faces of active cells.
    ///
    /// `components`: also label the connected components of the active cells (needed where a
    /// right-hand side is projected compatible, the finest and the coarsest level).
    pub fn classify(&mut self, bodies: &[Body], finest: bool, components: bool) {
        let (nx, ny) = (self.nx, self.ny);
        let solid_owner = |p: Vector2<f64>| -> u32 {
            for (k, b) in bodies.iter().enumerate() {
                if b.is_solid(p) {
                    return k as u32;
                }
            }
            FREE_OWNER
        };
        // Pass 1: which nodes are fixed, and by whom.
        let mut owner_of = std::mem::take(&mut self.owner);
        for j in 0..ny {
            for i in 0..=nx {
                let k = j * (nx + 1) + i;
                let o = if i == 0 || i == nx {
                    WALL
                } else {
                    solid_owner(self.u_pos(i, j))
                };
                owner_of[k] = o;
            }
        }
        for j in 0..=ny {
            for i in 0..nx {
                let k = self.nu + j * nx + i;
                let o = if j == 0 || j == ny {
                    WALL
                } else {
                    solid_owner(self.v_pos(i, j))
                };
                owner_of[k] = o;
            }
        }
        self.cut_links.clear();
        self.solid_faces.clear();
        // Pass 2: flags and diagonals of the free nodes (eq. F1). Row by row (no index
        // divisions), the node position only where a link is cut: the same values, in the same
        // order, as a loop over `k`.
        for (is_u, rows, cols, base) in [(true, ny, nx + 1, 0), (false, ny + 1, nx, self.nu)] {
            for j in 0..rows {
                for i in 0..cols {
                    let k = base + j * cols + i;
                    if owner_of[k] != FREE_OWNER {
                        self.flags[k] = 0;
                        self.diag[k] = 1.0;
                        continue;
                    }
                    // Neighbours along +x, -x, +y, -y: Some(index) or None beyond a tangential
                    // wall.
                    let nbs: [(u8, Option<usize>); 4] = [
                        (NB_E, (i + 1 < cols).then(|| k + 1)),
                        (NB_W, (i > 0).then(|| k - 1)),
                        (NB_N, (j + 1 < rows).then(|| k + cols)),
                        (NB_S, (j > 0).then(|| k - cols)),
                    ];
                    let mut flags = FREE;
                    let mut d = 0.0;
                    for (bit, nb) in nbs {
                        match nb {
                            // Beyond a tangential wall, which is half a cell away: theta = 1/2,
                            // U_b = 0.
                            None => d += 2.0,
                            Some(m) => match owner_of[m] {
                                FREE_OWNER => {
                                    flags |= bit;
                                    d += 1.0;
                                }
                                // A wall node itself: theta = 1, U_b = 0.
                                WALL => d += 1.0,
                                o => {
                                    let body = &bodies[o as usize];
                                    let p = self.node_pos(k);
                                    let q = self.node_pos(m);
                                    let theta = body
                                        .circle
                                        .segment_crossing(p, q)
                                        .unwrap_or(1.0)
                                        .max(THETA_MIN);
                                    d += 1.0 / theta;
                                    if finest {
                                        self.cut_links.push(CutLink {
                                            row: k,
                                            comp: if is_u { 0 } else { 1 },
                                            inv_theta: 1.0 / theta,
                                            point: p + theta * (q - p),
                                            owner: o,
                                        });
                                    }
                                }
                            },
                        }
                    }
                    self.flags[k] = flags;
                    self.diag[k] = d;
                }
            }
        }
        // Pass 3: active cells (at least one free face) and their fixed faces.
        let oq = self.oq();
        for j in 0..ny {
            for i in 0..nx {
                let faces = [
                    (j * (nx + 1) + i, -1.0, 0u8),
                    (j * (nx + 1) + i + 1, 1.0, 0u8),
                    (self.nu + j * nx + i, -1.0, 1u8),
                    (self.nu + (j + 1) * nx + i, 1.0, 1u8),
                ];
                let active = faces.iter().any(|f| self.flags[f.0] & FREE != 0);
                self.active[j * nx + i] = active;
                if active && finest {
                    for &(f, sign, comp) in &faces {
                        let o = owner_of[f];
                        if o != FREE_OWNER && o != WALL {
                            self.solid_faces.push(SolidFace {
                                cell: oq + j * nx + i,
                                sign,
                                comp,
                                point: self.node_pos(f),
                                owner: o,
                            });
                        }
                    }
                }
            }
        }
        // Pass 4 (finest level): an inactive cell whose fixed faces belong to different bodies
        // (two particles, or a particle and a wall, closer than a cell) has a nonzero rigid net
        // outflux; that volume change is handed to its active neighbours (the sub-grid gap
        // flow), so that mass is conserved. It enters as extra `SolidFace` terms of the
        // neighbours' continuity equations, hence consistently in the loads (eq. F4).
        if finest {
            for j in 0..ny {
                for i in 0..nx {
                    let c = j * nx + i;
                    if self.active[c] {
                        continue;
                    }
                    let faces = [
                        (j * (nx + 1) + i, -1.0, 0u8),
                        (j * (nx + 1) + i + 1, 1.0, 0u8),
                        (self.nu + j * nx + i, -1.0, 1u8),
                        (self.nu + (j + 1) * nx + i, 1.0, 1u8),
                    ];
                    let first = owner_of[faces[0].0];
                    if faces.iter().all(|f| owner_of[f.0] == first) {
                        continue;
                    }
                    let neighbours = [
                        (i > 0).then(|| c - 1),
                        (i + 1 < nx).then(|| c + 1),
                        (j > 0).then(|| c - nx),
                        (j + 1 < ny).then(|| c + nx),
                    ];
                    let count = neighbours
                        .iter()
                        .flatten()
                        .filter(|&&n| self.active[n])
                        .count();
                    if count == 0 {
                        continue;
                    }
                    let share = 1.0 / count as f64;
                    for &n in neighbours.iter().flatten() {
                        if !self.active[n] {
                            continue;
                        }
                        for &(f, sign, comp) in &faces {
                            let o = owner_of[f];
                            if o != WALL {
                                self.solid_faces.push(SolidFace {
                                    cell: oq + n,
                                    sign: sign * share,
                                    comp,
                                    point: self.node_pos(f),
                                    owner: o,
                                });
                            }
                        }
                    }
                }
            }
        }
        self.owner = owner_of;
        if components {
            self.label_components();
        }
        self.factor_vanka();
    }

    /// Labels the connected components of the active cells (neighbours through a free face). The
    /// continuity equations of a component have a compatibility condition (their sum is the
    /// component's net rigid inflow); a pocket of fluid cut off by particles closer than a cell
    /// has its own, which [`Level::project_compatible`] enforces.
    fn label_components(&mut self) {
        let (nx, ny, nu) = (self.nx, self.ny, self.nu);
        self.component.iter_mut().for_each(|v| *v = u32::MAX);
        self.component_size.clear();
        for start in 0..nx * ny {
            if !self.active[start] || self.component[start] != u32::MAX {
                continue;
            }
            let id = self.component_size.len() as u32;
            let mut size = 0;
            // The queue holds `(j << 32) | i` (no division per visited cell).
            self.queue.clear();
            self.queue.push(((start / nx) << 32) | (start % nx));
            self.component[start] = id;
            let mut head = 0;
            while head < self.queue.len() {
                let packed = self.queue[head];
                head += 1;
                size += 1;
                let (i, j) = (packed & 0xffff_ffff, packed >> 32);
                let c = j * nx + i;
                // (neighbour cell, the face between) for the four directions.
                let links = [
                    (i > 0).then(|| (c - 1, j * (nx + 1) + i, (j, i - 1))),
                    (i + 1 < nx).then(|| (c + 1, j * (nx + 1) + i + 1, (j, i + 1))),
                    (j > 0).then(|| (c - nx, nu + j * nx + i, (j - 1, i))),
                    (j + 1 < ny).then(|| (c + nx, nu + (j + 1) * nx + i, (j + 1, i))),
                ];
                for (n, face, (jn, in_)) in links.into_iter().flatten() {
                    if self.flags[face] & FREE != 0 && self.component[n] == u32::MAX {
                        self.component[n] = id;
                        self.queue.push((jn << 32) | in_);
                    }
                }
            }
            self.component_size.push(size);
        }
        self.component_sum.clear();
        self.component_sum.resize(self.component_size.len(), 0.0);
    }

    /// Stores in `component_sum` the mean of a cell field (offset `oq` in `v`) over each
    /// component of active cells.
    pub fn component_means(&mut self, v: &[f64]) {
        let oq = self.oq();
        self.component_sum.iter_mut().for_each(|s| *s = 0.0);
        for (c, &id) in self.component.iter().enumerate() {
            if id != u32::MAX {
                self.component_sum[id as usize] += v[oq + c];
            }
        }
        for (s, &n) in self.component_sum.iter_mut().zip(&self.component_size) {
            *s /= n as f64;
        }
    }

    /// Subtracts from a cell field (offset `oq` in `v`) its mean over each component of active
    /// cells: the projection that makes the continuity right-hand side compatible.
    pub fn project_compatible(&mut self, v: &mut [f64]) {
        let oq = self.oq();
        self.component_sum.iter_mut().for_each(|s| *s = 0.0);
        for (c, &id) in self.component.iter().enumerate() {
            if id != u32::MAX {
                self.component_sum[id as usize] += v[oq + c];
            }
        }
        for (c, &id) in self.component.iter().enumerate() {
            if id != u32::MAX {
                let id = id as usize;
                v[oq + c] -= self.component_sum[id] / self.component_size[id] as f64;
            }
        }
    }

    /// `y = A x` (eqs. F1, F2 and identity rows).
    pub fn apply(&self, x: &[f64], y: &mut [f64]) {
        let (nx, ny, nu) = (self.nx, self.ny, self.nu);
        let oq = self.oq();
        let w = nx + 1;
        for j in 0..ny {
            for i in 0..=nx {
                let k = j * w + i;
                y[k] = self.row_u(x, k, i, j);
            }
        }
        for j in 0..=ny {
            for i in 0..nx {
                let k = nu + j * nx + i;
                y[k] = self.row_v(x, k, i, j);
            }
        }
        for j in 0..ny {
            for i in 0..nx {
                let c = j * nx + i;
                y[oq + c] = if self.active[c] {
                    x[j * w + i + 1] - x[j * w + i] + x[nu + (j + 1) * nx + i] - x[nu + j * nx + i]
                } else {
                    x[oq + c]
                };
            }
        }
    }

    /// `||b - A x||^2` on this level's own vectors, over the free nodes and active cells (the
    /// other rows have zero residual: `x = b = 0` there), in one pass that stores nothing: the
    /// final convergence check of the multigrid iteration, where the next cycle's fused
    /// residual restriction (after a pre-smoothing) would cost five times as much.
    pub fn residual_norm2(&self) -> f64 {
        let (nx, ny, nu) = (self.nx, self.ny, self.nu);
        let oq = self.oq();
        let w = nx + 1;
        let (x, b) = (&self.x, &self.b);
        let (mut su, mut sv, mut sc) = (0.0, 0.0, 0.0);
        for j in 0..ny {
            for i in 0..=nx {
                let k = j * w + i;
                if self.flags[k] & FREE != 0 {
                    let r = b[k] - self.row_u(x, k, i, j);
                    su += r * r;
                }
            }
        }
        for j in 0..=ny {
            for i in 0..nx {
                let k = nu + j * nx + i;
                if self.flags[k] & FREE != 0 {
                    let r = b[k] - self.row_v(x, k, i, j);
                    sv += r * r;
                }
            }
        }
        for j in 0..ny {
            for i in 0..nx {
                let c = j * nx + i;
                if self.active[c] {
                    let ax = x[j * w + i + 1] - x[j * w + i] + x[nu + (j + 1) * nx + i]
                        - x[nu + j * nx + i];
                    let r = b[oq + c] - ax;
                    sc += r * r;
                }
            }
        }
        (su + sv) + sc
    }

    #[inline(always)]
    fn row_u(&self, x: &[f64], k: usize, i: usize, j: usize) -> f64 {
        let f = self.flags[k];
        if f & FREE == 0 {
            return x[k];
        }
        let w = self.nx + 1;
        let mut s = -self.diag[k] * x[k];
        if f & NB_E != 0 {
            s += x[k + 1];
        }
        if f & NB_W != 0 {
            s += x[k - 1];
        }
        if f & NB_N != 0 {
            s += x[k + w];
        }
        if f & NB_S != 0 {
            s += x[k - w];
        }
        let c = self.oq() + j * self.nx + i;
        s - (x[c] - x[c - 1])
    }

    #[inline(always)]
    fn row_v(&self, x: &[f64], k: usize, i: usize, j: usize) -> f64 {
        let f = self.flags[k];
        if f & FREE == 0 {
            return x[k];
        }
        let nx = self.nx;
        let mut s = -self.diag[k] * x[k];
        if f & NB_E != 0 {
            s += x[k + 1];
        }
        if f & NB_W != 0 {
            s += x[k - 1];
        }
        if f & NB_N != 0 {
            s += x[k + nx];
        }
        if f & NB_S != 0 {
            s += x[k - nx];
        }
        let c = self.oq() + j * nx + i;
        s - (x[c] - x[c - nx])
    }

    /// `r = b - A x` on this level's own vectors; returns nothing.
    /// (The unfused reference of [`residual_restrict`], for the tests.)
    #[cfg(test)]
    pub fn residual(&mut self) {
        // The rows of `apply`, subtracted from `b` in the same pass (one pass over `r` instead
        // of two).
        let (nx, ny, nu) = (self.nx, self.ny, self.nu);
        let oq = self.oq();
        let w = nx + 1;
        let mut r = std::mem::take(&mut self.r);
        let (x, b) = (&self.x, &self.b);
        for j in 0..ny {
            for i in 0..=nx {
                let k = j * w + i;
                r[k] = b[k] - self.row_u(x, k, i, j);
            }
        }
        for j in 0..=ny {
            for i in 0..nx {
                let k = nu + j * nx + i;
                r[k] = b[k] - self.row_v(x, k, i, j);
            }
        }
        for j in 0..ny {
            for i in 0..nx {
                let c = j * nx + i;
                let ax = if self.active[c] {
                    x[j * w + i + 1] - x[j * w + i] + x[nu + (j + 1) * nx + i] - x[nu + j * nx + i]
                } else {
                    x[oq + c]
                };
                r[oq + c] = b[oq + c] - ax;
            }
        }
        self.r = r;
    }

    /// Precomputes, for every active cell, the pieces of the exact solution of its local Vanka
    /// system (eq. F3 of `docs/flow.md`): the inverses of the 2x2 velocity blocks
    /// `[[-d_w, c], [c, -d_e]]` (u) and `[[-d_s, c], [c, -d_n]]` (v), `A^-1 g` for the pressure
    /// column `g = (-1, +1)` on the free faces, and `1/S`, `S = g^T A^-1 g`. A fixed face gets an
    /// identity row and `g = 0`, so its correction vanishes.
    pub fn factor_vanka(&mut self) {
        let (nx, ny, nu) = (self.nx, self.ny, self.nu);
        let w = nx + 1;
        // Entry 0: the zero factors of inactive cells (never read by a sweep).
        self.vanka.clear();
        self.vanka.push([0.0; VANKA_STRIDE]);
        let mut have_regular = false;
        for j in 0..ny {
            for i in 0..nx {
                let c = j * nx + i;
                if !self.active[c] {
                    self.vanka_index[c] = 0;
                    self.regular[c] = false;
                    continue;
                }
                let mut out = [0.0; VANKA_STRIDE];
                let kw = j * w + i;
                let ke = kw + 1;
                let ks = nu + j * nx + i;
                let kn = ks + nx;
                let free = |k: usize| self.flags[k] & FREE != 0;
                let block = |k0: usize, k1: usize, bit: u8| {
                    let (f0, f1) = (free(k0), free(k1));
                    let a0 = if f0 { -self.diag[k0] } else { 1.0 };
                    let a1 = if f1 { -self.diag[k1] } else { 1.0 };
                    let cc = if f0 && f1 && self.flags[k0] & bit != 0 {
                        1.0
                    } else {
                        0.0
                    };
                    let det = a0 * a1 - cc * cc;
                    // inverse [[a1, -c], [-c, a0]] / det; g = (-1, +1) on free faces
                    let (i00, i01, i11) = (a1 / det, -cc / det, a0 / det);
                    let (g0, g1) = (if f0 { -1.0 } else { 0.0 }, if f1 { 1.0 } else { 0.0 });
                    let (z0, z1) = (i00 * g0 + i01 * g1, i01 * g0 + i11 * g1);
                    ([i00, i01, i11], [z0, z1], g0 * z0 + g1 * z1)
                };
                let all = FREE | NB_E | NB_W | NB_N | NB_S;
                self.regular[c] = [kw, ke, ks, kn]
                    .iter()
                    .all(|&k| self.flags[k] == all && self.diag[k] == 4.0);
                if self.regular[c] && have_regular {
                    // Every regular cell has the same rows, hence the same factors.
                    out = self.regular_factors;
                } else {
                    let (iu, zu, su) = block(kw, ke, NB_E);
                    let (iv, zv, sv) = block(ks, kn, NB_N);
                    let schur = su + sv;
                    out[0..3].copy_from_slice(&iu);
                    out[3..6].copy_from_slice(&iv);
                    out[6..8].copy_from_slice(&zu);
                    out[8..10].copy_from_slice(&zv);
                    out[10] = if schur != 0.0 { 1.0 / schur } else { 0.0 };
                    if self.regular[c] {
                        self.regular_factors = out;
                        have_regular = true;
                    }
                }
                // Share bit-identical factor sets with the last stored one or the cell below
                // (runs of regular cells; the same values as storing them per cell).
                let last = self.vanka.len() - 1;
                let below = if j > 0 {
                    self.vanka_index[c - nx] as usize
                } else {
                    0
                };
                self.vanka_index[c] = if self.vanka[last] == out {
                    last as u32
                } else if self.vanka[below] == out {
                    below as u32
                } else {
                    self.vanka.push(out);
                    last as u32 + 1
                };
            }
        }
    }

    /// One multiplicative Vanka sweep (cells in lexicographic order, or reversed): for each active
    /// cell, the (at most) 5x5 system of its four faces and its pressure is solved exactly for the
    /// local residual (with the factors of [`Level::factor_vanka`]) and the correction added with
    /// relaxation `omega`.
    pub fn vanka_sweep(&mut self, reverse: bool, omega: f64) {
        // The solver relaxes with omega = 1: a copy of the sweep with the constant lets the
        // compiler drop the five multiplications by 1 (exact, so bit-identical) from the
        // dependency chain of the cell updates.
        if omega == 1.0 {
            self.vanka_sweep_with(reverse, 1.0);
        } else {
            self.vanka_sweep_with(reverse, omega);
        }
    }

    #[inline(always)]
    fn vanka_sweep_with(&mut self, reverse: bool, omega: f64) {
        let (nx, ny) = (self.nx, self.ny);
        // Wavefront over WAVE_ROWS rows at a time, each row WAVE_LAG cells behind the one before:
        // one cell's update depends on the previous cell's through five unknowns, a chain of
        // some 60 cycles of latency, and the cells of the wave are independent chains that the
        // processor overlaps. The result is bit-identical to the lexicographic order `c = 0..nx
        // ny` (or reversed): a cell reads and writes only unknowns of its own and of the
        // adjacent cells (at most one cell away along a row, one row across), so cell (b, j + 1)
        // commutes with every cell (a, j), a >= b + 2, that the lag lets it overtake.
        let mut j0 = 0;
        while j0 < ny {
            let rows = WAVE_ROWS.min(ny - j0);
            for t in 0..nx + WAVE_LAG * (rows - 1) {
                for r in 0..rows {
                    let Some(ii) = t.checked_sub(WAVE_LAG * r) else {
                        break;
                    };
                    if ii >= nx {
                        continue;
                    }
                    let jj = j0 + r;
                    if reverse {
                        self.vanka_cell(nx - 1 - ii, ny - 1 - jj, omega);
                    } else {
                        self.vanka_cell(ii, jj, omega);
                    }
                }
            }
            j0 += rows;
        }
    }

    /// The Vanka update of cell `(i, j)`.
    #[inline(always)]
    fn vanka_cell(&mut self, i: usize, j: usize, omega: f64) {
        let (nx, nu) = (self.nx, self.nu);
        let oq = self.oq();
        let w = nx + 1;
        let c = j * nx + i;
        if self.regular[c] {
            self.vanka_regular(c, i, j, omega);
            return;
        }
        if !self.active[c] {
            return;
        }
        let kw = j * w + i;
        let ke = kw + 1;
        let ks = nu + j * nx + i;
        let kn = ks + nx;
        let x = &self.x;
        // Fixed faces hold x = 0 and b = 0, so their residual is 0 without a test.
        let rw = self.b[kw] - self.row_u(x, kw, i, j);
        let re = self.b[ke] - self.row_u(x, ke, i + 1, j);
        let rs = self.b[ks] - self.row_v(x, ks, i, j);
        let rn = self.b[kn] - self.row_v(x, kn, i, j + 1);
        let rc = self.b[oq + c] - (x[ke] - x[kw] + x[kn] - x[ks]);
        let f = &self.vanka[self.vanka_index[c] as usize];
        let (zr0, zr1) = (f[0] * rw + f[1] * re, f[1] * rw + f[2] * re);
        let (zr2, zr3) = (f[3] * rs + f[4] * rn, f[4] * rs + f[5] * rn);
        // g^T A^-1 r: g = (-1, +1) on free faces (0 on fixed ones, whose z entries vanish).
        let gz = f[6] * rw + f[7] * re + f[8] * rs + f[9] * rn;
        let dq = (gz - rc) * f[10];
        let x = &mut self.x;
        x[kw] += omega * (zr0 - f[6] * dq);
        x[ke] += omega * (zr1 - f[7] * dq);
        x[ks] += omega * (zr2 - f[8] * dq);
        x[kn] += omega * (zr3 - f[9] * dq);
        x[oq + c] += omega * dq;
    }

    /// The plain lexicographic sweep (the reference order of [`Level::vanka_sweep`]).
    #[cfg(test)]
    pub fn vanka_sweep_lexicographic(&mut self, reverse: bool, omega: f64) {
        let (nx, ny) = (self.nx, self.ny);
        for jj in 0..ny {
            let j = if reverse { ny - 1 - jj } else { jj };
            for ii in 0..nx {
                let i = if reverse { nx - 1 - ii } else { ii };
                self.vanka_cell(i, j, omega);
            }
        }
    }
}

/// Rows of one wavefront of the Vanka sweep, and the lag (cells) between consecutive rows.
const WAVE_ROWS: usize = 2;
const WAVE_LAG: usize = 2;

impl Level {
    /// The Vanka update of a regular cell (see [`Level::regular`]): the same arithmetic, in the
    /// same order, as the general path of [`Level::vanka_sweep`] with all flags set, the
    /// diagonals 4 and the shared factors, so the results are bit-identical; it only skips the
    /// look-ups and branches.
    #[inline(always)]
    fn vanka_regular(&mut self, c: usize, i: usize, j: usize, omega: f64) {
        let (nx, nu) = (self.nx, self.nu);
        let oq = nu + self.nv;
        let w = nx + 1;
        let kw = j * w + i;
        let ke = kw + 1;
        let ks = nu + j * nx + i;
        let kn = ks + nx;
        let f = &self.regular_factors;
        let x = &self.x;
        let b = &self.b;
        let qc = oq + c;
        let (q, q_w, q_e, q_s, q_n) = (x[qc], x[qc - 1], x[qc + 1], x[qc - nx], x[qc + nx]);
        let (uw, ue, vs, vn) = (x[kw], x[ke], x[ks], x[kn]);
        let row_u = |k: usize, u: f64, east: f64, west: f64, qe: f64, qw: f64| {
            let mut s = -4.0 * u;
            s += east;
            s += west;
            s += x[k + w];
            s += x[k - w];
            s - (qe - qw)
        };
        let rw = b[kw] - row_u(kw, uw, ue, x[kw - 1], q, q_w);
        let re = b[ke] - row_u(ke, ue, x[ke + 1], uw, q_e, q);
        let rs = b[ks] - {
            let mut s = -4.0 * vs;
            s += x[ks + 1];
            s += x[ks - 1];
            s += vn;
            s += x[ks - nx];
            s - (q - q_s)
        };
        let rn = b[kn] - {
            let mut s = -4.0 * vn;
            s += x[kn + 1];
            s += x[kn - 1];
            s += x[kn + nx];
            s += vs;
            s - (q_n - q)
        };
        let rc = b[qc] - (ue - uw + vn - vs);
        let (zr0, zr1) = (f[0] * rw + f[1] * re, f[1] * rw + f[2] * re);
        let (zr2, zr3) = (f[3] * rs + f[4] * rn, f[4] * rs + f[5] * rn);
        let gz = f[6] * rw + f[7] * re + f[8] * rs + f[9] * rn;
        let dq = (gz - rc) * f[10];
        let (d0, d1, d2, d3) = (
            omega * (zr0 - f[6] * dq),
            omega * (zr1 - f[7] * dq),
            omega * (zr2 - f[8] * dq),
            omega * (zr3 - f[9] * dq),
        );
        let x = &mut self.x;
        x[kw] += d0;
        x[ke] += d1;
        x[ks] += d2;
        x[kn] += d3;
        x[qc] += omega * dq;
    }
}

/// Entries of one factor set of [`Level::factor_vanka`].
pub(crate) const VANKA_STRIDE: usize = 11;

/// Prolongation weights of a MAC velocity component along its staggered direction (where nodes
/// sit on cell centres): fine index `j` takes `(J, 3/4)` and `(J -+ 1, 1/4)`; beyond a wall the
/// ghost value is minus the first value (no-slip), which folds into weight 1/2.
#[inline]
fn centre_weights(j: usize, n_coarse: usize) -> [(usize, f64); 2] {
    let jc = j / 2;
    if j.is_multiple_of(2) {
        if jc == 0 {
            [(0, 0.5), (0, 0.0)]
        } else {
            [(jc, 0.75), (jc - 1, 0.25)]
        }
    } else if jc + 1 >= n_coarse {
        [(jc, 0.5), (jc, 0.0)]
    } else {
        [(jc, 0.75), (jc + 1, 0.25)]
    }
}

/// Prolongation weights along the direction where nodes sit on face lines: even fine lines
/// coincide with coarse lines, odd ones take the mean of their two coarse neighbours.
#[inline]
fn face_weights(i: usize) -> [(usize, f64); 2] {
    if i.is_multiple_of(2) {
        [(i / 2, 1.0), (i / 2, 0.0)]
    } else {
        [(i / 2, 0.5), (i / 2 + 1, 0.5)]
    }
}

/// Coarse right-hand side from the fine residual: `b_c = P^T r_f` for the velocities (the scaled
/// momentum residual is `h^2` times a density, so the transpose of the prolongation is the full
/// weighting average times 4), half the sum of the four fine continuity residuals for the cells
/// (the coarse cell's net outflux over `h_c`). Fixed coarse nodes and inactive cells get 0.
/// (The solver uses the fused [`residual_restrict`]; this is its reference, for the tests.)
#[cfg(test)]
pub(crate) fn restrict(fine: &Level, coarse: &mut Level) {
    coarse.b.iter_mut().for_each(|v| *v = 0.0);
    {
        let view = LevelView::of(fine);
        let cview = CoarseDims::of(coarse);
        let b = &mut coarse.b;
        view.for_each(cview, |kf, kc, w| b[kc] += w * fine.r[kf]);
    }
    let (foq, coq) = (fine.oq(), coarse.oq());
    for j in 0..fine.ny {
        for i in 0..fine.nx {
            let c = j * fine.nx + i;
            if fine.active[c] {
                coarse.b[coq + (j / 2) * coarse.nx + i / 2] += 0.5 * fine.r[foq + c];
            }
        }
    }
    for k in 0..coarse.nu + coarse.nv {
        if coarse.flags[k] & FREE == 0 {
            coarse.b[k] = 0.0;
        }
    }
    for c in 0..coarse.nx * coarse.ny {
        if !coarse.active[c] {
            coarse.b[coq + c] = 0.0;
        }
    }
}

/// [`Level::residual`] followed by [`restrict`], fused: the fine residual of each free node and
/// active cell is computed where the restriction needs it and never stored (no pass that writes
/// `r` and another that reads it back). The same arithmetic in the same order, so bit-identical.
/// Returns `||b - A x||^2` of the fine level (the fixed rows and inactive cells have zero
/// residual: `x = b = 0` there), for the stopping test of the multigrid iteration.
pub(crate) fn residual_restrict(fine: &Level, coarse: &mut Level) -> f64 {
    let (nx, ny, nu) = (fine.nx, fine.ny, fine.nu);
    let (cnx, cny, cnu) = (coarse.nx, coarse.ny, coarse.nu);
    let w = nx + 1;
    let (x, bf) = (&fine.x, &fine.b);
    let (foq, coq) = (fine.oq(), coarse.oq());
    let b = &mut coarse.b;
    b.iter_mut().for_each(|v| *v = 0.0);
    let (mut su, mut sv, mut sc) = (0.0, 0.0, 0.0);
    for j in 0..ny {
        let wy = centre_weights(j, cny);
        for i in 0..=nx {
            let k = j * w + i;
            if fine.flags[k] & FREE == 0 {
                continue;
            }
            let r = bf[k] - fine.row_u(x, k, i, j);
            su += r * r;
            for (ic, wxv) in face_weights(i) {
                for (jc, wyv) in wy {
                    let wgt = wxv * wyv;
                    if wgt != 0.0 {
                        b[jc * (cnx + 1) + ic] += wgt * r;
                    }
                }
            }
        }
    }
    for j in 0..=ny {
        let wy = face_weights(j);
        for i in 0..nx {
            let k = nu + j * nx + i;
            if fine.flags[k] & FREE == 0 {
                continue;
            }
            let r = bf[k] - fine.row_v(x, k, i, j);
            sv += r * r;
            for (ic, wxv) in centre_weights(i, cnx) {
                for (jc, wyv) in wy {
                    let wgt = wxv * wyv;
                    if wgt != 0.0 {
                        b[cnu + jc * cnx + ic] += wgt * r;
                    }
                }
            }
        }
    }
    for j in 0..ny {
        for i in 0..nx {
            let c = j * nx + i;
            if fine.active[c] {
                let ax =
                    x[j * w + i + 1] - x[j * w + i] + x[nu + (j + 1) * nx + i] - x[nu + j * nx + i];
                let r = bf[foq + c] - ax;
                sc += r * r;
                b[coq + (j / 2) * cnx + i / 2] += 0.5 * r;
            }
        }
    }
    for (v, &f) in b.iter_mut().zip(&coarse.flags) {
        if f & FREE == 0 {
            *v = 0.0;
        }
    }
    for (v, &active) in b[coq..].iter_mut().zip(&coarse.active) {
        if !active {
            *v = 0.0;
        }
    }
    (su + sv) + sc
}

/// `x_f += P x_c`: velocities by the bilinear MAC prolongation, the scaled pressure
/// `q = p h` piecewise constant times `h_f / h_c = 1/2`. Fixed fine nodes and inactive cells are
/// left untouched.
pub(crate) fn prolong_add(coarse: &Level, fine: &mut Level) {
    {
        let xf = &mut fine.x;
        let xc = &coarse.x;
        // Velocity prolongation (the borrow of `fine` for flags is separate from `xf`).
        let view = LevelView {
            nx: fine.nx,
            ny: fine.ny,
            nu: fine.nu,
            flags: &fine.flags,
        };
        view.for_each(CoarseDims::of(coarse), |kf, kc, w| xf[kf] += w * xc[kc]);
    }
    let (foq, coq) = (fine.oq(), coarse.oq());
    for j in 0..fine.ny {
        for i in 0..fine.nx {
            let c = j * fine.nx + i;
            if fine.active[c] {
                fine.x[foq + c] += 0.5 * coarse.x[coq + (j / 2) * coarse.nx + i / 2];
            }
        }
    }
}

/// The part of a fine level that the prolongation loop reads.
struct LevelView<'a> {
    nx: usize,
    ny: usize,
    nu: usize,
    flags: &'a [u8],
}

/// The sizes of a coarse level that the transfer loops need.
#[derive(Clone, Copy)]
struct CoarseDims {
    nx: usize,
    ny: usize,
    nu: usize,
}

impl CoarseDims {
    fn of(l: &Level) -> Self {
        CoarseDims {
            nx: l.nx,
            ny: l.ny,
            nu: l.nu,
        }
    }
}

impl<'a> LevelView<'a> {
    #[cfg(test)]
    fn of(l: &'a Level) -> Self {
        LevelView {
            nx: l.nx,
            ny: l.ny,
            nu: l.nu,
            flags: &l.flags,
        }
    }

    /// Visits every (fine node, coarse node, weight) of the velocity prolongation `P`.
    fn for_each(&self, coarse: CoarseDims, mut f: impl FnMut(usize, usize, f64)) {
        let (nx, ny) = (self.nx, self.ny);
        let (cnx, cny) = (coarse.nx, coarse.ny);
        for j in 0..ny {
            let wy = centre_weights(j, cny);
            for i in 0..=nx {
                let k = j * (nx + 1) + i;
                if self.flags[k] & FREE == 0 {
                    continue;
                }
                for (ic, wxv) in face_weights(i) {
                    for (jc, wyv) in wy {
                        let wgt = wxv * wyv;
                        if wgt != 0.0 {
                            f(k, jc * (cnx + 1) + ic, wgt);
                        }
                    }
                }
            }
        }
        for j in 0..=ny {
            let wy = face_weights(j);
            for i in 0..nx {
                let k = self.nu + j * nx + i;
                if self.flags[k] & FREE == 0 {
                    continue;
                }
                for (ic, wxv) in centre_weights(i, cnx) {
                    for (jc, wyv) in wy {
                        let wgt = wxv * wyv;
                        if wgt != 0.0 {
                            f(k, coarse.nu + jc * cnx + ic, wgt);
                        }
                    }
                }
            }
        }
    }
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::*;

    fn level_with_particle(nx: usize, ny: usize, finest: bool) -> Level {
        // A 6 x 4 box whatever the resolution.
        let grid = Grid::centered(nx, ny, 6.0, 4.0);
        let mut level = Level::new(grid, finest);
        let bodies = [Body {
            circle: Circle::new(Vector2::new(0.11, -0.07), 1.0),
            solid_inside: true,
        }];
        level.classify(&bodies, finest, true);
        level
    }

    /// A deterministic pseudo-random vector, zero on fixed nodes and inactive cells.
    fn field(level: &Level, seed: u64) -> Vec<f64> {
        let mut state = seed;
        let mut v: Vec<f64> = (0..level.n)
            .map(|_| {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
            })
            .collect();
        for k in 0..level.nu + level.nv {
            if level.flags[k] & FREE == 0 {
                v[k] = 0.0;
            }
        }
        let oq = level.oq();
        for c in 0..level.nx * level.ny {
            if !level.active[c] {
                v[oq + c] = 0.0;
            }
        }
        v
    }

    fn dot(a: &[f64], b: &[f64]) -> f64 {
        a.iter().zip(b).map(|(x, y)| x * y).sum()
    }

    #[test]
    fn operator_is_symmetric_on_the_free_unknowns() {
        // (F1)-(F2) are the optimality conditions of (F3): the saddle-point operator is
        // symmetric, which makes R symmetric.
        let level = level_with_particle(24, 16, true);
        assert!(!level.cut_links.is_empty() && !level.solid_faces.is_empty());
        let (x, y) = (field(&level, 1), field(&level, 2));
        let (mut ax, mut ay) = (vec![0.0; level.n], vec![0.0; level.n]);
        level.apply(&x, &mut ax);
        level.apply(&y, &mut ay);
        let (yax, xay) = (dot(&y, &ax), dot(&x, &ay));
        assert!(
            (yax - xay).abs() < 1e-12 * yax.abs().max(1.0),
            "{yax} {xay}"
        );
    }

    #[test]
    fn restriction_is_the_transpose_of_prolongation() {
        let mut fine = level_with_particle(24, 16, true);
        let mut coarse = level_with_particle(12, 8, false);
        // Same box: the coarse grid has twice the spacing.
        assert_eq!(coarse.grid.h, 2.0 * fine.grid.h);
        let r = field(&fine, 3);
        let xc = field(&coarse, 4);
        fine.r.copy_from_slice(&r);
        restrict(&fine, &mut coarse);
        let lhs = dot(&coarse.b, &xc);
        coarse.x.copy_from_slice(&xc);
        fine.x.iter_mut().for_each(|v| *v = 0.0);
        prolong_add(&coarse, &mut fine);
        let rhs = dot(&r, &fine.x);
        assert!(
            (lhs - rhs).abs() < 1e-12 * lhs.abs().max(1.0),
            "{lhs} {rhs}"
        );
    }

    #[test]
    fn fused_residual_restriction_is_bit_identical() {
        let mut fine = level_with_particle(24, 16, true);
        let mut coarse = level_with_particle(12, 8, false);
        fine.b = field(&fine, 9);
        fine.x = field(&fine, 10);
        fine.residual();
        restrict(&fine, &mut coarse);
        let reference = coarse.b.clone();
        coarse.b.iter_mut().for_each(|v| *v = 1.0);
        let r2 = residual_restrict(&fine, &mut coarse);
        // The returned squared residual norm (for the multigrid stopping test) is that of the
        // stored residual, and so is the one-pass check of `residual_norm2`.
        let reference_r2 = dot(&fine.r, &fine.r);
        assert!(
            (r2 - reference_r2).abs() <= 1e-12 * reference_r2,
            "{r2} {reference_r2}"
        );
        let checked = fine.residual_norm2();
        assert!((checked - reference_r2).abs() <= 1e-12 * reference_r2);
        assert!(coarse
            .b
            .iter()
            .zip(&reference)
            .all(|(p, q)| p.to_bits() == q.to_bits()));
    }

    #[test]
    fn vanka_sweeps_reduce_the_residual() {
        let mut level = level_with_particle(24, 16, true);
        level.b = field(&level, 5);
        level.x.iter_mut().for_each(|v| *v = 0.0);
        level.residual();
        let r0 = dot(&level.r, &level.r).sqrt();
        for _ in 0..20 {
            level.vanka_sweep(false, 1.0);
            level.vanka_sweep(true, 1.0);
        }
        level.residual();
        let r1 = dot(&level.r, &level.r).sqrt();
        // Not a solver on its own (the compatibility of b is not enforced), but a smoother.
        assert!(r1 < 0.5 * r0, "{r0} -> {r1}");
    }

    #[test]
    fn wavefront_sweep_is_bit_identical_to_the_lexicographic_sweep() {
        // Odd sizes, so that the last wave has fewer rows than WAVE_ROWS.
        for (nx, ny) in [(24, 16), (27, 13), (9, 6)] {
            let mut a = level_with_particle(nx, ny, true);
            a.b = field(&a, 7);
            a.x = field(&a, 8);
            let mut b = level_with_particle(nx, ny, true);
            b.b = a.b.clone();
            b.x = a.x.clone();
            for reverse in [false, true, true, false] {
                a.vanka_sweep(reverse, 1.0);
                b.vanka_sweep_lexicographic(reverse, 1.0);
                assert!(a
                    .x
                    .iter()
                    .zip(&b.x)
                    .all(|(p, q)| p.to_bits() == q.to_bits()));
            }
        }
    }

    #[test]
    fn crossings_are_on_the_surface_and_nodes_classified() {
        let level = level_with_particle(24, 16, true);
        let circle = Circle::new(Vector2::new(0.11, -0.07), 1.0);
        for link in &level.cut_links {
            assert!(circle.signed_distance(link.point).abs() < 1e-12);
            assert!(link.inv_theta >= 1.0 && link.inv_theta <= 1.0 / THETA_MIN);
            assert!(!circle.contains(level.node_pos(link.row)));
        }
        for k in 0..level.nu + level.nv {
            let inside = circle.contains(level.node_pos(k));
            if inside {
                assert_eq!(level.flags[k] & FREE, 0);
                assert_eq!(level.owner[k], 0);
            }
        }
    }
}
