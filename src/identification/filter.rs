//! One axis's parameter filter: recursive least squares (eq. 19), the seed paper's adaptive Kalman
//! filter whose measurement variance is the recursive innovation variance Λ (eq. 20), or a Kalman
//! filter that also carries the tilt random walk (and the sway band) as disturbance states with a
//! fixed R; a Sage–Husa R (eq. 21) is available as a gain law.

// Index loops mirror the matrix equations (P H, Φ P Φᵀ) over the active dimension.
#![allow(clippy::needless_range_loop)]

use super::basis::{Domain, MAX_PARAMS};
use super::sway::{identify, SwayLine};
use crate::earth::OMEGA_IE;

/// Most sway lines an axis carries.
pub const MAX_LINES: usize = 6;
/// Disturbance states: tilt walk (≤ 3), sway band (2) and two per sway line.
const MAX_DIST: usize = 5 + 2 * MAX_LINES;
/// Parameters plus the disturbance states.
const MAX_STATES: usize = MAX_PARAMS + MAX_DIST;

/// How the measurement-noise variance in the gain is chosen.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case", tag = "law")]
pub enum NoiseLaw {
    /// Fixed R (RLS): for constant parameters and a diffuse P0 it cancels out of the gain.
    Fixed {
        /// Measurement variance R, (unit of the measurement)².
        r: f64,
    },
    /// Adaptive Λ_{k+1} = Λ_k + d_k (e_k² − Λ_k) with d_k = 1/(k+1) (`fading` = 1) or the fading-memory
    /// weight (1−b)/(1−b^{k+1}) for `fading` = b < 1; needs no noise statistics (eq. 20).
    Adaptive {
        /// Initial Λ_0, (unit of the measurement)².
        lambda0: f64,
        /// Fading factor b ∈ (0, 1]; 1 is the plain running mean.
        fading: f64,
    },
    /// Sage–Husa R̂_k = R̂_{k−1} + (e_k² − H P⁻ Hᵀ − R̂_{k−1})/k, clamped at `r_min` (eq. 21).
    SageHusa {
        /// Lower bound of R̂, (unit of the measurement)².
        r_min: f64,
    },
    /// The joint extended Kalman filter of the model and of an AR model of the differenced
    /// measurement's coloured noise, its order selected from the data up to `order`, Λ its
    /// recursively estimated innovation variance; run by [`super::coloured::ColouredFilter`], not
    /// by [`AxisFilter`].
    Coloured {
        /// Largest order p of the AR noise model, 0–[`super::coloured::MAX_AR_ORDER`] (0: the
        /// differenced noise taken as white).
        order: usize,
    },
}

/// The tilt random walk of C_b^{b0}, driven by the gyro angle random walk, seen on one axis of V^{b0}
/// (or P^{b0}) as an integrated (twice-integrated) random walk, plus the accelerometer velocity random
/// walk. Carried as extra Kalman states so the fit weighs the data by their true correlation.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Disturbance {
    /// Gyro angle random walk, rad/√s.
    pub arw: f64,
    /// Accelerometer velocity random walk, m/s/√s.
    pub vrw: f64,
    /// Specific-force magnitude that the tilt acts on, m/s² (g).
    pub g: f64,
    /// Linear sway of the mooring as a fixed band, if modelled.
    pub sway: Option<SwayBand>,
    /// Linear sway as lines identified from the data, if modelled.
    pub lines: Option<SwayLines>,
    /// Whether the walk's share on each axis follows the up direction as gravity turns in b0
    /// ([`AxisForce`]); false holds the share of the first epoch's up direction.
    pub follow_up: bool,
}

/// The linear sway identified from the data as spectral lines (§6.6): the lines of each axis's
/// measurements from t0 to `window_s`, then to twice that, and so on up to `max_window_s`
/// ([`super::sway::identify`]), each line carried as a tuned oscillator. The updates are buffered
/// until the last window, and at the end of each window the filter restarts from its state before
/// the first update, with that window's lines, over the buffered updates: the lines are modelled from
/// t0 on, and a longer window resolves lines closer in frequency.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SwayLines {
    /// s, the first identification window.
    pub window_s: f64,
    /// s, the last identification window (the buffer's length).
    pub max_window_s: f64,
    /// The leading parameters that span the trend the lines are fitted against within a window (the
    /// Earth terms and the offsets); later ones (the rate columns, held by their prior and nothing
    /// within a window) are left out.
    pub trend_params: usize,
}

/// The sway lines an axis filter carries, and the buffered updates until the last window.
#[derive(Debug, Clone, PartialEq)]
struct LineStates {
    /// Identified lines (`count` of them).
    lines: [SwayLine; MAX_LINES],
    count: usize,
    /// Until the last window: the filter as it was before its first update, and the updates so far.
    pending: Option<Pending>,
}

