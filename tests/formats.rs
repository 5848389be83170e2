//! The same motion logged in every supported format, body frame and unit gives the same attitude
//! (README, "File formats": a row of its table per case here). The library's simulator makes one
//! `sway` record; each case writes it the way that format, frame and unit would log it, runs
//! `sins-align align` on it (format detected unless the case says otherwise) and compares every
//! attitude row with the reference, the same record as an RFU, SI IMU CSV:
//!
//! * renaming axes (FRD, FLU), another text layout of the same numbers (`psins`) or a recording
//!   (`bin`) changes no bit: the rows are identical;
//! * units (°/s, °/h, g) scale each value and back, so the rows agree to rounding: within
//!   [`ROUNDING_DEG`];
//! * PSINS's compact log holds integer counts (its writer rounds the running sum, so the error
//!   does not accumulate): within [`COUNTS_DEG`] with the scale factors used here.
//!
//! Bad files of the new formats are errors naming the file and line, or counted rejections.

mod common;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

use common::TempDir;
use sins_align::frames::BodyFrame;
use sins_align::io::recording::{ImuRecordingWriter, RecordingHeader, Site, Stream};
use sins_align::io::{read_attitude_csv, write_imu_csv, AttitudeRow, ImuCsvReader};
use sins_align::sim::{Scenario, Simulator};
use sins_align::{ImuSample, SampleKind};

/// Rows that went through a unit conversion and back agree to this, deg (measured: see the
/// test's output).
const ROUNDING_DEG: f64 = 1e-9;

/// Rows from PSINS's integer counts agree to this, deg, with the scale factors of
/// [`write_psins_imu`] (one count: 1e-7″ of angle, 1e-6 µg·s of velocity). Measured 2.6e-7 deg,
/// and ten times less with counts ten times smaller: the counts' quantisation, nothing else.
const COUNTS_DEG: f64 = 1e-6;

/// Length of the record, s: past the first estimate (5 s) with a few hundred rows.
const DURATION_S: f64 = 20.0;

fn record(kind: SampleKind) -> (Scenario, Vec<ImuSample>) {
    let mut scenario = Scenario::by_name("sway").unwrap();
    scenario.duration_s = DURATION_S;
    if kind == SampleKind::Rate {
        scenario.output = "rate".into();
    }
    let samples: Vec<_> = Simulator::new(&scenario, 1).unwrap().collect();
    assert!(samples.iter().all(|s| s.kind == kind));
    (scenario, samples)
}

fn site_comment(s: &Scenario) -> String {
    format!(
        "latitude_deg={} height_m={} rate_hz={}",
        s.latitude_deg, s.height_m, s.rate_hz
    )
}

/// The samples as logged in `frame`, gyro values divided by `gyro_unit` and accelerometer values
/// by `accel_unit` (SI per unit).
fn logged(
    samples: &[ImuSample],
    frame: BodyFrame,
    gyro_unit: f64,
    accel_unit: f64,
) -> Vec<ImuSample> {
    samples
        .iter()
        .map(|s| ImuSample {
            gyro: frame.from_rfu(s.gyro) / gyro_unit,
            accel: frame.from_rfu(s.accel) / accel_unit,
            ..*s
        })
        .collect()
}

fn write_csv(path: &Path, scenario: &Scenario, samples: &[ImuSample]) {
    let file = std::fs::File::create(path).unwrap();
    write_imu_csv(
        file,
        &[site_comment(scenario)],
        samples[0].kind,
        samples.iter().copied(),
    )
    .unwrap();
}

/// PSINS's `[wm vm t]` matrix as MATLAB saves it (blank-separated), with a `%` comment.
fn write_psins(path: &Path, comment: &str, samples: &[ImuSample]) {
    let mut text = format!("% {comment}\n");
    for s in samples {
        let (w, v) = (s.gyro, s.accel);
        writeln!(
            text,
            "{} {} {} {} {} {} {}",
            w.x, w.y, w.z, v.x, v.y, v.z, s.t
        )
        .unwrap();
    }
    std::fs::write(path, text).unwrap();
}

