//! Cross-process reliability tests (issue 5): bad samples, process faults and overload, each
//! against the real `alignd`, `sensor-replay` and `align-client` binaries. Each row of
//! the README's "Failure behaviour" table names the test here that checks it.
//!
//! Run `cargo build --release --workspace` first (the tests start the release binaries). Every
//! test uses its own service prefix and temporary directory and kills its children on drop.

mod common;

use std::collections::HashMap;
use std::fs::File;
use std::thread;
use std::time::{Duration, Instant};

use common::{binary, latest_status, read_log, serial, status, unique_prefix, Proc, TempDir};
use sins_align::io::recording::read_attitude_recording;
use sins_align::lifecycle::AlignState;
use sins_align_client::{AttitudeSubscriber, WaitMode};

const STARTUP: Duration = Duration::from_secs(20);
const RUN: Duration = Duration::from_secs(120);

/// The `key=value` fields of an `align-client status` line.
fn fields(line: &str) -> HashMap<String, String> {
    line.split_whitespace()
        .filter_map(|f| f.split_once('='))
        .map(|(k, v)| (k.to_owned(), v.to_owned()))
        .collect()
}

/// A counter of a status line.
fn counter(status: &HashMap<String, String>, name: &str) -> u64 {
    status
        .get(name)
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no counter {name} in {status:?}"))
}

/// The start of the CSV row answering sample k of a replay: `t,` with t = (k + 1) · 5 ms.
fn t_prefix(k: u64) -> String {
    format!("{},", ((k + 1) * 5_000_000) as f64 / 1e9)
}

/// The latest status of `prefix` as counters.
fn final_status(prefix: &str) -> HashMap<String, String> {
    fields(latest_status(prefix).trim())
}

/// The status without waiting for a new interval.
fn status_now(prefix: &str) -> HashMap<String, String> {
    fields(status(prefix).trim())
}

/// Exact accounting: every received sample accepted or rejected, every accepted one answered.
fn assert_accounting(s: &HashMap<String, String>) {
    let (received, accepted, rejected) = (
        counter(s, "received"),
        counter(s, "accepted"),
        counter(s, "rejected_total"),
    );
    assert_eq!(
        received,
        accepted + rejected,
        "received = accepted + rejected: {s:?}"
    );
    let by_reason: u64 = [
        "rejected_non_finite",
        "rejected_out_of_range",
        "rejected_time_backwards",
        "rejected_bad_interval",
        "rejected_bad_layout",
    ]
    .iter()
    .map(|r| counter(s, r))
    .sum();
    assert_eq!(rejected, by_reason, "rejected by reason: {s:?}");
    assert_eq!(
        counter(s, "published"),
        accepted,
        "published = accepted: {s:?}"
    );
    assert_eq!(counter(s, "dropped"), 0, "{s:?}");
}

fn alignd(dir: &TempDir, prefix: &str, tag: &str, extra: &[&str]) -> Proc {
    let mut args = vec!["run", "--latitude", "34", "--service-prefix", prefix];
    args.extend_from_slice(extra);
    Proc::spawn(
        "alignd",
        &binary("alignd"),
        &args,
        &dir.path(&format!("{tag}-alignd.log")),
    )
}

/// `sensor-replay play --scenario sway --duration S --speed SPEED` plus `extra`.
fn replay(
    dir: &TempDir,
    prefix: &str,
    tag: &str,
    duration: &str,
    speed: &str,
    extra: &[&str],
) -> Proc {
    replay_scenario(dir, prefix, tag, "sway", duration, speed, extra)
}

/// `sensor-replay play --scenario NAME` (see [`replay`]).
fn replay_scenario(
    dir: &TempDir,
    prefix: &str,
    tag: &str,
    scenario: &str,
    duration: &str,
    speed: &str,
    extra: &[&str],
) -> Proc {
    let mut args = vec![
        "--service-prefix",
        prefix,
        "play",
        "--scenario",
        scenario,
        "--duration",
        duration,
        "--speed",
        speed,
        "--wait-subscriber-s",
        "20",
    ];
    args.extend_from_slice(extra);
    Proc::spawn(
        "sensor-replay play",
        &binary("sensor-replay"),
        &args,
        &dir.path(&format!("{tag}-replay.log")),
    )
}

