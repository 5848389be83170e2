//! One axis's joint identification of the model parameters and of an autoregressive model of the
//! coloured measurement noise (docs/akf.md; our reading of the seed paper's reference, Panuska 1980).
//!
//! The measurement z_k (one axis of V^{b0}, m/s) is z_k = H_k X + n_k with coloured n_k: the
//! velocity random walk makes n a random walk, the tilt random walk (gyro angle random walk seen
//! through g) an integrated one, and an unmodelled constant (the sway velocity at t0) is a random
//! walk with no steps. So the filter works on the differenced measurement
//! Δz_k = z_k − z_{k−1} = ΔH_k X + u_k and models the differenced noise as AR(p),
//! u_k = Σ_j a_j u_{k−j} + w_k with w white of variance Λ. With c_0 = 1, c_j = −a_j the whitened
//! measurement is bilinear in X and a:
//!
//! ```text
//! Σ_j c_j Δz_{k−j} = (Σ_j c_j ΔH_{k−j}) X + w_k,      u_{k−j} = Δz_{k−j} − ΔH_{k−j} X
//! ```
//!
//! An extended filter linearises this once per update at the estimate of that time and keeps the
//! information it computed with a wrong a forever; on synthetic data that made it overconfident
//! (docs/akf.md). Here the lagged cross-products of (ΔH, Δz) are kept instead — O(1) numbers,
//! whatever the length — so that at every update X is re-solved exactly for the current â
//! (generalised least squares), and â from the residual autocovariances at that X̂: the joint
//! least squares of the bilinear model by one alternation per update, warm-started. Λ is the
//! whitened residuals' variance; the covariance of X̂ is Λ·(Σ c_i c_j M_ij)⁻¹, honest when the
//! selected AR model whitens the residuals (a sway line it leaves out counts in Λ as white noise
//! at every frequency while it moves X̂ far less, so the largest order bounds how honest σ is,
//! docs/akf.md §9). The orders compete over the terms they share (those whose lags exist for the
//! largest order); the selected order is then estimated over all of its own terms. No noise
//! statistic is configured.

// Index loops mirror the sums over lags and the matrix equations.
#![allow(clippy::needless_range_loop)]

use super::basis::MAX_PARAMS;
use super::filter::AxisSnapshot;
use nalgebra::linalg::{Cholesky, Schur};
use nalgebra::{Complex, Const, DMatrix, SMatrix, SVector};

type Complex64 = Complex<f64>;

/// Highest order of the noise model.
pub const MAX_AR_ORDER: usize = 16;
/// Multiples of ε·Σ Δz² below which a residual sum is rounding (the sums cancel to that level).
const ROUNDING_EPS: f64 = 16.0;
/// Iterations allowed to the Schur decomposition of the AR companion matrix (it converges in a few
/// per pole; the bound only keeps a pathological one from looping).
const SCHUR_MAX_ITERATIONS: usize = 1000;
/// Lags 0..=p.
const MAX_LAGS: usize = MAX_AR_ORDER + 1;
/// Entries of one lag's augmented difference y = [ΔH (first n); Δz].
const MAX_DIM: usize = MAX_PARAMS + 1;

type MatX = SMatrix<f64, MAX_PARAMS, MAX_PARAMS>;
type CholX = Cholesky<f64, Const<MAX_PARAMS>>;
/// One alternation's â, X̂, Cholesky factor of X̂'s relative information, whitened sum of squares
/// and whitened cross-products ([`ColouredFilter::alternate`]).
type Alternation = (VecA, VecX, CholX, f64, AugMat);
type VecX = SVector<f64, MAX_PARAMS>;
type VecA = SVector<f64, MAX_AR_ORDER>;
/// A sum of augmented cross-products y yᵀ: Σ ΔHᵀΔH in the first n rows and columns, Σ ΔHᵀΔz in
/// column n, Σ Δz² at (n, n).
type AugMat = [[f64; MAX_DIM]; MAX_DIM];

/// Which lagged terms an order's sums run over.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Terms {
    /// Those whose lags exist for the largest order (k > p_max): the same for every order, so
    /// that their information criteria compare.
    Common,
    /// Those whose lags exist for this order p (k > p): the common terms and the first p_max − p
    /// differences before them. The selected order is estimated over these, so that a large
    /// p_max does not cost the low orders their first differences.
    Own,
}

