//! Plausibility of the IMU data as a whole: checks that samples can pass one by one (every value in
//! range) while the record is physically impossible — accelerometers in g, gyros in deg/s, a wrong
//! scale factor — so that the alignment never returns a confident wrong answer on them.
//!
//! The [`Monitor`] watches the b0 mechanisation ([`Epoch`]: q_b^{b0}, V^{b0}) with O(1) memory and
//! O(1) work per epoch, so the daemon and the offline tool run it alike and get bit-identical
//! findings. What it can see physically (docs/alignment.md §2):
//!
//! - **Gravity magnitude.** b0 is inertial, so the specific force carried into b0 is gravity plus
//!   the linear sway acceleration: f^{b0} = C_{i0}^{b0} (f^{i0} + C_n^{i0} ẍ^n) up to terms of order
//!   ω_ie·v. Its mean over a window must have the site's gravity magnitude g(L, h). The mean is
//!   Hann-weighted, w(τ) = (1 − cos 2πτ/W)/W on [0, W]: w and w' vanish at both ends, so integrating
//!   by parts twice turns the sway term ∫ w ẍ into ∫ w'' x, bounded by the sway *displacement*
//!   (metres, small on a moored ship) instead of the sway velocity: |∫ w ẍ| ≤ max|x|·∫|w''| =
//!   max|x|·8π/W² ([`sway_force_bound`]). A boxcar mean (V(t) − V(t−W))/W is bounded only by
//!   2·max|ẋ|/W, which at 1 m and 2 s per axis is 5× larger.
//! - **Gravity direction as carried by the gyros.** The direction of f^{b0} must cone about the polar
//!   axis at ω_ie: the angle between the window means at two times is known in closed form
//!   ([`expected_gravity_angle`]). The monitor keeps the first window's mean and compares each later
//!   window with it; the allowance is the configured tolerance, the sway tilt of both means and the
//!   gyro bias times the elapsed time.
//! - **Attitude excursion.** Relative to b0 a moored ship turns by at most the peak-to-peak sway of
//!   its three axes plus the Earth's rotation; gyros whose attitude turns further within one window
//!   are not measuring the ship.
//!
//! Windows of length W start every W/2 (two staggered accumulators), so a check runs every W/2 after
//! the first W. A failed check gives a [`Finding`] that names the suspected cause; the finding is
//! sticky until a new [`Monitor`] is made.

use crate::earth::{Earth, DEG, DPH, G0, OMEGA_IE};
use crate::mechanisation::Epoch;
use crate::ranges::{Range, RangeError};
use nalgebra::{UnitQuaternion, Vector3};
use std::f64::consts::{PI, TAU};
use std::fmt;
use std::ops::RangeInclusive;

/// Ratios |f̄|/g read as "accelerometer data in g": 1/g0 ≈ 0.102, with room for a scale error and
/// for a site whose gravity differs from g0 (0.08 … 0.13 spans ±25 %).
const IN_G_RATIO: RangeInclusive<f64> = 0.08..=0.13;

/// Observed/expected gravity-turn ratios read as "gyro data in deg/s": 180/π ≈ 57.3, within about a
/// factor of two either way (sway and noise move the observed angle).
const DEG_PER_S_RATIO: RangeInclusive<f64> = 30.0..=120.0;

/// Allowed window length: long enough for the Hann weight to suppress sway (periods up to 25 s),
/// short enough to detect within minutes.
pub static WINDOW_S: Range = Range {
    what: "plausibility window",
    min: 5.0,
    max: 300.0,
    unit: "s",
};

/// Allowed relative gravity-magnitude tolerance (below 1/g0 − 1 in magnitude so that data in g stay
/// detectable).
pub static GRAVITY_TOLERANCE: Range = Range {
    what: "gravity tolerance",
    min: 0.001,
    max: 0.5,
    unit: "(relative)",
};

/// Allowed direction tolerance.
pub static DIRECTION_TOLERANCE_RAD: Range = Range {
    what: "direction tolerance",
    min: 0.0,
    max: 0.5,
    unit: "rad",
};

