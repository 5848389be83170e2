//! Cross-process tests of the streaming service: `sensor-replay` → `alignd` → `align-client`,
//! compared with the offline `sins-align align` on the same data.
//!
//! The workspace binaries are taken from the test executable's own target directory
//! (`target/<profile>/`): run `cargo build --release --workspace` before
//! `cargo test --release --test streaming`. Every test uses its own service prefix and temporary
//! directory and kills its child processes, also when it fails.

mod common;

use std::collections::HashMap;
use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::thread;
use std::time::{Duration, Instant};

use common::{
    binary, latest_status, offline_tool, read_log, run, serial, unique_prefix, Proc, TempDir,
};
use sins_align::io::recording::{read_attitude_recording, read_imu_recording, AttitudeRecord};
use sins_align::io::{read_attitude_csv, AttitudeRow, ImuCsvReader};
use sins_align::lifecycle::AlignState;

/// 120 s at 200 Hz.
const SAMPLES: usize = 24_000;
const DT_NS: u64 = 5_000_000;
/// Streamed and offline attitude agree to this, deg (and unitless for the quaternion). Both read
/// times to the nanosecond (the CSV reader quantises like the wire), so in practice they are
/// bit-identical; the bound is the contract.
const TOLERANCE: f64 = 1e-9;
const STARTUP: Duration = Duration::from_secs(20);
const RUN: Duration = Duration::from_secs(120);

/// `sins-align simulate --scenario sway --duration 120 --out DIR`: returns DIR/imu.csv.
fn simulate(dir: &TempDir) -> PathBuf {
    let out = dir.path("sim");
    let out_s = out.to_str().unwrap();
    run(
        &offline_tool(),
        &[
            "simulate",
            "--scenario",
            "sway",
            "--duration",
            "120",
            "--out",
            out_s,
        ],
    );
    out.join("imu.csv")
}

/// `sins-align align --input INPUT --latitude 34 --output att.csv`.
fn align_offline(input: &Path, output: &Path) -> Vec<AttitudeRow> {
    align_offline_with(input, output, &[])
}

/// [`align_offline`] with more arguments (e.g. `--method trad`).
fn align_offline_with(input: &Path, output: &Path, more: &[&str]) -> Vec<AttitudeRow> {
    let mut args = vec![
        "align",
        "--input",
        input.to_str().unwrap(),
        "--latitude",
        "34",
        "--output",
        output.to_str().unwrap(),
    ];
    args.extend_from_slice(more);
    run(&offline_tool(), &args);
    read_attitude_csv(BufReader::new(File::open(output).unwrap())).unwrap()
}

/// One `align-client watch --csv` row.
#[derive(Debug, Clone, PartialEq)]
struct Row {
    text: String,
    t_ns: u64,
    /// pitch, roll, yaw, heading (deg), qw, qx, qy, qz.
    values: [f64; 8],
    status: String,
}

fn parse_row(text: &str) -> Row {
    let fields: Vec<&str> = text.split(',').collect();
    assert_eq!(fields.len(), 10, "row {text:?}");
    let num = |i: usize| -> f64 {
        fields[i]
            .parse()
            .unwrap_or_else(|_| panic!("field {i} of {text:?}"))
    };
    let t = num(0);
    Row {
        text: text.to_owned(),
        t_ns: (t * 1e9).round() as u64,
        values: std::array::from_fn(|i| num(i + 1)),
        status: fields[9].to_owned(),
    }
}

/// What one streamed run produced.
struct Streamed {
    rows: Vec<Row>,
    records: Vec<AttitudeRecord>,
}

/// Options of [`stream`].
#[derive(Default)]
struct StreamOptions<'a> {
    parallel_axes: bool,
    /// `alignd run --method` (the default method when `None`).
    method: Option<&'a str>,
    /// Also record the IMU stream with `sensor-replay record` into this file.
    record_imu: Option<&'a Path>,
}

