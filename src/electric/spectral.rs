//! Spectral electric solver: Fourier–Laurent multipoles on every circle and the electrode box by
//! images (docs/spectral-electric.md, equations S1–S12).
//!
//! Outside the particles the nondimensional potential is
//!
//! ```text
//! phi~(z) = y + C + sum_k sum_n [ alpha_kn I_kn(z) + beta_kn J_kn(z) ]                       (S1)
//! ```
//!
//! (`z = x + i y`, unit applied field along `-y`, `C` one constant), where `I_kn` is the box's
//! response to the holomorphic source `(z - z_k)^-n` and `J_kn` to the antiholomorphic one
//! `conj(z - z_k)^-n`: sums over the four image families (translations, x-mirrors, y-mirrors,
//! point reflections) of the period lattice `2W x 2H` with the parity signs of eq. S3. Every
//! regular incident mode `c_m zeta^m + d_m conj(zeta)^m` scatters at circle `j` into
//! `-K_j a_j^2m (c_m conj(zeta)^-m + d_m zeta^-m)` (eq. S2, as in `multipole.rs`); the incident
//! coefficients at `j` come from the re-expansion of every family through the lattice sums
//! `G_p(D) = sum_L (D + L)^-p` (eq. S5), which are evaluated as near images directly plus a
//! Taylor expansion of the far images with far sums precomputed once per box (eqs. S6–S8). The
//! conditionally convergent `p = 2` term is fixed by the periodic dipole sum (eq. S4). The DEP
//! force and torque follow in closed form from the incident coefficients (eqs. S10, S11).

use super::assembly::C64;
use super::stress::DepLoad;
use crate::error::{Error, Result};
use crate::krylov::{norm, Gmres};
use crate::stats::SolveStats;
use nalgebra::Vector2;
use std::f64::consts::PI;

const ZERO: C64 = C64 { re: 0.0, im: 0.0 };
const ONE: C64 = C64 { re: 1.0, im: 0.0 };

/// Largest accepted `max_order` (the far sums and the scaled Hankel factors are sized from it).
pub const MAX_ORDER_LIMIT: usize = 128;
/// Unknown count up to which the multiple-scattering system is solved by dense LU; above it by
/// GMRES with a block-diagonal preconditioner (eq. S12; crossover measured in the benchmark).
const DIRECT_LIMIT: usize = 96;
/// GMRES restart length.
const RESTART: usize = 60;
/// GMRES iteration cap (over all restarts).
const MAX_ITERATIONS: usize = 600;
/// The near images are those of the `(2 mx + 1) x (2 ny + 1)` lattice cells around the box; the
/// first far image is at least this many box diagonals away, so that the Taylor expansion of the
/// far part (eq. S7) converges at least as fast as `(1/2.8)^r`.
const FAR_FACTOR: f64 = 2.8;
/// Orders added to the truncation rule `ln(tol) / (2 ln lambda)` (eq. S9): with it the measured
/// load errors stay 1.2 to 500 times below the tolerance, except near contact with `|K| -> 1`
/// (up to 2.9 times above it at gap 0.05a, `|K| = 0.9998`; docs/spectral-electric.md).
const ORDER_MARGIN: usize = 1;
/// Taylor terms of the far part kept at most (eq. S7).
const MAX_TAYLOR: usize = 160;
/// Absolute size (relative to O(1) scaled coefficients) below which a lattice-sum contribution
/// is dropped in the field evaluations ([`SpectralElectric::potential`], `field`).
const NEGLIGIBLE: f64 = 1e-19;
/// In the solve the threshold is `LATTICE_CUT * tolerance` (at least [`NEGLIGIBLE`]): an
/// absolute error `eps` of the scaled operator entries changes the loads by about `eps / |F|`
/// relative, and `|F|` is rarely below 1e-3 of the `O(1)` field scale.
const LATTICE_CUT: f64 = 1e-4;

/// Accuracy options of [`SpectralElectric`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpectralOptions {
    /// Target relative error of the DEP loads (force relative to its magnitude, torque relative
    /// to `|F| a`). It sets each particle's multipole order by the truncation rule (eq. S9); the
    /// linear system is solved to `tolerance / 100`. Must lie in `[1e-14, 0.1]`.
    pub tolerance: f64,
    /// Cap on the multipole order of any particle, `1..=128`. Near contact the rule may ask for
    /// more; then the order is capped and [`SpectralElectric::truncation_estimate`] reports the
    /// expected error.
    pub max_order: usize,
}

impl Default for SpectralOptions {
    fn default() -> Self {
        SpectralOptions {
            tolerance: 1e-6,
            max_order: 64,
        }
    }
}

/// The outer boundary of the spectral electric problem.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SpectralDomain {
    /// The electrode box `[-half_width, half_width] x [-half_height, half_height]`: electrodes
    /// `y = +-half_height` at potential `+-half_height` (unit field along `-y`), insulating walls
    /// `x = +-half_width` (as `ElectricBoundary::ElectrodeBox`).
    ElectrodeBox {
        /// Half the box width `W/2` (nondimensional).
        half_width: f64,
        /// Half the box height `H/2` (nondimensional).
        half_height: f64,
    },
    /// An unbounded fluid with the uniform unit field along `-y` (`phi~ -> y` far away).
    Unbounded,
}

/// Image families (eq. S3): index and the coset `c_f + L` of their image points.
const TRANSLATION: usize = 0;
const POINT: usize = 1;
const X_MIRROR: usize = 2;
const Y_MIRROR: usize = 3;

/// The image lattice of the electrode box: near image offsets and far sums per family.
#[derive(Debug, Clone)]
struct Lattice {
    /// Near coset points `q = c_f + L` of each family, symmetric under `q -> -q`.
    near: [Vec<C64>; 4],
    /// Distance of the nearest far coset point.
    rho: [f64; 4],
    /// `T_s rho^s = rho^s sum_{far q} q^-s` (row-first for `s = 2`), index `s`; real, 0 for odd
    /// `s` (eq. S8).
    far: [Vec<f64>; 4],
    /// `max_s |far[f][s]|`.
    far_max: [f64; 4],
    /// `1/k`, `k = 0..=MAX_TAYLOR + 2` (the binomial recursion of eq. S7 without divisions).
    reciprocal: Vec<f64>,
    /// `pi / (W H)`: the uniform-field response to a dipole (eq. S4).
    dipole_field: f64,
}

/// `ln(k!)` for `k = 0..=n`.
fn log_factorials(n: usize) -> Vec<f64> {
    let mut v = vec![0.0; n + 1];
    for k in 1..=n {
        v[k] = v[k - 1] + (k as f64).ln();
    }
    v
}

/// Bernoulli numbers `B_2j / (2j)!`, `j = 1..=8` (Euler–Maclaurin tail of eq. S8).
const BERNOULLI_OVER_FACTORIAL: [f64; 8] = [
    1.0 / 6.0 / 2.0,
    -1.0 / 30.0 / 24.0,
    1.0 / 42.0 / 720.0,
    -1.0 / 30.0 / 40320.0,
    5.0 / 66.0 / 3628800.0,
    -691.0 / 2730.0 / 479001600.0,
    7.0 / 6.0 / 87178291200.0,
    -3617.0 / 510.0 / 20922789888000.0,
];

/// `sum_{m >= n0} (sigma / (m + beta))^s` for `s >= 2` by direct terms and the Euler–Maclaurin
/// tail (eq. S8). `|m + beta| >= sigma` for every term, so nothing overflows.
fn tail_sum(s: usize, beta: C64, n0: i64, sigma: f64) -> C64 {
    const DIRECT: i64 = 32;
    let mut sum = ZERO;
    let si = s as i32;
    for m in n0..n0 + DIRECT {
        sum += (C64::new(sigma, 0.0) / (beta + m as f64)).powi(si);
    }
    let z1 = beta + (n0 + DIRECT) as f64;
    let lead = (C64::new(sigma, 0.0) / z1).powi(si);
    if lead.norm() < 1e-300 {
        return sum;
    }
    let mut corr = z1 / (s as f64 - 1.0) + 0.5;
    // (s)_{2j-1} z1^-(2j-1), rising factorial.
    let mut rising = s as f64;
    let mut zpow = ONE / z1;
    let inv2 = ONE / (z1 * z1);
    let mut last = f64::INFINITY;
    for (j, b) in BERNOULLI_OVER_FACTORIAL.iter().enumerate() {
        let term = *b * rising * zpow;
        if term.norm() > last {
            break;
        }
        last = term.norm();
        corr += term;
        let k = (2 * j + 1) as f64; // next: (s)_{2j+1} = (s)_{2j-1} (s + 2j - 1)(s + 2j)
        rising *= (s as f64 + k) * (s as f64 + k + 1.0);
        zpow *= inv2;
    }
    sum + lead * corr
}

