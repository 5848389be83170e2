//! The alignment's one typed configuration, read by the offline tool (`sins-align align --config
//! FILE`) and the daemon (`alignd run --config FILE`) from the same TOML: `[site]`, `[sensor]`,
//! `[mechanisation]`, `[method]`, `[aligned]`, `[input]`, `[plausibility]`. The daemon's file adds its own sections
//! ([`DAEMON_SECTIONS`]), which the offline tool skips, so a daemon run is reproduced offline by
//! passing its file.
//!
//! Every key is documented once, by the doc comment of its field; [`commented_toml`] prints a
//! configuration with those comments (`alignd print-config`), and a test checks that no key is
//! left undocumented.

use std::path::{Path, PathBuf};

use documented::DocumentedFields;

use crate::earth::{Earth, DPH, DPSH, UG, UGPSHZ};
use crate::input::InputConfig;
use crate::lifecycle::{AlignedPolicy, AlignedRule};
use crate::methods::{Context, MethodConfig, MethodError, SensorBiases, SensorNoise, Stages};
use crate::plausibility::{Monitor, PlausibilityConfig};
use crate::ranges::{self, Range, RangeError};

/// Sections of `alignd`'s configuration that are not about the alignment (the offline tool skips
/// them when it reads a daemon's file).
pub const DAEMON_SECTIONS: [&str; 4] = ["service", "pipeline", "status", "record"];

/// Why a configuration cannot be used; each variant names the file or the key.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read config file {path}")]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// The file is not valid TOML for the configuration (the message gives line and column).
    #[error("config file {path}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// What is wrong and where.
        #[source]
        source: toml::de::Error,
    },
    /// A value is out of its range.
    #[error("config key {key}")]
    Range {
        /// Dotted key, e.g. `site.latitude_deg`.
        key: String,
        /// The value and its range.
        #[source]
        source: RangeError,
    },
    /// No latitude anywhere: the site is never guessed.
    #[error("no site latitude: give --latitude DEG or [site] latitude_deg in the configuration (allowed: {range})", range = ranges::LATITUDE_DEG)]
    NoLatitude,
    /// The method cannot be built.
    #[error("config [method]")]
    Method(#[from] MethodError),
    /// The configuration could not be rendered (a bug).
    #[error("cannot render the configuration as TOML")]
    Render(#[from] toml::ser::Error),
}

/// `[site]`: where the IMU is.
#[derive(
    Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize, DocumentedFields,
)]
#[serde(default, deny_unknown_fields)]
pub struct SiteConfig {
    /// deg, north positive, in [-89, 89]; required (flag --latitude, or here): the site is never guessed.
    pub latitude_deg: Option<f64>,
    /// m above the ellipsoid, in [-1000, 20000]; unset: the file's (offline), else 0.
    pub height_m: Option<f64>,
    /// Free text (site name, notes), written into recordings.
    pub name: String,
}

/// `[sensor]`: the IMU's specification, in the units of its data sheet (PSINS `imuerrset`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize, DocumentedFields)]
#[serde(default, deny_unknown_fields)]
pub struct SensorConfig {
    /// deg/sqrt(h), gyro angle random walk (the sigma of trad and oba, the tilt model of pkf).
    pub arw_dpsh: f64,
    /// ug/sqrt(Hz), accelerometer velocity random walk.
    pub vrw_ugpshz: f64,
    /// deg/h, 1-sigma gyro bias per axis (what no stationary alignment removes from the heading).
    pub gyro_bias_dph: f64,
    /// ug, 1-sigma accelerometer bias per axis (what no stationary alignment removes from the level).
    pub accel_bias_ug: f64,
}

impl Default for SensorConfig {
    fn default() -> Self {
        // imuerrset(0.01, 100, 0.001, 10): the navigation-grade IMU of the seed paper's set-up.
        SensorConfig {
            arw_dpsh: 0.001,
            vrw_ugpshz: 10.0,
            gyro_bias_dph: 0.01,
            accel_bias_ug: 100.0,
        }
    }
}