#[derive(Debug, Clone, PartialEq)]
struct Pending {
    /// End of the next window, s since t0.
    window_s: f64,
    max_window_s: f64,
    /// [`SwayLines::trend_params`].
    trend_params: usize,
    fresh: Box<AxisFilter>,
    updates: Vec<(f64, [f64; MAX_PARAMS], f64)>,
}

/// A moored ship's linear sway as a stationary second-order (band-pass) process per b0 axis:
/// r̈ = −ω0² r − 2ζω0 ṙ + w, with stationary 1σ displacement σ_r. Its states let the filter tell the
/// latest oscillation from the smooth Earth signal instead of fitting it (§2.3: the sway displacement
/// is bounded and oscillatory).
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    serde::Serialize,
    serde::Deserialize,
    documented::DocumentedFields,
)]
#[serde(deny_unknown_fields)]
pub struct SwayBand {
    /// s, centre period 2π/ω0 of the band.
    pub period_s: f64,
    /// Damping ratio ζ in (0, 1): 0.5 spreads the band over roughly 0.6-1.8x the centre period.
    pub damping: f64,
    /// m, stationary 1-sigma displacement.
    pub displacement_m: f64,
}

impl SwayBand {
    /// State transition and process noise of [r, ṙ] over dt (exact for the stationary process:
    /// Q = Σ∞ − Φ Σ∞ Φᵀ with Σ∞ = diag(σ², ω0² σ²)).
    fn discrete(&self, dt: f64) -> ([[f64; 2]; 2], [[f64; 2]; 2]) {
        let w0 = std::f64::consts::TAU / self.period_s;
        let z = self.damping.clamp(1e-3, 0.999);
        let wd = w0 * (1.0 - z * z).sqrt();
        let e = (-z * w0 * dt).exp();
        let (s, c) = (wd * dt).sin_cos();
        let phi = [
            [e * (c + z * w0 / wd * s), e * s / wd],
            [-e * w0 * w0 * s / wd, e * (c - z * w0 / wd * s)],
        ];
        let sig = [
            self.displacement_m.powi(2),
            (w0 * self.displacement_m).powi(2),
        ];
        let mut q = [[0.0; 2]; 2];
        for a in 0..2 {
            for b in 0..2 {
                let pss: f64 = (0..2).map(|k| phi[a][k] * sig[k] * phi[b][k]).sum();
                q[a][b] = if a == b { sig[a] } else { 0.0 } - pss;
            }
        }
        (phi, q)
    }

    /// Stationary covariance diag(σ², ω0² σ²).
    fn stationary(&self) -> [f64; 2] {
        let w0 = std::f64::consts::TAU / self.period_s;
        [
            self.displacement_m.powi(2),
            (w0 * self.displacement_m).powi(2),
        ]
    }
}

/// Snapshot of one axis's identification, enough to reconstruct and to propagate uncertainty.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisSnapshot {
    /// Number of active parameters n ≤ [`MAX_PARAMS`].
    pub n: usize,
    /// Parameter estimate X̂_i (first n entries).
    pub x: [f64; MAX_PARAMS],
    /// Parameter covariance P_i (upper-left n×n), in units of `noise_var`.
    pub p: [[f64; MAX_PARAMS]; MAX_PARAMS],
    /// Scale of `p`: the innovation variance for RLS and Λ for the adaptive law (whose P is relative to
    /// them), 1 for the disturbance model and Sage–Husa (whose P is absolute).
    pub noise_var: f64,
    /// Σ e_k² / S_k over the measurement updates so far: each innovation squared over the variance the
    /// model predicted for it (S_k = H P⁻ Hᵀ + R, in the units of `p` before `noise_var`). Its mean
    /// is 1 when the data fit the model (a χ² per degree of freedom).
    pub nis_sum: f64,
    /// Measurement updates so far (the degrees of freedom of `nis_sum`).
    pub updates: u64,
}

impl AxisSnapshot {
    /// X̂_i · w.
    pub fn dot_x(&self, w: &[f64; MAX_PARAMS]) -> f64 {
        (0..self.n).map(|j| self.x[j] * w[j]).sum()
    }

    /// wᵀ P_i w · noise_var, the variance of X̂_i · w. The terms of zero weights (the sway offsets
    /// in the reconstruction's weights) are zero and left out: the sum is the same, in half the
    /// operations for the position model's first vector (evaluated every epoch).
    pub fn quadratic_form(&self, w: &[f64; MAX_PARAMS]) -> f64 {
        let mut active = [0; MAX_PARAMS];
        let mut m = 0;
        for j in 0..self.n {
            if w[j] != 0.0 {
                active[m] = j;
                m += 1;
            }
        }
        let mut q = 0.0;
        for &a in &active[..m] {
            for &b in &active[..m] {
                q += w[a] * self.p[a][b] * w[b];
            }
        }
        q.max(0.0) * self.noise_var
    }
}

