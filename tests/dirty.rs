//! One input policy, offline and streamed: dirty files (non-finite and out-of-range cells,
//! repeated and backward times, a bridged hole, a long time jump) replayed through `alignd` give,
//! answer for answer, what `sins-align align` writes for the same file, with the same counters.
//! Needs the release binaries: `cargo build --release --workspace && cargo test --release`.

mod common;

use std::collections::HashMap;
use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use common::{
    binary, latest_status, offline_tool, read_log, run, serial, unique_prefix, Proc, TempDir,
};
use sins_align::io::recording::{read_attitude_recording, AttitudeRecord};
use sins_align::io::{read_attitude_csv, AttitudeRow};

/// `sins-align simulate --scenario sway --duration 60`: the clean file's lines.
fn clean_lines(dir: &TempDir) -> Vec<String> {
    let out = dir.path("sim");
    run(
        &offline_tool(),
        &[
            "simulate",
            "--scenario",
            "sway",
            "--duration",
            "60",
            "--out",
            out.to_str().unwrap(),
        ],
    );
    std::fs::read_to_string(out.join("imu.csv"))
        .unwrap()
        .lines()
        .map(str::to_owned)
        .collect()
}

/// Index of data row `k` (0-based) in `lines` (after the comments and the header).
fn row(lines: &[String], k: usize) -> usize {
    let header = lines.iter().position(|l| l.starts_with("t,")).unwrap();
    header + 1 + k
}

/// Replaces cell `col` (0 = t) of the line.
fn set_cell(line: &str, col: usize, value: &str) -> String {
    let mut cells: Vec<&str> = line.split(',').collect();
    cells[col] = value;
    cells.join(",")
}

/// Adds `shift` s to the time of every data row from `from` on.
fn shift_times(lines: &mut [String], from: usize, shift: f64) {
    for line in lines.iter_mut().skip(from) {
        let t: f64 = line.split(',').next().unwrap().parse().unwrap();
        *line = set_cell(line, 0, &format!("{}", t + shift));
    }
}

/// The clean file with one of each fault, far enough apart that each is judged alone.
fn dirty_file(dir: &TempDir, lines: &[String]) -> PathBuf {
    let mut l = lines.to_vec();
    let nan = row(&l, 1500);
    l[nan] = set_cell(&l[nan], 2, "NaN");
    let huge = row(&l, 2500);
    l[huge] = set_cell(&l[huge], 1, "1e30");
    let accel = row(&l, 3000);
    l[accel] = set_cell(&l[accel], 6, "5"); // 1000 m/s² over 5 ms
    let repeated = row(&l, 3500);
    let t_before = l[repeated - 1].split(',').next().unwrap().to_owned();
    l[repeated] = set_cell(&l[repeated], 0, &t_before);
    let backward = row(&l, 4500);
    l[backward] = set_cell(&l[backward], 0, "1.0");
    // A hole of 10 samples (50 ms): bridged.
    let hole = row(&l, 5500);
    l.drain(hole..hole + 10);
    // A jump of one hour after row 8000: the alignment restarts with a fault answer.
    let jump = row(&l, 8000);
    shift_times(&mut l, jump, 3600.0);
    let path = dir.path("dirty.csv");
    std::fs::write(&path, l.join("\n") + "\n").unwrap();
    path
}

/// `sins-align align` on `input`: its rows, and its stderr (the summary).
fn offline(input: &Path, output: &Path) -> (Vec<AttitudeRow>, String) {
    let out = Command::new(offline_tool())
        .args(["align", "--latitude", "34", "--input"])
        .arg(input)
        .arg("--output")
        .arg(output)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{stderr}");
    let rows = read_attitude_csv(BufReader::new(File::open(output).unwrap())).unwrap();
    (rows, stderr)
}

