//! The IMU CSV contract.
//!
//! Optional lines starting with `#`, then a header matched by column name (other columns are ignored):
//! `t,dtx,dty,dtz,dvx,dvy,dvz` (increments in rad and m/s over the interval ending at t, s) or
//! `t,gx,gy,gz,ax,ay,az` (rates in rad/s and specific force in m/s²). Body frame Right-Forward-Up.
//! A UTF-8 byte-order mark and CRLF line ends are accepted. A comment before the header may carry
//! the site and rate as `key=value` words: `latitude_deg=34 height_m=0 rate_hz=200`.
//!
//! The reader yields each row as the record a sensor stream would carry ([`ImuRecord`]: `seq` the
//! row's index from 0, `t_ns` its time to the nanosecond, `dt_ns` its interval), and judges
//! nothing but the syntax: non-finite cells, repeated or backward times and holes are passed on
//! for the input policy (`sins_align::input`) to count, exactly as when the file is streamed. The
//! interval of a row is its time minus the latest time before it (the first row takes the
//! second's); a repeated or backward time keeps the previous row's interval. So a hole shows as
//! one row with a long interval (which the policy rejects), a changed rate as a run of rows with
//! the new one, and a CSV, having no sequence numbers, never explains a hole: the policy treats
//! one as a clock fault and restarts.

use super::text::TextLines;
use super::{FormatError, IoError};
use crate::imu::{ImuSample, SampleKind};
use crate::io::recording::ImuRecord;
use std::io::{BufRead, Write};

const INCREMENT_COLUMNS: [&str; 7] = ["t", "dtx", "dty", "dtz", "dvx", "dvy", "dvz"];
const RATE_COLUMNS: [&str; 7] = ["t", "gx", "gy", "gz", "ax", "ay", "az"];

/// A parsed row: (line, t_ns, gyro, accel).
type Row = (usize, u64, [f64; 3], [f64; 3]);

/// What the comments before the header say about the recording.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CsvMetadata {
    /// `latitude_deg=` in a comment, deg.
    pub latitude_deg: Option<f64>,
    /// `height_m=`, m.
    pub height_m: Option<f64>,
    /// `rate_hz=`, Hz.
    pub rate_hz: Option<f64>,
}

impl CsvMetadata {
    /// Takes the `key=value` words of one comment line.
    fn read_comment(&mut self, comment: &str) {
        for word in comment.split_whitespace() {
            let Some((key, value)) = word.split_once('=') else {
                continue;
            };
            let Ok(value) = value.trim_end_matches(',').parse::<f64>() else {
                continue;
            };
            match key {
                "latitude_deg" => self.latitude_deg = Some(value),
                "height_m" => self.height_m = Some(value),
                "rate_hz" => self.rate_hz = Some(value),
                _ => {}
            }
        }
    }
}

/// Streaming reader of the IMU CSV: yields records in file order, or the first syntax error with its line.
pub struct ImuCsvReader<R: BufRead> {
    lines: TextLines<R>,
    line_no: usize,
    kind: SampleKind,
    metadata: CsvMetadata,
    /// Index of each of the 7 wanted columns in a row.
    index: [usize; 7],
    names: [&'static str; 7],
    width: usize,
    /// A parsed row waiting to be yielded (the second row, read to give the first its interval).
    held: Option<Row>,
    /// Latest time so far and the interval of the previous row, ns.
    latest: Option<(u64, u64)>,
    /// Rows yielded.
    seq: u64,
    failed: bool,
}

impl<R: BufRead> ImuCsvReader<R> {
    /// Reads comments and the header.
    pub fn new(reader: R) -> Result<Self, IoError> {
        let mut lines = TextLines::new(reader);
        let mut line_no = 0;
        let mut metadata = CsvMetadata::default();
        let header = loop {
            match lines.next() {
                None => return Err(format_error(line_no + 1, None, "no header line").into()),
                Some(line) => {
                    let (n, line) = line?;
                    line_no = n;
                    let trimmed = line.trim();
                    if let Some(comment) = trimmed.strip_prefix('#') {
                        metadata.read_comment(comment);
                    } else if !trimmed.is_empty() {
                        break trimmed.to_owned();
                    }
                }
            }
        };
        let cols: Vec<&str> = header.split(',').map(str::trim).collect();
        let find = |names: &[&'static str; 7]| -> Option<[usize; 7]> {
            let mut idx = [0; 7];
            for (k, n) in names.iter().enumerate() {
                idx[k] = cols.iter().position(|c| c == n)?;
            }
            Some(idx)
        };
        let (kind, index, names) = if let Some(i) = find(&INCREMENT_COLUMNS) {
            (SampleKind::Increment, i, INCREMENT_COLUMNS)
        } else if let Some(i) = find(&RATE_COLUMNS) {
            (SampleKind::Rate, i, RATE_COLUMNS)
        } else {
            return Err(format_error(
                line_no,
                None,
                &format!("header '{header}' has neither t,dtx,dty,dtz,dvx,dvy,dvz nor t,gx,gy,gz,ax,ay,az"),
            )
            .into());
        };
        Ok(ImuCsvReader {
            lines,
            line_no,
            kind,
            metadata,
            index,
            names,
            width: cols.len(),
            held: None,
            latest: None,
            seq: 0,
            failed: false,
        })
    }