/// `rho^s sum_m (x + i y + 2 m W)^-s` for even `s >= 2` and `|y|` away from 0, from the
/// exponential series of the derivatives of `cot` (eq. S8).
fn row_sum(s: usize, x: f64, y: f64, width: f64, rho: f64, log_fact: &[f64]) -> C64 {
    // R_s(z) = R_s(-z) for even s: evaluate at Im z > 0.
    let (x, y) = if y < 0.0 { (-x, -y) } else { (x, y) };
    let sf = s as f64;
    let base = sf * (PI * rho / width).ln() - log_fact[s - 1];
    let decay = PI * y / width;
    let peak = ((sf - 1.0) / decay).max(1.0);
    let mut sum = ZERO;
    let mut largest = 0.0f64;
    let mut k = 1usize;
    loop {
        let kf = k as f64;
        let log_mag = base + (sf - 1.0) * kf.ln() - decay * kf;
        let mag = log_mag.exp();
        largest = largest.max(mag);
        let phase = PI * kf * x / width;
        sum += C64::new(mag * phase.cos(), mag * phase.sin());
        if (kf > peak && (mag <= 1e-20 * largest || mag < 1e-300)) || k > 100_000 {
            break;
        }
        k += 1;
    }
    // (-i)^s = (-1)^(s/2) for even s.
    if (s / 2) % 2 == 1 {
        -sum
    } else {
        sum
    }
}

impl Lattice {
    fn new(width: f64, height: f64, s_max: usize) -> Lattice {
        let diag = width.hypot(height);
        let cells = |period: f64| -> i64 {
            // smallest m >= 1 with (2 m + 2) period >= FAR_FACTOR diag
            (((FAR_FACTOR * diag / period - 2.0) / 2.0).ceil() as i64).max(1)
        };
        let (mx, ny) = (cells(width), cells(height));
        let coset = [
            C64::new(0.0, 0.0),
            C64::new(width, height),
            C64::new(width, 0.0),
            C64::new(0.0, height),
        ];
        let log_fact = log_factorials(s_max + 1);
        let mut near: [Vec<C64>; 4] = Default::default();
        let mut rho = [0.0; 4];
        let mut far: [Vec<f64>; 4] = Default::default();
        let mut far_max = [0.0; 4];
        let x_near = (2 * mx + 1) as f64 * width * (1.0 + 1e-12);
        let y_near = (2 * ny + 1) as f64 * height * (1.0 + 1e-12);
        for f in 0..4 {
            let (cx, cy) = (coset[f].re, coset[f].im);
            // index ranges of the near columns x_m = cx + 2 m W and rows y_n = cy + 2 n H
            let m_range = index_range(cx, 2.0 * width, x_near);
            let n_range = index_range(cy, 2.0 * height, y_near);
            for n in n_range.0..=n_range.1 {
                for m in m_range.0..=m_range.1 {
                    near[f].push(C64::new(
                        cx + 2.0 * m as f64 * width,
                        cy + 2.0 * n as f64 * height,
                    ));
                }
            }
            let first_far_x = (cx + 2.0 * (m_range.1 + 1) as f64 * width).abs();
            let first_far_y = (cy + 2.0 * (n_range.1 + 1) as f64 * height).abs();
            rho[f] = first_far_x.min(first_far_y);
            far[f] = far_sums(
                width, height, cx, cy, m_range, n_range, rho[f], s_max, &log_fact,
            );
            far_max[f] = far[f].iter().fold(0.0f64, |a, &b| a.max(b.abs()));
        }
        Lattice {
            reciprocal: (0..=MAX_TAYLOR + 2)
                .map(|k| if k == 0 { 0.0 } else { 1.0 / k as f64 })
                .collect(),
            near,
            rho,
            far,
            far_max,
            dipole_field: PI / (width * height),
        }
    }

    /// `out[p] = scale^p G^f_p(delta) = scale^p sum_{q in c_f + Lambda} (delta + q)^-p` for
    /// `p = 1..=p_max` (row-first for `p <= 2`; without `q = 0` if `skip_origin`): near images
    /// directly (eq. S6), far images by the Taylor series (eq. S7).
    fn sums(
        &self,
        f: usize,
        delta: C64,
        scale: f64,
        skip_origin: bool,
        negligible: f64,
        out: &mut [C64],
    ) {
        for v in out.iter_mut() {
            *v = ZERO;
        }
        near_sums(&self.near[f], delta, scale, skip_origin, negligible, out);
        let rho = self.rho[f];
        let t = -delta / rho;
        let at = t.norm();
        let ratio = scale / rho;
        let far = &self.far[f];
        let tmax = self.far_max[f].max(1e-300);
        let s_max = far.len() - 1;
        let mut rp = 1.0;
        let mut growth = 1.0;
        for (p, out_p) in out.iter_mut().enumerate().skip(1) {
            rp *= ratio;
            growth /= 1.0 - at;
            if rp * tmax * growth < negligible {
                break;
            }
            // Only even p + r contribute (odd far sums vanish): start at the first even s and
            // step r by 2, C(p+r+1, r+2) = C(p+r-1, r) (p+r)(p+r+1) / ((r+1)(r+2)).
            let mut r = p % 2;
            let (mut binom, mut tr, mut trn) = if r == 0 {
                (1.0, ONE, 1.0)
            } else {
                (p as f64, t, at)
            };
            let (t2, at2) = (t * t, at * at);
            let mut sum = ZERO;
            while r <= MAX_TAYLOR && p + r <= s_max {
                sum += binom * far[p + r] * tr;
                let (a, b) = ((p + r) as f64, (p + r + 1) as f64);
                binom *= a * b * self.reciprocal[r + 1] * self.reciprocal[r + 2];
                tr *= t2;
                trn *= at2;
                r += 2;
                // Past the peak of C(p+r-1, r) |t|^r the terms only fall.
                if (p + r) as f64 * at < (r + 1) as f64
                    && binom * trn * tmax * rp < 0.1 * negligible
                {
                    break;
                }
            }
            *out_p += rp * sum;
        }
    }
}

/// Accumulates `out[p] += sum_{q in near} (scale / (delta + q))^p`.
fn near_sums(
    near: &[C64],
    delta: C64,
    scale: f64,
    skip_origin: bool,
    negligible: f64,
    out: &mut [C64],
) {
    let p_max = out.len() - 1;
    for &q in near {
        if skip_origin && q.re == 0.0 && q.im == 0.0 {
            continue;
        }
        let w = C64::new(scale, 0.0) / (delta + q);
        let mut pw = w;
        for v in out[1..=p_max].iter_mut() {
            *v += pw;
            pw *= w;
            // Terms below `negligible` multiply O(1) scaled coefficients (eq. S6b): drop the rest.
            if pw.norm_sqr() < negligible * negligible {
                break;
            }
        }
    }
}

/// Index range `[lo, hi]` of `c + m period` with `|c + m period| <= limit`.
fn index_range(c: f64, period: f64, limit: f64) -> (i64, i64) {
    let lo = ((-limit - c) / period).ceil() as i64;
    let hi = ((limit - c) / period).floor() as i64;
    (lo, hi)
}

