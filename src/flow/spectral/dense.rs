//! In-place dense LU with partial pivoting, the matching multi-right-hand-side solve and the
//! matrix products of the solver, on the leading blocks of preallocated column-major matrices
//! (leading dimension `ld`). Safe Rust and no allocation (nalgebra's `gemm` calls
//! matrixmultiply, which allocates a packing buffer per call), so the kernels are our own:
//!
//! * the general product kernel ([`gemm_add`], [`gemm_sub`]): 8 x 4 blocks of `C` accumulated
//!   in registers over the whole inner dimension, so that each loaded element of `A` feeds four
//!   multiply-adds and `C` is read and written once;
//! * the packed product kernel of the LU and the solves ([`gemm_packed`]): the same sums for
//!   every entry, in the same order, with `A` copied by chunks of rows into contiguous 8-row
//!   micro-panels and `B` into 6-column micro-panels by the caller, and 8 x 6 blocks of `C` in
//!   registers (measured about 1.25x the general kernel's rate on cache-resident operands,
//!   `docs/spectral-flow.md`);
//! * the blocked right-looking LU: panels of [`PANEL`] columns, each factorised recursively by
//!   halves, the panel's rows of the trailing columns by blocks of [`U12_BLOCK`] rows and the
//!   trailing update through the packed kernel; the triangular solves by blocks of
//!   [`PANEL`] rows, also through it, for all right-hand sides at once (one pass over the factors
//!   instead of one per right-hand side), the forward sweep skipping the right-hand sides that
//!   are still zero above the block (a rigid motion's is nonzero only in one read-out equation,
//!   which the solver orders last) and the backward sweep stopping at the first unknown asked
//!   for (the solver asks only for the read-out ones).
//!
//! The product kernels, the factorisation and the solves are compiled for the baseline
//! instruction set, for AVX2 and for AVX-512 (F and VL), chosen at run time (`multiversion`, no
//! `unsafe` here), with separate multiplies and adds, never fused: the same inputs give
//! bit-identical results on every x86-64 processor, whichever copy it runs (each copy performs
//! the same operations on every entry; the wider registers only take more entries at once).
//! The AVX-512 copy is 5-10 % faster on the LU and about 12 % on the box correction's products
//! than the AVX2 one (`docs/spectral-flow.md`, "Cost"). Fused multiply-adds were measured faster
//! (`docs/spectral-flow.md`, History) but make the rounding depend on the processor, so they are
//! not used.

// Index loops over coefficient arrays mirror the equations (c_m, d_m, alpha_n, ...).
#![allow(clippy::needless_range_loop)]

/// Panel width of the blocked factorisation and of the blocked triangular solves (128: 5-7 %
/// faster than 64 at 2400 unknowns with the blocked `U12` substitution, docs/spectral-flow.md).
pub(crate) const PANEL: usize = 128;

/// Rows of the register block of the product kernel.
const MR: usize = 8;
/// Columns of the register block of the product kernel.
const NR: usize = 4;

/// Length of the scratch that [`lu_factor`] and [`lu_solve`] pack a block of rows into: enough
/// for `n` unknowns and `nrhs` right-hand sides.
pub(crate) fn pack_len(n: usize, nrhs: usize) -> usize {
    packed_b_len(PANEL, n.max(nrhs)) + apack_len(PANEL)
}

/// `acc[c][r] = sum_p a[p lda + r] b_c[p]` for an `R x C` block (`R <= MR`, `C <= NR`).
#[inline(always)]
fn block<const R: usize, const C: usize>(
    k: usize,
    a: &[f64],
    lda: usize,
    b: &[&[f64]; C],
) -> [[f64; R]; C] {
    let mut acc = [[0.0; R]; C];
    for p in 0..k {
        let col: &[f64; R] = a[p * lda..p * lda + R].try_into().expect("R rows");
        for c in 0..C {
            let bv = b[c][p];
            for r in 0..R {
                acc[c][r] += col[r] * bv;
            }
        }
    }
    acc
}

/// The `C` columns of `c` from column `j`, rows `i..i + R`, plus `sign` times the block.
#[inline(always)]
fn store<const R: usize, const C: usize>(
    c: &mut [f64],
    ldc: usize,
    i: usize,
    j: usize,
    sign: f64,
    acc: &[[f64; R]; C],
) {
    for cc in 0..C {
        let dst = &mut c[(j + cc) * ldc + i..(j + cc) * ldc + i + R];
        for r in 0..R {
            dst[r] += sign * acc[cc][r];
        }
    }
}

/// Rows `0..m` of `C` columns from `j`: register blocks of `MR` rows, then single rows.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn column_block<const C: usize>(
    m: usize,
    k: usize,
    a: &[f64],
    lda: usize,
    b: &[&[f64]; C],
    c: &mut [f64],
    ldc: usize,
    j: usize,
    sign: f64,
) {
    let mut i = 0;
    while i + MR <= m {
        let acc = block::<MR, C>(k, &a[i..], lda, b);
        store::<MR, C>(c, ldc, i, j, sign, &acc);
        i += MR;
    }
    while i < m {
        let acc = block::<1, C>(k, &a[i..], lda, b);
        store::<1, C>(c, ldc, i, j, sign, &acc);
        i += 1;
    }
}

