//! The regularised least-squares operator of the box bases (eq. F11 of `docs/spectral-flow.md`):
//! the explicit Tikhonov operator
//!
//! ```text
//! X = (A^T A + lambda^2 I)^-1 A^T = R^-1 Q1^T,   [A; lambda I] = [Q1; Q2] R,
//! ```
//!
//! by a blocked Householder QR of the stacked matrix (never the normal equations: their condition
//! number is the square of `A`'s, 1e20 for the lightning bases). `lambda` is `rel` times the
//! largest singular value of `A` (power iteration), the role the relative cutoff of the
//! truncated SVD played: directions with `sigma << lambda` are damped (filter factor
//! `sigma^2 / (sigma^2 + lambda^2)`), those with `sigma >> lambda` kept.
//!
//! Cost, `A` of `m x n`: the QR and the accumulation of `Q` each `~2 m n^2` (the `lambda I`
//! block adds only a band of `PANEL` rows to every panel: the rows of the bottom block below the
//! panel are still `lambda I`, untouched, and the panel's reflectors are zero there), the
//! triangular solve `m n^2`; the three products of every block reflector go through the crate's
//! product kernel ([`super::dense::gemm_add`]), so all but `O(m n PANEL)` of the work is blocked.
//! Everything runs in the buffers of a [`LsqWorkspace`] allocated once: building an operator
//! allocates nothing (it happens inside a time step, on the first use of a basis level).

use super::dense::{gemm_add, gemm_sub};
use crate::dense::dot;

/// Panel width of the blocked QR (columns per block reflector).
const PANEL: usize = 32;

/// Power iterations for the largest singular value: `lambda` needs it only to a few per cent
/// (regularisations 1e-10..1e-9 give results equal to the box correction's floor,
/// `docs/spectral-flow.md` History). The top singular values of the box bases are clustered, so
/// the iteration creeps (corner basis: 5.9489 after 6 iterations, 5.9527 after 8, 5.9689 after
/// 20), but 8 give it to 0.3 %; a fixed count keeps the result bit-reproducible.
const POWER_ITERATIONS: usize = 8;

/// `y -= alpha x` (the same copies as [`dot`](crate::dense::dot); element by element, so the same bits).
#[multiversion::multiversion(targets("x86_64+avx2"))]
fn sub_scaled(alpha: f64, x: &[f64], y: &mut [f64]) {
    for (b, a) in y.iter_mut().zip(x) {
        *b -= alpha * a;
    }
}

/// Workspaces of [`tikhonov_operator`] for problems up to `m_max x n_max`.
#[derive(Debug, Clone)]
pub(crate) struct LsqWorkspace {
    m_max: usize,
    n_max: usize,
    /// The stacked matrix `[A; lambda I]` (`(m + n) x n`, leading dimension `m + n`), overwritten
    /// by `R` and the Householder vectors.
    qr: Vec<f64>,
    /// Householder scalars.
    tau: Vec<f64>,
    /// The thin `Q` (`(m + n) x n`), then `X^T` in its top `m` rows.
    q: Vec<f64>,
    /// `R^T` (`n x n`).
    rt: Vec<f64>,
    /// One panel's Householder vectors, explicit (unit diagonal, zeros above): `rows x PANEL`.
    v: Vec<f64>,
    /// Their transpose, `PANEL x rows`.
    vt: Vec<f64>,
    /// The block reflectors' triangular factors `T`, one `PANEL x PANEL` block per panel (kept
    /// from the factorisation for the accumulation of `Q`), and the current one's transpose.
    t: Vec<f64>,
    tt: Vec<f64>,
    /// `V^T C` and `T V^T C` (`PANEL x n`).
    w: Vec<f64>,
    w2: Vec<f64>,
    /// Power-iteration vectors.
    x: Vec<f64>,
    y: Vec<f64>,
}

