//! PSINS-style IMU errors (`imuerrset`, `imuadderr`; docs/alignment.md §10.1).

use crate::earth::{ARCSEC, DPH, DPSH, UG, UGPSHZ};
use nalgebra::{Matrix3, Vector3};

/// Sensor errors in the units engineers quote them in (as written to scenario.toml).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ErrorSpec {
    /// Gyro constant bias per axis, deg/h.
    pub gyro_bias_dph: [f64; 3],
    /// Accelerometer constant bias per axis, µg.
    pub accel_bias_ug: [f64; 3],
    /// Gyro angle random walk, deg/√h.
    pub arw_dpsh: f64,
    /// Accelerometer velocity random walk, µg/√Hz.
    pub vrw_ugpshz: f64,
    /// Gyro scale-factor error per axis, ppm.
    pub gyro_scale_ppm: [f64; 3],
    /// Accelerometer scale-factor error per axis, ppm.
    pub accel_scale_ppm: [f64; 3],
    /// Gyro axis misalignment [xy, xz, yx, yz, zx, zy], arcsec (entry ij of K = I + dK).
    pub gyro_misalignment_arcsec: [f64; 6],
    /// Accelerometer axis misalignment, as for the gyros, arcsec.
    pub accel_misalignment_arcsec: [f64; 6],
}

impl Default for ErrorSpec {
    /// imuerrset(0.01, 100, 0.001, 10): the public scenarios' sensor.
    fn default() -> Self {
        ErrorSpec {
            gyro_bias_dph: [0.01; 3],
            accel_bias_ug: [100.0; 3],
            arw_dpsh: 0.001,
            vrw_ugpshz: 10.0,
            gyro_scale_ppm: [0.0; 3],
            accel_scale_ppm: [0.0; 3],
            gyro_misalignment_arcsec: [0.0; 6],
            accel_misalignment_arcsec: [0.0; 6],
        }
    }
}

impl ErrorSpec {
    /// No errors at all.
    pub fn none() -> Self {
        ErrorSpec {
            gyro_bias_dph: [0.0; 3],
            accel_bias_ug: [0.0; 3],
            arw_dpsh: 0.0,
            vrw_ugpshz: 0.0,
            ..ErrorSpec::default()
        }
    }

    /// In SI units.
    pub fn to_si(&self) -> SensorErrors {
        let k = |scale: &[f64; 3], mis: &[f64; 6]| {
            let mut k = Matrix3::identity();
            for i in 0..3 {
                k[(i, i)] += scale[i] * 1e-6;
            }
            for (n, &(i, j)) in [(0, 1), (0, 2), (1, 0), (1, 2), (2, 0), (2, 1)]
                .iter()
                .enumerate()
            {
                k[(i, j)] += mis[n] * ARCSEC;
            }
            k
        };
        SensorErrors {
            gyro_bias: Vector3::from(self.gyro_bias_dph) * DPH,
            accel_bias: Vector3::from(self.accel_bias_ug) * UG,
            arw: self.arw_dpsh * DPSH,
            vrw: self.vrw_ugpshz * UGPSHZ,
            gyro_k: k(&self.gyro_scale_ppm, &self.gyro_misalignment_arcsec),
            accel_k: k(&self.accel_scale_ppm, &self.accel_misalignment_arcsec),
        }
    }
}

/// Sensor errors in SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorErrors {
    /// Gyro bias ε^b, rad/s.
    pub gyro_bias: Vector3<f64>,
    /// Accelerometer bias ∇^b, m/s².
    pub accel_bias: Vector3<f64>,
    /// Angle random walk, rad/√s.
    pub arw: f64,
    /// Velocity random walk, m/s/√s.
    pub vrw: f64,
    /// Gyro scale and misalignment K = I + dK.
    pub gyro_k: Matrix3<f64>,
    /// Accelerometer scale and misalignment.
    pub accel_k: Matrix3<f64>,
}

impl SensorErrors {
    /// Δθ ← K_g Δθ + ts ε + √ts N n,  Δv ← K_a Δv + ts ∇ + √ts VRW m, with n, m ~ N(0, I₃).
    pub fn apply(
        &self,
        dtheta: Vector3<f64>,
        dv: Vector3<f64>,
        ts: f64,
        n_gyro: &Vector3<f64>,
        n_accel: &Vector3<f64>,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let sq = ts.sqrt();
        (
            self.gyro_k * dtheta + self.gyro_bias * ts + n_gyro * (sq * self.arw),
            self.accel_k * dv + self.accel_bias * ts + n_accel * (sq * self.vrw),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scale_factor_and_misalignment_enter_as_k_equals_i_plus_dk() {
        let spec = ErrorSpec {
            gyro_scale_ppm: [100.0, 0.0, 0.0],
            gyro_misalignment_arcsec: [10.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            ..ErrorSpec::none()
        };
        let e = spec.to_si();
        let (dth, dv) = e.apply(
            Vector3::new(1.0, 2.0, 0.0),
            Vector3::new(0.0, 0.0, 9.8),
            0.005,
            &Vector3::zeros(),
            &Vector3::zeros(),
        );
        // Row x of K: [1 + 100 ppm, 10″, 0].
        assert!((dth[0] - (1.0 + 1e-4 + 2.0 * 10.0 * ARCSEC)).abs() < 1e-15);
        assert_eq!((dth[1], dth[2]), (2.0, 0.0));
        assert_eq!(dv, Vector3::new(0.0, 0.0, 9.8));
    }

    #[test]
    fn per_sample_terms_match_the_reference_table() {
        let e = ErrorSpec::default().to_si();
        let ts = 0.005;
        assert!((e.gyro_bias[0] * ts - 2.424e-10).abs() < 1e-13);
        assert!((e.arw * ts.sqrt() - 2.057e-8).abs() < 1e-11);
        assert!((e.accel_bias[0] * ts - 4.890e-6).abs() < 1e-9);
        assert!((e.vrw * ts.sqrt() - 6.916e-6).abs() < 1e-9);
    }
}