/// Far sums `rho^s sum_{far q} q^-s` of one coset for `s = 0..=s_max` (eq. S8): far rows by the
/// exponential series of `cot` derivatives, the far parts of the near rows by Euler–Maclaurin.
/// Odd `s` vanish (the coset and the near set are symmetric under `q -> -q`); the rest is real
/// (symmetric under conjugation).
#[allow(clippy::too_many_arguments)]
fn far_sums(
    width: f64,
    height: f64,
    cx: f64,
    cy: f64,
    m_range: (i64, i64),
    n_range: (i64, i64),
    rho: f64,
    s_max: usize,
    log_fact: &[f64],
) -> Vec<f64> {
    let mut out = vec![0.0; s_max + 1];
    let sigma = rho / (2.0 * width);
    for s in (2..=s_max).step_by(2) {
        let mut total = ZERO;
        // Near rows: the columns beyond the near ones, both sides.
        for n in n_range.0..=n_range.1 {
            let y = cy + 2.0 * n as f64 * height;
            let beta = C64::new(cx, y) / (2.0 * width);
            total += tail_sum(s, beta, m_range.1 + 1, sigma);
            // sum_{m <= lo - 1} (cx + 2 m W + i y)^-s = sum_{m' >= 1 - lo} (m' - beta)^-s (s even)
            total += tail_sum(s, -beta, 1 - m_range.0, sigma);
        }
        // Far rows, outwards until negligible.
        for dir in [1i64, -1] {
            let mut n = if dir > 0 {
                n_range.1 + 1
            } else {
                n_range.0 - 1
            };
            loop {
                let y = cy + 2.0 * n as f64 * height;
                let row = row_sum(s, cx, y, width, rho, log_fact);
                total += row;
                if row.norm() < 1e-22 || n.abs() > 1_000_000 {
                    break;
                }
                n += dir;
            }
        }
        out[s] = total.re;
    }
    out
}

/// Per-pair data layout: the four combined Hankel sequences `S_even, S_odd, D_even, D_odd`
/// (`S = HH + HA`, `D = HH - HA`, eqs. S6b, S6c) of an ordered pair, each of length
/// `reach + 1` (index `p`).
const SEQUENCES: usize = 4;

/// The multiple-scattering operator of one configuration: geometry, orders and the per-pair
/// Hankel sequences (read-only during the iterations).
#[derive(Debug, Clone)]
struct System {
    lattice: Option<Lattice>,
    radii: Vec<f64>,
    centers: Vec<C64>,
    cm: Vec<C64>,
    orders: Vec<usize>,
    /// Unknown offset of each particle: `[A_j (M_j), B_j (M_j)]` at `offsets[j]`.
    offsets: Vec<usize>,
    unknowns: usize,
    /// Factored binomials `C(n+m-1, m) = gamma_p / (mu_m nu_n)` (eq. S6b): `gamma_p =
    /// (p-1)!/kappa^p`, `inv_mu[m] = kappa^m/m!`, `inv_nu[n] = kappa^n/(n-1)!`.
    gamma: Vec<f64>,
    inv_mu: Vec<f64>,
    inv_nu: Vec<f64>,
    /// The sequences of every ordered pair `(j, k)`, packed: sequence `s` at
    /// `pair_base[j N + k] + s (pair_reach[j N + k] + 1) + p`; sized for the worst case
    /// `N^2 SEQUENCES stride`.
    pair_seq: Vec<C64>,
    /// Per ordered pair: the largest `p` whose lattice sums are not negligible (the Hankel
    /// blocks are truncated to `n + m <= p`).
    pair_reach: Vec<usize>,
    /// Start of each ordered pair's four sequences in `pair_seq`; each sequence has
    /// `pair_reach + 1` entries (index `p`), so the pairs are packed.
    pair_base: Vec<usize>,
    /// Longest sequence, `2 max_order + 2` (`p = 0..stride`).
    stride: usize,
    /// Stride of the per-particle incident coefficient arrays (`max_order + 2`).
    inc_stride: usize,
}

impl System {
    fn count(&self) -> usize {
        self.radii.len()
    }

    /// Scaled incident coefficients `c_jm a_j^m`, `d_jm a_j^m` (`m = 1..=M_j + extra`, index
    /// `j inc_stride + m`) of the multipoles `input`, without the applied field (eqs. S6, S4).
    fn incident(
        &self,
        input: &[C64],
        c_out: &mut [C64],
        d_out: &mut [C64],
        extra: usize,
        u_a: &mut [C64],
        u_b: &mut [C64],
    ) {
        let np = self.count();
        let is = self.inc_stride;
        for v in c_out[..np * is].iter_mut() {
            *v = ZERO;
        }
        for v in d_out[..np * is].iter_mut() {
            *v = ZERO;
        }
        for j in 0..np {
            let mj = self.orders[j] + extra;
            let aj = self.radii[j];
            let (cj, dj) = (
                &mut c_out[j * is..(j + 1) * is],
                &mut d_out[j * is..(j + 1) * is],
            );
            for k in 0..np {
                let (ok, ak) = (self.offsets[k], self.radii[k]);
                let mk_all = self.orders[k];
                let reach = self.pair_reach[j * np + k];
                if reach < 2 {
                    continue;
                }
                let mk = mk_all.min(reach - 1);
                let s = aj + ak;
                let (ra, rb) = (aj / s, ak / s);
                // u_n = (a_k/s)^n kappa^n/(n-1)! x_n
                let mut pw = 1.0;
                for n in 1..=mk {
                    pw *= rb;
                    let f = pw * self.inv_nu[n];
                    let (ua, ub) = (f * input[ok + n - 1], f * input[ok + mk_all + n - 1]);
                    // s_n = u_a + conj(u_b), d_n = u_a - conj(u_b) (eq. S6c)
                    u_a[n] = ua + ub.conj();
                    u_b[n] = ua - ub.conj();
                }
                let (base, len) = (self.pair_base[j * np + k], reach + 1);
                let seq = &self.pair_seq[base..base + SEQUENCES * len];
                let mut po = 1.0;
                for m in 1..=mj.min(reach - 1) {
                    po *= ra;
                    let odd = m % 2;
                    // n + m <= reach
                    let nk = mk.min(reach - m);
                    let sq = &seq[odd * len + m + 1..odd * len + m + nk + 1];
                    let dq = &seq[(2 + odd) * len + m + 1..(2 + odd) * len + m + nk + 1];
                    // X + Y = sum S Re(s) + i D Im(s), X - Y = sum D Re(d) + i S Im(d), with
                    // X = c-row sum, Y = conj(d-row sum) (eq. S6c): 8 real products per term.
                    let (mut pr, mut pi, mut mr, mut mi) = (0.0, 0.0, 0.0, 0.0);
                    for ((sv, dv), (su, du)) in
                        sq.iter().zip(dq).zip(u_a[1..=nk].iter().zip(&u_b[1..=nk]))
                    {
                        pr += sv.re * su.re - dv.im * su.im;
                        pi += sv.im * su.re + dv.re * su.im;
                        mr += dv.re * du.re - sv.im * du.im;
                        mi += dv.im * du.re + sv.re * du.im;
                    }
                    let ac = 0.5 * C64::new(pr + mr, pi + mi);
                    let ad = 0.5 * C64::new(pr - mr, -(pi - mi));
                    let f = if odd == 1 { -po } else { po } * self.inv_mu[m];
                    cj[m] += f * ac;
                    dj[m] += f * ad;
                }
            }
        }
        if let Some(lat) = &self.lattice {
            // Eq. S4: c_j1 += (pi/WH)(alpha_k1 - beta_k1), d_j1 -= the same, summed over k.
            let mut dip = ZERO;
            for k in 0..np {
                let (ok, mk) = (self.offsets[k], self.orders[k]);
                dip += self.radii[k] * (input[ok] - input[ok + mk]);
            }
            dip *= lat.dipole_field;
            for j in 0..np {
                c_out[j * is + 1] += self.radii[j] * dip;
                d_out[j * is + 1] -= self.radii[j] * dip;
            }
        }
    }