/// Range of every sensor figure (from a MEMS part to a strategic-grade one).
static SENSOR: [(&str, Range); 4] = [
    (
        "arw_dpsh",
        Range {
            what: "angle random walk",
            min: 0.0,
            max: 10.0,
            unit: "deg/sqrt(h)",
        },
    ),
    (
        "vrw_ugpshz",
        Range {
            what: "velocity random walk",
            min: 0.0,
            max: 10_000.0,
            unit: "ug/sqrt(Hz)",
        },
    ),
    (
        "gyro_bias_dph",
        Range {
            what: "gyro bias",
            min: 0.0,
            max: 1000.0,
            unit: "deg/h",
        },
    ),
    (
        "accel_bias_ug",
        Range {
            what: "accelerometer bias",
            min: 0.0,
            max: 100_000.0,
            unit: "ug",
        },
    ),
];

impl SensorConfig {
    /// The white noise in SI units.
    pub fn noise(&self) -> SensorNoise {
        SensorNoise {
            arw: self.arw_dpsh * DPSH,
            vrw: self.vrw_ugpshz * UGPSHZ,
        }
    }

    /// Gyro bias 1σ, rad/s, and accelerometer bias 1σ, m/s².
    pub fn biases(&self) -> (f64, f64) {
        (self.gyro_bias_dph * DPH, self.accel_bias_ug * UG)
    }

    fn values(&self) -> [f64; 4] {
        [
            self.arw_dpsh,
            self.vrw_ugpshz,
            self.gyro_bias_dph,
            self.accel_bias_ug,
        ]
    }
}

/// `[mechanisation]`: the b0 integration.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize, DocumentedFields)]
#[serde(default, deny_unknown_fields)]
pub struct MechanisationConfig {
    /// Samples per mechanisation update (1-5, coning and sculling over them).
    pub subsamples: usize,
    /// s of data before the first estimate (PSINS: 5 s), in [0, 600].
    pub start_s: f64,
}

impl Default for MechanisationConfig {
    fn default() -> Self {
        MechanisationConfig {
            subsamples: 1,
            start_s: 5.0,
        }
    }
}

static START_S: Range = Range {
    what: "start time",
    min: 0.0,
    max: 600.0,
    unit: "s",
};

/// Everything that decides an alignment's numbers, offline and streamed.
#[derive(
    Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize, DocumentedFields,
)]
#[serde(default, deny_unknown_fields)]
pub struct AlignmentConfig {
    /// Where the IMU is (--latitude overrides latitude_deg).
    pub site: SiteConfig,
    /// The IMU's specification.
    pub sensor: SensorConfig,
    /// The b0 mechanisation.
    pub mechanisation: MechanisationConfig,
    /// Alignment method (--method) and its own keys; see `sins-align methods`.
    pub method: MethodConfig,
    /// State `aligned` once every 1-sigma is within sigma_factor of what the site allows (pkf only: the method whose sigma is shown to cover its error early), after after_s seconds whatever the sigma, or once the yaw 1-sigma is below yaw_sigma_deg (0 = off).
    pub aligned: AlignedPolicy,
    /// Which IMU records are accepted and how gaps are handled; rejections are counted by reason.
    pub input: InputConfig,
    /// Whole-record physical checks (gravity magnitude and direction, attitude excursion): implausible data make every answer `fault`.
    pub plausibility: PlausibilityConfig,
}

impl AlignmentConfig {
    /// The defaults at a site (latitude deg, height m): what the simulator's scenarios, the
    /// Monte-Carlo and the tests align with.
    pub fn at(latitude_deg: f64, height_m: f64) -> AlignmentConfig {
        let mut c = AlignmentConfig::default();
        c.site.latitude_deg = Some(latitude_deg);
        c.site.height_m = Some(height_m);
        c
    }

    /// Reads the alignment sections of a TOML file, skipping [`DAEMON_SECTIONS`]; keys the file
    /// does not set keep their defaults, unknown keys are errors.
    pub fn from_file(path: &Path) -> Result<AlignmentConfig, ConfigError> {
        AlignmentConfig::from_toml(&read(path)?).map_err(|source| ConfigError::Parse {
            path: path.to_owned(),
            source,
        })
    }

