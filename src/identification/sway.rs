//! The linear sway of a ship seen on one b0 axis, identified from the data as spectral lines.
//!
//! A ship's surge, sway and heave are narrow-band: on each b0 axis of P^{b0} (or V^{b0}) they add a
//! few sinusoids to the smooth Earth signal, at frequencies set by the sea, not by the method. The
//! lines are found in the measurements of a window from t0: the axis's own regressors (exact for the
//! Earth signal and the sway offsets) stand for the trend, and lines are added one at a time (the
//! largest peak of the residual's periodogram, then a joint Gauss–Newton fit of the trend and every
//! line's amplitude, phase and frequency) for as long as the new line is significant against both
//! the residual and the sensor noise ([`DETECTION_SIGMAS`]), up to `max_lines`. Their number is
//! therefore the data's. The axis filter carries each line as a tuned oscillator
//! (docs/alignment.md §6.6).

use nalgebra::{DMatrix, DVector, Dyn, QR};
use rustfft::num_complex::Complex;
use rustfft::{Fft, FftPlanner};
use std::sync::Arc;

/// A line is kept when its amplitude exceeds this many standard errors of an amplitude estimate:
/// a false detection at 5σ has a probability below 1e-5 per candidate.
pub const DETECTION_SIGMAS: f64 = 5.0;

/// Fewest cycles of a line within the window: a slower "line" is indistinguishable from the trend.
const MIN_CYCLES: f64 = 2.0;

/// Zero-padding of the periodogram grid (grid step = 2π / (PADDING · window)), so the largest grid
/// value lies within an eighth of a resolution cell of the peak.
const PADDING: f64 = 4.0;

/// Gauss–Newton iterations of the joint fit; it starts within a fraction of a resolution cell, so
/// three are ample.
const ITERATIONS: usize = 3;

/// One identified line: z(t) ⊃ A cos(ω t + φ).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SwayLine {
    /// Angular frequency ω, rad/s.
    pub omega: f64,
    /// Amplitude A, unit of the measurement.
    pub amplitude: f64,
    /// 1σ of ω from the fit, rad/s.
    pub omega_sigma: f64,
}

/// What one window's identification found: the lines, and the variance of what neither the
/// trend nor the lines explain.
#[derive(Debug, Clone, PartialEq)]
pub struct LineFit {
    /// The lines, strongest first.
    pub lines: Vec<SwayLine>,
    /// Residual variance of the joint fit of the trend and the lines per degree of freedom
    /// (samples less the linear coefficients and the frequencies), (unit of the measurement)²; at
    /// least the power the sensor noise (`noise_psd` of [`identify`]) has in the lines' band.
    pub residual_var: f64,
}

/// The trend and lines model at the current frequencies: design matrix [trend | cos | sin].
fn design(t: &[f64], trend: &DMatrix<f64>, omegas: &[f64]) -> DMatrix<f64> {
    let m = trend.ncols();
    let mut a = DMatrix::zeros(t.len(), m + 2 * omegas.len());
    a.columns_mut(0, m).copy_from(trend);
    for (j, &w) in omegas.iter().enumerate() {
        for (k, &tk) in t.iter().enumerate() {
            let (sin, cos) = (w * (tk - t[0])).sin_cos();
            a[(k, m + 2 * j)] = cos;
            a[(k, m + 2 * j + 1)] = sin;
        }
    }
    a
}

/// A least-squares fit of z on the columns of a matrix A by Householder QR.
struct LeastSquares {
    /// The factorisation A = QR.
    qr: QR<f64, Dyn, Dyn>,
    /// Qᵀz: its first rows give the coefficients, the rest is the residual in Q's other columns.
    qtz: DVector<f64>,
    /// The coefficients.
    x: DVector<f64>,
}

/// Least squares of z on the columns of `a` (scaled to unit norm or unit sinusoids, so the
/// triangle's diagonal shows a rank deficiency); `None` if rank-deficient.
fn least_squares(a: &DMatrix<f64>, z: &DVector<f64>) -> Option<LeastSquares> {
    let qr = a.clone().qr();
    let triangle = qr.r();
    let diagonal = triangle.diagonal().abs();
    let largest = diagonal.max();
    if !diagonal.iter().all(|&d| d > 1e-12 * largest) {
        return None;
    }
    let mut qtz = z.clone();
    qr.q_tr_mul(&mut qtz);
    let x = triangle.solve_upper_triangular(&qtz.rows(0, a.ncols()).into_owned())?;
    Some(LeastSquares { qr, qtz, x })
}