/// One axis's joint identification of the parameters X (n ≤ [`MAX_PARAMS`]) and the AR(p)
/// coefficients a (p ≤ [`MAX_AR_ORDER`]) of the differenced measurement's noise.
#[derive(Debug, Clone, PartialEq)]
pub struct ColouredFilter {
    n: usize,
    /// The largest order of the noise model; the order used is selected from the data (BIC over
    /// 0..=`order`).
    order: usize,
    /// Prior information 1/σ0² per parameter, used only while the data leave X undetermined.
    prior: [f64; MAX_PARAMS],
    /// The previous update's measurement and regressor (the differencing's reference).
    prev: Option<(f64, [f64; MAX_PARAMS])>,
    /// Time of the first update and of the latest, s (the span of the data and the step).
    t_first: Option<f64>,
    t_last: f64,
    /// Latest step between updates, s.
    dt: f64,
    /// The latest difference (Δz, ΔH): lag 0 of the latest term.
    newest: (f64, [f64; MAX_PARAMS]),
    /// The last p differences before it (Δz, ΔH), newest first.
    past: [(f64, [f64; MAX_PARAMS]); MAX_AR_ORDER],
    /// How many of `past` hold data.
    filled: usize,
    /// The first p_max differences (Δz, ΔH), oldest first: the lags of the terms that only the
    /// orders below p_max have ([`Terms::Own`]).
    first: [(f64, [f64; MAX_PARAMS]); MAX_AR_ORDER],
    /// The lagged cross-products of the augmented difference y = [ΔH (first n); Δz], one
    /// (p_max + 1)² lag matrix per pair of its components a ≤ b: L_ab[i][j] = Σ_k y_{k−i,a} y_{k−j,b}
    /// (M_ij, N_ij and S_ij = Σ_k Δz_{k−i} Δz_{k−j} entry by entry; L_ba = L_abᵀ). Pairs in the order
    /// of [`Self::pairs`], each row-major; allocated once.
    w: Vec<f64>,
    /// Terms in the sums.
    count: u64,
    /// Σ ΔH_kᵀ ΔH_k, Σ ΔH_kᵀ Δz_k, Σ Δz_k² and the count over every difference: until the AR fit
    /// starts (a = 0) X̂ and Λ come from them, white differenced least squares that also use the
    /// first p differences, whose lags do not exist.
    early: (MatX, VecX, f64, u64),
    /// X̂ (first n).
    x: VecX,
    /// â of the selected order (first `selected`).
    a: VecA,
    /// The order selected at the latest update (0 until the AR fit starts).
    selected: usize,
    /// Each candidate order's latest â (index p: the first p entries), the warm start of its
    /// next alternation.
    a_by_order: [VecA; MAX_LAGS],
    /// Each candidate order's whitened cross-products Σ_k g_k g_kᵀ over the common terms at its
    /// latest â (g_k = Σ_j c_j y_{k−j}), kept up to date term by term: the first solve of its next
    /// alternation.
    whitened: [AugMat; MAX_LAGS],
    /// Λ, the whitened residuals' variance, (unit of z)².
    lambda: f64,
    /// (Σ c_i c_j M_ij + prior)⁻¹ at â, relative to Λ.
    p: MatX,
}

impl ColouredFilter {
    /// A filter of `n` model parameters with prior 1σ `p0_sigma` about X = 0 (relative to unit
    /// noise: only a diffuse prior is meaningful) and an AR noise model of order `order` ≤
    /// [`MAX_AR_ORDER`] (0: the differenced noise is taken as white).
    pub fn new(n: usize, p0_sigma: &[f64; MAX_PARAMS], order: usize) -> Self {
        let n = n.min(MAX_PARAMS);
        let prior = std::array::from_fn(|j| {
            if j < n && p0_sigma[j] > 0.0 {
                1.0 / (p0_sigma[j] * p0_sigma[j])
            } else {
                0.0
            }
        });
        let mut p = MatX::zeros();
        for j in 0..n {
            p[(j, j)] = p0_sigma[j] * p0_sigma[j];
        }
        ColouredFilter {
            n,
            order: order.min(MAX_AR_ORDER),
            prior,
            prev: None,
            t_first: None,
            t_last: 0.0,
            dt: 0.0,
            newest: (0.0, [0.0; MAX_PARAMS]),
            past: [(0.0, [0.0; MAX_PARAMS]); MAX_AR_ORDER],
            filled: 0,
            first: [(0.0, [0.0; MAX_PARAMS]); MAX_AR_ORDER],
            w: vec![0.0; (n + 1) * (n + 2) / 2 * (order.min(MAX_AR_ORDER) + 1).pow(2)],
            count: 0,
            early: (MatX::zeros(), VecX::zeros(), 0.0, 0),
            x: VecX::zeros(),
            a: VecA::zeros(),
            selected: 0,
            a_by_order: [VecA::zeros(); MAX_LAGS],
            whitened: [[[0.0; MAX_DIM]; MAX_DIM]; MAX_LAGS],
            lambda: 0.0,
            p,
        }
    }