/// `c += sign a b` (`a` m x k, `b` k x n, `c` m x n, column-major with leading dimensions).
/// Compiled twice, for the baseline and for AVX2 (4-wide registers), and chosen at run time by
/// `multiversion`: the kernels below are `inline(always)`, so they are vectorised in each copy.
/// AVX2 only, never FMA: multiplies and adds stay separate, so both copies give the same bits.
#[multiversion::multiversion(targets("x86_64+avx512f+avx512vl", "x86_64+avx2"))]
#[allow(clippy::too_many_arguments)]
fn gemm(
    sign: f64,
    m: usize,
    k: usize,
    n: usize,
    a: &[f64],
    lda: usize,
    b: &[f64],
    ldb: usize,
    c: &mut [f64],
    ldc: usize,
) {
    if m == 0 || n == 0 || k == 0 {
        return;
    }
    // The last row of `a` read is (k - 1) lda + m - 1; every block reads `R` rows from its `i`.
    let a = &a[..(k - 1) * lda + m];
    let mut j = 0;
    while j + NR <= n {
        let cols: [&[f64]; NR] = std::array::from_fn(|cc| &b[(j + cc) * ldb..(j + cc) * ldb + k]);
        column_block::<NR>(m, k, a, lda, &cols, c, ldc, j, sign);
        j += NR;
    }
    while j < n {
        let cols: [&[f64]; 1] = [&b[j * ldb..j * ldb + k]];
        column_block::<1>(m, k, a, lda, &cols, c, ldc, j, sign);
        j += 1;
    }
}

/// Rows of `a` packed at a time by [`gemm_packed`]: `MC x k` entries, 256 KB at `k = PANEL`, so
/// that a chunk stays in the level-2 cache (512 KB on the benchmark machine) while every column
/// block of `b` streams past it.
const MC: usize = PMR * (256 / PMR);

/// Rows of the register block of the packed kernel (a multiple of 4: AVX2 lanes).
const PMR: usize = 8;

/// Four-lane groups in a column of the packed kernel's register block.
const PL: usize = PMR / 4;

/// Columns of the register block of the packed kernel.
const PNR: usize = 6;

/// Length of the `a` packing scratch of [`gemm_packed`] for an inner dimension `k`.
const fn apack_len(k: usize) -> usize {
    MC * k
}

/// Rows `i0..i0 + mc` of `a` (`k` columns) into `dst` as consecutive `PMR x k` micro-panels, each
/// column's `PMR` rows contiguous (the order the kernel reads them); the rows of the last
/// micro-panel beyond `mc` are zero (computed, never stored).
#[inline(always)]
fn pack_rows(mc: usize, k: usize, a: &[f64], lda: usize, i0: usize, dst: &mut [f64]) {
    let panels = mc.div_ceil(PMR);
    for ib in 0..panels {
        let rows = PMR.min(mc - ib * PMR);
        let d = &mut dst[ib * PMR * k..(ib + 1) * PMR * k];
        for p in 0..k {
            let src = &a[p * lda + i0 + ib * PMR..p * lda + i0 + ib * PMR + rows];
            let dp = &mut d[p * PMR..p * PMR + PMR];
            dp[..rows].copy_from_slice(src);
            dp[rows..].iter_mut().for_each(|v| *v = 0.0);
        }
    }
}

/// Four lanes: one AVX2 register of the packed kernel.
type Lanes = [f64; 4];

/// Column `j` of a `k x n` right factor (`col`, `k` entries) into its packed form `bp`:
/// micro-panels of [`PNR`] columns, each row's `PNR` entries contiguous (the order the kernel
/// broadcasts them); see [`packed_b_len`].
#[inline(always)]
fn pack_b_column(bp: &mut [f64], k: usize, j: usize, col: &[f64]) {
    let base = (j / PNR) * PNR * k + j % PNR;
    for (p, v) in col[..k].iter().enumerate() {
        bp[base + p * PNR] = *v;
    }
}

/// Zeroes the padding columns `n..` of the last micro-panel of a packed right factor.
#[inline(always)]
fn pad_b(bp: &mut [f64], k: usize, n: usize) {
    for j in n..n.div_ceil(PNR) * PNR {
        let base = (j / PNR) * PNR * k + j % PNR;
        for p in 0..k {
            bp[base + p * PNR] = 0.0;
        }
    }
}

/// Entries of a packed `k x n` right factor (columns padded to a multiple of [`PNR`]).
const fn packed_b_len(k: usize, n: usize) -> usize {
    k * n.div_ceil(PNR) * PNR
}

/// `acc[c][r] = sum_p ap[p PMR + r] bp[p PNR + c]` for a packed `PMR x k` micro-panel of the left
/// factor and a packed `k x PNR` one of the right: for every entry the same multiplies and adds,
/// in the same order, as [`block`]. Written on explicit four-lane arrays (two per column of the
/// block) so that the vectoriser maps each onto one register: 12 accumulators, 2 loads of the
/// left factor and one broadcast at a time fit the 16 AVX2 registers.
#[inline(always)]
fn packed_block(k: usize, ap: &[f64], bp: &[f64]) -> [[Lanes; PL]; PNR] {
    let mut acc: [[Lanes; PL]; PNR] = [[[0.0; 4]; PL]; PNR];
    for (col, row) in ap[..k * PMR]
        .chunks_exact(PMR)
        .zip(bp[..k * PNR].chunks_exact(PNR))
    {
        let lanes: [&Lanes; PL] =
            std::array::from_fn(|g| col[4 * g..4 * g + 4].try_into().expect("4 rows"));
        for c in 0..PNR {
            let bv = row[c];
            for g in 0..PL {
                for l in 0..4 {
                    acc[c][g][l] += lanes[g][l] * bv;
                }
            }
        }
    }
    acc
}