/// Least-squares coefficients and residual of z on the columns of `a`; `None` if rank-deficient.
fn solve(a: &DMatrix<f64>, z: &DVector<f64>) -> Option<(DVector<f64>, DVector<f64>)> {
    let x = least_squares(a, z)?.x;
    let r = z - a * &x;
    Some((x, r))
}

/// Identifies the lines in the samples (`t`, `z`) of one window (uniformly spaced), whose trend is
/// spanned by the columns of `trend` (one row per sample): at most `max_lines` lines, strongest
/// first, frequencies
/// between [`MIN_CYCLES`] per window and the Nyquist frequency of the sample spacing.
///
/// `noise_psd(ω)` is the two-sided power spectral density of the sensor noise in the measurement
/// ((unit)²·s): a line must stand out of it too, σ_A² = 2·S(ω)/T over a window T, since the random
/// walks that the sensor noise drives are red and the residual's white level understates them at
/// low frequency.
pub fn identify(
    t: &[f64],
    z: &[f64],
    trend: &DMatrix<f64>,
    max_lines: usize,
    noise_psd: impl Fn(f64) -> f64,
) -> Option<LineFit> {
    let n = t.len();
    let m = trend.ncols();
    if n < 2 * m + 3 || z.len() != n || trend.nrows() != n {
        return None;
    }
    let span = t[n - 1] - t[0];
    if span <= 0.0 {
        return None;
    }
    let dt = span / (n - 1) as f64;
    // The trend's columns differ by orders of magnitude: scale each to unit norm.
    let mut trend = trend.clone();
    for mut c in trend.column_iter_mut() {
        let norm = c.norm();
        if norm > 0.0 {
            c /= norm;
        }
    }
    let trend = &trend;
    let zv = DVector::from_column_slice(z);
    let (w_lo, w_hi) = (
        MIN_CYCLES * std::f64::consts::TAU / span,
        std::f64::consts::PI / dt,
    );
    let step = std::f64::consts::TAU / (PADDING * span);
    let grid: Vec<f64> = (0..)
        .map(|k| w_lo + step * k as f64)
        .take_while(|&w| w <= w_hi)
        .collect();
    // The grid is the bins `first..` of a DFT of the window zero-padded to PADDING times its
    // span (ω_m = m·step, m = MIN_CYCLES·PADDING + k): an FFT gives the whole periodogram.
    let first = (MIN_CYCLES * PADDING) as usize;
    let fft = FftPlanner::new().plan_fft_forward(PADDING as usize * (n - 1));
    let mut omegas: Vec<f64> = Vec::new();
    let (_, mut residual) = solve(&design(t, trend, &omegas), &zv)?;
    let mut residual_var = residual.norm_squared() / (n - m) as f64;
    let mut lines: Vec<SwayLine> = Vec::new();
    while omegas.len() < max_lines && grid.len() >= 3 {
        // The largest peak of the residual's periodogram on the grid, refined by a parabola
        // through the grid.
        let p = periodogram(&residual, first, grid.len(), &fft);
        let best = (0..p.len()).fold(0, |b, k| if p[k] > p[b] { k } else { b });
        let mut w = grid[best];
        if best > 0 && best + 1 < p.len() {
            let (a, b, c) = (p[best - 1], p[best], p[best + 1]);
            let d = a - 2.0 * b + c;
            if d < 0.0 {
                w += step * 0.5 * (a - c) / d;
            }
        }
        let mut trial = omegas.clone();
        trial.push(w);
        let Some((fit, cov_scale, r)) = gauss_newton(t, trend, &zv, &mut trial) else {
            break;
        };
        let var = r.norm_squared() / (n as f64 - fit.len() as f64 - trial.len() as f64).max(1.0);
        let j = trial.len() - 1;
        let amplitude = fit[m + 2 * j].hypot(fit[m + 2 * j + 1]);
        let amplitude_sigma = (2.0 * var / n as f64)
            .max(2.0 * noise_psd(trial[j]) / span)
            .sqrt();
        // The joint fit moves every frequency, not only the new one's: each must stay in the band
        // (a "line" slower than the band is a trend the Earth terms already span, and fitted
        // against them it leaves both undetermined) and apart from the others. A frequency the
        // fit turns negative is the same sinusoid at |ω|.
        let in_band = trial.iter().all(|&o| (w_lo..=w_hi).contains(&o.abs()));
        let distinct = (0..trial.len())
            .all(|a| (0..a).all(|b| (trial[a].abs() - trial[b].abs()).abs() > 0.5 * step));
        if !(amplitude > DETECTION_SIGMAS * amplitude_sigma && distinct && in_band) {
            break;
        }
        omegas = trial;
        residual = r;
        residual_var = var;
        lines = omegas
            .iter()
            .enumerate()
            .map(|(j, &omega)| SwayLine {
                omega: omega.abs(),
                amplitude: fit[m + 2 * j].hypot(fit[m + 2 * j + 1]),
                omega_sigma: (var * cov_scale[j]).sqrt(),
            })
            .collect();
    }
    // The configured sensor's noise leaves its power in the lines' band in the residual (the
    // trend spans the rest): less in a window is chance, a sensor better than its specification or
    // data without noise, and the filter, whose disturbance states carry the specified noise, is
    // not told a measurement is more precise than that (a noise-free window gave 2e-11 m², 4 µm,
    // against P^{b0} of 1e9 m at 4 h: the filter's covariance lost its precision over hours).
    let specified: f64 =
        grid.iter().map(|&w| noise_psd(w)).sum::<f64>() * step / std::f64::consts::PI;
    Some(LineFit {
        lines,
        residual_var: residual_var.max(specified),
    })
}