    /// One measurement at time `t` (s since t0) with regressor `h` (first n entries) and
    /// measurement `z`. The first call only stores the differencing's reference; the sums start
    /// once p earlier differences exist.
    pub fn update(&mut self, t: f64, h: &[f64; MAX_PARAMS], z: f64) {
        self.t_first.get_or_insert(t);
        self.dt = t - self.t_last;
        self.t_last = t;
        let Some((z_prev, h_prev)) = self.prev.replace((z, *h)) else {
            return;
        };
        let dz = z - z_prev;
        let dh: [f64; MAX_PARAMS] =
            std::array::from_fn(|c| if c < self.n { h[c] - h_prev[c] } else { 0.0 });
        let p = self.order;
        // The lagged sums start once p earlier differences exist (zero lags in their place would
        // take a sway's past for zero and spoil the first whitened terms).
        if self.filled == p {
            // Lag 0 is this difference, lag j the j-th before it.
            let lags: [(f64, [f64; MAX_PARAMS]); MAX_LAGS] = std::array::from_fn(|j| match j {
                0 => (dz, dh),
                j if j <= p => self.past[j - 1],
                _ => (0.0, [0.0; MAX_PARAMS]),
            });
            // y[a][j]: component a of lag j.
            let mut y = [[0.0; MAX_LAGS]; MAX_DIM];
            for (j, (dz, dh)) in lags.iter().enumerate() {
                for (a, v) in self.augmented(*dz, dh).into_iter().enumerate() {
                    y[a][j] = v;
                }
            }
            let l = p + 1;
            for ((a, b), w) in self.pairs().zip(self.w.chunks_exact_mut(l * l)) {
                for (row, &ya) in w.chunks_exact_mut(l).zip(&y[a][..l]) {
                    for (w, &yb) in row.iter_mut().zip(&y[b][..l]) {
                        *w += ya * yb;
                    }
                }
            }
            let dim = self.n + 1;
            for q in 0..=p {
                let c = Self::c(&self.a_by_order[q], q);
                let g: [f64; MAX_DIM] =
                    std::array::from_fn(|a| (0..=q).map(|j| c[j] * y[a][j]).sum());
                for a in 0..dim {
                    for b in 0..dim {
                        self.whitened[q][a][b] += g[a] * g[b];
                    }
                }
            }
            self.count += 1;
            self.newest = (dz, dh);
            self.solve();
        }
        let hv = VecX::from(dh);
        self.early.0 += hv * hv.transpose();
        self.early.1 += hv * dz;
        self.early.2 += dz * dz;
        self.early.3 += 1;
        if !self.ar_started() {
            self.solve_early();
        }
        if self.filled < p {
            self.first[self.filled] = (dz, dh);
        }
        if p > 0 {
            self.past.copy_within(0..p - 1, 1);
            self.past[0] = (dz, dh);
            self.filled = (self.filled + 1).min(p);
        }
    }

    /// c = [1, −a_1, …, −a_p] of an AR(`p`) model `a`.
    fn c(a: &VecA, p: usize) -> [f64; MAX_LAGS] {
        std::array::from_fn(|j| match j {
            0 => 1.0,
            j if j <= p => -a[j - 1],
            _ => 0.0,
        })
    }

    /// The pairs of components a ≤ b of the augmented difference, in the order of [`Self::w`].
    fn pairs(&self) -> impl Iterator<Item = (usize, usize)> {
        let dim = self.n + 1;
        (0..dim).flat_map(move |a| (a..dim).map(move |b| (a, b)))
    }