/// `c += sign a b` as [`gemm`], bit for bit, with `b` given packed (`bp`, see
/// [`pack_b_column`]) and the rows of `a` packed by chunks of [`MC`] into `apack` (at least
/// [`apack_len`]`(k)` entries): the strided columns of a tall `a` are read once per chunk
/// instead of once per column block of `b`, and the kernel then reads contiguous,
/// cache-resident memory.
#[multiversion::multiversion(targets("x86_64+avx512f+avx512vl", "x86_64+avx2"))]
#[allow(clippy::too_many_arguments)]
fn gemm_packed(
    sign: f64,
    m: usize,
    k: usize,
    n: usize,
    a: &[f64],
    lda: usize,
    bp: &[f64],
    c: &mut [f64],
    ldc: usize,
    apack: &mut [f64],
) {
    if m == 0 || n == 0 || k == 0 {
        return;
    }
    let mut i0 = 0;
    while i0 < m {
        let mc = MC.min(m - i0);
        let panels = mc.div_ceil(PMR);
        pack_rows(mc, k, a, lda, i0, apack);
        let mut j = 0;
        while j < n {
            let nc = PNR.min(n - j);
            let b = &bp[j * k..(j + PNR) * k];
            for ib in 0..panels {
                let ap = &apack[ib * PMR * k..(ib + 1) * PMR * k];
                let rows = PMR.min(mc - ib * PMR);
                let acc = packed_block(k, ap, b);
                store_packed(c, ldc, i0 + ib * PMR, j, rows, nc, sign, &acc);
            }
            j += nc;
        }
        i0 += mc;
    }
}

/// The first `rows` rows and `cols` columns of a block of [`packed_block`] into `c` from row
/// `i`, column `j`: `c += sign acc`, as [`store`].
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn store_packed(
    c: &mut [f64],
    ldc: usize,
    i: usize,
    j: usize,
    rows: usize,
    cols: usize,
    sign: f64,
    acc: &[[Lanes; PL]; PNR],
) {
    for cc in 0..cols {
        let dst = &mut c[(j + cc) * ldc + i..(j + cc) * ldc + i + rows];
        if rows == PMR {
            for r in 0..PMR {
                dst[r] += sign * acc[cc][r / 4][r % 4];
            }
        } else {
            for r in 0..rows {
                dst[r] += sign * acc[cc][r / 4][r % 4];
            }
        }
    }
}

/// `c += a b` for column-major blocks: `a` is `m x k` (leading dimension `lda`), `b` is `k x n`
/// (`ldb`), `c` is `m x n` (`ldc`).
#[allow(clippy::too_many_arguments)]
pub(crate) fn gemm_add(
    m: usize,
    k: usize,
    n: usize,
    a: &[f64],
    lda: usize,
    b: &[f64],
    ldb: usize,
    c: &mut [f64],
    ldc: usize,
) {
    gemm(1.0, m, k, n, a, lda, b, ldb, c, ldc);
}

/// `y += alpha a x` for the column-major `m x n` block `a` (leading dimension `lda`): four
/// columns at a time, each entry of `y` summing its four products in column order before adding
/// them, so the same bits on every run and in both compiled copies (no fused multiply-add). The
/// mobility solve's product with `S_JJ`: it reads the matrix once per call and is bound by
/// memory bandwidth, so a packed kernel would gain nothing.
#[multiversion::multiversion(targets("x86_64+avx2"))]
pub(crate) fn gemv_add(
    m: usize,
    n: usize,
    alpha: f64,
    a: &[f64],
    lda: usize,
    x: &[f64],
    y: &mut [f64],
) {
    debug_assert!(x.len() >= n && y.len() >= m && (n == 0 || a.len() >= (n - 1) * lda + m));
    let y = &mut y[..m];
    let mut c = 0;
    while c + 4 <= n {
        let (x0, x1, x2, x3) = (
            alpha * x[c],
            alpha * x[c + 1],
            alpha * x[c + 2],
            alpha * x[c + 3],
        );
        let a0 = &a[c * lda..c * lda + m];
        let a1 = &a[(c + 1) * lda..(c + 1) * lda + m];
        let a2 = &a[(c + 2) * lda..(c + 2) * lda + m];
        let a3 = &a[(c + 3) * lda..(c + 3) * lda + m];
        for r in 0..m {
            y[r] += (a0[r] * x0 + a1[r] * x1) + (a2[r] * x2 + a3[r] * x3);
        }
        c += 4;
    }
    while c < n {
        let xc = alpha * x[c];
        for (yv, &av) in y.iter_mut().zip(&a[c * lda..c * lda + m]) {
            *yv += av * xc;
        }
        c += 1;
    }
}

/// `c -= a b` for column-major blocks (as [`gemm_add`]).
#[allow(clippy::too_many_arguments)]
pub(crate) fn gemm_sub(
    m: usize,
    k: usize,
    n: usize,
    a: &[f64],
    lda: usize,
    b: &[f64],
    ldb: usize,
    c: &mut [f64],
    ldc: usize,
) {
    gemm(-1.0, m, k, n, a, lda, b, ldb, c, ldc);
}