/// alignd + `align-client watch --csv --count N` + `sensor-replay play --input INPUT --speed
/// 40`, then SIGTERM to alignd. Checks everything that must hold for every run. 40× real time
/// (8 000 samples/s, 3 s) rather than `max`: the watching consumer, which writes and pipes CSV, must
/// not fall behind its 4 096-sample buffer on a busy 2-core machine (a slower consumer loses its
/// oldest answers by design; that is tested in tests/reliability.rs, not here).
fn stream(dir: &TempDir, tag: &str, input: &Path, options: StreamOptions) -> Streamed {
    let prefix = unique_prefix(tag);
    let attitude_bin = dir.path(&format!("{tag}-attitude.bin"));
    let alignd_log = dir.path(&format!("{tag}-alignd.log"));
    let mut alignd_args = vec![
        "run",
        "--latitude",
        "34",
        "--service-prefix",
        &prefix,
        "--record-attitude",
        attitude_bin.to_str().unwrap(),
    ];
    if options.parallel_axes {
        alignd_args.push("--parallel-axes");
    }
    if let Some(method) = options.method {
        alignd_args.extend(["--method", method]);
    }
    let mut alignd = Proc::spawn("alignd", &binary("alignd"), &alignd_args, &alignd_log);

    let count = SAMPLES.to_string();
    let mut watch = Proc::spawn(
        "align-client watch",
        &binary("align-client"),
        &[
            "--service-prefix",
            &prefix,
            "watch",
            "--csv",
            "--count",
            &count,
            "--timeout-s",
            "60",
        ],
        &dir.path(&format!("{tag}-watch.log")),
    );
    // The header is printed once the subscriber exists, so no answer can be missed.
    assert_eq!(
        watch.line(STARTUP),
        "t,pitch_deg,roll_deg,yaw_deg,heading_deg,qw,qx,qy,qz,status"
    );

    let recorder = options.record_imu.map(|path| {
        Proc::spawn(
            "sensor-replay record",
            &binary("sensor-replay"),
            &[
                "--service-prefix",
                &prefix,
                "record",
                "--out",
                path.to_str().unwrap(),
                "--count",
                &count,
            ],
            &dir.path(&format!("{tag}-record.log")),
        )
    });
    let subscribers = if recorder.is_some() { "2" } else { "1" };
    let mut replay = Proc::spawn(
        "sensor-replay play",
        &binary("sensor-replay"),
        &[
            "--service-prefix",
            &prefix,
            "play",
            "--input",
            input.to_str().unwrap(),
            "--speed",
            "40",
            "--min-subscribers",
            subscribers,
            "--wait-subscriber-s",
            "20",
        ],
        &dir.path(&format!("{tag}-replay.log")),
    );
    let (status, summary) = replay.finish(RUN);
    let replay_log = read_log(&dir.path(&format!("{tag}-replay.log")));
    assert!(
        status.success(),
        "sensor-replay play failed: {status}\n{replay_log}"
    );
    let summary = summary.join("\n");
    assert!(
        summary.contains(&format!("sent {SAMPLES} samples"))
            && summary.contains(&format!("answered {SAMPLES} of {SAMPLES} by alignd")),
        "replay summary: {summary}\n{replay_log}"
    );

    let (status, lines) = watch.finish(RUN);
    let watch_log = read_log(&dir.path(&format!("{tag}-watch.log")));
    assert!(
        status.success(),
        "align-client watch failed: {status}\n{watch_log}"
    );
    assert!(
        !watch_log.contains("lost"),
        "attitude samples lost: {watch_log}"
    );
    let rows: Vec<Row> = lines.iter().map(|l| parse_row(l)).collect();

    if let Some(mut recorder) = recorder {
        let (status, out) = recorder.finish(RUN);
        assert!(
            status.success(),
            "sensor-replay record failed: {status}\n{}",
            read_log(&dir.path(&format!("{tag}-record.log")))
        );
        assert!(
            out.join("\n")
                .contains(&format!("recorded {SAMPLES} samples")),
            "{out:?}"
        );
    }

    // The counters, from the status published after the replay (history 1: the latest).
    let status_line = latest_status(&prefix);
    for counter in ["received", "accepted", "published"] {
        assert!(
            status_line.contains(&format!(" {counter}={SAMPLES} ")),
            "{counter} in {status_line}"
        );
    }
    for counter in [
        "rejected_total",
        "gaps",
        "missing_samples",
        "dropped",
        "restarts",
    ] {
        assert!(
            status_line.contains(&format!(" {counter}=0 ")),
            "{counter} in {status_line}"
        );
    }

    alignd.signal("TERM");
    let (status, _) = alignd.finish(Duration::from_secs(20));
    let alignd_log = read_log(&alignd_log);
    assert_eq!(
        status.code(),
        Some(0),
        "alignd after SIGTERM: {status}\n{alignd_log}"
    );

    let (header, records) =
        read_attitude_recording(BufReader::new(File::open(&attitude_bin).unwrap())).unwrap();
    assert_eq!(header.site.latitude_deg, 34.0);
    check_complete_and_in_order(&rows, &records);
    Streamed { rows, records }
}

