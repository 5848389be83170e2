//! The vertical gyro bias from a moored ship's bounded heading (issue 12, docs/long-runs.md).
//!
//! A ship at its mooring sways about a mean heading; it does not turn. The heading computed from the
//! alignment, ψ̂(τ) = yaw of C_{i0}^n(τ)·Ĉ_{b0}^{i0}·C_b^{b0}(τ), therefore carries the vertical gyro
//! bias ε_U as its only trend: the gyro-propagated C_b^{b0} turns by ε_U·τ about the vertical, which
//! gravity's path sees only through a t⁴ term (the fusion's latitude offset δL). The mean rate over
//! the window [τ0, T] is estimated with a smooth taper, ε̂_U = ∫ w_T(τ) dψ̂(τ) with
//! w_T(τ) = w((τ − τ0)/T)/T, w(s) = 630 s⁴(1 − s)⁴ (∫w = 1, w and its first three derivatives zero at
//! both ends): a trend passes whole, a sway of angular frequency Ω leaks at most
//! 2·w''''(0)/(ΩT)⁵ of its rate amplitude, and the gyros' angle random walk N adds N²∫w_T² = 1.81 N²/T.
//! The taper is a polynomial in τ, so the estimate at any T follows from the running moments
//! Σ u_k^p Δψ̂_k (p = 4..8): memory and cost per sample stay flat over a day.
//!
//! ψ̂ is sampled once a second with a reference Ĉ_ref (the answer's C_{b0}^{i0}) taken once, when the
//! fusion's rotation is close enough to make the linearisation exact to a tenth of the bias
//! specification; with the current answer's Ĉ = Ĉ_ref·(I + Δδ×) (δ a rotation in i0, as in the
//! fusion) each sample is ψ̂_ref + (∂ψ/∂δ)(τ)·Δδ, and the sensitivity's tapered moments are kept
//! beside the heading's. That matters: the up direction turns with the Earth (u̇ = ω_ie × u), so a
//! level error of Ĉ turns the heading at ω_ie cos L times that tilt (2e-3 rad: twice the bias
//! specification). The answer's Ĉ is used, not the fused rotation's: the answer's level is the
//! first vector's (right at the current time), the fused rotation's is off by the apparent axis's
//! tilt (with ε_U alone the fused rotation gave 0.006 °/h for 0.01 °/h).
//!
//! The estimate is refused (and counted, [`HeadingDrift::rejected`]) when it is inconsistent with the
//! bias specification: |ε̂_U| > 3·sqrt(σ_spec² + σ̂²) means the ship is turning. A turn slower than
//! that is taken for a bias (docs/long-runs.md says what it does to the heading).

use super::fusion::AxisRow;
use crate::attitude::wrap_pi;
use crate::earth::{Earth, OMEGA_IE};
use crate::mechanisation::Epoch;
use nalgebra::{Matrix3, Rotation3, Vector3};

/// s, spacing of the heading samples: yaw sway from 2 s period on is resolved (the taper's response to
/// it is negligible), and what lies above 0.5 Hz is far below the sway of a moored hull.
const SAMPLE_S: f64 = 1.0;

/// s, scale of the moments' time variable u = (τ − τ0)/SCALE_S (numerics only: u^8 stays moderate).
const SCALE_S: f64 = 3600.0;

/// The taper w(s) = 630 s⁴(1 − s)⁴ as coefficients of s⁴..s⁸.
const TAPER: [f64; 5] = [630.0, -2520.0, 3780.0, -2520.0, 630.0];

/// Lowest power of s in the taper.
const TAPER_LOW: i32 = 4;

/// w''''(0) = w''''(1) = 630·4!: the size of the taper's response to a sway far above 1/T.
const TAPER_D4: f64 = 15_120.0;

/// ∫₀¹ w² ds = 630²·B(9, 9) = 630²·(8!)²/17!: the angle random walk's share.
const TAPER_SQ: f64 = 630.0 * 630.0 * 40_320.0 * 40_320.0 / 355_687_428_096_000.0;

