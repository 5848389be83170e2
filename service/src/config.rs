//! alignd's one typed configuration: every parameter, its default and its unit.
//!
//! `alignd print-config` prints [`Config::default`] as TOML with comments; `alignd run --config
//! FILE` reads such a file (unknown keys are errors, missing keys take their defaults) and the
//! command-line flags override it. The defaults run the reference scenario: L = 34°, 200 Hz.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Deserializer, Serialize, Serializer};
use sins_align::lifecycle::AlignedPolicy;
use sins_align::methods::Stages;
use sins_align::{build, MethodOptions};
use sins_align_client::DEFAULT_PREFIX;

/// Why a configuration cannot be used; each variant names the file or the field.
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
    /// The file is not valid TOML for [`Config`] (the message gives line and column).
    #[error("config file {path}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// What is wrong and where.
        #[source]
        source: toml::de::Error,
    },
    /// A value is out of range.
    #[error("config field {field}: {message}")]
    Invalid {
        /// Dotted path of the field, e.g. `validation.sample_interval_s`.
        field: &'static str,
        /// What is wrong.
        message: String,
    },
    /// The method cannot be built from `[method]` and `[site]`.
    #[error("config [method]")]
    Method(#[from] sins_align::methods::MethodError),
    /// The default configuration could not be rendered (a bug).
    #[error("cannot render the configuration as TOML")]
    Render(#[from] toml::ser::Error),
}

/// The whole configuration of `alignd`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Config {
    /// iceoryx2 services.
    pub service: ServiceConfig,
    /// Where the IMU is.
    pub site: SiteConfig,
    /// Alignment method and its options.
    pub method: MethodConfig,
    /// When the alignment counts as done.
    pub aligned: AlignedPolicy,
    /// Input validation and gap handling.
    pub validation: ValidationConfig,
    /// Threads and queues.
    pub pipeline: PipelineConfig,
    /// The `P/status` publication.
    pub status: StatusConfig,
    /// Recording of the output.
    pub record: RecordConfig,
}

/// `[service]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ServiceConfig {
    /// Service prefix P: subscribes to `P/imu`, publishes `P/attitude` and `P/status`, listens
    /// on `P/control`.
    pub prefix: String,
}

/// `[site]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SiteConfig {
    /// Latitude, deg (north positive).
    pub latitude_deg: f64,
    /// Height, m.
    pub height_m: f64,
    /// Free text, written into attitude recordings.
    pub name: String,
}

/// `[method]`: the method name plus every field of [`MethodOptions`] except `latitude` and
/// `height`, which come from `[site]`. Fields the library adds later are accepted automatically
/// with their library defaults; unknown keys are rejected.
#[derive(Debug, Clone, PartialEq)]
pub struct MethodConfig {
    /// Method name (see `sins-align methods`).
    pub name: String,
    /// The options; `latitude` and `height` are ignored here ([`Config::method_options`] sets
    /// them from `[site]`).
    pub options: MethodOptions,
}

/// `[validation]`: which IMU samples are accepted, and how gaps are handled.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ValidationConfig {
    /// Gyro range, deg/s per axis; increments are checked against range × the sample's dt.
    pub gyro_range_dps: f64,
    /// Accelerometer range, m/s² per axis; increments against range × dt.
    pub accel_range_mps2: f64,
    /// Expected sample interval, s (200 Hz: 0.005).
    pub sample_interval_s: f64,
    /// Accepted deviation of a sample's `dt_ns` from the expected interval, as a fraction of it.
    pub interval_tolerance: f64,
    /// Gaps of up to this many missing samples are bridged (counted in `gaps` and
    /// `missing_samples`); a longer one restarts the alignment (one `fault` answer, then
    /// `initialising`).
    pub max_bridged_samples: u64,
}

/// `[pipeline]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PipelineConfig {
    /// Capacity of each bounded queue between two stages, messages. A full queue blocks the
    /// stage before it (backpressure); nothing is dropped.
    pub queue_capacity: usize,
    /// Run the three per-axis identifications on three worker threads (bit-identical results).
    pub parallel_axes: bool,
    /// Spin on `P/imu` instead of sleeping until notified (`--busy-poll`): lowest latency, one
    /// core at 100 %.
    pub busy_poll: bool,
}