/// Waits for a replay to succeed and returns its summary line.
fn replay_ok(dir: &TempDir, tag: &str, replay: &mut Proc) -> String {
    let (status, lines) = replay.finish(RUN);
    let log = read_log(&dir.path(&format!("{tag}-replay.log")));
    assert!(status.success(), "sensor-replay {tag}: {status}\n{log}");
    lines.join("\n")
}

/// `align-client watch --csv` (optionally `--count N`); returns once its subscriber exists.
fn watch(dir: &TempDir, prefix: &str, tag: &str, count: Option<usize>, timeout_s: &str) -> Proc {
    let count = count.map(|c| c.to_string());
    let mut args = vec![
        "--service-prefix",
        prefix,
        "watch",
        "--csv",
        "--timeout-s",
        timeout_s,
    ];
    if let Some(count) = &count {
        args.extend_from_slice(&["--count", count]);
    }
    let mut p = Proc::spawn(
        "align-client watch",
        &binary("align-client"),
        &args,
        &dir.path(&format!("{tag}-watch.log")),
    );
    assert_eq!(
        p.line(STARTUP),
        "t,pitch_deg,roll_deg,yaw_deg,heading_deg,qw,qx,qy,qz,status",
        "{tag}"
    );
    p
}

/// Stops alignd with SIGTERM and checks it exits 0; returns its log.
fn stop(dir: &TempDir, tag: &str, mut alignd: Proc) -> String {
    assert!(
        alignd.is_running(),
        "alignd {tag} died:\n{}",
        read_log(&dir.path(&format!("{tag}-alignd.log")))
    );
    alignd.signal("TERM");
    let (status, _) = alignd.finish(Duration::from_secs(20));
    let log = read_log(&dir.path(&format!("{tag}-alignd.log")));
    assert_eq!(
        status.code(),
        Some(0),
        "alignd {tag} after SIGTERM: {status}\n{log}"
    );
    log
}