/// One axis's recursive identification of constant parameters X_i from z_k = H_k X_i (+ disturbance) + σ_k.
#[derive(Debug, Clone, PartialEq)]
pub struct AxisFilter {
    n: usize,
    /// Total states: n parameters, then the disturbance states.
    dim: usize,
    x: [f64; MAX_STATES],
    p: [[f64; MAX_STATES]; MAX_STATES],
    law: NoiseLaw,
    /// Λ_k (adaptive), R (fixed) or R̂ (Sage–Husa).
    lambda: f64,
    /// Running innovation variance, the scale of the RLS covariance.
    innovation_var: f64,
    k: u64,
    /// b^k, for the fading-memory weight.
    fading_pow: f64,
    /// Σ e_k² / S_k, the normalised innovations squared.
    nis_sum: f64,
    /// Disturbance: domain and the per-axis process noise densities (tilt, VRW), and the sway band.
    disturbance: Option<(Domain, f64, f64, Option<SwayBand>)>,
    /// Sway lines, when identified from the data.
    lines: Option<LineStates>,
    /// The axis's specific force, for the share of the tilt walk it sees (with the disturbance).
    force: Option<AxisForce>,
    last_t: f64,
}

/// Longest time over which an axis's specific force is averaged, s: longer than the sway periods
/// the filter models (at most 600 s) and short against the Earth's turn of gravity in b0 (1/ω_ie ≈
/// 13 700 s), whose lag it then keeps under 0.05 rad.
const FORCE_AVERAGE_S: f64 = 600.0;

/// One axis's specific force f_i, from its own measurements (the second difference of P^{b0}_i, the
/// first of V^{b0}_i), averaged over [`FORCE_AVERAGE_S`]: the tilt walk of C_b^{b0} moves the axis by
/// (f × φ)_i, whose intensity (g N)²(1 − u_i²) follows the up direction u(t) as gravity turns in b0
/// (by 2 cos L sin(ω_ie t/2), 44° after 4 h at 40° latitude), so the share of an axis that was
/// vertical at t0 grows from 0 to about a half.
#[derive(Debug, Clone, Copy, PartialEq)]
struct AxisForce {
    /// (g N)², the walk's intensity across gravity, m²/s⁵.
    across: f64,
    /// m/s², the specific force's magnitude.
    g: f64,
    /// The last two measurements (t, z), oldest first.
    last: [Option<(f64, f64)>; 2],
    /// Averaged f_i, m/s², and the number of values in it.
    mean: Option<(f64, u64)>,
}

impl AxisForce {
    /// Takes the measurement `z` at `t`.
    fn observe(&mut self, domain: Domain, t: f64, z: f64) {
        let raw = match (domain, self.last) {
            (Domain::Velocity, [_, Some((t1, z1))]) if t > t1 => Some((z - z1) / (t - t1)),
            (Domain::Position, [Some((t0, z0)), Some((t1, z1))]) if t > t1 && t1 > t0 => {
                Some(2.0 * ((z - z1) / (t - t1) - (z1 - z0) / (t1 - t0)) / (t - t0))
            }
            _ => None,
        };
        if let Some(raw) = raw {
            let dt = t - self.last[1].map_or(t, |l| l.0);
            let (mean, k) = self.mean.unwrap_or((raw, 0));
            let k = k + 1;
            let weight = (1.0 / k as f64).max((dt / FORCE_AVERAGE_S).min(1.0));
            self.mean = Some((mean + (raw - mean) * weight, k));
        }
        self.last = [self.last[1], Some((t, z))];
    }

    /// The walk's intensity on this axis, (g N)²(1 − u_i²), or `None` before the force is known.
    fn intensity(&self) -> Option<f64> {
        let (f, _) = self.mean?;
        let share = (1.0 - (f / self.g).powi(2)).clamp(0.0, 1.0);
        Some(self.across * share)
    }
}

impl AxisFilter {
    /// A filter of `n` parameters with X0 = 0 and P0 = diag(p0_sigma²), without disturbance states.
    pub fn new(n: usize, p0_sigma: &[f64; MAX_PARAMS], law: NoiseLaw) -> Self {
        let mut p = [[0.0; MAX_STATES]; MAX_STATES];
        for j in 0..n {
            p[j][j] = p0_sigma[j] * p0_sigma[j];
        }
        let lambda = match law {
            NoiseLaw::Fixed { r } => r,
            NoiseLaw::Adaptive { lambda0, .. } => lambda0,
            NoiseLaw::SageHusa { r_min } => r_min,
            NoiseLaw::Coloured { .. } => 1.0,
        };
        AxisFilter {
            n,
            dim: n,
            x: [0.0; MAX_STATES],
            p,
            law,
            lambda,
            innovation_var: 0.0,
            k: 0,
            fading_pow: 1.0,
            nis_sum: 0.0,
            disturbance: None,
            lines: None,
            force: None,
            last_t: 0.0,
        }
    }

