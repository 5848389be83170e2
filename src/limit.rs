//! The theoretical accuracy limit of self-alignment (docs/alignment.md §8, eq. 24–25).

use crate::attitude::{euler_error, euler_to_dcm, skew, Euler};
use crate::earth::{Earth, OMEGA_IE};
use crate::methods::{noise_floor, SensorBiases, SensorNoise};
use crate::sim::SensorErrors;
use nalgebra::{Matrix3, Vector3};

/// The error an ideal estimator shows at one epoch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limit {
    /// Bias-driven misalignment φ = [E, N, U] (eq. 24), rad.
    pub phi: Vector3<f64>,
    /// The same as Euler-angle errors [pitch, roll, yaw] (estimate − truth) at the evaluated attitude, rad.
    pub bias: Vector3<f64>,
    /// White-noise floor [level, level, ARW/(ω cos L √T)], rad: the level's is [`level_floor`]
    /// (VRW/(g√T) of eq. 25 early, √(ARW·VRW/g) once the gyro's angle random walk dominates).
    pub floor: Vector3<f64>,
    /// sqrt(bias² + floor²) per angle, rad.
    pub rms: Vector3<f64>,
}

/// The limit after `t` seconds of alignment, the biases projected through the mean attitude `att_mean`
/// and the misalignment expressed at the true attitude `att_now`.
pub fn limit(
    earth: &Earth,
    errors: &SensorErrors,
    att_mean: &Euler,
    att_now: &Euler,
    t: f64,
) -> Limit {
    let c_mean = euler_to_dcm(att_mean);
    let eps_n = c_mean * errors.gyro_bias;
    let acc_n = c_mean * errors.accel_bias;
    let (g, tan_l) = (earth.g, earth.sin_lat() / earth.cos_lat());
    let phi = Vector3::new(
        -acc_n[1] / g,
        acc_n[0] / g,
        -eps_n[0] / (OMEGA_IE * earth.cos_lat()) + acc_n[0] * tan_l / g,
    );
    let truth = euler_to_dcm(att_now);
    let bias = euler_error(&((Matrix3::identity() - skew(&phi)) * truth), &truth);
    let noise = SensorNoise {
        arw: errors.arw,
        vrw: errors.vrw,
    };
    let floor = noise_floor(earth, &noise, t);
    let rms = bias.zip_map(&floor, |b, f| b.hypot(f));
    Limit {
        phi,
        bias,
        floor,
        rms,
    }
}

/// The least 1σ (rad) with which any estimator can know the current level (pitch or roll) after
/// `t` s of data from a sensor of angle random walk `arw` (rad/√s) and velocity random walk `vrw`
/// (m/s/√s) under specific force `g` (m/s²).
///
/// The gyro's angle random walk tilts the attitude as a random walk of intensity q = ARW²; the
/// accelerometers see the tilt as g·tilt in white noise of intensity VRW², i.e. the tilt in white
/// noise of intensity r = (VRW/g)². The Kalman–Bucy filter of that walk from a diffuse start solves
/// Ṗ = q − P²/r, P(0) = ∞: P(t) = √(q r)·coth(t/τ) with τ = √(r/q) = VRW/(g·ARW) (docs/sigma.md §5).
/// For t ≪ τ that is r/t, the VRW/(g√t) of eq. 25 (the walk has not moved yet); for t ≫ τ it is
/// √(ARW·VRW/g), what the walk leaves however long the data. Written as (r/t)·x·coth x with
/// x = t/τ, so that ARW = 0 gives eq. 25.
pub fn level_floor(arw: f64, vrw: f64, g: f64, t: f64) -> f64 {
    let t = t.max(1e-9);
    if vrw <= 0.0 {
        return 0.0;
    }
    let r = (vrw / g).powi(2);
    let x = t * g * arw.max(0.0) / vrw;
    // x·coth x, whose series 1 + x²/3 is exact to rounding below 1e-4.
    let x_coth_x = if x < 1e-4 {
        1.0 + x * x / 3.0
    } else {
        x / x.tanh()
    };
    (r / t * x_coth_x).sqrt()
}

/// The 1σ of the bias-driven Euler errors [pitch, roll, yaw] (rad) at attitude `c_b_to_n`, for
/// biases unknown but for their 1σ per axis, the same on every axis (`gyro` rad/s, `accel` m/s²):
/// random signs make ε^n and ∇^n isotropic whatever the attitude, and eq. 24 (φ_E = −∇_N/g,
/// φ_N = ∇_E/g, φ_U = −ε_E/(ω_ie cos L) + ∇_E tan L/g) carries their covariance to φ, then the
/// linearised map from φ to the Euler errors at `c_b_to_n` to the three angles.
pub fn bias_sigma(earth: &Earth, gyro: f64, accel: f64, c_b_to_n: &Matrix3<f64>) -> Vector3<f64> {
    let (g, tan_l) = (earth.g, earth.sin_lat() / earth.cos_lat());
    let (a2, k) = ((accel / g).powi(2), gyro / (OMEGA_IE * earth.cos_lat()));
    let cov_phi = Matrix3::new(
        a2,
        0.0,
        0.0,
        0.0,
        a2,
        a2 * tan_l,
        0.0,
        a2 * tan_l,
        k * k + a2 * tan_l * tan_l,
    );
    // Only the diagonal of J·cov_φ·Jᵀ: row i of J against cov_φ·(row i of J)ᵀ.
    let jacobian = euler_jacobian(c_b_to_n);
    Vector3::from_fn(|i, _| {
        let row = jacobian.row(i).transpose();
        row.dot(&(cov_phi * row)).max(0.0).sqrt()
    })
}