/// Item 1: every kind of bad sample, injected by `sensor-replay --inject`, is rejected and
/// counted by reason, logged once per burst, never answered; gaps by sequence number and by
/// time are bridged up to 20 samples and counted; a longer gap restarts the alignment with one
/// `fault` answer; alignd keeps running and exits 0.
#[test]
fn injected_bad_samples_are_counted_by_reason_and_gaps_follow_the_policy() {
    let _turn = serial();
    let dir = TempDir::new("inject");
    let prefix = unique_prefix("inject");
    let bin = dir.path("attitude.bin");
    let daemon = alignd(
        &dir,
        &prefix,
        "inject",
        &["--record-attitude", bin.to_str().unwrap()],
    );
    let inject = "nan@1000,inf@1001,spike@1500,backwards@2000,repeat@2500,interval@3000,\
                  layout@3500,gap@4000:5,timegap@4500:3,gap@5000:50";
    // On a still base every short, explained gap can be filled without error; the time gap is
    // not explained by seq (a clock step or unannounced losses) and restarts, as does the
    // 50-sample gap.
    let mut play = replay_scenario(
        &dir,
        &prefix,
        "inject",
        "static",
        "30",
        "max",
        &["--inject", inject],
    );
    let summary = replay_ok(&dir, "inject", &mut play);
    // 6000 samples, 58 not sent, 7 rejected.
    assert!(
        summary.contains("sent 5942 samples") && summary.contains("answered 5935 of 5942"),
        "{summary}"
    );

    let s = final_status(&prefix);
    assert_accounting(&s);
    for (name, want) in [
        ("received", 5942),
        ("accepted", 5935),
        ("rejected_total", 7),
        ("rejected_non_finite", 2),
        ("rejected_out_of_range", 1),
        ("rejected_time_backwards", 2),
        ("rejected_bad_interval", 1),
        ("rejected_bad_layout", 1),
        ("gaps", 3),
        ("missing_samples", 5 + 3 + 50),
        ("restarts", 2),
    ] {
        assert_eq!(counter(&s, name), want, "{name}: {s:?}");
    }

    let log = stop(&dir, "inject", daemon);
    // Once per burst: one line per reason run (time_backwards twice: two separate bursts).
    assert_eq!(log.matches("rejected IMU sample").count(), 6, "{log}");
    assert!(
        log.contains("2 IMU samples rejected in a burst from seq 1000"),
        "{log}"
    );
    assert!(
        log.contains("50 sample intervals without data (bridged only up to 0.1 s = 20 intervals"),
        "{log}"
    );
    assert!(
        log.contains("the time jumped by 3 sample intervals that no missing seq and no rejected record explain"),
        "{log}"
    );
    assert_eq!(log.matches("bridged a gap").count(), 1, "{log}");

    // Rejected samples are never answered; the sample after the long gap is answered `fault`
    // and starts a new alignment.
    let (_, records) = read_attitude_recording(File::open(&bin).unwrap()).unwrap();
    assert_eq!(records.len(), 5935);
    // Before the timegap at 4500 seq equals the source index.
    for k in [1000, 1001, 1500, 2000, 2500, 3000, 3500] {
        assert!(records.iter().all(|r| r.imu_seq != k), "seq {k} answered");
    }
    let t_ns = |k: u64| (k + 1) * 5_000_000;
    for k in (4000..4005).chain(4500..4503).chain(5000..5050) {
        assert!(
            records.iter().all(|r| r.imu_t_ns != t_ns(k)),
            "dropped sample {k} answered"
        );
    }
    let at = records
        .iter()
        .position(|r| r.imu_t_ns == t_ns(5050))
        .unwrap();
    assert_eq!(
        records[at].imu_seq, 5047,
        "seq renumbered after the timegap"
    );
    assert_eq!(records[at].state, AlignState::Fault, "{:?}", records[at]);
    assert_eq!(records[at].restarts, 2);
    assert_eq!(records[at + 1].state, AlignState::Initialising);
    // The first fault is the answer after the time gap.
    let first = records
        .iter()
        .position(|r| r.state == AlignState::Fault)
        .unwrap();
    assert_eq!(records[first].imu_t_ns, t_ns(4503), "{:?}", records[first]);
    assert_eq!(records[first].restarts, 1);
    assert_eq!(records[first - 1].state, AlignState::Coarse);
    assert!(records[..first].iter().all(|r| r.restarts == 0));
}

/// Item 1: one timestamp an hour ahead (a corrupted clock) is accepted as a long gap (restart),
/// then the real stream behind it is rejected as going back in time only until 21 consistent
/// samples show that the outlier was the odd one: alignd follows the stream again (a second
/// restart) instead of rejecting it for ever.
#[test]
fn a_timestamp_far_in_the_future_costs_21_samples_and_two_restarts() {
    let _turn = serial();
    let dir = TempDir::new("future");
    let prefix = unique_prefix("future");
    let daemon = alignd(&dir, &prefix, "future", &[]);
    let mut play = replay(
        &dir,
        &prefix,
        "future",
        "10",
        "max",
        &["--inject", "future@500"],
    );
    let summary = replay_ok(&dir, "future", &mut play);
    assert!(summary.contains("answered 1979 of 2000"), "{summary}");
    let s = final_status(&prefix);
    assert_accounting(&s);
    for (name, want) in [
        ("received", 2000),
        ("accepted", 1979),
        ("rejected_time_backwards", 21),
        ("rejected_total", 21),
        ("gaps", 1),
        ("missing_samples", 720_000),
        ("restarts", 2),
    ] {
        assert_eq!(counter(&s, name), want, "{name}: {s:?}");
    }
    let log = stop(&dir, "future", daemon);
    assert!(log.contains("the IMU stream started over"), "{log}");
}

