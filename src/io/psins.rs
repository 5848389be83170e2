//! PSINS's two IMU layouts (Yan Gongmin's MATLAB toolbox; `/work/shared/reference/psins-formats.md`
//! and the toolbox's `imufile.m`), read into the library's records.
//!
//! * **The `[wm vm t]` matrix** ([`PsinsMatrixReader`]): one sample a line, seven numbers
//!   separated by blanks or commas: angle increments wm (rad), velocity increments vm (m/s), body
//!   x y z, and the time at the end of the interval (s). No header; lines starting with `%` or
//!   `#` are comments (one before the first row may carry `latitude_deg=… height_m=… rate_hz=…`
//!   as in the IMU CSV), blank lines are skipped. Each row's interval comes from the time column
//!   by the IMU CSV's rule (its step from the latest time before it; the first row takes the
//!   second's). The axes and units are PSINS's (RFU, rad, m/s) unless the reader is told another
//!   [`ImuConvention`].
//! * **The compact SIMU log** ([`PsinsImuReader`], PSINS `imufile`, `*.imu`): `%` comment lines,
//!   then three header lines of six numbers — pitch0 roll0 yaw0 (deg) VE0 VN0 VU0 (m/s); latitude0
//!   (deg) longitude0 (deg) height0 (m) t0 (s) sampling interval (ms) g (m/s²); gyro scale
//!   factors (arcsec per count) and accelerometer scale factors (µg·s per count) — then one
//!   sample a line: the six counts of the increments over the interval, and, when the file has a
//!   seventh column (then every line has one, the header's being 0), the sampling-time dither in
//!   µs. Sample k (from 1) ends at t0 + k·interval + (the dither summed up to it)·1e-6 s; its
//!   angle increment is count × gf × π/(180·3600) rad and its velocity increment count × af ×
//!   1e-6 × g m/s, with the g of the header's second line, as `imufile` reads it (PSINS writes
//!   its `glv.g0` there). The axes are conventionally RFU; the units are the header's.

use super::convention::ImuConvention;
use super::imu_csv::{format_error, to_ns, CsvMetadata, Intervals, Row};
use super::text::TextLines;
use super::{FormatError, IoError};
use crate::earth::ARCSEC;
use crate::frames::BodyFrame;
use crate::io::recording::ImuRecord;
use crate::SampleKind;
use std::collections::VecDeque;
use std::io::BufRead;

/// The columns of the `[wm vm t]` matrix, as errors name them.
const MATRIX_COLUMNS: [&str; 7] = ["wm_x", "wm_y", "wm_z", "vm_x", "vm_y", "vm_z", "t"];

/// The fields of a line of numbers: separated by blanks, tabs or commas.
fn fields(line: &str) -> impl Iterator<Item = &str> {
    line.split(|c: char| c == ',' || c.is_whitespace())
        .filter(|f| !f.is_empty())
}

/// A comment line of a PSINS text file (`%`, MATLAB's; `#` accepted too), or a blank one.
fn skipped(line: &str) -> bool {
    let t = line.trim();
    t.is_empty() || t.starts_with('%') || t.starts_with('#')
}

/// Parses the fields of a line of numbers named `names` (`names.len()` fields, or `optional`
/// more); a field that is not a number is an error naming its column. Non-finite values are
/// returned for the caller to judge.
fn numbers<const N: usize>(
    line_no: usize,
    line: &str,
    names: &[&str; N],
    width: std::ops::RangeInclusive<usize>,
) -> Result<([f64; N], usize), FormatError> {
    let mut v = [0.0; N];
    let mut n = 0;
    for field in fields(line) {
        if n < N {
            v[n] = field.parse().map_err(|_| {
                format_error(
                    line_no,
                    Some(names[n]),
                    &format!("'{field}' is not a number"),
                )
            })?;
        } else if field.parse::<f64>().is_err() {
            return Err(format_error(
                line_no,
                None,
                &format!("field {} '{field}' is not a number", n + 1),
            ));
        }
        n += 1;
    }
    if !width.contains(&n) {
        let expected = if width.start() == width.end() {
            format!("{}", width.start())
        } else {
            format!("{} or {}", width.start(), width.end())
        };
        return Err(format_error(
            line_no,
            None,
            &format!(
                "expected {expected} numbers ({}), found {n}",
                names.join(" ")
            ),
        ));
    }
    Ok((v, n))
}