    /// The augmented difference y = [ΔH (first n); Δz].
    fn augmented(&self, dz: f64, dh: &[f64; MAX_PARAMS]) -> [f64; MAX_DIM] {
        std::array::from_fn(|a| match a {
            a if a < self.n => dh[a],
            a if a == self.n => dz,
            _ => 0.0,
        })
    }

    /// The lag matrices L_ab (a ≤ b) of [`Self::w`], (p_max + 1)² each, with their pair.
    fn lag_matrices(&self) -> impl Iterator<Item = ((usize, usize), &[f64])> {
        let l = self.order + 1;
        self.pairs().zip(self.w.chunks_exact(l * l))
    }

    /// Σ_ij c_i c_j W_ij over the terms of order `p`, W_ij the cross-products of lags i and j of
    /// the augmented difference: entry (a, b) is cᵀ L_ab c (symmetric).
    fn whitened_cross(&self, c: &[f64; MAX_LAGS], p: usize, terms: Terms) -> AugMat {
        let dim = self.n + 1;
        let l = self.order + 1;
        let mut wc = [[0.0; MAX_DIM]; MAX_DIM];
        for ((a, b), w) in self.lag_matrices() {
            // t = L_abᵀ c over lags 0..=p, then cᵀ t.
            let mut t = [0.0; MAX_LAGS];
            for (row, &ci) in w.chunks_exact(l).zip(&c[..=p]) {
                for (t, &v) in t[..=p].iter_mut().zip(row) {
                    *t += ci * v;
                }
            }
            let q: f64 = t[..=p].iter().zip(c).map(|(t, c)| t * c).sum();
            (wc[a][b], wc[b][a]) = (q, q);
        }
        for k in self.own_terms(p, terms) {
            // The whitened augmented difference of term k, from its stored lags.
            let mut g = [0.0; MAX_DIM];
            for j in 0..=p {
                let (dz, dh) = &self.first[k - j - 1];
                for (g, y) in g.iter_mut().zip(self.augmented(*dz, dh)) {
                    *g += c[j] * y;
                }
            }
            for a in 0..dim {
                for b in 0..dim {
                    wc[a][b] += g[a] * g[b];
                }
            }
        }
        wc
    }

    /// eᵀ W e with e = [−x; 1]: the residuals' sum of squares of the cross-products `wc`.
    fn residual_square(&self, wc: &AugMat, x: &VecX) -> f64 {
        let e = self.residual_weights(x);
        let dim = self.n + 1;
        (0..dim)
            .map(|a| e[a] * (0..dim).map(|b| wc[a][b] * e[b]).sum::<f64>())
            .sum()
    }

    /// e = [−x; 1]: the residual of an augmented difference y is eᵀ y = Δz − ΔH x.
    fn residual_weights(&self, x: &VecX) -> [f64; MAX_DIM] {
        std::array::from_fn(|a| match a {
            a if a < self.n => -x[a],
            a if a == self.n => 1.0,
            _ => 0.0,
        })
    }

    /// X̂, the Cholesky factor of its relative information and the whitened cross-products
    /// Σ c_i c_j W_ij for the whitening filter `c` of order `p` (generalised least squares); `None`
    /// if singular.
    fn solve_x(
        &self,
        c: &[f64; MAX_LAGS],
        p: usize,
        terms: Terms,
    ) -> Option<(VecX, CholX, AugMat)> {
        self.solve_whitened(self.whitened_cross(c, p, terms))
    }

    /// X̂ and the Cholesky factor of its relative information from the whitened cross-products
    /// `wc` (returned with them); `None` if singular.
    fn solve_whitened(&self, wc: AugMat) -> Option<(VecX, CholX, AugMat)> {
        let n = self.n;
        let mut g = MatX::zeros();
        let mut r = VecX::zeros();
        for a in 0..n {
            for b in 0..n {
                g[(a, b)] = wc[a][b];
            }
            r[a] = wc[a][n];
        }
        for j in n..MAX_PARAMS {
            // Inactive parameters: an identity block keeps the padded system regular.
            g[(j, j)] = 1.0;
        }
        // The data alone once they determine X; the diffuse prior only while they do not.
        let ch = g.cholesky().or_else(|| {
            for j in 0..n {
                g[(j, j)] += self.prior[j];
            }
            g.cholesky()
        })?;
        let mut x = ch.solve(&r);
        for j in n..MAX_PARAMS {
            x[j] = 0.0;
        }
        Some((x, ch, wc))
    }

