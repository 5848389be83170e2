//! The parameter models z_i(t) = H(t)·X_i and how each rebuilds the dual vector (§5.1–5.3).
//!
//! Every regressor is normalised by its value at the time constant T_n (τ = t/T_n for the power basis,
//! each trigonometric column divided by its value at T_n) so that the parameters are of the size of the
//! measurement at T_n and the filters stay well conditioned (§5.1, "Conditioning").

use crate::earth::{one_minus_cos, one_minus_cos_minus_half_sq, x_minus_sin, Earth, OMEGA_IE};
use nalgebra::{Matrix3, Vector3};

use super::fusion::ShapePrior;
use super::FirstVector;

/// Largest number of parameters per axis.
pub const MAX_PARAMS: usize = 7;

/// Which b0 integral an axis measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Domain {
    /// z_i = V_i^{b0}, m/s.
    Velocity,
    /// z_i = P_i^{b0}, m.
    Position,
}

/// A per-axis parameter model.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case", tag = "basis")]
pub enum Model {
    /// V^{b0} = B·[τ, τ², τ³], τ = t/T_n (eq. 13–14): the seed paper's model, truncated at t³.
    PolyVelocity {
        /// Normalising time T_n, s.
        tn: f64,
    },
    /// V^{b0} = x1(sin ωt − ωt) + x2(1 − cos ωt) + x3 ωt + x4 (eq. 15): exact on a moored base,
    /// x4 absorbing the initial sway velocity.
    TrigVelocity {
        /// Normalising time T_n, s.
        tn: f64,
        /// The fusion's priors on the first column's length and the apparent latitude (§6.5): what
        /// the sensor's bias specification can change them by.
        prior: ShapePrior,
    },
    /// P^{b0} = x1(1 − cos ωt − (ωt)²/2) + x2(ωt − sin ωt) + x3(ωt)²/2 + x4 ωt + x5 (eq. 16): the position
    /// domain, where a bounded sway displacement weighs against a lever growing as t³.
    TrigPosition {
        /// Normalising time T_n, s.
        tn: f64,
        /// The fusion's priors, as for [`Model::TrigVelocity`].
        prior: ShapePrior,
    },
}

/// One vector of the reconstructed dual vector: a reference r in i0 and the weights w giving its
/// observation o = X·w in b0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pair {
    /// Reference vector, i0.
    pub r: Vector3<f64>,
    /// Weights giving the observation from the parameter matrix.
    pub w: [f64; MAX_PARAMS],
}

/// A [`Model`] with what depends on T_n alone computed once: each column's value at T_n, which
/// normalises the regressor and every weight (§5.1, "Conditioning"). Its methods evaluate the basis
/// at t; a caller that does so every epoch holds one (`AxisStage` does).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Basis {
    model: Model,
    /// The columns' values at T_n in the regressor's order (1 where a column is not normalised,
    /// T_n for each τ = t/T_n of the power basis).
    at_tn: [f64; MAX_PARAMS],
}

impl Model {
    /// Parameters per axis.
    pub fn n(&self) -> usize {
        match self {
            Model::PolyVelocity { .. } => 3,
            Model::TrigVelocity { .. } => 4,
            Model::TrigPosition { .. } => 7,
        }
    }

    /// The leading parameters that are not rate columns: the Earth terms and the offsets.
    pub fn trend_params(&self) -> usize {
        match self {
            Model::TrigPosition { .. } => 5,
            _ => self.n(),
        }
    }

    /// The measured integral.
    pub fn domain(&self) -> Domain {
        match self {
            Model::PolyVelocity { .. } | Model::TrigVelocity { .. } => Domain::Velocity,
            Model::TrigPosition { .. } => Domain::Position,
        }
    }

    /// The fusion's priors; `None` for the truncated power basis.
    pub fn shape_prior(&self) -> Option<ShapePrior> {
        match *self {
            Model::PolyVelocity { .. } => None,
            Model::TrigVelocity { prior, .. } | Model::TrigPosition { prior, .. } => Some(prior),
        }
    }

    /// Size of the measurement at T_n on Earth (g·T_n in velocity, g·T_n²/2 in position), for P0.
    pub fn scale(&self, earth: &Earth) -> f64 {
        match *self {
            Model::PolyVelocity { tn } | Model::TrigVelocity { tn, .. } => earth.g * tn,
            Model::TrigPosition { tn, .. } => earth.g * tn * tn / 2.0,
        }
    }