/// Allowed gyro bias allowance (up to 10 × ω_ie: beyond that no Earth-rate alignment is possible).
pub static GYRO_BIAS_RAD_S: Range = Range {
    what: "gyro bias allowance",
    min: 0.0,
    max: 10.0 * OMEGA_IE,
    unit: "rad/s",
};

/// Allowed linear sway amplitude.
pub static SWAY_DISPLACEMENT_M: Range = Range {
    what: "sway displacement",
    min: 0.0,
    max: 20.0,
    unit: "m",
};

/// Allowed angular sway amplitude per axis.
pub static SWAY_ANGLE_RAD: Range = Range {
    what: "sway angle",
    min: 0.0,
    max: 0.5,
    unit: "rad",
};

/// What the monitor allows. The defaults admit any moored-ship sea state up to 10° of angular sway per
/// axis and 1 m of linear sway per axis at any period, navigation-grade to MEMS sensors, |L| ≤ 89°.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    serde::Serialize,
    serde::Deserialize,
    documented::DocumentedFields,
)]
#[serde(default, deny_unknown_fields)]
pub struct PlausibilityConfig {
    /// Window W over which the specific force is averaged, s. Default 20 s: the sway allowance falls as
    /// 1/W² (0.22 m/s², 2.2 % of g, at 2 m of sway), the first check runs at W and the direction
    /// checks every W/2 after 1.5 W; the Earth's rotation within W (ω_ie·W = 1.5 mrad) shrinks the mean
    /// by only 1e-7.
    pub window_s: f64,
    /// Allowed relative deviation of the mean specific force's magnitude from g(L, h), on top of the
    /// sway allowance. Default 0.05: covers accelerometer scale errors of 1 %, biases up to 20 mg per
    /// axis (35 mg in magnitude) and the normal-gravity model's error (anomalies, a wrong height:
    /// 3e-4 per km); a 20 % scale error and data in g (ratio 0.102) stay far outside.
    pub gravity_tolerance: f64,
    /// Allowed deviation of the angle between two window-mean gravity directions from the Earth's
    /// rotation, on top of the sway tilt and the gyro bias, rad. Default 0.01 rad (0.57°): a body-fixed
    /// accelerometer bias of up to 5 mg tilts the mean direction by up to 5 mrad, differently in
    /// each window as the body sways; Coriolis and transport terms are below 1e-5.
    pub direction_tolerance_rad: f64,
    /// Largest gyro bias to allow for, rad/s; it turns the gravity direction by up to bias·Δt. Default
    /// 10 °/h (4.8e-5 rad/s): MEMS grade, and about the largest bias at which an Earth-rate alignment
    /// still means anything (a heading error of ε/(ω_ie cos L) ≈ 45° at 34°).
    pub gyro_bias_rad_s: f64,
    /// Largest linear sway amplitude per axis (displacement from the mean position), m. Default 2 m,
    /// twice the heaviest moored-ship sway we test (1 m per axis at any period from 2 s up).
    pub sway_displacement_m: f64,
    /// Largest angular sway amplitude per axis, rad. Default 15° (0.26 rad), one and a half times the
    /// heaviest sway we test: the attitude may then turn by up to 6 × 15° = 90° within a window.
    pub sway_angle_rad: f64,
}

impl Default for PlausibilityConfig {
    fn default() -> Self {
        PlausibilityConfig {
            window_s: 20.0,
            gravity_tolerance: 0.05,
            direction_tolerance_rad: 0.01,
            gyro_bias_rad_s: 10.0 * DPH,
            sway_displacement_m: 2.0,
            sway_angle_rad: 15.0 * DEG,
        }
    }
}

impl PlausibilityConfig {
    /// Checks every field against its range ([`WINDOW_S`], …); the error names the field.
    pub fn validate(&self) -> Result<(), RangeError> {
        WINDOW_S.check(self.window_s)?;
        GRAVITY_TOLERANCE.check(self.gravity_tolerance)?;
        DIRECTION_TOLERANCE_RAD.check(self.direction_tolerance_rad)?;
        GYRO_BIAS_RAD_S.check(self.gyro_bias_rad_s)?;
        SWAY_DISPLACEMENT_M.check(self.sway_displacement_m)?;
        SWAY_ANGLE_RAD.check(self.sway_angle_rad)?;
        Ok(())
    }
}

