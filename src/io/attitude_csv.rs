//! The attitude CSV contract: header `t,pitch_deg,roll_deg,yaw_deg,heading_deg,qw,qx,qy,qz,status`
//! followed by `sigma_pitch_deg,sigma_roll_deg,sigma_yaw_deg`; q is q_b^n (scalar first), t the sensor
//! time of the sample the row answers (s), status the alignment state. Lines end in LF or CRLF; a
//! UTF-8 byte-order mark at the start of the file is ignored, and so are lines starting with `#`.
//!
//! In the NED frame ([`NavFrame::Ned`]) the header is [`NED_ATTITUDE_HEADER`]: aerospace roll,
//! pitch and heading of an FRD body (C_b^n = Rz(heading)·Ry(pitch)·Rx(roll)), q = q_b^ned, the
//! same times, status and number format. [`read_attitude_csv`] reads both (told apart by the
//! header: `yaw_deg` is only in the ENU one) and gives every row in the ENU form.

use super::decimal::write_f64;
use super::text::TextLines;
use super::{FormatError, IoError};
use crate::attitude::{dcm_to_euler, dcm_to_quat, heading, ned_euler_to_dcm, NedAngles};
use crate::frames::{ned_to_enu, NavFrame};
use crate::lifecycle::AlignState;
use crate::methods::Estimate;
use nalgebra::Vector3;
use std::io::{BufRead, Write};

/// The attitude CSV header.
pub const ATTITUDE_HEADER: &str =
    "t,pitch_deg,roll_deg,yaw_deg,heading_deg,qw,qx,qy,qz,status,sigma_pitch_deg,sigma_roll_deg,sigma_yaw_deg";

/// The attitude CSV header in the NED frame.
pub const NED_ATTITUDE_HEADER: &str =
    "t,roll_deg,pitch_deg,heading_deg,qw,qx,qy,qz,status,sigma_roll_deg,sigma_pitch_deg,sigma_heading_deg";

/// One parsed attitude row, in the ENU form whichever frame the file was written in.
#[derive(Debug, Clone, PartialEq)]
pub struct AttitudeRow {
    /// Sensor time, s.
    pub t: f64,
    /// PSINS [pitch, roll, yaw, heading], deg (from a NED file: of the same rotation, to rounding).
    pub angles_deg: [f64; 4],
    /// q_b^n [w, x, y, z], body RFU → nav ENU.
    pub q: [f64; 4],
    /// Alignment state name.
    pub status: String,
}

/// Writes attitude rows, in ENU (the default) or NED.
pub struct AttitudeWriter<W: Write> {
    w: W,
    frame: NavFrame,
}

impl<W: Write> AttitudeWriter<W> {
    /// Writes the ENU header.
    pub fn new(w: W) -> std::io::Result<Self> {
        AttitudeWriter::in_frame(w, NavFrame::Enu)
    }

    /// Writes the header of `frame`'s columns.
    pub fn in_frame(mut w: W, frame: NavFrame) -> std::io::Result<Self> {
        let header = match frame {
            NavFrame::Enu => ATTITUDE_HEADER,
            NavFrame::Ned => NED_ATTITUDE_HEADER,
        };
        writeln!(w, "{header}")?;
        Ok(AttitudeWriter { w, frame })
    }

    /// Writes one estimate at sensor time `t` (s).
    pub fn write(&mut self, t: f64, e: &Estimate, state: AlignState) -> std::io::Result<()> {
        match self.frame {
            NavFrame::Enu => {
                let a = e.angles();
                let angles = [a.pitch_deg, a.roll_deg, a.yaw_deg, a.heading_deg];
                self.row(t, &angles, a.q_b_n, state, a.sigma_deg)
            }
            NavFrame::Ned => {
                let a = NedAngles::new(&e.c_b_to_n, &e.sigma);
                let angles = [a.roll_deg, a.pitch_deg, a.heading_deg];
                self.row(t, &angles, a.q_b_ned, state, a.sigma_deg)
            }
        }
    }

    /// Writes the `fault` row of a sample at sensor time `t` (s) that has no estimate (the answer
    /// after a restart caused by a fault): NaN angles, quaternion and σ, as `alignd` answers it.
    pub fn write_fault(&mut self, t: f64) -> std::io::Result<()> {
        let nan = f64::NAN;
        let angles: &[f64] = match self.frame {
            NavFrame::Enu => &[nan; 4],
            NavFrame::Ned => &[nan; 3],
        };
        self.row(t, angles, [nan; 4], AlignState::Fault, [nan; 3])
    }