    /// Diffuse prior 1σ per parameter: a hundred times the measurement scale for the Earth terms,
    /// and 10 m/s (10 m) for the sway offsets.
    pub fn p0_sigma(&self, earth: &Earth) -> [f64; MAX_PARAMS] {
        let big = 100.0 * self.scale(earth);
        match *self {
            Model::PolyVelocity { .. } => [big, big, big, 0.0, 0.0, 0.0, 0.0],
            Model::TrigVelocity { .. } => [big, big, big, 10.0, 0.0, 0.0, 0.0],
            Model::TrigPosition { tn, prior } => {
                // The rate columns' coefficients are η·(C a_j)_i: over the three axes column j tells
                // η within σ/|a_j| for a prior σ on each of its coefficients, and the two columns
                // together within σ/(√2·|a_j|). Each therefore gets √2 times the rate's prior, so
                // that the axes carry η's prior once (the fusion adds none of its own;
                // docs/long-runs.md, "The 4 h residual").
                let r = self.rate_coefficients(earth).map_or([0.0; 2], |a| {
                    [a.column(0).norm(), a.column(1).norm()]
                        .map(|v| std::f64::consts::SQRT_2 * prior.rate * v)
                });
                [big, big, big, 10.0 * tn, 10.0, r[0], r[1]]
            }
        }
    }

    /// For the exact models, A such that every axis's first three parameters are (C_{i0}^{b0} A)_i:
    /// columns (g cL/ω^d)·s1 e_x, (g cL/ω^d)·s2 e_y, (g/ω^d)·s3 [cL, 0, sL] in i0, with d = 1 (velocity) or
    /// 2 (position) and s_j the column normalisation. `None` for the truncated power basis.
    pub fn rotation_coefficients(&self, earth: &Earth) -> Option<Matrix3<f64>> {
        let (sl, cl) = (earth.sin_lat(), earth.cos_lat());
        self.coefficients(earth, cl, [cl, 0.0, sl])
    }

    /// ∂A/∂L of [`Model::rotation_coefficients`]: how A changes with the latitude of gravity against
    /// the axis it turns about (the fusion's apparent-latitude offset, §6.5).
    pub fn latitude_coefficients(&self, earth: &Earth) -> Option<Matrix3<f64>> {
        let (sl, cl) = (earth.sin_lat(), earth.cos_lat());
        self.coefficients(earth, -sl, [-sl, 0.0, cl])
    }

    /// For the position model, the i0 vectors whose rows are the rate columns' coefficients per unit
    /// rate offset η = δω/ω_ie (x6, x7 of axis i = η·(C_{i0}^{b0} A_η)_i): (g cL/ω²)·r_j(ω T_n) times
    /// e_x and e_y (§6.5, "The rate"). `None` for the models without rate columns.
    pub fn rate_coefficients(&self, earth: &Earth) -> Option<nalgebra::Matrix3x2<f64>> {
        let Model::TrigPosition { tn, .. } = *self else {
            return None;
        };
        let k = earth.g * earth.cos_lat() / (OMEGA_IE * OMEGA_IE);
        let rn = rate_position(OMEGA_IE * tn);
        Some(nalgebra::Matrix3x2::from_columns(&[
            Vector3::x() * (k * rn[0]),
            Vector3::y() * (k * rn[1]),
        ]))
    }

    /// A with cos L replaced by `cl` in the first two columns and [cL, 0, sL] by `up` in the third.
    fn coefficients(&self, earth: &Earth, cl: f64, up: [f64; 3]) -> Option<Matrix3<f64>> {
        let (k, s) = match *self {
            Model::PolyVelocity { .. } => return None,
            Model::TrigVelocity { tn, .. } => (earth.g / OMEGA_IE, trig_velocity(OMEGA_IE * tn)),
            Model::TrigPosition { tn, .. } => {
                let s = trig_position(OMEGA_IE * tn);
                (earth.g / (OMEGA_IE * OMEGA_IE), [s[0], s[1], s[2]])
            }
        };
        Some(Matrix3::from_columns(&[
            Vector3::x() * (k * cl * s[0]),
            Vector3::y() * (k * cl * s[1]),
            Vector3::from(up) * (k * s[2]),
        ]))
    }