    /// `a` (order `p`) with every pole z_i kept at least Δt/span from z = 1: a noise component
    /// whose memory exceeds the span of the data cannot be told from the model's own smooth terms
    /// (a pole at 1 makes the first column of ΔH unobservable, c(1) = Π(1 − z_i) = 0), so the noise
    /// model may not claim one. A pole closer than that is moved away from 1 along the line through
    /// it; oscillatory poles (the sway) away from z = 1 are untouched.
    fn within_span(&self, a: VecA, p: usize) -> VecA {
        let span = self.t_last - self.t_first.unwrap_or(self.t_last);
        if span <= 0.0 || self.dt <= 0.0 {
            return VecA::zeros();
        }
        let d_min = self.dt / span;
        // The O(p²) test first: the decomposition (iterative, O(p³) per sweep) is needed only when
        // a pole may lie within d_min of 1, which few fits have. A pole that the test and the
        // decomposition put on different sides of the circle by their rounding is moved onto it
        // or not: a change of â at the rounding.
        if a.iter().all(|&v| v == 0.0) || poles_clear_of_one(&a, p, d_min) {
            return a;
        }
        // Companion matrix of z^p − a_1 z^{p−1} − … − a_p (its eigenvalues are the poles), of
        // the order's own size.
        let comp = DMatrix::from_fn(p, p, |r, c| match r {
            0 => a[c],
            r if c + 1 == r => 1.0,
            _ => 0.0,
        });
        // Bounded iterations; a companion whose poles do not converge is not used (white noise).
        let Some(schur) = Schur::try_new(comp, f64::EPSILON, SCHUR_MAX_ITERATIONS) else {
            return VecA::zeros();
        };
        let poles = schur.complex_eigenvalues();
        let one = Complex64::new(1.0, 0.0);
        if poles.iter().all(|z| (one - z).norm() >= d_min) {
            return a;
        }
        // Rebuild Π (z − z_i) from the moved poles; conjugate pairs stay pairs, so it is real.
        let mut poly = [Complex64::new(0.0, 0.0); MAX_LAGS];
        poly[0] = one;
        for (k, z) in poles.iter().enumerate() {
            let gap = one - z;
            let z = if gap.norm() < d_min {
                if gap.norm() > 0.0 {
                    one - gap * (d_min / gap.norm())
                } else {
                    Complex64::new(1.0 - d_min, 0.0)
                }
            } else {
                *z
            };
            for j in (1..=k + 1).rev() {
                poly[j] -= z * poly[j - 1];
            }
        }
        // z^p + poly_1 z^{p−1} + … = z^p − a_1 z^{p−1} − …
        VecA::from_fn(|j, _| if j < p { -poly[j + 1].re } else { 0.0 })
    }

    /// `a` (order `p`) with the whitening filter's gain at zero frequency, c(1) = 1 − Σ a_j, kept
    /// at least (Δt/span)^(1/4): the noise model may give the differenced noise a long-run σ at
    /// most N^(1/4) times its innovation σ (N = span/Δt updates). A random walk over the span
    /// reaches N^(1/2), but at that bound the deterministic misfit of error-free data was taken for
    /// noise (12″ of yaw on error-free `sway`, docs/akf.md); the bound halfway (in log) between
    /// white and it holds. Low-frequency content beyond it belongs to the model. The sum is moved
    /// to the bound by the smallest change of a (equal shares).
    fn bounded_dc_gain(&self, mut a: VecA, p: usize) -> VecA {
        let span = self.t_last - self.t_first.unwrap_or(self.t_last);
        if p == 0 || span <= 0.0 || self.dt <= 0.0 {
            return a;
        }
        let c1_min = (self.dt / span).powf(0.25);
        let c1 = 1.0 - a.iter().take(p).sum::<f64>();
        if c1 < c1_min {
            let shift = (c1_min - c1) / p as f64;
            for j in 0..p {
                a[j] -= shift;
            }
        }
        a
    }