/// The vertical gyro bias measured from the heading's trend.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VerticalBias {
    /// ε̂_U, rad/s (positive: the computed heading turns counter-clockwise, about up).
    pub rate: f64,
    /// Its 1σ, rad/s: angle random walk, sway leakage and the level's coupling.
    pub sigma: f64,
    /// The part of `sigma` that is the sway's leakage into the trend, rad/s; the rest (the angle
    /// random walk's trend and the level's coupling) is a rate the computed heading really has.
    pub leakage: f64,
    /// Whether it agrees with the bias specification (|ε̂_U| ≤ 3·sqrt(σ_spec² + σ²)); when not, the
    /// ship is taken to be turning and the estimate is not used.
    pub consistent: bool,
}

impl VerticalBias {
    /// The fusion's row: ε_U/ω_ie = cos L·δL + sin L·η − cos L·∇_N/g (from δL = (ε_U cos L −
    /// ε_N sin L)/ω_ie + ∇_N/g and η = (ε_N cos L + ε_U sin L)/ω_ie), with the north accelerometer
    /// bias's part (1σ `accel`, m/s²) as noise.
    pub fn row(&self, earth: &Earth, accel: f64) -> AxisRow {
        let (s, c) = (earth.sin_lat(), earth.cos_lat());
        AxisRow {
            value: self.rate / OMEGA_IE,
            variance: (self.sigma / OMEGA_IE).powi(2) + (c * accel / earth.g).powi(2),
            latitude: c,
            rate: s,
        }
    }
}

/// The heading samples' running moments from the reference on.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Moments {
    /// Ĉ_{b0}^{i0} the heading is sampled with.
    c_b0_to_i0: Matrix3<f64>,
    /// s, time of the first sample (the window's start τ0).
    t0: f64,
    /// s, time of the latest sample.
    last_t: f64,
    /// rad, the latest sample's heading, unwrapped, relative to the first.
    last_yaw: f64,
    /// The yaw's raw value at the latest sample (for unwrapping); NaN before the first sample.
    last_raw: f64,
    /// The latest sample's sensitivity of the yaw to a rotation δ of Ĉ in i0 (∂ψ/∂δ, per rad).
    last_sensitivity: Vector3<f64>,
    /// Σ u_mid^p Δψ for p = 4..8 (rad).
    yaw: [f64; 5],
    /// Σ u_mid^p Δ(∂ψ/∂δ) for p = 4..8.
    sensitivity: [Vector3<f64>; 5],
    /// Samples after the first.
    n: u64,
    /// Σ u, Σ u², Σ ψ, Σ ψ², Σ ψu over them (u = (τ − τ0)/SCALE_S): the residual of a line.
    sum_u: f64,
    sum_uu: f64,
    sum_yaw: f64,
    sum_yaw_sq: f64,
    sum_yaw_u: f64,
    /// Σ Δψ/Δt and Σ (Δψ/Δt)² (rad/s, rad²/s²): the sway's rate.
    sum_rate: f64,
    sum_rate_sq: f64,
}

/// The vertical gyro bias from the trend of a moored ship's heading (see the module's text).
#[derive(Debug, Clone, PartialEq)]
pub struct HeadingDrift {
    earth: Earth,
    /// rad/√s, the gyros' angle random walk.
    arw: f64,
    /// rad/s and m/s², 1σ of the gyro and accelerometer biases per axis.
    gyro: f64,
    accel: f64,
    /// Present once a reference is taken.
    moments: Option<Moments>,
    /// s, time of the next heading sample.
    next_t: f64,
    /// Estimates refused as inconsistent with the bias specification.
    rejected: u64,
}

impl HeadingDrift {
    /// For a sensor with angle random walk `arw` (rad/√s) and bias 1σ `gyro` (rad/s), `accel` (m/s²)
    /// per axis at `earth`.
    pub fn new(earth: Earth, arw: f64, gyro: f64, accel: f64) -> Self {
        HeadingDrift {
            earth,
            arw,
            gyro,
            accel,
            moments: None,
            next_t: 0.0,
            rejected: 0,
        }
    }