    /// The model with its normalisers at T_n computed.
    pub fn basis(&self) -> Basis {
        let at_tn = match *self {
            Model::PolyVelocity { tn } => [tn, tn, tn, 1.0, 1.0, 1.0, 1.0],
            Model::TrigVelocity { tn, .. } => {
                let s = trig_velocity(OMEGA_IE * tn);
                [s[0], s[1], s[2], 1.0, 1.0, 1.0, 1.0]
            }
            Model::TrigPosition { tn, .. } => {
                let xn = OMEGA_IE * tn;
                let (s, rn) = (trig_position(xn), rate_position(xn));
                [s[0], s[1], s[2], s[3], 1.0, rn[0], rn[1]]
            }
        };
        Basis {
            model: *self,
            at_tn,
        }
    }
}

impl Basis {
    /// The model.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// Regressor H(t), t since t0 in s.
    pub fn regressor(&self, t: f64) -> [f64; MAX_PARAMS] {
        let s = &self.at_tn;
        match self.model {
            Model::PolyVelocity { .. } => {
                let tau = t / s[0];
                [tau, tau * tau, tau * tau * tau, 0.0, 0.0, 0.0, 0.0]
            }
            Model::TrigVelocity { .. } => {
                let g = trig_velocity(OMEGA_IE * t);
                [g[0] / s[0], g[1] / s[1], g[2] / s[2], 1.0, 0.0, 0.0, 0.0]
            }
            Model::TrigPosition { .. } => {
                let x = OMEGA_IE * t;
                let (g, r) = (trig_position(x), rate_position(x));
                [
                    g[0] / s[0],
                    g[1] / s[1],
                    g[2] / s[2],
                    g[3] / s[3],
                    1.0,
                    r[0] / s[5],
                    r[1] / s[6],
                ]
            }
        }
    }

    /// Weights of the reconstructed apparent velocity V̂^{b0}(t) = X·w (direction only: the sway offset
    /// terms are left out, and a common positive factor may be dropped).
    fn velocity_weights(&self, t: f64) -> [f64; MAX_PARAMS] {
        let s = &self.at_tn;
        match self.model {
            Model::PolyVelocity { .. } => self.regressor(t),
            Model::TrigVelocity { .. } => {
                let g = trig_velocity(OMEGA_IE * t);
                [g[0] / s[0], g[1] / s[1], g[2] / s[2], 0.0, 0.0, 0.0, 0.0]
            }
            Model::TrigPosition { .. } => {
                // V̂ = dP̂/dt; d/dx of the position columns are the velocity columns (sin x − x, 1 − cos x, x).
                let x = OMEGA_IE * t;
                let (g, r) = (trig_velocity(x), rate_velocity(x));
                [
                    g[0] / s[0],
                    g[1] / s[1],
                    g[2] / s[2],
                    0.0,
                    0.0,
                    r[0] / s[5],
                    r[1] / s[6],
                ]
            }
        }
    }