/// Item 3: kill -9 the replay mid-stream, start a new one that resumes the stream further on:
/// alignd keeps running, counts the gap and restarts the alignment (the gap is beyond the
/// bridging limit), and answers every sample of the new replay.
#[test]
fn a_killed_replay_is_followed_by_a_new_one_and_alignd_continues_by_the_gap_policy() {
    let _turn = serial();
    let dir = TempDir::new("killreplay");
    let prefix = unique_prefix("killreplay");
    let daemon = alignd(&dir, &prefix, "killreplay", &[]);
    let mut first = replay(&dir, &prefix, "first", "60", "10", &[]);
    let started = Instant::now();
    loop {
        let s = status_now(&prefix);
        if counter(&s, "accepted") >= 1000 {
            break;
        }
        assert!(started.elapsed() < STARTUP, "replay not under way: {s:?}");
        thread::sleep(Duration::from_millis(100));
    }
    first.signal("KILL");
    let (status_first, _) = first.finish(Duration::from_secs(10));
    assert!(!status_first.success());
    // Everything the killed replay sent is processed by the next status.
    let s = final_status(&prefix);
    assert_accounting(&s);
    let sent = counter(&s, "accepted");
    assert!((1000..12_000).contains(&sent), "{s:?}");
    assert_eq!(counter(&s, "received"), sent);

    let from = (sent + 100).to_string();
    let mut second = replay(&dir, &prefix, "second", "60", "max", &["--from", &from]);
    let summary = replay_ok(&dir, "second", &mut second);
    let rest = 12_000 - sent - 100;
    assert!(
        summary.contains(&format!("answered {rest} of {rest}")),
        "{summary}"
    );

    let s = final_status(&prefix);
    assert_accounting(&s);
    assert_eq!(counter(&s, "received"), sent + rest, "{s:?}");
    assert_eq!(counter(&s, "rejected_total"), 0, "{s:?}");
    assert_eq!(
        (counter(&s, "gaps"), counter(&s, "missing_samples")),
        (1, 100),
        "{s:?}"
    );
    assert_eq!(counter(&s, "restarts"), 1, "{s:?}");
    let log = stop(&dir, "killreplay", daemon);
    assert!(log.contains("100 sample intervals without data"), "{log}");
}

/// Item 3: kill -9 alignd and start it again: the new alignd removes the dead one's iceoryx2
/// resources (its publisher slots on P/attitude and P/status), serves again, and a consumer
/// that kept running receives the new answers without being restarted.
#[test]
fn a_killed_alignd_restarts_and_running_subscribers_receive_again() {
    let _turn = serial();
    let dir = TempDir::new("killalignd");
    let prefix = unique_prefix("killalignd");
    let mut first = alignd(&dir, &prefix, "first", &[]);
    let mut consumer = watch(&dir, &prefix, "consumer", None, "60");
    let mut play = replay(&dir, &prefix, "first", "10", "max", &[]);
    assert!(replay_ok(&dir, "first", &mut play).contains("answered 2000 of 2000"));
    for k in 0..2000 {
        let row = consumer.line(STARTUP);
        assert!(row.starts_with(&t_prefix(k)), "row {k}: {row}");
    }

    first.signal("KILL");
    let (status, _) = first.finish(Duration::from_secs(10));
    assert!(!status.success());

    let second = alignd(&dir, &prefix, "second", &[]);
    let mut play = replay(&dir, &prefix, "second", "10", "max", &[]);
    let summary = replay_ok(&dir, "second", &mut play);
    assert!(summary.contains("answered 2000 of 2000"), "{summary}");
    // The same consumer process receives the new alignd's answers.
    for k in 0..2000 {
        let row = consumer
            .try_line(STARTUP)
            .unwrap_or_else(|| panic!("consumer got no row {k} from the restarted alignd"));
        assert!(row.starts_with(&t_prefix(k)), "row {k}: {row}");
    }
    assert!(consumer.is_running());

    let s = final_status(&prefix);
    assert_accounting(&s);
    assert_eq!(counter(&s, "received"), 2000, "{s:?}");
    let log = stop(&dir, "second", second);
    assert!(!log.contains("ERROR"), "{log}");
}

