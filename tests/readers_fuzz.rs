//! Property-based fuzzing of the file readers (issue 5, item 2): no input makes
//! `ImuCsvReader`, the PSINS readers (`PsinsMatrixReader`, `PsinsImuReader`), the format
//! detection, `read_truth_csv`, `read_attitude_csv` (ENU or NED) or the recording readers panic,
//! and a malformed CSV field gives an error naming its line and column.
//!
//! Three kinds of input: arbitrary bytes, arbitrary text made of CSV-like pieces (so that the
//! readers get past the header), and valid files with one field replaced or the bytes cut or
//! flipped. Valid files are also dressed the way editors save them (a UTF-8 byte-order mark,
//! CRLF line ends, a leading `#` comment): they read the same, a bad field is still named by its
//! line, and a mutated dressed file is read or refused with a line-numbered error. proptest
//! shrinks any failure to a minimal input.

use std::io::Cursor;

use proptest::prelude::*;
use sins_align::frames::BodyFrame;
use sins_align::io::recording::{
    read_attitude_recording, read_imu_recording, read_recording_header, ImuRecord,
    ImuRecordingReader, ImuRecordingWriter, RecordingHeader, Site, Stream,
};
use sins_align::io::{
    read_attitude_csv, read_truth_csv, FormatError, ImuConvention, ImuCsvReader, ImuFormat,
    IoError, PsinsImuReader, PsinsMatrixReader,
};
use sins_align::SampleKind;

const IMU_HEADER: &str = "t,dtx,dty,dtz,dvx,dvy,dvz";
const IMU_COLUMNS: [&str; 7] = ["t", "dtx", "dty", "dtz", "dvx", "dvy", "dvz"];
const TRUTH_HEADER: &str = "t,pitch_deg,roll_deg,yaw_deg";
const TRUTH_COLUMNS: [&str; 4] = ["t", "pitch_deg", "roll_deg", "yaw_deg"];
const ATTITUDE_HEADER: &str = "t,pitch_deg,roll_deg,yaw_deg,heading_deg,qw,qx,qy,qz,status";
const ATTITUDE_COLUMNS: [&str; 9] = [
    "t",
    "pitch_deg",
    "roll_deg",
    "yaw_deg",
    "heading_deg",
    "qw",
    "qx",
    "qy",
    "qz",
];

/// Runs every reader over `bytes`; only a panic fails (errors are the expected outcome).
fn read_everything(bytes: &[u8]) {
    if let Ok(reader) = ImuCsvReader::new(Cursor::new(bytes)) {
        // Bounded, although every reader ends at the end of its input.
        for item in reader.take(100_000) {
            if item.is_err() {
                break;
            }
        }
    }
    let _ = ImuFormat::detect(bytes);
    if let Ok(reader) = PsinsMatrixReader::new(Cursor::new(bytes), ImuConvention::default()) {
        for item in reader.take(100_000) {
            if item.is_err() {
                break;
            }
        }
    }
    if let Ok(reader) = PsinsImuReader::new(Cursor::new(bytes), BodyFrame::Frd) {
        for item in reader.take(100_000) {
            if item.is_err() {
                break;
            }
        }
    }
    let _ = read_truth_csv(Cursor::new(bytes));
    let _ = read_attitude_csv(Cursor::new(bytes));
    let _ = read_recording_header(Cursor::new(bytes));
    let _ = read_imu_recording(Cursor::new(bytes));
    let _ = read_attitude_recording(Cursor::new(bytes));
    if let Ok(reader) = ImuRecordingReader::new(Cursor::new(bytes)) {
        for item in reader.take(100_000) {
            if item.is_err() {
                break;
            }
        }
    }
}

/// The format error behind a reader error.
fn format_error(e: IoError) -> FormatError {
    match e {
        IoError::Format(f) => f,
        IoError::Io(e) => panic!("an I/O error from an in-memory reader: {e}"),
    }
}

