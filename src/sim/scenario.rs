//! The named scenarios (docs/alignment.md §12) and their serialisable parameters (`scenario.toml`).

use super::errors::ErrorSpec;
use super::trajectory::{Sinusoid, Trajectory};
use crate::imu::SampleKind;
use nalgebra::Vector3;

/// The public scenario names.
pub const SCENARIOS: &[&str] = &["static", "sway", "sway-linear", "sway-heavy"];

/// One sinusoidal term A·sin(2πt/T).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SwayTerm {
    /// Amplitude: degrees for angular sway, metres for linear sway.
    pub amplitude: f64,
    /// Period, s (0 = no motion).
    pub period_s: f64,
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
    /// Output "increment" (rad, m/s) or "rate" (rad/s, m/s²).
    pub output: String,
    /// Sensor errors.
    pub errors: ErrorSpec,
}

/// A scenario name or parameter is not usable.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScenarioError {
    /// No scenario of that name.
    #[error("unknown scenario '{0}' (available: {list})", list = SCENARIOS.join(", "))]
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
            output: "increment".to_string(),
            errors: ErrorSpec::default(),
        })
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
        let angle = |s: &SwayTerm| Sinusoid {
            amplitude: s.amplitude.to_radians(),
            period: s.period_s,
        };
        let metre = |s: &SwayTerm| Sinusoid {
            amplitude: s.amplitude,
            period: s.period_s,
        };
        Trajectory {
            latitude: self.latitude_deg.to_radians(),
            height: self.height_m,
            att0: Vector3::from(self.initial_attitude_deg).map(f64::to_radians),
            angular: self.angular_sway.each_ref().map(angle),
            linear: self.linear_sway.each_ref().map(metre),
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
