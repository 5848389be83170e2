//! How an IMU file's gyro and accelerometer columns are logged: the body axes and the units. The
//! readers convert every record once, as they read it, into the library's body RFU and SI units
//! ([`ImuConvention::convert`]), so the input policy and the method see the same records whatever
//! the file's convention.
//!
//! A unit names what a *rate* column holds; increment columns hold the same unit times seconds,
//! so the factor is the same: for increments `rad/s` reads as rad, `deg/s` as degrees, `deg/h` as
//! deg·s/h = arcsec (1 °/h over 1 s is 1″), `m/s2` as m/s and `g` as g·s (9.80665 m/s per unit).

use crate::earth::DEG;
use crate::frames::BodyFrame;
use nalgebra::Vector3;

/// Standard gravity, m/s² (CGPM 1901): what one `g` of `--accel-unit g` is, whatever the
/// site's gravity. (PSINS's compact log carries its own g in its header instead.)
pub const STANDARD_GRAVITY: f64 = 9.806_65;

/// The unit of a file's gyro columns (for increment columns, this unit times seconds).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum GyroUnit {
    /// rad/s (increments: rad), the library's unit.
    #[default]
    RadPerS,
    /// °/s (increments: degrees).
    DegPerS,
    /// °/h (increments: °/h × s = arcsec).
    DegPerH,
}

/// The unit of a file's accelerometer columns (for increment columns, this unit times seconds).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum AccelUnit {
    /// m/s² (increments: m/s), the library's unit.
    #[default]
    MPerS2,
    /// Standard gravity, [`STANDARD_GRAVITY`] m/s² (increments: g·s).
    G,
}

/// A unit name that is not one of the choices.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown {what} unit {found:?} (expected {expected})")]
pub struct UnknownUnit {
    /// Gyro or accelerometer.
    pub what: &'static str,
    /// The name given.
    pub found: String,
    /// The names accepted.
    pub expected: &'static str,
}

impl std::str::FromStr for GyroUnit {
    type Err = UnknownUnit;

    fn from_str(s: &str) -> Result<GyroUnit, UnknownUnit> {
        match s.to_ascii_lowercase().as_str() {
            "rad/s" => Ok(GyroUnit::RadPerS),
            "deg/s" => Ok(GyroUnit::DegPerS),
            "deg/h" => Ok(GyroUnit::DegPerH),
            _ => Err(UnknownUnit {
                what: "gyro",
                found: s.to_owned(),
                expected: "rad/s, deg/s or deg/h",
            }),
        }
    }
}

impl std::str::FromStr for AccelUnit {
    type Err = UnknownUnit;

    fn from_str(s: &str) -> Result<AccelUnit, UnknownUnit> {
        match s.to_ascii_lowercase().as_str() {
            "m/s2" | "m/s^2" => Ok(AccelUnit::MPerS2),
            "g" => Ok(AccelUnit::G),
            _ => Err(UnknownUnit {
                what: "accelerometer",
                found: s.to_owned(),
                expected: "m/s2 or g",
            }),
        }
    }
}

impl GyroUnit {
    /// The unit's name as the flags spell it.
    pub fn as_str(self) -> &'static str {
        match self {
            GyroUnit::RadPerS => "rad/s",
            GyroUnit::DegPerS => "deg/s",
            GyroUnit::DegPerH => "deg/h",
        }
    }

    /// rad/s per unit (for increments, rad per unit·s).
    pub fn to_si(self) -> f64 {
        match self {
            GyroUnit::RadPerS => 1.0,
            GyroUnit::DegPerS => DEG,
            GyroUnit::DegPerH => DEG / 3600.0,
        }
    }
}

impl AccelUnit {
    /// The unit's name as the flags spell it.
    pub fn as_str(self) -> &'static str {
        match self {
            AccelUnit::MPerS2 => "m/s2",
            AccelUnit::G => "g",
        }
    }

    /// m/s² per unit (for increments, m/s per unit·s).
    pub fn to_si(self) -> f64 {
        match self {
            AccelUnit::MPerS2 => 1.0,
            AccelUnit::G => STANDARD_GRAVITY,
        }
    }
}

/// The body axes and units a file's columns are logged in. The default is the library's own:
/// RFU, rad/s (rad), m/s² (m/s).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ImuConvention {
    /// The axes of both triads.
    pub body_frame: BodyFrame,
    /// The gyro columns' unit.
    pub gyro_unit: GyroUnit,
    /// The accelerometer columns' unit.
    pub accel_unit: AccelUnit,
}

impl ImuConvention {
    /// Gyro and accelerometer cells as logged → body RFU, SI (rad/s or rad, m/s² or m/s): each
    /// triad scaled by its unit, then its axes renamed. The library's own convention returns
    /// the cells unchanged (bit for bit), and so does the axis renaming of every frame; NaN and
    /// infinite cells stay non-finite, for the input policy to count.
    pub fn convert(&self, gyro: [f64; 3], accel: [f64; 3]) -> ([f64; 3], [f64; 3]) {
        let (g, a) = (self.gyro_unit.to_si(), self.accel_unit.to_si());
        let gyro = self.body_frame.to_rfu(Vector3::from(gyro) * g);
        let accel = self.body_frame.to_rfu(Vector3::from(accel) * a);
        (gyro.into(), accel.into())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn units_parse_and_scale() {
        for unit in [GyroUnit::RadPerS, GyroUnit::DegPerS, GyroUnit::DegPerH] {
            assert_eq!(unit.as_str().parse::<GyroUnit>(), Ok(unit));
        }
        for unit in [AccelUnit::MPerS2, AccelUnit::G] {
            assert_eq!(unit.as_str().parse::<AccelUnit>(), Ok(unit));
        }
        assert_eq!("m/s^2".parse::<AccelUnit>(), Ok(AccelUnit::MPerS2));
        let err = "rpm".parse::<GyroUnit>().unwrap_err().to_string();
        assert_eq!(
            err,
            "unknown gyro unit \"rpm\" (expected rad/s, deg/s or deg/h)"
        );
        assert!((GyroUnit::DegPerS.to_si() * 180.0 - std::f64::consts::PI).abs() < 1e-15);
        // 1 °/h over 1 s is one arcsecond.
        assert_eq!(GyroUnit::DegPerH.to_si(), crate::earth::ARCSEC);
        assert_eq!(AccelUnit::G.to_si(), 9.80665);
    }

    #[test]
    fn the_library_convention_is_the_identity_and_frames_are_exact() {
        let gyro = [0.1, -0.25, 1e-7];
        let accel = [0.3, 0.2, 9.79];
        assert_eq!(ImuConvention::default().convert(gyro, accel), (gyro, accel));
        let frd = ImuConvention {
            body_frame: BodyFrame::Frd,
            ..Default::default()
        };
        assert_eq!(
            frd.convert(gyro, accel),
            ([-0.25, 0.1, -1e-7], [0.2, 0.3, -9.79])
        );
        let units = ImuConvention {
            body_frame: BodyFrame::Flu,
            gyro_unit: GyroUnit::DegPerS,
            accel_unit: AccelUnit::G,
        };
        let (g, a) = units.convert([0.0, 90.0, 0.0], [1.0, 0.0, 1.0]);
        // FLU y (left) is −x in RFU; 90° is π/2; 1 g forward and 1 g up.
        assert_eq!(g, [-std::f64::consts::FRAC_PI_2, 0.0, 0.0]);
        assert_eq!(a, [0.0, 9.80665, 9.80665]);
        let (g, _) = units.convert([f64::NAN, 0.0, 0.0], accel);
        assert!(g[1].is_nan());
    }
}