/// Every IMU sample got exactly one answer, in order, none lost: imu_seq 0..N contiguous, the
/// answers' own seq too, and the recording matches the watched rows bit for bit.
fn check_complete_and_in_order(rows: &[Row], records: &[AttitudeRecord]) {
    assert_eq!(rows.len(), SAMPLES, "watched rows");
    assert_eq!(records.len(), SAMPLES, "recorded attitude samples");
    for (k, (row, record)) in rows.iter().zip(records).enumerate() {
        let k = k as u64;
        assert_eq!(record.imu_seq, k, "imu_seq of answer {k}");
        assert_eq!(record.seq, k, "seq of answer {k}");
        assert_eq!(record.imu_t_ns, (k + 1) * DT_NS, "imu_t_ns of answer {k}");
        assert_eq!(row.t_ns, record.imu_t_ns, "row {k}: {}", row.text);
        let recorded = [
            record.pitch_deg,
            record.roll_deg,
            record.yaw_deg,
            record.heading_deg,
            record.q_b_n[0],
            record.q_b_n[1],
            record.q_b_n[2],
            record.q_b_n[3],
        ];
        for (a, b) in row.values.iter().zip(recorded) {
            assert!(
                a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()),
                "row {k}: {} vs {record:?}",
                row.text
            );
        }
        assert_eq!(row.status, record.state.as_str(), "row {k}");
    }
}

/// The streamed rows equal the offline rows (matched by t) to [`TOLERANCE`], status included;
/// rows the offline tool has not written (no estimate yet) are `initialising` with NaN.
fn check_matches_offline(rows: &[Row], offline: &[AttitudeRow]) {
    let by_t: HashMap<u64, &Row> = rows.iter().map(|r| (r.t_ns, r)).collect();
    assert!(
        offline.len() > SAMPLES / 2,
        "offline rows: {}",
        offline.len()
    );
    let mut worst = 0.0f64;
    for o in offline {
        let tolerance = TOLERANCE;
        let t_ns = (o.t * 1e9).round() as u64;
        let row = by_t
            .get(&t_ns)
            .unwrap_or_else(|| panic!("no streamed row at t = {} s", o.t));
        let want = [
            o.angles_deg[0],
            o.angles_deg[1],
            o.angles_deg[2],
            o.angles_deg[3],
            o.q[0],
            o.q[1],
            o.q[2],
            o.q[3],
        ];
        for (i, (got, want)) in row.values.iter().zip(want).enumerate() {
            let mut diff = (got - want).abs();
            if i == 3 {
                diff = diff.min(360.0 - diff); // heading wraps at 360°
            }
            assert!(
                diff <= tolerance,
                "t = {} s, column {i}: streamed {got} offline {want} (|diff| = {diff:e} > \
                 {tolerance:e})\n{}",
                o.t,
                row.text
            );
            worst = worst.max(diff);
        }
        assert_eq!(row.status, o.status, "status at t = {} s", o.t);
    }
    let offline_t: std::collections::HashSet<u64> =
        offline.iter().map(|o| (o.t * 1e9).round() as u64).collect();
    for row in rows.iter().filter(|r| !offline_t.contains(&r.t_ns)) {
        assert_eq!(
            row.status,
            AlignState::Initialising.as_str(),
            "{}",
            row.text
        );
        assert!(row.values.iter().all(|v| v.is_nan()), "{}", row.text);
    }
    eprintln!(
        "{} rows match the offline tool, worst |diff| {worst:e}; {} initialising rows",
        offline.len(),
        rows.len() - offline.len()
    );
}