    /// Rates or increments.
    pub fn kind(&self) -> SampleKind {
        self.kind
    }

    /// The site and rate the comments carry.
    pub fn metadata(&self) -> CsvMetadata {
        self.metadata
    }

    fn next_row(&mut self) -> Option<Result<Row, IoError>> {
        loop {
            let (n, line) = match self.lines.next()? {
                Ok(l) => l,
                Err(e) => return Some(Err(e)),
            };
            self.line_no = n;
            let trimmed = line.trim();
            if trimmed.is_empty() || trimmed.starts_with('#') {
                continue;
            }
            let fields: Vec<&str> = trimmed.split(',').map(str::trim).collect();
            if fields.len() != self.width {
                let msg = format!("expected {} fields, found {}", self.width, fields.len());
                return Some(Err(format_error(self.line_no, None, &msg).into()));
            }
            let mut v = [0.0; 7];
            for k in 0..7 {
                let text = fields[self.index[k]];
                match text.parse::<f64>() {
                    // Non-finite values are the input policy's to count (as on the wire); a
                    // time must be one.
                    Ok(x) if k > 0 || x.is_finite() => v[k] = x,
                    _ => {
                        let msg = format!(
                            "'{text}' is not a {}number",
                            if k == 0 { "finite " } else { "" }
                        );
                        return Some(Err(
                            format_error(self.line_no, Some(self.names[k]), &msg).into()
                        ));
                    }
                }
            }
            let Some(t_ns) = to_ns(v[0]) else {
                let msg = format!("time {} s is not in [0, 1.8e10] s", v[0]);
                return Some(Err(format_error(self.line_no, Some("t"), &msg).into()));
            };
            return Some(Ok((
                self.line_no,
                t_ns,
                [v[1], v[2], v[3]],
                [v[4], v[5], v[6]],
            )));
        }
    }

    fn record(&mut self, row: &Row, dt_ns: u64) -> ImuRecord {
        let seq = self.seq;
        self.seq += 1;
        ImuRecord {
            seq,
            t_ns: row.1,
            dt_ns,
            kind: self.kind,
            gyro: row.2,
            accel: row.3,
        }
    }
}

impl<R: BufRead> Iterator for ImuCsvReader<R> {
    type Item = Result<ImuRecord, IoError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.failed {
            return None;
        }
        let result = (|| {
            let Some((latest, interval)) = self.latest else {
                // First row: its interval is the second's.
                let first = match self.next_row()? {
                    Ok(r) => r,
                    Err(e) => return Some(Err(e)),
                };
                let second = match self.next_row() {
                    None => {
                        return Some(Err(format_error(
                            first.0,
                            None,
                            "a single row has no sample interval",
                        )
                        .into()))
                    }
                    Some(Err(e)) => return Some(Err(e)),
                    Some(Ok(r)) => r,
                };
                if second.1 <= first.1 {
                    return Some(Err(format_error(
                        second.0,
                        Some("t"),
                        &format!(
                            "time {} s does not advance past the first row's {} s, so the file has no sample interval",
                            second.1 as f64 / 1e9,
                            first.1 as f64 / 1e9
                        ),
                    )
                    .into()));
                }
                let interval = second.1 - first.1;
                self.latest = Some((first.1, interval));
                self.held = Some(second);
                return Some(Ok(self.record(&first, interval)));
            };
            let row = match self.held.take() {
                Some(r) => r,
                None => match self.next_row()? {
                    Ok(r) => r,
                    Err(e) => return Some(Err(e)),
                },
            };
            // A row's interval is its step from the latest time before it, as a sensor would
            // stamp it; a repeated or backward time has none, and keeps the previous one.
            let step = row.1.saturating_sub(latest);
            let dt_ns = if step > 0 { step } else { interval };
            self.latest = Some((latest.max(row.1), dt_ns));
            Some(Ok(self.record(&row, dt_ns)))
        })();
        if matches!(result, Some(Err(_))) {
            self.failed = true;
        }
        result
    }
}