/// `[status]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StatusConfig {
    /// Interval between two `P/status` publications, s.
    pub interval_s: f64,
}

/// `[record]`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RecordConfig {
    /// Write every published attitude sample to this recording (`sins_align::io::recording`);
    /// unset: no recording.
    pub attitude: Option<PathBuf>,
}

impl Default for ServiceConfig {
    fn default() -> Self {
        ServiceConfig {
            prefix: DEFAULT_PREFIX.to_owned(),
        }
    }
}

impl Default for SiteConfig {
    fn default() -> Self {
        let options = MethodOptions::default();
        SiteConfig {
            latitude_deg: 34.0,
            height_m: options.height,
            name: String::new(),
        }
    }
}

impl Default for MethodConfig {
    fn default() -> Self {
        MethodConfig {
            name: sins_align::DEFAULT_METHOD.to_owned(),
            options: MethodOptions::default(),
        }
    }
}

impl Default for ValidationConfig {
    fn default() -> Self {
        ValidationConfig {
            gyro_range_dps: 400.0,
            accel_range_mps2: 200.0,
            sample_interval_s: 0.005,
            interval_tolerance: 0.1,
            max_bridged_samples: 20,
        }
    }
}

impl Default for PipelineConfig {
    fn default() -> Self {
        PipelineConfig {
            queue_capacity: 1024,
            parallel_axes: false,
            busy_poll: false,
        }
    }
}

impl Default for StatusConfig {
    fn default() -> Self {
        StatusConfig { interval_s: 1.0 }
    }
}

/// `[method]` keys that belong to `[site]`.
const SITE_KEYS: [&str; 2] = ["latitude", "height"];

impl MethodConfig {
    /// The defaults of [`MethodOptions`] as a TOML table, without the site keys.
    fn default_option_table() -> Result<toml::Table, String> {
        let mut table = toml::Table::try_from(MethodOptions::default())
            .map_err(|e| format!("cannot render MethodOptions: {e}"))?;
        for key in SITE_KEYS {
            table.remove(key);
        }
        Ok(table)
    }

    fn to_table(&self) -> Result<toml::Table, String> {
        let mut table = toml::Table::try_from(self.options)
            .map_err(|e| format!("cannot render MethodOptions: {e}"))?;
        for key in SITE_KEYS {
            table.remove(key);
        }
        let mut out = toml::Table::new();
        out.insert("name".into(), toml::Value::String(self.name.clone()));
        out.extend(table);
        Ok(out)
    }

    fn from_table(mut table: toml::Table) -> Result<Self, String> {
        let name = match table.remove("name") {
            None => sins_align::DEFAULT_METHOD.to_owned(),
            Some(toml::Value::String(name)) => name,
            Some(other) => return Err(format!("method.name must be a string, found {other}")),
        };
        for key in SITE_KEYS {
            if table.contains_key(key) {
                return Err(format!(
                    "method.{key} is not a method option: set [site] latitude_deg (deg) / height_m (m)"
                ));
            }
        }
        let mut merged = Self::default_option_table()?;
        merge_known(&mut merged, table, "method")?;
        let options = merged
            .try_into::<MethodOptions>()
            .map_err(|e| format!("[method]: {e}"))?;
        Ok(MethodConfig { name, options })
    }
}

/// Overwrites `base` with `over`, recursing into tables; every key of `over` must exist in
/// `base` (whose keys are the library's fields), so unknown keys are reported by their path.
fn merge_known(base: &mut toml::Table, over: toml::Table, path: &str) -> Result<(), String> {
    for (key, value) in over {
        let full = format!("{path}.{key}");
        match (base.get_mut(&key), value) {
            (None, _) => {
                let known: Vec<&str> = base.keys().map(String::as_str).collect();
                return Err(format!(
                    "unknown field `{full}`, expected one of: {}",
                    known.join(", ")
                ));
            }
            (Some(toml::Value::Table(base_table)), toml::Value::Table(over_table)) => {
                merge_known(base_table, over_table, &full)?;
            }
            (Some(slot), value) => *slot = value,
        }
    }
    Ok(())
}

