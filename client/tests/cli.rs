//! `align-client` from the user's side: run the binary, play alignd in the test, check what it
//! prints and how it exits.

use std::io::Read;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::thread;
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use rustix::process::{kill_process, Pid, Signal};
use sins_align_client::services::{open_or_create_attitude, open_or_create_status};
use sins_align_client::{
    create_node, AlignState, AlignStatus, AttitudePublisher, AttitudeSample, ControlListener,
    StatusPublisher,
};

const TIMEOUT: Duration = Duration::from_secs(10);

fn unique_prefix(test: &str) -> String {
    format!("test-{}-cli-{test}", std::process::id())
}

/// A running `align-client`, killed and reaped on drop so a failing test leaves none behind.
struct AlignClient(Child);

impl Drop for AlignClient {
    fn drop(&mut self) {
        // Normally it has exited already; then both calls are harmless.
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn spawn(args: &[&str]) -> AlignClient {
    AlignClient(
        Command::new(env!("CARGO_BIN_EXE_align-client"))
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("align-client starts"),
    )
}

/// Waits up to `TIMEOUT` for the client to exit and returns its status, stdout and stderr.
fn finish(mut client: AlignClient) -> (ExitStatus, String, String) {
    let child = &mut client.0;
    let start = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        assert!(
            start.elapsed() < TIMEOUT,
            "align-client did not exit within {TIMEOUT:?}"
        );
        thread::sleep(Duration::from_millis(5));
    };
    let stdout = read_all(child.stdout.take());
    let stderr = read_all(child.stderr.take());
    (status, stdout, stderr)
}

fn read_all(pipe: Option<impl Read>) -> String {
    let mut text = String::new();
    pipe.expect("piped")
        .read_to_string(&mut text)
        .expect("UTF-8 output");
    text
}

/// Blocks until `count` returns at least one subscriber (the child has opened its port).
fn wait_for_subscriber(count: impl Fn() -> usize) {
    let start = Instant::now();
    while count() == 0 {
        assert!(start.elapsed() < TIMEOUT, "align-client never subscribed");
        thread::sleep(Duration::from_millis(5));
    }
}

fn attitude(imu_t_ns: u64, yaw_deg: f64) -> AttitudeSample {
    AttitudeSample {
        state: AlignState::Coarse.into(),
        imu_t_ns,
        q_b_n: [0.5, 0.5, -0.5, 0.5],
        pitch_deg: 0.1 + 0.2,
        roll_deg: -1.25,
        yaw_deg,
        heading_deg: (-yaw_deg).rem_euclid(360.0),
        sigma_deg: [0.01, 0.01, 0.5],
        elapsed_s: 1.5,
        ..AttitudeSample::default()
    }
}

#[test]
fn watch_csv_prints_the_contract_at_full_precision_then_exits_after_count() {
    let prefix = unique_prefix("csv");
    let child = spawn(&[
        "watch",
        "--csv",
        "--count",
        "3",
        "--service-prefix",
        &prefix,
    ]);
    let node = create_node("alignd-test").unwrap();
    let service = open_or_create_attitude(&node, &prefix).unwrap();
    wait_for_subscriber(|| service.samples.dynamic_config().number_of_subscribers());
    let mut publisher = AttitudePublisher::open_with_node(&node, &prefix).unwrap();
    for (t_ns, yaw) in [
        (5_000_000, 10.0),
        (10_000_000, -33.3),
        (15_000_000, 1.0 / 3.0),
    ] {
        publisher.publish(attitude(t_ns, yaw)).unwrap();
    }
    let (status, stdout, stderr) = finish(child);
    assert!(status.success(), "{status:?} {stderr}");
    let lines: Vec<&str> = stdout.lines().collect();
    assert_eq!(
        lines,
        [
            "t,pitch_deg,roll_deg,yaw_deg,heading_deg,qw,qx,qy,qz,status",
            "0.005,0.30000000000000004,-1.25,10,350,0.5,0.5,-0.5,0.5,coarse",
            "0.01,0.30000000000000004,-1.25,-33.3,33.3,0.5,0.5,-0.5,0.5,coarse",
            "0.015,0.30000000000000004,-1.25,0.3333333333333333,359.6666666666667,0.5,0.5,-0.5,0.5,coarse",
        ]
    );
}

#[test]
fn watch_prints_one_line_per_sample_with_latency() {
    let prefix = unique_prefix("lines");
    let child = spawn(&["watch", "--count", "2", "--service-prefix", &prefix]);
    let node = create_node("alignd-test").unwrap();
    let service = open_or_create_attitude(&node, &prefix).unwrap();
    wait_for_subscriber(|| service.samples.dynamic_config().number_of_subscribers());
    let mut publisher = AttitudePublisher::open_with_node(&node, &prefix).unwrap();
    let mut sample = attitude(5_000_000, 10.0);
    sample.imu_seq = 7;
    sample.imu_send_ns = sins_align_client::monotonic_ns();
    sample.set_method("akf").unwrap();
    publisher.publish(sample).unwrap();
    publisher.publish(AttitudeSample::default()).unwrap();
    let (status, stdout, stderr) = finish(child);
    assert!(status.success(), "{status:?} {stderr}");
    let lines: Vec<&str> = stdout.lines().collect();
    assert_eq!(lines.len(), 2, "{stdout}");
    assert!(
        lines[0].starts_with("seq=0 imu_seq=7 state=coarse elapsed_s=1.500 pitch_deg=0.300000"),
        "{}",
        lines[0]
    );
    assert!(lines[0].contains("yaw_deg=10.000000 heading_deg=350.000000"));
    assert!(lines[0].contains("method=akf"));
    let latency_us: f64 = lines[0]
        .rsplit("latency_us=")
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!(latency_us > 0.0 && latency_us < 10e6, "{latency_us}");
    assert!(
        lines[1].starts_with("seq=1 imu_seq=0 state=initialising"),
        "{}",
        lines[1]
    );
    assert!(lines[1].ends_with("latency_us=n/a"), "{}", lines[1]);
}

fn exits_zero_on(signal: Signal, extra_args: &[&str], test: &str) {
    let prefix = unique_prefix(test);
    let mut args = vec!["watch", "--service-prefix", &prefix];
    args.extend_from_slice(extra_args);
    let child = spawn(&args);
    let node = create_node("alignd-test").unwrap();
    let service = open_or_create_attitude(&node, &prefix).unwrap();
    wait_for_subscriber(|| service.samples.dynamic_config().number_of_subscribers());
    thread::sleep(Duration::from_millis(50));
    kill_process(Pid::from_child(&child.0), signal).unwrap();
    let (status, stdout, stderr) = finish(child);
    assert!(
        status.success(),
        "{status:?} stdout {stdout:?} stderr {stderr:?}"
    );
}

#[test]
fn watch_exits_zero_on_sigterm_event_mode() {
    exits_zero_on(Signal::TERM, &[], "sigterm-event");
}

#[test]
fn watch_exits_zero_on_sigint_busy_poll() {
    exits_zero_on(Signal::INT, &["--busy-poll"], "sigint-busy");
}

#[test]
fn watch_fails_when_nothing_arrives_within_the_timeout() {
    let prefix = unique_prefix("timeout");
    let (status, _, stderr) = finish(spawn(&[
        "watch",
        "--timeout-s",
        "0.2",
        "--service-prefix",
        &prefix,
    ]));
    assert_eq!(status.code(), Some(1));
    assert!(
        stderr.contains(&format!(
            "no alignd on prefix \"{prefix}\" (nothing received on {prefix}/attitude in 0.2 s)"
        )),
        "{stderr}"
    );
}

#[test]
fn status_without_alignd_gives_up_after_its_default_timeout() {
    let prefix = unique_prefix("no-alignd");
    let start = Instant::now();
    let (status, stdout, stderr) = finish(spawn(&["status", "--service-prefix", &prefix]));
    let waited = start.elapsed();
    assert_eq!(status.code(), Some(1), "{stdout} {stderr}");
    assert!(
        waited >= Duration::from_secs(5) && waited < Duration::from_secs(7),
        "{waited:?}"
    );
    assert_eq!(
        stderr.trim_end(),
        format!(
            "align-client: no alignd on prefix \"{prefix}\" (nothing received on \
             {prefix}/status in 5 s)"
        )
    );
}

#[test]
fn an_empty_or_malformed_prefix_is_a_usage_error() {
    for (prefix, reason) in [
        ("", "the service prefix is empty"),
        ("a b", "contains ' '"),
        ("a/", "has an empty"),
    ] {
        for command in ["status", "watch", "restart"] {
            let (status, _, stderr) = finish(spawn(&[command, "--service-prefix", prefix]));
            assert_eq!(status.code(), Some(2), "{command} {prefix:?}: {stderr}");
            assert!(stderr.contains("--service-prefix"), "{stderr}");
            assert!(stderr.contains(reason), "{stderr}");
        }
    }
}

#[test]
fn status_skips_a_stale_status_and_shows_the_next_current_one() {
    let prefix = unique_prefix("stale");
    let child = spawn(&[
        "status",
        "--count",
        "1",
        "--max-age-s",
        "3",
        "--service-prefix",
        &prefix,
    ]);
    let node = create_node("alignd-test").unwrap();
    let service = open_or_create_status(&node, &prefix).unwrap();
    wait_for_subscriber(|| service.samples.dynamic_config().number_of_subscribers());
    let publisher = StatusPublisher::open_with_node(&node, &prefix).unwrap();
    let now = sins_align_client::monotonic_ns();
    publisher
        .publish_raw(AlignStatus {
            received: 1,
            publish_ns: now - 10_000_000_000,
            started_ns: now - 20_000_000_000,
            ..AlignStatus::default()
        })
        .unwrap();
    publisher
        .publish(AlignStatus {
            received: 2,
            ..AlignStatus::default()
        })
        .unwrap();
    let (status, stdout, stderr) = finish(child);
    assert!(status.success(), "{status:?} {stderr}");
    let lines: Vec<&str> = stdout.lines().collect();
    assert_eq!(lines.len(), 1, "{stdout}");
    assert!(lines[0].contains(" received=2 "), "{}", lines[0]);
    let age_s: f64 = lines[0]
        .split("age_s=")
        .nth(1)
        .and_then(|rest| rest.split(' ').next())
        .unwrap()
        .parse()
        .unwrap();
    assert!((0.0..3.0).contains(&age_s), "{}", lines[0]);
}

#[test]
fn status_with_only_a_stale_status_says_so() {
    let prefix = unique_prefix("only-stale");
    let child = spawn(&[
        "status",
        "--count",
        "1",
        "--timeout-s",
        "1",
        "--service-prefix",
        &prefix,
    ]);
    let node = create_node("alignd-test").unwrap();
    let service = open_or_create_status(&node, &prefix).unwrap();
    wait_for_subscriber(|| service.samples.dynamic_config().number_of_subscribers());
    let publisher = StatusPublisher::open_with_node(&node, &prefix).unwrap();
    publisher
        .publish_raw(AlignStatus {
            publish_ns: sins_align_client::monotonic_ns() - 10_000_000_000,
            ..AlignStatus::default()
        })
        .unwrap();
    let (status, stdout, stderr) = finish(child);
    assert_eq!(status.code(), Some(1), "{stdout} {stderr}");
    assert_eq!(stdout, "");
    assert!(
        stderr.contains(&format!(
            "the alignd on prefix \"{prefix}\" sent nothing on {prefix}/status for 1 s \
             (after 0 samples; skipped a stale sample published 10.0 s ago)"
        )),
        "{stderr}"
    );
}

#[test]
fn watch_warns_about_a_service_created_with_default_qos() {
    let prefix = unique_prefix("defaults");
    let consumer = create_node("default-qos-consumer").unwrap();
    let _created = consumer
        .service_builder(&ServiceName::new(&format!("{prefix}/attitude")).unwrap())
        .publish_subscribe::<AttitudeSample>()
        .create()
        .unwrap();
    let (status, _, stderr) = finish(spawn(&[
        "watch",
        "--timeout-s",
        "0.2",
        "--service-prefix",
        &prefix,
    ]));
    assert_eq!(status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains(&format!(
            "align-client: warning: service \"{prefix}/attitude\" was created by another \
             process with subscriber_max_buffer_size = 2 (wanted 4096); opened it as it is"
        )),
        "{stderr}"
    );
}

#[test]
fn status_prints_counters_and_latency() {
    let prefix = unique_prefix("status");
    let child = spawn(&["status", "--count", "1", "--service-prefix", &prefix]);
    let node = create_node("alignd-test").unwrap();
    let service = open_or_create_status(&node, &prefix).unwrap();
    wait_for_subscriber(|| service.samples.dynamic_config().number_of_subscribers());
    let publisher = StatusPublisher::open_with_node(&node, &prefix).unwrap();
    publisher
        .publish(AlignStatus {
            state: AlignState::Aligned.into(),
            received: 200,
            accepted: 198,
            rejected_total: 2,
            rejected_non_finite: 2,
            latency_p50_ns: 4_000,
            latency_max_ns: 61_500,
            latency_count: 198,
            ..AlignStatus::default()
        })
        .unwrap();
    let (status, stdout, stderr) = finish(child);
    assert!(status.success(), "{status:?} {stderr}");
    let line = stdout.trim_end();
    assert!(line.starts_with("state=aligned elapsed_s=0.000 received=200 accepted=198 rejected_total=2 rejected_non_finite=2"), "{line}");
    assert!(line.contains("latency_p50_us=4.0"), "{line}");
    assert!(
        line.contains(" latency_max_us=61.5 latency_count=198 age_s="),
        "{line}"
    );
    // Published just now by a publisher opened just before.
    let field = |name: &str| -> f64 {
        line.split(&format!(" {name}="))
            .nth(1)
            .and_then(|rest| rest.split(' ').next())
            .unwrap()
            .parse()
            .unwrap()
    };
    assert!((0.0..3.0).contains(&field("age_s")), "{line}");
    assert!((0.0..3.0).contains(&field("uptime_s")), "{line}");
}

#[test]
fn restart_reaches_alignd_and_fails_without_it() {
    let prefix = unique_prefix("restart");
    let (status, _, stderr) = finish(spawn(&["restart", "--service-prefix", &prefix]));
    assert_eq!(status.code(), Some(1));
    assert!(stderr.contains("no alignd listens"), "{stderr}");

    let listener = ControlListener::open(&prefix).unwrap();
    let (status, stdout, stderr) = finish(spawn(&["restart", "--service-prefix", &prefix]));
    assert!(status.success(), "{status:?} {stderr}");
    assert!(stdout.contains("1 listener(s) notified"), "{stdout}");
    assert!(listener.restart_requested().unwrap());
}
