//! alignd's one typed configuration: the alignment's sections ([`AlignmentConfig`]: `[site]`,
//! `[sensor]`, `[mechanisation]`, `[method]`, `[aligned]`, `[input]`, shared with the offline
//! `sins-align align --config`) plus the daemon's own (`[service]`, `[pipeline]`, `[status]`,
//! `[record]`).
//!
//! `alignd print-config` prints the defaults as TOML, every key followed by the doc comment of its
//! field; `alignd run --config FILE` reads such a file (unknown keys are errors, missing keys take
//! their defaults) and the command-line flags override it. There is no default site: alignd
//! refuses to start without a latitude.

use std::path::{Path, PathBuf};

use documented::DocumentedFields;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use sins_align::config::{commented_toml, ConfigError, DAEMON_SECTIONS};
use sins_align::methods::Stages;
use sins_align::ranges::Range;
use sins_align::AlignmentConfig;
use sins_align_client::DEFAULT_PREFIX;

/// The whole configuration of `alignd`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Config {
    /// The alignment: site, sensor, mechanisation, method, aligned policy, input policy.
    pub alignment: AlignmentConfig,
    /// The daemon's own sections.
    pub daemon: DaemonConfig,
}

/// The sections only the daemon has.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize, DocumentedFields)]
#[serde(default, deny_unknown_fields)]
pub struct DaemonConfig {
    /// iceoryx2 services P/imu (in), P/attitude, P/status (out), P/control (restart).
    pub service: ServiceConfig,
    /// Threads and bounded queues (--parallel-axes).
    pub pipeline: PipelineConfig,
    /// P/status publication.
    pub status: StatusConfig,
    /// Output recording.
    pub record: RecordConfig,
}

/// `[service]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, DocumentedFields)]
#[serde(default, deny_unknown_fields)]
pub struct ServiceConfig {
    /// Service prefix P (--service-prefix): subscribes to P/imu, publishes P/attitude and P/status, listens on P/control.
    pub prefix: String,
}

/// `[pipeline]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, DocumentedFields)]
#[serde(default, deny_unknown_fields)]
pub struct PipelineConfig {
    /// Most messages in one batch (--parallel-axes); the rest waits in P/imu for the next batch, nothing is dropped inside alignd.
    pub queue_capacity: usize,
    /// Run to completion per batch (--parallel-axes): P/attitude notified once per batch, the axes of a backlog on two worker threads when that pays, a paced stream inline (bit-identical results).
    pub parallel_axes: bool,
    /// Spin on P/imu instead of sleeping until notified (--busy-poll): lowest latency, one core at 100 %.
    pub busy_poll: bool,
}

/// `[status]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, DocumentedFields)]
#[serde(default, deny_unknown_fields)]
pub struct StatusConfig {
    /// s between two P/status publications, in (0, 3600].
    pub interval_s: f64,
}

/// `[record]`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize, DocumentedFields)]
#[serde(default, deny_unknown_fields)]
pub struct RecordConfig {
    /// Record every published attitude sample into this file (--record-attitude); unset: no recording.
    pub attitude: Option<PathBuf>,
}

impl Default for ServiceConfig {
    fn default() -> Self {
        ServiceConfig {
            prefix: DEFAULT_PREFIX.to_owned(),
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

static STATUS_INTERVAL_S: Range = Range {
    what: "status interval",
    min: 0.001,
    max: 3600.0,
    unit: "s",
};

static QUEUE_CAPACITY: Range = Range {
    what: "queue capacity",
    min: 1.0,
    max: 1_048_576.0,
    unit: "messages",
};

impl Serialize for Config {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        use serde::ser::Error;
        let mut table = toml::Table::try_from(&self.alignment).map_err(S::Error::custom)?;
        table.extend(toml::Table::try_from(&self.daemon).map_err(S::Error::custom)?);
        table.serialize(serializer)
    }
}

impl<'de> Deserialize<'de> for Config {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        let mut table = toml::Table::deserialize(deserializer)?;
        let mut daemon = toml::Table::new();
        for section in DAEMON_SECTIONS {
            if let Some(value) = table.remove(section) {
                daemon.insert(section.to_owned(), value);
            }
        }
        let message = |e: toml::de::Error| D::Error::custom(e.message().to_owned());
        Ok(Config {
            alignment: toml::Value::Table(table).try_into().map_err(message)?,
            daemon: toml::Value::Table(daemon).try_into().map_err(message)?,
        })
    }
}

impl Config {
    /// Reads a TOML file; keys it does not set keep their defaults.
    pub fn from_file(path: &Path) -> Result<Config, ConfigError> {
        let text = sins_align::config::read(path)?;
        toml::from_str(&text).map_err(|source| ConfigError::Parse {
            path: path.to_owned(),
            source,
        })
    }

    /// Builds the method once: checks the alignment sections and gives the stages.
    pub fn build_method(&self) -> Result<Stages, ConfigError> {
        self.alignment.build()
    }