/// Largest effect of linear sway on a Hann-weighted mean specific force over a window of `window_s`
/// (s) when each axis moves at most `displacement_m` (m) from its mean position, m/s²:
/// √3·max|x|·8π/W² (∫|w''| = 8π/W² for the unit-area Hann weight).
pub fn sway_force_bound(displacement_m: f64, window_s: f64) -> f64 {
    3f64.sqrt() * displacement_m * 8.0 * PI / (window_s * window_s)
}

/// Angle between the gravity directions at two times `dt` (s) apart, rad: gravity cones about the
/// polar axis, cos α = sin²L + cos²L·cos(ω_ie·dt). Evaluated in the half-angle form
/// tan(α/2) = cos L·|sin(x/2)| / √(sin²L + cos²L·cos²(x/2)), x = ω_ie·dt, which keeps full precision
/// near 0 and near π.
pub fn expected_gravity_angle(earth: &Earth, dt: f64) -> f64 {
    let (sin_half, cos_half) = (OMEGA_IE * dt / 2.0).sin_cos();
    let (s, c) = (earth.sin_lat(), earth.cos_lat());
    let chord = c.abs() * sin_half.abs();
    2.0 * chord.atan2((s * s + c * c * cos_half * cos_half).sqrt())
}

/// Angle between two vectors, rad (atan2 form: precise at all angles).
fn angle_between(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    a.cross(b).norm().atan2(a.dot(b))
}

/// Why the gyro data look like deg/s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GyroEvidence {
    /// Gravity turned in b0 like the Earth's rotation, but about 57 times too fast.
    Drift {
        /// Angle between the first and the latest window-mean gravity direction, rad.
        observed_rad: f64,
        /// The Earth's rotation over the same time, rad.
        expected_rad: f64,
        /// Time between the two windows' centres, s.
        elapsed_s: f64,
    },
    /// The gyro-integrated attitude turned further within one window than a moored ship can.
    Swing {
        /// Rotation since the window's start, rad.
        angle_rad: f64,
        /// The most the ship can turn in that time, rad.
        bound_rad: f64,
        /// Time since t0, s.
        t_s: f64,
    },
    /// The gyros swing gravity around in b0 so much that its mean shrinks although the
    /// accelerometers' own magnitudes are right.
    Smear {
        /// Magnitude of the window-mean specific force in b0, m/s².
        in_b0_m_s2: f64,
        /// Window mean of the accelerometers' magnitudes, m/s².
        accel_m_s2: f64,
        /// End of the window, s since t0.
        t_s: f64,
    },
}

impl fmt::Display for GyroEvidence {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            GyroEvidence::Drift {
                observed_rad,
                expected_rad,
                elapsed_s,
            } => write!(
                f,
                "gravity seen through the gyros turned {:.3}° in {elapsed_s:.0} s where the Earth's \
                 rotation turns it {:.4}° ({:.0} times as far)",
                observed_rad.to_degrees(),
                expected_rad.to_degrees(),
                observed_rad / expected_rad
            ),
            GyroEvidence::Swing {
                angle_rad,
                bound_rad,
                t_s,
            } => write!(
                f,
                "the attitude integrated from them turned {:.1}° within one window (at {t_s:.2} s), \
                 where a swaying ship turns at most {:.1}°",
                angle_rad.to_degrees(),
                bound_rad.to_degrees()
            ),
            GyroEvidence::Smear {
                in_b0_m_s2,
                accel_m_s2,
                t_s,
            } => write!(
                f,
                "they swing gravity around: the mean specific force carried into b0 is \
                 {in_b0_m_s2:.3} m/s² while the accelerometers' magnitudes average \
                 {accel_m_s2:.3} m/s² (window ending at {t_s:.1} s)"
            ),
        }
    }
}

