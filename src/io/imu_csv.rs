//! The IMU CSV contract.
//!
//! Optional lines starting with `#`, then a header matched by column name (other columns are ignored):
//! `t,dtx,dty,dtz,dvx,dvy,dvz` (increments in rad and m/s over the interval ending at t, s) or
//! `t,gx,gy,gz,ax,ay,az` (rates in rad/s and specific force in m/s²). Body frame Right-Forward-Up.
//! The interval of a row is its time minus the previous row's; the first row takes the second's interval.
//! Lines end in LF or CRLF; a UTF-8 byte-order mark at the start of the file is ignored.

use super::text::TextLines;
use super::{FormatError, IoError};
use crate::imu::{ImuSample, SampleKind};
use nalgebra::Vector3;
use std::io::{BufRead, Write};

const INCREMENT_COLUMNS: [&str; 7] = ["t", "dtx", "dty", "dtz", "dvx", "dvy", "dvz"];
const RATE_COLUMNS: [&str; 7] = ["t", "gx", "gy", "gz", "ax", "ay", "az"];

/// A parsed row: (line, t, gyro, accel).
type Row = (usize, f64, Vector3<f64>, Vector3<f64>);

/// Streaming reader of the IMU CSV: yields samples in file order, or the first error with its line.
pub struct ImuCsvReader<R: BufRead> {
    lines: TextLines<R>,
    line_no: usize,
    kind: SampleKind,
    /// Index of each of the 7 wanted columns in a row.
    index: [usize; 7],
    names: [&'static str; 7],
    width: usize,
    /// A parsed row waiting for its interval: (line, t, gyro, accel).
    held: Option<Row>,
    /// Time of the previous row, s.
    last: Option<f64>,
    failed: bool,
}

impl<R: BufRead> ImuCsvReader<R> {
    /// Reads comments and the header.
    pub fn new(reader: R) -> Result<Self, IoError> {
        let mut lines = TextLines::new(reader);
        let mut line_no = 0;
        let header = loop {
            match lines.next() {
                None => return Err(format_error(line_no + 1, None, "no header line").into()),
                Some(line) => {
                    let (n, line) = line?;
                    line_no = n;
                    let trimmed = line.trim();
                    if !(trimmed.is_empty() || trimmed.starts_with('#')) {
                        break line;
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
            index,
            names,
            width: cols.len(),
            held: None,
            last: None,
            failed: false,
        })
    }

    /// Rates or increments.
    pub fn kind(&self) -> SampleKind {
        self.kind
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
                    Ok(x) if x.is_finite() => v[k] = x,
                    _ => {
                        let msg = format!("'{text}' is not a finite number");
                        return Some(Err(
                            format_error(self.line_no, Some(self.names[k]), &msg).into()
                        ));
                    }
                }
            }
            return Some(Ok((
                self.line_no,
                v[0],
                Vector3::new(v[1], v[2], v[3]),
                Vector3::new(v[4], v[5], v[6]),
            )));
        }
    }

    /// The sample ending at `t` (s) after `previous` (s): times are taken to the nanosecond, the way a
    /// sensor stream carries them (`t_ns`, `dt_ns`), so a file aligned offline and the same file
    /// replayed through the daemon are the same numbers.
    fn sample(&self, t: f64, previous: f64, gyro: Vector3<f64>, accel: Vector3<f64>) -> ImuSample {
        let (t_ns, prev_ns) = (to_ns(t), to_ns(previous));
        ImuSample {
            t: t_ns / 1e9,
            dt: (t_ns - prev_ns) / 1e9,
            kind: self.kind,
            gyro,
            accel,
        }
    }
}