/// Factorises the leading `n x n` block of the column-major `a` (leading dimension `ld`) in
/// place: `P A = L U`, unit lower `L` below the diagonal, `U` on and above it; `piv[k]` is the
/// row swapped with row `k` at step `k`. The columns of `L` of each panel are stored in the row
/// order of that panel (the later panels' swaps are not applied to them): [`lu_solve`] applies
/// the swaps panel by panel. `pack` is scratch of [`pack_len`]`(n, 0)` entries. Panels of
/// [`PANEL`] columns, each factorised recursively ([`panel_factor`]); the trailing update
/// through the packed product kernel. Returns the first column with a zero pivot, if any.
#[multiversion::multiversion(targets("x86_64+avx512f+avx512vl", "x86_64+avx2"))]
pub(crate) fn lu_factor(
    a: &mut [f64],
    ld: usize,
    n: usize,
    piv: &mut [usize],
    pack: &mut [f64],
) -> Option<usize> {
    debug_assert!(a.len() >= ld * n && ld >= n && piv.len() >= n && pack.len() >= pack_len(n, 0));
    let (pack, apack) = pack.split_at_mut(packed_b_len(PANEL, n));
    let mut k0 = 0;
    while k0 < n {
        let nb = PANEL.min(n - k0);
        let kend = k0 + nb;
        if let Some(col) = panel_factor(a, ld, n, k0, kend, k0, kend, piv, pack, apack) {
            return Some(col);
        }
        if kend < n {
            let (left, right) = a.split_at_mut(kend * ld);
            let nc = n - kend;
            // The panel's row swaps in the trailing columns only: the columns of `L` before
            // the panel keep the row order they were computed in, and `lu_solve` applies each
            // panel's swaps to the right-hand sides just before that panel's step (the same
            // products on the same values, half the scattered row swaps).
            for c in 0..nc {
                let col = &mut right[c * ld..c * ld + n];
                for k in k0..kend {
                    col.swap(k, piv[k]);
                }
            }
            // U12 = L11^-1 A12 by blocks of U12_BLOCK rows: each block's small triangle column
            // by column, the panel's rows below it by the product kernel; then U12 packed for
            // the trailing update.
            let mut r0 = k0;
            while r0 < kend {
                let r1 = (r0 + U12_BLOCK).min(kend);
                for c in 0..nc {
                    let col = &mut right[c * ld..c * ld + n];
                    unit_lower_panel_solve(left, ld, r0, r1, col);
                    if r1 < kend {
                        pack_b_column(pack, r1 - r0, c, &col[r0..r1]);
                    }
                }
                if r1 < kend {
                    pad_b(pack, r1 - r0, nc);
                    gemm_packed(
                        -1.0,
                        kend - r1,
                        r1 - r0,
                        nc,
                        &left[r0 * ld + r1..],
                        ld,
                        pack,
                        &mut right[r1..],
                        ld,
                        apack,
                    );
                }
                r0 = r1;
            }
            for c in 0..nc {
                pack_b_column(pack, nb, c, &right[c * ld + k0..c * ld + kend]);
            }
            pad_b(pack, nb, nc);
            // A22 -= L21 U12.
            gemm_packed(
                -1.0,
                n - kend,
                nb,
                nc,
                &left[k0 * ld + kend..],
                ld,
                pack,
                &mut right[kend..],
                ld,
                apack,
            );
        }
        k0 = kend;
    }
    None
}

/// Rows of the blocks of the `U12` substitution of [`lu_factor`].
const U12_BLOCK: usize = 32;

/// Columns below which [`panel_factor`] stops halving and eliminates column by column.
const PANEL_LEAF: usize = 8;

/// Factorises columns `c0..c1` (rows `c0..n`) of the panel `k0..kend` of [`lu_factor`],
/// recursively: the left half, then the right half's rows `c0..cm` by the unit lower triangle
/// and its rows below by the product kernel, then the right half. Row swaps are applied to every
/// column of the panel at once (the columns outside it are swapped after the panel). The same
/// multiplies and subtractions as the column-by-column elimination, grouped by halves, so the
/// tall panel is swept `log2(PANEL / PANEL_LEAF) + PANEL_LEAF` times instead of `PANEL` times:
/// it is larger than the level-2 cache at 2000 unknowns.
#[allow(clippy::too_many_arguments)]
#[multiversion::multiversion(targets("x86_64+avx512f+avx512vl", "x86_64+avx2"))]
fn panel_factor(
    a: &mut [f64],
    ld: usize,
    n: usize,
    k0: usize,
    kend: usize,
    c0: usize,
    c1: usize,
    piv: &mut [usize],
    bpack: &mut [f64],
    apack: &mut [f64],
) -> Option<usize> {
    if c1 - c0 <= PANEL_LEAF {
        for k in c0..c1 {
            let col = &a[k * ld..k * ld + n];
            let (mut p, mut best) = (k, col[k].abs());
            for (i, v) in col.iter().enumerate().skip(k + 1) {
                if v.abs() > best {
                    best = v.abs();
                    p = i;
                }
            }
            piv[k] = p;
            if best == 0.0 {
                return Some(k);
            }
            if p != k {
                for c in k0..kend {
                    a.swap(c * ld + k, c * ld + p);
                }
            }
            let inv = 1.0 / a[k * ld + k];
            for v in &mut a[k * ld + k + 1..k * ld + n] {
                *v *= inv;
            }
            // Rank-1 update of the rest of the leaf.
            let (left, right) = a.split_at_mut((k + 1) * ld);
            let lcol = &left[k * ld + k + 1..k * ld + n];
            for c in 0..c1 - (k + 1) {
                let col = &mut right[c * ld..c * ld + n];
                let u = col[k];
                if u != 0.0 {
                    for (d, l) in col[k + 1..].iter_mut().zip(lcol) {
                        *d -= l * u;
                    }
                }
            }
        }
        return None;
    }
    let cm = c0 + (c1 - c0) / 2;
    if let Some(col) = panel_factor(a, ld, n, k0, kend, c0, cm, piv, bpack, apack) {
        return Some(col);
    }
    let (left, right) = a.split_at_mut(cm * ld);
    let (w, h) = (cm - c0, c1 - cm);
    for c in 0..h {
        let col = &mut right[c * ld..c * ld + n];
        unit_lower_panel_solve(left, ld, c0, cm, col);
        pack_b_column(bpack, w, c, &col[c0..cm]);
    }
    pad_b(bpack, w, h);
    gemm_packed(
        -1.0,
        n - cm,
        w,
        h,
        &left[c0 * ld + cm..],
        ld,
        bpack,
        &mut right[cm..],
        ld,
        apack,
    );
    panel_factor(a, ld, n, k0, kend, cm, c1, piv, bpack, apack)
}

