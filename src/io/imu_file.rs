//! IMU files of every supported format, told apart and opened as the library's records (body
//! RFU, SI units, times to the nanosecond), so that `sins-align align` and `sensor-replay play`
//! read a file the same way.
//!
//! | format | what | axes and units |
//! |---|---|---|
//! | `csv` | the IMU CSV ([`super::ImuCsvReader`]) | `--body-frame`, `--gyro-unit`, `--accel-unit` (default RFU, SI) |
//! | `psins` | PSINS's `[wm vm t]` matrix as text ([`super::PsinsMatrixReader`]) | as for `csv` (default RFU, rad, m/s) |
//! | `psins-imu` | PSINS's compact SIMU log ([`super::PsinsImuReader`]) | `--body-frame` (default RFU); units from its header |
//! | `bin` | a recording ([`super::recording`]) | always RFU, SI (what crossed the wire) |
//!
//! **Detection** ([`ImuFormat::detect`]), from the start of the file: the recording magic →
//! `bin`; a first line that is a `%` comment naming both `PSINS` and `SIMU` (the test of PSINS's
//! own `imufile`) → `psins-imu`; else the first line that is neither blank nor a comment (`#`,
//! `%`): all numbers, six of them → `psins-imu` (a compact log without its comment block),
//! any other count → `psins`; anything else (our CSV header) → `csv`.

use super::convention::ImuConvention;
use super::psins::{PsinsImuReader, PsinsMatrixReader};
use super::recording::{self, ImuRecord, ImuRecordingReader, RecordingError};
use super::{CsvMetadata, FormatError, ImuCsvReader, IoError};
use std::fs::File;
use std::io::{BufReader, Read};
use std::path::Path;

/// The formats an IMU file can be in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ImuFormat {
    /// The IMU CSV.
    Csv,
    /// PSINS's `[wm vm t]` matrix as text.
    Psins,
    /// PSINS's compact SIMU log.
    PsinsImu,
    /// A `sensor-replay` recording.
    Bin,
}

/// A format name that is not one of the choices.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown IMU format {0:?} (expected csv, psins, psins-imu or bin)")]
pub struct UnknownFormat(pub String);

impl std::str::FromStr for ImuFormat {
    type Err = UnknownFormat;

    fn from_str(s: &str) -> Result<ImuFormat, UnknownFormat> {
        match s.to_ascii_lowercase().as_str() {
            "csv" => Ok(ImuFormat::Csv),
            "psins" => Ok(ImuFormat::Psins),
            "psins-imu" => Ok(ImuFormat::PsinsImu),
            "bin" => Ok(ImuFormat::Bin),
            _ => Err(UnknownFormat(s.to_owned())),
        }
    }
}

impl std::fmt::Display for ImuFormat {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Bytes of the start of a file that [`ImuFormat::detect`] looks at: enough for a long comment
/// block before the first data line.
pub const DETECT_BYTES: usize = 64 * 1024;

impl ImuFormat {
    /// The format's name as `--format` spells it.
    pub fn as_str(self) -> &'static str {
        match self {
            ImuFormat::Csv => "csv",
            ImuFormat::Psins => "psins",
            ImuFormat::PsinsImu => "psins-imu",
            ImuFormat::Bin => "bin",
        }
    }

    /// `FORMAT (detected)` or `FORMAT (--format)`, for messages about a file read in it.
    pub fn describe(self, detected: bool) -> String {
        let how = if detected { "detected" } else { "--format" };
        format!("{self} ({how})")
    }

    /// The format of a file that starts with `head` (the module doc's rule; give at least the
    /// first [`DETECT_BYTES`], or the whole file if shorter).
    pub fn detect(head: &[u8]) -> ImuFormat {
        if head.starts_with(&recording::MAGIC) {
            return ImuFormat::Bin;
        }
        let text = String::from_utf8_lossy(head);
        let text = text.strip_prefix('\u{feff}').unwrap_or(&text);
        let mut lines = text.lines().map(str::trim).filter(|l| !l.is_empty());
        let Some(first) = lines.clone().next() else {
            return ImuFormat::Csv;
        };
        if first.starts_with('%') && first.contains("PSINS") && first.contains("SIMU") {
            return ImuFormat::PsinsImu;
        }
        let Some(data) = lines.find(|l| !l.starts_with('#') && !l.starts_with('%')) else {
            return ImuFormat::Csv;
        };
        let fields: Vec<&str> = data
            .split(|c: char| c == ',' || c.is_whitespace())
            .filter(|f| !f.is_empty())
            .collect();
        if fields.iter().all(|f| f.parse::<f64>().is_ok()) {
            if fields.len() == 6 {
                ImuFormat::PsinsImu
            } else {
                ImuFormat::Psins
            }
        } else {
            ImuFormat::Csv
        }
    }