impl LsqWorkspace {
    /// Workspaces for problems of at most `m_max` rows and `n_max <= m_max` columns.
    pub fn new(m_max: usize, n_max: usize) -> Self {
        let rows = m_max + n_max;
        LsqWorkspace {
            m_max,
            n_max,
            qr: vec![0.0; rows * n_max],
            tau: vec![0.0; n_max],
            q: vec![0.0; rows * n_max],
            rt: vec![0.0; n_max * n_max],
            v: vec![0.0; rows * PANEL],
            vt: vec![0.0; PANEL * rows],
            t: vec![0.0; n_max.div_ceil(PANEL).max(1) * PANEL * PANEL],
            tt: vec![0.0; PANEL * PANEL],
            w: vec![0.0; PANEL * n_max],
            w2: vec![0.0; PANEL * n_max],
            x: vec![0.0; n_max],
            y: vec![0.0; m_max],
        }
    }
}

/// Why an operator could not be built.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum LsqFailure {
    /// The problem exceeds the workspace or has more columns than rows.
    Size,
    /// `A` is zero or holds a non-finite entry.
    Degenerate,
}

/// Largest singular value of the column-major `m x n` matrix `a` (leading dimension `m`), by
/// power iteration on `A^T A` from the vector of ones.
fn largest_singular_value(a: &[f64], m: usize, n: usize, x: &mut [f64], y: &mut [f64]) -> f64 {
    let (x, y) = (&mut x[..n], &mut y[..m]);
    x.iter_mut().for_each(|v| *v = 1.0 / (n as f64).sqrt());
    let mut sigma = 0.0;
    for _ in 0..POWER_ITERATIONS {
        // y = A x, x = A^T y.
        y.iter_mut().for_each(|v| *v = 0.0);
        for (c, &xc) in x.iter().enumerate() {
            for (yr, ar) in y.iter_mut().zip(&a[c * m..(c + 1) * m]) {
                *yr += ar * xc;
            }
        }
        for (c, xc) in x.iter_mut().enumerate() {
            *xc = dot(&a[c * m..(c + 1) * m], y);
        }
        // ||A^T A x|| for unit x tends to sigma_max^2.
        let norm = x.iter().map(|v| v * v).sum::<f64>().sqrt();
        if !(norm > 0.0 && norm.is_finite()) {
            return norm;
        }
        sigma = norm.sqrt();
        x.iter_mut().for_each(|v| *v /= norm);
    }
    sigma
}

/// The explicit Tikhonov least-squares operator of the column-major `m x n` matrix `a`
/// (leading dimension `m`, `n <= m`), `lambda = rel sigma_max(A)`: writes
/// `X = (A^T A + lambda^2 I)^-1 A^T` into `out` (`n x m`, column-major, leading dimension `n`)
/// and returns `lambda`. Allocates nothing.
pub(crate) fn tikhonov_operator(
    a: &[f64],
    m: usize,
    n: usize,
    rel: f64,
    ws: &mut LsqWorkspace,
    out: &mut [f64],
) -> Result<f64, LsqFailure> {
    if n > m || m > ws.m_max || n > ws.n_max || a.len() < m * n || out.len() < m * n {
        return Err(LsqFailure::Size);
    }
    if n == 0 {
        return Ok(0.0);
    }
    if a[..m * n].iter().any(|v| !v.is_finite()) {
        return Err(LsqFailure::Degenerate);
    }
    let smax = largest_singular_value(a, m, n, &mut ws.x, &mut ws.y);
    if !(smax > 0.0 && smax.is_finite()) {
        return Err(LsqFailure::Degenerate);
    }
    let lambda = rel * smax;
    let big = m + n;
    // [A; lambda I].
    let qr = &mut ws.qr[..big * n];
    for c in 0..n {
        let col = &mut qr[c * big..(c + 1) * big];
        col[..m].copy_from_slice(&a[c * m..(c + 1) * m]);
        col[m..].iter_mut().for_each(|v| *v = 0.0);
        col[m + c] = lambda;
    }
    // The factorisation reads the panel buffers of `ws` while it writes the matrix: take the
    // matrix out of the workspace meanwhile (a move, no allocation).
    let mut qr = std::mem::take(&mut ws.qr);
    householder_qr(&mut qr[..big * n], big, m, n, ws);
    ws.qr = qr;
    accumulate_q(big, m, n, ws);
    // Y = Q1 R^-T (m x n, in the top rows of `q`): Y[:, j] = (Q1[:, j] - sum_{k>j} R[j,k]
    // Y[:, k]) / R[j,j], by blocks of PANEL columns from the last (the block's coupling to the
    // later columns through the product kernel, then the small triangle column by column).
    let qr = &ws.qr[..big * n];
    let rt = &mut ws.rt[..n * n];
    for c in 0..n {
        for r in 0..=c {
            rt[r * n + c] = qr[c * big + r];
        }
        for r in c + 1..n {
            rt[r * n + c] = 0.0;
        }
    }
    let q = &mut ws.q[..big * n];
    let mut i1 = n;
    while i1 > 0 {
        let i0 = i1.saturating_sub(PANEL);
        let (head, tail) = q.split_at_mut(i1 * big);
        gemm_sub(
            m,
            n - i1,
            i1 - i0,
            tail,
            big,
            &rt[i0 * n + i1..],
            n,
            &mut head[i0 * big..],
            big,
        );
        for j in (i0..i1).rev() {
            let (left, right) = head.split_at_mut((j + 1) * big);
            let yj = &mut left[j * big..j * big + m];
            for k in j + 1..i1 {
                let r = qr[k * big + j];
                let yk = &right[(k - j - 1) * big..(k - j - 1) * big + m];
                sub_scaled(r, yk, yj);
            }
            let d = qr[j * big + j];
            for v in yj.iter_mut() {
                *v /= d;
            }
        }
        i1 = i0;
    }
    // X = Y^T.
    for c in 0..n {
        for r in 0..m {
            out[r * n + c] = q[c * big + r];
        }
    }
    if out[..m * n].iter().any(|v| !v.is_finite()) {
        return Err(LsqFailure::Degenerate);
    }
    Ok(lambda)
}