/// |Σ_j r_j e^{−iω_m jΔ}|² at the bins `first..first + len` of `fft` (of the residual
/// zero-padded to the FFT's length).
fn periodogram(
    residual: &DVector<f64>,
    first: usize,
    len: usize,
    fft: &Arc<dyn Fft<f64>>,
) -> Vec<f64> {
    let mut buf = vec![Complex::new(0.0, 0.0); fft.len()];
    for (b, &r) in buf.iter_mut().zip(residual.iter()) {
        b.re = r;
    }
    fft.process(&mut buf);
    buf.iter()
        .skip(first)
        .take(len)
        .map(|c| c.norm_sqr())
        .collect()
}

/// Joint fit of the trend and the lines, frequencies included (Gauss–Newton from `omegas`, which it
/// refines): the linear coefficients, the diagonal of (JᵀJ)⁻¹ for each frequency and the residual.
///
/// Each iteration factors the design matrix A once (Householder QR): its coefficients x, and the
/// frequencies' step from the Jacobian columns E projected off A's span (Qᵀ E below A's rows),
/// which is the frequencies' part of the full Gauss–Newton step on [A | E], since the residual is
/// already orthogonal to A; (Eᵀ(I − P_A)E)⁻¹ is likewise the frequencies' block of (JᵀJ)⁻¹.
fn gauss_newton(
    t: &[f64],
    trend: &DMatrix<f64>,
    z: &DVector<f64>,
    omegas: &mut [f64],
) -> Option<(DVector<f64>, Vec<f64>, DVector<f64>)> {
    let (n, m, lines) = (t.len(), trend.ncols(), omegas.len());
    let lin = m + 2 * lines;
    let mut iteration = 0;
    loop {
        let a = design(t, trend, omegas);
        let LeastSquares { qr, qtz, x } = least_squares(&a, z)?;
        let r = z - &a * &x;
        // ∂/∂ω_j of c cos(ωτ) + s sin(ωτ) is τ(−c sin(ωτ) + s cos(ωτ)), from A's own columns.
        let mut e = DMatrix::from_fn(n, lines, |k, j| {
            let (c, s) = (x[m + 2 * j], x[m + 2 * j + 1]);
            (t[k] - t[0]) * (-c * a[(k, m + 2 * j + 1)] + s * a[(k, m + 2 * j)])
        });
        qr.q_tr_mul(&mut e);
        let e = e.rows(lin, n - lin).into_owned();
        if iteration == ITERATIONS {
            let inv = (e.transpose() * &e).try_inverse()?;
            let scale = (0..lines).map(|j| inv[(j, j)]).collect();
            return Some((x, scale, r));
        }
        let (d, _) = solve(&e, &qtz.rows(lin, n - lin).into_owned())?;
        for (w, d) in omegas.iter_mut().zip(d.iter()) {
            *w += d;
        }
        iteration += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fft_periodogram_is_the_direct_sum_on_the_grid() {
        let n = 301;
        let dt = 1.0;
        let span = (n - 1) as f64 * dt;
        let step = std::f64::consts::TAU / (PADDING * span);
        let r = DVector::from_fn(n, |j, _| ((j * 7919) % 113) as f64 / 113.0 - 0.5);
        let first = (MIN_CYCLES * PADDING) as usize;
        assert_eq!(
            first as f64,
            MIN_CYCLES * PADDING,
            "the band starts on a bin"
        );
        let fft = FftPlanner::new().plan_fft_forward(PADDING as usize * (n - 1));
        let len = 2 * (n - 1) - first;
        let p = periodogram(&r, first, len, &fft);
        for (k, got) in p.iter().enumerate() {
            let w = (first + k) as f64 * step;
            let (c, s) = r.iter().enumerate().fold((0.0, 0.0), |(c, s), (j, &x)| {
                let (sn, cs) = (w * j as f64 * dt).sin_cos();
                (c + x * cs, s + x * sn)
            });
            let want = c * c + s * s;
            assert!(
                (got - want).abs() <= 1e-9 * (1.0 + want),
                "bin {k}: {got} vs {want}"
            );
        }
    }

    /// The frequencies' variance factors from the projected Jacobian are the frequency block of
    /// the full (JᵀJ)⁻¹ of [A | E], and the step has converged: two lines on a cubic, 90 s at 1 Hz.
    #[test]
    fn the_projected_step_is_the_full_gauss_newton() {
        let t: Vec<f64> = (0..=90).map(f64::from).collect();
        let z: Vec<f64> = t
            .iter()
            .map(|&t| {
                0.2 * t * t - t
                    + 0.7 * (0.61 * t + 0.3).cos()
                    + 0.2 * (1.37 * t - 0.8).sin()
                    + 1e-3 * (t * 2.9).sin()
            })
            .collect();
        let trend = cubic(&t);
        let mut trend_unit = trend.clone();
        for mut c in trend_unit.column_iter_mut() {
            let norm = c.norm();
            c /= norm;
        }
        let zv = DVector::from_column_slice(&z);
        let mut omegas = [0.6, 1.38];
        let (x, scale, r) = gauss_newton(&t, &trend_unit, &zv, &mut omegas).unwrap();
        assert!((omegas[0] - 0.61).abs() < 1e-4 && (omegas[1] - 1.37).abs() < 1e-4);
        let a = design(&t, &trend_unit, &omegas);
        let (m, lin) = (trend_unit.ncols(), a.ncols());
        let mut jac = DMatrix::zeros(t.len(), lin + 2);
        jac.columns_mut(0, lin).copy_from(&a);
        for (j, &w) in omegas.iter().enumerate() {
            for (k, &tk) in t.iter().enumerate() {
                let (sn, cs) = (w * tk).sin_cos();
                jac[(k, lin + j)] = tk * (-x[m + 2 * j] * sn + x[m + 2 * j + 1] * cs);
            }
        }
        let inv = (jac.transpose() * &jac).try_inverse().unwrap();
        for j in 0..2 {
            let full = inv[(lin + j, lin + j)];
            assert!(
                (scale[j] / full - 1.0).abs() < 1e-6,
                "{j}: {} vs {full}",
                scale[j]
            );
        }
        // Converged: the full step on the residual moves no frequency by more than 1e-9 rad/s.
        let step = inv * jac.transpose() * &r;
        assert!(
            step[lin].abs() < 1e-9 && step[lin + 1].abs() < 1e-9,
            "{step}"
        );
    }

    /// Trend columns 1, t, t², t³.
    fn cubic(t: &[f64]) -> DMatrix<f64> {
        DMatrix::from_fn(t.len(), 4, |k, c| t[k].powi(c as i32))
    }

    /// White measurement noise of 1σ 1e-5 at 1 Hz: two-sided PSD σ²·Δt.
    const PSD: f64 = 1e-10;

    /// Two lines on a quadratic trend, 60 s at 1 Hz, with a disturbance far below the noise level:
    /// both found, frequencies and amplitudes recovered, nothing more.
    #[test]
    fn finds_two_lines_on_a_trend() {
        let t: Vec<f64> = (0..=60).map(f64::from).collect();
        let (w1, w2) = (std::f64::consts::TAU / 7.3, std::f64::consts::TAU / 3.1);
        let z: Vec<f64> = t
            .iter()
            .map(|&t| {
                4.9 * t * t + 0.3 * t - 2.0
                    + 0.8 * (w1 * t + 0.4).cos()
                    + 0.05 * (w2 * t - 1.0).sin()
                    + 1e-6 * (t * 12.345).sin()
            })
            .collect();
        let found = identify(&t, &z, &cubic(&t), 6, |_| PSD).unwrap();
        assert_eq!(found.lines.len(), 2, "{found:?}");
        let l = &found.lines;
        assert!((l[0].omega - w1).abs() < 1e-6 && (l[0].amplitude - 0.8).abs() < 1e-5);
        assert!((l[1].omega - w2).abs() < 1e-5 && (l[1].amplitude - 0.05).abs() < 1e-5);
    }

    /// The residual variance is what neither the trend nor the lines explain: white noise of a known
    /// variance on a trend and a line, 120 s at 1 Hz, gives it back within its sampling error
    /// (about 13 % at 1σ for 110 degrees of freedom, checked at 3σ); and without the noise it
    /// vanishes, unless a sensor noise is specified.
    #[test]
    fn the_residual_variance_is_the_white_noise_left() {
        use rand::SeedableRng;
        use rand_distr::{Distribution, StandardNormal};
        let t: Vec<f64> = (0..=120).map(f64::from).collect();
        let w = std::f64::consts::TAU / 9.0;
        let signal = |t: f64| 4.9 * t * t - 0.2 * t + 0.3 * (w * t + 1.0).cos();
        let sigma = 0.01;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let z: Vec<f64> = t
            .iter()
            .map(|&t| {
                let e: f64 = StandardNormal.sample(&mut rng);
                signal(t) + sigma * e
            })
            .collect();
        let fit = identify(&t, &z, &cubic(&t), 6, |_| PSD).unwrap();
        assert_eq!(fit.lines.len(), 1, "{fit:?}");
        let ratio = fit.residual_var / (sigma * sigma);
        assert!((ratio - 1.0).abs() < 0.4, "{ratio}");
        let clean: Vec<f64> = t.iter().map(|&t| signal(t)).collect();
        let fit = identify(&t, &clean, &cubic(&t), 6, |_| 0.0).unwrap();
        assert!(fit.residual_var < 1e-20, "{}", fit.residual_var);
        // With a specified sensor noise it is that noise's power in the band (2 cycles per window
        // to Nyquist) instead: white of two-sided PSD S gives S·(π/Δt − ω_lo)/π.
        let fit = identify(&t, &clean, &cubic(&t), 6, |_| PSD).unwrap();
        let band = PSD * (std::f64::consts::PI - 2.0 * std::f64::consts::TAU / 120.0)
            / std::f64::consts::PI;
        assert!(
            (fit.residual_var / band - 1.0).abs() < 0.01,
            "{} against {band}",
            fit.residual_var
        );
    }

    /// Every line found lies in the band (at least two cycles in the window, at most the Nyquist
    /// frequency) and apart from the others, whatever the joint fit does to the earlier lines'
    /// frequencies when a new one joins: random sums of sinusoids of periods 3–200 s (some slower
    /// than the window, which the cubic trend spans only in part) over 60 s at 1 Hz.
    #[test]
    fn every_line_stays_in_the_band() {
        use rand::{Rng, SeedableRng};
        let t: Vec<f64> = (0..=60).map(f64::from).collect();
        let (w_lo, w_hi) = (2.0 * std::f64::consts::TAU / 60.0, std::f64::consts::PI);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(17);
        for case in 0..100 {
            let waves: Vec<(f64, f64, f64)> = (0..rng.gen_range(1..=5))
                .map(|_| {
                    let period: f64 = 3.0 * (200.0_f64 / 3.0).powf(rng.gen_range(0.0..1.0));
                    let amplitude = rng.gen_range(0.01..1.0) * (period / 10.0).powi(2);
                    (
                        std::f64::consts::TAU / period,
                        amplitude,
                        rng.gen_range(0.0..6.3),
                    )
                })
                .collect();
            let z: Vec<f64> = t
                .iter()
                .map(|&t| {
                    let sway: f64 = waves.iter().map(|&(w, a, p)| a * (w * t + p).cos()).sum();
                    4.9 * t * t + sway
                })
                .collect();
            let Some(fit) = identify(&t, &z, &cubic(&t), 6, |_| PSD) else {
                continue;
            };
            let step = std::f64::consts::TAU / (PADDING * 60.0);
            for (a, l) in fit.lines.iter().enumerate() {
                assert!(
                    (w_lo..=w_hi).contains(&l.omega),
                    "case {case}: line {a} at {} rad/s, outside [{w_lo}, {w_hi}]: {waves:?}",
                    l.omega
                );
                for b in &fit.lines[..a] {
                    assert!(
                        (l.omega - b.omega).abs() > 0.5 * step,
                        "case {case}: {fit:?}"
                    );
                }
            }
        }
    }

    /// A trend alone, with a disturbance below the noise level, gives no line.
    #[test]
    fn a_trend_alone_has_no_line() {
        let t: Vec<f64> = (0..=60).map(f64::from).collect();
        let z: Vec<f64> = t
            .iter()
            .map(|&t| 4.9 * t * t + 1e-3 * t * t * t + 1e-6 * (t * 7.77).sin())
            .collect();
        let found = identify(&t, &z, &cubic(&t), 6, |_| PSD).unwrap();
        assert!(found.lines.is_empty(), "{found:?}");
    }
}