/// Rows `k0..kend` of `col` overwritten by `L^-1 col` for the unit lower triangle of the
/// diagonal panel `k0..kend` of the factors `lu` (column-major, leading dimension `ld`): the
/// forward substitution shared by the factorisation's `U12` and the solve's forward sweep.
#[inline(always)]
fn unit_lower_panel_solve(lu: &[f64], ld: usize, k0: usize, kend: usize, col: &mut [f64]) {
    for k in k0..kend {
        let v = col[k];
        if v != 0.0 {
            let l = &lu[k * ld + k + 1..k * ld + kend];
            for (d, lv) in col[k + 1..kend].iter_mut().zip(l) {
                *d -= lv * v;
            }
        }
    }
}

/// Solves `A X = B` in place for the leading `n x nrhs` block of the column-major `b` (leading
/// dimension `ldb`), from [`lu_factor`], for the unknowns from `first` on: rows `first..n` of
/// `b` end as those of `X`, and rows `0..first` hold the forward solution, which
/// [`lu_solve_rest`] completes. `first = 0` is the full solve. `pack` is scratch of
/// [`pack_len`]`(0, nrhs)` entries. By blocks of [`PANEL`] rows: the small triangle for every
/// right-hand side, then the rest of the rows through the product kernel.
#[allow(clippy::too_many_arguments)]
#[multiversion::multiversion(targets("x86_64+avx512f+avx512vl", "x86_64+avx2"))]
pub(crate) fn lu_solve(
    lu: &[f64],
    ld: usize,
    n: usize,
    piv: &[usize],
    b: &mut [f64],
    ldb: usize,
    nrhs: usize,
    first: usize,
    pack: &mut [f64],
) {
    debug_assert!(pack.len() >= pack_len(0, nrhs) && first <= n);
    let (pack, apack) = pack.split_at_mut(packed_b_len(PANEL, nrhs));
    // Forward: L y = P b, panel by panel: the panel's row swaps (see `lu_factor`), then its
    // triangle and the product for the rows below. Only the first `active` right-hand sides
    // take part: the others are still zero in every row above the panel's end, so the step
    // would leave them unchanged (a rigid motion's right-hand side is nonzero only in its
    // own read-out equations, so most of the forward products are skipped).
    let mut active = 0;
    let mut k0 = 0;
    while k0 < n {
        let nb = PANEL.min(n - k0);
        let kend = k0 + nb;
        for r in 0..nrhs {
            let col = &mut b[r * ldb..r * ldb + n];
            for k in k0..kend {
                col.swap(k, piv[k]);
            }
        }
        // Right-hand sides from `active` on are zero above row `k0` (they were inactive at
        // the previous panel, whose swaps stayed below its own first row); the last of them
        // with a nonzero in this panel's rows ends the active prefix.
        for r in (active..nrhs).rev() {
            if b[r * ldb + k0..r * ldb + kend].iter().any(|v| *v != 0.0) {
                active = r + 1;
                break;
            }
        }
        for r in 0..active {
            let col = &mut b[r * ldb..r * ldb + n];
            unit_lower_panel_solve(lu, ld, k0, kend, col);
            pack_b_column(pack, nb, r, &col[k0..kend]);
        }
        pad_b(pack, nb, active);
        if kend < n {
            gemm_packed(
                -1.0,
                n - kend,
                nb,
                active,
                &lu[k0 * ld + kend..],
                ld,
                pack,
                &mut b[kend..],
                ldb,
                apack,
            );
        }
        k0 = kend;
    }
    upper_solve(lu, ld, first, n, b, ldb, nrhs, pack, apack);
}