/// A physically implausible record, with the suspected cause first.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum Finding {
    /// The mean specific force is about 1/g0 of gravity.
    #[error(
        "accelerometer data look like g, not m/s²: mean specific force {mean_m_s2:.4} m/s² against \
         gravity {gravity_m_s2:.4} m/s² at the site (ratio {ratio:.3}, 1/g0 = {inv:.3}), window \
         ending at {t_s:.1} s",
        ratio = .mean_m_s2 / .gravity_m_s2,
        inv = 1.0 / G0
    )]
    AccelInG {
        /// Magnitude of the window-mean specific force, m/s².
        mean_m_s2: f64,
        /// Normal gravity at the site, m/s².
        gravity_m_s2: f64,
        /// End of the window, s since t0.
        t_s: f64,
    },
    /// The mean specific force is not gravity, and not by the factor g0.
    #[error(
        "mean specific force {mean_m_s2:.3} m/s² against gravity {gravity_m_s2:.3} m/s² at the site \
         ({percent:+.1} %, window ending at {t_s:.1} s): accelerometer scale factor or units wrong",
        percent = 100.0 * (.mean_m_s2 / .gravity_m_s2 - 1.0)
    )]
    GravityMagnitude {
        /// Magnitude of the window-mean specific force, m/s².
        mean_m_s2: f64,
        /// Normal gravity at the site, m/s².
        gravity_m_s2: f64,
        /// End of the window, s since t0.
        t_s: f64,
    },
    /// The gyros' rotation is about 57 times too large.
    #[error("gyro data look like deg/s, not rad/s: {0}")]
    GyroInDegPerSecond(GyroEvidence),
    /// The gravity direction carried by the gyros turns otherwise than the Earth does.
    #[error(
        "the gyro-measured rotation does not fit the Earth's rotation (deviation {dev:.2}° after \
         {elapsed_s:.0} s: gravity turned {obs:.3}° where the Earth turns it {exp:.3}°, allowed \
         ±{tol:.2}°)",
        dev = (.observed_rad - .expected_rad).abs().to_degrees(),
        obs = .observed_rad.to_degrees(),
        exp = .expected_rad.to_degrees(),
        tol = .allowed_rad.to_degrees()
    )]
    RotationMismatch {
        /// Angle between the first and the latest window-mean gravity direction, rad.
        observed_rad: f64,
        /// The Earth's rotation over the same time, rad.
        expected_rad: f64,
        /// The allowed deviation, rad.
        allowed_rad: f64,
        /// Time between the two windows' centres, s.
        elapsed_s: f64,
    },
}

/// One Hann window's running sums.
#[derive(Debug, Clone, Copy)]
struct Window {
    /// Start of the window, s since t0.
    start: f64,
    /// Attitude at the window's start, q_b^{b0} (set by its first epoch).
    q_start: Option<UnitQuaternion<f64>>,
    /// Σ w(τ_k)·ΔV_k^{b0}, m/s.
    force: Vector3<f64>,
    /// Σ w(τ_k)·|ΔV_k|, m/s.
    magnitude: f64,
    /// Σ w(τ_k)·Δt_k, s.
    weight: f64,
}

impl Window {
    fn starting_at(start: f64) -> Window {
        Window {
            start,
            q_start: None,
            force: Vector3::zeros(),
            magnitude: 0.0,
            weight: 0.0,
        }
    }
}

/// The plausibility monitor: feed it every epoch of the b0 mechanisation.
#[derive(Debug, Clone)]
pub struct Monitor {
    config: PlausibilityConfig,
    earth: Earth,
    /// Sway allowance on a window mean, m/s².
    sway_force: f64,
    /// The attitude excursion allowed within a window, as cos(θ/2): the sway allowance plus the
    /// Earth's rotation and the gyro bias over a whole window (at most ω·W ≈ 1.5 mrad looser than
    /// the allowance at the epoch's own elapsed time, against 90° of sway); `None` when the
    /// allowance reaches π (nothing to check).
    excursion_cos_half: Option<f64>,
    previous_t: f64,
    previous_v: Vector3<f64>,
    previous_q: UnitQuaternion<f64>,
    windows: [Window; 2],
    /// Centre time (s) and mean specific force in b0 (m/s²) of the first complete window.
    reference: Option<(f64, Vector3<f64>)>,
    finding: Option<Finding>,
}