impl Serialize for MethodConfig {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        self.to_table()
            .map_err(serde::ser::Error::custom)?
            .serialize(serializer)
    }
}

impl<'de> Deserialize<'de> for MethodConfig {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let table = toml::Table::deserialize(deserializer)?;
        MethodConfig::from_table(table).map_err(serde::de::Error::custom)
    }
}

impl Config {
    /// Reads a TOML file; keys it does not set keep their defaults.
    pub fn from_file(path: &Path) -> Result<Config, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            path: path.to_owned(),
            source,
        })?;
        toml::from_str(&text).map_err(|source| ConfigError::Parse {
            path: path.to_owned(),
            source,
        })
    }

    /// The method options with the site's latitude (rad) and height (m).
    pub fn method_options(&self) -> MethodOptions {
        MethodOptions {
            latitude: self.site.latitude_deg.to_radians(),
            height: self.site.height_m,
            ..self.method.options
        }
    }

    /// Builds the method once: checks `[method]` and `[site]`, and gives the stages.
    pub fn build_method(&self) -> Result<Stages, ConfigError> {
        Ok(build(&self.method.name, &self.method_options())?)
    }

    /// Checks every range that the types do not.
    pub fn validate(&self) -> Result<(), ConfigError> {
        fn check(ok: bool, field: &'static str, message: String) -> Result<(), ConfigError> {
            if ok {
                Ok(())
            } else {
                Err(ConfigError::Invalid { field, message })
            }
        }
        let v = &self.validation;
        check(
            self.site.latitude_deg.is_finite() && self.site.height_m.is_finite(),
            "site",
            format!(
                "latitude_deg = {} and height_m = {} must be finite",
                self.site.latitude_deg, self.site.height_m
            ),
        )?;
        check(
            v.gyro_range_dps > 0.0 && v.gyro_range_dps.is_finite(),
            "validation.gyro_range_dps",
            format!("must be positive and finite, got {}", v.gyro_range_dps),
        )?;
        check(
            v.accel_range_mps2 > 0.0 && v.accel_range_mps2.is_finite(),
            "validation.accel_range_mps2",
            format!("must be positive and finite, got {}", v.accel_range_mps2),
        )?;
        check(
            v.sample_interval_s > 0.0 && v.sample_interval_s < 1e6,
            "validation.sample_interval_s",
            format!("must be in (0, 1e6) s, got {}", v.sample_interval_s),
        )?;
        check(
            (0.0..1.0).contains(&v.interval_tolerance),
            "validation.interval_tolerance",
            format!("must be in [0, 1), got {}", v.interval_tolerance),
        )?;
        check(
            self.pipeline.queue_capacity >= 1,
            "pipeline.queue_capacity",
            "must be at least 1".into(),
        )?;
        check(
            self.status.interval_s > 0.0 && self.status.interval_s <= 3600.0,
            "status.interval_s",
            format!("must be in (0, 3600] s, got {}", self.status.interval_s),
        )?;
        check(
            self.aligned.after_s >= 0.0 && self.aligned.yaw_sigma_deg >= 0.0,
            "aligned",
            format!(
                "after_s = {} and yaw_sigma_deg = {} must not be negative",
                self.aligned.after_s, self.aligned.yaw_sigma_deg
            ),
        )?;
        self.build_method().map(drop)
    }

    /// The configuration as commented TOML (what `alignd print-config` prints).
    pub fn to_commented_toml(&self) -> Result<String, ConfigError> {
        let plain = toml::to_string(self)?;
        let mut out = String::from(
            "# alignd configuration (alignd run --config FILE). Every key is optional; a missing\n\
             # key keeps the default shown here. Flags of `alignd run` override the file.\n",
        );
        let mut section = String::new();
        for line in plain.lines() {
            if let Some(name) = line.strip_prefix('[').and_then(|l| l.strip_suffix(']')) {
                section = name.to_owned();
                if !out.ends_with("\n\n") {
                    out.push('\n');
                }
                if let Some(doc) = SECTION_DOCS.iter().find(|(s, _)| *s == name) {
                    out.push_str(&format!("# {}\n", doc.1));
                }
                out.push_str(line);
                out.push('\n');
                if name == "record" && self.record.attitude.is_none() {
                    out.push_str(
                        "# attitude = \"attitude.bin\"  # record every published attitude sample (--record-attitude)\n",
                    );
                }
                continue;
            }
            let key = line.split('=').next().unwrap_or("").trim();
            let path = format!("{section}.{key}");
            match KEY_DOCS.iter().find(|(k, _)| *k == path) {
                Some((_, doc)) if !key.is_empty() => {
                    out.push_str(&format!("{line}  # {doc}\n"));
                }
                _ => {
                    out.push_str(line);
                    out.push('\n');
                }
            }
        }
        Ok(out)
    }
}

