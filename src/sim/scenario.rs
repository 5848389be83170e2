//! The named scenarios (docs/alignment.md §12), the random sea states drawn from a seed, and their
//! serialisable parameters (`scenario.toml`).

use super::errors::ErrorSpec;
use super::trajectory::{Sinusoid, Trajectory};
use crate::imu::SampleKind;
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// The public scenario names.
pub const SCENARIOS: &[&str] = &["static", "sway", "sway-linear", "sway-heavy"];

/// The scenario whose every parameter is drawn from the run's seed ([`Scenario::sea`]).
pub const SEA: &str = "sea";

/// Largest |latitude| of a sea state, deg.
pub const SEA_MAX_LATITUDE_DEG: f64 = 60.0;
/// Largest |mean pitch| and |mean roll| of a sea state, deg (the heading is uniform in [0°, 360°)).
pub const SEA_MAX_TILT_DEG: f64 = 15.0;
/// Largest summed angular sway amplitude per axis, deg.
pub const SEA_MAX_ANGULAR_DEG: f64 = 10.0;
/// Periods of the angular sway terms, s.
pub const SEA_ANGULAR_PERIOD_S: (f64, f64) = (3.0, 25.0);
/// Largest summed linear sway amplitude per axis (east, north, heave), m.
pub const SEA_MAX_LINEAR_M: f64 = 1.0;
/// Periods of the linear sway terms, s.
pub const SEA_LINEAR_PERIOD_S: (f64, f64) = (2.0, 20.0);
/// Most sinusoids per axis of a sea state.
pub const SEA_MAX_TERMS: usize = 3;

/// One sinusoidal term A·sin(2πt/T).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SwayTerm {
    /// Amplitude: degrees for angular sway, metres for linear sway.
    pub amplitude: f64,
    /// Period, s (0 = no motion).
    pub period_s: f64,
}

/// One phased sinusoidal term A·sin(2πt/T + φ) of a sum of sinusoids.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Wave {
    /// Amplitude: degrees for angular sway, metres for linear sway.
    pub amplitude: f64,
    /// Period, s.
    pub period_s: f64,
    /// Phase at t = 0, deg.
    pub phase_deg: f64,
}

/// Whether no axis has further terms (they are then left out of `scenario.toml`).
fn no_waves(w: &[Vec<Wave>; 3]) -> bool {
    w.iter().all(Vec::is_empty)
}

/// Every parameter of a simulated run.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Scenario name.
    pub name: String,
    /// Sample rate, Hz.
    pub rate_hz: f64,
    /// Length of the run, s.
    pub duration_s: f64,
    /// Latitude, deg.
    pub latitude_deg: f64,
    /// Longitude, deg (does not enter the i0 equations).
    pub longitude_deg: f64,
    /// Height, m.
    pub height_m: f64,
    /// Initial [pitch, roll, yaw], deg (PSINS convention: yaw counter-clockwise).
    pub initial_attitude_deg: [f64; 3],
    /// Angular sway of [pitch, roll, yaw], deg.
    pub angular_sway: [SwayTerm; 3],
    /// Linear displacement [east, north, up], m.
    pub linear_sway: [SwayTerm; 3],
    /// Further angular sway of [pitch, roll, yaw], added to `angular_sway`: per axis a sum of phased
    /// sinusoids (the sea states; empty in the public scenarios).
    #[serde(default, skip_serializing_if = "no_waves")]
    pub angular_waves: [Vec<Wave>; 3],
    /// Further linear displacement [east, north, up], added to `linear_sway`, as `angular_waves`.
    #[serde(default, skip_serializing_if = "no_waves")]
    pub linear_waves: [Vec<Wave>; 3],
    /// Output "increment" (rad, m/s) or "rate" (rad/s, m/s²).
    pub output: String,
    /// Sensor errors.
    pub errors: ErrorSpec,
}

/// A scenario name or parameter is not usable.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScenarioError {
    /// No scenario of that name.
    #[error("unknown scenario '{0}' (available: {list}, {SEA})", list = SCENARIOS.join(", "))]
    Unknown(String),
    /// A parameter is out of range.
    #[error("invalid scenario parameter: {0}")]
    Invalid(String),
}

const NONE: SwayTerm = SwayTerm {
    amplitude: 0.0,
    period_s: 0.0,
};

