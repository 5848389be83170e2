//! Binary recordings of the streams: IMU samples (`sensor-replay record`, replayed by
//! `sensor-replay play --input FILE.bin`) and attitude answers (`alignd --record-attitude`).
//!
//! A recording keeps exactly what crossed the wire (sequence numbers, integer nanosecond times,
//! bit-exact `f64` values), so replaying it reproduces a run bit for bit, and
//! [`ImuRecord::to_sample`] converts times the same way as the daemon (`t = t_ns as f64 / 1e9`).
//!
//! # File layout
//!
//! | bytes    | content                                                                 |
//! |----------|-------------------------------------------------------------------------|
//! | 0..8     | magic [`MAGIC`] = `b"SINSREC\n"`                                        |
//! | 8..12    | format version, `u32` little-endian ([`FORMAT_VERSION`])                |
//! | 12..     | header body: `stream` (`"imu"` or `"attitude"`), `rate_hz`, `sensor`, `site` |
//! | then     | records, back to back up to the end of the file                         |
//!
//! The header body and the records are bincode 2 (serde) with fixed-width little-endian
//! integers: `u64`/`u32`/`f64` take 8/4/8 bytes, a string is a `u64` length and UTF-8 bytes.
//! An IMU record is 76 bytes: `seq`, `t_ns`, `dt_ns` (`u64`), `kind` (`u32`: 0 rate,
//! 1 increment), `gyro`, `accel` (3 × `f64`, body RFU). An attitude record holds the fields of
//! the `AttitudeSample` wire type (see [`AttitudeRecord`]). Enums are stored as explicit codes,
//! not as Rust variant indices, so reordering an enum never changes the format.
//!
//! Reading never panics: a short file, a wrong magic or version, a record cut short or an
//! invalid code gives a [`RecordingError`] naming the record index and its byte offset.

use std::fmt;
use std::io::{BufRead, BufReader, Read, Write};
use std::marker::PhantomData;

use serde::{Deserialize, Serialize};

use crate::imu::{ImuSample, SampleError, SampleKind};
use crate::lifecycle::AlignState;
use nalgebra::Vector3;

/// The first 8 bytes of every recording.
pub const MAGIC: [u8; 8] = *b"SINSREC\n";

/// The format version this build writes and reads.
pub const FORMAT_VERSION: u32 = 1;

/// Largest header body or record accepted, bytes: a corrupt string length fails with an error
/// instead of allocating gigabytes.
const MAX_ITEM_BYTES: usize = 1 << 20;

type Config = bincode::config::Configuration<
    bincode::config::LittleEndian,
    bincode::config::Fixint,
    bincode::config::Limit<MAX_ITEM_BYTES>,
>;

fn config() -> Config {
    bincode::config::standard()
        .with_little_endian()
        .with_fixed_int_encoding()
        .with_limit::<MAX_ITEM_BYTES>()
}

/// What a recording holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stream {
    /// [`ImuRecord`]s.
    Imu,
    /// [`AttitudeRecord`]s.
    Attitude,
}

impl Stream {
    /// `"imu"` or `"attitude"`, as stored in the header.
    pub fn as_str(self) -> &'static str {
        match self {
            Stream::Imu => "imu",
            Stream::Attitude => "attitude",
        }
    }

    fn from_name(name: &str) -> Option<Stream> {
        match name {
            "imu" => Some(Stream::Imu),
            "attitude" => Some(Stream::Attitude),
            _ => None,
        }
    }
}

impl fmt::Display for Stream {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Where the recording was made.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Site {
    /// Latitude, deg (north positive).
    pub latitude_deg: f64,
    /// Height above the ellipsoid, m.
    pub height_m: f64,
    /// Free text (site name, notes); may be empty.
    pub text: String,
}

/// The header at the start of a recording.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordingHeader {
    /// Format version of the file; [`RecordingWriter`] always writes [`FORMAT_VERSION`].
    pub format_version: u32,
    /// What the records are.
    pub stream: Stream,
    /// Nominal sample rate of the stream, Hz (informational; records carry their own times).
    pub rate_hz: f64,
    /// Free text naming the source (sensor, tool, method); may be empty.
    pub sensor: String,
    /// Where the recording was made.
    pub site: Site,
}