/// The linearised map from a misalignment φ (rad, in n; C_b^{n'} = (I − φ×) C_b^n) to the
/// errors of [pitch, roll, yaw] (rad) at `c_b_to_n`: row i holds ∂(angle i)/∂φ_{E,N,U}.
///
/// With dC = −[φ×] C and the angles of [`dcm_to_euler`](crate::attitude::dcm_to_euler)
/// (pitch = asin C₃₂, roll = atan2(−C₃₁, C₃₃), yaw = atan2(−C₁₂, C₂₂)), the derivatives of the
/// asin and the two atan2 give the rows below (docs/sigma.md): pitch and roll do not depend on
/// φ_U, and yaw moves by −φ_U. At pitch ±90° roll and yaw are not separable and the roll and
/// yaw rows grow without bound.
pub fn euler_jacobian(c: &Matrix3<f64>) -> Matrix3<f64> {
    // Both are cos² pitch for an orthonormal C: the atan2 arguments' squared norms.
    let roll_norm2 = (c[(2, 0)].powi(2) + c[(2, 2)].powi(2)).max(f64::MIN_POSITIVE);
    let yaw_norm2 = (c[(0, 1)].powi(2) + c[(1, 1)].powi(2)).max(f64::MIN_POSITIVE);
    let cos_pitch = roll_norm2.sqrt();
    Matrix3::new(
        -c[(1, 1)] / cos_pitch,
        c[(0, 1)] / cos_pitch,
        0.0,
        (c[(2, 2)] * c[(1, 0)] - c[(2, 0)] * c[(1, 2)]) / roll_norm2,
        (c[(2, 0)] * c[(0, 2)] - c[(2, 2)] * c[(0, 0)]) / roll_norm2,
        0.0,
        c[(0, 1)] * c[(2, 1)] / yaw_norm2,
        c[(1, 1)] * c[(2, 1)] / yaw_norm2,
        -1.0,
    )
}

