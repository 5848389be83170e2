//! The truth CSV `t,pitch_deg,roll_deg,yaw_deg` written by `sins-align simulate`. Lines end in LF
//! or CRLF; a UTF-8 byte-order mark at the start of the file is ignored.

use super::text::TextLines;
use super::{FormatError, IoError};
use crate::attitude::Euler;
use nalgebra::Vector3;
use std::io::{BufRead, Write};

/// Writes the truth CSV `t,pitch_deg,roll_deg,yaw_deg` (rows of time in s and [pitch, roll, yaw] in rad).
pub fn write_truth_csv<W: Write>(
    mut w: W,
    rows: impl IntoIterator<Item = (f64, Euler)>,
) -> std::io::Result<()> {
    writeln!(w, "t,pitch_deg,roll_deg,yaw_deg")?;
    for (t, att) in rows {
        let d = att.map(f64::to_degrees);
        writeln!(w, "{t},{},{},{}", d[0], d[1], d[2])?;
    }
    w.flush()
}

/// Reads the truth CSV into (t s, [pitch, roll, yaw] rad) rows.
pub fn read_truth_csv<R: BufRead>(r: R) -> Result<Vec<(f64, Euler)>, IoError> {
    let mut rows = Vec::new();
    for line in TextLines::new(r) {
        let (line_no, line) = line?;
        if line_no == 1 {
            if line.trim() != "t,pitch_deg,roll_deg,yaw_deg" {
                let message = format!("header '{line}' is not t,pitch_deg,roll_deg,yaw_deg");
                return Err(FormatError {
                    line: 1,
                    column: None,
                    message,
                }
                .into());
            }
            continue;
        }
        if line.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        let names = ["t", "pitch_deg", "roll_deg", "yaw_deg"];
        if f.len() != 4 {
            let message = format!("expected 4 fields, found {}", f.len());
            return Err(FormatError {
                line: line_no,
                column: None,
                message,
            }
            .into());
        }
        let mut v = [0.0; 4];
        for k in 0..4 {
            v[k] = f[k].parse().map_err(|_| FormatError {
                line: line_no,
                column: Some(names[k].to_string()),
                message: format!("'{}' is not a number", f[k]),
            })?;
        }
        rows.push((v[0], Vector3::new(v[1], v[2], v[3]).map(f64::to_radians)));
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn truth_round_trips() {
        let rows = vec![
            (0.0, Vector3::new(0.01, -0.02, 0.5)),
            (0.5, Vector3::new(0.02, -0.01, 0.49)),
        ];
        let mut buf = Vec::new();
        write_truth_csv(&mut buf, rows.clone()).unwrap();
        let back = read_truth_csv(buf.as_slice()).unwrap();
        for (a, b) in rows.iter().zip(&back) {
            assert_eq!(a.0, b.0);
            assert!((a.1 - b.1).norm() < 1e-15);
        }
        let err =
            read_truth_csv("t,pitch_deg,roll_deg,yaw_deg\n0.5,1,x,3\n".as_bytes()).unwrap_err();
        assert_eq!(
            err.to_string(),
            "line 2, column 'roll_deg': 'x' is not a number"
        );
    }

    #[test]
    fn a_byte_order_mark_and_crlf_line_ends_are_accepted() {
        let plain = "t,pitch_deg,roll_deg,yaw_deg\n0,1,-2,30\n0.5,1.5,-2,31\n";
        let expected = read_truth_csv(plain.as_bytes()).unwrap();
        assert_eq!(expected.len(), 2);
        for text in [
            format!("\u{feff}{plain}"),
            format!("\u{feff}{}", plain.replace('\n', "\r\n")),
            "t,pitch_deg,roll_deg,yaw_deg\r\n0,1,-2,30\r\n0.5,1.5,-2,31".to_owned(),
        ] {
            assert_eq!(
                read_truth_csv(text.as_bytes()).unwrap(),
                expected,
                "{text:?}"
            );
        }
        let err = read_truth_csv("\u{feff}t,pitch_deg,roll_deg,yaw_deg\r\n0,1,y,30\r\n".as_bytes())
            .unwrap_err();
        assert_eq!(
            err.to_string(),
            "line 2, column 'roll_deg': 'y' is not a number"
        );
    }
}
