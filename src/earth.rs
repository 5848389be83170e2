//! Earth model and the inertial-frame decomposition (docs/alignment.md §1.3, §2).
//!
//! Frames: `n` local level East-North-Up, `e` ECEF, `i0` the e-frame frozen at t0 = 0
//! (z along the polar axis, x in the local meridian, longitude taken as 0).

use nalgebra::{Matrix3, Vector3};

/// Earth rotation rate ω_ie, rad/s (PSINS glvs).
pub const OMEGA_IE: f64 = 7.2921151467e-5;
/// Equatorial normal gravity g0, m/s².
pub const G0: f64 = 9.7803267714;
/// Equatorial radius, m.
pub const RE: f64 = 6_378_137.0;
/// Flattening.
pub const FLATTENING: f64 = 1.0 / 298.257;
/// First eccentricity squared, e² = 2f − f².
pub const E2: f64 = 2.0 * FLATTENING - FLATTENING * FLATTENING;

/// Degree, rad.
pub const DEG: f64 = std::f64::consts::PI / 180.0;
/// Arc-second, rad.
pub const ARCSEC: f64 = DEG / 3600.0;
/// deg/h → rad/s.
pub const DPH: f64 = DEG / 3600.0;
/// µg → m/s² (PSINS glv.ug uses g0).
pub const UG: f64 = 1e-6 * G0;
/// deg/√h → rad/√s.
pub const DPSH: f64 = DEG / 60.0;
/// µg/√Hz → m/s/√s.
pub const UGPSHZ: f64 = UG;

/// Normal gravity magnitude at latitude `lat` (rad) and height `h` (m), m/s².
pub fn gravity(lat: f64, h: f64) -> f64 {
    let s2 = lat.sin().powi(2);
    G0 * (1.0 + 5.27094e-3 * s2 + 2.32718e-5 * s2 * s2) - 3.086e-6 * h
}

/// The alignment site: latitude, height and the quantities every reference vector needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Earth {
    /// Geodetic latitude L, rad.
    pub lat: f64,
    /// Height above the ellipsoid, m.
    pub height: f64,
    /// Local normal gravity, m/s².
    pub g: f64,
    sin_lat: f64,
    cos_lat: f64,
}

impl Earth {
    /// Site at latitude `lat` (rad) and height `height` (m).
    pub fn new(lat: f64, height: f64) -> Self {
        Earth {
            lat,
            height,
            g: gravity(lat, height),
            sin_lat: lat.sin(),
            cos_lat: lat.cos(),
        }
    }

    /// sin L.
    pub fn sin_lat(&self) -> f64 {
        self.sin_lat
    }

    /// cos L.
    pub fn cos_lat(&self) -> f64 {
        self.cos_lat
    }

    /// Meridian and prime-vertical radii of curvature (R_M, R_N) at the site, m.
    pub fn radii(&self) -> (f64, f64) {
        let w = 1.0 - E2 * self.sin_lat * self.sin_lat;
        let rn = RE / w.sqrt();
        (rn * (1.0 - E2) / w, rn)
    }

    /// Earth rate in n, ω_ie^n = [0, ω cos L, ω sin L], rad/s.
    pub fn omega_ie_n(&self) -> Vector3<f64> {
        Vector3::new(0.0, OMEGA_IE * self.cos_lat, OMEGA_IE * self.sin_lat)
    }

    /// Gravity vector in n, g^n = [0, 0, −g], m/s².
    pub fn g_n(&self) -> Vector3<f64> {
        Vector3::new(0.0, 0.0, -self.g)
    }

    /// C_e^n at longitude 0, eq. (2).
    pub fn c_e_to_n(&self) -> Matrix3<f64> {
        let (s, c) = (self.sin_lat, self.cos_lat);
        Matrix3::new(0.0, 1.0, 0.0, -s, 0.0, c, c, 0.0, s)
    }

    /// C_{i0}^n(t) = C_e^n C_{i0}^e(t), eq. (4); `t` is the time since t0, s.
    pub fn c_i0_to_n(&self, t: f64) -> Matrix3<f64> {
        let (s, c) = (OMEGA_IE * t).sin_cos();
        let (sl, cl) = (self.sin_lat, self.cos_lat);
        Matrix3::new(-s, c, 0.0, -sl * c, -sl * s, cl, cl * c, cl * s, sl)
    }

    /// Specific force of the Earth-fixed site in i0, f^{i0}(t), eq. (5), m/s².
    pub fn f_i0(&self, t: f64) -> Vector3<f64> {
        let (s, c) = (OMEGA_IE * t).sin_cos();
        self.g * Vector3::new(self.cos_lat * c, self.cos_lat * s, self.sin_lat)
    }