/// Items 3 and 4: replay at 500× real time (100 000 samples/s, far beyond any IMU) to four
/// consumers; one is stalled (SIGSTOP) and one killed with SIGKILL mid-stream. alignd never
/// blocks: the replay (flow-controlled by alignd's answers) finishes, the two healthy consumers
/// receive every answer without a loss, nothing is lost inside alignd (received = accepted +
/// rejected, published = accepted), and the stalled consumer, once continued, reports its own
/// overflow losses. Not `--speed max`: alignd then answers as fast as it can (about 300 000
/// samples/s here), and a healthy consumer that the loaded 2-core machine deschedules for the
/// 13 ms its 4096-sample buffer lasts at that rate loses samples by design (safe overflow), which
/// is not what this test is about; at 100 000 samples/s the buffer lasts 41 ms.
#[test]
fn overload_with_a_stalled_and_a_killed_consumer_loses_nothing_inside_alignd() {
    let _turn = serial();
    const N: usize = 24_000;
    let dir = TempDir::new("overload");
    let prefix = unique_prefix("overload");
    let daemon = alignd(&dir, &prefix, "overload", &[]);
    let mut healthy: Vec<Proc> = (0..2)
        .map(|i| watch(&dir, &prefix, &format!("healthy{i}"), Some(N), "60"))
        .collect();
    let mut stalled = watch(&dir, &prefix, "stalled", None, "60");
    let mut killed = watch(&dir, &prefix, "killed", None, "60");
    // A first second of data reaches every consumer (so that the stalled one can tell its
    // losses from sequence gaps) ...
    let mut warmup = replay(&dir, &prefix, "warmup", "1", "max", &[]);
    assert!(replay_ok(&dir, "warmup", &mut warmup).contains("answered 200 of 200"));
    for _ in 0..200 {
        stalled.line(STARTUP);
        killed.line(STARTUP);
    }
    // ... then one consumer stalls, and the stream goes on at maximum speed (the same stream:
    // --from keeps seq and times, so alignd sees no gap).
    stalled.signal("STOP");
    let mut play = replay(&dir, &prefix, "overload", "120", "500", &["--from", "200"]);
    for _ in 0..1000 {
        killed.line(STARTUP);
    }
    killed.signal("KILL");

    let summary = replay_ok(&dir, "overload", &mut play);
    let rest = N - 200;
    assert!(
        summary.contains(&format!("answered {rest} of {rest}")),
        "{summary}"
    );
    for (i, consumer) in healthy.iter_mut().enumerate() {
        let (status, rows) = consumer.finish(RUN);
        let log = read_log(&dir.path(&format!("healthy{i}-watch.log")));
        assert!(status.success(), "healthy consumer {i}: {status}\n{log}");
        assert_eq!(rows.len(), N, "healthy consumer {i}");
        assert!(!log.contains("lost"), "healthy consumer {i}: {log}");
    }
    let s = final_status(&prefix);
    assert_accounting(&s);
    for name in ["received", "accepted", "published"] {
        assert_eq!(counter(&s, name), N as u64, "{name}: {s:?}");
    }

    // The stalled consumer's 4096-sample buffer overflowed: once continued, it reads the 4096
    // latest answers (SIGCONT does not stop it), and on SIGTERM says how many it lost.
    stalled.signal("CONT");
    for k in 0..4096 {
        stalled
            .try_line(STARTUP)
            .unwrap_or_else(|| panic!("stalled consumer: no row {k} after SIGCONT"));
    }
    assert_eq!(stalled.try_line(Duration::from_millis(500)), None);
    stalled.signal("TERM");
    let (exit, rows) = stalled.finish(Duration::from_secs(30));
    let log = read_log(&dir.path("stalled-watch.log"));
    assert!(exit.success(), "{exit}: {log}");
    assert!(rows.is_empty());
    let lost: u64 = log
        .split("align-client: ")
        .nth(1)
        .and_then(|l| l.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no loss report: {log}"));
    assert!(log.contains("attitude samples lost"), "{log}");
    let received = 200 + 4096;
    assert_eq!(
        received + lost,
        N as u64,
        "stalled: {received} received, {lost} lost\n{log}"
    );

    stop(&dir, "overload", daemon);
}

/// `--parallel-axes` notifies `P/attitude` once per wake-up's batch: at maximum speed (a backlog
/// per wake-up) every answer still reaches the event-mode subscribers, the last one included, and
/// every answer's latency is recorded, at its notification (the status's count equals the
/// answers). The consumer here waits for notifications only (30 s per wait, no polling), so an
/// answer never notified would end its wait without the last answer. (That each batch's end
/// flushes the sink is tested in `alignd::pipeline`; a status notifies what is held too, so
/// here a missed flush would only delay the last answers by up to the 1 s status interval.)
#[test]
fn parallel_axes_at_maximum_speed_answer_notify_and_time_every_sample() {
    let _turn = serial();
    const N: u64 = 12_000;
    let dir = TempDir::new("batched");
    let prefix = unique_prefix("batched");
    let daemon = alignd(&dir, &prefix, "batched", &["--parallel-axes"]);
    let (ready_tx, ready) = std::sync::mpsc::channel();
    let consumer = {
        let prefix = prefix.clone();
        thread::spawn(move || {
            let mut answers = AttitudeSubscriber::open(&prefix, WaitMode::Event).unwrap();
            ready_tx.send(()).unwrap();
            let mut received = 0;
            let mut last = None;
            while let Some(answer) = answers.recv_timeout(Duration::from_secs(30)).unwrap() {
                received += 1;
                last = Some(answer.imu_seq);
                if answer.imu_seq == N - 1 {
                    break;
                }
            }
            (received, answers.lost(), last)
        })
    };
    ready.recv().unwrap();
    let mut play = replay(&dir, &prefix, "batched", "60", "max", &[]);
    let summary = replay_ok(&dir, "batched", &mut play);
    assert!(
        summary.contains(&format!("answered {N} of {N}")),
        "{summary}"
    );
    let (received, lost, last) = consumer.join().unwrap();
    assert_eq!(
        last,
        Some(N - 1),
        "the last answer reached the event-mode consumer"
    );
    // A consumer descheduled for long may lose its oldest answers (safe overflow); it counts them.
    assert_eq!(received + lost, N, "{received} received, {lost} lost");
    let s = final_status(&prefix);
    assert_accounting(&s);
    for name in ["received", "accepted", "published", "latency_count"] {
        assert_eq!(counter(&s, name), N, "{name}: {s:?}");
    }
    stop(&dir, "batched", daemon);
}

/// Whether this test runs as root (it can then drop to another user).
fn is_root() -> bool {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find_map(|l| l.strip_prefix("Uid:"))
                .map(|l| l.split_whitespace().next() == Some("0"))
        })
        .unwrap_or(false)
}