/// What the site allows a sensor of this specification: the 1σ [pitch, roll, yaw] (rad) of an ideal
/// stationary alignment after `t` s at attitude `c_b_to_n`, i.e. the bias specification's share
/// ([`bias_sigma`], eq. 24) and the white-noise floor ([`noise_floor`]), root-sum-square. It is `limit_rms`
/// with the biases known only by their 1σ: the σ no method's honest σ can fall below.
pub fn sigma_limit(
    earth: &Earth,
    noise: &SensorNoise,
    biases: &SensorBiases,
    c_b_to_n: &Matrix3<f64>,
    t: f64,
) -> Vector3<f64> {
    let bias = bias_sigma(earth, biases.gyro, biases.accel, c_b_to_n);
    bias.zip_map(&noise_floor(earth, noise, t), f64::hypot)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::earth::{ARCSEC, DEG};
    use crate::sim::ErrorSpec;

    /// The reference table: [-27.5, 7.1, -52.2]″ at (1°, −2°, 30°), and the 41″ floor at 600 s.
    /// The closed-form Jacobian against central differences of the Euler angles, at attitudes
    /// drawn over the whole sphere short of gimbal lock.
    #[test]
    fn the_euler_jacobian_matches_central_differences() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        const H: f64 = 1e-6;
        for _ in 0..500 {
            let att = Vector3::new(
                rng.gen_range(-85.0..85.0),
                rng.gen_range(-180.0..180.0),
                rng.gen_range(-180.0..180.0),
            ) * DEG;
            let c = euler_to_dcm(&att);
            let numeric = Matrix3::from_fn(|i, j| {
                let d = Vector3::ith(j, H);
                let plus = euler_error(&((Matrix3::identity() - skew(&d)) * c), &c);
                let minus = euler_error(&((Matrix3::identity() + skew(&d)) * c), &c);
                (plus[i] - minus[i]) / (2.0 * H)
            });
            let analytic = euler_jacobian(&c);
            let scale = 1.0 + analytic.abs().max();
            assert!(
                (analytic - numeric).abs().max() < 1e-6 * scale,
                "at {att}: {analytic} vs {numeric}"
            );
        }
    }

    /// The level floor against a scalar Kalman filter run numerically: the tilt a random walk of
    /// intensity ARW², observed every `dt` in white noise of intensity (VRW/g)² (variance
    /// (VRW/g)²/dt per sample), from a diffuse start. Over t/τ from 0.01 to 30 the filter's σ after
    /// t s matches the closed form to 0.5 % (the discretisation's error is of order dt/τ); and the
    /// limit cases: eq. 25 for t ≪ τ, √(ARW·VRW/g) for t ≫ τ, eq. 25 to rounding without angle random walk.
    #[test]
    fn the_level_floor_is_the_kalman_filter_of_the_tilt_walk() {
        let spec = ErrorSpec::default().to_si();
        let g = 9.8;
        for (arw, vrw) in [(spec.arw, spec.vrw), (1e-5, 3e-4), (2e-6, 1e-3)] {
            let tau = vrw / (g * arw);
            let (q, r) = (arw * arw, (vrw / g).powi(2));
            let dt = tau / 2000.0;
            let mut p = f64::INFINITY;
            let mut k = 0u64;
            for x in [0.01, 0.1, 0.5, 1.0, 2.0, 5.0, 30.0] {
                let t = x * tau;
                while (k as f64) * dt < t - 0.5 * dt {
                    k += 1;
                    let prior = if p.is_finite() { p + q * dt } else { p };
                    let noise = r / dt;
                    p = if prior.is_finite() {
                        prior * noise / (prior + noise)
                    } else {
                        noise
                    };
                }
                let want = level_floor(arw, vrw, g, k as f64 * dt);
                assert!(
                    (p.sqrt() / want - 1.0).abs() < 5e-3,
                    "arw {arw}, vrw {vrw}, t/τ {x}: filter {} vs closed form {want}",
                    p.sqrt()
                );
            }
            let white = |t: f64| vrw / (g * t.sqrt());
            let early = 1e-3 * tau;
            assert!((level_floor(arw, vrw, g, early) / white(early) - 1.0).abs() < 1e-6);
            let late = 1e3 * tau;
            let walk = (arw * vrw / g).sqrt();
            assert!((level_floor(arw, vrw, g, late) / walk - 1.0).abs() < 1e-9);
            for t in [1.0, 120.0, 3600.0] {
                assert!((level_floor(0.0, vrw, g, t) / white(t) - 1.0).abs() < 1e-12);
            }
        }
        // The public sensor: τ = 34 s, 0.35″ from a few τ on, against eq. 25's 0.19″ at 120 s.
        let tau = spec.vrw / (g * spec.arw);
        assert!((tau - 34.4).abs() < 0.1, "{tau}");
        let at_120 = level_floor(spec.arw, spec.vrw, g, 120.0) / ARCSEC;
        assert!((at_120 - 0.352).abs() < 0.005, "{at_120}");
    }

    #[test]
    fn matches_the_reference_values() {
        let earth = Earth::new(34.0 * DEG, 0.0);
        let att = Vector3::new(1.0, -2.0, 30.0) * DEG;
        let l = limit(&earth, &ErrorSpec::default().to_si(), &att, &att, 600.0);
        let phi = l.phi / ARCSEC;
        assert!(
            (phi - Vector3::new(-27.5, 7.1, -52.2)).norm() < 0.15,
            "{phi}"
        );
        assert!((l.floor[2] / ARCSEC - 41.0).abs() < 1.0);
        // Yaw estimate = ψ − φ_U.
        assert!((l.bias[2] / ARCSEC - 52.2).abs() < 0.5);
    }

    /// The bias σ is the spread of `limit`'s bias over random bias signs, at a tilted attitude.
    #[test]
    fn bias_sigma_is_the_spread_of_the_limit_over_random_biases() {
        use rand::SeedableRng;
        use rand_distr::{Distribution, StandardNormal};
        let earth = Earth::new(-52.0 * DEG, 0.0);
        let att = Vector3::new(12.0, -9.0, 200.0) * DEG;
        let spec = ErrorSpec::default().to_si();
        let (gyro, accel) = (spec.gyro_bias[0], spec.accel_bias[0]);
        let want = bias_sigma(&earth, gyro, accel, &euler_to_dcm(&att));
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let n = 4000;
        let mut sum = Vector3::zeros();
        for _ in 0..n {
            let mut e = spec;
            let mut draw = |s: f64| {
                Vector3::from_fn(|_, _| {
                    let z: f64 = StandardNormal.sample(&mut rng);
                    s * z
                })
            };
            e.gyro_bias = draw(gyro);
            e.accel_bias = draw(accel);
            let b = limit(&earth, &e, &att, &att, 600.0).bias;
            sum += b.component_mul(&b);
        }
        let got = (sum / n as f64).map(f64::sqrt);
        for i in 0..3 {
            assert!(
                (got[i] / want[i] - 1.0).abs() < 0.05,
                "angle {i}: spread {} vs σ {}",
                got[i] / ARCSEC,
                want[i] / ARCSEC
            );
        }
    }
}