    /// Weights of the t → 0 direction of V̂ (eq. 18): the column that multiplies t to first order.
    fn initial_weights(&self) -> [f64; MAX_PARAMS] {
        match self.model {
            Model::PolyVelocity { .. } => [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            Model::TrigVelocity { .. } | Model::TrigPosition { .. } => {
                [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0]
            }
        }
    }

    /// Weights of the modelled specific force f̂^{b0}(t) = dV̂/dt (direction only).
    fn force_weights(&self, t: f64) -> [f64; MAX_PARAMS] {
        let s = &self.at_tn;
        match self.model {
            Model::PolyVelocity { .. } => {
                let tau = t / s[0];
                [1.0, 2.0 * tau, 3.0 * tau * tau, 0.0, 0.0, 0.0, 0.0]
            }
            Model::TrigVelocity { .. } => {
                let x = OMEGA_IE * t;
                [
                    (x.cos() - 1.0) / s[0],
                    x.sin() / s[1],
                    1.0 / s[2],
                    0.0,
                    0.0,
                    0.0,
                    0.0,
                ]
            }
            Model::TrigPosition { .. } => {
                let x = OMEGA_IE * t;
                let r = rate_force(x);
                [
                    (x.cos() - 1.0) / s[0],
                    x.sin() / s[1],
                    1.0 / s[2],
                    0.0,
                    0.0,
                    r[0] / s[5],
                    r[1] / s[6],
                ]
            }
        }
    }

    /// The first reconstructed pair at t2: the first vector at t2/2, at t0 (eq. 18) or the modelled
    /// specific force at t2.
    pub fn first_pair(&self, earth: &Earth, t2: f64, first: FirstVector) -> Pair {
        let (r, w) = match first {
            FirstVector::Half => (earth.v_i0(t2 / 2.0), self.velocity_weights(t2 / 2.0)),
            FirstVector::Initial => (earth.f_i0(0.0), self.initial_weights()),
            FirstVector::Current => (earth.f_i0(t2), self.force_weights(t2)),
        };
        Pair { r, w }
    }

    /// The second reconstructed pair at t2 (eq. 17): the apparent velocity at t2.
    pub fn second_pair(&self, earth: &Earth, t2: f64) -> Pair {
        Pair {
            r: earth.v_i0(t2),
            w: self.velocity_weights(t2),
        }
    }
}

/// Velocity columns [sin x − x, 1 − cos x, x] of eq. (15).
fn trig_velocity(x: f64) -> [f64; 3] {
    [-x_minus_sin(x), one_minus_cos(x), x]
}

/// Position columns [1 − cos x − x²/2, x − sin x, x²/2, x] of eq. (16).
fn trig_position(x: f64) -> [f64; 4] {
    [
        one_minus_cos_minus_half_sq(x),
        x_minus_sin(x),
        x * x / 2.0,
        x,
    ]
}

/// Terms of the rate columns' series below |x| = 1 (the last is below 1e-20 of the first there).
const SERIES_TERMS: usize = 14;

/// A series Σ_{m ≥ m0} (−1)^m c(m)·x^{2m + odd} / (2m + odd)! with c(m) = a + b·m: its first
/// power and its coefficients, computed once (at compile time).
struct Series {
    m0: u32,
    odd: bool,
    coefficients: [f64; SERIES_TERMS],
}

impl Series {
    const fn new(m0: u32, odd: bool, a: f64, b: f64) -> Series {
        let first = 2 * m0 + odd as u32;
        let mut factorial = 1.0;
        let mut k = 2;
        while k <= first {
            factorial *= k as f64;
            k += 1;
        }
        let mut coefficients = [0.0; SERIES_TERMS];
        let mut i = 0;
        while i < SERIES_TERMS {
            let m = m0 + i as u32;
            let sign = if m.is_multiple_of(2) { 1.0 } else { -1.0 };
            coefficients[i] = sign * (a + b * m as f64) / factorial;
            let k = (2 * m + odd as u32) as f64;
            factorial *= (k + 1.0) * (k + 2.0);
            i += 1;
        }
        Series {
            m0,
            odd,
            coefficients,
        }
    }