/// Last row (exclusive) that the reflectors of the panel from column `k0` touch in `[A; lambda I]`
/// (`m` rows of `A`, `big` rows in all): reflector `j` is nonzero in rows `j..m` and in the
/// bottom block's rows `m..=m + j` only (the `lambda` of column `j` and the fill of the earlier
/// reflectors), so the panel's reflectors end before row `m + k0 + PANEL`.
fn row_end(k0: usize, m: usize, big: usize) -> usize {
    (m + k0 + PANEL).min(big)
}

/// Blocked Householder QR in place of the `big x n` column-major `qr` whose rows `m..big` are
/// `lambda I` (`R` on and above the diagonal, the vectors below with implicit unit diagonal,
/// the scalars in `ws.tau`), the trailing columns updated by the compact WY form
/// `C -= V T^T V^T C` through the product kernel.
fn householder_qr(qr: &mut [f64], big: usize, m: usize, n: usize, ws: &mut LsqWorkspace) {
    let mut k0 = 0;
    while k0 < n {
        let nb = PANEL.min(n - k0);
        let re = row_end(k0, m, big);
        // The panel, column by column.
        for j in k0..k0 + nb {
            let col = &mut qr[j * big..(j + 1) * big];
            let alpha = col[j];
            let sigma = dot(&col[j + 1..re], &col[j + 1..re]);
            let tau = if sigma == 0.0 {
                0.0
            } else {
                let beta = -alpha.signum() * (alpha * alpha + sigma).sqrt();
                let scale = 1.0 / (alpha - beta);
                col[j + 1..re].iter_mut().for_each(|v| *v *= scale);
                col[j] = beta;
                (beta - alpha) / beta
            };
            ws.tau[j] = tau;
            if tau == 0.0 {
                continue;
            }
            // Apply H_j = I - tau v v^T to the panel's later columns.
            let (left, right) = qr.split_at_mut((j + 1) * big);
            let v = &left[j * big..(j + 1) * big];
            for c in 0..k0 + nb - j - 1 {
                let cc = &mut right[c * big..(c + 1) * big];
                let s = tau * (cc[j] + dot(&v[j + 1..re], &cc[j + 1..re]));
                cc[j] -= s;
                sub_scaled(s, &v[j + 1..re], &mut cc[j + 1..re]);
            }
        }
        if k0 + nb < n {
            let rows = re - k0;
            panel_reflector(qr, big, k0, nb, rows, true, ws);
            // C -= V T^T (V^T C), C = rows k0..re of the trailing columns.
            let ncols = n - k0 - nb;
            let c = &mut qr[(k0 + nb) * big + k0..];
            apply_block(c, big, rows, ncols, k0, nb, true, ws);
        }
        k0 += nb;
    }
}