/// PSINS's compact SIMU log as its `imufile` writes it: the comment block, the three header
/// lines, then the counts `diff(fix(cumsum(increment / scale)))`.
fn write_psins_imu(path: &Path, scenario: &Scenario, samples: &[ImuSample]) {
    const GYRO_SCALE_ARCSEC: f64 = 1e-7;
    const ACCEL_SCALE_UG_S: f64 = 1e-6;
    const G0: f64 = 9.780_326_771_4;
    let interval_s = samples[0].dt;
    let mut text = String::from(
        "% PSINS-format SIMU log file. (DO NOT MODIFY!)\n% written by tests/formats.rs\n\n",
    );
    writeln!(text, "1.0 -2.0 30.0 0.0 0.0 0.0").unwrap();
    writeln!(
        text,
        "{} 108.9 {} {} {} {G0}",
        scenario.latitude_deg,
        scenario.height_m,
        samples[0].t - interval_s,
        interval_s * 1000.0
    )
    .unwrap();
    writeln!(
        text,
        "{g} {g} {g} {a} {a} {a}\n",
        g = GYRO_SCALE_ARCSEC,
        a = ACCEL_SCALE_UG_S
    )
    .unwrap();
    let scale = [
        GYRO_SCALE_ARCSEC * sins_align::earth::ARCSEC,
        ACCEL_SCALE_UG_S * 1e-6 * G0,
    ];
    let mut sum = [0.0f64; 6];
    let mut written = [0.0f64; 6];
    for s in samples {
        let (w, v) = s.increments();
        let inc = [w.x, w.y, w.z, v.x, v.y, v.z];
        let mut counts = [0.0; 6];
        for k in 0..6 {
            sum[k] += inc[k] / scale[k / 3];
            counts[k] = sum[k].trunc() - written[k];
            written[k] = sum[k].trunc();
        }
        let c = counts.map(|c| c as i64);
        writeln!(
            text,
            "{} {} {} {} {} {}",
            c[0], c[1], c[2], c[3], c[4], c[5]
        )
        .unwrap();
    }
    std::fs::write(path, text).unwrap();
}

/// The reference CSV's records as a recording.
fn write_bin(path: &Path, csv: &Path, scenario: &Scenario) {
    let reader =
        ImuCsvReader::new(std::io::BufReader::new(std::fs::File::open(csv).unwrap())).unwrap();
    let header = RecordingHeader::new(
        Stream::Imu,
        scenario.rate_hz,
        "tests/formats.rs",
        Site {
            latitude_deg: scenario.latitude_deg,
            height_m: scenario.height_m,
            text: String::new(),
        },
    );
    let mut w = ImuRecordingWriter::new(std::fs::File::create(path).unwrap(), &header).unwrap();
    for r in reader {
        w.write(&r.unwrap()).unwrap();
    }
    w.finish().unwrap();
}

/// `sins-align align --input INPUT --output OUTPUT ARGS...`: the attitude rows.
fn align(input: &Path, output: &Path, args: &[&str]) -> Vec<AttitudeRow> {
    let (input, output) = (input.to_str().unwrap(), output.to_str().unwrap());
    let all = [&["align", "--input", input, "--output", output][..], args].concat();
    common::run(&common::offline_tool(), &all);
    read_attitude_csv(std::io::BufReader::new(
        std::fs::File::open(output).unwrap(),
    ))
    .unwrap()
}

/// `sins-align align` that must fail: its stderr.
fn align_fails(input: &Path, args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_sins-align"))
        .arg("align")
        .arg("--input")
        .arg(input)
        .args(args)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(
        !out.status.success(),
        "align {} {args:?} succeeded",
        input.display()
    );
    assert!(!stderr.contains("panicked"), "{stderr}");
    stderr
}