/// alignd (recording its answers) + `sensor-replay play --input` at max speed: the answers and
/// the final status.
fn streamed(dir: &TempDir, input: &Path) -> (Vec<AttitudeRecord>, String) {
    let prefix = unique_prefix("dirty");
    let bin = dir.path("attitude.bin");
    let log = dir.path("alignd.log");
    let mut alignd = Proc::spawn(
        "alignd",
        &binary("alignd"),
        &[
            "run",
            "--latitude",
            "34",
            "--service-prefix",
            &prefix,
            "--record-attitude",
            bin.to_str().unwrap(),
        ],
        &log,
    );
    let out = Command::new(binary("sensor-replay"))
        .args(["--service-prefix", &prefix, "play", "--input"])
        .arg(input)
        .args(["--speed", "max", "--wait-subscriber-s", "20"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let status = latest_status(&prefix);
    alignd.signal("TERM");
    let (code, _) = alignd.finish(Duration::from_secs(20));
    assert_eq!(code.code(), Some(0), "{}", read_log(&log));
    let (_, records) = read_attitude_recording(BufReader::new(File::open(&bin).unwrap())).unwrap();
    (records, status)
}

fn same(a: f64, b: f64) -> bool {
    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
}

#[test]
fn dirty_files_give_the_same_answers_streamed_and_offline() {
    let _turn = serial();
    let dir = TempDir::new("dirty");
    let lines = clean_lines(&dir);
    let input = dirty_file(&dir, &lines);
    let (rows, summary) = offline(&input, &dir.path("att.csv"));
    let (records, status) = streamed(&dir, &input);

    // 12 000 rows less the 10 of the hole; rejected at least: NaN, 1e30, 1000 m/s², repeated,
    // backward, and the first rows after the hole and after the jump (their interval is the
    // hole's). A CSV has no sequence numbers, so neither hole is explained: both restart; the
    // other faults restart too where the sway makes the lost sample too costly to fill.
    let received = 12_000 - 10;
    let number = |text: &str, key: &str| -> u64 {
        let at = text.find(key).unwrap_or_else(|| panic!("{key} in {text}")) + key.len();
        text[at..]
            .chars()
            .take_while(char::is_ascii_digit)
            .collect::<String>()
            .parse()
            .unwrap()
    };
    for (name, want) in [
        ("received=", received as u64),
        ("rejected_non_finite=", 1),
        ("rejected_out_of_range=", 2),
        ("rejected_time_backwards=", 2),
    ] {
        assert_eq!(number(&status, name), want, "{name} in {status}");
    }
    // Streamed and offline count alike.
    for (streamed, offline) in [
        ("received=", "received "),
        ("accepted=", "accepted "),
        ("rejected_total=", "rejected "),
        ("gaps=", "gaps "),
        ("restarts=", "restarts "),
    ] {
        assert_eq!(
            number(&status, streamed),
            number(&summary, offline),
            "{streamed}: {status} / {summary}"
        );
    }
    let accepted = number(&status, "accepted=") as usize;
    let restarts = number(&status, "restarts=");
    assert!(restarts >= 2, "{status}");
    assert!(number(&status, "rejected_bad_interval=") >= 2, "{status}");
    assert_eq!(records.len(), accepted, "one answer per accepted record");

    // Every offline row is the streamed answer to the same record, bit for bit.
    let by_t: HashMap<u64, &AttitudeRecord> = records.iter().map(|r| (r.imu_t_ns, r)).collect();
    for o in &rows {
        let r = by_t
            .get(&((o.t * 1e9).round() as u64))
            .unwrap_or_else(|| panic!("no streamed answer at t = {} s", o.t));
        let streamed = [r.pitch_deg, r.roll_deg, r.yaw_deg, r.heading_deg];
        for (a, b) in streamed.iter().zip(o.angles_deg) {
            assert!(
                same(*a, b),
                "t = {}: streamed {streamed:?}, offline {:?}",
                o.t,
                o.angles_deg
            );
        }
        for (a, b) in r.q_b_n.iter().zip(o.q) {
            assert!(same(*a, b), "t = {}", o.t);
        }
        assert_eq!(r.state.as_str(), o.status, "t = {}", o.t);
    }
    // A fault answer for every restart, the last after the jump, then a new alignment
    // (initialising, then estimates again).
    let faults: Vec<&AttitudeRow> = rows.iter().filter(|o| o.status == "fault").collect();
    assert_eq!(faults.len() as u64, restarts, "fault rows");
    let last_fault = faults.last().unwrap();
    assert!(last_fault.t > 3600.0 && last_fault.angles_deg[2].is_nan());
    assert!(rows.iter().any(|o| o.t > 3610.0 && o.status == "coarse"));
    // After the jump row (rejected): rows 8001.. of the file.
    assert_eq!(
        records
            .iter()
            .filter(|r| u64::from(r.restarts) == restarts)
            .count(),
        received - 8001
    );
    // The answers offline has no row for are the initialising ones.
    let offline_t: std::collections::HashSet<u64> =
        rows.iter().map(|o| (o.t * 1e9).round() as u64).collect();
    for r in records.iter().filter(|r| !offline_t.contains(&r.imu_t_ns)) {
        assert_eq!(r.state.as_str(), "initialising", "{r:?}");
        assert!(r.yaw_deg.is_nan());
    }
}