    /// Apparent velocity of gravity in i0, V^{i0}(t) = ∫0^t f^{i0}, eq. (6), m/s.
    pub fn v_i0(&self, t: f64) -> Vector3<f64> {
        let x = OMEGA_IE * t;
        let k = self.g * self.cos_lat / OMEGA_IE;
        k * Vector3::new(x.sin(), one_minus_cos(x), x * self.sin_lat / self.cos_lat)
    }

    /// Apparent position in i0, P^{i0}(t) = ∫0^t V^{i0}, eq. (7), m.
    pub fn p_i0(&self, t: f64) -> Vector3<f64> {
        let x = OMEGA_IE * t;
        let k = self.g * self.cos_lat / (OMEGA_IE * OMEGA_IE);
        k * Vector3::new(
            one_minus_cos(x),
            x_minus_sin(x),
            self.sin_lat / self.cos_lat * x * x / 2.0,
        )
    }
}

/// 1 − cos x without cancellation.
pub fn one_minus_cos(x: f64) -> f64 {
    2.0 * (x / 2.0).sin().powi(2)
}

/// x − sin x without cancellation (series below |x| = 0.5).
pub fn x_minus_sin(x: f64) -> f64 {
    if x.abs() < 0.5 {
        // x³/3! − x⁵/5! + x⁷/7! − … , 8 terms: truncation < 1e-17 relative at |x| = 0.5.
        let x2 = x * x;
        let mut term = x * x2 / 6.0;
        let mut sum = 0.0;
        for n in 0..8 {
            sum += term;
            let k = (2 * n + 4) as f64;
            term *= -x2 / (k * (k + 1.0));
        }
        sum
    } else {
        x - x.sin()
    }
}

/// 1 − cos x − x²/2 without cancellation (series below |x| = 0.5); equals −x⁴/24 + x⁶/720 − …
pub fn one_minus_cos_minus_half_sq(x: f64) -> f64 {
    if x.abs() < 0.5 {
        let x2 = x * x;
        let mut term = -x2 * x2 / 24.0;
        let mut sum = 0.0;
        for n in 0..8 {
            sum += term;
            let k = (2 * n + 5) as f64;
            term *= -x2 / (k * (k + 1.0));
        }
        sum
    } else {
        one_minus_cos(x) - x * x / 2.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gravity_at_34_deg_matches_reference() {
        assert!((gravity(34.0 * DEG, 0.0) - 9.79647).abs() < 1e-5);
    }

    #[test]
    fn c_i0_to_n_at_t0_is_c_e_to_n_and_orthonormal() {
        let e = Earth::new(34.0 * DEG, 0.0);
        assert!((e.c_i0_to_n(0.0) - e.c_e_to_n()).norm() < 1e-15);
        let c = e.c_i0_to_n(1234.5);
        assert!((c * c.transpose() - Matrix3::identity()).norm() < 1e-14);
        // The site's specific force is up in n at all times.
        let f_n = c * e.f_i0(1234.5);
        assert!((f_n - Vector3::new(0.0, 0.0, e.g)).norm() < 1e-12);
    }

    #[test]
    fn cancellation_free_series_match_direct_forms() {
        for &x in &[0.49, 0.3, 0.1] {
            assert!((x_minus_sin(x) - (x - x.sin())).abs() < 1e-15);
            let direct = 1.0 - x.cos() - x * x / 2.0;
            assert!((one_minus_cos_minus_half_sq(x) - direct).abs() < 1e-15);
        }
        // Small arguments: relative accuracy where the direct form has none.
        let x = 1e-4;
        assert!((x_minus_sin(x) / (x * x * x / 6.0) - 1.0).abs() < 1e-8);
        assert!((one_minus_cos_minus_half_sq(x) / (-x.powi(4) / 24.0) - 1.0).abs() < 1e-8);
    }

    /// Simpson integration of f^{i0} and V^{i0} against the closed forms (6) and (7).
    #[test]
    fn closed_forms_match_numeric_integration() {
        let e = Earth::new(34.0 * DEG, 100.0);
        let (n, t_end) = (60_000, 600.0);
        let h = t_end / n as f64;
        let simpson = |f: &dyn Fn(f64) -> Vector3<f64>| {
            let mut s = f(0.0) + f(t_end);
            for k in 1..n {
                s += f(k as f64 * h) * if k % 2 == 1 { 4.0 } else { 2.0 };
            }
            s * h / 3.0
        };
        let v = simpson(&|t| e.f_i0(t));
        assert!((v - e.v_i0(t_end)).norm() < 1e-9 * e.v_i0(t_end).norm());
        let p = simpson(&|t| e.v_i0(t));
        assert!((p - e.p_i0(t_end)).norm() < 1e-9 * e.p_i0(t_end).norm());
    }
}
