//! The allowed range of every numeric input, in one place: the command lines parse with them (and
//! print them in `--help`), the configurations and the library check against them, so a flag, a
//! configuration key and a library call refuse the same values with the same words.

use std::fmt;

/// A closed interval of allowed values, with the name and unit it is reported under.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    /// What the value is, as a user names it (e.g. `latitude`).
    pub what: &'static str,
    /// Smallest allowed value.
    pub min: f64,
    /// Largest allowed value.
    pub max: f64,
    /// Unit, as printed after the value (e.g. `deg`).
    pub unit: &'static str,
}

/// A value outside its [`Range`] (or not a finite number).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{what} {value} is outside the allowed range {range}")]
pub struct RangeError {
    /// What the value is.
    pub what: &'static str,
    /// The value as given.
    pub value: String,
    /// The range, as `[min, max] unit`.
    pub range: String,
}

impl fmt::Display for Range {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "[{}, {}] {}", self.min, self.max, self.unit)
    }
}

impl Range {
    /// `value` if it is finite and within the range.
    pub fn check(&self, value: f64) -> Result<f64, RangeError> {
        if value.is_finite() && value >= self.min && value <= self.max {
            Ok(value)
        } else {
            Err(RangeError {
                what: self.what,
                value: value.to_string(),
                range: self.to_string(),
            })
        }
    }

    /// Parses a command-line value: a number within the range. The message is what clap prints
    /// after the flag's name (`invalid value 'nan' for '--height <M>': ...`).
    pub fn parse(&self, s: &str) -> Result<f64, String> {
        let value: f64 = s
            .trim()
            .parse()
            .map_err(|_| format!("not a number; allowed: {self}"))?;
        self.check(value)
            .map_err(|_| format!("outside the allowed range {self}"))
    }

    /// A clap value parser for this range.
    pub fn parser(&'static self) -> impl Fn(&str) -> Result<f64, String> + Clone + Send + Sync {
        move |s| self.parse(s)
    }

    /// `--help` text: the description followed by the range.
    pub fn help(&self, description: &str) -> String {
        format!("{description} (allowed: {self})")
    }
}

/// Site latitude. The i0 frame is singular at the poles and heading is unobservable there.
pub static LATITUDE_DEG: Range = Range {
    what: "latitude",
    min: -89.0,
    max: 89.0,
    unit: "deg",
};

/// Site height above the ellipsoid (the normal-gravity formula holds well beyond it).
pub static HEIGHT_M: Range = Range {
    what: "height",
    min: -1000.0,
    max: 20000.0,
    unit: "m",
};

/// IMU sample rate.
pub static RATE_HZ: Range = Range {
    what: "IMU rate",
    min: 50.0,
    max: 2000.0,
    unit: "Hz",
};

/// Length of a simulated or compared run (at most a day of data).
pub static DURATION_S: Range = Range {
    what: "duration",
    min: 6.0,
    max: 86_400.0,
    unit: "s",
};

/// A time within a run (evaluation instants, row intervals, declared-aligned times).
pub static TIME_S: Range = Range {
    what: "time",
    min: 0.0,
    max: 86_400.0,
    unit: "s",
};

/// Normalising time T_n of the identification models.
pub static TN_S: Range = Range {
    what: "normalising time",
    min: 1.0,
    max: 86_400.0,
    unit: "s",
};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn in_range_values_pass_and_others_name_the_range() {
        assert_eq!(LATITUDE_DEG.check(34.0), Ok(34.0));
        assert_eq!(LATITUDE_DEG.check(-89.0), Ok(-89.0));
        let e = LATITUDE_DEG.check(95.0).unwrap_err();
        assert_eq!(
            e.to_string(),
            "latitude 95 is outside the allowed range [-89, 89] deg"
        );
        assert!(HEIGHT_M.check(f64::NAN).is_err());
        assert!(HEIGHT_M.check(f64::INFINITY).is_err());
        assert_eq!(
            HEIGHT_M.parse("nan").unwrap_err(),
            "outside the allowed range [-1000, 20000] m"
        );
        assert_eq!(
            RATE_HZ.parse("fast").unwrap_err(),
            "not a number; allowed: [50, 2000] Hz"
        );
        assert_eq!(RATE_HZ.parse(" 100 "), Ok(100.0));
        assert!(LATITUDE_DEG
            .help("Latitude")
            .ends_with("(allowed: [-89, 89] deg)"));
    }
}
