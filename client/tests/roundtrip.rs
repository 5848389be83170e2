//! Same-process iceoryx2 round trips through the public API, each on its own service prefix.

use std::thread;
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use sins_align_client::services::{
    open_or_create_attitude, open_or_create_imu, open_or_create_status,
};
use sins_align_client::{
    create_node, request_restart, AlignState, AlignStatus, AttitudePublisher, AttitudeSample,
    AttitudeSubscriber, ControlListener, ImuPublisher, ImuSample, ImuSubscriber, SampleKind,
    StatusPublisher, StatusSubscriber, WaitMode,
};

const SAMPLES: u64 = 1000;
const PERIOD_NS: u64 = 5_000_000;
const TIMEOUT: Duration = Duration::from_secs(10);

/// A prefix no other test, test binary or run on this machine uses at the same time.
fn unique_prefix(test: &str) -> String {
    format!("test-{}-{test}", std::process::id())
}

fn imu(seq: u64) -> ImuSample {
    ImuSample::new(
        SampleKind::Increment,
        seq,
        (seq + 1) * PERIOD_NS,
        PERIOD_NS,
        [seq as f64 * 1e-6, -1e-7, 2e-7],
        [0.0, 1e-3, 9.8 * 0.005],
    )
}

fn assert_in_order(subscriber: &mut ImuSubscriber, count: u64) {
    for seq in 0..count {
        let sample = subscriber
            .recv_timeout(TIMEOUT)
            .unwrap()
            .unwrap_or_else(|| panic!("no sample {seq} within {TIMEOUT:?}"));
        assert_eq!(
            ImuSample {
                send_ns: 0,
                ..sample
            },
            imu(seq)
        );
        assert!(sample.send_ns > 0, "send_ns not stamped on sample {seq}");
    }
    assert_eq!(subscriber.try_recv().unwrap(), None);
    assert_eq!(subscriber.lost(), 0);
}

fn burst_then_drain(mode: WaitMode, test: &str) {
    let prefix = unique_prefix(test);
    let node = create_node("roundtrip-test").unwrap();
    let mut subscriber = ImuSubscriber::open_with_node(&node, &prefix, mode).unwrap();
    let publisher = ImuPublisher::open_with_node(&node, &prefix).unwrap();
    for seq in 0..SAMPLES {
        publisher.publish(imu(seq)).unwrap();
    }
    assert_in_order(&mut subscriber, SAMPLES);
}

#[test]
fn a_burst_of_1000_imu_samples_arrives_in_order_event_mode() {
    burst_then_drain(WaitMode::Event, "burst-event");
}

#[test]
fn a_burst_of_1000_imu_samples_arrives_in_order_busy_poll() {
    burst_then_drain(WaitMode::BusyPoll, "burst-busy");
}

/// The publisher runs on its own thread (ipc ports are `!Send`, so it opens its own) and
/// pauses now and then, so the subscriber really waits and wakes up.
fn paced_from_another_thread(mode: WaitMode, test: &str) {
    let prefix = unique_prefix(test);
    let mut subscriber = ImuSubscriber::open(&prefix, mode).unwrap();
    let publisher_prefix = prefix.clone();
    let publisher = thread::spawn(move || {
        let publisher = ImuPublisher::open(&publisher_prefix).unwrap();
        for seq in 0..SAMPLES {
            publisher.publish(imu(seq)).unwrap();
            if seq % 50 == 0 {
                thread::sleep(Duration::from_millis(2));
            }
        }
    });
    assert_in_order(&mut subscriber, SAMPLES);
    publisher.join().unwrap();
}

#[test]
fn paced_imu_samples_from_another_thread_arrive_in_order_event_mode() {
    paced_from_another_thread(WaitMode::Event, "paced-event");
}

#[test]
fn paced_imu_samples_from_another_thread_arrive_in_order_busy_poll() {
    paced_from_another_thread(WaitMode::BusyPoll, "paced-busy");
}

#[test]
fn recv_timeout_returns_none_after_the_timeout_in_both_modes() {
    for (mode, test) in [
        (WaitMode::Event, "timeout-event"),
        (WaitMode::BusyPoll, "timeout-busy"),
    ] {
        let mut subscriber = AttitudeSubscriber::open(&unique_prefix(test), mode).unwrap();
        let start = Instant::now();
        assert_eq!(
            subscriber.recv_timeout(Duration::from_millis(50)).unwrap(),
            None
        );
        assert!(start.elapsed() >= Duration::from_millis(50), "{mode:?}");
        assert_eq!(subscriber.recv_timeout(Duration::ZERO).unwrap(), None);
    }
}

#[test]
fn sequence_gaps_count_as_lost_and_a_restarted_sequence_does_not() {
    let prefix = unique_prefix("gaps");
    let mut subscriber = ImuSubscriber::open(&prefix, WaitMode::Event).unwrap();
    let publisher = ImuPublisher::open(&prefix).unwrap();
    for seq in [0, 1, 2, 10, 11, 0, 1, 3] {
        publisher.publish_raw(imu(seq)).unwrap();
    }
    let received: Vec<u64> = (0..8)
        .map(|_| subscriber.recv_timeout(TIMEOUT).unwrap().unwrap().seq)
        .collect();
    assert_eq!(received, [0, 1, 2, 10, 11, 0, 1, 3]);
    assert_eq!(subscriber.lost(), 7 + 1);
}