/// Streaming reader of the PSINS `[wm vm t]` matrix as text (module doc): yields records in file
/// order, or the first syntax error with its line.
pub struct PsinsMatrixReader<R: BufRead> {
    stream: RowStream<R>,
    metadata: CsvMetadata,
    convention: ImuConvention,
}

impl<R: BufRead> PsinsMatrixReader<R> {
    /// Reads the comments before the first row, for the site and rate they may carry.
    pub fn new(reader: R, convention: ImuConvention) -> Result<Self, IoError> {
        let mut lines = TextLines::new(reader);
        let mut metadata = CsvMetadata::default();
        let pending = loop {
            match lines.next() {
                None => break None,
                Some(line) => {
                    let (n, line) = line?;
                    let t = line.trim();
                    if let Some(comment) = t.strip_prefix('%').or_else(|| t.strip_prefix('#')) {
                        metadata.read_comment(comment);
                    } else if !t.is_empty() {
                        break Some((n, line));
                    }
                }
            }
        };
        Ok(PsinsMatrixReader {
            stream: RowStream::new(lines, pending),
            metadata,
            convention,
        })
    }

    /// The site and rate the comments before the first row carry.
    pub fn metadata(&self) -> CsvMetadata {
        self.metadata
    }

    /// One line of the matrix as a row (its time and increments, converted by `convention`).
    fn row(convention: &ImuConvention, line_no: usize, line: &str) -> Result<Row, FormatError> {
        let (v, _) = numbers(line_no, line, &MATRIX_COLUMNS, 7..=7)?;
        let t_ns = match to_ns(v[6]) {
            Some(ns) if v[6].is_finite() => ns,
            _ => {
                let msg = format!("time {} s is not a finite time in [0, 1.8e10] s", v[6]);
                return Err(format_error(line_no, Some("t"), &msg));
            }
        };
        let (gyro, accel) = convention.convert([v[0], v[1], v[2]], [v[3], v[4], v[5]]);
        Ok((line_no, t_ns, gyro, accel))
    }
}

impl<R: BufRead> Iterator for PsinsMatrixReader<R> {
    type Item = Result<ImuRecord, IoError>;

    fn next(&mut self) -> Option<Self::Item> {
        let convention = self.convention;
        self.stream
            .next(|n, line| PsinsMatrixReader::<R>::row(&convention, n, line))
    }
}

/// The sample lines of a PSINS text file turned into records in file order (the interval rule of
/// the CSV reader), the loop both readers share; after an error it yields nothing more.
struct RowStream<R: BufRead> {
    lines: TextLines<R>,
    /// A data line already read (while looking for the comments before it).
    pending: Option<(usize, String)>,
    intervals: Intervals,
    ready: VecDeque<ImuRecord>,
    failed: bool,
}

impl<R: BufRead> RowStream<R> {
    fn new(lines: TextLines<R>, pending: Option<(usize, String)>) -> RowStream<R> {
        RowStream {
            lines,
            pending,
            intervals: Intervals::new(SampleKind::Increment),
            ready: VecDeque::with_capacity(2),
            failed: false,
        }
    }

    /// The next record, each sample line parsed by `row`.
    fn next(
        &mut self,
        mut row: impl FnMut(usize, &str) -> Result<Row, FormatError>,
    ) -> Option<Result<ImuRecord, IoError>> {
        if self.failed {
            return None;
        }
        let result = self.read_next(&mut row);
        self.failed = matches!(result, Some(Err(_)));
        result
    }

