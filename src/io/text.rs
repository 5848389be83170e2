//! Lines of a text file the way editors on any platform save it: LF or CRLF line ends, and an
//! optional UTF-8 byte-order mark at the start.

use super::{FormatError, IoError};
use std::io::BufRead;

/// The UTF-8 byte-order mark (U+FEFF) that some editors put at the start of a text file.
const BOM: &str = "\u{feff}";

/// Numbered lines (1-based) without their line ends (LF, CRLF, or a CR before the end of the
/// input) and without a byte-order mark at the start of the first. A line that is not UTF-8 is a
/// [`FormatError`] naming it.
pub(crate) struct TextLines<R: BufRead> {
    reader: R,
    line: usize,
    buf: Vec<u8>,
}

impl<R: BufRead> TextLines<R> {
    pub(crate) fn new(reader: R) -> Self {
        TextLines {
            reader,
            line: 0,
            buf: Vec::new(),
        }
    }
}

impl<R: BufRead> Iterator for TextLines<R> {
    type Item = Result<(usize, String), IoError>;

    fn next(&mut self) -> Option<Self::Item> {
        self.buf.clear();
        match self.reader.read_until(b'\n', &mut self.buf) {
            Ok(0) => return None,
            Ok(_) => {}
            Err(e) => return Some(Err(e.into())),
        }
        self.line += 1;
        let mut bytes = self.buf.as_slice();
        if let Some(b) = bytes.strip_suffix(b"\n") {
            bytes = b;
        }
        if let Some(b) = bytes.strip_suffix(b"\r") {
            bytes = b;
        }
        if self.line == 1 {
            if let Some(b) = bytes.strip_prefix(BOM.as_bytes()) {
                bytes = b;
            }
        }
        Some(match std::str::from_utf8(bytes) {
            Ok(text) => Ok((self.line, text.to_owned())),
            Err(e) => Err(FormatError {
                line: self.line,
                column: None,
                message: format!("not UTF-8 text (byte {})", e.valid_up_to() + 1),
            }
            .into()),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lines(bytes: &[u8]) -> Vec<Result<(usize, String), String>> {
        TextLines::new(bytes)
            .map(|r| r.map_err(|e| e.to_string()))
            .collect()
    }

    #[test]
    fn line_ends_and_a_leading_byte_order_mark_are_removed() {
        let ok = |n, s: &str| Ok((n, s.to_owned()));
        assert_eq!(
            lines("\u{feff}# c\r\na,b\r\n\r\nlast\r".as_bytes()),
            [ok(1, "# c"), ok(2, "a,b"), ok(3, ""), ok(4, "last")]
        );
        assert_eq!(lines(b"x\ny"), [ok(1, "x"), ok(2, "y")]);
        // Only at the start of the file.
        assert_eq!(
            lines("a\n\u{feff}b\n".as_bytes()),
            [ok(1, "a"), ok(2, "\u{feff}b")]
        );
        assert_eq!(
            lines(b"a\n\xff\xfe\n"),
            [ok(1, "a"), Err("line 2: not UTF-8 text (byte 1)".into())]
        );
        assert!(lines(b"").is_empty());
    }
}