/// The largest difference of pitch, roll, yaw and heading (wrapped) between the rows, deg; the
/// rows must answer the same samples with the same states.
fn difference(reference: &[AttitudeRow], rows: &[AttitudeRow], case: &str) -> f64 {
    assert_eq!(reference.len(), rows.len(), "{case}: rows");
    assert!(
        reference.len() > 100,
        "{case}: only {} rows",
        reference.len()
    );
    let mut worst = 0.0f64;
    for (a, b) in reference.iter().zip(rows) {
        assert_eq!((a.t, &a.status), (b.t, &b.status), "{case}");
        for k in 0..4 {
            let d = (a.angles_deg[k] - b.angles_deg[k] + 180.0).rem_euclid(360.0) - 180.0;
            assert!(d.is_finite(), "{case}: t = {} s, {a:?} vs {b:?}", a.t);
            worst = worst.max(d.abs());
        }
    }
    worst
}

/// One row of the README table: how the file is written and the flags that read it.
struct Case {
    name: &'static str,
    file: PathBuf,
    args: Vec<&'static str>,
    /// Largest difference allowed, deg (0: identical rows).
    tolerance: f64,
}

fn run_cases(dir: &TempDir, reference: &Path, cases: &[Case]) {
    let expected = align(reference, &dir.path("reference.att.csv"), &[]);
    let mut report = String::new();
    for case in cases {
        let file: String = case
            .name
            .chars()
            .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
            .collect();
        let rows = align(
            &case.file,
            &dir.path(&format!("{file}.att.csv")),
            &case.args,
        );
        let d = difference(&expected, &rows, case.name);
        writeln!(report, "{:<34} max |Δangle| = {d:.3e} deg", case.name).unwrap();
        assert!(
            d <= case.tolerance,
            "{}: rows differ by {d:e} deg (allowed {:e})",
            case.name,
            case.tolerance
        );
        if case.tolerance == 0.0 {
            let q = |rows: &[AttitudeRow]| {
                rows.iter()
                    .map(|r| format!("{:?}", r.q))
                    .collect::<Vec<_>>()
            };
            assert_eq!(q(&expected), q(&rows), "{}: quaternions", case.name);
        }
    }
    println!("{report}");
}

#[test]
fn increments_in_every_format_and_frame_give_the_same_attitude() {
    let dir = TempDir::new("formats-increments");
    let (scenario, samples) = record(SampleKind::Increment);
    let comment = site_comment(&scenario);
    let deg = std::f64::consts::PI / 180.0;
    let g = sins_align::io::STANDARD_GRAVITY;
    let reference = dir.path("rfu.csv");
    write_csv(&reference, &scenario, &samples);
    let csv = |name: &str, frame, gyro, accel| {
        let path = dir.path(name);
        write_csv(&path, &scenario, &logged(&samples, frame, gyro, accel));
        path
    };
    let psins = |name: &str, comment: &str, frame, gyro| {
        let path = dir.path(name);
        write_psins(&path, comment, &logged(&samples, frame, gyro, 1.0));
        path
    };
    let psins_imu = dir.path("log.imu");
    write_psins_imu(&psins_imu, &scenario, &samples);
    let psins_imu_frd = dir.path("log-frd.imu");
    write_psins_imu(
        &psins_imu_frd,
        &scenario,
        &logged(&samples, BodyFrame::Frd, 1.0, 1.0),
    );
    let bin = dir.path("rec.bin");
    write_bin(&bin, &reference, &scenario);
    let cases = [
        Case {
            name: "csv frd",
            file: csv("frd.csv", BodyFrame::Frd, 1.0, 1.0),
            args: vec!["--body-frame", "frd"],
            tolerance: 0.0,
        },
        Case {
            name: "csv flu",
            file: csv("flu.csv", BodyFrame::Flu, 1.0, 1.0),
            args: vec!["--body-frame", "flu"],
            tolerance: 0.0,
        },
        Case {
            name: "csv rfu deg (deg/s) g*s (g)",
            file: csv("deg-g.csv", BodyFrame::Rfu, deg, g),
            args: vec!["--gyro-unit", "deg/s", "--accel-unit", "g"],
            tolerance: ROUNDING_DEG,
        },
        Case {
            name: "csv frd arcsec (deg/h)",
            file: csv("frd-arcsec.csv", BodyFrame::Frd, deg / 3600.0, 1.0),
            args: vec!["--body-frame", "frd", "--gyro-unit", "deg/h"],
            tolerance: ROUNDING_DEG,
        },
        Case {
            name: "psins rfu (site in a comment)",
            file: psins("rfu.txt", &comment, BodyFrame::Rfu, 1.0),
            args: vec![],
            tolerance: 0.0,
        },
        Case {
            name: "psins frd, --format psins",
            file: psins("frd.txt", "[wm vm t]", BodyFrame::Frd, 1.0),
            args: vec![
                "--format",
                "psins",
                "--body-frame",
                "frd",
                "--latitude",
                "34",
                "--rate",
                "200",
            ],
            tolerance: 0.0,
        },
        Case {
            name: "psins flu deg (deg/s)",
            file: psins("flu-deg.txt", &comment, BodyFrame::Flu, deg),
            args: vec!["--body-frame", "flu", "--gyro-unit", "deg/s"],
            tolerance: ROUNDING_DEG,
        },
        Case {
            name: "psins-imu rfu (site, rate in header)",
            file: psins_imu,
            args: vec![],
            tolerance: COUNTS_DEG,
        },
        Case {
            name: "psins-imu frd, --format psins-imu",
            file: psins_imu_frd,
            args: vec!["--format", "psins-imu", "--body-frame", "frd"],
            tolerance: COUNTS_DEG,
        },
        Case {
            name: "bin",
            file: bin,
            args: vec![],
            tolerance: 0.0,
        },
    ];
    run_cases(&dir, &reference, &cases);
    // The compact log in FRD axes holds the same counts renamed: identical rows to the RFU log.
    let a = align(&dir.path("log.imu"), &dir.path("log.att.csv"), &[]);
    let b = align(
        &dir.path("log-frd.imu"),
        &dir.path("log-frd.att.csv"),
        &["--body-frame", "frd"],
    );
    assert_eq!(difference(&a, &b, "psins-imu frd vs rfu"), 0.0);
}