    /// Adds the tilt random-walk states for an axis of `domain` whose share of the tilt is `coupling`
    /// (1 − u_i² for the unit up direction u in b0; the tilt does not move the axis along gravity)
    /// until the axis's own specific force is known; from then on the share follows u(t)
    /// ([`AxisForce`]).
    pub fn with_disturbance(mut self, domain: Domain, d: &Disturbance, coupling: f64) -> Self {
        let tilt = self.tilt_states(domain);
        self.dim = self.n + tilt + if d.sway.is_some() { 2 } else { 0 };
        if let Some(band) = d.sway {
            let sig = band.stationary();
            self.p[self.n + tilt][self.n + tilt] = sig[0];
            self.p[self.n + tilt + 1][self.n + tilt + 1] = sig[1];
        }
        let q_tilt = (d.g * d.arw).powi(2) * coupling.clamp(0.0, 1.0);
        self.disturbance = Some((domain, q_tilt, d.vrw * d.vrw, d.sway));
        self.force = d.follow_up.then_some(AxisForce {
            across: (d.g * d.arw).powi(2),
            g: d.g,
            last: [None; 2],
            mean: None,
        });
        if let Some(l) = d.lines {
            self.lines = Some(LineStates {
                lines: [SwayLine {
                    omega: 0.0,
                    amplitude: 0.0,
                    omega_sigma: 0.0,
                }; MAX_LINES],
                count: 0,
                pending: None,
            });
            let fresh = Box::new(self.clone());
            if let Some(ls) = self.lines.as_mut() {
                ls.pending = Some(Pending {
                    window_s: l.window_s,
                    max_window_s: l.max_window_s.max(l.window_s),
                    trend_params: l.trend_params,
                    fresh,
                    updates: Vec::new(),
                });
            }
        }
        self
    }

    /// First state of the sway lines.
    fn line_offset(&self) -> usize {
        let Some((domain, _, _, sway)) = self.disturbance else {
            return self.n;
        };
        self.n + self.tilt_states(domain) + if sway.is_some() { 2 } else { 0 }
    }

    /// Adds the identified lines as oscillator states: the phasor [A cos θ, A sin θ] of each, θ' = ω,
    /// prior 1σ of twice the identified amplitude per component (the phase is the data's to fit).
    fn add_lines(&mut self, found: &[SwayLine]) {
        let o = self.line_offset();
        let Some(ls) = self.lines.as_mut() else {
            return;
        };
        let count = found.len().min(MAX_LINES);
        ls.lines[..count].copy_from_slice(&found[..count]);
        ls.count = count;
        self.dim = o + 2 * count;
        for j in 0..count {
            let v = (2.0 * found[j].amplitude).powi(2);
            self.p[o + 2 * j][o + 2 * j] = v;
            self.p[o + 2 * j + 1][o + 2 * j + 1] = v;
        }
    }

    /// Number of tilt random-walk states for a domain.
    fn tilt_states(&self, domain: Domain) -> usize {
        if domain == Domain::Position {
            3
        } else {
            2
        }
    }

    /// Whether this filter still needs its disturbance coupling (set at the first update).
    pub fn has_disturbance(&self) -> bool {
        self.disturbance.is_some()
    }