    fn read_next(
        &mut self,
        row: &mut impl FnMut(usize, &str) -> Result<Row, FormatError>,
    ) -> Option<Result<ImuRecord, IoError>> {
        loop {
            if let Some(record) = self.ready.pop_front() {
                return Some(Ok(record));
            }
            let (n, line) = match self.pending.take().map(Ok).or_else(|| self.lines.next()) {
                None => return self.intervals.finish().err().map(|e| Err(e.into())),
                Some(Err(e)) => return Some(Err(e)),
                Some(Ok(l)) => l,
            };
            if skipped(&line) {
                continue;
            }
            let row = match row(n, &line) {
                Ok(row) => row,
                Err(e) => return Some(Err(e.into())),
            };
            let ready = &mut self.ready;
            if let Err(e) = self.intervals.push(row, &mut |r| ready.push_back(r)) {
                return Some(Err(e.into()));
            }
        }
    }
}

/// The three header lines of a PSINS compact SIMU log.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PsinsImuHeader {
    /// Rough initial attitude [pitch, roll, yaw], deg (PSINS: "maybe inaccurate").
    pub attitude_deg: [f64; 3],
    /// Initial velocity [east, north, up], m/s.
    pub velocity_mps: [f64; 3],
    /// Latitude, deg.
    pub latitude_deg: f64,
    /// Longitude, deg.
    pub longitude_deg: f64,
    /// Height, m.
    pub height_m: f64,
    /// Time before the first sample, s: sample k (from 1) ends at t0 + k × interval.
    pub t0_s: f64,
    /// Sampling interval, ms.
    pub interval_ms: f64,
    /// The g the accelerometer scale factors refer to, m/s².
    pub g_mps2: f64,
    /// Gyro scale factors x y z, arcsec per count.
    pub gyro_scale_arcsec: [f64; 3],
    /// Accelerometer scale factors x y z, µg·s per count.
    pub accel_scale_ug_s: [f64; 3],
}

impl PsinsImuHeader {
    /// The site and rate the header gives (no longer asked of the user).
    pub fn metadata(&self) -> CsvMetadata {
        CsvMetadata {
            latitude_deg: Some(self.latitude_deg),
            height_m: Some(self.height_m),
            rate_hz: Some(1000.0 / self.interval_ms),
        }
    }
}

/// The header lines' fields, as errors name them.
const HEADER_FIELDS: [[&str; 6]; 3] = [
    ["pitch0_deg", "roll0_deg", "yaw0_deg", "ve0", "vn0", "vu0"],
    [
        "latitude0_deg",
        "longitude0_deg",
        "height0_m",
        "t0_s",
        "interval_ms",
        "g",
    ],
    ["gf_x", "gf_y", "gf_z", "af_x", "af_y", "af_z"],
];

/// A sample line's fields, as errors name them (the seventh, the dither, is optional).
const SAMPLE_FIELDS: [&str; 7] = ["gx", "gy", "gz", "ax", "ay", "az", "dt_us"];

/// Streaming reader of the PSINS compact SIMU log (module doc): the header, then records in file
/// order, or the first syntax error with its line.
pub struct PsinsImuReader<R: BufRead> {
    stream: RowStream<R>,
    samples: SampleLines,
}

/// How a compact log's sample lines become rows: the header's scales and time base, and what the
/// lines so far fixed (their width, the count, the summed dither).
struct SampleLines {
    header: PsinsImuHeader,
    body_frame: BodyFrame,
    /// Per count: rad, m/s.
    gyro_scale: [f64; 3],
    accel_scale: [f64; 3],
    /// Fields per sample line (6, or 7 with the dither), from the first.
    width: Option<(usize, usize)>,
    /// Samples read, and the dither summed so far, µs.
    samples: u64,
    dither_us: f64,
}