impl RecordingHeader {
    /// A header of the current [`FORMAT_VERSION`].
    pub fn new(stream: Stream, rate_hz: f64, sensor: impl Into<String>, site: Site) -> Self {
        RecordingHeader {
            format_version: FORMAT_VERSION,
            stream,
            rate_hz,
            sensor: sensor.into(),
            site,
        }
    }
}

/// One IMU sample as it crossed the wire.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuRecord {
    /// Sensor sequence number.
    pub seq: u64,
    /// Sensor time at the END of the sample interval, ns.
    pub t_ns: u64,
    /// Sample interval, ns.
    pub dt_ns: u64,
    /// Rates or increments.
    pub kind: SampleKind,
    /// Body RFU: angular rate, rad/s, or angle increment, rad.
    pub gyro: [f64; 3],
    /// Body RFU: specific force, m/s², or velocity increment, m/s.
    pub accel: [f64; 3],
}

impl ImuRecord {
    /// The library sample, with `t = t_ns as f64 / 1e9` and `dt = dt_ns as f64 / 1e9` s (the
    /// daemon's conversion, so offline and streamed runs see the same numbers), validated
    /// ([`ImuSample::validate`]: finite values, positive interval).
    pub fn to_sample(&self) -> Result<ImuSample, SampleError> {
        let sample = ImuSample {
            t: self.t_ns as f64 / 1e9,
            dt: self.dt_ns as f64 / 1e9,
            kind: self.kind,
            gyro: Vector3::from(self.gyro),
            accel: Vector3::from(self.accel),
        };
        sample.validate()?;
        Ok(sample)
    }
}

/// One attitude answer of `alignd`: the fields of the `AttitudeSample` wire type (its
/// `layout_version` and padding aside). Angles in deg; q_b^n scalar first (body RFU → nav ENU).
#[derive(Debug, Clone, PartialEq)]
pub struct AttitudeRecord {
    /// The answer's own sequence number.
    pub seq: u64,
    /// `seq` of the IMU sample answered.
    pub imu_seq: u64,
    /// `t_ns` of that IMU sample, ns.
    pub imu_t_ns: u64,
    /// `send_ns` of that IMU sample (publisher's `CLOCK_MONOTONIC`), ns.
    pub imu_send_ns: u64,
    /// Alignment state.
    pub state: AlignState,
    /// q_b^n [w, x, y, z] (NaN while initialising).
    pub q_b_n: [f64; 4],
    /// Pitch, deg.
    pub pitch_deg: f64,
    /// Roll, deg.
    pub roll_deg: f64,
    /// Yaw, deg, counter-clockwise positive.
    pub yaw_deg: f64,
    /// Heading, deg, clockwise from north.
    pub heading_deg: f64,
    /// 1σ of pitch, roll, yaw, deg.
    pub sigma_deg: [f64; 3],
    /// Time since the first sample of the current alignment, s.
    pub elapsed_s: f64,
    /// Alignment restarts so far.
    pub restarts: u32,
    /// Method name.
    pub method: String,
}

/// A record type that a recording can hold ([`ImuRecord`] or [`AttitudeRecord`]).
pub trait Record: Sized + sealed::Sealed {
    /// The stream a recording of this type declares in its header.
    const STREAM: Stream;
}

impl Record for ImuRecord {
    const STREAM: Stream = Stream::Imu;
}

impl Record for AttitudeRecord {
    const STREAM: Stream = Stream::Attitude;
}

mod sealed {
    use super::*;

    /// Conversion to and from the stored form; not implementable outside this module.
    pub trait Sealed: Sized {
        type Wire: Serialize + for<'de> Deserialize<'de>;
        fn to_wire(&self) -> Self::Wire;
        /// `Err` names the invalid field.
        fn from_wire(wire: Self::Wire) -> Result<Self, String>;
    }

    impl Sealed for ImuRecord {
        type Wire = ImuWire;