#[test]
fn rates_in_every_frame_and_unit_give_the_same_attitude() {
    let dir = TempDir::new("formats-rates");
    let (scenario, samples) = record(SampleKind::Rate);
    let deg = std::f64::consts::PI / 180.0;
    let g = sins_align::io::STANDARD_GRAVITY;
    let reference = dir.path("rfu.csv");
    write_csv(&reference, &scenario, &samples);
    let csv = |name: &str, frame, gyro, accel| {
        let path = dir.path(name);
        write_csv(&path, &scenario, &logged(&samples, frame, gyro, accel));
        path
    };
    let cases = [
        Case {
            name: "csv rates frd",
            file: csv("frd.csv", BodyFrame::Frd, 1.0, 1.0),
            args: vec!["--body-frame", "frd"],
            tolerance: 0.0,
        },
        Case {
            name: "csv rates flu",
            file: csv("flu.csv", BodyFrame::Flu, 1.0, 1.0),
            args: vec!["--body-frame", "flu"],
            tolerance: 0.0,
        },
        Case {
            name: "csv rates deg/s",
            file: csv("degs.csv", BodyFrame::Rfu, deg, 1.0),
            args: vec!["--gyro-unit", "deg/s"],
            tolerance: ROUNDING_DEG,
        },
        Case {
            name: "csv rates deg/h",
            file: csv("degh.csv", BodyFrame::Rfu, deg / 3600.0, 1.0),
            args: vec!["--gyro-unit", "deg/h"],
            tolerance: ROUNDING_DEG,
        },
        Case {
            name: "csv rates g",
            file: csv("g.csv", BodyFrame::Rfu, 1.0, g),
            args: vec!["--accel-unit", "g"],
            tolerance: ROUNDING_DEG,
        },
        Case {
            name: "csv rates frd deg/s g",
            file: csv("frd-degs-g.csv", BodyFrame::Frd, deg, g),
            args: vec![
                "--body-frame",
                "frd",
                "--gyro-unit",
                "deg/s",
                "--accel-unit",
                "g",
            ],
            tolerance: ROUNDING_DEG,
        },
    ];
    run_cases(&dir, &reference, &cases);
}