    /// How many estimates were refused as inconsistent with the bias specification (a turning ship).
    pub fn rejected(&self) -> u64 {
        self.rejected
    }

    /// Takes `c_i0_to_b0` at `t` as the reference if none is held yet and the rotation's error
    /// (covariance `cov`, rad², a rotation in i0) is small enough: 3σ ≤ sqrt(σ_spec/(10 ω_ie)), so
    /// the linearisation's second-order error ω_ie·Δδ² stays under a tenth of the specification.
    pub fn offer_reference(&mut self, t: f64, c_i0_to_b0: &Matrix3<f64>, cov: &Matrix3<f64>) {
        if self.moments.is_some() {
            return;
        }
        let bound = (self.gyro / (10.0 * OMEGA_IE)).sqrt() / 3.0;
        if cov.trace().max(0.0).sqrt() <= bound {
            self.moments = Some(Moments {
                c_b0_to_i0: c_i0_to_b0.transpose(),
                t0: t,
                last_t: t,
                last_yaw: 0.0,
                last_raw: f64::NAN,
                last_sensitivity: Vector3::zeros(),
                yaw: [0.0; 5],
                sensitivity: [Vector3::zeros(); 5],
                n: 0,
                sum_u: 0.0,
                sum_uu: 0.0,
                sum_yaw: 0.0,
                sum_yaw_sq: 0.0,
                sum_yaw_u: 0.0,
                sum_rate: 0.0,
                sum_rate_sq: 0.0,
            });
            self.next_t = t;
        }
    }

    /// Samples the heading at `epoch` if a reference is held and a sample is due (one a second).
    pub fn sample(&mut self, epoch: &Epoch) {
        let Some(m) = self.moments.as_mut() else {
            return;
        };
        if epoch.t < self.next_t {
            return;
        }
        self.next_t = epoch.t + SAMPLE_S;
        let c_i0_to_n = self.earth.c_i0_to_n(epoch.t);
        let c_b_to_n = c_i0_to_n * m.c_b0_to_i0 * epoch.q_b_to_b0.to_rotation_matrix().into_inner();
        // Yaw, counter-clockwise about up, from the forward axis f (attitude::dcm_to_euler's
        // convention). C_b^n turned by −φ (φ = C_{i0}^n δ) changes it by
        // −φ_U + f_U (f_E φ_E + f_N φ_N)/(f_E² + f_N²).
        let f: Vector3<f64> = c_b_to_n.column(1).into_owned();
        let raw = (-f[0]).atan2(f[1]);
        let h2 = f[0] * f[0] + f[1] * f[1];
        let sensitivity =
            c_i0_to_n.transpose() * Vector3::new(f[2] * f[0] / h2, f[2] * f[1] / h2, -1.0);
        if m.last_raw.is_nan() {
            m.last_raw = raw;
            m.last_sensitivity = sensitivity;
            m.t0 = epoch.t;
            m.last_t = epoch.t;
            return;
        }
        let step = wrap_pi(raw - m.last_raw);
        let step_sensitivity = sensitivity - m.last_sensitivity;
        let dt = epoch.t - m.last_t;
        let u_mid = (0.5 * (epoch.t + m.last_t) - m.t0) / SCALE_S;
        let mut power = u_mid.powi(TAPER_LOW);
        for (yaw, sens) in m.yaw.iter_mut().zip(&mut m.sensitivity) {
            *yaw += power * step;
            *sens += step_sensitivity * power;
            power *= u_mid;
        }
        m.last_yaw += step;
        m.last_raw = raw;
        m.last_sensitivity = sensitivity;
        m.last_t = epoch.t;
        let (u, yaw, rate) = ((epoch.t - m.t0) / SCALE_S, m.last_yaw, step / dt);
        m.n += 1;
        m.sum_u += u;
        m.sum_uu += u * u;
        m.sum_yaw += yaw;
        m.sum_yaw_sq += yaw * yaw;
        m.sum_yaw_u += yaw * u;
        m.sum_rate += rate;
        m.sum_rate_sq += rate * rate;
    }