/// Seconds to whole nanoseconds, `(t * 1e9).round()`, for a time in [0, 2^64) ns.
pub fn to_ns(t: f64) -> Option<u64> {
    let ns = (t * 1e9).round();
    // 2^64 as f64 is exact; every f64 below it converts without saturation.
    (0.0..18_446_744_073_709_551_616.0)
        .contains(&ns)
        .then_some(ns as u64)
}

fn format_error(line: usize, column: Option<&str>, message: &str) -> FormatError {
    FormatError {
        line,
        column: column.map(str::to_string),
        message: message.to_string(),
    }
}

/// Writes samples as the IMU CSV, with `comments` as leading `#` lines. Numbers are written in Rust's
/// shortest round-trip form, so reading the file back gives bit-identical values.
pub fn write_imu_csv<W: Write>(
    mut w: W,
    comments: &[String],
    kind: SampleKind,
    samples: impl IntoIterator<Item = ImuSample>,
) -> std::io::Result<()> {
    for c in comments {
        writeln!(w, "# {c}")?;
    }
    let header = match kind {
        SampleKind::Increment => INCREMENT_COLUMNS,
        SampleKind::Rate => RATE_COLUMNS,
    };
    writeln!(w, "{}", header.join(","))?;
    for s in samples {
        let (g, a) = (s.gyro, s.accel);
        writeln!(
            w,
            "{},{},{},{},{},{},{}",
            s.t, g[0], g[1], g[2], a[0], a[1], a[2]
        )?;
    }
    w.flush()
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn read(text: &str) -> Result<Vec<ImuRecord>, IoError> {
        ImuCsvReader::new(text.as_bytes())?.collect()
    }

    #[test]
    fn reads_increments_with_comments_and_reordered_columns() {
        let text = "# a comment\n#another\ndvx,dvy,dvz,t,dtx,dty,dtz,extra\n1,2,3,0.01,4,5,6,x\n1,2,3,0.02,4,5,6,y\n";
        let s = read(text).unwrap();
        assert_eq!(s.len(), 2);
        assert_eq!(s[0].kind, SampleKind::Increment);
        assert_eq!(s[1].gyro, [4.0, 5.0, 6.0]);
        assert_eq!(s[1].accel, [1.0, 2.0, 3.0]);
        assert_eq!(
            [
                (s[0].seq, s[0].t_ns, s[0].dt_ns),
                (s[1].seq, s[1].t_ns, s[1].dt_ns)
            ],
            [(0, 10_000_000, 10_000_000), (1, 20_000_000, 10_000_000)]
        );
        let sample = s[1].to_sample().unwrap();
        assert_eq!((sample.t, sample.dt), (0.02, 0.01));
    }

    #[test]
    fn reads_rates_a_byte_order_mark_crlf_and_the_site_in_a_comment() {
        let text = "\u{feff}# sim\r\n# latitude_deg=-33.5 height_m=12 rate_hz=200\r\nt,gx,gy,gz,ax,ay,az\r\n0.005,0,0,0,0,0,9.8\r\n0.010,0,0,0,0,0,9.8\r\n0.015,0,0,0,0,0,9.8\r\n";
        let reader = ImuCsvReader::new(text.as_bytes()).unwrap();
        assert_eq!(
            reader.metadata(),
            CsvMetadata {
                latitude_deg: Some(-33.5),
                height_m: Some(12.0),
                rate_hz: Some(200.0)
            }
        );
        let s: Vec<_> = reader.collect::<Result<_, _>>().unwrap();
        assert_eq!(s.len(), 3);
        assert_eq!(s[2].kind, SampleKind::Rate);
        assert_eq!(s[2].accel[2], 9.8);
    }

    #[test]
    fn dirty_rows_are_passed_on_for_the_input_policy() {
        // A NaN cell, a repeated time, a backward time, a hole of 1 h.
        let s = read(
            "t,dtx,dty,dtz,dvx,dvy,dvz\n0.005,0,0,0,0,0,0\n0.010,NaN,0,0,0,0,0\n0.010,0,0,0,0,0,0\n0.001,0,0,0,0,0,0\n0.015,0,0,0,0,0,0\n3600.015,inf,0,0,0,0,0\n3600.020,0,0,0,0,0,0\n",
        )
        .unwrap();
        let times: Vec<(u64, u64, u64)> = s.iter().map(|r| (r.seq, r.t_ns, r.dt_ns)).collect();
        const DT: u64 = 5_000_000;
        assert_eq!(
            times,
            [
                (0, DT, DT),
                (1, 2 * DT, DT),
                (2, 2 * DT, DT),
                (3, 1_000_000, DT),
                (4, 3 * DT, DT),
                (5, 3_600_015_000_000, 3_600_000_000_000),
                (6, 3_600_020_000_000, DT),
            ]
        );
        assert!(s[1].gyro[0].is_nan());
        assert_eq!(s[5].gyro[0], f64::INFINITY);
    }

    #[test]
    fn malformed_rows_are_rejected_naming_line_and_column() {
        let err = read("# c\nt,dtx,dty,dtz,dvx,dvy,dvz\n0.01,0,0,0,0,0,0\n0.02,0,abc,0,0,0,0\n")
            .unwrap_err();
        assert_eq!(
            err.to_string(),
            "line 4, column 'dty': 'abc' is not a number"
        );
        let err = read("t,dtx,dty,dtz,dvx,dvy,dvz\n0.01,0,0,0,0,0,0\n0.02,0,0\n").unwrap_err();
        assert_eq!(err.to_string(), "line 3: expected 7 fields, found 3");
        let err =
            read("t,dtx,dty,dtz,dvx,dvy,dvz\n0.02,0,0,0,0,0,0\n0.02,0,0,0,0,0,0\n").unwrap_err();
        assert!(
            err.to_string()
                .starts_with("line 3, column 't': time 0.02 s does not advance"),
            "{err}"
        );
        let err = read("t,x,y\n1,2,3\n").unwrap_err();
        assert!(err.to_string().starts_with("line 1: header"), "{err}");
        let err =
            read("t,dtx,dty,dtz,dvx,dvy,dvz\nNaN,0,0,0,0,0,0\n0.02,0,0,0,0,0,0\n").unwrap_err();
        assert_eq!(
            err.to_string(),
            "line 2, column 't': 'NaN' is not a finite number"
        );
        let err =
            read("t,dtx,dty,dtz,dvx,dvy,dvz\n-1,0,0,0,0,0,0\n0.02,0,0,0,0,0,0\n").unwrap_err();
        assert!(err.to_string().contains("time -1 s is not in"), "{err}");
    }

    #[test]
    fn a_byte_order_mark_and_crlf_line_ends_are_accepted() {
        let plain = "# c\nt,dtx,dty,dtz,dvx,dvy,dvz\n0.01,1,2,3,4,5,6\n0.02,1,2,3,4,5,6\n";
        let expected = read(plain).unwrap();
        assert_eq!(expected.len(), 2);
        for text in [
            format!("\u{feff}{plain}"),
            plain.replace('\n', "\r\n"),
            format!("\u{feff}{}", plain.replace('\n', "\r\n")),
            // The BOM before the header itself, and a last line without its end.
            "\u{feff}t,dtx,dty,dtz,dvx,dvy,dvz\r\n0.01,1,2,3,4,5,6\r\n0.02,1,2,3,4,5,6".to_owned(),
        ] {
            assert_eq!(read(&text).unwrap(), expected, "{text:?}");
        }
        // Line numbers are unchanged by either.
        let err = read(
            "\u{feff}# c\r\nt,dtx,dty,dtz,dvx,dvy,dvz\r\n0.01,0,0,0,0,0,0\r\n0.02,0,x,0,0,0,0\r\n",
        )
        .unwrap_err();
        assert_eq!(err.to_string(), "line 4, column 'dty': 'x' is not a number");
        // A BOM anywhere else is not ignored.
        let err = read("\n\u{feff}t,dtx,dty,dtz,dvx,dvy,dvz\n").unwrap_err();
        assert!(err.to_string().starts_with("line 2: header"), "{err}");
    }

    #[test]
    fn written_files_read_back_bit_identical() {
        let samples: Vec<_> = (1..=5)
            .map(|k| ImuSample {
                t: k as f64 * 0.005,
                dt: 0.005,
                kind: SampleKind::Increment,
                gyro: Vector3::new(1e-9 * k as f64, -std::f64::consts::PI, 1.0 / 3.0),
                accel: Vector3::new(0.1, 0.2, 0.049_012_345_678_901_23),
            })
            .collect();
        let mut buf = Vec::new();
        write_imu_csv(
            &mut buf,
            &["scenario test".into()],
            SampleKind::Increment,
            samples.clone(),
        )
        .unwrap();
        let back = read(std::str::from_utf8(&buf).unwrap()).unwrap();
        for (a, b) in samples.iter().zip(&back) {
            let b = b.to_sample().unwrap();
            assert_eq!((a.t, a.gyro, a.accel), (b.t, b.gyro, b.accel));
        }
    }
}