/// CSV-like text: headers, numbers, garbage, separators and line ends in any order.
fn csv_like() -> impl Strategy<Value = String> {
    let piece = prop_oneof![
        Just(IMU_HEADER.to_owned()),
        Just("t,gx,gy,gz,ax,ay,az".to_owned()),
        Just(TRUTH_HEADER.to_owned()),
        Just(ATTITUDE_HEADER.to_owned()),
        Just(sins_align::io::NED_ATTITUDE_HEADER.to_owned()),
        Just("% PSINS-format SIMU log\n".to_owned()),
        Just(" ".to_owned()),
        Just("\t".to_owned()),
        Just(",".to_owned()),
        Just("\n".to_owned()),
        Just("\r\n".to_owned()),
        Just("\r".to_owned()),
        Just("\u{feff}".to_owned()),
        Just("# comment\n".to_owned()),
        Just("NaN".to_owned()),
        Just("inf".to_owned()),
        Just("-0".to_owned()),
        Just("1e308".to_owned()),
        Just("1e-320".to_owned()),
        Just("18446744073.709553".to_owned()),
        any::<f64>().prop_map(|x| x.to_string()),
        any::<i64>().prop_map(|x| x.to_string()),
        "[a-z ]{0,4}",
        "\\PC{0,3}",
    ];
    prop::collection::vec(piece, 0..60).prop_map(|p| p.concat())
}

/// A valid increment IMU CSV of `rows` rows at 200 Hz.
fn imu_csv(rows: usize) -> Vec<Vec<String>> {
    (0..rows)
        .map(|k| {
            let t = (k + 1) as f64 * 0.005;
            vec![
                t.to_string(),
                "1e-7".into(),
                "-2e-7".into(),
                "3e-7".into(),
                "1e-4".into(),
                "2e-4".into(),
                "0.049".into(),
            ]
        })
        .collect()
}

fn join(header: &str, rows: &[Vec<String>]) -> String {
    let mut text = format!("{header}\n");
    for row in rows {
        text.push_str(&row.join(","));
        text.push('\n');
    }
    text
}

/// How an editor saved a file: a byte-order mark, CRLF line ends, a leading comment line.
#[derive(Debug, Clone, Copy)]
struct Dress {
    bom: bool,
    crlf: bool,
    comment: bool,
}

impl Dress {
    /// Lines before the header.
    fn lines_before_header(self) -> usize {
        usize::from(self.comment)
    }

    fn apply(self, text: &str) -> String {
        let mut out = String::new();
        if self.bom {
            out.push('\u{feff}');
        }
        if self.comment {
            out.push_str("# saved by an editor\n");
        }
        out.push_str(text);
        if self.crlf {
            out = out.replace('\n', "\r\n");
        }
        out
    }
}

fn dress() -> impl Strategy<Value = Dress> {
    (any::<bool>(), any::<bool>(), any::<bool>()).prop_map(|(bom, crlf, comment)| Dress {
        bom,
        crlf,
        comment,
    })
}

/// The same dress without the comment (the truth CSV has its header on line 1).
fn without_comment(d: Dress) -> Dress {
    Dress {
        comment: false,
        ..d
    }
}

/// A valid attitude CSV of `rows` rows.
fn attitude_table(rows: usize) -> Vec<Vec<String>> {
    (0..rows)
        .map(|k| {
            let mut r: Vec<String> = vec![(k as f64 * 0.5).to_string()];
            r.extend(["1", "-2", "30", "330", "1", "0", "0", "0", "coarse"].map(String::from));
            r
        })
        .collect()
}

/// A valid truth CSV of `rows` rows.
fn truth_table(rows: usize) -> Vec<Vec<String>> {
    (0..rows)
        .map(|k| {
            vec![
                (k as f64 * 0.5).to_string(),
                "1".into(),
                "-2".into(),
                "30".into(),
            ]
        })
        .collect()
}

/// Every CSV reader over `bytes` reads them or refuses them with a line-numbered format error
/// (an in-memory input has no I/O errors; invalid UTF-8 is a format error too).
fn read_or_name_the_line(bytes: &[u8]) -> Result<(), TestCaseError> {
    let check = |r: Result<(), IoError>| -> Result<(), TestCaseError> {
        match r {
            Ok(()) => Ok(()),
            Err(IoError::Format(f)) => {
                prop_assert!(f.line >= 1, "{}", f);
                let shown = f.to_string();
                prop_assert!(shown.starts_with(&format!("line {}", f.line)), "{}", shown);
                Ok(())
            }
            Err(IoError::Io(e)) => Err(TestCaseError::fail(format!("an I/O error: {e}"))),
        }
    };
    check(
        ImuCsvReader::new(Cursor::new(bytes))
            .and_then(|r| r.take(100_000).try_for_each(|s| s.map(drop))),
    )?;
    check(
        PsinsMatrixReader::new(Cursor::new(bytes), ImuConvention::default())
            .and_then(|r| r.take(100_000).try_for_each(|s| s.map(drop))),
    )?;
    check(
        PsinsImuReader::new(Cursor::new(bytes), BodyFrame::Rfu)
            .and_then(|r| r.take(100_000).try_for_each(|s| s.map(drop))),
    )?;
    check(read_truth_csv(Cursor::new(bytes)).map(drop))?;
    check(read_attitude_csv(Cursor::new(bytes)).map(drop))
}

