//! File formats, kept apart from the maths: the IMU CSV (read and write), PSINS's two IMU layouts,
//! the attitude CSV (ENU or NED), the truth CSV, and binary recordings; which format an IMU file is
//! in and how its columns are logged (axes, units); and how every output file is written
//! ([`atomic`]: whole or not at all).

pub mod atomic;
mod attitude_csv;
mod convention;
mod decimal;
mod imu_csv;
mod imu_file;
mod psins;
pub mod recording;
mod text;
mod truth_csv;

pub use atomic::{commit_together, refuse_same_file, AtomicFile, NewDir, OutputError};
pub use attitude_csv::{read_attitude_csv, AttitudeRow, AttitudeWriter, NED_ATTITUDE_HEADER};
pub use convention::{AccelUnit, GyroUnit, ImuConvention, UnknownUnit, STANDARD_GRAVITY};
pub use imu_csv::{
    to_ns, write_imu_csv, CsvMetadata, CsvParser, CsvRows, ImuCsvChunks, ImuCsvReader,
};
pub use imu_file::{ImuFile, ImuFileError, ImuFormat, ImuRecords, UnknownFormat, DETECT_BYTES};
pub use psins::{PsinsImuHeader, PsinsImuReader, PsinsMatrixReader};
pub use truth_csv::{read_truth_csv, write_truth_csv};

/// A malformed input, located by line (1-based) and column.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("line {line}{}: {message}", column.as_ref().map(|c| format!(", column '{c}'")).unwrap_or_default())]
pub struct FormatError {
    /// 1-based line number.
    pub line: usize,
    /// Column name, when one is at fault.
    pub column: Option<String>,
    /// What is wrong.
    pub message: String,
}

/// Reading or writing failed.
#[derive(Debug, thiserror::Error)]
pub enum IoError {
    /// The underlying reader or writer failed.
    #[error(transparent)]
    Io(#[from] std::io::Error),
    /// The content is malformed.
    #[error(transparent)]
    Format(#[from] FormatError),
}