/// Item 6: iceoryx2 0.10 (without its `dev_permissions` feature) creates every resource of
/// the services owner-only: static service configs 0400, dynamic configs, data segments and
/// node monitors 0600, the directories under /tmp/iceoryx2 0750. Another user can therefore
/// neither publish on P/imu nor read P/attitude or P/status: it cannot even create a node.
/// Run as root (CI), the test drops to `nobody` with setpriv; otherwise it is skipped.
#[test]
fn another_user_can_neither_publish_imu_nor_read_attitude() {
    let _turn = serial();
    use std::os::unix::fs::PermissionsExt;
    let setpriv = std::path::Path::new("/usr/bin/setpriv");
    if !is_root() || !setpriv.exists() {
        eprintln!("skipped: needs root and /usr/bin/setpriv to act as another user");
        return;
    }
    let dir = TempDir::new("perm");
    let prefix = unique_prefix("perm");
    let daemon = alignd(&dir, &prefix, "perm", &[]);
    let mut play = replay(&dir, &prefix, "perm", "1", "max", &[]);
    assert!(replay_ok(&dir, "perm", &mut play).contains("answered 200 of 200"));

    // Copies that `nobody` can execute, wherever the checkout lies.
    let bin_dir = dir.path("bin");
    std::fs::create_dir_all(&bin_dir).unwrap();
    std::fs::set_permissions(dir.path(""), std::fs::Permissions::from_mode(0o755)).unwrap();
    std::fs::set_permissions(&bin_dir, std::fs::Permissions::from_mode(0o755)).unwrap();
    for name in ["align-client", "sensor-replay"] {
        std::fs::copy(binary(name), bin_dir.join(name)).unwrap();
    }
    let as_nobody = |name: &str, args: &[&str]| {
        let out = std::process::Command::new(setpriv)
            .args(["--reuid=65534", "--regid=65534", "--clear-groups"])
            .arg(bin_dir.join(name))
            .args(["--service-prefix", &prefix])
            .args(args)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
        assert!(
            !out.status.success(),
            "{name} {args:?} as nobody succeeded: {stderr}"
        );
        assert!(
            stderr.contains("cannot create iceoryx2 node"),
            "{name} {args:?} as nobody: {stderr}"
        );
    };
    as_nobody(
        "sensor-replay",
        &[
            "play",
            "--scenario",
            "sway",
            "--duration",
            "1",
            "--wait-subscriber-s",
            "2",
        ],
    );
    as_nobody(
        "align-client",
        &["watch", "--count", "1", "--timeout-s", "2"],
    );
    as_nobody(
        "align-client",
        &["status", "--count", "1", "--timeout-s", "2"],
    );

    // Every resource is owner-only (the 16-byte global management segment is world-readable
    // by design, iceoryx2 #1810, and holds no service data).
    let mut checked = 0;
    for root in ["/tmp/iceoryx2/services", "/tmp/iceoryx2/nodes", "/dev/shm"] {
        let Ok(entries) = std::fs::read_dir(root) else {
            continue;
        };
        for entry in entries.flatten() {
            let name = entry.file_name().to_string_lossy().into_owned();
            if !name.starts_with("iox2_") || name.ends_with(".global_mgmt") {
                continue;
            }
            let Ok(meta) = entry.metadata() else { continue };
            if meta.is_file() {
                let mode = meta.permissions().mode() & 0o777;
                assert_eq!(mode & 0o077, 0, "{root}/{name} has mode {mode:o}");
                checked += 1;
            }
        }
    }
    assert!(checked > 0, "no iceoryx2 resource found");

    let s = final_status(&prefix);
    assert_eq!(counter(&s, "received"), 200, "{s:?}");
    stop(&dir, "perm", daemon);
}