#[test]
fn streamed_attitude_matches_the_offline_tool_and_nothing_is_lost() {
    let _turn = serial();
    let dir = TempDir::new("offline");
    let imu = simulate(&dir);
    let offline = align_offline(&imu, &dir.path("att.csv"));
    let streamed = stream(&dir, "inline", &imu, StreamOptions::default());
    check_matches_offline(&streamed.rows, &offline);
}

/// The same for `trad`, whose moored heading correction refreshes its trend once a second of data:
/// the refresh follows the epochs' time, not the wall clock, so streamed equals offline.
#[test]
fn streamed_moored_trad_matches_the_offline_tool() {
    let _turn = serial();
    let dir = TempDir::new("trad");
    let imu = simulate(&dir);
    let offline = align_offline_with(&imu, &dir.path("att.csv"), &["--method", "trad"]);
    let streamed = stream(
        &dir,
        "trad",
        &imu,
        StreamOptions {
            method: Some("trad"),
            ..StreamOptions::default()
        },
    );
    check_matches_offline(&streamed.rows, &offline);
}

#[test]
fn parallel_axes_are_bit_identical_to_inline() {
    let _turn = serial();
    let dir = TempDir::new("parallel");
    let imu = simulate(&dir);
    let offline = align_offline(&imu, &dir.path("att.csv"));
    let inline = stream(&dir, "inline", &imu, StreamOptions::default());
    let parallel = stream(
        &dir,
        "parallel",
        &imu,
        StreamOptions {
            parallel_axes: true,
            ..StreamOptions::default()
        },
    );
    check_matches_offline(&parallel.rows, &offline);
    for (k, (a, b)) in inline.rows.iter().zip(&parallel.rows).enumerate() {
        assert_eq!(a.text, b.text, "row {k}: inline vs parallel");
    }
    for (a, b) in inline.records.iter().zip(&parallel.records) {
        assert_eq!(a.sigma_deg.map(f64::to_bits), b.sigma_deg.map(f64::to_bits));
    }
}

/// Records the IMU stream while replaying the CSV, then replays the recording.
fn record_round_trip(dir: &TempDir) -> (PathBuf, Streamed) {
    let imu = simulate(dir);
    let rec = dir.path("rec.bin");
    let first = stream(
        dir,
        "csv",
        &imu,
        StreamOptions {
            record_imu: Some(&rec),
            ..StreamOptions::default()
        },
    );

    // The recording holds exactly the samples sent: seq, t_ns, dt_ns and values.
    let (header, records) = read_imu_recording(BufReader::new(File::open(&rec).unwrap())).unwrap();
    assert_eq!(header.rate_hz, 200.0);
    let csv: Vec<_> = ImuCsvReader::new(BufReader::new(File::open(&imu).unwrap()))
        .unwrap()
        .collect::<Result<_, _>>()
        .unwrap();
    assert_eq!(records.len(), csv.len());
    for (k, (r, s)) in records.iter().zip(&csv).enumerate() {
        assert_eq!(r.seq, k as u64);
        assert_eq!((r.t_ns, r.dt_ns), (s.t_ns, s.dt_ns));
        assert_eq!((r.gyro, r.accel), (s.gyro, s.accel));
    }

    let second = stream(dir, "bin", &rec, StreamOptions::default());
    for (k, (a, b)) in first.rows.iter().zip(&second.rows).enumerate() {
        assert_eq!(a.text, b.text, "row {k}: CSV replay vs recording replay");
    }
    (rec, second)
}