        fn to_wire(&self) -> ImuWire {
            ImuWire {
                seq: self.seq,
                t_ns: self.t_ns,
                dt_ns: self.dt_ns,
                kind: kind_code(self.kind),
                gyro: self.gyro,
                accel: self.accel,
            }
        }

        fn from_wire(w: ImuWire) -> Result<Self, String> {
            let kind = match w.kind {
                0 => SampleKind::Rate,
                1 => SampleKind::Increment,
                other => {
                    return Err(format!(
                        "unknown sample kind code {other} (0 rate, 1 increment)"
                    ))
                }
            };
            Ok(ImuRecord {
                seq: w.seq,
                t_ns: w.t_ns,
                dt_ns: w.dt_ns,
                kind,
                gyro: w.gyro,
                accel: w.accel,
            })
        }
    }

    impl Sealed for AttitudeRecord {
        type Wire = AttitudeWire;

        fn to_wire(&self) -> AttitudeWire {
            AttitudeWire {
                seq: self.seq,
                imu_seq: self.imu_seq,
                imu_t_ns: self.imu_t_ns,
                imu_send_ns: self.imu_send_ns,
                state: state_code(self.state),
                q_b_n: self.q_b_n,
                pitch_deg: self.pitch_deg,
                roll_deg: self.roll_deg,
                yaw_deg: self.yaw_deg,
                heading_deg: self.heading_deg,
                sigma_deg: self.sigma_deg,
                elapsed_s: self.elapsed_s,
                restarts: self.restarts,
                method: self.method.clone(),
            }
        }

        fn from_wire(w: AttitudeWire) -> Result<Self, String> {
            let state = match w.state {
                0 => AlignState::Initialising,
                1 => AlignState::Coarse,
                2 => AlignState::Aligned,
                3 => AlignState::Fault,
                other => return Err(format!("unknown alignment state code {other} (0..=3)")),
            };
            Ok(AttitudeRecord {
                seq: w.seq,
                imu_seq: w.imu_seq,
                imu_t_ns: w.imu_t_ns,
                imu_send_ns: w.imu_send_ns,
                state,
                q_b_n: w.q_b_n,
                pitch_deg: w.pitch_deg,
                roll_deg: w.roll_deg,
                yaw_deg: w.yaw_deg,
                heading_deg: w.heading_deg,
                sigma_deg: w.sigma_deg,
                elapsed_s: w.elapsed_s,
                restarts: w.restarts,
                method: w.method,
            })
        }
    }

    /// Same codes as the `kind` field of the IMU wire type.
    fn kind_code(kind: SampleKind) -> u32 {
        match kind {
            SampleKind::Rate => 0,
            SampleKind::Increment => 1,
        }
    }

    /// Same codes as the `state` field of the attitude wire type.
    fn state_code(state: AlignState) -> u32 {
        match state {
            AlignState::Initialising => 0,
            AlignState::Coarse => 1,
            AlignState::Aligned => 2,
            AlignState::Fault => 3,
        }
    }

    #[derive(Serialize, Deserialize)]
    pub struct ImuWire {
        seq: u64,
        t_ns: u64,
        dt_ns: u64,
        kind: u32,
        gyro: [f64; 3],
        accel: [f64; 3],
    }

    #[derive(Serialize, Deserialize)]
    pub struct AttitudeWire {
        seq: u64,
        imu_seq: u64,
        imu_t_ns: u64,
        imu_send_ns: u64,
        state: u32,
        q_b_n: [f64; 4],
        pitch_deg: f64,
        roll_deg: f64,
        yaw_deg: f64,
        heading_deg: f64,
        sigma_deg: [f64; 3],
        elapsed_s: f64,
        restarts: u32,
        method: String,
    }
}

/// The stored header body (after magic and version).
#[derive(Serialize, Deserialize)]
struct HeaderWire {
    stream: String,
    rate_hz: f64,
    sensor: String,
    latitude_deg: f64,
    height_m: f64,
    site_text: String,
}