    /// `output = L input`, the operator of eq. S2: `A_jm + K_j d_jm`, `B_jm + K_j c_jm`.
    #[allow(clippy::too_many_arguments)]
    fn apply(
        &self,
        input: &[C64],
        output: &mut [C64],
        c_tmp: &mut [C64],
        d_tmp: &mut [C64],
        u_a: &mut [C64],
        u_b: &mut [C64],
    ) {
        self.incident(input, c_tmp, d_tmp, 0, u_a, u_b);
        let is = self.inc_stride;
        for j in 0..self.count() {
            let (o, mj, k) = (self.offsets[j], self.orders[j], self.cm[j]);
            for m in 1..=mj {
                output[o + m - 1] = input[o + m - 1] + k * d_tmp[j * is + m];
                output[o + mj + m - 1] = input[o + mj + m - 1] + k * c_tmp[j * is + m];
            }
        }
    }

    /// Writes the block `(j, k)` of `L` into the row-major matrix `mat` of leading dimension
    /// `ld`, rows from `row0`, columns from `col0` (the same entries as [`System::apply`]).
    fn block(&self, j: usize, k: usize, mat: &mut [C64], ld: usize, row0: usize, col0: usize) {
        let np = self.count();
        let (mj, mk) = (self.orders[j], self.orders[k]);
        let (aj, ak, kj) = (self.radii[j], self.radii[k], self.cm[j]);
        let s = aj + ak;
        let reach = self.pair_reach[j * np + k];
        let (base, len) = (self.pair_base[j * np + k], reach + 1);
        let seq = &self.pair_seq[base..base + SEQUENCES * len];
        let mut po = 1.0;
        // Entries with n + m > reach are negligible (not stored), as in `incident`.
        for m in 1..=mj.min(reach.max(1) - 1) {
            po *= aj / s;
            let odd = m % 2;
            let fo = if odd == 1 { -po } else { po } * self.inv_mu[m];
            let ra = row0 + m - 1; // A row (eq: A + K d)
            let rb = row0 + mj + m - 1; // B row (eq: B + K c)
            let mut pw = 1.0;
            for n in 1..=mk.min(reach - m) {
                pw *= ak / s;
                let f = kj * (fo * pw * self.inv_nu[n]);
                let (sv, dv) = (seq[odd * len + n + m], seq[(2 + odd) * len + n + m]);
                let (h, g) = (0.5 * (sv + dv), 0.5 * (sv - dv));
                let (ca, cb) = (col0 + n - 1, col0 + mk + n - 1);
                mat[ra * ld + ca] += f * g.conj();
                mat[ra * ld + cb] += f * h.conj();
                mat[rb * ld + ca] += f * h;
                mat[rb * ld + cb] += f * g;
            }
        }
        if let Some(lat) = &self.lattice {
            let r = kj * (aj * ak * lat.dipole_field);
            let (ra, rb, ca, cb) = (row0, row0 + mj, col0, col0 + mk);
            mat[rb * ld + ca] += r;
            mat[rb * ld + cb] -= r;
            mat[ra * ld + ca] -= r;
            mat[ra * ld + cb] += r;
        }
        if j == k {
            for i in 0..2 * mj {
                mat[(row0 + i) * ld + col0 + i] += ONE;
            }
        }
    }
}

/// In-place LU factorisation with partial pivoting of the row-major `n x n` matrix `a`.
fn lu_factor(a: &mut [C64], n: usize, piv: &mut [usize]) -> Result<()> {
    for col in 0..n {
        let mut best = col;
        let mut best_abs = a[col * n + col].norm();
        for r in col + 1..n {
            let v = a[r * n + col].norm();
            if v > best_abs {
                best = r;
                best_abs = v;
            }
        }
        if !(best_abs > 0.0 && best_abs.is_finite()) {
            return Err(Error::Solver(
                "spectral electric: the multiple-scattering system is singular".into(),
            ));
        }
        piv[col] = best;
        if best != col {
            for c in 0..n {
                a.swap(col * n + c, best * n + c);
            }
        }
        let inv = ONE / a[col * n + col];
        for r in col + 1..n {
            let l = a[r * n + col] * inv;
            a[r * n + col] = l;
            if l != ZERO {
                let (top, bottom) = a.split_at_mut(r * n);
                let pivot_row = &top[col * n + col + 1..col * n + n];
                for (x, &u) in bottom[col + 1..n].iter_mut().zip(pivot_row) {
                    *x -= l * u;
                }
            }
        }
    }
    Ok(())
}

/// Solves `LU x = b` in place (`b` becomes `x`).
fn lu_solve(a: &[C64], n: usize, piv: &[usize], b: &mut [C64]) {
    for (i, &p) in piv.iter().enumerate().take(n) {
        b.swap(i, p);
    }
    for i in 0..n {
        let mut s = b[i];
        for c in 0..i {
            s -= a[i * n + c] * b[c];
        }
        b[i] = s;
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for c in i + 1..n {
            s -= a[i * n + c] * b[c];
        }
        b[i] = s / a[i * n + i];
    }
}

/// The spectral solver of the electric problem for circles in the electrode box or in an
/// unbounded fluid: exact for circles up to the truncation of the multipole series
/// (docs/spectral-electric.md).
///
/// ```
/// use acdep::electric::spectral::{SpectralDomain, SpectralElectric, SpectralOptions};
/// use acdep::electric::DepLoad;
/// use nalgebra::{Complex, Vector2};
/// let domain = SpectralDomain::ElectrodeBox { half_width: 10.0, half_height: 10.0 };
/// let mut solver = SpectralElectric::new(domain, &[1.0, 1.0], SpectralOptions::default()).unwrap();
/// let centers = [Vector2::new(0.0, -1.25), Vector2::new(0.0, 1.25)];
/// solver.solve(&centers, &[Complex::new(0.5, 0.0); 2]).unwrap();
/// let mut loads = [DepLoad::default(); 2];
/// solver.dep_loads(&mut loads);
/// // shared/reference/box-dep-fem.md: K = 0.5, d = 2.5a, t = 0: F1y = +0.136391
/// assert!((loads[0].force.y - 0.136391).abs() < 2e-6);
/// ```
#[derive(Debug, Clone)]
pub struct SpectralElectric {
    domain: SpectralDomain,
    options: SpectralOptions,
    sys: System,
    lambda: Vec<f64>,
    /// Lattice-sum scratch: 4 families x stride.
    family_sums: Vec<C64>,
    /// Solution `[A_j (M_j), B_j (M_j)]` per particle (scaled multipoles `alpha_jn / a_j^n`).
    x: Vec<C64>,
    rhs: Vec<C64>,
    /// Scaled incident coefficients `c_jm a_j^m`, `d_jm a_j^m` of the solution, applied field
    /// included, `m = 1..=M_j + 1`, index `j inc_stride + m`.
    inc_c: Vec<C64>,
    inc_d: Vec<C64>,
    /// Constant part of the incident potential at each centre (the interior potential).
    inc_const: Vec<C64>,
    u_a: Vec<C64>,
    u_b: Vec<C64>,
    /// Dense LU (small systems) and the block-diagonal preconditioner (GMRES).
    dense: Vec<C64>,
    pivots: Vec<usize>,
    blocks: Vec<C64>,
    block_pivots: Vec<usize>,
    /// GMRES workspace (sized for the iterative case only).
    gmres: Gmres<C64>,
    /// The operator applied to the direct solution (its residual).
    work: Vec<C64>,
    c_tmp: Vec<C64>,
    d_tmp: Vec<C64>,
    /// Potential constant `C` of eq. S1.
    constant: C64,
    truncation: f64,
    last: SolveStats,
    solved: bool,
}

