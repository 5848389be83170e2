//! The theoretical accuracy limit of self-alignment (docs/alignment.md §8, eq. 24–25).

use crate::attitude::{euler_error, euler_to_dcm, skew, Euler};
use crate::earth::{Earth, OMEGA_IE};
use crate::sim::SensorErrors;
use nalgebra::{Matrix3, Vector3};

/// The error an ideal estimator shows at one epoch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limit {
    /// Bias-driven misalignment φ = [E, N, U] (eq. 24), rad.
    pub phi: Vector3<f64>,
    /// The same as Euler-angle errors [pitch, roll, yaw] (estimate − truth) at the evaluated attitude, rad.
    pub bias: Vector3<f64>,
    /// White-noise floor [VRW/(g√T), VRW/(g√T), N/(ω cos L √T)] (eq. 25), rad.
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
    let sqrt_t = t.max(1e-9).sqrt();
    let level = errors.vrw / (g * sqrt_t);
    let floor = Vector3::new(
        level,
        level,
        errors.arw / (OMEGA_IE * earth.cos_lat() * sqrt_t),
    );
    let rms = bias.zip_map(&floor, |b, f| b.hypot(f));
    Limit {
        phi,
        bias,
        floor,
        rms,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::earth::{ARCSEC, DEG};
    use crate::sim::ErrorSpec;

    /// The reference table: [-27.5, 7.1, -52.2]″ at (1°, −2°, 30°), and the 41″ floor at 600 s.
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
}