/// Why a recording cannot be read or written. Offsets are bytes from the start of the file;
/// record indices count from 0.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    /// The underlying reader or writer failed.
    #[error("I/O error at byte {offset}")]
    Io {
        /// Byte offset where it happened.
        offset: u64,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The file does not start with [`MAGIC`] (or is shorter than it).
    #[error("not a sins-align recording: the file starts with {found:02x?}, expected {MAGIC:02x?} (\"SINSREC\\n\")")]
    BadMagic {
        /// The bytes found (fewer than 8 if the file is that short).
        found: Vec<u8>,
    },
    /// The format version is not [`FORMAT_VERSION`].
    #[error("recording format version {found} is not supported (this build reads version {FORMAT_VERSION})")]
    UnsupportedVersion {
        /// The version in the file.
        found: u32,
    },
    /// The header is cut short or malformed.
    #[error("bad recording header at byte {offset}: {message}")]
    BadHeader {
        /// Byte offset of the header body.
        offset: u64,
        /// What is wrong.
        message: String,
    },
    /// The recording holds another stream than the one asked for.
    #[error("the recording holds a {found} stream, expected {expected}")]
    WrongStream {
        /// The stream asked for.
        expected: Stream,
        /// The stream in the header.
        found: Stream,
    },
    /// The file ends inside a record.
    #[error("record {index} at byte {offset} is truncated: the file ends inside it")]
    Truncated {
        /// Index of the record.
        index: u64,
        /// Byte offset where the record starts.
        offset: u64,
    },
    /// A record does not decode or holds an invalid code.
    #[error("record {index} at byte {offset} is corrupt: {message}")]
    Corrupt {
        /// Index of the record.
        index: u64,
        /// Byte offset where the record starts.
        offset: u64,
        /// What is wrong.
        message: String,
    },
    /// A header or record could not be encoded (e.g. a string beyond the size limit).
    #[error("cannot encode {what}: {message}")]
    Encode {
        /// `"the header"` or `"record N"`.
        what: String,
        /// Why.
        message: String,
    },
}

/// Counts the bytes read through it.
struct Counting<'a, R> {
    inner: &'a mut R,
    n: u64,
}

impl<R: Read> Read for Counting<'_, R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.n += n as u64;
        Ok(n)
    }
}

/// Reads up to `buf.len()` bytes; returns how many were read (fewer only at the end of input).
fn read_up_to<R: Read>(r: &mut R, buf: &mut [u8], offset: u64) -> Result<usize, RecordingError> {
    let mut filled = 0;
    while filled < buf.len() {
        match r.read(&mut buf[filled..]) {
            Ok(0) => break,
            Ok(n) => filled += n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(source) => {
                return Err(RecordingError::Io {
                    offset: offset + filled as u64,
                    source,
                })
            }
        }
    }
    Ok(filled)
}

/// How a bincode decode failed.
enum DecodeFailure {
    /// The input ended inside the item.
    Truncated,
    /// The reader failed.
    Io(std::io::Error),
    /// The bytes are not a valid item.
    Invalid(String),
}

fn decode<T: for<'de> Deserialize<'de>, R: Read>(r: &mut R) -> (Result<T, DecodeFailure>, u64) {
    let mut counting = Counting { inner: r, n: 0 };
    let result = bincode::serde::decode_from_std_read(&mut counting, config());
    let result = result.map_err(|e| match e {
        bincode::error::DecodeError::UnexpectedEnd { .. } => DecodeFailure::Truncated,
        bincode::error::DecodeError::Io { inner, .. }
            if inner.kind() == std::io::ErrorKind::UnexpectedEof =>
        {
            DecodeFailure::Truncated
        }
        bincode::error::DecodeError::Io { inner, .. } => DecodeFailure::Io(inner),
        bincode::error::DecodeError::LimitExceeded => {
            DecodeFailure::Invalid(format!("item longer than the {MAX_ITEM_BYTES}-byte limit"))
        }
        other => DecodeFailure::Invalid(other.to_string()),
    });
    (result, counting.n)
}

/// Streaming reader: the header, then one record per `next()`.
///
/// After the first error the iterator ends.
pub struct RecordingReader<R: Read, T: Record> {
    input: BufReader<R>,
    header: RecordingHeader,
    index: u64,
    offset: u64,
    failed: bool,
    _records: PhantomData<fn() -> T>,
}