    /// The sum at x, by Horner's rule in x².
    fn at(&self, x: f64) -> f64 {
        let x2 = x * x;
        let sum = self
            .coefficients
            .iter()
            .rev()
            .fold(0.0, |acc, c| acc * x2 + c);
        sum * x2.powi(self.m0 as i32) * if self.odd { x } else { 1.0 }
    }
}

/// The series of [`rate_position`], [`rate_velocity`] and [`rate_force`]: r1, r2 of each.
const POSITION_SERIES: [Series; 2] = [
    Series::new(3, false, 4.0, -2.0),
    Series::new(2, true, 2.0, -2.0),
];
const VELOCITY_SERIES: [Series; 2] = [
    Series::new(2, true, -2.0, 2.0),
    Series::new(2, false, 2.0, -2.0),
];
const FORCE_SERIES: [Series; 2] = [
    Series::new(2, false, -2.0, 2.0),
    Series::new(1, true, 0.0, 2.0),
];

/// The rate columns of eq. (16), what a rate off by η = δω/ω adds to the first two columns beyond their
/// lengths (x c′ − 2c less 2c1, resp. c2): r1 = x sin x + x² + 4 cos x − 4 ≈ x⁶/360 and
/// r2 = 3 sin x − 2x − x cos x ≈ −x⁵/60 (series below |x| = 1, where the closed forms cancel).
fn rate_position(x: f64) -> [f64; 2] {
    if x.abs() < 1.0 {
        POSITION_SERIES.each_ref().map(|s| s.at(x))
    } else {
        let (s, c) = x.sin_cos();
        [x * s + x * x + 4.0 * c - 4.0, 3.0 * s - 2.0 * x - x * c]
    }
}

/// d/dx of [`rate_position`]: r1′ = x cos x − 3 sin x + 2x ≈ x⁵/60, r2′ = 2 cos x − 2 + x sin x ≈ −x⁴/12.
fn rate_velocity(x: f64) -> [f64; 2] {
    if x.abs() < 1.0 {
        VELOCITY_SERIES.each_ref().map(|s| s.at(x))
    } else {
        let (s, c) = x.sin_cos();
        [x * c - 3.0 * s + 2.0 * x, 2.0 * c - 2.0 + x * s]
    }
}

/// d²/dx² of [`rate_position`]: r1″ = 2 − 2 cos x − x sin x ≈ x⁴/12, r2″ = x cos x − sin x ≈ −x³/3.
fn rate_force(x: f64) -> [f64; 2] {
    if x.abs() < 1.0 {
        FORCE_SERIES.each_ref().map(|s| s.at(x))
    } else {
        let (s, c) = x.sin_cos();
        [2.0 - 2.0 * c - x * s, x * c - s]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::earth::DEG;

    const HELD: ShapePrior = ShapePrior {
        first_length: 0.0,
        latitude: 0.0,
        rate: 0.0,
        moored: false,
    };

    /// The rate columns' series and closed forms agree where they meet, and the series is what
    /// the closed form gives well above the cancellation.
    #[test]
    fn rate_columns_series_match_closed_forms() {
        let closed = |x: f64| {
            let (s, c) = x.sin_cos();
            [
                [x * s + x * x + 4.0 * c - 4.0, 3.0 * s - 2.0 * x - x * c],
                [x * c - 3.0 * s + 2.0 * x, 2.0 * c - 2.0 + x * s],
                [2.0 - 2.0 * c - x * s, x * c - s],
            ]
        };
        for x in [0.3, 0.7, 0.999_999, 1.0] {
            let want = closed(x);
            for (got, want) in [rate_position(x), rate_velocity(x), rate_force(x)]
                .iter()
                .zip(want)
            {
                for j in 0..2 {
                    assert!(
                        (got[j] - want[j]).abs() < 1e-9 * want[j].abs(),
                        "x = {x}: {got:?} against {want:?}"
                    );
                }
            }
        }
        // Leading terms where the closed forms cancel.
        let x = 1e-3_f64;
        let r = rate_position(x);
        assert!((r[0] / (x.powi(6) / 360.0) - 1.0).abs() < 1e-5);
        assert!((r[1] / (-x.powi(5) / 60.0) - 1.0).abs() < 1e-5);
    }

    /// The exact models reproduce V^{i0} and P^{i0} of a static site with parameters from C_{i0}^{b0} = I.
    #[test]
    fn trigonometric_models_are_exact_for_earth_rotation() {
        let e = Earth::new(34.0 * DEG, 0.0);
        let tn = 600.0;
        for (model, domain_value) in [
            (
                Model::TrigVelocity { tn, prior: HELD },
                Box::new(|t: f64| e.v_i0(t)) as Box<dyn Fn(f64) -> Vector3<f64>>,
            ),
            (
                Model::TrigPosition { tn, prior: HELD },
                Box::new(|t: f64| e.p_i0(t)),
            ),
        ] {
            // Least squares on a few exact points recovers a model that reproduces every other time.
            let mut f: Vec<_> = (0..3)
                .map(|_| {
                    super::super::AxisFilter::new(
                        model.n(),
                        &model.p0_sigma(&e),
                        super::super::NoiseLaw::Fixed { r: 1e-6 },
                    )
                })
                .collect();
            for k in 1..=600 {
                let t = k as f64;
                let z = domain_value(t);
                let h = model.basis().regressor(t);
                for i in 0..3 {
                    f[i].update(t, &h, z[i]);
                }
            }
            let snaps: Vec<_> = f.iter().map(|a| a.snapshot()).collect();
            for &t in &[37.5, 300.0, 599.0] {
                let h = model.basis().regressor(t);
                let pred = Vector3::from_fn(|i, _| snaps[i].dot_x(&h));
                let want = domain_value(t);
                assert!(
                    (pred - want).norm() < 1e-6 * want.norm(),
                    "{model:?} at {t}: {pred} vs {want}"
                );
            }
        }
    }
}