impl<R: BufRead> PsinsImuReader<R> {
    /// Reads the comments and the three header lines. The increments are in the header's units;
    /// `body_frame` names the axes (PSINS's convention is RFU).
    pub fn new(reader: R, body_frame: BodyFrame) -> Result<Self, IoError> {
        let mut lines = TextLines::new(reader);
        let mut values = [[0.0; 6]; 3];
        let mut last_line = 0;
        for (k, names) in HEADER_FIELDS.iter().enumerate() {
            let (n, line) = loop {
                match lines.next() {
                    None => {
                        let msg = format!(
                            "the PSINS compact log ends before its header line {} ({})",
                            k + 1,
                            names.join(" ")
                        );
                        return Err(format_error(last_line + 1, None, &msg).into());
                    }
                    Some(line) => {
                        let (n, line) = line?;
                        last_line = n;
                        if !skipped(&line) {
                            break (n, line);
                        }
                    }
                }
            };
            let (v, _) = numbers(n, &line, names, 6..=7)?;
            if let Some(i) = v.iter().position(|x| !x.is_finite()) {
                return Err(format_error(n, Some(names[i]), "not a finite number").into());
            }
            if k == 1 {
                if v[4] <= 0.0 {
                    let msg = format!("sampling interval {} ms is not positive", v[4]);
                    return Err(format_error(n, Some(names[4]), &msg).into());
                }
                if v[5] <= 0.0 {
                    let msg = format!("g = {} m/s² is not positive", v[5]);
                    return Err(format_error(n, Some(names[5]), &msg).into());
                }
                if v[3] < 0.0 {
                    let msg = format!("t0 = {} s is negative", v[3]);
                    return Err(format_error(n, Some(names[3]), &msg).into());
                }
            }
            values[k] = v;
        }
        let [a, s, f] = values;
        let header = PsinsImuHeader {
            attitude_deg: [a[0], a[1], a[2]],
            velocity_mps: [a[3], a[4], a[5]],
            latitude_deg: s[0],
            longitude_deg: s[1],
            height_m: s[2],
            t0_s: s[3],
            interval_ms: s[4],
            g_mps2: s[5],
            gyro_scale_arcsec: [f[0], f[1], f[2]],
            accel_scale_ug_s: [f[3], f[4], f[5]],
        };
        let accel_unit = 1e-6 * header.g_mps2;
        Ok(PsinsImuReader {
            stream: RowStream::new(lines, None),
            samples: SampleLines {
                header,
                body_frame,
                gyro_scale: header.gyro_scale_arcsec.map(|x| x * ARCSEC),
                accel_scale: header.accel_scale_ug_s.map(|x| x * accel_unit),
                width: None,
                samples: 0,
                dither_us: 0.0,
            },
        })
    }

    /// The header.
    pub fn header(&self) -> PsinsImuHeader {
        self.samples.header
    }
}

impl SampleLines {
    fn row(&mut self, line_no: usize, line: &str) -> Result<Row, FormatError> {
        let (v, n) = match self.width {
            None => {
                let (v, n) = numbers(line_no, line, &SAMPLE_FIELDS, 6..=7)?;
                self.width = Some((n, line_no));
                (v, n)
            }
            Some((width, first)) => {
                let (v, n) = numbers(line_no, line, &SAMPLE_FIELDS, 0..=usize::MAX)?;
                if n != width {
                    let msg = format!(
                        "expected {width} numbers (gx gy gz ax ay az{}) as the first sample on line {first}, found {n}",
                        if width == 7 { " dt_us" } else { "" }
                    );
                    return Err(format_error(line_no, None, &msg));
                }
                (v, n)
            }
        };
        if n == 7 {
            self.dither_us += v[6];
        }
        self.samples += 1;
        let t = self.header.t0_s
            + self.samples as f64 * (self.header.interval_ms / 1000.0)
            + self.dither_us * 1e-6;
        let t_ns = match to_ns(t) {
            Some(ns) if t.is_finite() => ns,
            _ => {
                let msg = format!("sample time {t} s (t0 + k × interval + dither) is not a finite time in [0, 1.8e10] s");
                return Err(format_error(line_no, (n == 7).then_some("dt_us"), &msg));
            }
        };
        let scaled = |k: usize, scale: &[f64; 3]| [0, 1, 2].map(|i| v[k + i] * scale[i]);
        let (gyro, accel) = ImuConvention {
            body_frame: self.body_frame,
            ..ImuConvention::default()
        }
        .convert(scaled(0, &self.gyro_scale), scaled(3, &self.accel_scale));
        Ok((line_no, t_ns, gyro, accel))
    }
}

impl<R: BufRead> Iterator for PsinsImuReader<R> {
    type Item = Result<ImuRecord, IoError>;

