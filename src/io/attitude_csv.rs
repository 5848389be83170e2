//! The attitude CSV contract: header `t,pitch_deg,roll_deg,yaw_deg,heading_deg,qw,qx,qy,qz,status`
//! followed by `sigma_pitch_deg,sigma_roll_deg,sigma_yaw_deg`; q is q_b^n (scalar first), t the sensor
//! time of the sample the row answers (s), status the alignment state. Lines end in LF or CRLF; a
//! UTF-8 byte-order mark at the start of the file is ignored, and so are lines starting with `#`.

use super::text::TextLines;
use super::{FormatError, IoError};
use crate::lifecycle::AlignState;
use crate::methods::Estimate;
use std::io::{BufRead, Write};

/// The attitude CSV header.
pub const ATTITUDE_HEADER: &str =
    "t,pitch_deg,roll_deg,yaw_deg,heading_deg,qw,qx,qy,qz,status,sigma_pitch_deg,sigma_roll_deg,sigma_yaw_deg";

/// One parsed attitude row.
#[derive(Debug, Clone, PartialEq)]
pub struct AttitudeRow {
    /// Sensor time, s.
    pub t: f64,
    /// [pitch, roll, yaw, heading], deg.
    pub angles_deg: [f64; 4],
    /// q_b^n [w, x, y, z].
    pub q: [f64; 4],
    /// Alignment state name.
    pub status: String,
}

/// Writes attitude rows.
pub struct AttitudeWriter<W: Write> {
    w: W,
}

impl<W: Write> AttitudeWriter<W> {
    /// Writes the header.
    pub fn new(mut w: W) -> std::io::Result<Self> {
        writeln!(w, "{ATTITUDE_HEADER}")?;
        Ok(AttitudeWriter { w })
    }

    /// Writes one estimate at sensor time `t` (s).
    pub fn write(&mut self, t: f64, e: &Estimate, state: AlignState) -> std::io::Result<()> {
        let a = e.angles();
        let (q, s) = (a.q_b_n, a.sigma_deg);
        writeln!(
            self.w,
            "{t},{},{},{},{},{},{},{},{},{},{},{},{}",
            a.pitch_deg,
            a.roll_deg,
            a.yaw_deg,
            a.heading_deg,
            q[0],
            q[1],
            q[2],
            q[3],
            state.as_str(),
            s[0],
            s[1],
            s[2]
        )
    }

    /// Writes the `fault` row of a sample at sensor time `t` (s) that has no estimate (the answer
    /// after a restart caused by a fault): NaN angles, quaternion and σ, as `alignd` answers it.
    pub fn write_fault(&mut self, t: f64) -> std::io::Result<()> {
        let nan = f64::NAN;
        writeln!(
            self.w,
            "{t},{nan},{nan},{nan},{nan},{nan},{nan},{nan},{nan},{},{nan},{nan},{nan}",
            AlignState::Fault.as_str()
        )
    }

    /// Flushes and returns the writer.
    pub fn finish(mut self) -> std::io::Result<W> {
        self.w.flush()?;
        Ok(self.w)
    }
}

/// Reads an attitude CSV (for comparisons and tests), columns matched by name.
pub fn read_attitude_csv<R: BufRead>(r: R) -> Result<Vec<AttitudeRow>, IoError> {
    let mut lines = TextLines::new(r);
    let (header_line, cols): (usize, Vec<String>) = loop {
        match lines.next() {
            None => {
                return Err(FormatError {
                    line: 1,
                    column: None,
                    message: "no header".into(),
                }
                .into())
            }
            Some(l) => {
                let (n, l) = l?;
                if !l.trim().is_empty() && !l.starts_with('#') {
                    break (n, l.split(',').map(|c| c.trim().to_string()).collect());
                }
            }
        }
    };
    let want = [
        "t",
        "pitch_deg",
        "roll_deg",
        "yaw_deg",
        "heading_deg",
        "qw",
        "qx",
        "qy",
        "qz",
        "status",
    ];
    let mut idx = [0usize; 10];
    for (k, name) in want.iter().enumerate() {
        idx[k] = cols
            .iter()
            .position(|c| c == name)
            .ok_or_else(|| FormatError {
                line: header_line,
                column: Some(name.to_string()),
                message: "missing column".into(),
            })?;
    }
    let mut rows = Vec::new();
    for line in lines {
        let (n, line) = line?;
        if line.trim().is_empty() || line.starts_with('#') {
            continue;
        }
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        let num = |k: usize| -> Result<f64, FormatError> {
            let text = f.get(idx[k]).copied().unwrap_or("");
            text.parse().map_err(|_| FormatError {
                line: n,
                column: Some(want[k].to_string()),
                message: format!("'{text}' is not a number"),
            })
        };
        rows.push(AttitudeRow {
            t: num(0)?,
            angles_deg: [num(1)?, num(2)?, num(3)?, num(4)?],
            q: [num(5)?, num(6)?, num(7)?, num(8)?],
            status: f.get(idx[9]).copied().unwrap_or("").to_string(),
        });
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_missing_column_is_named_on_the_header_line() {
        let err = read_attitude_csv("# comment\n# another\nt,pitch_deg\n".as_bytes()).unwrap_err();
        assert_eq!(err.to_string(), "line 3, column 'roll_deg': missing column");
    }

    #[test]
    fn a_byte_order_mark_and_crlf_line_ends_are_accepted() {
        let header = "t,pitch_deg,roll_deg,yaw_deg,heading_deg,qw,qx,qy,qz,status";
        let plain =
            format!("# c\n{header}\n5,1,-2,30,330,1,0,0,0,coarse\n6,1,-2,30,330,1,0,0,0,aligned\n");
        let expected = read_attitude_csv(plain.as_bytes()).unwrap();
        assert_eq!(expected.len(), 2);
        assert_eq!(expected[1].status, "aligned");
        for text in [
            format!("\u{feff}{plain}"),
            format!("\u{feff}{}", plain.replace('\n', "\r\n")),
            format!(
                "\u{feff}{header}\r\n5,1,-2,30,330,1,0,0,0,coarse\r\n6,1,-2,30,330,1,0,0,0,aligned"
            ),
        ] {
            assert_eq!(
                read_attitude_csv(text.as_bytes()).unwrap(),
                expected,
                "{text:?}"
            );
        }
        let text = format!("\u{feff}# c\r\n{header}\r\n5,1,-2,x,330,1,0,0,0,coarse\r\n");
        let err = read_attitude_csv(text.as_bytes()).unwrap_err();
        assert_eq!(
            err.to_string(),
            "line 3, column 'yaw_deg': 'x' is not a number"
        );
    }
}