impl<R: BufRead> Iterator for ImuCsvReader<R> {
    type Item = Result<ImuSample, IoError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.failed {
            return None;
        }
        let result = (|| {
            if self.last.is_none() {
                // First row: hold it until the second gives the interval.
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
                if to_ns(second.1) <= to_ns(first.1) {
                    return Some(Err(format_error(
                        second.0,
                        Some("t"),
                        &format!("time {} does not advance past {}", second.1, first.1),
                    )
                    .into()));
                }
                // The first row takes the second's interval.
                let before_first = first.1 - (to_ns(second.1) - to_ns(first.1)) / 1e9;
                let sample = self.sample(first.1, before_first, first.2, first.3);
                self.held = Some(second);
                self.last = Some(first.1);
                return Some(Ok(sample));
            }
            let row = match self.held.take() {
                Some(r) => r,
                None => match self.next_row()? {
                    Ok(r) => r,
                    Err(e) => return Some(Err(e)),
                },
            };
            let prev_t = self.last?;
            if to_ns(row.1) <= to_ns(prev_t) {
                return Some(Err(format_error(
                    row.0,
                    Some("t"),
                    &format!("time {} does not advance past {prev_t}", row.1),
                )
                .into()));
            }
            self.last = Some(row.1);
            Some(Ok(self.sample(row.1, prev_t, row.2, row.3)))
        })();
        if matches!(result, Some(Err(_))) {
            self.failed = true;
        }
        result
    }
}

/// Seconds to whole nanoseconds (as f64, exact below 2^53 ns ≈ 104 days).
fn to_ns(t: f64) -> f64 {
    (t * 1e9).round()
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

    fn read(text: &str) -> Result<Vec<ImuSample>, IoError> {
        ImuCsvReader::new(text.as_bytes())?.collect()
    }

    #[test]
    fn reads_increments_with_comments_and_reordered_columns() {
        let text = "# a comment\n#another\ndvx,dvy,dvz,t,dtx,dty,dtz,extra\n1,2,3,0.01,4,5,6,x\n1,2,3,0.02,4,5,6,y\n";
        let s = read(text).unwrap();
        assert_eq!(s.len(), 2);
        assert_eq!(s[0].kind, SampleKind::Increment);
        assert_eq!(s[1].gyro, Vector3::new(4.0, 5.0, 6.0));
        assert_eq!(s[1].accel, Vector3::new(1.0, 2.0, 3.0));
        assert_eq!((s[0].t, s[0].dt, s[1].t, s[1].dt), (0.01, 0.01, 0.02, 0.01));
    }

    #[test]
    fn reads_rates() {
        let s = read(
            "t,gx,gy,gz,ax,ay,az\n0.005,0,0,0,0,0,9.8\n0.010,0,0,0,0,0,9.8\n0.015,0,0,0,0,0,9.8\n",
        )
        .unwrap();
        assert_eq!(s.len(), 3);
        assert_eq!(s[2].kind, SampleKind::Rate);
    }

    #[test]
    fn malformed_rows_are_rejected_naming_line_and_column() {
        let err = read("# c\nt,dtx,dty,dtz,dvx,dvy,dvz\n0.01,0,0,0,0,0,0\n0.02,0,abc,0,0,0,0\n")
            .unwrap_err();
        assert_eq!(
            err.to_string(),
            "line 4, column 'dty': 'abc' is not a finite number"
        );
        let err = read("t,dtx,dty,dtz,dvx,dvy,dvz\n0.01,0,0,0,0,0,0\n0.02,0,0\n").unwrap_err();
        assert_eq!(err.to_string(), "line 3: expected 7 fields, found 3");
        let err = read(
            "t,dtx,dty,dtz,dvx,dvy,dvz\n0.01,0,0,0,0,0,0\n0.02,0,0,0,0,0,0\n0.02,0,0,0,0,0,0\n",
        )
        .unwrap_err();
        assert!(
            err.to_string()
                .starts_with("line 4, column 't': time 0.02 does not advance"),
            "{err}"
        );
        let err = read("t,x,y\n1,2,3\n").unwrap_err();
        assert!(err.to_string().starts_with("line 1: header"), "{err}");
        let err =
            read("t,dtx,dty,dtz,dvx,dvy,dvz\n0.01,NaN,0,0,0,0,0\n0.02,0,0,0,0,0,0\n").unwrap_err();
        assert_eq!(
            err.to_string(),
            "line 2, column 'dtx': 'NaN' is not a finite number"
        );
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
        assert_eq!(
            err.to_string(),
            "line 4, column 'dty': 'x' is not a finite number"
        );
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
            assert_eq!((a.t, a.gyro, a.accel), (b.t, b.gyro, b.accel));
        }
    }
}