impl Monitor {
    /// A monitor for a site; `config` should have passed [`PlausibilityConfig::validate`].
    pub fn new(config: &PlausibilityConfig, earth: &Earth) -> Monitor {
        let w = config.window_s;
        Monitor {
            config: *config,
            earth: *earth,
            sway_force: sway_force_bound(config.sway_displacement_m, w),
            excursion_cos_half: {
                let bound = 6.0 * config.sway_angle_rad + (OMEGA_IE + config.gyro_bias_rad_s) * w;
                (bound < PI).then(|| (bound / 2.0).cos())
            },
            previous_t: 0.0,
            previous_v: Vector3::zeros(),
            previous_q: UnitQuaternion::identity(),
            windows: [Window::starting_at(0.0), Window::starting_at(w / 2.0)],
            reference: None,
            finding: None,
        }
    }

    /// The finding so far, if any.
    pub fn finding(&self) -> Option<&Finding> {
        self.finding.as_ref()
    }

    /// Feeds one epoch (t since t0 in s, q_b^{b0}, V^{b0} in m/s, in time order, starting from the
    /// mechanisation's first update). Returns a finding the first time a check fails; after that
    /// the monitor stays quiet.
    pub fn observe(&mut self, epoch: &Epoch) -> Option<Finding> {
        if self.finding.is_some() {
            return None;
        }
        let dt = epoch.t - self.previous_t;
        if dt.is_nan() || dt <= 0.0 {
            return None;
        }
        let found = self.update(epoch, dt);
        self.previous_t = epoch.t;
        self.previous_v = epoch.v_b0;
        self.previous_q = epoch.q_b_to_b0;
        self.finding = found;
        found
    }

    /// Closes the windows this epoch completes, then adds the epoch to both windows.
    fn update(&mut self, epoch: &Epoch, dt: f64) -> Option<Finding> {
        let w_len = self.config.window_s;
        let dv = epoch.v_b0 - self.previous_v;
        let dv_norm = dv.norm();
        let t_mid = self.previous_t + dt / 2.0;
        for k in 0..2 {
            while t_mid >= self.windows[k].start + w_len {
                let window = self.windows[k];
                self.windows[k] = Window::starting_at(window.start + w_len);
                if let Some(finding) = self.close(&window) {
                    return Some(finding);
                }
            }
        }
        // The two windows have the same length and start W/2 apart, so their Hann weights are
        // 1 − cos φ and 1 + cos φ of one phase: one cosine per epoch.
        let cos_phase = (TAU * (t_mid - self.windows[0].start) / w_len).cos();
        let previous_q = self.previous_q;
        for (k, w) in [(0, 1.0 - cos_phase), (1, 1.0 + cos_phase)] {
            let window = &mut self.windows[k];
            if t_mid < window.start {
                continue;
            }
            let q_start = *window.q_start.get_or_insert(previous_q);
            window.force += dv * w;
            window.magnitude += dv_norm * w;
            window.weight += dt * w;
            if let Some(finding) = self.excursion(&q_start, epoch) {
                return Some(finding);
            }
        }
        None
    }

    /// The attitude `elapsed` s after a window's start (`q_start`) must stay within the sway and the
    /// Earth's rotation.
    fn excursion(&self, q_start: &UnitQuaternion<f64>, epoch: &Epoch) -> Option<Finding> {
        let allowed = self.excursion_cos_half?;
        // Compared as cos(θ/2) = |⟨q_s, q⟩| of the relative rotation: no quaternion product, no acos.
        let cos_half = q_start.coords.dot(&epoch.q_b_to_b0.coords).abs();
        if cos_half >= allowed {
            return None;
        }
        Some(Finding::GyroInDegPerSecond(GyroEvidence::Swing {
            angle_rad: 2.0 * cos_half.min(1.0).acos(),
            bound_rad: 2.0 * allowed.acos(),
            t_s: epoch.t,
        }))
    }