impl Scenario {
    /// One of [`SCENARIOS`] with its §12 settings: 200 Hz, 600 s, L = 34°, att0 = (1°, −2°, 30°),
    /// imuerrset(0.01, 100, 0.001, 10).
    pub fn by_name(name: &str) -> Result<Scenario, ScenarioError> {
        let sway = [
            SwayTerm {
                amplitude: 5.0,
                period_s: 8.0,
            },
            SwayTerm {
                amplitude: 6.0,
                period_s: 10.0,
            },
            SwayTerm {
                amplitude: 4.0,
                period_s: 12.0,
            },
        ];
        let linear = |e: f64, n: f64, u: f64| {
            [
                SwayTerm {
                    amplitude: e,
                    period_s: 7.0,
                },
                SwayTerm {
                    amplitude: n,
                    period_s: 9.0,
                },
                SwayTerm {
                    amplitude: u,
                    period_s: 6.0,
                },
            ]
        };
        let (angular_sway, linear_sway) = match name {
            "static" => ([NONE; 3], [NONE; 3]),
            "sway" => (sway, [NONE; 3]),
            "sway-linear" => (sway, linear(0.05, 0.05, 0.05)),
            "sway-heavy" => (sway, linear(0.3, 0.3, 0.5)),
            other => return Err(ScenarioError::Unknown(other.to_string())),
        };
        Ok(Scenario {
            name: name.to_string(),
            rate_hz: 200.0,
            duration_s: 600.0,
            latitude_deg: 34.0,
            longitude_deg: 116.0,
            height_m: 0.0,
            initial_attitude_deg: [1.0, -2.0, 30.0],
            angular_sway,
            linear_sway,
            angular_waves: Default::default(),
            linear_waves: Default::default(),
            output: "increment".to_string(),
            errors: ErrorSpec::default(),
        })
    }

    /// A random sea state drawn from `seed` (its own random stream, independent of the sensor noise
    /// the same seed draws in [`super::Simulator`]): latitude uniform in ±[`SEA_MAX_LATITUDE_DEG`],
    /// heading uniform in [0°, 360°), mean pitch and roll uniform in ±[`SEA_MAX_TILT_DEG`]; per axis
    /// 1 to [`SEA_MAX_TERMS`] sinusoids with uniform periods, phases and a total amplitude uniform in
    /// [0, [`SEA_MAX_ANGULAR_DEG`]] (angular) or [0, [`SEA_MAX_LINEAR_M`]] (linear, heave included)
    /// split at random among them; sensor biases per axis Gaussian with the public scenarios'
    /// values as 1σ ([`ErrorSpec::default`]), and their random walks. 200 Hz, 600 s.
    pub fn sea(seed: u64) -> Scenario {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(1);
        let mut waves = |max: f64, (t_min, t_max): (f64, f64)| -> [Vec<Wave>; 3] {
            std::array::from_fn(|_| {
                let n = rng.gen_range(1..=SEA_MAX_TERMS);
                let total = rng.gen_range(0.0..=max);
                let weights: Vec<f64> = (0..n).map(|_| rng.gen_range(0.05..1.0)).collect();
                let sum: f64 = weights.iter().sum();
                weights
                    .iter()
                    .map(|w| Wave {
                        amplitude: total * w / sum,
                        period_s: rng.gen_range(t_min..=t_max),
                        phase_deg: rng.gen_range(0.0..360.0),
                    })
                    .collect()
            })
        };
        let angular_waves = waves(SEA_MAX_ANGULAR_DEG, SEA_ANGULAR_PERIOD_S);
        let linear_waves = waves(SEA_MAX_LINEAR_M, SEA_LINEAR_PERIOD_S);
        let latitude_deg = rng.gen_range(-SEA_MAX_LATITUDE_DEG..=SEA_MAX_LATITUDE_DEG);
        let tilt = SEA_MAX_TILT_DEG;
        let initial_attitude_deg = [
            rng.gen_range(-tilt..=tilt),
            rng.gen_range(-tilt..=tilt),
            rng.gen_range(0.0..360.0),
        ];
        let spec = ErrorSpec::default();
        let mut gauss = |sigma: f64| sigma * rng.sample::<f64, _>(StandardNormal);
        let errors = ErrorSpec {
            gyro_bias_dph: spec.gyro_bias_dph.map(&mut gauss),
            accel_bias_ug: spec.accel_bias_ug.map(&mut gauss),
            ..spec
        };
        Scenario {
            name: SEA.to_string(),
            latitude_deg,
            initial_attitude_deg,
            angular_sway: [NONE; 3],
            linear_sway: [NONE; 3],
            angular_waves,
            linear_waves,
            errors,
            ..Scenario::by_name("static").expect("a public scenario")
        }
    }