    /// Checks every range, the site's latitude included.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.alignment.validate()?;
        let check = |key: &str, range: &Range, value: f64| {
            range
                .check(value)
                .map(drop)
                .map_err(|source| ConfigError::Range {
                    key: key.to_owned(),
                    source,
                })
        };
        check(
            "status.interval_s",
            &STATUS_INTERVAL_S,
            self.daemon.status.interval_s,
        )?;
        check(
            "pipeline.queue_capacity",
            &QUEUE_CAPACITY,
            self.daemon.pipeline.queue_capacity as f64,
        )?;
        sins_align_client::validate_prefix(&self.daemon.service.prefix).map_err(|e| {
            ConfigError::Range {
                key: "service.prefix".into(),
                source: sins_align::ranges::RangeError {
                    what: "service prefix",
                    value: format!("{:?}", self.daemon.service.prefix),
                    range: e.to_string(),
                },
            }
        })?;
        Ok(())
    }

    /// The documentation of `key` in `section`.
    fn key_doc(&self, section: &str, key: &str) -> Option<&'static str> {
        match section {
            "" if DAEMON_SECTIONS.contains(&key) => DaemonConfig::get_field_docs(key).ok(),
            "service" => ServiceConfig::get_field_docs(key).ok(),
            "pipeline" => PipelineConfig::get_field_docs(key).ok(),
            "status" => StatusConfig::get_field_docs(key).ok(),
            "record" => RecordConfig::get_field_docs(key).ok(),
            _ => self.alignment.key_doc(section, key),
        }
    }

    /// The configuration as commented TOML (what `alignd print-config` prints).
    pub fn to_commented_toml(&self) -> Result<String, ConfigError> {
        let table = toml::Table::try_from(self)?;
        Ok(commented_toml(
            "# alignd configuration (alignd run --config FILE; sins-align align --config FILE reads the\n\
             # alignment sections of the same file). Every key is optional except [site] latitude_deg\n\
             # (or --latitude); a missing key keeps the default shown here. Flags override the file.\n",
            &table,
            &|s, k| self.key_doc(s, k),
            &[
                ("site", "latitude_deg", "34.0"),
                ("site", "height_m", "0.0"),
                ("input", "rate_hz", "200.0"),
                ("record", "attitude", "\"attitude.bin\""),
            ],
        )?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sins_align::MethodConfig;

    /// The error with its causes, as the binary prints it.
    fn chain(e: ConfigError) -> String {
        format!("{:#}", anyhow::Error::from(e))
    }

    fn at_34() -> Config {
        let mut c = Config::default();
        c.alignment.site.latitude_deg = Some(34.0);
        c
    }

    #[test]
    fn without_a_latitude_the_default_does_not_validate() {
        let err = chain(Config::default().validate().unwrap_err());
        assert!(
            err.contains("no site latitude") && err.contains("--latitude"),
            "{err}"
        );
        at_34().validate().unwrap();
    }

    #[test]
    fn print_config_parses_back_to_the_default_and_documents_every_key() {
        let text = Config::default().to_commented_toml().unwrap();
        let back: Config = toml::from_str(&text).unwrap();
        assert_eq!(back, Config::default());
        let lines: Vec<&str> = text.lines().collect();
        for (k, line) in lines.iter().enumerate().skip(1) {
            if line.starts_with('#') || line.is_empty() {
                continue;
            }
            assert!(
                lines[k - 1].starts_with('#'),
                "undocumented: {line}\n{text}"
            );
        }
        for key in [
            "# latitude_deg = 34.0",
            "# rate_hz = 200.0",
            "# attitude = ",
        ] {
            assert!(text.contains(key), "{key} missing in:\n{text}");
        }
    }

    #[test]
    fn a_daemon_file_is_read_offline_and_gives_the_same_alignment() {
        let text =
            "[site]\nlatitude_deg = -12.5\n[method]\nname = \"trad\"\ndomain = \"position\"\n\
                    [service]\nprefix = \"x\"\n[pipeline]\nparallel_axes = true\n";
        let dir = std::env::temp_dir().join(format!("alignd-config-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("alignd.toml");
        std::fs::write(&path, text).unwrap();
        let daemon = Config::from_file(&path).unwrap();
        let offline = AlignmentConfig::from_file(&path).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!(daemon.alignment, offline);
        assert!(matches!(offline.method, MethodConfig::Trad(_)));
        assert_eq!(daemon.daemon.service.prefix, "x");
        assert!(daemon.daemon.pipeline.parallel_axes);
    }

    #[test]
    fn unknown_keys_and_out_of_range_values_are_named() {
        for (text, needle) in [
            ("[sites]\n", "unknown field `sites`"),
            ("[pipeline]\nthreads = 3\n", "unknown field `threads`"),
            ("[method]\ntnn = 3.0\n", "unknown field `tnn`"),
        ] {
            let err = toml::from_str::<Config>(text).unwrap_err().to_string();
            assert!(err.contains(needle), "{text:?}: {err}");
        }
        let mut c = at_34();
        c.daemon.pipeline.queue_capacity = 0;
        assert!(chain(c.validate().unwrap_err()).contains("pipeline.queue_capacity"));
        let mut c = at_34();
        c.daemon.status.interval_s = 0.0;
        assert!(chain(c.validate().unwrap_err()).contains("status.interval_s"));
        let mut c = at_34();
        c.alignment.method = MethodConfig::by_name("akf").unwrap();
        c.validate().unwrap();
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