    /// The format of the file at `path`, detected from its first [`DETECT_BYTES`].
    pub fn detect_file(path: &Path) -> std::io::Result<ImuFormat> {
        let mut head = Vec::with_capacity(DETECT_BYTES);
        File::open(path)?
            .take(DETECT_BYTES as u64)
            .read_to_end(&mut head)?;
        Ok(ImuFormat::detect(&head))
    }

    /// Whether the format's records can be logged in `convention`: a recording holds what
    /// crossed the wire (RFU, SI), a compact log's header gives its units. The error names the
    /// flag that does not apply.
    pub fn check(self, convention: &ImuConvention) -> Result<(), ImuFileError> {
        let not = |flag: &'static str, value: &'static str, why: &'static str| {
            Err(ImuFileError::NotApplicable {
                flag,
                value,
                format: self,
                why,
            })
        };
        let library = ImuConvention::default();
        match self {
            ImuFormat::Csv | ImuFormat::Psins => Ok(()),
            ImuFormat::Bin if convention.body_frame != library.body_frame => not(
                "--body-frame",
                convention.body_frame.as_str(),
                "a recording holds body RFU records, as they crossed the wire",
            ),
            ImuFormat::Bin | ImuFormat::PsinsImu if convention.gyro_unit != library.gyro_unit => {
                not("--gyro-unit", convention.gyro_unit.as_str(), self.units())
            }
            ImuFormat::Bin | ImuFormat::PsinsImu if convention.accel_unit != library.accel_unit => {
                not("--accel-unit", convention.accel_unit.as_str(), self.units())
            }
            ImuFormat::Bin | ImuFormat::PsinsImu => Ok(()),
        }
    }

    fn units(self) -> &'static str {
        match self {
            ImuFormat::PsinsImu => "its header's scale factors give the units",
            _ => "a recording holds SI records, as they crossed the wire",
        }
    }
}