/// A field that is not a finite number.
fn bad_field() -> impl Strategy<Value = String> {
    prop_oneof![
        Just(String::new()),
        Just("NaN".to_owned()),
        Just("inf".to_owned()),
        Just("-inf".to_owned()),
        Just("1e999".to_owned()),
        "[a-zA-Z_]{1,6}",
        "[0-9]{1,3}[a-z]{1,2}",
    ]
}

/// A valid IMU recording of `n` records.
fn imu_recording(n: u64) -> Vec<u8> {
    let header = RecordingHeader::new(
        Stream::Imu,
        200.0,
        "fuzz",
        Site {
            latitude_deg: 34.0,
            height_m: 0.0,
            text: "harbour".into(),
        },
    );
    let mut writer = ImuRecordingWriter::new(Vec::new(), &header).unwrap();
    for k in 0..n {
        writer
            .write(&ImuRecord {
                seq: k,
                t_ns: (k + 1) * 5_000_000,
                dt_ns: 5_000_000,
                kind: SampleKind::Increment,
                gyro: [1e-7, -2e-7, 3e-7],
                accel: [1e-4, 2e-4, 0.049],
            })
            .unwrap();
    }
    writer.finish().unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

    #[test]
    fn arbitrary_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..2048)) {
        read_everything(&bytes);
    }

    #[test]
    fn csv_like_text_never_panics(text in csv_like()) {
        read_everything(text.as_bytes());
    }

    #[test]
    fn a_bad_imu_field_is_named_by_line_and_column(
        rows in 1usize..20, row in 0usize..20, col in 0usize..7, bad in bad_field(),
    ) {
        // NaN and infinite gyro and accelerometer cells are numbers: the input policy counts
        // them (`rejected_non_finite`); only the time must be a finite number to the reader.
        prop_assume!(col == 0 || bad.trim().parse::<f64>().is_err());
        let row = row % rows;
        let mut table = imu_csv(rows);
        table[row][col] = bad.clone();
        let text = join(IMU_HEADER, &table);
        let err = ImuCsvReader::new(Cursor::new(text.as_bytes()))
            .unwrap()
            .find_map(Result::err)
            .expect("the bad field is an error");
        let err = format_error(err);
        // Line 1 is the header.
        prop_assert_eq!(err.line, row + 2, "{}", err);
        prop_assert_eq!(err.column.as_deref(), Some(IMU_COLUMNS[col]), "{}", err);
        let shown = err.to_string();
        let expected = format!("line {}, column '{}'", row + 2, IMU_COLUMNS[col]);
        prop_assert!(shown.starts_with(&expected), "{}", shown);
    }

    #[test]
    fn a_bad_psins_field_is_named_by_line_and_column(
        rows in 1usize..20, row in 0usize..20, col in 0usize..7, bad in bad_field(), log in prop::bool::ANY,
    ) {
        // As in the CSV, only the matrix's time must be a finite number to the reader.
        prop_assume!(bad.trim().parse::<f64>().is_err() || (!log && col == 6));
        let row = row % rows;
        let mut text = String::new();
        let (first_line, column) = if log {
            // The compact log: three header lines, then integer counts.
            text.push_str("% PSINS-format SIMU log\n0 0 0 0 0 0\n34 108 0 0 5 9.78\n1 1 1 1 1 1\n");
            for k in 0..rows {
                let mut f: Vec<String> = ["1", "-2", "3", "100", "200", "4900"].map(String::from).to_vec();
                if k == row {
                    f[col % 6] = bad.clone();
                }
                text.push_str(&f.join(" "));
                text.push('\n');
            }
            (5, ["gx", "gy", "gz", "ax", "ay", "az"][col % 6])
        } else {
            // The [wm vm t] matrix after a comment line.
            text.push_str("% [wm vm t]\n");
            for k in 0..rows {
                let mut f = imu_csv(rows)[k].clone();
                f.rotate_left(1);
                if k == row {
                    f[col] = bad.clone();
                }
                text.push_str(&f.join(" "));
                text.push('\n');
            }
            (2, ["wm_x", "wm_y", "wm_z", "vm_x", "vm_y", "vm_z", "t"][col])
        };
        let err = if log {
            PsinsImuReader::new(Cursor::new(text.as_bytes()), BodyFrame::Rfu)
                .unwrap()
                .find_map(Result::err)
        } else {
            PsinsMatrixReader::new(Cursor::new(text.as_bytes()), ImuConvention::default())
                .unwrap()
                .find_map(Result::err)
        };
        let err = format_error(err.expect("the bad field is an error"));
        prop_assert_eq!(err.line, row + first_line, "{}", err);
        if bad.is_empty() {
            // A missing field: the line has too few numbers.
            prop_assert!(err.message.contains("numbers"), "{}", err);
        } else {
            prop_assert_eq!(err.column.as_deref(), Some(column), "{}", err);
        }
    }

    #[test]
    fn a_short_or_long_imu_row_is_named_by_line(rows in 1usize..20, row in 0usize..20, extra in prop::bool::ANY) {
        let row = row % rows;
        let mut table = imu_csv(rows);
        if extra { table[row].push("0".into()) } else { table[row].pop(); }
        let text = join(IMU_HEADER, &table);
        let err = ImuCsvReader::new(Cursor::new(text.as_bytes()))
            .unwrap()
            .find_map(Result::err)
            .expect("the bad row is an error");
        let err = format_error(err);
        prop_assert_eq!(err.line, row + 2);
        prop_assert!(err.message.contains("fields"), "{}", err);
    }

    #[test]
    fn a_bad_truth_field_is_named_by_line_and_column(
        rows in 1usize..20, row in 0usize..20, col in 0usize..4,
        bad in bad_field().prop_filter("parses as f64", |b| b.parse::<f64>().is_err()),
    ) {
        let row = row % rows;
        let mut table = truth_table(rows);
        table[row][col] = bad;
        let err = format_error(read_truth_csv(Cursor::new(join(TRUTH_HEADER, &table))).unwrap_err());
        prop_assert_eq!(err.line, row + 2, "{}", err);
        prop_assert_eq!(err.column.as_deref(), Some(TRUTH_COLUMNS[col]), "{}", err);
    }

    #[test]
    fn a_bad_attitude_field_is_named_by_line_and_column(
        rows in 1usize..20, row in 0usize..20, col in 0usize..9,
        bad in bad_field().prop_filter("parses as f64", |b| b.parse::<f64>().is_err()),
    ) {
        let row = row % rows;
        let mut table = attitude_table(rows);
        table[row][col] = bad;
        let err = format_error(read_attitude_csv(Cursor::new(join(ATTITUDE_HEADER, &table))).unwrap_err());
        prop_assert_eq!(err.line, row + 2, "{}", err);
        prop_assert_eq!(err.column.as_deref(), Some(ATTITUDE_COLUMNS[col]), "{}", err);
    }

    #[test]
    fn dressed_files_read_the_same_as_plain_ones(rows in 2usize..20, d in dress()) {
        let imu = join(IMU_HEADER, &imu_csv(rows));
        let plain: Vec<_> = ImuCsvReader::new(Cursor::new(imu.as_bytes())).unwrap().collect::<Result<_, _>>().unwrap();
        let dressed: Vec<_> = ImuCsvReader::new(Cursor::new(d.apply(&imu).into_bytes()))
            .unwrap()
            .collect::<Result<_, _>>()
            .unwrap();
        prop_assert_eq!(plain, dressed);
        let truth = join(TRUTH_HEADER, &truth_table(rows));
        let dt = without_comment(d);
        prop_assert_eq!(
            read_truth_csv(Cursor::new(truth.as_bytes())).unwrap(),
            read_truth_csv(Cursor::new(dt.apply(&truth))).unwrap()
        );
        let attitude = join(ATTITUDE_HEADER, &attitude_table(rows));
        prop_assert_eq!(
            read_attitude_csv(Cursor::new(attitude.as_bytes())).unwrap(),
            read_attitude_csv(Cursor::new(d.apply(&attitude))).unwrap()
        );
    }

    #[test]
    fn a_bad_field_in_a_dressed_file_is_named_by_line_and_column(
        rows in 1usize..20, row in 0usize..20, col in 0usize..4, d in dress(),
        bad in bad_field().prop_filter("parses as f64", |b| b.parse::<f64>().is_err()),
    ) {
        let row = row % rows;
        let mut table = imu_csv(rows);
        table[row][col] = bad.clone();
        let text = d.apply(&join(IMU_HEADER, &table));
        let err = ImuCsvReader::new(Cursor::new(text.as_bytes()))
            .unwrap()
            .find_map(Result::err)
            .expect("the bad field is an error");
        let err = format_error(err);
        prop_assert_eq!(err.line, row + 2 + d.lines_before_header(), "{}", err);
        prop_assert_eq!(err.column.as_deref(), Some(IMU_COLUMNS[col]), "{}", err);

        let mut table = truth_table(rows);
        table[row][col] = bad.clone();
        let text = without_comment(d).apply(&join(TRUTH_HEADER, &table));
        let err = format_error(read_truth_csv(Cursor::new(text)).unwrap_err());
        prop_assert_eq!(err.line, row + 2, "{}", err);
        prop_assert_eq!(err.column.as_deref(), Some(TRUTH_COLUMNS[col]), "{}", err);

        let mut table = attitude_table(rows);
        table[row][col] = bad;
        let text = d.apply(&join(ATTITUDE_HEADER, &table));
        let err = format_error(read_attitude_csv(Cursor::new(text)).unwrap_err());
        prop_assert_eq!(err.line, row + 2 + d.lines_before_header(), "{}", err);
        prop_assert_eq!(err.column.as_deref(), Some(ATTITUDE_COLUMNS[col]), "{}", err);
    }

    #[test]
    fn a_mutated_dressed_file_is_read_or_refused_naming_a_line(
        rows in 1usize..12, which in 0usize..3, d in dress(),
        cut in any::<prop::sample::Index>(),
        flips in prop::collection::vec((any::<prop::sample::Index>(), 1u8..=255), 0..4),
    ) {
        let text = match which {
            0 => d.apply(&join(IMU_HEADER, &imu_csv(rows))),
            1 => without_comment(d).apply(&join(TRUTH_HEADER, &truth_table(rows))),
            _ => d.apply(&join(ATTITUDE_HEADER, &attitude_table(rows))),
        };
        let mut bytes = text.into_bytes();
        // Cut anywhere, also inside the byte-order mark or between CR and LF.
        bytes.truncate(cut.index(bytes.len() + 1));
        read_or_name_the_line(&bytes)?;
        for (at, mask) in flips {
            if !bytes.is_empty() {
                let i = at.index(bytes.len());
                bytes[i] ^= mask;
            }
        }
        read_or_name_the_line(&bytes)?;
        read_everything(&bytes);
    }

    #[test]
    fn a_cut_or_corrupted_recording_is_an_error_or_a_prefix_never_a_panic(
        n in 0u64..50, cut in any::<prop::sample::Index>(),
        flips in prop::collection::vec((any::<prop::sample::Index>(), 1u8..=255), 0..4),
    ) {
        let valid = imu_recording(n);
        let (_, all) = read_imu_recording(Cursor::new(&valid)).unwrap();
        prop_assert_eq!(all.len() as u64, n);
        // Cut: the records read before the error are a prefix of the valid ones.
        let cut_at = cut.index(valid.len() + 1);
        let truncated = &valid[..cut_at];
        read_everything(truncated);
        let mut prefix = Vec::new();
        if let Ok(reader) = ImuRecordingReader::new(Cursor::new(truncated)) {
            for record in reader {
                match record {
                    Ok(r) => prefix.push(r),
                    Err(_) => break,
                }
            }
        }
        prop_assert!(prefix.len() <= all.len());
        prop_assert_eq!(&prefix[..], &all[..prefix.len()]);
        // Flipped bytes: anything may come out, except a panic.
        let mut corrupted = valid.clone();
        for (at, mask) in flips {
            if !corrupted.is_empty() {
                let i = at.index(corrupted.len());
                corrupted[i] ^= mask;
            }
        }
        read_everything(&corrupted);
    }
}