impl SpectralElectric {
    /// Precomputes the box's lattice sums and allocates every workspace for `radii.len()`
    /// particles (radii nondimensional, positive).
    pub fn new(domain: SpectralDomain, radii: &[f64], options: SpectralOptions) -> Result<Self> {
        if radii.is_empty() {
            return Err(Error::config(
                "particles",
                "at least one particle is required",
            ));
        }
        for (i, &a) in radii.iter().enumerate() {
            if !(a.is_finite() && a > 0.0) {
                return Err(Error::config(
                    format!("particles[{i}].radius"),
                    format!("must be finite and positive (got {a})"),
                ));
            }
        }
        if !(options.tolerance.is_finite() && (1e-14..=0.1).contains(&options.tolerance)) {
            return Err(Error::config(
                "solver.spectral_tolerance",
                format!("must lie in [1e-14, 0.1] (got {})", options.tolerance),
            ));
        }
        if !(1..=MAX_ORDER_LIMIT).contains(&options.max_order) {
            return Err(Error::config(
                "solver.spectral_max_order",
                format!(
                    "must lie in 1..={MAX_ORDER_LIMIT} (got {})",
                    options.max_order
                ),
            ));
        }
        let mo = options.max_order;
        let stride = 2 * mo + 2;
        let lattice = match domain {
            SpectralDomain::ElectrodeBox {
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
                        format!(
                            "box half-width and half-height must be finite and positive (got {half_width}, {half_height})"
                        ),
                    ));
                }
                let amax = radii.iter().fold(0.0f64, |a, &b| a.max(b));
                if half_width <= amax || half_height <= amax {
                    return Err(Error::config(
                        "domain",
                        format!(
                            "the box (half-size {half_width} x {half_height}) cannot hold a particle of radius {amax}"
                        ),
                    ));
                }
                Some(Lattice::new(
                    2.0 * half_width,
                    2.0 * half_height,
                    stride + MAX_TAYLOR,
                ))
            }
            SpectralDomain::Unbounded => None,
        };
        let np = radii.len();
        let kappa = (stride as f64 / std::f64::consts::E).max(1.0);
        let lf = log_factorials(stride + 1);
        let lk = kappa.ln();
        let gamma: Vec<f64> = (0..=stride)
            .map(|p| {
                if p == 0 {
                    0.0
                } else {
                    (lf[p - 1] - p as f64 * lk).exp()
                }
            })
            .collect();
        let inv_mu: Vec<f64> = (0..=stride)
            .map(|m| (m as f64 * lk - lf[m]).exp())
            .collect();
        let inv_nu: Vec<f64> = (0..=stride)
            .map(|n| {
                if n == 0 {
                    0.0
                } else {
                    (n as f64 * lk - lf[n - 1]).exp()
                }
            })
            .collect();
        let n_max = 2 * np * mo;
        let dense_n = n_max.min(DIRECT_LIMIT);
        let iterative = n_max > DIRECT_LIMIT;
        let inc_stride = mo + 2;
        let sys = System {
            lattice,
            radii: radii.to_vec(),
            centers: vec![ZERO; np],
            cm: vec![ZERO; np],
            orders: vec![0; np],
            offsets: vec![0; np + 1],
            unknowns: 0,
            gamma,
            inv_mu,
            inv_nu,
            pair_seq: vec![ZERO; np * np * SEQUENCES * stride],
            pair_reach: vec![0; np * np],
            pair_base: vec![0; np * np],
            stride,
            inc_stride,
        };
        Ok(SpectralElectric {
            domain,
            options,
            sys,
            lambda: vec![0.0; np],
            family_sums: vec![ZERO; 4 * stride],
            x: vec![ZERO; n_max],
            rhs: vec![ZERO; n_max],
            inc_c: vec![ZERO; np * inc_stride],
            inc_d: vec![ZERO; np * inc_stride],
            inc_const: vec![ZERO; np],
            u_a: vec![ZERO; mo + 2],
            u_b: vec![ZERO; mo + 2],
            dense: vec![ZERO; dense_n * dense_n],
            pivots: vec![0; dense_n],
            blocks: if iterative {
                vec![ZERO; np * 4 * mo * mo]
            } else {
                Vec::new()
            },
            block_pivots: if iterative {
                vec![0; n_max]
            } else {
                Vec::new()
            },
            gmres: Gmres::new(RESTART, if iterative { n_max } else { 0 }),
            work: vec![ZERO; n_max],
            c_tmp: vec![ZERO; np * inc_stride],
            d_tmp: vec![ZERO; np * inc_stride],
            constant: ZERO,
            truncation: 0.0,
            last: SolveStats::default(),
            solved: false,
        })
    }

    /// Multipole order of each particle in the last solve (eq. S9).
    pub fn orders(&self) -> &[usize] {
        &self.sys.orders
    }

    /// Estimated relative truncation error of the loads of the last solve,
    /// `max_j lambda_j^(2 M_j)` with `lambda_j` the convergence ratio of particle `j` (eq. S9);
    /// above the tolerance only where the order cap was reached.
    pub fn truncation_estimate(&self) -> f64 {
        self.truncation
    }

    /// Statistics of the last solve: iterations (GMRES; 1 for the direct solve) and the
    /// relative residual of the multiple-scattering system.
    pub fn stats(&self) -> SolveStats {
        self.last
    }

    /// Checks a configuration: counts, finiteness, `|K| <= 1`, inside the box, no overlap.
    fn validate(&self, centers: &[Vector2<f64>], cm: &[C64]) -> Result<()> {
        let np = self.sys.count();
        if centers.len() != np || cm.len() != np {
            return Err(Error::State(format!(
                "spectral electric: {np} particles were set up, got {} centres and {} CM factors",
                centers.len(),
                cm.len()
            )));
        }
        for i in 0..np {
            let (c, k) = (centers[i], cm[i]);
            if !(c.x.is_finite() && c.y.is_finite()) {
                return Err(Error::State(format!(
                    "spectral electric: particle {i} has a non-finite centre ({}, {})",
                    c.x, c.y
                )));
            }
            if !(k.re.is_finite() && k.im.is_finite()) || k.norm() > 1.0 + 1e-12 {
                return Err(Error::State(format!(
                    "spectral electric: particle {i} has CM factor {k}; it must be finite with |K| <= 1"
                )));
            }
            let a = self.sys.radii[i];
            if let SpectralDomain::ElectrodeBox {
                half_width,
                half_height,
            } = self.domain
            {
                if c.x.abs() + a >= half_width || c.y.abs() + a >= half_height {
                    return Err(Error::State(format!(
                        "spectral electric: particle {i} (centre ({}, {}), radius {a}) is not strictly inside the box [-{half_width}, {half_width}] x [-{half_height}, {half_height}]",
                        c.x, c.y
                    )));
                }
            }
            for (j, &cj) in centers.iter().enumerate().take(i) {
                let d = (cj - c).norm();
                if d <= a + self.sys.radii[j] {
                    return Err(Error::State(format!(
                        "spectral electric: particles {j} and {i} overlap or touch (centre distance {d}, radii {} and {a})",
                        self.sys.radii[j]
                    )));
                }
            }
        }
        Ok(())
    }

    /// The four `delta_f` of eq. S5: the images of a source at `zk` seen from `z`.
    fn deltas(z: C64, zk: C64) -> [C64; 4] {
        [z - zk, z + zk, z + zk.conj(), z - zk.conj()]
    }

    /// Convergence ratio `lambda = s_j / a_j` of the multipoles of circle `j` (radius `aj`) due
    /// to a circle of radius `ak` at centre distance `d`: `s_j` is the distance of the limit
    /// point of the two circles' bipolar coordinates from centre `j` (eq. S9).
    fn bipolar_ratio(aj: f64, ak: f64, d: f64) -> f64 {
        let b = d * d + aj * aj - ak * ak;
        let disc = (b * b - 4.0 * d * d * aj * aj).max(0.0);
        2.0 * d * aj / (b + disc.sqrt())
    }

    /// Solves for the circles at `centers` with CM factors `cm` (unit field amplitude).
    /// Allocates nothing. Errors on overlapping circles, circles not strictly inside the box,
    /// `|K| > 1` and non-finite input.
    pub fn solve(&mut self, centers: &[Vector2<f64>], cm: &[C64]) -> Result<SolveStats> {
        self.solved = false;
        self.validate(centers, cm)?;
        let np = self.sys.count();
        for i in 0..np {
            self.sys.centers[i] = C64::new(centers[i].x, centers[i].y);
            self.sys.cm[i] = cm[i];
        }
        self.choose_orders();
        self.build_pairs();
        // Applied potential y = (z - conj z)/(2i): c_1 = -i/2, d_1 = i/2 (scaled by a_j);
        // A_j1 = -K d_1, B_j1 = -K c_1 (eq. S2).
        for j in 0..np {
            let (o, mj, a, k) = (
                self.sys.offsets[j],
                self.sys.orders[j],
                self.sys.radii[j],
                self.sys.cm[j],
            );
            for v in &mut self.rhs[o..o + 2 * mj] {
                *v = ZERO;
            }
            self.rhs[o] = -k * C64::new(0.0, 0.5 * a);
            self.rhs[o + mj] = -k * C64::new(0.0, -0.5 * a);
        }
        let n = self.sys.unknowns;
        let stats = if n <= DIRECT_LIMIT {
            self.solve_direct()?
        } else {
            let linear_tol = (0.01 * self.options.tolerance).max(1e-15);
            self.solve_gmres(linear_tol)?
        };
        if self.x[..n]
            .iter()
            .any(|v| !(v.re.is_finite() && v.im.is_finite()))
        {
            return Err(Error::Solver(
                "spectral electric: non-finite multipole coefficients".into(),
            ));
        }
        self.finish();
        self.last = stats;
        self.solved = true;
        Ok(stats)
    }

    /// Orders from the truncation rule (eq. S9): `M_j = ceil(ln(tol) / (2 ln lambda_j)) + 1`.
    fn choose_orders(&mut self) {
        let np = self.sys.count();
        let tol = self.options.tolerance;
        let mut trunc = 0.0f64;
        for j in 0..np {
            let (zj, aj) = (self.sys.centers[j], self.sys.radii[j]);
            let mut lam = 0.0f64;
            for k in 0..np {
                let ak = self.sys.radii[k];
                match &self.sys.lattice {
                    None => {
                        if k != j {
                            let d = (zj - self.sys.centers[k]).norm();
                            lam = lam.max(Self::bipolar_ratio(aj, ak, d));
                        }
                    }
                    Some(lat) => {
                        // The nearest image of k decides (lambda falls with the distance).
                        let d = Self::deltas(zj, self.sys.centers[k]);
                        let mut d2 = f64::INFINITY;
                        for (f, (near, df)) in lat.near.iter().zip(d).enumerate() {
                            for &q in near {
                                if f == TRANSLATION && k == j && q.re == 0.0 && q.im == 0.0 {
                                    continue;
                                }
                                d2 = d2.min((df + q).norm_sqr());
                            }
                        }
                        lam = lam.max(Self::bipolar_ratio(aj, ak, d2.sqrt()));
                    }
                }
            }
            let order = if lam <= 0.0 {
                2
            } else {
                (tol.ln() / (2.0 * lam.ln())).ceil().max(0.0) as usize + ORDER_MARGIN
            };
            let order = order.clamp(2.min(self.options.max_order), self.options.max_order);
            self.sys.orders[j] = order;
            self.lambda[j] = lam;
            trunc = trunc.max(lam.powi(2 * order as i32));
        }
        self.truncation = trunc;
        let mut off = 0;
        for j in 0..np {
            self.sys.offsets[j] = off;
            off += 2 * self.sys.orders[j];
        }
        self.sys.offsets[np] = off;
        self.sys.unknowns = off;
    }

    /// The combined Hankel sequences of every ordered pair (eq. S6b).
    fn build_pairs(&mut self) {
        let negligible = (LATTICE_CUT * self.options.tolerance).max(NEGLIGIBLE);
        let sys = &mut self.sys;
        let np = sys.count();
        let stride = sys.stride;
        let fs = &mut self.family_sums;
        let mut cursor = 0;
        for j in 0..np {
            for k in j..np {
                let p_max = sys.orders[j] + sys.orders[k] + 1;
                let scale = sys.radii[j] + sys.radii[k];
                let (zj, zk) = (sys.centers[j], sys.centers[k]);
                match &sys.lattice {
                    None => {
                        let out = &mut fs[0..=p_max];
                        for v in out.iter_mut() {
                            *v = ZERO;
                        }
                        if j != k {
                            near_sums(&[ZERO], zj - zk, scale, false, negligible, out);
                        }
                    }
                    Some(lat) => {
                        let d = Self::deltas(zj, zk);
                        for (f, df) in d.iter().enumerate() {
                            lat.sums(
                                f,
                                *df,
                                scale,
                                f == TRANSLATION && j == k,
                                negligible,
                                &mut fs[f * stride..f * stride + p_max + 1],
                            );
                        }
                    }
                }
                let boxed = sys.lattice.is_some();
                let families = if boxed { 4 } else { 1 };
                let mut reach = 1;
                for p in 2..=p_max {
                    if (0..families).any(|f| fs[f * stride + p].norm() > negligible) {
                        reach = p;
                    }
                }
                for (a, b, swap) in [(j, k, false), (k, j, true)] {
                    if swap && j == k {
                        continue;
                    }
                    sys.pair_reach[a * np + b] = reach;
                    let (base, len) = (cursor, reach + 1);
                    sys.pair_base[a * np + b] = base;
                    cursor += SEQUENCES * len;
                    for p in 2..=reach {
                        let sgn = if p % 2 == 0 { 1.0 } else { -1.0 };
                        // (k, j) from (j, k): G^T (-1)^p, G^P same, G^X conj, G^Y (-1)^p conj.
                        let gt = if swap { sgn * fs[p] } else { fs[p] };
                        let (gp, gx, gy) = if boxed {
                            let (gp, gx, gy) =
                                (fs[stride + p], fs[2 * stride + p], fs[3 * stride + p]);
                            if swap {
                                (gp, gx.conj(), sgn * gy.conj())
                            } else {
                                (gp, gx, gy)
                            }
                        } else {
                            (ZERO, ZERO, ZERO)
                        };
                        let gam = sys.gamma[p];
                        // HH and HA for even and odd m (eq. S6b), stored as S = HH + HA,
                        // D = HH - HA (eq. S6c).
                        let (hh_e, hh_o) = (gam * (gt - sgn * gp), gam * (gt + sgn * gp));
                        let (ha_e, ha_o) = (gam * (sgn * gx - gy), gam * (-sgn * gx - gy));
                        sys.pair_seq[base + p] = hh_e + ha_e;
                        sys.pair_seq[base + len + p] = hh_o + ha_o;
                        sys.pair_seq[base + 2 * len + p] = hh_e - ha_e;
                        sys.pair_seq[base + 3 * len + p] = hh_o - ha_o;
                    }
                }
            }
        }
    }

    /// Dense LU of the whole system (eq. S12, small systems).
    fn solve_direct(&mut self) -> Result<SolveStats> {
        let n = self.sys.unknowns;
        let np = self.sys.count();
        let mat = &mut self.dense[..n * n];
        for v in mat.iter_mut() {
            *v = ZERO;
        }
        for j in 0..np {
            for k in 0..np {
                self.sys
                    .block(j, k, mat, n, self.sys.offsets[j], self.sys.offsets[k]);
            }
        }
        lu_factor(mat, n, &mut self.pivots)?;
        self.x[..n].copy_from_slice(&self.rhs[..n]);
        lu_solve(mat, n, &self.pivots, &mut self.x[..n]);
        // Residual of the solution (one operator application).
        self.sys.apply(
            &self.x[..n],
            &mut self.work[..n],
            &mut self.c_tmp,
            &mut self.d_tmp,
            &mut self.u_a,
            &mut self.u_b,
        );
        let mut r = 0.0;
        for i in 0..n {
            r += (self.rhs[i] - self.work[i]).norm_sqr();
        }
        let b = norm(&self.rhs[..n]);
        Ok(SolveStats {
            iterations: 1,
            relative_residual: if b > 0.0 { r.sqrt() / b } else { 0.0 },
        })
    }

    /// Applies the block-diagonal preconditioner in place on `v`.
    fn precondition(sys: &System, blocks: &[C64], piv: &[usize], v: &mut [C64]) {
        let mut boff = 0;
        for j in 0..sys.count() {
            let (o, m2) = (sys.offsets[j], 2 * sys.orders[j]);
            lu_solve(
                &blocks[boff..boff + m2 * m2],
                m2,
                &piv[o..o + m2],
                &mut v[o..o + m2],
            );
            boff += m2 * m2;
        }
    }

    /// Right-preconditioned restarted GMRES (eq. S12).
    fn solve_gmres(&mut self, tol: f64) -> Result<SolveStats> {
        let n = self.sys.unknowns;
        let np = self.sys.count();
        // Block-diagonal preconditioner: each particle with its own images.
        let mut boff = 0;
        for j in 0..np {
            let (o, m2) = (self.sys.offsets[j], 2 * self.sys.orders[j]);
            let blk = &mut self.blocks[boff..boff + m2 * m2];
            for v in blk.iter_mut() {
                *v = ZERO;
            }
            self.sys.block(j, j, blk, m2, 0, 0);
            lu_factor(blk, m2, &mut self.block_pivots[o..o + m2])?;
            boff += m2 * m2;
        }
        let (sys, blocks, pivots) = (&self.sys, &self.blocks, &self.block_pivots);
        let (c_tmp, d_tmp, u_a, u_b) = (
            &mut self.c_tmp,
            &mut self.d_tmp,
            &mut self.u_a,
            &mut self.u_b,
        );
        let stats = self.gmres.solve(
            &self.rhs[..n],
            &mut self.x[..n],
            tol,
            MAX_ITERATIONS,
            |v, out| sys.apply(v, out, c_tmp, d_tmp, u_a, u_b),
            |v| Self::precondition(sys, blocks, pivots, v),
        );
        let (iterations, rel) = (stats.iterations, stats.relative_residual);
        if rel > tol {
            return Err(Error::Solver(format!(
                "spectral electric: GMRES reached a relative residual of {rel:.2e} after {iterations} iterations (target {tol:.1e})"
            )));
        }
        Ok(SolveStats {
            iterations,
            relative_residual: rel,
        })
    }

    /// After a solve: incident coefficients with the applied field, the potential constant and
    /// the constant incident potential at each centre.
    fn finish(&mut self) {
        let np = self.sys.count();
        let n = self.sys.unknowns;
        self.sys.incident(
            &self.x[..n],
            &mut self.inc_c,
            &mut self.inc_d,
            1,
            &mut self.u_a,
            &mut self.u_b,
        );
        let is = self.sys.inc_stride;
        for j in 0..np {
            let a = self.sys.radii[j];
            self.inc_c[j * is + 1] += C64::new(0.0, -0.5 * a);
            self.inc_d[j * is + 1] += C64::new(0.0, 0.5 * a);
        }
        self.constant = ZERO;
        if let SpectralDomain::ElectrodeBox { half_height, .. } = self.domain {
            let (u, _, _) = self.scattered(C64::new(0.0, half_height), None);
            self.constant = -u;
        }
        for j in 0..np {
            let zj = self.sys.centers[j];
            let (u, _, _) = self.scattered(zj, Some(j));
            self.inc_const[j] = zj.im + u + self.constant;
        }
    }

    /// The scattered potential `u` of eq. S1 (without `y + C`) and its Wirtinger derivatives
    /// `du/dz`, `du/dconj(z)` at `z`; `skip` leaves out the own singular term of one particle.
    fn scattered(&self, z: C64, skip: Option<usize>) -> (C64, C64, C64) {
        let sys = &self.sys;
        let mut sums = [ZERO; 4 * (MAX_ORDER_LIMIT + 2)];
        let st = MAX_ORDER_LIMIT + 2;
        let (mut u, mut uz, mut uzb) = (ZERO, ZERO, ZERO);
        for k in 0..sys.count() {
            let (mk, ok, ak) = (sys.orders[k], sys.offsets[k], sys.radii[k]);
            let zk = sys.centers[k];
            let p_max = mk + 1;
            let skip_own = skip == Some(k);
            match &sys.lattice {
                None => {
                    let out = &mut sums[0..=p_max];
                    for v in out.iter_mut() {
                        *v = ZERO;
                    }
                    if !skip_own {
                        near_sums(&[ZERO], z - zk, ak, false, NEGLIGIBLE, out);
                    }
                }
                Some(lat) => {
                    let d = Self::deltas(z, zk);
                    for (f, df) in d.iter().enumerate() {
                        lat.sums(
                            f,
                            *df,
                            ak,
                            f == TRANSLATION && skip_own,
                            NEGLIGIBLE,
                            &mut sums[f * st..f * st + p_max + 1],
                        );
                    }
                }
            }
            let boxed = sys.lattice.is_some();
            let g = |f: usize, p: usize| {
                if boxed || f == 0 {
                    sums[f * st + p]
                } else {
                    ZERO
                }
            };
            for n in 1..=mk {
                let (a, b) = (self.x[ok + n - 1], self.x[ok + mk + n - 1]);
                let sgn = if n % 2 == 0 { 1.0 } else { -1.0 };
                let own = g(TRANSLATION, n) - sgn * g(POINT, n);
                let cross = sgn * g(X_MIRROR, n) - g(Y_MIRROR, n);
                u += a * own + b * cross + b * own.conj() + a * cross.conj();
                let own1 = g(TRANSLATION, n + 1) - sgn * g(POINT, n + 1);
                let cross1 = sgn * g(X_MIRROR, n + 1) - g(Y_MIRROR, n + 1);
                let f = -(n as f64) / ak;
                uz += f * (a * own1 + b * cross1);
                uzb += f * (b * own1.conj() + a * cross1.conj());
            }
            if let Some(lat) = &sys.lattice {
                // Eq. S4: the uniform part of the periodic dipole sums.
                let dip = lat.dipole_field * ak * (self.x[ok] - self.x[ok + mk]);
                u += dip * (z - z.conj());
                uz += dip;
                uzb -= dip;
            }
        }
        (u, uz, uzb)
    }

    fn inside(&self, z: C64) -> Option<usize> {
        (0..self.sys.count()).find(|&j| (z - self.sys.centers[j]).norm() < self.sys.radii[j])
    }

    /// Complex potential `phi~` of the last solve at `p` (inside or outside the particles):
    /// `+-H/2` on the electrodes. Meant for points in the box (outside it, the image extension
    /// of eq. S3). Zero before the first successful solve and after a failed one.
    pub fn potential(&self, p: Vector2<f64>) -> C64 {
        if !self.solved {
            return ZERO;
        }
        let z = C64::new(p.x, p.y);
        match self.inside(z) {
            Some(j) => {
                // Eq. S2 inside: phi = c_0 + (1 - K) sum_m (c_m zeta^m + d_m conj(zeta)^m).
                let (a, k, is) = (self.sys.radii[j], self.sys.cm[j], self.sys.inc_stride);
                let zeta = (z - self.sys.centers[j]) / a;
                let (mut zp, mut zbp) = (ONE, ONE);
                let mut s = ZERO;
                for m in 1..=self.sys.orders[j] {
                    zp *= zeta;
                    zbp *= zeta.conj();
                    s += self.inc_c[j * is + m] * zp + self.inc_d[j * is + m] * zbp;
                }
                self.inc_const[j] + (ONE - k) * s
            }
            None => {
                let (u, _, _) = self.scattered(z, None);
                C64::new(p.y, 0.0) + u + self.constant
            }
        }
    }

    /// Complex field `E = -grad phi~` of the last solve at `p` (inside or outside the
    /// particles; meant for points in the box). Zero before the first successful solve and
    /// after a failed one.
    pub fn field(&self, p: Vector2<f64>) -> [C64; 2] {
        if !self.solved {
            return [ZERO; 2];
        }
        let z = C64::new(p.x, p.y);
        let i = C64::new(0.0, 1.0);
        match self.inside(z) {
            Some(j) => {
                let (a, k, is) = (self.sys.radii[j], self.sys.cm[j], self.sys.inc_stride);
                let zeta = (z - self.sys.centers[j]) / a;
                let (mut zp, mut zbp) = (ONE, ONE);
                let (mut dz, mut dzb) = (ZERO, ZERO);
                for m in 1..=self.sys.orders[j] {
                    let mf = m as f64 / a;
                    dz += mf * self.inc_c[j * is + m] * zp;
                    dzb += mf * self.inc_d[j * is + m] * zbp;
                    zp *= zeta;
                    zbp *= zeta.conj();
                }
                let (dz, dzb) = ((ONE - k) * dz, (ONE - k) * dzb);
                [-(dz + dzb), -i * (dz - dzb)]
            }
            None => {
                let (_, uz, uzb) = self.scattered(z, None);
                [-(uz + uzb), C64::new(-1.0, 0.0) - i * (uz - uzb)]
            }
        }
    }

    /// DEP force and torque per particle of the last solve (units `eps_f E0^2 a`,
    /// `eps_f E0^2 a^2`, unit field amplitude), in closed form from the incident coefficients
    /// (eqs. S10, S11), into `out[j]` for `j < min(out.len(), N)`. All zero before the first
    /// successful solve and after a failed one.
    pub fn dep_loads(&self, out: &mut [DepLoad]) {
        let is = self.sys.inc_stride;
        for (j, load) in out.iter_mut().enumerate().take(self.sys.count()) {
            if !self.solved {
                *load = DepLoad::default();
                continue;
            }
            let (a, k, mj) = (self.sys.radii[j], self.sys.cm[j], self.sys.orders[j]);
            let c = &self.inc_c[j * is..(j + 1) * is];
            let d = &self.inc_d[j * is..(j + 1) * is];
            let mut f = ZERO;
            let mut t = 0.0;
            for m in 1..=mj {
                let w = (m * (m + 1)) as f64;
                f += w * (k.conj() * d[m + 1] * d[m].conj() + k * c[m] * c[m + 1].conj());
                t += (m * m) as f64 * (c[m].norm_sqr() - d[m].norm_sqr());
            }
            f *= 2.0 * PI / a;
            *load = DepLoad {
                force: Vector2::new(f.re, f.im),
                torque: 2.0 * PI * k.im * t,
            };
        }
    }
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)] // index loops mirror the sums they check
mod tests {
    use super::*;