    /// The scenario of run `seed`: [`Scenario::sea`] for [`SEA`], else one of [`SCENARIOS`] (the
    /// same for every seed).
    pub fn for_run(name: &str, seed: u64) -> Result<Scenario, ScenarioError> {
        if name == SEA {
            Ok(Scenario::sea(seed))
        } else {
            Scenario::by_name(name)
        }
    }

    /// The same motion with ideal sensors.
    pub fn error_free(mut self) -> Self {
        self.errors = ErrorSpec::none();
        self
    }

    /// The same motion with biases only (no random walks).
    pub fn bias_only(mut self) -> Self {
        self.errors.arw_dpsh = 0.0;
        self.errors.vrw_ugpshz = 0.0;
        self
    }

    /// Checks ranges.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        let bad = |m: String| Err(ScenarioError::Invalid(m));
        if !(self.rate_hz > 0.0 && self.rate_hz.is_finite()) {
            return bad(format!("rate_hz = {}", self.rate_hz));
        }
        if !(self.duration_s >= 0.0 && self.duration_s.is_finite()) {
            return bad(format!("duration_s = {}", self.duration_s));
        }
        if self.latitude_deg.is_nan() || self.latitude_deg.abs() >= 89.0 {
            return bad(format!(
                "latitude_deg = {} (need |L| < 89°)",
                self.latitude_deg
            ));
        }
        if self.output != "increment" && self.output != "rate" {
            return bad(format!("output = '{}' (increment or rate)", self.output));
        }
        Ok(())
    }

    /// What the samples carry.
    pub fn output_kind(&self) -> SampleKind {
        if self.output == "rate" {
            SampleKind::Rate
        } else {
            SampleKind::Increment
        }
    }

    /// The analytic motion.
    pub fn trajectory(&self) -> Trajectory {
        // The first term of each axis is its SwayTerm (phase 0), then its waves.
        let terms = |first: &SwayTerm, waves: &Vec<Wave>, unit: fn(f64) -> f64| {
            std::iter::once(Sinusoid {
                amplitude: unit(first.amplitude),
                period: first.period_s,
                phase: 0.0,
            })
            .chain(waves.iter().map(|w| Sinusoid {
                amplitude: unit(w.amplitude),
                period: w.period_s,
                phase: w.phase_deg.to_radians(),
            }))
            .collect()
        };
        let identity = |x: f64| x;
        Trajectory {
            latitude: self.latitude_deg.to_radians(),
            height: self.height_m,
            att0: Vector3::from(self.initial_attitude_deg).map(f64::to_radians),
            angular: std::array::from_fn(|i| {
                terms(
                    &self.angular_sway[i],
                    &self.angular_waves[i],
                    f64::to_radians,
                )
            }),
            linear: std::array::from_fn(|i| {
                terms(&self.linear_sway[i], &self.linear_waves[i], identity)
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_public_scenario_round_trips_through_toml() {
        for name in SCENARIOS {
            let s = Scenario::by_name(name).unwrap();
            let text = toml::to_string(&s).unwrap();
            let back: Scenario = toml::from_str(&text).unwrap();
            assert_eq!(s, back);
        }
        for seed in [1, 2, 99] {
            let s = Scenario::sea(seed);
            let back: Scenario = toml::from_str(&toml::to_string(&s).unwrap()).unwrap();
            assert_eq!(s, back);
        }
        assert!(matches!(
            Scenario::by_name("storm"),
            Err(ScenarioError::Unknown(_))
        ));
    }

    #[test]
    fn peak_linear_velocities_match_the_reference() {
        let t = Scenario::by_name("sway-heavy").unwrap().trajectory();
        let (_, v, _) = t.linear_motion(0.0);
        assert!(
            (v[0] - 0.269).abs() < 1e-3
                && (v[1] - 0.209).abs() < 1e-3
                && (v[2] - 0.524).abs() < 1e-3
        );
    }
}