#[test]
fn attitude_publisher_stamps_seq_and_overflow_shows_up_as_lost() {
    let prefix = unique_prefix("attitude");
    let node = create_node("alignd-test").unwrap();
    let mut subscriber =
        AttitudeSubscriber::open_with_node(&node, &prefix, WaitMode::Event).unwrap();
    let mut publisher = AttitudePublisher::open_with_node(&node, &prefix).unwrap();
    let buffer = open_or_create_attitude(&node, &prefix)
        .unwrap()
        .samples
        .static_config()
        .subscriber_max_buffer_size() as u64;

    let mut sample = AttitudeSample {
        state: AlignState::Coarse.into(),
        imu_seq: 42,
        q_b_n: [1.0, 0.0, 0.0, 0.0],
        yaw_deg: -30.0,
        heading_deg: 30.0,
        ..AttitudeSample::default()
    };
    sample.set_method("akf").unwrap();
    assert_eq!(publisher.publish(sample).unwrap(), 0);
    let first = subscriber.recv_timeout(TIMEOUT).unwrap().unwrap();
    assert_eq!(first.seq, 0);
    assert_eq!(first.method_name(), "akf");
    assert_eq!(first.state(), Ok(AlignState::Coarse));
    assert!(first.pitch_deg.is_nan(), "NaN must survive the wire");

    // Overfill the subscriber's buffer: safe overflow keeps the newest `buffer` samples.
    let overfill = buffer + 500;
    for expected in 1..=overfill {
        assert_eq!(publisher.publish(sample).unwrap(), expected);
    }
    let mut received = Vec::new();
    while let Some(sample) = subscriber.try_recv().unwrap() {
        received.push(sample.seq);
    }
    assert_eq!(received.len() as u64, buffer);
    assert_eq!(received.first(), Some(&(overfill - buffer + 1)));
    assert_eq!(received.last(), Some(&overfill));
    assert_eq!(subscriber.lost(), overfill - buffer);
}

#[test]
fn status_round_trip_and_history_of_one() {
    let prefix = unique_prefix("status");
    let publisher = StatusPublisher::open(&prefix).unwrap();
    let before = AlignStatus {
        received: 1,
        ..AlignStatus::default()
    };
    publisher.publish(before).unwrap();

    let mut subscriber = StatusSubscriber::open(&prefix, WaitMode::Event).unwrap();
    let after = AlignStatus {
        state: AlignState::Aligned.into(),
        received: 2,
        latency_p99_ns: 12_345,
        ..AlignStatus::default()
    };
    publisher.publish(after).unwrap();
    // The late subscriber is connected at the next publish and gets the history first.
    let first = subscriber.recv_timeout(TIMEOUT).unwrap().unwrap();
    let second = subscriber.recv_timeout(TIMEOUT).unwrap().unwrap();
    assert_eq!(subscriber.try_recv().unwrap(), None);
    // Stamped by the publisher with its clock; otherwise as sent.
    let unstamped = |s: AlignStatus| AlignStatus {
        publish_ns: 0,
        started_ns: 0,
        ..s
    };
    assert_eq!(unstamped(first), before);
    assert_eq!(unstamped(second), after);
    assert!(first.started_ns > 0 && first.started_ns <= first.publish_ns);
    assert!(first.publish_ns <= second.publish_ns);
    assert_eq!(first.started_ns, second.started_ns);
    assert!(second.age_ns(sins_align_client::monotonic_ns()).is_some());
    assert_eq!(subscriber.lost(), 0);
}

#[test]
fn restart_requests_reach_the_control_listener_once() {
    let prefix = unique_prefix("control");
    assert_eq!(request_restart(&prefix).unwrap(), 0, "nobody listens yet");
    let listener = ControlListener::open(&prefix).unwrap();
    assert!(!listener.restart_requested().unwrap());
    assert_eq!(request_restart(&prefix).unwrap(), 1);
    assert_eq!(request_restart(&prefix).unwrap(), 1);
    assert!(listener.restart_requested().unwrap());
    assert!(!listener.restart_requested().unwrap());
}

#[test]
fn services_carry_the_explicit_type_names() {
    let prefix = unique_prefix("type-names");
    let node = create_node("type-name-test").unwrap();
    let type_name =
        |details: &iceoryx2::service::static_config::message_type_details::MessageTypeDetails| {
            details.payload.type_name().to_string()
        };
    let imu = open_or_create_imu(&node, &prefix).unwrap();
    let attitude = open_or_create_attitude(&node, &prefix).unwrap();
    let status = open_or_create_status(&node, &prefix).unwrap();
    assert_eq!(
        type_name(imu.samples.static_config().message_type_details()),
        "sins_align::ImuSample"
    );
    assert_eq!(
        type_name(attitude.samples.static_config().message_type_details()),
        "sins_align::AttitudeSample"
    );
    assert_eq!(
        type_name(status.samples.static_config().message_type_details()),
        "sins_align::AlignStatus"
    );
    assert_eq!(imu.name, format!("{prefix}/imu"));
}

#[test]
fn invalid_names_are_errors_not_panics() {
    let error = create_node("bad\0name").expect_err("NUL in a node name");
    assert!(error.to_string().contains("node name"), "{error}");
    let long_prefix = "p".repeat(10_000);
    let Err(error) = ImuPublisher::open(&long_prefix) else {
        panic!("an over-long service name must be an error");
    };
    assert!(error.to_string().contains("service name"), "{error}");
}