    /// Whether the AR fit has started: the lagged sums have degrees of freedom beyond the model and
    /// the smallest AR model that may be fitted (AR(1)). Never
    /// for a white model (largest order 0), whose sums equal the early ones.
    fn ar_started(&self) -> bool {
        self.order > 0 && self.order_fits(1)
    }

    /// Whether order `p` may be fitted: the lagged sums have degrees of freedom beyond the model
    /// and the AR(p) model (more than n + 2p terms).
    fn order_fits(&self, p: usize) -> bool {
        self.count > (self.n + 2 * p) as u64
    }

    /// X̂ and Λ from every difference as white differenced least squares (a = 0).
    fn solve_early(&mut self) {
        let n = self.n;
        let mut g = self.early.0;
        for j in 0..MAX_PARAMS {
            g[(j, j)] += if j < n { self.prior[j] } else { 1.0 };
        }
        if let Some(ch) = g.cholesky() {
            let inv = ch.inverse();
            self.x = inv * self.early.1;
            for j in n..MAX_PARAMS {
                self.x[j] = 0.0;
            }
            self.p = inv;
            let (x, (m, nv, ss, k)) = (&self.x, &self.early);
            let sw = ss - 2.0 * x.dot(nv) + (x.transpose() * m * x)[0];
            let dof = k.saturating_sub(n as u64).max(1) as f64;
            self.lambda = sw.max(ROUNDING_EPS * f64::EPSILON * ss) / dof;
        }
    }

    /// The difference indices k (1-based) of the terms that order `p` has beyond the common ones
    /// (none for [`Terms::Common`]): k = p + 1..=p_max, whose lags are all among the first p_max
    /// differences.
    fn own_terms(&self, p: usize, terms: Terms) -> std::ops::Range<usize> {
        match terms {
            Terms::Own if self.count > 0 => p + 1..self.order + 1,
            _ => 0..0,
        }
    }

    /// Terms in the sums of order `p`.
    fn terms(&self, p: usize, terms: Terms) -> u64 {
        self.count + self.own_terms(p, terms).count() as u64
    }

    /// Residual autocovariances R_ij = Σ u_{k−i} u_{k−j} at `x` over the terms of order `p`,
    /// i, j ≤ p (symmetric). The first row from the lag matrices, R_0j = Σ_ab e_a e_b L_ab[0][j]
    /// with e = [−x; 1]; the others by the shift of the common terms k = p_max + 1..=K by one
    /// difference, R_{i+1,j+1} = R_ij + u_{p_max−i} u_{p_max−j} − u_{K−i} u_{K−j}: O(p) products of
    /// the lag matrices instead of O(p²).
    fn residual_covs(&self, x: &VecX, p: usize, terms: Terms) -> [[f64; MAX_LAGS]; MAX_LAGS] {
        let e = self.residual_weights(x);
        let l = self.order + 1;
        let mut r = [[0.0; MAX_LAGS]; MAX_LAGS];
        for ((a, b), w) in self.lag_matrices() {
            let f = e[a] * e[b];
            for j in 0..=p {
                // L_ba[0][j] = L_ab[j][0].
                r[0][j] += f * if a == b { w[j] } else { w[j] + w[j * l] };
            }
        }
        let residual = |(dz, dh): &(f64, [f64; MAX_PARAMS])| dz - VecX::from(*dh).dot(x);
        // u_{p_max−i}: the first differences, newest first; u_{K−i}: the latest term's lags.
        let start: [f64; MAX_AR_ORDER] = std::array::from_fn(|i| {
            if i < self.order {
                residual(&self.first[self.order - 1 - i])
            } else {
                0.0
            }
        });
        let end: [f64; MAX_LAGS] = std::array::from_fn(|i| match i {
            0 => residual(&self.newest),
            i if i <= self.order => residual(&self.past[i - 1]),
            _ => 0.0,
        });
        for j in 1..=p {
            r[j][0] = r[0][j];
        }
        for i in 0..p {
            for j in i..p {
                let v = r[i][j] + start[i] * start[j] - end[i] * end[j];
                (r[i + 1][j + 1], r[j + 1][i + 1]) = (v, v);
            }
        }
        let u = |m: usize| {
            let (dz, dh) = &self.first[m - 1];
            dz - VecX::from(*dh).dot(x)
        };
        for k in self.own_terms(p, terms) {
            for i in 0..=p {
                for j in 0..=p {
                    r[i][j] += u(k - i) * u(k - j);
                }
            }
        }
        r
    }