/// The explicit vectors `V` (`rows x nb`, leading dimension `rows`) and `V^T` of the panel at
/// column `k0`, and (`with_t`, else kept from the factorisation) the triangular factor `T` of
/// `H_k0 ... H_{k0+nb-1} = I - V T V^T` (LAPACK's forward, columnwise recurrence:
/// `T[0..i, i] = -tau_i T[0..i, 0..i] V^T v_i`), stored as the panel's block of `ws.t`.
fn panel_reflector(
    qr: &[f64],
    big: usize,
    k0: usize,
    nb: usize,
    rows: usize,
    with_t: bool,
    ws: &mut LsqWorkspace,
) {
    let v = &mut ws.v[..rows * nb];
    for i in 0..nb {
        let col = &qr[(k0 + i) * big + k0..(k0 + i) * big + k0 + rows];
        let vi = &mut v[i * rows..(i + 1) * rows];
        for r in 0..rows {
            vi[r] = match r.cmp(&i) {
                std::cmp::Ordering::Less => 0.0,
                std::cmp::Ordering::Equal => 1.0,
                std::cmp::Ordering::Greater => col[r],
            };
        }
    }
    let vt = &mut ws.vt[..nb * rows];
    for i in 0..nb {
        for r in 0..rows {
            vt[r * nb + i] = v[i * rows + r];
        }
    }
    let t0 = (k0 / PANEL) * PANEL * PANEL;
    let t = &mut ws.t[t0..t0 + nb * nb];
    let t_columns = if with_t { nb } else { 0 };
    for i in 0..t_columns {
        let tau = ws.tau[k0 + i];
        t[i * nb..(i + 1) * nb].iter_mut().for_each(|x| *x = 0.0);
        t[i * nb + i] = tau;
        if i == 0 {
            continue;
        }
        // z = V[:, 0..i]^T v_i (v_i is zero above row i).
        let vi = &v[i * rows..(i + 1) * rows];
        for p in 0..i {
            let vp = &v[p * rows..(p + 1) * rows];
            ws.x[p] = -tau * dot(&vp[i..], &vi[i..]);
        }
        // T[0..i, i] = T[0..i, 0..i] z (upper triangular).
        for r in 0..i {
            let mut s = 0.0;
            for p in r..i {
                s += t[p * nb + r] * ws.x[p];
            }
            t[i * nb + r] = s;
        }
    }
    let tt = &mut ws.tt[..nb * nb];
    for r in 0..nb {
        for c in 0..nb {
            tt[c * nb + r] = t[r * nb + c];
        }
    }
}

/// `C -= V T^T V^T C` (`transpose`, applying `H^T`) or `C -= V T V^T C` (applying `H`) for the
/// `rows x ncols` block `c` (leading dimension `ld`) and the panel from column `k0` of
/// [`panel_reflector`].
#[allow(clippy::too_many_arguments)]
fn apply_block(
    c: &mut [f64],
    ld: usize,
    rows: usize,
    ncols: usize,
    k0: usize,
    nb: usize,
    transpose: bool,
    ws: &mut LsqWorkspace,
) {
    let t0 = (k0 / PANEL) * PANEL * PANEL;
    if ncols == 0 {
        return;
    }
    let w = &mut ws.w[..nb * ncols];
    w.iter_mut().for_each(|x| *x = 0.0);
    gemm_add(nb, rows, ncols, &ws.vt[..nb * rows], nb, c, ld, w, nb);
    let w2 = &mut ws.w2[..nb * ncols];
    w2.iter_mut().for_each(|x| *x = 0.0);
    let t = if transpose {
        &ws.tt[..nb * nb]
    } else {
        &ws.t[t0..t0 + nb * nb]
    };
    gemm_add(nb, nb, ncols, t, nb, w, nb, w2, nb);
    gemm_sub(rows, nb, ncols, &ws.v[..rows * nb], rows, w2, nb, c, ld);
}