const SECTION_DOCS: &[(&str, &str)] = &[
    ("service", "iceoryx2 services P/imu (in), P/attitude, P/status (out), P/control (restart)."),
    ("site", "Where the IMU is (--latitude overrides latitude_deg)."),
    ("method", "Alignment method (--method) and its options (sins_align::MethodOptions, SI units)."),
    ("method.noise", "Sensor white noise: arw in rad/sqrt(s), vrw in m/s/sqrt(s)."),
    ("aligned", "State `aligned` after after_s seconds of alignment, or once the yaw 1-sigma is below yaw_sigma_deg (0 = off)."),
    ("validation", "IMU input checks; rejected samples are counted by reason in P/status."),
    ("pipeline", "Threads and bounded queues (--parallel-axes)."),
    ("status", "P/status publication."),
    ("record", "Output recording."),
];

const KEY_DOCS: &[(&str, &str)] = &[
    ("service.prefix", "service prefix P (--service-prefix)"),
    ("site.latitude_deg", "deg, north positive"),
    ("site.height_m", "m"),
    ("site.name", "free text, written into recordings"),
    ("method.name", "see `sins-align methods`"),
    (
        "method.subsamples",
        "samples per mechanisation update (1-5)",
    ),
    ("method.start_s", "s of data before the first estimate"),
    (
        "method.tn",
        "s, normalising time of the identification models",
    ),
    ("method.domain", "velocity | position (trad, oba)"),
    ("method.akf_first", "initial | half | current (akf)"),
    ("method.pkf_r", "m^2 (pkf)"),
    ("method.pkf_interval_s", "s (pkf)"),
    ("aligned.after_s", "s"),
    ("aligned.yaw_sigma_deg", "deg, 0 disables"),
    (
        "validation.gyro_range_dps",
        "deg/s per axis (increments: x dt)",
    ),
    (
        "validation.accel_range_mps2",
        "m/s^2 per axis (increments: x dt)",
    ),
    (
        "validation.sample_interval_s",
        "s, expected dt of every sample",
    ),
    (
        "validation.interval_tolerance",
        "fraction of sample_interval_s",
    ),
    (
        "validation.max_bridged_samples",
        "longer gaps restart the alignment",
    ),
    (
        "pipeline.queue_capacity",
        "messages per queue; a full queue blocks upstream",
    ),
    (
        "pipeline.parallel_axes",
        "3 worker threads for the per-axis identification",
    ),
    (
        "pipeline.busy_poll",
        "spin on P/imu instead of sleeping: lowest latency, one core at 100 %",
    ),
    ("status.interval_s", "s"),
];

#[cfg(test)]
mod tests {
    use super::*;

    /// The error with its causes, as the binary prints it.
    fn chain(e: ConfigError) -> String {
        format!("{:#}", anyhow::Error::from(e))
    }