/// Reads IMU recordings.
pub type ImuRecordingReader<R> = RecordingReader<R, ImuRecord>;
/// Reads attitude recordings.
pub type AttitudeRecordingReader<R> = RecordingReader<R, AttitudeRecord>;

impl<R: Read, T: Record> RecordingReader<R, T> {
    /// Reads and checks magic, version and header; fails with [`RecordingError::WrongStream`]
    /// if the recording does not hold `T`.
    pub fn new(input: R) -> Result<Self, RecordingError> {
        let mut input = BufReader::new(input);
        let (header, offset) = read_header_from(&mut input)?;
        if header.stream != T::STREAM {
            return Err(RecordingError::WrongStream {
                expected: T::STREAM,
                found: header.stream,
            });
        }
        Ok(RecordingReader {
            input,
            header,
            index: 0,
            offset,
            failed: false,
            _records: PhantomData,
        })
    }

    /// The header.
    pub fn header(&self) -> &RecordingHeader {
        &self.header
    }

    fn next_record(&mut self) -> Option<Result<T, RecordingError>> {
        let (index, offset) = (self.index, self.offset);
        match self.input.fill_buf() {
            Ok([]) => return None,
            Ok(_) => {}
            Err(source) => return Some(Err(RecordingError::Io { offset, source })),
        }
        let (result, consumed) = decode::<T::Wire, _>(&mut self.input);
        let record = match result {
            Ok(wire) => T::from_wire(wire).map_err(|message| RecordingError::Corrupt {
                index,
                offset,
                message,
            }),
            Err(DecodeFailure::Truncated) => Err(RecordingError::Truncated { index, offset }),
            Err(DecodeFailure::Io(source)) => Err(RecordingError::Io {
                offset: offset + consumed,
                source,
            }),
            Err(DecodeFailure::Invalid(message)) => Err(RecordingError::Corrupt {
                index,
                offset,
                message,
            }),
        };
        self.index += 1;
        self.offset += consumed;
        Some(record)
    }
}

impl<R: Read, T: Record> Iterator for RecordingReader<R, T> {
    type Item = Result<T, RecordingError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.failed {
            return None;
        }
        let item = self.next_record();
        if matches!(item, Some(Err(_))) {
            self.failed = true;
        }
        item
    }
}

/// Magic, version and header body; returns the header and the offset of the first record.
fn read_header_from<R: Read>(input: &mut R) -> Result<(RecordingHeader, u64), RecordingError> {
    let mut magic = [0u8; 8];
    let n = read_up_to(input, &mut magic, 0)?;
    if n < magic.len() || magic != MAGIC {
        return Err(RecordingError::BadMagic {
            found: magic[..n].to_vec(),
        });
    }
    let mut version = [0u8; 4];
    let n = read_up_to(input, &mut version, 8)?;
    if n < version.len() {
        return Err(RecordingError::BadHeader {
            offset: 8,
            message: "the file ends inside the format version".into(),
        });
    }
    let format_version = u32::from_le_bytes(version);
    if format_version != FORMAT_VERSION {
        return Err(RecordingError::UnsupportedVersion {
            found: format_version,
        });
    }
    const BODY: u64 = 12;
    let (result, consumed) = decode::<HeaderWire, _>(input);
    let wire = result.map_err(|failure| match failure {
        DecodeFailure::Truncated => RecordingError::BadHeader {
            offset: BODY,
            message: "the file ends inside the header".into(),
        },
        DecodeFailure::Io(source) => RecordingError::Io {
            offset: BODY + consumed,
            source,
        },
        DecodeFailure::Invalid(message) => RecordingError::BadHeader {
            offset: BODY,
            message,
        },
    })?;
    let stream = Stream::from_name(&wire.stream).ok_or_else(|| RecordingError::BadHeader {
        offset: BODY,
        message: format!("unknown stream {:?} (imu or attitude)", wire.stream),
    })?;
    let header = RecordingHeader {
        format_version,
        stream,
        rate_hz: wire.rate_hz,
        sensor: wire.sensor,
        site: Site {
            latitude_deg: wire.latitude_deg,
            height_m: wire.height_m,
            text: wire.site_text,
        },
    };
    Ok((header, BODY + consumed))
}