    /// Brute-force `rho^s sum q^-s` over the coset points outside the near set with
    /// `|m|, |n| <= 300`: the omitted tail is below `300^(2-s)` relative, 1e-13 for `s >= 8`.
    fn brute_far(lat: &Lattice, f: usize, w: f64, h: f64, s: usize) -> C64 {
        let c = [
            C64::new(0.0, 0.0),
            C64::new(w, h),
            C64::new(w, 0.0),
            C64::new(0.0, h),
        ][f];
        let mut sum = ZERO;
        for n in -300i64..=300 {
            for m in -300i64..=300 {
                let q = c + C64::new(2.0 * m as f64 * w, 2.0 * n as f64 * h);
                if lat.near[f].contains(&q) || q == ZERO {
                    continue;
                }
                sum += (C64::new(lat.rho[f], 0.0) / q).powi(s as i32);
            }
        }
        sum
    }

    /// The far sums of eq. S8 (rows by the cot series, near-row tails by Euler–Maclaurin)
    /// against brute force, square and 2.5:1 boxes: agreement to 1e-13 relative to the largest.
    #[test]
    fn far_sums_match_brute_force() {
        for (w, h) in [(20.0, 20.0), (20.0, 8.0)] {
            let lat = Lattice::new(w, h, 40);
            for f in 0..4 {
                for s in [8usize, 9, 10, 12, 16] {
                    let brute = brute_far(&lat, f, w, h, s);
                    let scale = lat.far_max[f];
                    let err = (brute - lat.far[f][s]).norm() / scale;
                    assert!(err < 1e-13, "box {w}x{h} family {f} s {s}: {err}");
                }
            }
        }
    }