    /// ε̂_U and its σ over the samples so far, with the heading evaluated at the current fused
    /// `c_i0_to_b0`; `None` before a reference or with fewer than two samples. An inconsistent
    /// estimate is counted in [`Self::rejected`].
    pub fn estimate(&mut self, c_i0_to_b0: &Matrix3<f64>) -> Option<VerticalBias> {
        let m = self.moments.as_ref()?;
        if m.n < 2 {
            return None;
        }
        let span = m.last_t - m.t0;
        // The current rotation against the reference: C_{i0}^{b0} = Ĉ_ref,i0^b0 (I + Δδ×), which
        // moves every sample's yaw by (∂ψ/∂δ)·Δδ.
        let delta = Rotation3::from_matrix_unchecked(m.c_b0_to_i0 * c_i0_to_b0).scaled_axis();
        let k = SCALE_S / span;
        let mut scale = k.powi(TAPER_LOW) / span;
        let mut rate = 0.0;
        for ((c, yaw), sens) in TAPER.iter().zip(&m.yaw).zip(&m.sensitivity) {
            rate += c * scale * (yaw + sens.dot(&delta));
            scale *= k;
        }

        // What is left about a line through the samples, and the rate about its mean: the sway
        // taken as one line of that size and rms frequency, whose rate amplitude AΩ leaks by at most
        // 2·w''''(0)/(ΩT)⁵, and never by more than the whole of it.
        let n = m.n as f64;
        let (mean_u, mean_yaw) = (m.sum_u / n, m.sum_yaw / n);
        let var_u = m.sum_uu / n - mean_u * mean_u;
        let cov = m.sum_yaw_u / n - mean_u * mean_yaw;
        let var_yaw = if var_u > 0.0 {
            (m.sum_yaw_sq / n - mean_yaw * mean_yaw - cov * cov / var_u).max(0.0)
        } else {
            0.0
        };
        let var_rate = (m.sum_rate_sq / n - (m.sum_rate / n).powi(2)).max(0.0);
        let leakage = if var_yaw > 0.0 && var_rate > 0.0 {
            let omega = (var_rate / var_yaw).sqrt();
            let amplitude = (2.0 * var_yaw).sqrt();
            amplitude * omega * (2.0 * TAPER_D4 / (omega * span).powi(5)).min(1.0)
        } else {
            0.0
        };
        let walk = self.arw * (TAPER_SQ / span).sqrt();
        // The level's error turns the heading at ω_ie cos L times the east tilt: the accelerometers'
        // ∇/g, and the horizontal gyro bias's tilt over half the window.
        let level = OMEGA_IE
            * self.earth.cos_lat()
            * (self.accel / self.earth.g).hypot(self.gyro * span / 2.0);
        let sigma = (walk * walk + leakage * leakage + level * level).sqrt();
        let consistent = rate.abs() <= 3.0 * self.gyro.hypot(sigma);
        if !consistent {
            self.rejected += 1;
        }
        Some(VerticalBias {
            rate,
            sigma,
            leakage,
            consistent,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::attitude::{dcm_to_euler, euler_to_dcm};
    use crate::earth::{DEG, DPH};
    use nalgebra::UnitQuaternion;

    /// Feeds `duration` s of a body at rest in n with heading ψ0 + `turn`·t + `sway`·sin(Ωt) and
    /// a gyro-propagated frame turned by `bias`·t about the body's up; the reference is the truth
    /// turned by the small rotation `offset` (i0), the estimate is asked at the truth (twice: the
    /// estimator keeps count of the refused ones).
    fn run(bias: f64, turn: f64, sway: f64, offset: Vector3<f64>, duration: f64) -> VerticalBias {
        run_counted(bias, turn, sway, offset, duration).0
    }

    /// As [`run`], with how many of the two estimates were refused.
    fn run_counted(
        bias: f64,
        turn: f64,
        sway: f64,
        offset: Vector3<f64>,
        duration: f64,
    ) -> (VerticalBias, u64) {
        let earth = Earth::new(40.0 * DEG, 0.0);
        let c_b0_to_n0 = euler_to_dcm(&Vector3::new(1.0 * DEG, -2.0 * DEG, 30.0 * DEG));
        // b0 is the body at t = 0, i0 = n at t = 0 rotated by C_e^n: C_b0^i0 = C_n^i0(0)·C_b0^n(0).
        let c_b0_to_i0 = earth.c_i0_to_n(0.0).transpose() * c_b0_to_n0;
        let c_i0_to_b0 = c_b0_to_i0.transpose();
        let reference = c_i0_to_b0 * Rotation3::from_scaled_axis(offset).into_inner();
        let mut drift = HeadingDrift::new(earth, 0.0, 0.01 * DPH, 1e-4 * 9.8);
        drift.offer_reference(0.0, &reference, &Matrix3::zeros());
        let step = 0.05;
        let mut t = 0.0;
        while t <= duration {
            let mut att = dcm_to_euler(&c_b0_to_n0);
            att[2] += turn * t + sway * (2.0 * std::f64::consts::PI * t / 12.0).sin();
            let c_b_to_n = euler_to_dcm(&att);
            let c_b_to_b0 = c_b0_to_i0.transpose() * earth.c_i0_to_n(t).transpose() * c_b_to_n;
            let drifted =
                c_b_to_b0 * Rotation3::from_scaled_axis(Vector3::z() * bias * t).into_inner();
            let epoch = Epoch {
                t,
                q_b_to_b0: UnitQuaternion::from_matrix(&drifted),
                v_b0: Vector3::zeros(),
                p_b0: Vector3::zeros(),
                sample_t: t,
            };
            drift.sample(&epoch);
            t += step;
        }
        drift.estimate(&c_i0_to_b0).unwrap();
        (drift.estimate(&c_i0_to_b0).unwrap(), drift.rejected())
    }

    #[test]
    fn trend_of_a_bounded_heading_is_the_vertical_bias() {
        let eps = 0.01 * DPH;
        let b = run(eps, 0.0, 0.0, Vector3::zeros(), 1800.0);
        assert!((b.rate - eps).abs() < 1e-3 * eps, "{b:?}");
        assert!(b.consistent);
    }

    #[test]
    fn sway_leaks_within_its_bound() {
        let eps = 0.01 * DPH;
        let b = run(eps, 0.0, 4.0 * DEG, Vector3::zeros(), 1800.0);
        let leak = (b.rate - eps).abs();
        assert!(leak < 0.05 * eps && leak < 3.0 * b.sigma, "{b:?}");
    }

    #[test]
    fn reference_error_is_removed_to_first_order() {
        let eps = 0.01 * DPH;
        let offset = Vector3::new(2e-3, -1e-3, 1.5e-3);
        let with = run(eps, 0.0, 0.0, offset, 1800.0);
        let without = run(eps, 0.0, 0.0, Vector3::zeros(), 1800.0);
        // Uncorrected, the level's 2e-3 rad would turn the heading at ω cos L·2e-3 ≈ 2 ε.
        assert!(
            (with.rate - without.rate).abs() < 0.02 * eps,
            "{with:?} {without:?}"
        );
    }

    #[test]
    fn a_turning_ship_is_refused() {
        let (b, rejected) = run_counted(0.0, 1.0 * DPH, 0.0, Vector3::zeros(), 1800.0);
        assert!(!b.consistent, "{b:?}");
        assert_eq!(rejected, 2);
        let (b, rejected) = run_counted(0.01 * DPH, 0.0, 0.0, Vector3::zeros(), 1800.0);
        assert!(b.consistent, "{b:?}");
        assert_eq!(rejected, 0);
    }
}