/// A stalled alignd (SIGSTOP for 1 s, then SIGCONT, e.g. a debugger or an overloaded machine)
/// loses nothing: `P/imu` buffers 4096 samples (20 s at 200 Hz) per subscriber, the replay's
/// flow control waits for the answers, and SIGCONT is not a stop request for either process.
#[test]
fn a_stopped_and_continued_alignd_loses_nothing() {
    let _turn = serial();
    let dir = TempDir::new("stopcont");
    let prefix = unique_prefix("stopcont");
    let daemon = alignd(&dir, &prefix, "stopcont", &[]);
    // 20 s of data in 2 s of wall time.
    let mut play = replay(&dir, &prefix, "stopcont", "20", "10", &[]);
    thread::sleep(Duration::from_millis(700));
    daemon.signal("STOP");
    thread::sleep(Duration::from_secs(1));
    daemon.signal("CONT");
    let summary = replay_ok(&dir, "stopcont", &mut play);
    assert!(summary.contains("answered 4000 of 4000"), "{summary}");
    let s = final_status(&prefix);
    assert_accounting(&s);
    assert_eq!(counter(&s, "accepted"), 4000, "{s:?}");
    assert_eq!(counter(&s, "gaps"), 0, "{s:?}");
    let log = stop(&dir, "stopcont", daemon);
    // Only the SIGTERM of `stop` ended it.
    assert_eq!(log.matches("SIGINT/SIGTERM: draining").count(), 1, "{log}");
}