    /// The checks on a completed window.
    fn close(&mut self, window: &Window) -> Option<Finding> {
        if window.weight <= 0.0 {
            return None;
        }
        let t_end = window.start + self.config.window_s;
        let mean = window.force / window.weight;
        let mean_norm = mean.norm();
        let accel_norm = window.magnitude / window.weight;
        let g = self.earth.g;
        let tolerance = self.config.gravity_tolerance + self.sway_force / g;
        let magnitude_finding = |m: f64| {
            let ratio = m / g;
            if IN_G_RATIO.contains(&ratio) {
                Finding::AccelInG {
                    mean_m_s2: m,
                    gravity_m_s2: g,
                    t_s: t_end,
                }
            } else {
                Finding::GravityMagnitude {
                    mean_m_s2: m,
                    gravity_m_s2: g,
                    t_s: t_end,
                }
            }
        };
        // |mean| ≤ mean of magnitudes (triangle inequality), and wrong gyros can only shrink |mean|:
        // too large a mean, or accelerometer magnitudes that are too small, blame the accelerometers.
        if mean_norm > g * (1.0 + tolerance) {
            return Some(magnitude_finding(mean_norm));
        }
        if mean_norm < g * (1.0 - tolerance) {
            if accel_norm < g * (1.0 - tolerance) {
                return Some(magnitude_finding(mean_norm));
            }
            return Some(Finding::GyroInDegPerSecond(GyroEvidence::Smear {
                in_b0_m_s2: mean_norm,
                accel_m_s2: accel_norm,
                t_s: t_end,
            }));
        }
        let centre = window.start + self.config.window_s / 2.0;
        let Some((ref_centre, ref_mean)) = self.reference else {
            self.reference = Some((centre, mean));
            return None;
        };
        let elapsed = centre - ref_centre;
        let observed = angle_between(&ref_mean, &mean);
        let expected = expected_gravity_angle(&self.earth, elapsed);
        let tilt = |m: f64| (self.sway_force / m).min(1.0).asin();
        let allowed = self.config.direction_tolerance_rad
            + tilt(ref_mean.norm())
            + tilt(mean_norm)
            + self.config.gyro_bias_rad_s * elapsed;
        if (observed - expected).abs() <= allowed {
            return None;
        }
        let ratio = observed / expected;
        if DEG_PER_S_RATIO.contains(&ratio) {
            return Some(Finding::GyroInDegPerSecond(GyroEvidence::Drift {
                observed_rad: observed,
                expected_rad: expected,
                elapsed_s: elapsed,
            }));
        }
        Some(Finding::RotationMismatch {
            observed_rad: observed,
            expected_rad: expected,
            allowed_rad: allowed,
            elapsed_s: elapsed,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Unit;

    /// Epochs of a static site at 100 Hz whose gyros read k·ω and accelerometers s·f, in closed form:
    /// the mechanised b0 frame turns at k·ω_ie about the polar axis u, so f^{b0}(t) = R(kω t, u) s·f0
    /// and V^{b0}(t) = s·[f∥ t + sin(kωt)/(kω) f⊥ + (1 − cos kωt)/(kω) u × f0].
    fn static_epochs(earth: &Earth, k: f64, s: f64, seconds: f64) -> impl Iterator<Item = Epoch> {
        // An arbitrary b0: C_{i0}^{b0} maps the polar axis and f^{i0}(0) to b0.
        let c_i0_to_b0 = UnitQuaternion::from_euler_angles(0.3, -0.2, 1.1);
        let u = Unit::new_normalize(c_i0_to_b0 * Vector3::z());
        let f0 = c_i0_to_b0 * earth.f_i0(0.0) * s;
        let f_par = u.into_inner() * u.dot(&f0);
        let f_perp = f0 - f_par;
        let rate = k * OMEGA_IE;
        let n = (seconds * 100.0).round() as usize;
        (1..=n).map(move |i| {
            let t = i as f64 / 100.0;
            let x = rate * t;
            Epoch {
                t,
                q_b_to_b0: UnitQuaternion::from_axis_angle(&u, x),
                v_b0: f_par * t
                    + f_perp * (x.sin() / rate)
                    + u.cross(&f0) * ((1.0 - x.cos()) / rate),
                p_b0: Vector3::zeros(),
                sample_t: t,
            }
        })
    }

    /// The first finding and the time it came, over `seconds` of a static record.
    fn first_finding(lat_deg: f64, k: f64, s: f64, seconds: f64) -> Option<(f64, Finding)> {
        let earth = Earth::new(lat_deg * DEG, 0.0);
        let mut monitor = Monitor::new(&PlausibilityConfig::default(), &earth);
        static_epochs(&earth, k, s, seconds).find_map(|e| monitor.observe(&e).map(|f| (e.t, f)))
    }

    #[test]
    fn expected_angle_is_the_angle_between_the_closed_form_gravity_directions() {
        for lat in [-60.0, 0.0, 34.0, 80.0] {
            let earth = Earth::new(lat * DEG, 0.0);
            for (ta, tb) in [(10.0, 30.0), (0.0, 600.0), (100.0, 7200.0), (0.0, 43_082.0)] {
                let direct = angle_between(&earth.f_i0(ta), &earth.f_i0(tb));
                let (s, c) = (earth.sin_lat(), earth.cos_lat());
                let cos_form = (s * s + c * c * (OMEGA_IE * (tb - ta)).cos()).clamp(-1.0, 1.0);
                let alpha = expected_gravity_angle(&earth, tb - ta);
                assert!((alpha - direct).abs() < 1e-12, "{lat} {ta} {tb}");
                assert!((alpha.cos() - cos_form).abs() < 1e-14);
            }
        }
    }

    /// The Hann-weighted mean of a sinusoidal sway acceleration −Aω²sin(ωt + φ) never exceeds the
    /// per-axis bound A·8π/W², at any period from 1 s to 200 s and any phase, and comes within a
    /// factor of three of it (the bound is not vacuous).
    #[test]
    fn sway_bound_holds_and_is_near_tight() {
        let w_len = 20.0;
        let per_axis = sway_force_bound(1.0, w_len) / 3f64.sqrt();
        let n = 4000;
        let h = w_len / n as f64;
        let mut worst = 0.0f64;
        for period in (1..=400).map(|i| i as f64 * 0.5) {
            let omega = TAU / period;
            for phase in (0..12).map(|j| j as f64 * PI / 6.0) {
                let mean: f64 = (0..n)
                    .map(|i| {
                        let t = (i as f64 + 0.5) * h;
                        let w = (1.0 - (TAU * t / w_len).cos()) / w_len;
                        -w * omega * omega * (omega * t + phase).sin() * h
                    })
                    .sum();
                worst = worst.max(mean.abs());
            }
        }
        assert!(worst <= per_axis * (1.0 + 1e-9), "{worst} > {per_axis}");
        assert!(worst > per_axis / 3.0, "{worst} ≪ {per_axis}");
    }

    #[test]
    fn true_static_data_pass_at_every_latitude() {
        for lat in [-80.0, -34.0, 0.0, 45.0, 60.0] {
            assert_eq!(first_finding(lat, 1.0, 1.0, 600.0), None, "L = {lat}°");
        }
    }

    #[test]
    fn gyro_in_deg_per_s_drifts_gravity_57_times_too_fast() {
        for lat in [-60.0, 0.0, 34.0, 60.0] {
            let (t, f) = first_finding(lat, 180.0 / PI, 1.0, 120.0).expect("a finding");
            assert!(
                matches!(f, Finding::GyroInDegPerSecond(GyroEvidence::Drift { .. })),
                "{f}"
            );
            assert!(t <= 60.0, "L = {lat}°: found at {t} s");
            assert!(f.to_string().starts_with("gyro data look like deg/s"));
        }
    }

    #[test]
    fn accelerometers_in_g_and_scaled_are_named() {
        let (t, f) = first_finding(34.0, 1.0, 1.0 / G0, 60.0).unwrap();
        assert!(
            matches!(f, Finding::AccelInG { .. }) && t <= 20.01,
            "{t} {f}"
        );
        assert!(f.to_string().contains("look like g, not m/s²"), "{f}");
        for s in [1.2, 0.85] {
            let (t, f) = first_finding(34.0, 1.0, s, 60.0).unwrap();
            let Finding::GravityMagnitude {
                mean_m_s2,
                gravity_m_s2,
                ..
            } = f
            else {
                panic!("{f}");
            };
            assert!(
                t <= 20.01 && (mean_m_s2 / gravity_m_s2 - s).abs() < 1e-6,
                "{t} {f}"
            );
            assert!(f.to_string().contains("scale factor or units"), "{f}");
        }
    }

    /// A rotation ten times the Earth's is neither physical nor deg/s.
    #[test]
    fn a_rotation_that_is_not_the_earths_is_a_mismatch() {
        let (t, f) = first_finding(34.0, 10.0, 1.0, 600.0).unwrap();
        assert!(matches!(f, Finding::RotationMismatch { .. }), "{f}");
        assert!(t < 300.0, "{t}");
        assert!(f
            .to_string()
            .starts_with("the gyro-measured rotation does not fit the Earth's rotation"));
    }

    /// Gyros that swing gravity by ±1.2 rad in b0 (within a widened excursion bound) shrink the
    /// b0 mean to J0(1.2) ≈ 0.67 g while the accelerometer magnitudes stay g: the gyros are named.
    #[test]
    fn gravity_smeared_by_the_gyros_blames_the_gyros() {
        let earth = Earth::new(34.0 * DEG, 0.0);
        let config = PlausibilityConfig {
            sway_angle_rad: 0.5,
            ..PlausibilityConfig::default()
        };
        let mut monitor = Monitor::new(&config, &earth);
        let f0 = Vector3::new(0.0, 0.0, earth.g);
        let attitude =
            |t: f64| UnitQuaternion::from_euler_angles(1.2 * (TAU * t / 7.0).sin(), 0.0, 0.0);
        let mut v_b0 = Vector3::zeros();
        let found = (1..=3000).find_map(|i| {
            let t = i as f64 / 100.0;
            v_b0 += attitude(t - 0.005) * f0 * 0.01;
            let epoch = Epoch {
                t,
                q_b_to_b0: attitude(t),
                v_b0,
                p_b0: Vector3::zeros(),
                sample_t: t,
            };
            monitor.observe(&epoch).map(|f| (t, f))
        });
        let (t, f) = found.expect("a finding");
        let Finding::GyroInDegPerSecond(GyroEvidence::Smear {
            in_b0_m_s2,
            accel_m_s2,
            ..
        }) = f
        else {
            panic!("{f}");
        };
        assert!((t - 20.0).abs() < 0.02, "{t}");
        assert!((in_b0_m_s2 / earth.g - 0.67).abs() < 0.03, "{f}");
        assert!((accel_m_s2 / earth.g - 1.0).abs() < 1e-9, "{f}");
        assert!(f.to_string().contains("swing gravity around"), "{f}");
    }

    #[test]
    fn a_finding_is_sticky() {
        let earth = Earth::new(34.0 * DEG, 0.0);
        let mut monitor = Monitor::new(&PlausibilityConfig::default(), &earth);
        let mut reported = 0;
        for e in static_epochs(&earth, 1.0, 1.2, 100.0) {
            reported += usize::from(monitor.observe(&e).is_some());
        }
        assert_eq!(reported, 1);
        assert!(matches!(
            monitor.finding(),
            Some(Finding::GravityMagnitude { .. })
        ));
    }

    #[test]
    fn config_defaults_validate_and_files_are_strict() {
        let config = PlausibilityConfig::default();
        config.validate().unwrap();
        let text = toml::to_string(&config).unwrap();
        assert_eq!(toml::from_str::<PlausibilityConfig>(&text).unwrap(), config);
        let partial: PlausibilityConfig = toml::from_str("window_s = 30.0").unwrap();
        assert_eq!(partial.window_s, 30.0);
        assert_eq!(partial.gravity_tolerance, config.gravity_tolerance);
        assert!(toml::from_str::<PlausibilityConfig>("window = 30.0").is_err());
        let bad = PlausibilityConfig {
            window_s: 0.0,
            ..config
        };
        let e = bad.validate().unwrap_err();
        assert!(e.to_string().starts_with("plausibility window 0"), "{e}");
    }
}