/// Completes a [`lu_solve`] from `first` to the full solution: the solved rows `first..n`
/// enter rows `0..first`, which are then solved. `pack` as for [`lu_solve`].
#[allow(clippy::too_many_arguments)]
#[multiversion::multiversion(targets("x86_64+avx512f+avx512vl", "x86_64+avx2"))]
pub(crate) fn lu_solve_rest(
    lu: &[f64],
    ld: usize,
    n: usize,
    b: &mut [f64],
    ldb: usize,
    nrhs: usize,
    first: usize,
    pack: &mut [f64],
) {
    debug_assert!(pack.len() >= pack_len(0, nrhs) && first <= n);
    let (pack, apack) = pack.split_at_mut(packed_b_len(PANEL, nrhs));
    let mut kend = n;
    while kend > first {
        let nb = PANEL.min(kend - first);
        let k0 = kend - nb;
        for r in 0..nrhs {
            pack_b_column(pack, nb, r, &b[r * ldb + k0..r * ldb + kend]);
        }
        pad_b(pack, nb, nrhs);
        if first > 0 {
            gemm_packed(
                -1.0,
                first,
                nb,
                nrhs,
                &lu[k0 * ld..],
                ld,
                pack,
                b,
                ldb,
                apack,
            );
        }
        kend = k0;
    }
    upper_solve(lu, ld, 0, first, b, ldb, nrhs, pack, apack);
}

