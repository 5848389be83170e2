//! The IMU CSV contract.
//!
//! Optional lines starting with `#`, then a header matched by column name (other columns are ignored):
//! `t,dtx,dty,dtz,dvx,dvy,dvz` (increments in rad and m/s over the interval ending at t, s) or
//! `t,gx,gy,gz,ax,ay,az` (rates in rad/s and specific force in m/s²). Body frame Right-Forward-Up,
//! unless the reader is told another convention ([`ImuCsvReader::with_convention`]: FRD or FLU
//! axes, °/s, °/h, g), which it converts each row from as it parses it.
//! Names match whatever their case. Cells are separated by commas, or, in a file whose header has
//! no comma, by semicolons or tabs (as the header's are).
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

use super::convention::ImuConvention;
use super::text::TextLines;
use super::{FormatError, IoError};
use crate::imu::{ImuSample, SampleKind};
use crate::io::recording::ImuRecord;
use std::io::{BufRead, Read, Write};

const INCREMENT_COLUMNS: [&str; 7] = ["t", "dtx", "dty", "dtz", "dvx", "dvy", "dvz"];
const RATE_COLUMNS: [&str; 7] = ["t", "gx", "gy", "gz", "ax", "ay", "az"];

/// A parsed row: (line, t_ns, gyro, accel), in body RFU and SI units.
pub(crate) type Row = (usize, u64, [f64; 3], [f64; 3]);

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
    pub(crate) fn read_comment(&mut self, comment: &str) {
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

/// How the rows of one file are laid out, from its header.
#[derive(Debug, Clone, Copy)]
struct Layout {
    kind: SampleKind,
    /// Index of each of the 7 wanted columns in a row.
    index: [usize; 7],
    /// The same as (column index, wanted column) in the order of the row.
    by_field: [(usize, usize); 7],
    names: [&'static str; 7],
    width: usize,
    /// The byte between cells: `,`, or `;` or a tab where the header has no comma.
    delimiter: u8,
    /// How the gyro and accelerometer cells are logged.
    convention: ImuConvention,
}

/// Reads the comments and the header: the header's line number, the layout and the metadata.
fn read_header<R: BufRead>(
    lines: &mut TextLines<R>,
) -> Result<(usize, Layout, CsvMetadata), IoError> {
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
    let delimiter = [b',', b';', b'\t']
        .into_iter()
        .find(|&d| header.as_bytes().contains(&d))
        .unwrap_or(b',');
    let cols: Vec<&str> = header.split(char::from(delimiter)).map(str::trim).collect();
    let find = |names: &[&'static str; 7]| -> Option<[usize; 7]> {
        let mut idx = [0; 7];
        for (k, n) in names.iter().enumerate() {
            idx[k] = cols.iter().position(|c| c.eq_ignore_ascii_case(n))?;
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
            &format!(
                "header '{header}' has neither t,dtx,dty,dtz,dvx,dvy,dvz nor t,gx,gy,gz,ax,ay,az"
            ),
        )
        .into());
    };
    let mut by_field: [(usize, usize); 7] = std::array::from_fn(|k| (index[k], k));
    by_field.sort_unstable();
    let layout = Layout {
        kind,
        index,
        by_field,
        names,
        width: cols.len(),
        delimiter,
        convention: ImuConvention::default(),
    };
    Ok((line_no, layout, metadata))
}

impl Layout {
    /// One line after the header: `None` for a blank line or a comment, else its row or the
    /// syntax error naming line `line_no` (and the column).
    fn parse_line(&self, line_no: usize, line: &str) -> Option<Result<Row, FormatError>> {
        let trimmed = trim(line);
        if trimmed.is_empty() || trimmed.starts_with('#') {
            return None;
        }
        let v = match self.plain_values(trimmed.as_bytes()) {
            Some(v) => v,
            None => match self.checked_values(line_no, trimmed) {
                Ok(v) => v,
                Err(e) => return Some(Err(e)),
            },
        };
        let Some(t_ns) = to_ns(v[0]) else {
            let msg = format!("time {} s is not in [0, 1.8e10] s", v[0]);
            return Some(Err(format_error(line_no, Some("t"), &msg)));
        };
        let (gyro, accel) = self
            .convention
            .convert([v[1], v[2], v[3]], [v[4], v[5], v[6]]);
        Some(Ok((line_no, t_ns, gyro, accel)))
    }

    /// The wanted values of a line in one pass when every wanted cell is a plain finite number
    /// running from delimiter to delimiter (no spaces, no `inf` or `NaN`) and the line has
    /// `width` cells, as a logger writes them; `None` sends the line to [`Self::checked_values`],
    /// which takes every other form and names what is wrong. Both give the correctly rounded
    /// float of a cell's text, so the values are the same either way.
    fn plain_values(&self, bytes: &[u8]) -> Option<[f64; 7]> {
        let mut v = [0.0; 7];
        let wanted = &self.by_field;
        let (mut field, mut at, mut next) = (0, 0, 0);
        loop {
            if next < wanted.len() && wanted[next].0 == field {
                let (x, len): (f64, usize) = fast_float2::parse_partial(&bytes[at..]).ok()?;
                at += len;
                if len == 0 || !x.is_finite() || bytes.get(at).is_some_and(|&b| b != self.delimiter)
                {
                    return None;
                }
                v[wanted[next].1] = x;
                next += 1;
            } else {
                at = bytes[at..]
                    .iter()
                    .position(|&b| b == self.delimiter)
                    .map_or(bytes.len(), |i| at + i);
            }
            field += 1;
            if at == bytes.len() {
                break;
            }
            at += 1;
        }
        (next == wanted.len() && field == self.width).then_some(v)
    }

    /// The wanted values of a line, each cell trimmed and parsed on its own, or the syntax error
    /// naming line `line_no` (and the column).
    fn checked_values(&self, line_no: usize, trimmed: &str) -> Result<[f64; 7], FormatError> {
        // The wanted cells by column, without collecting the row (no allocation per line).
        let mut cells = [""; 7];
        let mut fields = 0;
        let bytes = trimmed.as_bytes();
        let mut start = 0;
        loop {
            // A plain scan: fields are short, and the delimiter is one ASCII byte, so every
            // cut is a char boundary.
            let end = bytes[start..]
                .iter()
                .position(|&b| b == self.delimiter)
                .map_or(bytes.len(), |i| start + i);
            for (k, &i) in self.index.iter().enumerate() {
                if i == fields {
                    cells[k] = trim(&trimmed[start..end]);
                }
            }
            fields += 1;
            if end == bytes.len() {
                break;
            }
            start = end + 1;
        }
        if fields != self.width {
            let msg = format!("expected {} fields, found {fields}", self.width);
            return Err(format_error(line_no, None, &msg));
        }
        let mut v = [0.0; 7];
        for (k, text) in cells.iter().enumerate() {
            match text.parse::<f64>() {
                // Non-finite values are the input policy's to count (as on the wire); a
                // time must be one.
                Ok(x) if k > 0 || x.is_finite() => v[k] = x,
                _ => {
                    let msg = format!(
                        "'{text}' is not a {}number",
                        if k == 0 { "finite " } else { "" }
                    );
                    return Err(format_error(line_no, Some(self.names[k]), &msg));
                }
            }
        }
        Ok(v)
    }
}

/// `text` without leading and trailing whitespace, as [`str::trim`] gives it; a cell that
/// starts and ends in a printable ASCII byte, as nearly every one does, is taken as it is
/// without decoding its ends as chars.
fn trim(text: &str) -> &str {
    let bytes = text.as_bytes();
    match (bytes.first(), bytes.last()) {
        (Some(a), Some(b)) if a.is_ascii_graphic() && b.is_ascii_graphic() => text,
        _ => text.trim(),
    }
}

/// The interval rule of the module doc, applied to the parsed rows in file order: turns rows
/// into records (`seq` from 0, `dt_ns`). Cheap and sequential: it depends on the previous row.
#[derive(Debug, Clone)]
pub(crate) struct Intervals {
    kind: SampleKind,
    /// The first row, held until the second gives it its interval.
    first: Option<Row>,
    /// Latest time so far and the interval of the previous row, ns.
    latest: Option<(u64, u64)>,
    /// Records made.
    seq: u64,
}

impl Intervals {
    pub(crate) fn new(kind: SampleKind) -> Intervals {
        Intervals {
            kind,
            first: None,
            latest: None,
            seq: 0,
        }
    }

    /// The next row in file order; its records (none for the first row, two for the second)
    /// go to `out`.
    pub(crate) fn push(
        &mut self,
        row: Row,
        out: &mut impl FnMut(ImuRecord),
    ) -> Result<(), FormatError> {
        let Some((latest, interval)) = self.latest else {
            let Some(first) = self.first.take() else {
                self.first = Some(row);
                return Ok(());
            };
            if row.1 <= first.1 {
                return Err(format_error(
                    row.0,
                    Some("t"),
                    &format!(
                        "time {} s does not advance past the first row's {} s, so the file has no sample interval",
                        row.1 as f64 / 1e9,
                        first.1 as f64 / 1e9
                    ),
                ));
            }
            // The first row's interval is the second's.
            let interval = row.1 - first.1;
            self.latest = Some((first.1, interval));
            out(self.record(&first, interval));
            return self.push(row, out);
        };
        // A row's interval is its step from the latest time before it, as a sensor would stamp
        // it; a repeated or backward time has none, and keeps the previous one.
        let step = row.1.saturating_sub(latest);
        let dt_ns = if step > 0 { step } else { interval };
        self.latest = Some((latest.max(row.1), dt_ns));
        out(self.record(&row, dt_ns));
        Ok(())
    }

    /// After the last row: a file of a single row has no sample interval.
    pub(crate) fn finish(&mut self) -> Result<(), FormatError> {
        match self.first.take() {
            Some(first) => Err(format_error(
                first.0,
                None,
                "a single row has no sample interval",
            )),
            None => Ok(()),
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

/// Streaming reader of the IMU CSV: yields records in file order, or the first syntax error with its line.
pub struct ImuCsvReader<R: BufRead> {
    lines: TextLines<R>,
    layout: Layout,
    metadata: CsvMetadata,
    intervals: Intervals,
    /// Records made but not yet yielded (the second row makes two).
    ready: std::collections::VecDeque<ImuRecord>,
    failed: bool,
}

impl<R: BufRead> ImuCsvReader<R> {
    /// Reads comments and the header.
    pub fn new(reader: R) -> Result<Self, IoError> {
        let mut lines = TextLines::new(reader);
        let (_, layout, metadata) = read_header(&mut lines)?;
        Ok(ImuCsvReader {
            lines,
            layout,
            metadata,
            intervals: Intervals::new(layout.kind),
            ready: std::collections::VecDeque::with_capacity(2),
            failed: false,
        })
    }

    /// Rates or increments.
    pub fn kind(&self) -> SampleKind {
        self.layout.kind
    }

    /// Reads the rows as logged in `convention` (axes, units), converting each to body RFU, SI.
    pub fn with_convention(mut self, convention: ImuConvention) -> Self {
        self.layout.convention = convention;
        self
    }

    /// The site and rate the comments carry.
    pub fn metadata(&self) -> CsvMetadata {
        self.metadata
    }

    /// The next record, reading as many lines as that takes; `None` at the end of the input.
    fn read_next(&mut self) -> Option<Result<ImuRecord, IoError>> {
        loop {
            if let Some(record) = self.ready.pop_front() {
                return Some(Ok(record));
            }
            let Some(line) = self.lines.next() else {
                return self.intervals.finish().err().map(|e| Err(e.into()));
            };
            let (n, line) = match line {
                Ok(l) => l,
                Err(e) => return Some(Err(e)),
            };
            let row = match self.layout.parse_line(n, &line) {
                None => continue,
                Some(Ok(row)) => row,
                Some(Err(e)) => return Some(Err(e.into())),
            };
            let ready = &mut self.ready;
            if let Err(e) = self.intervals.push(row, &mut |r| ready.push_back(r)) {
                return Some(Err(e.into()));
            }
        }
    }
}

impl<R: BufRead> Iterator for ImuCsvReader<R> {
    type Item = Result<ImuRecord, IoError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.failed {
            return None;
        }
        let result = self.read_next();
        if matches!(result, Some(Err(_))) {
            self.failed = true;
        }
        result
    }
}

/// The IMU CSV read in chunks of whole lines, to be parsed on several threads: the same records
/// and the same first error as [`ImuCsvReader`] on the same bytes.
///
/// [`ImuCsvChunks::new`] reads the comments and the header, [`next_chunk`](ImuCsvChunks::next_chunk)
/// reads the next run of whole lines into a buffer the caller owns (and reuses: a file of any
/// length is read in bounded memory), [`CsvParser::parse`] parses one chunk (on any thread), and
/// [`ImuCsvChunks::intervals`] then turns the parsed chunks, taken in file order, into records
/// ([`CsvIntervals::records`]): the interval rule depends on the previous row, so it runs after
/// the parallel parse, sequentially (it is cheap).
#[derive(Debug)]
pub struct ImuCsvChunks<R: BufRead> {
    reader: R,
    /// Line number of the body's first line.
    first_line: usize,
    layout: Layout,
    metadata: CsvMetadata,
    /// The start of a line that the last chunk read ended in the middle of.
    carry: Vec<u8>,
}

/// Parses the lines of a chunk of an [`ImuCsvChunks`] file (its layout and convention).
#[derive(Debug, Clone, Copy)]
pub struct CsvParser {
    layout: Layout,
}

/// The rows of one chunk, up to its first error; line numbers counted from the chunk's start
/// until [`CsvIntervals::records`] places the chunk in the file.
#[derive(Debug)]
pub struct CsvRows {
    rows: Vec<Row>,
    error: Option<FormatError>,
    /// Lines in the chunk.
    lines: usize,
}

/// Places parsed chunks in the file, in order, and applies the interval rule
/// ([`ImuCsvChunks::intervals`]).
#[derive(Debug, Clone)]
pub struct CsvIntervals {
    intervals: Intervals,
    /// Line number of the next chunk's first line.
    next_line: usize,
    failed: bool,
}

impl<R: BufRead> ImuCsvChunks<R> {
    /// Reads the comments and the header from `reader`, which is left at the body's first line.
    pub fn new(mut reader: R) -> Result<ImuCsvChunks<R>, IoError> {
        let (header_line, layout, metadata) = read_header(&mut TextLines::new(&mut reader))?;
        Ok(ImuCsvChunks {
            reader,
            first_line: header_line + 1,
            layout,
            metadata,
            carry: Vec::new(),
        })
    }

    /// The site and rate the comments carry.
    pub fn metadata(&self) -> CsvMetadata {
        self.metadata
    }

    /// Parses the rows as logged in `convention` (axes, units), converting each to body RFU,
    /// SI, exactly as [`ImuCsvReader::with_convention`] does.
    pub fn with_convention(mut self, convention: ImuConvention) -> Self {
        self.layout.convention = convention;
        self
    }

    /// The parser of this file's chunks.
    pub fn parser(&self) -> CsvParser {
        CsvParser {
            layout: self.layout,
        }
    }

    /// The interval rule over the chunks' rows, to be fed in file order.
    pub fn intervals(&self) -> CsvIntervals {
        CsvIntervals {
            intervals: Intervals::new(self.layout.kind),
            next_line: self.first_line,
            failed: false,
        }
    }

    /// Reads the next whole lines, about `bytes` of them (more if one line is longer), into
    /// `chunk` (cleared first; its capacity is reused). `false` at the end of the file, with
    /// `chunk` empty.
    pub fn next_chunk(&mut self, chunk: &mut Vec<u8>, bytes: usize) -> Result<bool, IoError> {
        chunk.clear();
        chunk.append(&mut self.carry);
        loop {
            // Up to `bytes` in all; past it (one long line), another `bytes` at a time.
            let wanted = match bytes.checked_sub(chunk.len()) {
                Some(rest) if rest > 0 => rest,
                _ => bytes.max(1),
            };
            let before = chunk.len();
            let read = (&mut self.reader).take(wanted as u64).read_to_end(chunk)?;
            if read == 0 {
                // The end of the file: the last line needs no line end.
                return Ok(!chunk.is_empty());
            }
            if chunk.len() >= bytes {
                // Lines end at the last `\n`; what follows it starts the next chunk.
                if let Some(end) = chunk[before..].iter().rposition(|&b| b == b'\n') {
                    self.carry.extend_from_slice(&chunk[before + end + 1..]);
                    chunk.truncate(before + end + 1);
                    return Ok(true);
                }
            }
        }
    }
}

impl CsvParser {
    /// Parses `chunk`'s lines (from [`ImuCsvChunks::next_chunk`]) as [`ImuCsvReader`] does
    /// (line ends, UTF-8, blank lines and comments, cells), up to the first error.
    pub fn parse(&self, chunk: &[u8]) -> CsvRows {
        let mut rows = Vec::with_capacity(chunk.len() / 64);
        let mut lines = 0;
        let mut error = None;
        // UTF-8 checked once for the chunk; line by line only to name a bad line.
        let text = std::str::from_utf8(chunk).ok();
        let mut at = 0;
        for bytes in chunk.split_inclusive(|&b| b == b'\n') {
            lines += 1;
            let start = at;
            at += bytes.len();
            let bytes = bytes.strip_suffix(b"\n").unwrap_or(bytes);
            let bytes = bytes.strip_suffix(b"\r").unwrap_or(bytes);
            let checked = match text {
                // Cut at ASCII line ends, so at char boundaries.
                Some(text) => Ok(&text[start..start + bytes.len()]),
                None => std::str::from_utf8(bytes),
            };
            let line = match checked {
                Ok(line) => line,
                Err(e) => {
                    let msg = format!("not UTF-8 text (byte {})", e.valid_up_to() + 1);
                    error = Some(format_error(lines - 1, None, &msg));
                    break;
                }
            };
            match self.layout.parse_line(lines - 1, line) {
                None => {}
                Some(Ok(row)) => rows.push(row),
                Some(Err(e)) => {
                    error = Some(e);
                    break;
                }
            }
        }
        CsvRows { rows, error, lines }
    }
}

impl CsvIntervals {
    /// The records of the next chunk in file order, appended to `out`; the chunk's error, or
    /// the interval rule's, ends the file (later chunks give nothing).
    pub fn records(&mut self, chunk: CsvRows, out: &mut Vec<ImuRecord>) -> Result<(), IoError> {
        if self.failed {
            return Ok(());
        }
        let base = self.next_line;
        self.next_line += chunk.lines;
        let result = (|| {
            for (line, t_ns, gyro, accel) in chunk.rows {
                self.intervals
                    .push((base + line, t_ns, gyro, accel), &mut |r| out.push(r))?;
            }
            match chunk.error {
                Some(mut e) => {
                    e.line += base;
                    Err(e)
                }
                None => Ok(()),
            }
        })();
        self.failed = result.is_err();
        Ok(result?)
    }

    /// After the last chunk: a file of a single row has no sample interval.
    pub fn finish(&mut self) -> Result<(), IoError> {
        if self.failed {
            return Ok(());
        }
        Ok(self.intervals.finish()?)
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

pub(crate) fn format_error(line: usize, column: Option<&str>, message: &str) -> FormatError {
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
    fn trims_as_str_trim_does() {
        let pieces = [
            "", "1.5", " ", "\t", "\u{a0}", "\u{2003}", "é", "#", "-", "\r",
        ];
        for a in pieces {
            for b in pieces {
                for c in pieces {
                    let text = format!("{a}{b}{c}");
                    assert_eq!(trim(&text), text.trim(), "{text:?}");
                }
            }
        }
    }

    /// The one-pass path either declines a line or gives exactly the values (to the bit) the
    /// cell-by-cell path gives it, over random rows of numbers in every form a logger or an
    /// editor might write (and some no number has), in reordered layouts with an extra column;
    /// and it takes the plain rows `simulate` writes, so it is the path such files take.
    #[test]
    fn the_one_pass_values_are_the_checked_ones_or_none() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(21);
        let forms = [
            "1", "-0", "+2.5", "1.", ".5", "-.5", "1e5", "1E-5", "1.e3", "2.5e+300", "1e400",
            "-1e-400", "inf", "-inf", "NaN", "nan", "infinity", "", " 1.5", "1.5 ", "1,5", "x",
            "1e", "e5", "--1", "0x10", "1_0", "0.1.2", "١", "1.5\t",
        ];
        let headers = [
            "t,dtx,dty,dtz,dvx,dvy,dvz",
            "dvx,extra,dvy,dvz,t,dtx,dty,dtz",
        ];
        let mut taken = 0;
        for header in headers {
            let text = format!("{header}\n");
            let mut lines = TextLines::new(text.as_bytes());
            let (_, layout, _) = read_header(&mut lines).unwrap();
            for _ in 0..20_000 {
                let cells: Vec<String> = (0..layout.width)
                    .map(|_| match rng.gen_range(0..4) {
                        0 => forms[rng.gen_range(0..forms.len())].to_string(),
                        1 => format!("{}", rng.gen::<f64>() * 10f64.powi(rng.gen_range(-30..30))),
                        2 => format!("{:.9}", rng.gen_range(-1.0..1.0)),
                        _ => format!("{:e}", f64::from_bits(rng.gen::<u64>() >> 2)),
                    })
                    .collect();
                let line = cells.join(",");
                let trimmed = trim(&line);
                if let Some(v) = layout.plain_values(trimmed.as_bytes()) {
                    taken += 1;
                    let checked = layout.checked_values(1, trimmed).unwrap();
                    assert_eq!(v.map(f64::to_bits), checked.map(f64::to_bits), "{line}");
                }
            }
        }
        assert!(taken > 1_000, "the one-pass path took {taken} rows");
        let mut plain = Vec::new();
        let sample = ImuSample {
            t: 0.005,
            dt: 0.005,
            kind: SampleKind::Increment,
            gyro: Vector3::new(3.489878762162186e-4, -3.3244390237158807e-4, 1.7e-6),
            accel: Vector3::new(
                1.6982403018763856e-3,
                8.658329492203083e-4,
                4.895538269495687e-2,
            ),
        };
        write_imu_csv(&mut plain, &[], SampleKind::Increment, [sample]).unwrap();
        let text = String::from_utf8(plain).unwrap();
        let mut lines = TextLines::new(text.as_bytes());
        let (_, layout, _) = read_header(&mut lines).unwrap();
        let row = text.lines().last().unwrap();
        assert!(layout.plain_values(row.as_bytes()).is_some(), "{row}");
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
    fn semicolons_tabs_and_upper_case_names_read_as_the_comma_file() {
        let plain = "t,dtx,dty,dtz,dvx,dvy,dvz\n0.01,1,2,3,4,5,6\n0.02,1.5,2,3,4,5,-6\n";
        let want = read(plain).unwrap();
        for (from, to) in [(",", ";"), (",", "\t"), (",", " ; ")] {
            let text = plain.replace(from, to).replacen("t;", "T;", 1);
            assert_eq!(read(&text).unwrap(), want, "{text:?}");
            assert_eq!(
                read_in_chunks(text.as_bytes(), 7).unwrap(),
                want,
                "{text:?}"
            );
        }
        let upper = plain.replacen("t,dtx,dty", "T, DTX,Dty", 1);
        assert_eq!(read(&upper).unwrap(), want);
        // A comma in a semicolon file is a cell that is not a number (a decimal comma), named.
        let err = read("t;dtx;dty;dtz;dvx;dvy;dvz\n0.01;1,5;2;3;4;5;6\n").unwrap_err();
        assert!(
            err.to_string()
                .contains("column 'dtx': '1,5' is not a number"),
            "{err}"
        );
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

    /// Every record and the first error of the parallel path, in chunks of about `n` bytes.
    fn read_in_chunks(bytes: &[u8], n: usize) -> Result<Vec<ImuRecord>, IoError> {
        read_in_chunks_as(bytes, n, ImuConvention::default())
    }

    fn read_in_chunks_as(
        bytes: &[u8],
        n: usize,
        convention: ImuConvention,
    ) -> Result<Vec<ImuRecord>, IoError> {
        let mut csv = ImuCsvChunks::new(bytes)?.with_convention(convention);
        let (parser, mut intervals) = (csv.parser(), csv.intervals());
        let mut out = Vec::new();
        let mut chunk = Vec::new();
        while csv.next_chunk(&mut chunk, n)? {
            intervals.records(parser.parse(&chunk), &mut out)?;
        }
        intervals.finish()?;
        Ok(out)
    }

    #[test]
    fn chunks_parsed_apart_give_the_streaming_readers_records_and_errors() {
        let texts: [&[u8]; 8] = [
            b"# c\nt,dtx,dty,dtz,dvx,dvy,dvz\n0.01,1,2,3,4,5,6\n\n# mid\n0.02,1,2,3,4,5,6\n0.03,1,2,3,4,5,6\n0.02,1,2,3,4,5,6\n0.10,1,2,3,4,5,6\n0.105,NaN,2,3,4,5,6\n",
            "\u{feff}# latitude_deg=3\r\nt,gx,gy,gz,ax,ay,az\r\n0.005,0,0,0,0,0,9.8\r\n0.010,0,0,0,0,0,9.8\r\n0.015,0,0,0,0,0,9.8".as_bytes(),
            b"t,dtx,dty,dtz,dvx,dvy,dvz\n0.01,0,0,0,0,0,0\n0.02,0,0,0,0,0,0\n0.03,0,abc,0,0,0,0\n0.04,0,0,0,0,0,0\n",
            b"t,dtx,dty,dtz,dvx,dvy,dvz\n0.01,0,0,0,0,0,0\n0.02,0,0\n",
            b"t,dtx,dty,dtz,dvx,dvy,dvz\n0.02,0,0,0,0,0,0\n\n0.02,0,0,0,0,0,0\n",
            b"t,dtx,dty,dtz,dvx,dvy,dvz\n0.02,0,0,0,0,0,0\n\n",
            b"t,dtx,dty,dtz,dvx,dvy,dvz\n",
            b"t,dtx,dty,dtz,dvx,dvy,dvz\n0.01,0,0,0,0,0,0\n0.02,0,0,0,0,0,0\n\xff\n",
        ];
        for bytes in texts {
            let streamed: Result<Vec<ImuRecord>, IoError> =
                ImuCsvReader::new(bytes).and_then(|r| r.collect());
            for n in [1, 2, 3, 5, 8, 13, 40, 1 << 20] {
                let chunked = read_in_chunks(bytes, n);
                let text = String::from_utf8_lossy(bytes);
                match (&streamed, &chunked) {
                    // Debug text, so that NaN cells compare equal.
                    (Ok(a), Ok(b)) => {
                        assert_eq!(
                            format!("{a:?}"),
                            format!("{b:?}"),
                            "{text:?} in chunks of {n} bytes"
                        )
                    }
                    (Err(a), Err(b)) => {
                        assert_eq!(
                            a.to_string(),
                            b.to_string(),
                            "{text:?} in chunks of {n} bytes"
                        )
                    }
                    _ => panic!("{text:?} in chunks of {n} bytes: {streamed:?} vs {chunked:?}"),
                }
            }
        }
    }

    #[test]
    fn a_convention_converts_every_row_once_in_both_readers() {
        let text = b"t,gx,gy,gz,ax,ay,az\n0.01,1,2,3,0.1,0.2,1\n0.02,4,5,6,0.3,0.4,1\n0.03,NaN,5,6,0.3,0.4,1\n";
        let convention = ImuConvention {
            body_frame: crate::frames::BodyFrame::Frd,
            gyro_unit: crate::io::GyroUnit::DegPerS,
            accel_unit: crate::io::AccelUnit::G,
        };
        let streamed: Vec<ImuRecord> = ImuCsvReader::new(&text[..])
            .unwrap()
            .with_convention(convention)
            .collect::<Result<_, _>>()
            .unwrap();
        let d = crate::earth::DEG;
        let g = super::super::convention::STANDARD_GRAVITY;
        assert_eq!(streamed[0].gyro, [2.0 * d, 1.0 * d, -3.0 * d]);
        assert_eq!(streamed[0].accel, [0.2 * g, 0.1 * g, -g]);
        assert!(streamed[2].gyro[1].is_nan());
        for n in [1, 7, 30, 1 << 20] {
            let chunked = read_in_chunks_as(text, n, convention).unwrap();
            assert_eq!(
                format!("{streamed:?}"),
                format!("{chunked:?}"),
                "chunks of {n} bytes"
            );
        }
    }
}