    /// `tail_sum` against the Hurwitz zeta function: `0.9^s zeta(s, 4 + beta)`,
    /// `beta = 0.37 - 1.3i`, values from mpmath 1.3 (`mp.zeta(s, 4 + beta)`, 30 digits).
    #[test]
    fn euler_maclaurin_tail_matches_hurwitz_zeta() {
        let beta = C64::new(0.37, -1.3);
        let reference = [
            (
                3usize,
                C64::new(0.017_342_047_069_178, 0.012_897_517_190_853_13),
            ),
            (
                5,
                C64::new(0.000_152_279_670_229_938_7, 0.000_487_814_881_279_882_8),
            ),
            (
                8,
                C64::new(-1.704_533_985_703_904e-6, 2.372_039_546_273_65e-6),
            ),
        ];
        for (s, exact) in reference {
            let em = tail_sum(s, beta, 4, 0.9);
            assert!(
                (em - exact).norm() < 4e-15 * exact.norm(),
                "s {s}: {em} {exact}"
            );
        }
    }

    /// Lattice sums (near + far Taylor, eq. S6-S7) against brute force for p = 6..9.
    #[test]
    fn lattice_sums_match_brute_force() {
        let (w, h) = (20.0, 14.0);
        let lat = Lattice::new(w, h, 200);
        let delta = C64::new(7.3, -4.1);
        let coset = [
            C64::new(0.0, 0.0),
            C64::new(w, h),
            C64::new(w, 0.0),
            C64::new(0.0, h),
        ];
        for f in 0..4 {
            let mut out = vec![ZERO; 10];
            lat.sums(f, delta, 2.0, false, NEGLIGIBLE, &mut out);
            for p in 6..10 {
                let mut brute = ZERO;
                for n in -200i64..=200 {
                    for m in -200i64..=200 {
                        let q = coset[f] + C64::new(2.0 * m as f64 * w, 2.0 * n as f64 * h);
                        brute += (C64::new(2.0, 0.0) / (delta + q)).powi(p as i32);
                    }
                }
                assert!(
                    (out[p] - brute).norm() < 1e-15 * (1.0 + brute.norm()),
                    "f {f} p {p}"
                );
            }
        }
    }