/// Backward substitution `U x = y` for rows `lo..hi`, blocks from the last: the rows from `hi`
/// on are solved and have entered every row below `hi` already; each block's triangle, then its
/// product into the rows from `lo` to the block (the rows below `lo` are left alone).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn upper_solve(
    lu: &[f64],
    ld: usize,
    lo: usize,
    hi: usize,
    b: &mut [f64],
    ldb: usize,
    nrhs: usize,
    pack: &mut [f64],
    apack: &mut [f64],
) {
    let mut kend = hi;
    while kend > lo {
        let nb = PANEL.min(kend - lo);
        let k0 = kend - nb;
        for r in 0..nrhs {
            let col = &mut b[r * ldb..r * ldb + hi];
            for k in (k0..kend).rev() {
                col[k] /= lu[k * ld + k];
                let v = col[k];
                if v != 0.0 {
                    let u = &lu[k * ld + k0..k * ld + k];
                    for (d, uv) in col[k0..k].iter_mut().zip(u) {
                        *d -= uv * v;
                    }
                }
            }
            pack_b_column(pack, nb, r, &col[k0..kend]);
        }
        pad_b(pack, nb, nrhs);
        if k0 > lo {
            gemm_packed(
                -1.0,
                k0 - lo,
                nb,
                nrhs,
                &lu[k0 * ld + lo..],
                ld,
                pack,
                &mut b[lo..],
                ldb,
                apack,
            );
        }
        kend = k0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rnd(s: &mut u64) -> f64 {
        *s ^= *s << 13;
        *s ^= *s >> 7;
        *s ^= *s << 17;
        (*s % 10000) as f64 / 5000.0 - 1.0
    }

    #[test]
    fn blocked_lu_solves_random_systems() {
        let mut s = 12345u64;
        // Sizes around the panel width and the register block; right-hand sides fewer and more
        // than a panel.
        for (n, nrhs) in [
            (1, 1),
            (5, 3),
            (31, 40),
            (32, 3),
            (33, 7),
            (70, 65),
            (131, 3),
            // Two panels of 128 and a remainder (each with blocks of the U12 substitution);
            // more rows than a packed chunk (256).
            (300, 13),
        ] {
            let ld = n + 3;
            let mut a = vec![0.0; ld * ld];
            for c in 0..n {
                for r in 0..n {
                    a[c * ld + r] = rnd(&mut s) + if r == c { 0.1 } else { 0.0 };
                }
            }
            let a0 = a.clone();
            let ldb = n + 1;
            let mut b = vec![0.0; ldb * nrhs];
            for v in b.iter_mut() {
                *v = rnd(&mut s);
            }
            let b0 = b.clone();
            let mut piv = vec![0; n];
            let mut pack = vec![0.0; pack_len(n, nrhs)];
            assert!(lu_factor(&mut a, ld, n, &mut piv, &mut pack).is_none());
            lu_solve(&a, ld, n, &piv, &mut b, ldb, nrhs, 0, &mut pack);
            let mut err: f64 = 0.0;
            for r in 0..nrhs {
                for i in 0..n {
                    let ax: f64 = (0..n).map(|j| a0[j * ld + i] * b[r * ldb + j]).sum();
                    err = err.max((ax - b0[r * ldb + i]).abs());
                }
                assert_eq!(
                    b[r * ldb + n..(r + 1) * ldb],
                    b0[r * ldb + n..(r + 1) * ldb]
                );
            }
            assert!(err < 1e-10, "n {n}: {err}");
        }
    }

    /// The product's bits do not depend on which copy of the kernel the processor runs (the
    /// baseline one or the AVX2 one that `multiversion` picks where available): both perform, for
    /// every entry, the same multiplies and adds in the same order as this scalar loop, so the
    /// copy this machine takes must match it bit for bit.
    #[test]
    fn products_are_bitwise_those_of_the_scalar_loop() {
        let mut s = 7u64;
        for (m, k, n) in [(9, 37, 5), (16, 64, 8), (33, 40, 13)] {
            let (lda, ldb, ldc) = (m + 1, k + 2, m + 3);
            let a: Vec<f64> = (0..lda * k).map(|_| rnd(&mut s)).collect();
            let b: Vec<f64> = (0..ldb * n).map(|_| rnd(&mut s)).collect();
            let c: Vec<f64> = (0..ldc * n).map(|_| rnd(&mut s)).collect();
            let mut fast = c.clone();
            gemm_sub(m, k, n, &a, lda, &b, ldb, &mut fast, ldc);
            for j in 0..n {
                for i in 0..m {
                    let mut acc = 0.0;
                    for q in 0..k {
                        acc += a[q * lda + i] * b[j * ldb + q];
                    }
                    let scalar = c[j * ldc + i] - acc;
                    assert_eq!(fast[j * ldc + i].to_bits(), scalar.to_bits(), "({i}, {j})");
                }
            }
        }
    }

    /// `gemv_add` sums each entry's four products of a column group before adding them, in
    /// column order, and the remaining columns one by one: the copy this machine takes must
    /// give exactly that loop's bits, and the product to rounding (against the naive sum).
    #[test]
    fn matrix_vector_products_are_bitwise_those_of_the_scalar_loop() {
        let mut s = 11u64;
        for (m, n) in [(1, 1), (7, 4), (9, 13), (64, 35), (33, 3)] {
            let lda = m + 2;
            let a: Vec<f64> = (0..lda * n).map(|_| rnd(&mut s)).collect();
            let x: Vec<f64> = (0..n).map(|_| rnd(&mut s)).collect();
            let y: Vec<f64> = (0..m).map(|_| rnd(&mut s)).collect();
            let alpha = -1.5;
            let mut fast = y.clone();
            gemv_add(m, n, alpha, &a, lda, &x, &mut fast);
            for i in 0..m {
                let mut acc = y[i];
                let mut c = 0;
                while c + 4 <= n {
                    let t = |k: usize| a[(c + k) * lda + i] * (alpha * x[c + k]);
                    acc += (t(0) + t(1)) + (t(2) + t(3));
                    c += 4;
                }
                for c in c..n {
                    acc += a[c * lda + i] * (alpha * x[c]);
                }
                assert_eq!(fast[i].to_bits(), acc.to_bits(), "({m}, {n}) row {i}");
                let naive: f64 = y[i] + alpha * (0..n).map(|c| a[c * lda + i] * x[c]).sum::<f64>();
                assert!((fast[i] - naive).abs() < 1e-13 * (1.0 + naive.abs()) * n as f64);
            }
        }
    }

    #[test]
    fn products_match_the_naive_product() {
        let mut s = 99u64;
        // Remainders of the 8 x 4 register block in both directions.
        for (m, k, n) in [(7, 5, 9), (8, 3, 4), (17, 11, 6), (33, 40, 13), (1, 1, 1)] {
            let (lda, ldb, ldc) = (m + 1, k + 2, m + 3);
            let a: Vec<f64> = (0..lda * k).map(|_| rnd(&mut s)).collect();
            let b: Vec<f64> = (0..ldb * n).map(|_| rnd(&mut s)).collect();
            let c: Vec<f64> = (0..ldc * n).map(|_| rnd(&mut s)).collect();
            let (mut cs, mut ca, mut cp) = (c.clone(), c.clone(), c.clone());
            gemm_sub(m, k, n, &a, lda, &b, ldb, &mut cs, ldc);
            gemm_add(m, k, n, &a, lda, &b, ldb, &mut ca, ldc);
            gemm(-1.0, m, k, n, &a, lda, &b, ldb, &mut cp, ldc);
            for j in 0..n {
                for i in 0..m {
                    let p: f64 = (0..k).map(|q| a[q * lda + i] * b[j * ldb + q]).sum();
                    let x = c[j * ldc + i];
                    assert!((cs[j * ldc + i] - (x - p)).abs() < 1e-13);
                    assert!((ca[j * ldc + i] - (x + p)).abs() < 1e-13);
                    assert!((cp[j * ldc + i] - (x - p)).abs() < 1e-13);
                }
                for i in m..ldc {
                    assert_eq!(cs[j * ldc + i], c[j * ldc + i], "rows beyond m untouched");
                    assert_eq!(ca[j * ldc + i], c[j * ldc + i], "rows beyond m untouched");
                }
            }
        }
    }

    /// The packed kernel performs, for every entry, the scalar loop's multiplies and adds in
    /// its order, so it matches it bit for bit: row counts across the 8-row micro-panels and the
    /// chunks of `MC` rows, column counts across the 6-column micro-panels, odd inner lengths.
    /// The packing scratch starts as NaN, so that a padding entry that reached a stored result
    /// would show.
    #[test]
    fn packed_products_are_bitwise_those_of_the_scalar_loop() {
        let mut s = 31u64;
        for (m, k, n) in [
            (1, 1, 1),
            (7, 5, 5),
            (9, 64, 13),
            (MC + 11, 37, 6),
            (2 * MC + 3, 64, 7),
            (300, 1, 19),
        ] {
            for sign in [-1.0, 1.0] {
                let (lda, ldb, ldc) = (m + 1, k + 2, m + 3);
                let a: Vec<f64> = (0..lda * k).map(|_| rnd(&mut s)).collect();
                let b: Vec<f64> = (0..ldb * n).map(|_| rnd(&mut s)).collect();
                let c: Vec<f64> = (0..ldc * n).map(|_| rnd(&mut s)).collect();
                let mut bp = vec![f64::NAN; packed_b_len(k, n)];
                for j in 0..n {
                    pack_b_column(&mut bp, k, j, &b[j * ldb..j * ldb + k]);
                }
                pad_b(&mut bp, k, n);
                let mut apack = vec![f64::NAN; apack_len(k)];
                let mut fast = c.clone();
                gemm_packed(sign, m, k, n, &a, lda, &bp, &mut fast, ldc, &mut apack);
                for j in 0..n {
                    for i in 0..m {
                        let mut acc = 0.0;
                        for q in 0..k {
                            acc += a[q * lda + i] * b[j * ldb + q];
                        }
                        let scalar = c[j * ldc + i] + sign * acc;
                        assert_eq!(
                            fast[j * ldc + i].to_bits(),
                            scalar.to_bits(),
                            "m {m} k {k} n {n}: ({i}, {j})"
                        );
                    }
                    for i in m..ldc {
                        assert_eq!(fast[j * ldc + i], c[j * ldc + i], "rows beyond m untouched");
                    }
                }
            }
        }
    }

    /// Right-hand sides that are zero above some row (unit vectors, as the rigid motions' are)
    /// are skipped by the forward sweep until a panel reaches them. Their solutions equal those
    /// of the same solve with a dense right-hand side added last, which keeps every right-hand
    /// side active from the first panel (equal as numbers: a skipped step could only have
    /// changed the sign of a zero). Some unit vectors are out of row order, and the random
    /// matrix pivots across the panels, so that rows move up before their panel.
    #[test]
    fn zero_leading_right_hand_sides_solve_as_dense_ones() {
        let mut s = 4242u64;
        let n = 200;
        let ld = n + 1;
        let mut a = vec![0.0; ld * n];
        for v in a.iter_mut() {
            *v = rnd(&mut s);
        }
        let a0 = a.clone();
        let mut piv = vec![0; n];
        let rows = [0, 1, 5, 40, 127, 128, 129, 64, 130, 199, 100, 150];
        let nrhs = rows.len();
        let mut pack = vec![0.0; pack_len(n, nrhs + 1)];
        assert!(lu_factor(&mut a, ld, n, &mut piv, &mut pack).is_none());
        let mut sparse = vec![0.0; ld * nrhs];
        for (j, &r) in rows.iter().enumerate() {
            sparse[j * ld + r] = 1.0 + j as f64;
        }
        let mut dense = sparse.clone();
        dense.extend((0..ld).map(|_| rnd(&mut s)));
        let b0 = sparse.clone();
        lu_solve(&a, ld, n, &piv, &mut sparse, ld, nrhs, 0, &mut pack);
        lu_solve(&a, ld, n, &piv, &mut dense, ld, nrhs + 1, 0, &mut pack);
        assert_eq!(sparse[..], dense[..ld * nrhs]);
        let mut err: f64 = 0.0;
        for j in 0..nrhs {
            for i in 0..n {
                let ax: f64 = (0..n).map(|c| a0[c * ld + i] * sparse[j * ld + c]).sum();
                err = err.max((ax - b0[j * ld + i]).abs());
            }
        }
        assert!(err < 1e-10, "{err}");
    }

    /// A solve for the unknowns from `first` on gives exactly the full solve's rows there (the
    /// same operations: the blocks of the backward sweep are cut from the last row, and rows
    /// below `first` only receive), at a first row inside a block, on a block boundary and at
    /// 0 and `n`; `lu_solve_rest` then completes the rows below to the full solution (the same
    /// numbers up to the rounding of a different grouping of the sums: within 1e-13).
    #[test]
    fn a_solve_from_a_first_unknown_is_the_tail_of_the_full_solve() {
        let mut s = 777u64;
        let n = 300;
        let ld = n + 2;
        let nrhs = 9;
        let mut a = vec![0.0; ld * n];
        for v in a.iter_mut() {
            *v = rnd(&mut s);
        }
        let mut piv = vec![0; n];
        let mut pack = vec![0.0; pack_len(n, nrhs)];
        assert!(lu_factor(&mut a, ld, n, &mut piv, &mut pack).is_none());
        // Unit right-hand sides in the last rows (as the read-out equations of the solver's
        // S), and one dense one.
        let mut b0 = vec![0.0; ld * nrhs];
        for j in 0..nrhs - 1 {
            b0[j * ld + n - nrhs + 1 + j] = 1.0 + j as f64;
        }
        for i in 0..n {
            b0[(nrhs - 1) * ld + i] = rnd(&mut s);
        }
        let mut full = b0.clone();
        lu_solve(&a, ld, n, &piv, &mut full, ld, nrhs, 0, &mut pack);
        let scale = full.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for first in [0, 1, 40, n - 2 * PANEL, n - 130, n - 9, n] {
            let mut part = b0.clone();
            lu_solve(&a, ld, n, &piv, &mut part, ld, nrhs, first, &mut pack);
            for j in 0..nrhs {
                assert_eq!(
                    part[j * ld + first..j * ld + n],
                    full[j * ld + first..j * ld + n],
                    "first {first}"
                );
            }
            lu_solve_rest(&a, ld, n, &mut part, ld, nrhs, first, &mut pack);
            let mut err: f64 = 0.0;
            for j in 0..nrhs {
                for i in 0..n {
                    err = err.max((part[j * ld + i] - full[j * ld + i]).abs());
                }
            }
            assert!(err <= 1e-13 * scale, "first {first}: {err} of {scale}");
        }
    }

    /// A zero column past the first panel is reported, from inside the recursive panel.
    #[test]
    fn a_singular_matrix_reports_its_zero_column() {
        let mut s = 5u64;
        let n = 150;
        let mut a: Vec<f64> = (0..n * n).map(|_| rnd(&mut s)).collect();
        a[100 * n..101 * n].iter_mut().for_each(|v| *v = 0.0);
        let mut piv = vec![0; n];
        let mut pack = vec![0.0; pack_len(n, 0)];
        assert_eq!(lu_factor(&mut a, n, n, &mut piv, &mut pack), Some(100));
    }
}