/// The thin `Q` (`big x n`) of [`householder_qr`] into `ws.q`: `Q = H_0 ... H_{n-1} [I; 0]`,
/// by panels from the last, each applied to the columns from its own (the earlier columns are
/// still those of `I`, which the later reflectors leave alone).
fn accumulate_q(big: usize, m: usize, n: usize, ws: &mut LsqWorkspace) {
    {
        let q = &mut ws.q[..big * n];
        q.iter_mut().for_each(|v| *v = 0.0);
        for c in 0..n {
            q[c * big + c] = 1.0;
        }
    }
    let panels = n.div_ceil(PANEL);
    for pnl in (0..panels).rev() {
        let k0 = pnl * PANEL;
        let nb = PANEL.min(n - k0);
        let re = row_end(k0, m, big);
        let rows = re - k0;
        // The panel's vectors are intact in `qr` (the trailing updates only touched later
        // columns); V and V^T again from them, T kept from the factorisation (which had no
        // trailing columns to update after the last panel, hence no T for it).
        let qr = std::mem::take(&mut ws.qr);
        panel_reflector(&qr, big, k0, nb, rows, k0 + nb >= n, ws);
        ws.qr = qr;
        let mut q = std::mem::take(&mut ws.q);
        apply_block(
            &mut q[k0 * big + k0..],
            big,
            rows,
            n - k0,
            k0,
            nb,
            false,
            ws,
        );
        ws.q = q;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DMatrix;

    /// A deterministic pseudo-random matrix with singular values `s_k` (orthogonal factors from
    /// QR of random matrices).
    fn matrix_with_spectrum(m: usize, n: usize, s: &[f64], seed: u64) -> DMatrix<f64> {
        let mut state = seed;
        let mut rnd = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 11) as f64) / ((1u64 << 53) as f64) - 0.5
        };
        let u = DMatrix::from_fn(m, n, |_, _| rnd()).qr().q();
        let v = DMatrix::from_fn(n, n, |_, _| rnd()).qr().q();
        u * DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(s)) * v.transpose()
    }

    /// The operator and its `lambda`.
    fn operator(a: &DMatrix<f64>, rel: f64) -> (DMatrix<f64>, f64) {
        let (m, n) = a.shape();
        let mut ws = LsqWorkspace::new(m, n);
        let mut out = vec![0.0; m * n];
        let lambda = tikhonov_operator(a.as_slice(), m, n, rel, &mut ws, &mut out).unwrap();
        (DMatrix::from_column_slice(n, m, &out), lambda)
    }

    /// Exact Tikhonov operator from the SVD: `V diag(s / (s^2 + lambda^2)) U^T`.
    fn svd_tikhonov(a: &DMatrix<f64>, lambda: f64) -> DMatrix<f64> {
        let svd = a.clone().svd(true, true);
        let f = svd.singular_values.map(|s| s / (s * s + lambda * lambda));
        svd.v_t.unwrap().transpose() * DMatrix::from_diagonal(&f) * svd.u.unwrap().transpose()
    }

    /// Well conditioned (singular values 1..10, several panels, a partial last panel): the
    /// operator is the pseudo-inverse to rounding, `lambda = 1e-10 sigma_max` changing it by
    /// ~1e-20 relative. Measured 4.4e-15 relative to max|pinv|.
    #[test]
    fn well_conditioned_operator_is_the_pseudo_inverse() {
        let (m, n) = (150, 75);
        let s: Vec<f64> = (0..n)
            .map(|k| 10.0 - 9.0 * k as f64 / (n - 1) as f64)
            .collect();
        let a = matrix_with_spectrum(m, n, &s, 7);
        let (x, lambda) = operator(&a, 1e-10);
        // The power iteration's sigma_max: the top singular values 10, 9.88, ... are close, so
        // it is short of 10 after its fixed count (measured 3.3 % low), harmless for lambda.
        assert!((lambda / 1e-10 - s[0]).abs() < 0.07 * s[0], "{lambda:e}");
        let pinv = a.clone().pseudo_inverse(1e-14).unwrap();
        let err = (&x - &pinv).amax() / pinv.amax();
        assert!(err < 1e-14, "relative error {err:e}");
    }

    /// Ill conditioned (singular values 1 .. 1e-16, geometric: a third of them below the
    /// regularisation): the operator matches the Tikhonov operator computed from the SVD, and
    /// agrees with the truncated-SVD pseudo-inverse (cutoff 1e-10) on data in the range of the
    /// well-resolved singular vectors.
    #[test]
    fn ill_conditioned_operator_is_the_regularised_inverse() {
        let (m, n) = (200, 96);
        let s: Vec<f64> = (0..n)
            .map(|k| 10f64.powf(-16.0 * k as f64 / (n - 1) as f64))
            .collect();
        let a = matrix_with_spectrum(m, n, &s, 11);
        let rel = 1e-10;
        let (x, lambda) = operator(&a, rel);
        // sigma_max = 1 by the power iteration (the next singular value is 0.68): measured 2.4e-4
        // low.
        assert!((lambda / rel - s[0]).abs() < 5e-4, "{lambda:e}");
        let reference = svd_tikhonov(&a, lambda);
        // Both are accurate to their backward error: the residual of the regularised normal
        // equations (A^T A + lambda^2 I) X = A^T is the same for the two (measured 3.75e-8 here,
        // 4.39e-8 for the SVD route), and they differ by the conditioning of the regularised
        // problem, about eps ||A|| / lambda = 1e-6 times a modest factor: measured 8.7e-6
        // relative to max|X| (about 1 / (2 lambda)), 5.0e-8 after multiplication by A.
        let normal = |x: &DMatrix<f64>| {
            (a.transpose() * &a * x + lambda * lambda * x - a.transpose()).amax()
        };
        let (res, res_ref) = (normal(&x), normal(&reference));
        assert!(
            res < 2.0 * res_ref,
            "normal-equation residuals {res:e} {res_ref:e}"
        );
        let err = (&x - &reference).amax() / reference.amax();
        assert!(err < 2e-5, "relative difference from the SVD route {err:e}");
        let filtered = (&a * (&x - &reference)).amax();
        assert!(filtered < 1e-7, "difference after A {filtered:e}");
        // What the fit is for: data b = A c (plus noise of 1e-13). The residual of the fit is set
        // by the rounding of the data through an explicit operator of norm ~1e10, the same for
        // both routes: measured 6.4e-9 here, 7.6e-9 by the truncated SVD (cutoff 1e-10).
        let c = nalgebra::DVector::from_fn(n, |k, _| ((k * 7 % 13) as f64 - 6.0) / 6.0);
        let mut b = &a * &c;
        for (i, v) in b.iter_mut().enumerate() {
            *v += 1e-13 * (((i * 31) % 17) as f64 - 8.0) / 8.0;
        }
        let fit_tik = &a * (&x * &b);
        let pinv = a.clone().pseudo_inverse(rel * s[0]).unwrap();
        let fit_svd = &a * (&pinv * &b);
        let res_tik = (&fit_tik - &b).amax();
        let res_svd = (&fit_svd - &b).amax();
        assert!(res_tik < 2.0 * res_svd, "residuals {res_tik:e} {res_svd:e}");
    }

    /// Bad sizes and degenerate matrices are reported, not panicked on.
    #[test]
    fn failures_are_reported() {
        let mut ws = LsqWorkspace::new(10, 5);
        let mut out = vec![0.0; 50];
        let a = vec![0.0; 50];
        assert_eq!(
            tikhonov_operator(&a, 10, 5, 1e-10, &mut ws, &mut out),
            Err(LsqFailure::Degenerate)
        );
        assert_eq!(
            tikhonov_operator(&a, 5, 10, 1e-10, &mut ws, &mut out),
            Err(LsqFailure::Size)
        );
        let mut b = vec![1.0; 50];
        b[3] = f64::NAN;
        assert_eq!(
            tikhonov_operator(&b, 10, 5, 1e-10, &mut ws, &mut out),
            Err(LsqFailure::Degenerate)
        );
    }
}