    fn next(&mut self) -> Option<Self::Item> {
        let samples = &mut self.samples;
        self.stream.next(|n, line| samples.row(n, line))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::{AccelUnit, GyroUnit};

    fn matrix(text: &str) -> Result<Vec<ImuRecord>, IoError> {
        PsinsMatrixReader::new(text.as_bytes(), ImuConvention::default())?.collect()
    }

    #[test]
    fn the_matrix_reads_blanks_or_commas_comments_and_the_site() {
        let text = "% from PSINS\n# latitude_deg=34 rate_hz=100\n2.1e-06  -1.3e-06  6.4e-07   1.2e-04  -3.1e-05  9.7803e-02  0.01\r\n\n2.0e-06,-1.2e-06,6.5e-07,1.1e-04,-2.9e-05,9.7802e-02,0.02\n";
        let reader = PsinsMatrixReader::new(text.as_bytes(), ImuConvention::default()).unwrap();
        assert_eq!(reader.metadata().latitude_deg, Some(34.0));
        assert_eq!(reader.metadata().rate_hz, Some(100.0));
        let r: Vec<_> = reader.collect::<Result<_, _>>().unwrap();
        assert_eq!(r.len(), 2);
        assert_eq!((r[0].t_ns, r[0].dt_ns), (10_000_000, 10_000_000));
        assert_eq!((r[1].seq, r[1].t_ns), (1, 20_000_000));
        assert_eq!(r[0].kind, SampleKind::Increment);
        assert_eq!(r[0].gyro, [2.1e-06, -1.3e-06, 6.4e-07]);
        assert_eq!(r[1].accel, [1.1e-04, -2.9e-05, 9.7802e-02]);
        // A convention converts each row.
        let frd = ImuConvention {
            body_frame: BodyFrame::Frd,
            gyro_unit: GyroUnit::DegPerS,
            accel_unit: AccelUnit::G,
        };
        let c: Vec<_> = PsinsMatrixReader::new(text.as_bytes(), frd)
            .unwrap()
            .collect::<Result<_, _>>()
            .unwrap();
        assert_eq!(c[0].gyro, frd.convert(r[0].gyro, r[0].accel).0);
    }

    #[test]
    fn bad_matrix_rows_are_errors_naming_line_and_column() {
        let err = |text: &str| matrix(text).unwrap_err().to_string();
        assert_eq!(
            err("0 0 0 0 0 0 0.01\n0 0 0 0 0 0.02\n"),
            "line 2: expected 7 numbers (wm_x wm_y wm_z vm_x vm_y vm_z t), found 6"
        );
        assert_eq!(
            err("0 0 0 0 0 0 0.01\n0 0 x 0 0 0 0.02\n"),
            "line 2, column 'wm_z': 'x' is not a number"
        );
        assert!(err("0 0 0 0 0 0 NaN\n").starts_with("line 1, column 't': time NaN s"));
        assert!(err("0 0 0 0 0 0 0.01\n0 0 0 0 0 0 0.01\n").contains("does not advance"));
        assert_eq!(
            err("0 0 0 0 0 0 0.01\n"),
            "line 1: a single row has no sample interval"
        );
        // NaN data are the input policy's to count.
        let r = matrix("NaN 0 0 0 0 0 0.01\n0 0 0 0 inf 0 0.02\n").unwrap();
        assert!(r[0].gyro[0].is_nan() && r[1].accel[1].is_infinite());
        assert!(matrix("% only a comment\n").unwrap().is_empty());
    }

    const LOG: &str = "% PSINS-format SIMU log (example)\n0.0 0.0 -90.0 0.0 0.0 0.0\n34.0 108.9 380.0 0.0 10.0 9.79\n0.1 0.1 0.1 125.0 125.0 125.0\n\n0 0 2 0 0 80\n1 -1 2 1 0 80\n";

    #[test]
    fn the_compact_log_scales_counts_and_takes_the_site_and_rate() {
        let reader = PsinsImuReader::new(LOG.as_bytes(), BodyFrame::Rfu).unwrap();
        let h = reader.header();
        assert_eq!(h.attitude_deg, [0.0, 0.0, -90.0]);
        assert_eq!(
            (h.latitude_deg, h.longitude_deg, h.height_m),
            (34.0, 108.9, 380.0)
        );
        assert_eq!((h.interval_ms, h.g_mps2), (10.0, 9.79));
        let m = h.metadata();
        assert_eq!((m.latitude_deg, m.height_m), (Some(34.0), Some(380.0)));
        assert_eq!(m.rate_hz, Some(100.0));
        let r: Vec<_> = reader.collect::<Result<_, _>>().unwrap();
        assert_eq!(r.len(), 2);
        assert_eq!(
            [(r[0].t_ns, r[0].dt_ns), (r[1].t_ns, r[1].dt_ns)],
            [(10_000_000, 10_000_000), (20_000_000, 10_000_000)]
        );
        assert_eq!(r[1].gyro, [0.1 * ARCSEC, -0.1 * ARCSEC, 2.0 * 0.1 * ARCSEC]);
        let ug = 1e-6 * 9.79;
        assert_eq!(r[1].accel, [125.0 * ug, 0.0, 80.0 * (125.0 * ug)]);
        // FRD axes: the same counts renamed.
        let frd: Vec<_> = PsinsImuReader::new(LOG.as_bytes(), BodyFrame::Frd)
            .unwrap()
            .collect::<Result<_, _>>()
            .unwrap();
        assert_eq!(
            frd[1].gyro,
            [-0.1 * ARCSEC, 0.1 * ARCSEC, -2.0 * 0.1 * ARCSEC]
        );
    }

    #[test]
    fn the_dither_column_moves_the_sample_times() {
        let log = "% PSINS-format SIMU log file\n0 0 0 0 0 0 0\n34 108 0 1.5 5 9.78 0\n1 1 1 1 1 1 0\n\n0 0 0 0 0 1 0\n0 0 0 0 0 1 20\n0 0 0 0 0 1 -10\n";
        let r: Vec<_> = PsinsImuReader::new(log.as_bytes(), BodyFrame::Rfu)
            .unwrap()
            .collect::<Result<_, _>>()
            .unwrap();
        let t: Vec<u64> = r.iter().map(|r| r.t_ns).collect();
        assert_eq!(t, [1_505_000_000, 1_510_020_000, 1_515_010_000]);
    }

    #[test]
    fn bad_compact_logs_are_errors_naming_line_and_field() {
        let err = |text: &str| {
            match PsinsImuReader::new(text.as_bytes(), BodyFrame::Rfu) {
                Err(e) => e,
                Ok(r) => r.collect::<Result<Vec<_>, _>>().unwrap_err(),
            }
            .to_string()
        };
        assert_eq!(
            err("% PSINS SIMU\n0 0 0 0 0 0\n34 108 0 0 10 9.8\n"),
            "line 4: the PSINS compact log ends before its header line 3 (gf_x gf_y gf_z af_x af_y af_z)"
        );
        assert_eq!(
            err("0 0 0 0 0 0\n34 108 0 0 0 9.8\n1 1 1 1 1 1\n"),
            "line 2, column 'interval_ms': sampling interval 0 ms is not positive"
        );
        assert_eq!(
            err("0 0 0 0 0 0\n34 108 0 0 10 nan\n1 1 1 1 1 1\n"),
            "line 2, column 'g': not a finite number"
        );
        assert_eq!(
            err("0 0 0 0 0 0\n34 108 0 0 10 9.8\n1 1 1 1 1\n"),
            "line 3: expected 6 or 7 numbers (gf_x gf_y gf_z af_x af_y af_z), found 5"
        );
        let body = "0 0 0 0 0 0\n34 108 0 0 10 9.8\n1 1 1 1 1 1\n";
        assert_eq!(
            err(&format!("{body}1 2 3 4 5 6\n1 2 3 4 5\n")),
            "line 5: expected 6 numbers (gx gy gz ax ay az) as the first sample on line 4, found 5"
        );
        assert_eq!(
            err(&format!("{body}1 2 3 4 5 6\n1 2 y 4 5 6\n")),
            "line 5, column 'gz': 'y' is not a number"
        );
        assert_eq!(
            err(&format!("{body}1 2 3 4 5 6\n")),
            "line 4: a single row has no sample interval"
        );
    }
}