    /// The rounding of a residual sum computed from the sums of squares: a few ε of Σ Δz².
    fn rounding(&self) -> f64 {
        // S_00: entry (0, 0) of L_nn, the last lag matrix.
        let l = self.order + 1;
        ROUNDING_EPS * f64::EPSILON * self.w[self.w.len() - l * l]
    }

    /// One alternation for the AR(`p`) model warm-started at `a` (`wc`: the whitened cross-products
    /// at `a`): X̂ at `a`, â at that X̂, X̂ again at the new â. Returns â, X̂, the Cholesky factor
    /// of its relative information, the whitened sum of squares and cross-products at â.
    fn alternate(&self, a: VecA, wc: AugMat, p: usize, terms: Terms) -> Option<Alternation> {
        let (mut x, mut cov, mut wc) = self.solve_whitened(wc)?;
        let mut a = a;
        if p > 0 {
            let r = self.residual_covs(&x, p, terms);
            // Residuals at the rounding of the sums (noise-free data): nothing to model.
            let fit = if (1..=p).all(|i| r[i][i] > self.rounding()) {
                yule_walker(&r, p)
            } else {
                Some(VecA::zeros())
            };
            if let Some(fit) = fit.filter(|f| f.iter().all(|v| v.is_finite())) {
                a = self.bounded_dc_gain(self.within_span(fit, p), p);
                (x, cov, wc) = self.solve_x(&Self::c(&a, p), p, terms)?;
            }
        }
        // Σ w² = Σ_ij c_i c_j R_ij at X̂ = eᵀ (Σ_ij c_i c_j W_ij) e.
        let sw = self.residual_square(&wc, &x);
        if p > 0 && sw <= self.rounding() && a.iter().any(|&v| v != 0.0) {
            // The noise model predicts the residuals to the rounding of the sums: they are
            // deterministic (noise-free data), not noise, and belong to no noise model.
            let white = Self::c(&VecA::zeros(), p);
            let (x, cov, wc) = self.solve_x(&white, p, terms)?;
            let sw = self.residual_square(&wc, &x);
            return Some((VecA::zeros(), x, cov, sw, wc));
        }
        Some((a, x, cov, sw, wc))
    }

    /// One alternation per candidate order 0..=p_max (each warm-started at its own previous â),
    /// then the order of least Bayesian information criterion
    /// BIC(p) = N ln(Σw²/N) + p ln N over the N lagged terms: the order is identified from the
    /// data (a sway line adds a resonance only where the data show it), not configured. X̂, its
    /// covariance and Λ are those of that order.
    fn solve(&mut self) {
        if !self.ar_started() {
            return;
        }
        let n = self.n;
        let count = self.count as f64;
        let floor = self.rounding();
        let mut best: Option<(f64, usize, Alternation)> = None;
        for p in 0..=self.order {
            if !self.order_fits(p) {
                break;
            }
            let Some(fit) = self.alternate(self.a_by_order[p], self.whitened[p], p, Terms::Common)
            else {
                continue;
            };
            let (a, _, _, sw, wc) = fit;
            (self.a_by_order[p], self.whitened[p]) = (a, wc);
            let bic = count * (sw.max(floor) / count).ln() + p as f64 * count.ln();
            if best.as_ref().is_none_or(|b| bic < b.0) {
                best = Some((bic, p, fit));
            }
        }
        let Some((_, p, fit)) = best else {
            return;
        };
        // The selected order over all of its own terms, warm-started at its common-terms fit.
        let own = self.whitened_cross(&Self::c(&fit.0, p), p, Terms::Own);
        let (a, x, cov, sw, _) = self.alternate(fit.0, own, p, Terms::Own).unwrap_or(fit);
        self.selected = p;
        self.a = a;
        self.x = x;
        // Only the selected order's covariance is needed: inverted once.
        self.p = cov.inverse();
        let dof = self
            .terms(p, Terms::Own)
            .saturating_sub((n + p) as u64)
            .max(1) as f64;
        self.lambda = sw.max(floor) / dof;
    }