    /// One row in the frame's column order: t, the angles, q, status, σ (numbers in shortest
    /// round-trip form).
    fn row(
        &mut self,
        t: f64,
        angles: &[f64],
        q: [f64; 4],
        state: AlignState,
        sigma: [f64; 3],
    ) -> std::io::Result<()> {
        write_f64(&mut self.w, t)?;
        for &v in angles.iter().chain(&q) {
            self.w.write_all(b",")?;
            write_f64(&mut self.w, v)?;
        }
        self.w.write_all(b",")?;
        self.w.write_all(state.as_str().as_bytes())?;
        for &v in &sigma {
            self.w.write_all(b",")?;
            write_f64(&mut self.w, v)?;
        }
        self.w.write_all(b"\n")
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
    // Columns by name; NED files are told apart by their lack of `yaw_deg`.
    let frame = if !cols.iter().any(|c| c == "yaw_deg")
        && ["roll_deg", "pitch_deg", "heading_deg"]
            .iter()
            .all(|n| cols.iter().any(|c| c == n))
    {
        NavFrame::Ned
    } else {
        NavFrame::Enu
    };
    let want = match frame {
        NavFrame::Enu => [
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
        ],
        // The fourth angle slot is unused (read again as heading).
        NavFrame::Ned => [
            "t",
            "roll_deg",
            "pitch_deg",
            "heading_deg",
            "heading_deg",
            "qw",
            "qx",
            "qy",
            "qz",
            "status",
        ],
    };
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
        let t = num(0)?;
        let angles = [num(1)?, num(2)?, num(3)?, num(4)?];
        let q = [num(5)?, num(6)?, num(7)?, num(8)?];
        let (angles_deg, q) = match frame {
            NavFrame::Enu => (angles, q),
            NavFrame::Ned => ned_row_to_enu(angles),
        };
        rows.push(AttitudeRow {
            t,
            angles_deg,
            q,
            status: f.get(idx[9]).copied().unwrap_or("").to_string(),
        });
    }
    Ok(rows)
}

/// A NED row's [roll, pitch, heading, _] (deg) as the ENU row of the same rotation: PSINS
/// [pitch, roll, yaw, heading] (deg) and q_b^n (the file's q_b^ned is the same rotation). A row with any non-finite angle (a `fault` row) stays
/// all NaN.
fn ned_row_to_enu(angles: [f64; 4]) -> ([f64; 4], [f64; 4]) {
    if angles[..3].iter().any(|a| !a.is_finite()) {
        return ([f64::NAN; 4], [f64::NAN; 4]);
    }
    let att = Vector3::new(angles[0], angles[1], angles[2]).map(f64::to_radians);
    let c = ned_to_enu(&ned_euler_to_dcm(&att));
    let e = dcm_to_euler(&c);
    // As the ENU writer makes it from C_b^n.
    let q_enu = dcm_to_quat(&c);
    let d = e.map(f64::to_degrees);
    (
        [d[0], d[1], d[2], heading(e[2]).to_degrees()],
        [q_enu.w, q_enu.i, q_enu.j, q_enu.k],
    )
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

    #[test]
    fn ned_rows_are_written_and_read_back_as_the_same_rotation() {
        use crate::attitude::euler_to_dcm;
        let c = euler_to_dcm(&Vector3::new(1.5, -2.5, 30.0).map(f64::to_radians));
        let e = Estimate {
            t: 10.0,
            sample_t: 10.0,
            c_b_to_n: c,
            c_b_to_n0: c,
            sigma: Vector3::new(1e-4, 2e-4, 3e-4),
        };
        let mut enu = AttitudeWriter::new(Vec::new()).unwrap();
        let mut ned = AttitudeWriter::in_frame(Vec::new(), NavFrame::Ned).unwrap();
        for w in [&mut enu, &mut ned] {
            w.write(10.0, &e, AlignState::Coarse).unwrap();
            w.write_fault(10.005).unwrap();
        }
        let (enu, ned) = (enu.finish().unwrap(), ned.finish().unwrap());
        let ned_text = String::from_utf8(ned.clone()).unwrap();
        let lines: Vec<&str> = ned_text.lines().collect();
        assert_eq!(lines[0], NED_ATTITUDE_HEADER);
        assert_eq!(lines[1].split(',').count(), 12);
        assert!(lines[2].ends_with(",NaN,NaN,NaN,NaN,NaN,NaN,NaN,fault,NaN,NaN,NaN"));
        let a = read_attitude_csv(&enu[..]).unwrap();
        let b = read_attitude_csv(&ned[..]).unwrap();
        for k in 0..4 {
            assert!(
                (a[0].angles_deg[k] - b[0].angles_deg[k]).abs() < 1e-12,
                "{a:?} {b:?}"
            );
        }
        for k in 0..4 {
            assert!((a[0].q[k] - b[0].q[k]).abs() < 1e-14, "{a:?} {b:?}");
        }
        assert_eq!(b[1].status, "fault");
        assert!(b[1].angles_deg.iter().chain(&b[1].q).all(|x| x.is_nan()));
    }
}