    /// The alignment sections of a TOML text, as [`Self::from_file`] reads a file's.
    pub fn from_toml(text: &str) -> Result<AlignmentConfig, toml::de::Error> {
        let mut table: toml::Table = toml::from_str(text)?;
        for section in DAEMON_SECTIONS {
            table.remove(section);
        }
        toml::Value::Table(table).try_into()
    }

    /// The site's latitude, deg: the value given, else [`ConfigError::NoLatitude`].
    pub fn latitude_deg(&self) -> Result<f64, ConfigError> {
        self.site.latitude_deg.ok_or(ConfigError::NoLatitude)
    }

    /// The site, checked against its ranges.
    pub fn earth(&self) -> Result<Earth, ConfigError> {
        let latitude = check(
            "site.latitude_deg",
            &ranges::LATITUDE_DEG,
            self.latitude_deg()?,
        )?;
        let height = check(
            "site.height_m",
            &ranges::HEIGHT_M,
            self.site.height_m.unwrap_or(0.0),
        )?;
        Ok(Earth::new(latitude.to_radians(), height))
    }

    /// What every method needs, checked.
    pub fn context(&self) -> Result<Context, ConfigError> {
        for ((key, range), value) in SENSOR.iter().zip(self.sensor.values()) {
            check(&format!("sensor.{key}"), range, value)?;
        }
        let start_s = check(
            "mechanisation.start_s",
            &START_S,
            self.mechanisation.start_s,
        )?;
        Ok(Context {
            earth: self.earth()?,
            noise: self.sensor.noise(),
            biases: {
                let (gyro, accel) = self.sensor.biases();
                SensorBiases { gyro, accel }
            },
            subsamples: self.mechanisation.subsamples,
            start_s,
        })
    }

    /// The `[aligned]` policy at the configured site and sensor, for the configured method.
    pub fn aligned_rule(&self) -> Result<AlignedRule, ConfigError> {
        Ok(self.aligned.at(&self.context()?, &self.method))
    }

    /// Checks every value, then builds the method's stages, with the plausibility monitor.
    pub fn build(&self) -> Result<Stages, ConfigError> {
        self.validate()?;
        let ctx = self.context()?;
        let mut stages = self.method.build(&ctx)?;
        stages.plausibility = Some(Monitor::new(&self.plausibility, &ctx.earth));
        Ok(stages)
    }

    /// Checks every range (the site's latitude included).
    pub fn validate(&self) -> Result<(), ConfigError> {
        let ctx = self.context()?;
        self.input
            .validate()
            .map_err(|(key, source)| ConfigError::Range {
                key: format!("input.{key}"),
                source,
            })?;
        check("aligned.after_s", &ranges::TIME_S, self.aligned.after_s)?;
        self.plausibility
            .validate()
            .map_err(|source| ConfigError::Range {
                key: format!("plausibility ({})", source.what),
                source,
            })?;
        check(
            "aligned.yaw_sigma_deg",
            &YAW_SIGMA_DEG,
            self.aligned.yaw_sigma_deg,
        )?;
        check(
            "aligned.sigma_factor",
            &SIGMA_FACTOR,
            self.aligned.sigma_factor,
        )?;
        self.method.build(&ctx)?;
        Ok(())
    }

    /// The documentation of `key` in `section` (`None`: not an alignment key).
    pub fn key_doc(&self, section: &str, key: &str) -> Option<&'static str> {
        match section {
            "" => AlignmentConfig::get_field_docs(key).ok(),
            "site" => SiteConfig::get_field_docs(key).ok(),
            "sensor" => SensorConfig::get_field_docs(key).ok(),
            "mechanisation" => MechanisationConfig::get_field_docs(key).ok(),
            "method" if key == "name" => {
                Some("trad | rls | akf | oba | pkf (see `sins-align methods`); the keys below are that method's")
            }
            "method" => self.method.key_doc(key),
            "method.sway" => crate::identification::SwayBand::get_field_docs(key).ok(),
            "aligned" => AlignedPolicy::get_field_docs(key).ok(),
            "input" => InputConfig::get_field_docs(key).ok(),
            "plausibility" => PlausibilityConfig::get_field_docs(key).ok(),
            _ => None,
        }
    }
}