    /// Propagates the disturbance states to time `t`: position [n, ṅ, m] with ṅ' = m + VRW·w,
    /// m' = gN√(1 − u_i(t)²)·w; velocity [n, m] with n' = m + VRW·w.
    fn time_update(&mut self, t: f64) {
        let Some((domain, qt, qv, sway)) = self.disturbance else {
            return;
        };
        // The tilt walk's share on this axis follows the up direction as gravity turns in b0.
        let qt = self.force.and_then(|f| f.intensity()).unwrap_or(qt);
        let dt = t - self.last_t;
        self.last_t = t;
        if dt <= 0.0 {
            return;
        }
        let o = self.n;
        let (phi3, q3): ([[f64; 3]; 3], [[f64; 3]; 3]) = match domain {
            Domain::Position => {
                let (d2, d3, d4, d5) = (dt * dt, dt * dt * dt, dt.powi(4), dt.powi(5));
                (
                    [[1.0, dt, d2 / 2.0], [0.0, 1.0, dt], [0.0, 0.0, 1.0]],
                    [
                        [
                            qt * d5 / 20.0 + qv * d3 / 3.0,
                            qt * d4 / 8.0 + qv * d2 / 2.0,
                            qt * d3 / 6.0,
                        ],
                        [
                            qt * d4 / 8.0 + qv * d2 / 2.0,
                            qt * d3 / 3.0 + qv * dt,
                            qt * d2 / 2.0,
                        ],
                        [qt * d3 / 6.0, qt * d2 / 2.0, qt * dt],
                    ],
                )
            }
            Domain::Velocity => (
                [[1.0, dt, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
                [
                    [qt * dt * dt * dt / 3.0 + qv * dt, qt * dt * dt / 2.0, 0.0],
                    [qt * dt * dt / 2.0, qt * dt, 0.0],
                    [0.0; 3],
                ],
            ),
        };
        // Φ and Q are block-diagonal on the disturbance states: the tilt walk, the band, a rotation
        // per line.
        let tilt = self.tilt_states(domain);
        let mut blocks = [Block::default(); 2 + MAX_LINES];
        blocks[0] = Block {
            first: 0,
            size: tilt,
            phi: phi3,
            q: q3,
        };
        let mut count = 1;
        if let Some(band) = sway {
            let (ps, qs) = band.discrete(dt);
            let pad =
                |m: [[f64; 2]; 2]| [[m[0][0], m[0][1], 0.0], [m[1][0], m[1][1], 0.0], [0.0; 3]];
            blocks[count] = Block {
                first: tilt,
                size: 2,
                phi: pad(ps),
                q: pad(qs),
            };
            count += 1;
        }
        if let Some(ls) = &self.lines {
            // Each phasor turns by ω dt. Its amplitude in b0 changes as the Earth turns the ship's
            // axes against b0 (at most ω_ie·A per s) and its phase runs off by δω·t for a frequency
            // off by δω: a random walk whose variance by time t matches both, A²(ω_ie² + σ_ω²)·t.
            let base = self.line_offset() - o;
            for (j, l) in ls.lines[..ls.count].iter().enumerate() {
                let (sn, cs) = (l.omega * dt).sin_cos();
                let qj = l.amplitude.powi(2) * (OMEGA_IE.powi(2) + l.omega_sigma.powi(2)) * t * dt;
                blocks[count] = Block {
                    first: base + 2 * j,
                    size: 2,
                    phi: [[cs, -sn, 0.0], [sn, cs, 0.0], [0.0; 3]],
                    q: [[qj, 0.0, 0.0], [0.0, qj, 0.0], [0.0; 3]],
                };
                count += 1;
            }
        }
        let dim = self.dim;
        // x_d ← Φ x_d, P ← Φ P Φᵀ + Q, with Φ the identity on the parameters: each block turns its
        // own entries (the other terms of the full products are zero), first its columns of P, then
        // its rows.
        for b in &blocks[..count] {
            let lo = o + b.first;
            let x = b.turn(|j| self.x[lo + j]);
            self.x[lo..lo + b.size].copy_from_slice(&x[..b.size]);
            for r in 0..dim {
                let row = b.turn(|j| self.p[r][lo + j]);
                self.p[r][lo..lo + b.size].copy_from_slice(&row[..b.size]);
            }
        }
        for b in &blocks[..count] {
            let lo = o + b.first;
            for c in 0..dim {
                let column = b.turn(|j| self.p[lo + j][c]);
                for a in 0..b.size {
                    self.p[lo + a][c] = column[a];
                }
            }
            for a in 0..b.size {
                for j in 0..b.size {
                    self.p[lo + a][lo + j] += b.q[a][j];
                }
            }
        }
    }

    /// One measurement update at time `t` (s since t0) with regressor `h` (first n entries) and
    /// measurement `z`. Until the last sway window the update is also buffered; at the end of each
    /// window the lines are identified and the filter restarts from its state before the first
    /// update, with the lines, over the buffered updates.
    pub fn update(&mut self, t: f64, h: &[f64; MAX_PARAMS], z: f64) {
        self.step(t, h, z);
        let Some(pending) = self.lines.as_mut().and_then(|l| l.pending.as_mut()) else {
            return;
        };
        pending.updates.push((t, *h, z));
        // The window closes at its last update: the next one (an interval on) would lie past it.
        let interval = match pending.updates.len() {
            0 | 1 => 0.0,
            k => t - pending.updates[k - 2].0,
        };
        if t + interval < pending.window_s + 1e-9 {
            return;
        }
        let Some(mut pending) = self.lines.as_mut().and_then(|l| l.pending.take()) else {
            return;
        };
        let u = &pending.updates;
        let times: Vec<f64> = u.iter().map(|u| u.0).collect();
        let values: Vec<f64> = u.iter().map(|u| u.2).collect();
        let columns = pending.trend_params.min(self.n);
        let trend = nalgebra::DMatrix::from_fn(u.len(), columns, |k, c| u[k].1[c]);
        // The sensor noise in the measurement: the velocity random walk and the tilt walk, once
        // (velocity) or twice (position) integrated.
        let (domain, qt, qv) = self
            .disturbance
            .map_or((Domain::Position, 0.0, 0.0), |(d, qt, qv, _)| (d, qt, qv));
        let psd = |w: f64| {
            let w2 = w * w;
            match domain {
                Domain::Velocity => qv / w2 + qt / (w2 * w2),
                Domain::Position => qv / (w2 * w2) + qt / (w2 * w2 * w2),
            }
        };
        let found = identify(&times, &values, &trend, MAX_LINES, psd);
        let mut restarted = (*pending.fresh).clone();
        if let Some(fit) = &found {
            restarted.add_lines(&fit.lines);
            if let NoiseLaw::Fixed { .. } = restarted.law {
                // What the trend, the lines and the sensor's walks leave is the white measurement
                // variance, bounded below by the rounding of the measurement itself.
                let scale = values.iter().fold(0.0, |a: f64, v| a.max(v.abs()));
                restarted.lambda = fit.residual_var.max((f64::EPSILON * scale).powi(2));
            }
        }
        for (t, h, z) in &pending.updates {
            restarted.step(*t, h, *z);
        }
        if pending.window_s < pending.max_window_s {
            pending.window_s = (2.0 * pending.window_s).min(pending.max_window_s);
            if let Some(ls) = restarted.lines.as_mut() {
                ls.pending = Some(pending);
            }
        }
        *self = restarted;
    }

    /// The Kalman time and measurement update.
    fn step(&mut self, t: f64, h: &[f64; MAX_PARAMS], z: f64) {
        self.time_update(t);
        let (n, dim) = (self.n, self.dim);
        let mut hf = [0.0; MAX_STATES];
        hf[..n].copy_from_slice(&h[..n]);
        if let Some((domain, _, _, sway)) = self.disturbance {
            // The measured axis carries the tilt disturbance and the sway displacement (or velocity).
            hf[n] = 1.0;
            if sway.is_some() {
                let tilt = self.tilt_states(domain);
                hf[n + tilt + usize::from(domain == Domain::Velocity)] = 1.0;
            }
        }
        if let Some(ls) = &self.lines {
            // ... and the first component of each line's phasor (in the measurement's unit).
            let o = self.line_offset();
            for j in 0..ls.count {
                hf[o + 2 * j] = 1.0;
            }
        }
        let mut ph = [0.0; MAX_STATES];
        for a in 0..dim {
            ph[a] = (0..dim).map(|b| self.p[a][b] * hf[b]).sum();
        }
        let s: f64 = (0..dim).map(|a| hf[a] * ph[a]).sum();
        let e = z - (0..dim).map(|a| hf[a] * self.x[a]).sum::<f64>();
        self.k += 1;
        if let NoiseLaw::SageHusa { r_min } = self.law {
            self.lambda = (self.lambda + (e * e - s - self.lambda) / self.k as f64).max(r_min);
        }
        let denom = s + self.lambda;
        self.nis_sum += e * e / denom;
        for a in 0..dim {
            self.x[a] += ph[a] / denom * e;
        }
        // P ← P − K (P H)ᵀ, written symmetric so rounding cannot break symmetry.
        for a in 0..dim {
            for b in a..dim {
                let v = self.p[a][b] - ph[a] * ph[b] / denom;
                self.p[a][b] = v;
                self.p[b][a] = v;
            }
        }
        if let NoiseLaw::Adaptive { fading, .. } = self.law {
            let d = if fading < 1.0 {
                self.fading_pow *= fading;
                (1.0 - fading) / (1.0 - self.fading_pow * fading)
            } else {
                1.0 / (self.k + 1) as f64
            };
            self.lambda += (e * e - self.lambda) * d;
        }
        self.innovation_var += (e * e - self.innovation_var) / self.k as f64;
        if let (Some(force), Some((domain, ..))) = (self.force.as_mut(), self.disturbance) {
            force.observe(domain, t, z);
        }
    }

    /// The current estimate and covariance.
    pub fn snapshot(&self) -> AxisSnapshot {
        let mut x = [0.0; MAX_PARAMS];
        x[..self.n].copy_from_slice(&self.x[..self.n]);
        let mut p = [[0.0; MAX_PARAMS]; MAX_PARAMS];
        for a in 0..self.n {
            p[a][..self.n].copy_from_slice(&self.p[a][..self.n]);
        }
        // With disturbance states the covariance is absolute; otherwise relative to the gain's R or Λ.
        let noise_var = match (self.disturbance, self.law) {
            (Some(_), _) | (None, NoiseLaw::SageHusa { .. } | NoiseLaw::Coloured { .. }) => 1.0,
            (None, NoiseLaw::Adaptive { .. }) => self.lambda,
            (None, NoiseLaw::Fixed { .. }) => self.innovation_var,
        };
        AxisSnapshot {
            n: self.n,
            x,
            p,
            noise_var,
            nis_sum: self.nis_sum,
            updates: self.k,
        }
    }
}

/// One diagonal block of the disturbance states' transition over a time update: Φ_B and Q_B of
/// the `size` ≤ 3 states from `first` (counted from the first disturbance state).
#[derive(Debug, Clone, Copy, Default)]
struct Block {
    first: usize,
    size: usize,
    phi: [[f64; 3]; 3],
    q: [[f64; 3]; 3],
}

impl Block {
    /// Φ_B v for the block's entries v_j = `v(j)`, each row summed in the order of the full product
    /// Φ v.
    fn turn(&self, v: impl Fn(usize) -> f64) -> [f64; 3] {
        let k = self.size;
        let v: [f64; 3] = std::array::from_fn(|j| if j < k { v(j) } else { 0.0 });
        std::array::from_fn(|a| {
            if a < k {
                (0..k).map(|j| self.phi[a][j] * v[j]).sum()
            } else {
                0.0
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fit(law: NoiseLaw) -> AxisFilter {
        let truth = [2.0, -3.0, 0.5, 0.0, 0.0, 0.0, 0.0];
        let mut f = AxisFilter::new(3, &[1e3; MAX_PARAMS], law);
        for k in 1..=2000 {
            let t = k as f64 / 2000.0;
            let h = [t, t * t, t * t * t, 0.0, 0.0, 0.0, 0.0];
            let z: f64 = (0..3).map(|j| h[j] * truth[j]).sum();
            f.update(t, &h, z);
        }
        f
    }

    #[test]
    fn noise_free_data_is_identified_exactly() {
        for law in [
            NoiseLaw::Fixed { r: 1.0 },
            NoiseLaw::Adaptive {
                lambda0: 1.0,
                fading: 1.0,
            },
            NoiseLaw::Adaptive {
                lambda0: 1.0,
                fading: 0.999,
            },
            NoiseLaw::SageHusa { r_min: 1e-6 },
        ] {
            let s = fit(law).snapshot();
            for (j, want) in [2.0, -3.0, 0.5].iter().enumerate() {
                assert!((s.x[j] - want).abs() < 1e-5, "{law:?}: x{j} = {}", s.x[j]);
            }
        }
    }

    #[test]
    fn adaptive_variance_tracks_the_innovations() {
        // Alternating ±0.1 noise: the innovation variance settles near 0.01.
        let mut f = AxisFilter::new(
            1,
            &[1e3; MAX_PARAMS],
            NoiseLaw::Adaptive {
                lambda0: 1.0,
                fading: 1.0,
            },
        );
        for k in 0..20000 {
            let noise = if k % 2 == 0 { 0.1 } else { -0.1 };
            f.update(k as f64, &[1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], 5.0 + noise);
        }
        let s = f.snapshot();
        assert!((s.x[0] - 5.0).abs() < 1e-3);
        assert!((s.noise_var - 0.01).abs() < 2e-3, "{}", s.noise_var);
    }

    /// The normalised innovations squared average 1 when R is the data's variance, and scale with
    /// the ratio of the actual variance to R otherwise.
    #[test]
    fn normalised_innovations_measure_the_fit() {
        let mean_nis = |amplitude: f64| {
            let mut f = AxisFilter::new(1, &[1e3; MAX_PARAMS], NoiseLaw::Fixed { r: 0.01 });
            for k in 0..5000 {
                let noise = if k % 2 == 0 { amplitude } else { -amplitude };
                f.update(k as f64, &[1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], 5.0 + noise);
            }
            let s = f.snapshot();
            s.nis_sum / s.updates as f64
        };
        assert!((mean_nis(0.1) - 1.0).abs() < 0.01, "{}", mean_nis(0.1));
        assert!((mean_nis(0.3) - 9.0).abs() < 0.1, "{}", mean_nis(0.3));
    }

    /// With the disturbance model, noise-free data still give the exact parameter.
    #[test]
    fn disturbance_states_keep_a_noise_free_fit_exact() {
        let d = Disturbance {
            arw: 1e-6,
            vrw: 1e-5,
            g: 9.8,
            sway: None,
            lines: None,
            follow_up: true,
        };
        let mut f = AxisFilter::new(1, &[1e3; MAX_PARAMS], NoiseLaw::SageHusa { r_min: 1e-8 })
            .with_disturbance(Domain::Velocity, &d, 1.0);
        for k in 1..=1000 {
            let t = k as f64 * 0.1;
            f.update(t, &[t * t, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], 0.3 * t * t);
        }
        assert!((f.snapshot().x[0] - 0.3).abs() < 1e-9);
    }

    /// With the sway lines identified from the data, the fixed law's R is identified with them:
    /// after the window it is the residual variance of the window's fit, the white measurement
    /// noise (here 1 cm at 1σ on a trend and one line, against a configured R of 0.01 m² = (10 cm)²),
    /// within its sampling error; without lines the configured R stays.
    #[test]
    fn the_measurement_variance_is_identified_with_the_lines() {
        use rand::SeedableRng;
        use rand_distr::{Distribution, StandardNormal};
        let filter =
            |lines: Option<SwayLines>| {
                let d = Disturbance {
                    arw: 1e-9,
                    vrw: 1e-8,
                    g: 9.8,
                    sway: None,
                    lines,
                    follow_up: false,
                };
                AxisFilter::new(3, &[1e4; MAX_PARAMS], NoiseLaw::Fixed { r: 0.01 })
                    .with_disturbance(Domain::Position, &d, 1.0)
            };
        let lines = SwayLines {
            window_s: 60.0,
            max_window_s: 60.0,
            trend_params: 3,
        };
        let (mut with, mut without) = (filter(Some(lines)), filter(None));
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let w = std::f64::consts::TAU / 7.0;
        for k in 1..=100 {
            let t = f64::from(k);
            let e: f64 = StandardNormal.sample(&mut rng);
            let z = 4.9 * t * t + 0.5 * t - 1.0 + 0.2 * (w * t).sin() + 0.01 * e;
            let h = [1.0, t, t * t, 0.0, 0.0, 0.0, 0.0];
            with.update(t, &h, z);
            without.update(t, &h, z);
        }
        assert_eq!(with.lines.as_ref().map(|l| l.count), Some(1));
        let ratio = with.lambda / 1e-4;
        assert!((ratio - 1.0).abs() < 0.5, "R = {} m²", with.lambda);
        assert_eq!(without.lambda, 0.01);
    }

    /// The tilt walk's share on an axis follows that axis's specific force: an axis whose force
    /// turns from 0.9 g to 0.3 g over the run (plus a sway of 0.05 g at 8 s, which the average
    /// removes) ends with (g N)²(1 − (f_i/g)²), not the share given at the first update (0.19).
    #[test]
    fn the_tilt_share_follows_the_axis_force() {
        let d = Disturbance {
            arw: 1e-7,
            vrw: 1e-6,
            g: 9.8,
            sway: None,
            lines: None,
            follow_up: true,
        };
        let mut f = AxisFilter::new(3, &[1e4; MAX_PARAMS], NoiseLaw::Fixed { r: 1e-4 })
            .with_disturbance(Domain::Position, &d, 1.0 - 0.81);
        let (t_end, w) = (20_000.0, std::f64::consts::TAU / 8.0);
        // f_i(t) = g (0.9 − 0.6 t/T) + 0.05 g sin ωt, integrated twice.
        let position = |t: f64| {
            let (a, b) = (0.9 * d.g, -0.6 * d.g / t_end);
            a * t * t / 2.0 + b * t * t * t / 6.0 - 0.05 * d.g * (w * t).sin() / (w * w)
        };
        for k in 1..=20_000 {
            let t = f64::from(k);
            f.update(t, &[1.0, t, t * t, 0.0, 0.0, 0.0, 0.0], position(t));
        }
        let across = (d.g * d.arw).powi(2);
        let share = f.force.and_then(|a| a.intensity()).unwrap() / across;
        // The force at the end, lagged by the average (≈ 300 s of a 0.6 g / 20 000 s ramp).
        let want = 1.0 - 0.3f64.powi(2);
        assert!((share - want).abs() < 0.02, "share {share}, want {want}");
    }

    /// The sway band's discrete model: Φ → I as dt → 0, Q positive semi-definite, and the process stays
    /// stationary (Φ Σ∞ Φᵀ + Q = Σ∞ by construction).
    #[test]
    fn sway_band_discretisation_is_stationary() {
        let band = SwayBand {
            period_s: 8.0,
            damping: 0.7,
            displacement_m: 0.1,
        };
        let (phi, q) = band.discrete(1e-9);
        assert!(
            (phi[0][0] - 1.0).abs() < 1e-8
                && (phi[1][1] - 1.0).abs() < 1e-8
                && phi[1][0].abs() < 1e-8
        );
        for dt in [0.1, 1.0, 10.0] {
            let (_, q) = band.discrete(dt);
            assert!(
                q[0][0] >= 0.0 && q[1][1] >= 0.0 && q[0][0] * q[1][1] >= q[0][1] * q[1][0] - 1e-18
            );
        }
        assert!(q[0][0].abs() < 1e-9);
    }
}