/// Reads only the header (e.g. to see which stream a file holds).
pub fn read_recording_header<R: Read>(input: R) -> Result<RecordingHeader, RecordingError> {
    let mut input = input;
    read_header_from(&mut input).map(|(header, _)| header)
}

/// Reads a whole IMU recording.
pub fn read_imu_recording<R: Read>(
    input: R,
) -> Result<(RecordingHeader, Vec<ImuRecord>), RecordingError> {
    read_all(input)
}

/// Reads a whole attitude recording.
pub fn read_attitude_recording<R: Read>(
    input: R,
) -> Result<(RecordingHeader, Vec<AttitudeRecord>), RecordingError> {
    read_all(input)
}

fn read_all<R: Read, T: Record>(input: R) -> Result<(RecordingHeader, Vec<T>), RecordingError> {
    let mut reader = RecordingReader::<R, T>::new(input)?;
    let records = reader.by_ref().collect::<Result<Vec<_>, _>>()?;
    Ok((reader.header, records))
}

/// Streaming writer: the header at creation, then one record per [`RecordingWriter::write`].
/// Wrap a file in a `BufWriter`, and call [`RecordingWriter::finish`] to flush it.
pub struct RecordingWriter<W: Write, T: Record> {
    output: W,
    records: u64,
    _records: PhantomData<fn(T)>,
}

/// Writes IMU recordings.
pub type ImuRecordingWriter<W> = RecordingWriter<W, ImuRecord>;
/// Writes attitude recordings.
pub type AttitudeRecordingWriter<W> = RecordingWriter<W, AttitudeRecord>;

impl<W: Write, T: Record> RecordingWriter<W, T> {
    /// Writes magic, [`FORMAT_VERSION`] (whatever `header.format_version` says) and the header.
    /// Fails with [`RecordingError::WrongStream`] if `header.stream` is not `T`'s stream.
    pub fn new(mut output: W, header: &RecordingHeader) -> Result<Self, RecordingError> {
        if header.stream != T::STREAM {
            return Err(RecordingError::WrongStream {
                expected: T::STREAM,
                found: header.stream,
            });
        }
        let io = |source| RecordingError::Io { offset: 0, source };
        output.write_all(&MAGIC).map_err(io)?;
        output
            .write_all(&FORMAT_VERSION.to_le_bytes())
            .map_err(io)?;
        let wire = HeaderWire {
            stream: header.stream.as_str().to_owned(),
            rate_hz: header.rate_hz,
            sensor: header.sensor.clone(),
            latitude_deg: header.site.latitude_deg,
            height_m: header.site.height_m,
            site_text: header.site.text.clone(),
        };
        encode(&wire, &mut output, || "the header".to_owned())?;
        Ok(RecordingWriter {
            output,
            records: 0,
            _records: PhantomData,
        })
    }

    /// Appends one record.
    pub fn write(&mut self, record: &T) -> Result<(), RecordingError> {
        let index = self.records;
        encode(&record.to_wire(), &mut self.output, || {
            format!("record {index}")
        })?;
        self.records += 1;
        Ok(())
    }

    /// Records written so far.
    pub fn records(&self) -> u64 {
        self.records
    }

    /// Flushes and returns the output.
    pub fn finish(mut self) -> Result<W, RecordingError> {
        self.output
            .flush()
            .map_err(|source| RecordingError::Io { offset: 0, source })?;
        Ok(self.output)
    }
}