#[test]
fn a_recording_replays_to_the_same_attitude() {
    let _turn = serial();
    let dir = TempDir::new("record");
    record_round_trip(&dir);
}

/// `sins-align align --input rec.bin`: with the recording's integer times the offline tool sees
/// exactly the daemon's samples (`t = t_ns / 1e9`, `dt = dt_ns / 1e9`), so every row must be
/// bit-identical to the streamed one.
#[test]
fn the_offline_tool_on_a_recording_is_bit_identical_to_the_stream() {
    let _turn = serial();
    let dir = TempDir::new("offline-bin");
    let (rec, streamed) = record_round_trip(&dir);
    let offline = align_offline(&rec, &dir.path("att-bin.csv"));
    let by_t: HashMap<u64, &Row> = streamed.rows.iter().map(|r| (r.t_ns, r)).collect();
    assert!(offline.len() > SAMPLES / 2);
    for o in &offline {
        let row = by_t[&((o.t * 1e9).round() as u64)];
        let want = [
            o.angles_deg[0],
            o.angles_deg[1],
            o.angles_deg[2],
            o.angles_deg[3],
            o.q[0],
            o.q[1],
            o.q[2],
            o.q[3],
        ];
        assert_eq!(
            row.values.map(f64::to_bits),
            want.map(f64::to_bits),
            "t = {}",
            o.t
        );
        assert_eq!(row.status, o.status);
    }
}

#[test]
fn rejected_samples_are_counted_by_reason_and_never_answered() {
    let _turn = serial();
    let dir = TempDir::new("rejected");
    let prefix = unique_prefix("rejected");
    // alignd expects 100 Hz; every 200 Hz sample has a bad interval.
    let config = dir.path("alignd.toml");
    std::fs::write(
        &config,
        "[site]\nlatitude_deg = 34.0\n[input]\nrate_hz = 100.0\n",
    )
    .unwrap();
    let log = dir.path("alignd.log");
    let mut alignd = Proc::spawn(
        "alignd",
        &binary("alignd"),
        &[
            "run",
            "--config",
            config.to_str().unwrap(),
            "--service-prefix",
            &prefix,
        ],
        &log,
    );
    // Flow control stops the replay once 2048 samples are in flight without an answer.
    let out = Command::new(binary("sensor-replay"))
        .args([
            "--service-prefix",
            &prefix,
            "play",
            "--scenario",
            "sway",
            "--duration",
            "20",
        ])
        .args([
            "--speed",
            "max",
            "--answer-timeout-s",
            "1",
            "--wait-subscriber-s",
            "20",
        ])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("alignd answered nothing"), "{stderr}");
    let status = latest_status(&prefix);
    for counter in [
        "received=2048",
        "rejected_total=2048",
        "rejected_bad_interval=2048",
    ] {
        assert!(
            status.contains(&format!(" {counter} ")),
            "{counter} in {status}"
        );
    }
    for counter in ["accepted=0", "published=0", "rejected_non_finite=0"] {
        assert!(
            status.contains(&format!(" {counter} ")),
            "{counter} in {status}"
        );
    }
    alignd.signal("TERM");
    let (status, _) = alignd.finish(Duration::from_secs(20));
    let text = read_log(&log);
    assert_eq!(status.code(), Some(0), "{text}");
    // Logged once per burst: the first rejection, then the count at the end of the burst.
    assert_eq!(text.matches("rejected IMU sample").count(), 1, "{text}");
    assert!(
        text.contains("2048 IMU samples rejected in a burst from seq 0"),
        "{text}"
    );
}