static YAW_SIGMA_DEG: Range = Range {
    what: "yaw sigma threshold",
    min: 0.0,
    max: 180.0,
    unit: "deg",
};

/// The σ rule's factor: 0 (off), or at least 1 (no honest σ falls below what the site allows).
static SIGMA_FACTOR: Range = Range {
    what: "sigma factor",
    min: 0.0,
    max: 1000.0,
    unit: "x the site's 1-sigma",
};

fn check(key: &str, range: &Range, value: f64) -> Result<f64, ConfigError> {
    range.check(value).map_err(|source| ConfigError::Range {
        key: key.to_owned(),
        source,
    })
}

/// The text of a configuration file.
pub fn read(path: &Path) -> Result<String, ConfigError> {
    std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
        path: path.to_owned(),
        source,
    })
}

/// `table` as TOML with every key preceded by its documentation as comment lines:
/// `doc(section, key)` gives it (section `""` for the top-level keys, `a.b` for nested tables).
/// Unset optional keys are shown commented out, after their documentation, when `unset` lists them
/// as `(section, key, example)`.
pub fn commented_toml(
    header: &str,
    table: &toml::Table,
    doc: &dyn Fn(&str, &str) -> Option<&'static str>,
    unset: &[(&str, &str, &str)],
) -> Result<String, toml::ser::Error> {
    fn comment(out: &mut String, text: &str) {
        for line in text.lines() {
            out.push_str(&format!("# {}\n", line.trim()).replace("# \n", "#\n"));
        }
    }
    let plain = toml::to_string(table)?;
    let mut out = String::from(header);
    let mut section = String::new();
    let flush_unset = |out: &mut String, section: &str| {
        for (s, key, example) in unset {
            if *s == section {
                comment(out, doc(s, key).unwrap_or(""));
                out.push_str(&format!("# {key} = {example}\n"));
            }
        }
    };
    let mut flushed = false;
    for line in plain.lines() {
        if line.is_empty() && !flushed {
            flush_unset(&mut out, &section);
            flushed = true;
        }
        if let Some(name) = line.strip_prefix('[').and_then(|l| l.strip_suffix(']')) {
            if !flushed {
                flush_unset(&mut out, &section);
            }
            flushed = false;
            section = name.to_owned();
            if !out.ends_with("\n\n") {
                out.push('\n');
            }
            let (parent, key) = name.rsplit_once('.').unwrap_or(("", name));
            if let Some(d) = doc(parent, key) {
                comment(&mut out, d);
            }
            out.push_str(line);
            out.push('\n');
            continue;
        }
        let key = line.split('=').next().unwrap_or("").trim();
        if let Some(d) = doc(&section, key).filter(|_| !key.is_empty()) {
            comment(&mut out, d);
        }
        out.push_str(line);
        out.push('\n');
    }
    if !flushed {
        flush_unset(&mut out, &section);
    }
    Ok(out)
}

/// Every `(section, key)` of `table`, nested tables included (section `a.b`).
pub fn keys(table: &toml::Table) -> Vec<(String, String)> {
    fn walk(prefix: &str, table: &toml::Table, out: &mut Vec<(String, String)>) {
        for (key, value) in table {
            out.push((prefix.to_owned(), key.clone()));
            if let toml::Value::Table(t) = value {
                let nested = if prefix.is_empty() {
                    key.clone()
                } else {
                    format!("{prefix}.{key}")
                };
                walk(&nested, t, out);
            }
        }
    }
    let mut out = Vec::new();
    walk("", table, &mut out);
    out
}