#[test]
fn the_ned_attitude_is_the_same_rotation_and_errors_reads_it() {
    let dir = TempDir::new("formats-ned");
    let (scenario, samples) = record(SampleKind::Increment);
    let enu_input = dir.path("rfu.csv");
    write_csv(&enu_input, &scenario, &samples);
    let frd_input = dir.path("frd.csv");
    write_csv(
        &frd_input,
        &scenario,
        &logged(&samples, BodyFrame::Frd, 1.0, 1.0),
    );
    let enu = align(&enu_input, &dir.path("enu.att.csv"), &[]);
    let ned_path = dir.path("ned.att.csv");
    let ned = align(
        &frd_input,
        &ned_path,
        &["--body-frame", "frd", "--nav-frame", "ned"],
    );
    // Read back (converted to the ENU form): the same rotation to rounding.
    let d = difference(&enu, &ned, "ned");
    println!("ned read back as enu: max |Δangle| = {d:.3e} deg");
    assert!(d <= ROUNDING_DEG, "{d}");
    // The file itself: the NED header, and each row's angles make its quaternion.
    let text = std::fs::read_to_string(&ned_path).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some(sins_align::io::NED_ATTITUDE_HEADER));
    for (line, e) in lines.zip(&enu) {
        let f: Vec<f64> = line
            .split(',')
            .enumerate()
            .filter(|(k, _)| *k != 8)
            .map(|(_, v)| v.parse().unwrap())
            .collect();
        let (roll, pitch, heading) = (f[1], f[2], f[3]);
        let q = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            f[4], f[5], f[6], f[7],
        ));
        let c = sins_align::attitude::ned_euler_to_dcm(
            &nalgebra::Vector3::new(roll, pitch, heading).map(f64::to_radians),
        );
        assert!(
            (q.to_rotation_matrix().matrix() - c).norm() < 1e-12,
            "{line}"
        );
        // Heading is the same angle in both conventions; the tilts agree to first order.
        let dh = (heading - e.angles_deg[3] + 180.0).rem_euclid(360.0) - 180.0;
        assert!(dh.abs() < 1e-9, "{line} vs {e:?}");
        assert!((pitch - e.angles_deg[0]).abs() < 0.1 && (roll - e.angles_deg[1]).abs() < 0.1);
    }
    // The records path (a PSINS matrix) and the staged CSV path write the same NED bytes.
    let matrix = dir.path("frd.txt");
    write_psins(
        &matrix,
        &site_comment(&scenario),
        &logged(&samples, BodyFrame::Frd, 1.0, 1.0),
    );
    let matrix_ned = dir.path("matrix-ned.att.csv");
    align(
        &matrix,
        &matrix_ned,
        &["--body-frame", "frd", "--nav-frame", "ned"],
    );
    assert_eq!(std::fs::read_to_string(&matrix_ned).unwrap(), text);
    // `sins-align errors` takes the NED file as it takes the ENU one.
    let truth = dir.path("truth.csv");
    let rows: Vec<_> = (0..=(DURATION_S as usize * 2))
        .map(|k| {
            let t = k as f64 * 0.5;
            (t, Simulator::new(&scenario, 1).unwrap().truth(t))
        })
        .collect();
    sins_align::io::write_truth_csv(std::fs::File::create(&truth).unwrap(), rows).unwrap();
    let errors = |att: &Path| {
        let args = [
            "errors",
            "--truth",
            truth.to_str().unwrap(),
            att.to_str().unwrap(),
        ];
        let text = common::run(&common::offline_tool(), &args);
        let last = text.lines().last().unwrap().to_owned();
        last.split('|')
            .skip(3)
            .map(str::to_owned)
            .collect::<Vec<_>>()
    };
    assert_eq!(errors(&dir.path("enu.att.csv")), errors(&ned_path));
}