/// Why an IMU file cannot be opened or read (the caller names the file).
#[derive(Debug, thiserror::Error)]
pub enum ImuFileError {
    /// Opening or reading the file failed.
    #[error(transparent)]
    Io(#[from] std::io::Error),
    /// A text format is malformed (line, column).
    #[error(transparent)]
    Format(#[from] FormatError),
    /// A recording is malformed.
    #[error(transparent)]
    Recording(#[from] RecordingError),
    /// A convention flag that the format does not take.
    #[error("{flag} {value} does not apply to the {format} format: {why}")]
    NotApplicable {
        /// The flag.
        flag: &'static str,
        /// Its value.
        value: &'static str,
        /// The file's format.
        format: ImuFormat,
        /// Why not.
        why: &'static str,
    },
}

impl From<IoError> for ImuFileError {
    fn from(e: IoError) -> Self {
        match e {
            IoError::Io(e) => ImuFileError::Io(e),
            IoError::Format(e) => ImuFileError::Format(e),
        }
    }
}

/// The records of an opened IMU file, in file order, up to the first error.
pub type ImuRecords = Box<dyn Iterator<Item = Result<ImuRecord, ImuFileError>> + Send>;

/// An opened IMU file.
pub struct ImuFile {
    /// Its format.
    pub format: ImuFormat,
    /// Whether the format was detected (not given).
    pub detected: bool,
    /// The site and rate the file carries (CSV or matrix comments, a compact log's or a
    /// recording's header).
    pub metadata: CsvMetadata,
    /// The compact log's header, for a `psins-imu` file.
    pub psins_header: Option<super::PsinsImuHeader>,
    /// The records, converted from `convention` to body RFU, SI.
    pub records: ImuRecords,
}

impl ImuFile {
    /// Opens `path` in `format` (`None`: detected), its columns logged in `convention`, which
    /// must apply to the format ([`ImuFormat::check`]). Reads the header; the records are read
    /// as they are taken.
    pub fn open(
        path: &Path,
        format: Option<ImuFormat>,
        convention: ImuConvention,
    ) -> Result<ImuFile, ImuFileError> {
        let (format, detected) = match format {
            Some(f) => (f, false),
            None => (ImuFormat::detect_file(path)?, true),
        };
        format.check(&convention)?;
        let reader = BufReader::new(File::open(path)?);
        let mut psins_header = None;
        let (metadata, records): (CsvMetadata, ImuRecords) = match format {
            ImuFormat::Csv => {
                let r = ImuCsvReader::new(reader)?.with_convention(convention);
                (r.metadata(), Box::new(r.map(|r| r.map_err(Into::into))))
            }
            ImuFormat::Psins => {
                let r = PsinsMatrixReader::new(reader, convention)?;
                (r.metadata(), Box::new(r.map(|r| r.map_err(Into::into))))
            }
            ImuFormat::PsinsImu => {
                let r = PsinsImuReader::new(reader, convention.body_frame)?;
                psins_header = Some(r.header());
                (
                    r.header().metadata(),
                    Box::new(r.map(|r| r.map_err(Into::into))),
                )
            }
            ImuFormat::Bin => {
                let r = ImuRecordingReader::new(reader)?;
                let h = r.header();
                // A recording made without a site (`sensor-replay record` without --latitude)
                // says NaN.
                let known = |v: f64| v.is_finite().then_some(v);
                let metadata = CsvMetadata {
                    latitude_deg: known(h.site.latitude_deg),
                    height_m: known(h.site.height_m),
                    rate_hz: known(h.rate_hz).filter(|r| *r > 0.0),
                };
                (metadata, Box::new(r.map(|r| r.map_err(Into::into))))
            }
        };
        Ok(ImuFile {
            format,
            detected,
            metadata,
            psins_header,
            records,
        })
    }

    /// How the format was chosen, for messages: `psins (detected)` or `psins (--format)`.
    pub fn describe(&self) -> String {
        self.format.describe(self.detected)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frames::BodyFrame;
    use crate::io::{AccelUnit, GyroUnit};

    #[test]
    fn formats_are_detected_by_the_documented_rule() {
        let cases: [(&[u8], ImuFormat); 12] = [
            (b"SINSREC\n\x01\x00", ImuFormat::Bin),
            (
                b"# c\nt,dtx,dty,dtz,dvx,dvy,dvz\n0.01,0,0,0,0,0,0\n",
                ImuFormat::Csv,
            ),
            ("\u{feff}t,gx,gy,gz,ax,ay,az\r\n".as_bytes(), ImuFormat::Csv),
            (b"", ImuFormat::Csv),
            (b"# only comments\n", ImuFormat::Csv),
            (b"1e-6 0 0 0 0 9.8e-2 0.01\n", ImuFormat::Psins),
            (
                b"% saved by MATLAB\n1e-6,0,0,0,0,9.8e-2,0.01\n",
                ImuFormat::Psins,
            ),
            (
                b"# latitude_deg=34\n\n1e-6\t0 0 0 0 9.8e-2 0.01\n",
                ImuFormat::Psins,
            ),
            (
                b"% PSINS-format SIMU log file.\n0 0 0 0 0 0 0\n",
                ImuFormat::PsinsImu,
            ),
            (
                b"% comment\n0 0 -90 0 0 0\n34 108 380 0 10 9.79\n",
                ImuFormat::PsinsImu,
            ),
            (b"0 0 -90 0 0 0\n", ImuFormat::PsinsImu),
            (b"t gx gy gz ax ay az\n", ImuFormat::Csv),
        ];
        for (head, expected) in cases {
            assert_eq!(
                ImuFormat::detect(head),
                expected,
                "{:?}",
                String::from_utf8_lossy(head)
            );
        }
        for f in [
            ImuFormat::Csv,
            ImuFormat::Psins,
            ImuFormat::PsinsImu,
            ImuFormat::Bin,
        ] {
            assert_eq!(f.as_str().parse::<ImuFormat>(), Ok(f));
        }
        assert!("mat".parse::<ImuFormat>().is_err());
    }

    #[test]
    fn flags_that_a_format_does_not_take_are_named() {
        let frd = ImuConvention {
            body_frame: BodyFrame::Frd,
            ..Default::default()
        };
        let deg = ImuConvention {
            gyro_unit: GyroUnit::DegPerS,
            ..Default::default()
        };
        let g = ImuConvention {
            accel_unit: AccelUnit::G,
            ..Default::default()
        };
        for c in [frd, deg, g] {
            assert!(ImuFormat::Csv.check(&c).is_ok());
            assert!(ImuFormat::Psins.check(&c).is_ok());
            assert!(ImuFormat::Bin.check(&c).is_err());
        }
        assert!(ImuFormat::PsinsImu.check(&frd).is_ok());
        assert_eq!(
            ImuFormat::PsinsImu.check(&deg).unwrap_err().to_string(),
            "--gyro-unit deg/s does not apply to the psins-imu format: its header's scale factors give the units"
        );
        assert_eq!(
            ImuFormat::Bin.check(&frd).unwrap_err().to_string(),
            "--body-frame frd does not apply to the bin format: a recording holds body RFU records, as they crossed the wire"
        );
    }
}
