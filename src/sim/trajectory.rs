//! Analytic moored-ship motion: angular sway about the initial attitude and linear displacement in ENU
//! about the initial position, each axis a sum of sinusoids (docs/alignment.md §10.2, and §12 "Truth
//! generation").

use crate::attitude::{euler_to_dcm, Euler};
use crate::earth::{gravity, Earth, OMEGA_IE};
use nalgebra::Vector3;
use std::f64::consts::TAU;

/// A·sin(2πt/T + φ); a period of 0 or ∞ means no motion.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Sinusoid {
    /// Amplitude (rad for angles, m for displacements).
    pub amplitude: f64,
    /// Period, s.
    pub period: f64,
    /// Phase φ at t = 0, rad.
    pub phase: f64,
}

impl Sinusoid {
    /// Value, first and second derivative at t.
    fn eval(&self, t: f64) -> (f64, f64, f64) {
        if self.amplitude == 0.0
            || self.period.is_nan()
            || self.period <= 0.0
            || !self.period.is_finite()
        {
            return (0.0, 0.0, 0.0);
        }
        let w = TAU / self.period;
        let (s, c) = (w * t + self.phase).sin_cos();
        (
            self.amplitude * s,
            self.amplitude * w * c,
            -self.amplitude * w * w * s,
        )
    }
}

/// The sum of `terms` and its first two derivatives at t.
fn sum(terms: &[Sinusoid], t: f64) -> (f64, f64, f64) {
    terms.iter().fold((0.0, 0.0, 0.0), |(x, v, a), s| {
        let (dx, dv, da) = s.eval(t);
        (x + dx, v + dv, a + da)
    })
}

/// Motion of the body: attitude att0 + sway, position p0 + displacement.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// Initial latitude, rad.
    pub latitude: f64,
    /// Initial height, m.
    pub height: f64,
    /// Initial attitude [pitch, roll, yaw], rad.
    pub att0: Euler,
    /// Angular sway of [pitch, roll, yaw], each axis the sum of its terms.
    pub angular: [Vec<Sinusoid>; 3],
    /// Linear displacement [east, north, up], each axis the sum of its terms.
    pub linear: [Vec<Sinusoid>; 3],
}

impl Trajectory {
    /// Attitude [pitch, roll, yaw] at t, rad.
    pub fn attitude(&self, t: f64) -> Euler {
        self.att0 + Vector3::from_fn(|i, _| sum(&self.angular[i], t).0)
    }

    /// Displacement (m), velocity (m/s) and acceleration (m/s²) in ENU at t.
    pub fn linear_motion(&self, t: f64) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
        let e = self.linear.each_ref().map(|s| sum(s, t));
        (
            Vector3::new(e[0].0, e[1].0, e[2].0),
            Vector3::new(e[0].1, e[1].1, e[2].1),
            Vector3::new(e[0].2, e[1].2, e[2].2),
        )
    }

    /// Gyro rate ω_ib^b (rad/s) and specific force f^b (m/s²) at t:
    /// ω_ib^b = ω_nb^b + C_n^b(ω_ie^n + ω_en^n), f^b = C_n^b[v̇^n + (2ω_ie^n + ω_en^n)×v^n − g^n].
    pub fn imu(&self, t: f64) -> (Vector3<f64>, Vector3<f64>) {
        let att = self.attitude(t);
        let rate = Vector3::from_fn(|i, _| sum(&self.angular[i], t).1);
        let (sp, cp) = att[0].sin_cos();
        let (sr, cr) = att[1].sin_cos();
        // swaysimu: body rate of C_b^n = Rz(ψ) Rx(θ) Ry(γ).
        let w_nb_b = Vector3::new(
            cr * rate[0] - sr * cp * rate[2],
            rate[1] + sp * rate[2],
            sr * rate[0] + cr * cp * rate[2],
        );
        let (d, v, a) = self.linear_motion(t);
        let base = Earth::new(self.latitude, self.height);
        let (rm, rn) = base.radii();
        let lat = self.latitude + d[1] / (rm + self.height);
        let h = self.height + d[2];
        let (sl, cl) = lat.sin_cos();
        let w_ie_n = Vector3::new(0.0, OMEGA_IE * cl, OMEGA_IE * sl);
        let w_en_n = Vector3::new(-v[1] / (rm + h), v[0] / (rn + h), v[0] * sl / cl / (rn + h));
        let g_n = Vector3::new(0.0, 0.0, -gravity(lat, h));
        let c_n_to_b = euler_to_dcm(&att).transpose();
        let w_ib_b = w_nb_b + c_n_to_b * (w_ie_n + w_en_n);
        let f_b = c_n_to_b * (a + (2.0 * w_ie_n + w_en_n).cross(&v) - g_n);
        (w_ib_b, f_b)
    }
}