fn encode<V: Serialize, W: Write>(
    value: &V,
    output: &mut W,
    what: impl Fn() -> String,
) -> Result<(), RecordingError> {
    bincode::serde::encode_into_std_write(value, output, config())
        .map(drop)
        .map_err(|e| match e {
            bincode::error::EncodeError::Io { inner, .. } => RecordingError::Io {
                offset: 0,
                source: inner,
            },
            other => RecordingError::Encode {
                what: what(),
                message: other.to_string(),
            },
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header(stream: Stream) -> RecordingHeader {
        RecordingHeader::new(
            stream,
            200.0,
            "test sensor",
            Site {
                latitude_deg: 34.0,
                height_m: -12.5,
                text: "quay 3".into(),
            },
        )
    }

    fn imu(k: u64) -> ImuRecord {
        ImuRecord {
            seq: k,
            t_ns: (k + 1) * 5_000_000,
            dt_ns: 5_000_000,
            kind: if k.is_multiple_of(2) {
                SampleKind::Increment
            } else {
                SampleKind::Rate
            },
            gyro: [1e-9 * k as f64, -std::f64::consts::PI, 1.0 / 3.0],
            accel: [0.1, f64::MIN_POSITIVE, 9.8 * 0.005],
        }
    }

    fn attitude(k: u64) -> AttitudeRecord {
        AttitudeRecord {
            seq: k,
            imu_seq: k + 10,
            imu_t_ns: k * 5_000_000,
            imu_send_ns: 123_456_789 + k,
            state: if k == 0 {
                AlignState::Initialising
            } else {
                AlignState::Coarse
            },
            q_b_n: [0.9, 0.1, -0.2, 0.3],
            pitch_deg: 1.0 + k as f64,
            roll_deg: -2.0,
            yaw_deg: 30.000000000000004,
            heading_deg: 330.0,
            sigma_deg: [0.01, 0.02, 0.3],
            elapsed_s: k as f64 * 0.005,
            restarts: 2,
            method: "pkf".into(),
        }
    }

    fn imu_file(n: u64) -> Vec<u8> {
        let mut w = ImuRecordingWriter::new(Vec::new(), &header(Stream::Imu)).unwrap();
        for k in 0..n {
            w.write(&imu(k)).unwrap();
        }
        assert_eq!(w.records(), n);
        w.finish().unwrap()
    }

    #[test]
    fn imu_records_round_trip_bit_exactly() {
        let bytes = imu_file(5);
        let (h, records) = read_imu_recording(bytes.as_slice()).unwrap();
        assert_eq!(h, header(Stream::Imu));
        assert_eq!(records, (0..5).map(imu).collect::<Vec<_>>());
        // Fixed layout: 12 bytes magic + version, then the header body, then 76-byte records.
        let body = 8 + 3 + 8 + 8 + 11 + 8 + 8 + 8 + 6;
        assert_eq!(bytes.len(), 12 + body + 5 * 76);
    }

    #[test]
    fn attitude_records_round_trip_including_nan() {
        let mut w = AttitudeRecordingWriter::new(Vec::new(), &header(Stream::Attitude)).unwrap();
        let mut nan = attitude(0);
        nan.q_b_n = [f64::NAN; 4];
        nan.yaw_deg = f64::NAN;
        for r in [nan.clone(), attitude(1), attitude(2)] {
            w.write(&r).unwrap();
        }
        let bytes = w.finish().unwrap();
        let (h, records) = read_attitude_recording(bytes.as_slice()).unwrap();
        assert_eq!(h.stream, Stream::Attitude);
        assert_eq!(records[1..], [attitude(1), attitude(2)]);
        assert!(records[0].q_b_n.iter().all(|q| q.is_nan()) && records[0].yaw_deg.is_nan());
        assert_eq!(records[0].state, AlignState::Initialising);
        assert_eq!(read_recording_header(bytes.as_slice()).unwrap(), h);
    }

    #[test]
    fn to_sample_converts_ns_like_the_daemon_and_validates() {
        let s = imu(0).to_sample().unwrap();
        assert_eq!(s.t, 0.005);
        assert_eq!(s.dt, 0.005);
        assert_eq!(s.kind, SampleKind::Increment);
        assert_eq!(s.gyro, Vector3::from(imu(0).gyro));
        let mut bad = imu(0);
        bad.dt_ns = 0;
        assert!(matches!(bad.to_sample(), Err(SampleError::BadInterval(_))));
        bad = imu(0);
        bad.accel[1] = f64::INFINITY;
        assert_eq!(bad.to_sample(), Err(SampleError::NonFinite("accel")));
    }

    #[test]
    fn every_truncation_is_a_typed_error_never_a_panic() {
        let bytes = imu_file(3);
        let first_record = bytes.len() - 3 * 76;
        for len in 0..bytes.len() {
            let result = read_imu_recording(&bytes[..len]);
            match len {
                0..=7 => assert!(
                    matches!(result, Err(RecordingError::BadMagic { .. })),
                    "{len}"
                ),
                _ if len < first_record => {
                    assert!(
                        matches!(result, Err(RecordingError::BadHeader { .. })),
                        "{len}"
                    )
                }
                _ if (len - first_record).is_multiple_of(76) => {
                    let (_, records) = result.unwrap();
                    assert_eq!(records.len(), (len - first_record) / 76);
                }
                _ => {
                    let index = ((len - first_record) / 76) as u64;
                    let offset = (first_record + 76 * index as usize) as u64;
                    match result {
                        Err(RecordingError::Truncated {
                            index: i,
                            offset: o,
                        }) => {
                            assert_eq!((i, o), (index, offset), "{len}")
                        }
                        other => panic!("length {len}: {other:?}"),
                    }
                }
            }
        }
        let err = read_imu_recording(&bytes[..bytes.len() - 1]).unwrap_err();
        assert_eq!(
            err.to_string(),
            format!(
                "record 2 at byte {} is truncated: the file ends inside it",
                first_record + 152
            )
        );
    }

    #[test]
    fn wrong_magic_version_stream_and_codes_are_rejected() {
        let bytes = imu_file(2);
        let mut bad = bytes.clone();
        bad[0] = b'X';
        assert!(matches!(
            read_imu_recording(bad.as_slice()),
            Err(RecordingError::BadMagic { .. })
        ));
        assert!(matches!(
            read_imu_recording(&b"t,dtx,dty,dtz,dvx,dvy,dvz\n"[..]),
            Err(RecordingError::BadMagic { .. })
        ));

        let mut bad = bytes.clone();
        bad[8..12].copy_from_slice(&7u32.to_le_bytes());
        let err = read_imu_recording(bad.as_slice()).unwrap_err();
        assert!(
            matches!(err, RecordingError::UnsupportedVersion { found: 7 }),
            "{err}"
        );

        let err = read_attitude_recording(bytes.as_slice()).unwrap_err();
        assert!(matches!(
            err,
            RecordingError::WrongStream {
                expected: Stream::Attitude,
                found: Stream::Imu
            }
        ));

        // The kind code of record 1 (offset 24 into the record).
        let mut bad = bytes.clone();
        let record1 = bytes.len() - 76;
        bad[record1 + 24] = 9;
        let err = read_imu_recording(bad.as_slice()).unwrap_err();
        assert_eq!(
            err.to_string(),
            format!("record 1 at byte {record1} is corrupt: unknown sample kind code 9 (0 rate, 1 increment)")
        );

        // A corrupt string length in the header must not allocate the claimed size.
        let mut bad = bytes.clone();
        bad[12..20].copy_from_slice(&u64::MAX.to_le_bytes());
        assert!(matches!(
            read_imu_recording(bad.as_slice()),
            Err(RecordingError::BadHeader { .. })
        ));

        let err = ImuRecordingWriter::new(Vec::new(), &header(Stream::Attitude))
            .err()
            .unwrap();
        assert!(matches!(err, RecordingError::WrongStream { .. }));
    }

    #[test]
    fn reader_streams_and_stops_after_an_error() {
        let bytes = imu_file(3);
        let mut reader = ImuRecordingReader::new(&bytes[..bytes.len() - 10]).unwrap();
        assert_eq!(reader.header().rate_hz, 200.0);
        assert_eq!(reader.next().unwrap().unwrap(), imu(0));
        assert_eq!(reader.next().unwrap().unwrap(), imu(1));
        assert!(matches!(
            reader.next(),
            Some(Err(RecordingError::Truncated { index: 2, .. }))
        ));
        assert!(reader.next().is_none());
    }
}