#[test]
fn bad_files_of_the_new_formats_are_errors_naming_file_and_line() {
    let dir = TempDir::new("formats-bad");
    let (scenario, samples) = record(SampleKind::Increment);
    let samples = &samples[..1400];
    let matrix = dir.path("m.txt");
    write_psins(&matrix, &site_comment(&scenario), samples);
    let text = std::fs::read_to_string(&matrix).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let log = dir.path("log.imu");
    write_psins_imu(&log, &scenario, samples);
    let log_text = std::fs::read_to_string(&log).unwrap();
    let write = |name: &str, text: String| {
        let p = dir.path(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    // A matrix row with a column missing (line 11: the comment is line 1).
    let mut bad = lines.clone();
    let short = lines[10].rsplit_once(' ').unwrap().0.to_owned();
    bad[10] = &short;
    let p = write("short.txt", bad.join("\n"));
    let err = align_fails(&p, &[]);
    assert!(
        err.contains("short.txt as psins (detected): line 11: expected 7 numbers"),
        "{err}"
    );
    // Garbage in a cell.
    let garbage = lines[20].replacen(' ', " x", 1);
    let mut bad = lines.clone();
    bad[20] = &garbage;
    let err = align_fails(&write("garbage.txt", bad.join("\n")), &[]);
    assert!(err.contains("line 21, column 'wm_y': 'x"), "{err}");
    // Truncated in the middle of the last row: a column missing.
    let cut = &text[..text.len() - 12];
    let err = align_fails(&write("cut.txt", cut.to_owned()), &[]);
    assert!(
        err.contains(&format!("line {}: expected 7 numbers", lines.len())),
        "{err}"
    );
    // NaN cells are counted rejections (not an error), as in the CSV.
    let mut bad = lines.clone();
    let nan_line = format!("NaN {}", lines[30].split_once(' ').unwrap().1);
    bad[30] = &nan_line;
    let out = Command::new(env!("CARGO_BIN_EXE_sins-align"))
        .args(["align", "--input"])
        .arg(write("nan.txt", bad.join("\n")))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("non_finite 1"), "{stderr}");

    // The compact log: header garbage, a short header, a sample line of another width, NaN counts.
    let log_lines: Vec<&str> = log_text.lines().collect();
    let header2 = log_lines.iter().position(|l| l.starts_with("34 ")).unwrap();
    let mut bad = log_lines.clone();
    let g = log_lines[header2].replace("108.9", "abc");
    bad[header2] = &g;
    let err = align_fails(&write("h.imu", bad.join("\n")), &[]);
    assert!(
        err.contains(&format!("h.imu as psins-imu (detected): line {}, column 'longitude0_deg': 'abc' is not a number", header2 + 1)),
        "{err}"
    );
    let err = align_fails(&write("t.imu", log_lines[..header2 + 1].join("\n")), &[]);
    assert!(err.contains("ends before its header line 3"), "{err}");
    let mut bad = log_lines.clone();
    let wide = format!("{} 7", log_lines[header2 + 10]);
    bad[header2 + 10] = &wide;
    let err = align_fails(&write("w.imu", bad.join("\n")), &[]);
    assert!(
        err.contains(&format!("line {}: expected 6 numbers", header2 + 11)),
        "{err}"
    );
    // A flag the format does not take, and a rate that contradicts the header.
    let err = align_fails(&log, &["--gyro-unit", "deg/s"]);
    assert!(
        err.contains("--gyro-unit deg/s does not apply to the psins-imu format"),
        "{err}"
    );
    let err = align_fails(&log, &["--rate", "100"]);
    assert!(
        err.contains("says the rate is 200 Hz, but 100 Hz was given"),
        "{err}"
    );
    let err = align_fails(&log, &["--latitude", "10"]);
    assert!(err.contains("says the latitude is 34 deg"), "{err}");
    // Forcing a format the file is not in names the format and the line.
    let err = align_fails(&log, &["--format", "psins", "--latitude", "34"]);
    assert!(err.contains("as psins (--format): line"), "{err}");
    let err = align_fails(&matrix, &["--format", "bin"]);
    assert!(err.contains("not a sins-align recording"), "{err}");
}