    /// The bipolar ratio: equal circles `d/2 - sqrt(d^2/4 - a^2)` over `a`; for unequal radii
    /// the limit point is inverse in both circles.
    #[test]
    fn bipolar_ratio_is_the_limit_point() {
        let d: f64 = 2.05;
        let exact = 0.5 * d - (0.25 * d * d - 1.0).sqrt();
        assert!((SpectralElectric::bipolar_ratio(1.0, 1.0, d) - exact).abs() < 1e-15);
        let (aj, ak, d) = (1.3, 0.7, 2.4);
        let s = aj * SpectralElectric::bipolar_ratio(aj, ak, d);
        let inverse = aj * aj / s; // the other limit point, seen from j
                                   // Both points are inverse with respect to circle k too: (d - s)(d - inverse) = ak^2.
        assert!(((d - s) * (d - inverse) - ak * ak).abs() < 1e-13);
    }

    /// The in-place complex LU with pivoting solves a small system that needs a row swap.
    #[test]
    fn lu_solves_with_pivoting() {
        let a0 = [
            C64::new(0.0, 0.0),
            C64::new(2.0, 1.0),
            C64::new(1.0, 0.0),
            C64::new(1.0, -1.0),
            C64::new(0.5, 0.0),
            C64::new(0.0, 3.0),
            C64::new(4.0, 0.0),
            C64::new(1.0, 1.0),
            C64::new(-2.0, 0.0),
        ];
        let x = [C64::new(1.0, 2.0), C64::new(-0.5, 0.0), C64::new(0.0, -1.0)];
        let mut b = [ZERO; 3];
        for i in 0..3 {
            for c in 0..3 {
                b[i] += a0[i * 3 + c] * x[c];
            }
        }
        let mut a = a0;
        let mut piv = [0usize; 3];
        lu_factor(&mut a, 3, &mut piv).unwrap();
        lu_solve(&a, 3, &piv, &mut b);
        for i in 0..3 {
            assert!((b[i] - x[i]).norm() < 1e-15);
        }
        let mut singular = [ZERO; 4];
        assert!(lu_factor(&mut singular, 2, &mut piv).is_err());
    }
}