#[test]
fn sigterm_and_sigint_stop_alignd_cleanly_with_exit_code_0() {
    let _turn = serial();
    let dir = TempDir::new("signals");
    for signal in ["TERM", "INT"] {
        let prefix = unique_prefix(&format!("sig{signal}"));
        let log = dir.path(&format!("alignd-{signal}.log"));
        let bin = dir.path(&format!("attitude-{signal}.bin"));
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
        // The replay waits for alignd's subscriber, so alignd is up (and its signal handlers
        // installed) when it returns.
        let out = run(
            &binary("sensor-replay"),
            &[
                "--service-prefix",
                &prefix,
                "play",
                "--scenario",
                "sway",
                "--duration",
                "10",
                "--speed",
                "max",
                "--wait-subscriber-s",
                "20",
            ],
        );
        assert!(out.contains("answered 2000 of 2000"), "{out}");
        alignd.signal(signal);
        let (status, _) = alignd.finish(Duration::from_secs(20));
        let text = read_log(&log);
        assert_eq!(
            status.code(),
            Some(0),
            "alignd after SIG{signal}: {status}\n{text}"
        );
        assert!(text.contains("alignd stopped cleanly"), "{text}");
        // Drained and closed: every answer is in the recording.
        let (_, records) = read_attitude_recording(File::open(&bin).unwrap()).unwrap();
        assert_eq!(records.len(), 2000);
        assert!(records
            .iter()
            .enumerate()
            .all(|(k, r)| r.imu_seq == k as u64));
    }
}

#[test]
fn a_restart_request_restarts_the_alignment_without_losing_samples() {
    let _turn = serial();
    let dir = TempDir::new("restart");
    let prefix = unique_prefix("restart");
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
    // 60 s of data in 15 s of wall time; the restart lands after 6 s of data, with room to spare
    // on a loaded machine (it must come at least 5 s of data before the end).
    let mut replay = Proc::spawn(
        "sensor-replay play",
        &binary("sensor-replay"),
        &[
            "--service-prefix",
            &prefix,
            "play",
            "--scenario",
            "sway",
            "--duration",
            "60",
            "--speed",
            "4",
            "--wait-subscriber-s",
            "20",
        ],
        &dir.path("replay.log"),
    );
    // Restart once the alignment has ≥ 6 s of data (and an estimate): the status says how far.
    let started = Instant::now();
    loop {
        let status = run(
            &binary("align-client"),
            &[
                "--service-prefix",
                &prefix,
                "status",
                "--count",
                "1",
                "--timeout-s",
                "10",
            ],
        );
        let elapsed: f64 = status
            .split_whitespace()
            .find_map(|f| f.strip_prefix("elapsed_s="))
            .and_then(|v| v.parse().ok())
            .unwrap_or_else(|| panic!("no elapsed_s in {status}"));
        if elapsed >= 6.0 {
            break;
        }
        assert!(
            started.elapsed() < STARTUP,
            "alignment not under way: {status}"
        );
        thread::sleep(Duration::from_millis(200));
    }
    let out = run(
        &binary("align-client"),
        &["--service-prefix", &prefix, "restart"],
    );
    assert!(out.contains("restart requested"), "{out}");
    let (status, _) = replay.finish(RUN);
    assert!(status.success(), "{}", read_log(&dir.path("replay.log")));
    alignd.signal("TERM");
    let (status, _) = alignd.finish(Duration::from_secs(20));
    assert_eq!(status.code(), Some(0), "{}", read_log(&log));

    let (_, records) = read_attitude_recording(File::open(&bin).unwrap()).unwrap();
    assert_eq!(records.len(), 12_000);
    assert!(
        records
            .iter()
            .enumerate()
            .all(|(k, r)| r.imu_seq == k as u64),
        "no sample lost"
    );
    let at = records
        .iter()
        .position(|r| r.restarts == 1)
        .expect("the restart counter increments");
    assert!(records[at..].iter().all(|r| r.restarts == 1));
    assert!(
        at > 0 && records[at - 1].state == AlignState::Coarse,
        "coarse before the restart"
    );
    // The new alignment starts at that sample: elapsed time from zero, no estimate for 5 s.
    assert!(records[at].elapsed_s < 0.01, "{:?}", records[at]);
    assert!(records[at..at + 990]
        .iter()
        .all(|r| r.state == AlignState::Initialising && r.yaw_deg.is_nan()));
    assert!(records.last().unwrap().elapsed_s < 60.0 - 2.0);
}