    /// The order of the noise model the data selected at the latest update (0 until the AR fit
    /// starts, and for white or noise-free data).
    pub fn selected_order(&self) -> usize {
        self.selected
    }

    /// The noise model's AR coefficients a_1..a_p of the selected order (zero until estimated).
    pub fn ar(&self) -> [f64; MAX_AR_ORDER] {
        std::array::from_fn(|j| self.a[j])
    }

    /// Λ, the variance of the whitened residuals, (unit of z)² (0 before the first estimate).
    pub fn innovation_variance(&self) -> f64 {
        self.lambda
    }

    /// The model parameters and their covariance (relative to Λ).
    pub fn snapshot(&self) -> AxisSnapshot {
        let mut x = [0.0; MAX_PARAMS];
        let mut p = [[0.0; MAX_PARAMS]; MAX_PARAMS];
        for r in 0..self.n {
            x[r] = self.x[r];
            for c in 0..self.n {
                p[r][c] = self.p[(r, c)];
            }
        }
        AxisSnapshot {
            n: self.n,
            x,
            p,
            noise_var: self.lambda,
            // The covariance is relative to Λ, estimated from these very residuals: their
            // normalised squares average 1 by construction.
            nis_sum: self.count as f64,
            updates: self.count,
        }
    }
}

/// Whether every root of z^p − a_1 z^{p−1} − … − a_p (the poles of the AR(`p`) model `a`) is
/// proven farther than `radius` from z = 1; `false` when the test cannot tell. In w = (z − 1)/radius
/// the roots lie outside the unit circle exactly when the reversed polynomial is stable, which the
/// Schur–Cohn step-down (reflection coefficients all below 1 in magnitude) decides in O(p²).
fn poles_clear_of_one(a: &VecA, p: usize, radius: f64) -> bool {
    // coef[k]: the coefficient of z^k, then (Taylor shift) of (z − 1)^k, then of w^k.
    let mut coef = [0.0; MAX_LAGS];
    coef[p] = 1.0;
    for j in 1..=p {
        coef[p - j] = -a[j - 1];
    }
    for i in 0..p {
        for k in (i..p).rev() {
            coef[k] += coef[k + 1];
        }
    }
    let mut scale = 1.0;
    for c in coef.iter_mut().take(p + 1) {
        *c *= scale;
        scale *= radius;
    }
    if coef[0] == 0.0 || coef[0].is_nan() {
        return false;
    }
    // The reversed polynomial ζ^p + α_1 ζ^{p−1} + … + α_p, α_k = coef[k]/coef[0] (roots ζ = 1/w).
    let mut alpha: [f64; MAX_LAGS] = std::array::from_fn(|k| coef[k] / coef[0]);
    for m in (1..=p).rev() {
        let k = alpha[m];
        if k.abs() >= 1.0 || k.is_nan() {
            return false;
        }
        let previous = alpha;
        for i in 1..m {
            alpha[i] = (previous[i] - k * previous[m - i]) / (1.0 - k * k);
        }
    }
    true
}

/// The AR(`p`) coefficients a solving Σ_j R_ij a_j = R_0i (i, j = 1..=p) for the residual
/// autocovariances `r`, by a Cholesky factorisation of the p×p block (on the stack); `None` if it
/// is not positive definite.
fn yule_walker(r: &[[f64; MAX_LAGS]; MAX_LAGS], p: usize) -> Option<VecA> {
    let mut l = [[0.0; MAX_AR_ORDER]; MAX_AR_ORDER];
    for j in 0..p {
        let d = r[j + 1][j + 1] - (0..j).map(|k| l[j][k] * l[j][k]).sum::<f64>();
        if d <= 0.0 || d.is_nan() {
            return None;
        }
        l[j][j] = d.sqrt();
        for i in j + 1..p {
            l[i][j] = (r[i + 1][j + 1] - (0..j).map(|k| l[i][k] * l[j][k]).sum::<f64>()) / l[j][j];
        }
    }
    let mut a = VecA::zeros();
    for i in 0..p {
        a[i] = (r[0][i + 1] - (0..i).map(|k| l[i][k] * a[k]).sum::<f64>()) / l[i][i];
    }
    for i in (0..p).rev() {
        a[i] = (a[i] - (i + 1..p).map(|k| l[k][i] * a[k]).sum::<f64>()) / l[i][i];
    }
    Some(a)
}