/// Why a method spec (`--methods`) cannot be read; each names the spec and, where one is at
/// fault, its key.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SpecError {
    /// Nothing before the first `:`.
    #[error("empty method spec '{0}' (expected NAME[:KEY=VALUE]..., e.g. akf:first=half)")]
    Empty(String),
    /// No method of that name.
    #[error("method spec '{spec}'")]
    Method {
        /// The spec.
        spec: String,
        /// Why.
        #[source]
        source: MethodError,
    },
    /// An option without `=`.
    #[error("method spec '{spec}': option '{option}' is not KEY=VALUE")]
    Option {
        /// The spec.
        spec: String,
        /// The option.
        option: String,
    },
    /// A key given twice, or `name`, which is the part before the first `:`.
    #[error("method spec '{spec}': key '{key}' {why}")]
    Key {
        /// The spec.
        spec: String,
        /// The key.
        key: String,
        /// What is wrong with it.
        why: &'static str,
    },
    /// The method's configuration does not take this key or this value.
    #[error("method spec '{spec}': {key} = {value}: {message}")]
    Value {
        /// The spec.
        spec: String,
        /// The key (dotted for nested tables, e.g. `sway.min_period_s`).
        key: String,
        /// The value as given.
        value: String,
        /// What the method's `[method]` table says about it.
        message: String,
    },
}

impl MethodConfig {
    /// A method and options of its `[method]` section, as `compare --methods` takes it:
    /// `NAME[:KEY=VALUE]...`, e.g. `akf:law=innovation:first=half`. Each VALUE is read as a TOML
    /// value (`600`, `0.5`, `true`, `"half"`) and, when it is none, as a string (`half`); dotted
    /// keys reach nested tables (`pkf:sway.min_period_s=4`). Keys not given keep the defaults.
    pub fn from_spec(spec: &str) -> Result<MethodConfig, SpecError> {
        MethodConfig::from_spec_over(spec, |m| m)
    }

    /// As [`Self::from_spec`], the options applied over `defaults` of the named method's defaults
    /// (e.g. `|m| m.with_tn(run_length)`), so that a key the spec gives wins over both.
    pub fn from_spec_over(
        spec: &str,
        defaults: impl FnOnce(MethodConfig) -> MethodConfig,
    ) -> Result<MethodConfig, SpecError> {
        let mut parts = spec.trim().split(':');
        let name = parts.next().unwrap_or_default().trim();
        if name.is_empty() {
            return Err(SpecError::Empty(spec.to_owned()));
        }
        let base = defaults(
            MethodConfig::by_name(name).map_err(|source| SpecError::Method {
                spec: spec.to_owned(),
                source,
            })?,
        );
        let mut table = toml::Table::try_from(base).map_err(|e| SpecError::Value {
            spec: spec.to_owned(),
            key: "name".into(),
            value: name.into(),
            message: e.to_string(),
        })?;
        let mut given: Vec<&str> = Vec::new();
        let mut config = base;
        for option in parts {
            let (key, value) = option.split_once('=').ok_or_else(|| SpecError::Option {
                spec: spec.to_owned(),
                option: option.to_owned(),
            })?;
            let (key, value) = (key.trim(), value.trim());
            let why = if key == "name" {
                Some("is the part before the first ':'")
            } else if given.contains(&key) {
                Some("is given twice")
            } else {
                None
            };
            if let Some(why) = why {
                return Err(SpecError::Key {
                    spec: spec.to_owned(),
                    key: key.to_owned(),
                    why,
                });
            }
            given.push(key);
            let bad = |message: String| SpecError::Value {
                spec: spec.to_owned(),
                key: key.to_owned(),
                value: value.to_owned(),
                message,
            };
            insert_dotted(&mut table, key, spec_value(value)).map_err(bad)?;
            // Checked option by option, so that the error names the key at fault.
            config = toml::Value::Table(table.clone())
                .try_into()
                .map_err(|e: toml::de::Error| bad(e.message().to_owned()))?;
        }
        Ok(config)
    }
}