    #[test]
    fn the_default_runs_the_reference_scenario_and_validates() {
        let config = Config::default();
        config.validate().unwrap();
        assert_eq!(config.site.latitude_deg, 34.0);
        assert_eq!(config.validation.sample_interval_s, 0.005);
        assert_eq!(config.method.name, sins_align::DEFAULT_METHOD);
        assert_eq!(config.aligned, AlignedPolicy::default());
        assert_eq!(config.method_options().latitude, 34f64.to_radians());
        assert_eq!(config.status.interval_s, 1.0);
    }

    #[test]
    fn print_config_parses_back_to_the_default_and_names_every_key() {
        let text = Config::default().to_commented_toml().unwrap();
        let back: Config = toml::from_str(&text).unwrap();
        assert_eq!(back, Config::default());
        for key in [
            "prefix",
            "latitude_deg",
            "tn",
            "start_s",
            "after_s",
            "queue_capacity",
            "busy_poll",
        ] {
            assert!(
                text.contains(&format!("\n{key} = ")),
                "{key} missing in:\n{text}"
            );
        }
        assert!(text.contains("# attitude = "));
        // Every library option is printed, whatever fields MethodOptions has.
        let options = MethodConfig::default_option_table().unwrap();
        let method: toml::Table = back.method.to_table().unwrap();
        for key in options.keys() {
            assert!(method.contains_key(key), "method.{key} not printed");
        }
    }

    #[test]
    fn partial_files_keep_defaults_and_unknown_keys_are_errors() {
        let config: Config = toml::from_str(
            "[site]\nlatitude_deg = -12.5\n[method]\nname = \"trad\"\ntn = 300.0\n\
             [method.noise]\narw = 1e-6\n[record]\nattitude = \"a.bin\"\n",
        )
        .unwrap();
        assert_eq!(config.site.latitude_deg, -12.5);
        assert_eq!(config.method.name, "trad");
        assert_eq!(config.method.options.tn, 300.0);
        assert_eq!(config.method.options.noise.arw, 1e-6);
        assert_eq!(
            config.method.options.noise.vrw,
            MethodOptions::default().noise.vrw
        );
        assert_eq!(config.record.attitude, Some(PathBuf::from("a.bin")));
        assert_eq!(config.validation, ValidationConfig::default());

        for (text, needle) in [
            ("[site]\nlatitude = 34.0\n", "unknown field `latitude`"),
            ("[sites]\n", "unknown field `sites`"),
            ("[method]\ntnn = 3.0\n", "unknown field `method.tnn`"),
            (
                "[method.noise]\nbias = 3.0\n",
                "unknown field `method.noise.bias`",
            ),
            ("[method]\nlatitude = 0.5\n", "set [site] latitude_deg"),
            ("[method]\ntn = \"long\"\n", "tn"),
            (
                "[validation]\nsample_interval_s = \"5ms\"\n",
                "sample_interval_s",
            ),
        ] {
            let err = toml::from_str::<Config>(text).unwrap_err().to_string();
            assert!(err.contains(needle), "{text:?}: {err}");
        }
    }

    #[test]
    fn out_of_range_values_name_their_field() {
        let mut config = Config::default();
        config.validation.sample_interval_s = 0.0;
        let err = chain(config.validate().unwrap_err());
        assert!(err.contains("validation.sample_interval_s"), "{err}");

        let mut config = Config::default();
        config.method.name = "nope".into();
        let err = chain(config.validate().unwrap_err());
        assert!(err.contains("unknown method 'nope'"), "{err}");

        let mut config = Config::default();
        config.site.latitude_deg = 90.0;
        assert!(config.validate().is_err());

        let mut config = Config::default();
        config.pipeline.queue_capacity = 0;
        let err = chain(config.validate().unwrap_err());
        assert!(err.contains("pipeline.queue_capacity"), "{err}");
    }

    #[test]
    fn a_missing_file_names_the_path() {
        let err = chain(Config::from_file(Path::new("/nonexistent/alignd.toml")).unwrap_err());
        assert!(
            err.contains("/nonexistent/alignd.toml: No such file"),
            "{err}"
        );
    }
}