/// A spec's VALUE: a TOML value if it is one, else the text as a string.
fn spec_value(text: &str) -> toml::Value {
    toml::from_str::<toml::Table>(&format!("v = {text}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(text.to_owned()))
}

/// Sets `key` in `table`; a dotted key sets it in the nested table, created when absent (e.g. an
/// unset optional band).
fn insert_dotted(table: &mut toml::Table, key: &str, value: toml::Value) -> Result<(), String> {
    match key.split_once('.') {
        None => {
            table.insert(key.to_owned(), value);
            Ok(())
        }
        Some((head, rest)) => match table
            .entry(head)
            .or_insert_with(|| toml::Value::Table(toml::Table::new()))
        {
            toml::Value::Table(inner) => insert_dotted(inner, rest, value),
            _ => Err(format!("'{head}' is not a table of this method")),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::methods::METHODS;

    fn with_latitude() -> AlignmentConfig {
        let mut c = AlignmentConfig::default();
        c.site.latitude_deg = Some(34.0);
        c
    }

    #[test]
    fn every_key_of_every_method_is_documented() {
        for name in METHODS {
            let mut c = with_latitude();
            c.method = MethodConfig::by_name(name).unwrap();
            c.input.rate_hz = Some(200.0);
            let table = toml::Table::try_from(&c).unwrap();
            for (section, key) in keys(&table) {
                assert!(
                    c.key_doc(&section, &key).is_some(),
                    "{name}: [{section}] {key} has no documentation"
                );
            }
        }
    }

    #[test]
    fn the_site_is_never_guessed() {
        let c = AlignmentConfig::default();
        match c.build() {
            Err(e @ ConfigError::NoLatitude) => {
                assert!(e.to_string().contains("--latitude"), "{e}")
            }
            Err(e) => panic!("{e}"),
            Ok(_) => panic!("built without a latitude"),
        }
        assert!(with_latitude().build().is_ok());
    }

    /// The error with its causes, as the tools print it.
    fn chain(e: ConfigError) -> String {
        let mut text = e.to_string();
        let mut source = std::error::Error::source(&e);
        while let Some(cause) = source {
            text.push_str(&format!(": {cause}"));
            source = cause.source();
        }
        text
    }

    #[test]
    fn out_of_range_values_name_their_key_and_range() {
        let mut c = with_latitude();
        c.site.latitude_deg = Some(95.0);
        let e = chain(c.validate().unwrap_err());
        assert!(
            e.contains("site.latitude_deg") && e.contains("[-89, 89] deg"),
            "{e}"
        );
        let mut c = with_latitude();
        c.site.height_m = Some(f64::NAN);
        assert!(c
            .validate()
            .unwrap_err()
            .to_string()
            .contains("site.height_m"));
        let mut c = with_latitude();
        c.input.rate_hz = Some(10.0);
        assert!(c
            .validate()
            .unwrap_err()
            .to_string()
            .contains("input.rate_hz"));
        let mut c = with_latitude();
        c.sensor.arw_dpsh = -1.0;
        assert!(c
            .validate()
            .unwrap_err()
            .to_string()
            .contains("sensor.arw_dpsh"));
        let mut c = with_latitude();
        c.mechanisation.subsamples = 9;
        assert!(c.validate().is_err());
    }

    #[test]
    fn method_sections_are_typed_by_name_and_unknown_keys_are_errors() {
        let c: AlignmentConfig = toml::from_str(
            "[site]\nlatitude_deg = -12.5\n[method]\nname = \"akf\"\ntn = 300.0\nfirst = \"initial\"\n",
        )
        .unwrap();
        match c.method {
            MethodConfig::Akf(a) => {
                assert_eq!(a.tn, 300.0);
                assert_eq!(a.first, crate::identification::FirstVector::Initial);
                assert_eq!(a.lambda0, crate::methods::AkfConfig::default().lambda0);
            }
            other => panic!("{other:?}"),
        }
        let c: AlignmentConfig = toml::from_str("[method]\nr = 0.02\n").unwrap();
        assert!(matches!(c.method, MethodConfig::Pkf(p) if p.r == 0.02));
        for (text, needle) in [
            (
                "[method]\nname = \"trad\"\ntn = 3.0\n",
                "unknown field `tn`",
            ),
            ("[method]\nname = \"nope\"\n", "unknown method 'nope'"),
            ("[sites]\n", "unknown field `sites`"),
            ("[site]\nlatitude = 3.0\n", "unknown field `latitude`"),
            ("[method]\nname = 3\n", "must be a string"),
        ] {
            let e = toml::from_str::<AlignmentConfig>(text)
                .unwrap_err()
                .to_string();
            assert!(e.contains(needle), "{text:?}: {e}");
        }
    }

    #[test]
    fn method_specs_set_any_key_of_the_method_over_the_defaults() {
        use crate::identification::FirstVector;
        use crate::methods::{AkfConfig, AkfLaw};
        assert_eq!(
            MethodConfig::from_spec("trad").unwrap(),
            MethodConfig::by_name("trad").unwrap()
        );
        let akf = MethodConfig::from_spec(" akf:law=innovation:first=half:ar_order=2:tn=300 ");
        let expected = AkfConfig {
            law: AkfLaw::Innovation,
            first: FirstVector::Half,
            ar_order: 2,
            tn: 300.0,
            ..AkfConfig::default()
        };
        assert_eq!(akf.unwrap(), MethodConfig::Akf(expected));
        // Quoted strings and floats are TOML values; the spec's tn wins over the caller's default.
        let rls =
            MethodConfig::from_spec_over("rls:first=\"initial\":tn=120.5", |m| m.with_tn(600.0));
        match rls.unwrap() {
            MethodConfig::Rls(r) => assert_eq!((r.first, r.tn), (FirstVector::Initial, 120.5)),
            other => panic!("{other:?}"),
        }
        match MethodConfig::from_spec_over("rls", |m| m.with_tn(900.0)).unwrap() {
            MethodConfig::Rls(r) => assert_eq!(r.tn, 900.0),
            other => panic!("{other:?}"),
        }
        // Dotted keys reach nested tables, existing or not.
        let mut table: toml::Table = toml::from_str("a = 1\n[b]\nc = 2\n").unwrap();
        insert_dotted(&mut table, "b.c", spec_value("3")).unwrap();
        insert_dotted(&mut table, "d.e", spec_value("x")).unwrap();
        assert_eq!(table.to_string(), "a = 1\n\n[b]\nc = 3\n\n[d]\ne = \"x\"\n");
        assert!(insert_dotted(&mut table, "a.b", spec_value("1")).is_err());
    }

    #[test]
    fn bad_method_specs_name_the_key_at_fault() {
        for (spec, needles) in [
            ("", &["empty method spec"][..]),
            (":first=half", &["empty method spec"]),
            ("magic:first=half", &["method spec 'magic:first=half'"]),
            ("akf:first", &["option 'first' is not KEY=VALUE"]),
            ("akf:", &["option '' is not KEY=VALUE"]),
            (
                "akf:first=half:first=initial",
                &["key 'first' is given twice"],
            ),
            ("akf:name=rls", &["key 'name' is the part before"]),
            ("trad:tn=300", &["tn = 300", "unknown field `tn`"]),
            (
                "akf:first=middle",
                &["first = middle", "unknown variant `middle`"],
            ),
            ("akf:law=joint:ar_order=two", &["ar_order = two"]),
            ("akf:tn=300:lambda0=yes", &["lambda0 = yes"]),
            ("rls:first.x=1", &["first.x = 1", "'first' is not a table"]),
        ] {
            let e = MethodConfig::from_spec(spec).unwrap_err();
            let text = format!(
                "{e} {}",
                std::error::Error::source(&e).map_or(String::new(), |s| s.to_string())
            );
            for needle in needles {
                assert!(text.contains(needle), "{spec:?}: {text}");
            }
        }
    }

    #[test]
    fn the_commented_file_parses_back() {
        for name in METHODS {
            let mut c = with_latitude();
            c.method = MethodConfig::by_name(name).unwrap();
            let table = toml::Table::try_from(&c).unwrap();
            let text = commented_toml(
                "# test\n",
                &table,
                &|s, k| c.key_doc(s, k),
                &[("input", "rate_hz", "200.0")],
            )
            .unwrap();
            assert!(text.contains("# IMU sample rate, Hz (50-2000); unset: learned from the stream (the first record's interval,\n# then the mean of the first 1024; logged).\n# rate_hz = 200.0\n"), "{text}");
            let back: AlignmentConfig = toml::from_str(&text).unwrap();
            assert_eq!(back, c, "{text}");
        }
    }
}
