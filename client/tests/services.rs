//! Opening services that another process created with other QoS, prefixes that are refused, and
//! publishers that are taken; each test on its own service prefix.

use iceoryx2::prelude::*;
use sins_align_client::services::{
    attitude_service, imu_service, open_or_create_attitude, open_or_create_imu,
    open_or_create_status, status_service, QosValue, Setting,
};
use sins_align_client::{
    create_node, AttitudePublisher, AttitudeSample, AttitudeSubscriber, ClientError,
    ControlListener, ImuPublisher, ImuSample, ImuSubscriber, InvalidPrefix, StatusPublisher,
    WaitMode,
};

fn unique_prefix(test: &str) -> String {
    format!("test-{}-services-{test}", std::process::id())
}

/// What a consumer that knows nothing of this crate's QoS does: iceoryx2's defaults (a
/// subscriber buffer of 2, no history).
fn create_with_defaults<T: core::fmt::Debug + ZeroCopySend + 'static>(
    node: &Node<ipc::Service>,
    name: &str,
) -> iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()> {
    node.service_builder(&ServiceName::new(name).unwrap())
        .publish_subscribe::<T>()
        .create()
        .unwrap()
}

#[test]
fn attitude_created_with_default_qos_opens_with_a_mismatch_list() {
    let prefix = unique_prefix("attitude-defaults");
    let consumer = create_node("default-qos-consumer").unwrap();
    let _created = create_with_defaults::<AttitudeSample>(&consumer, &attitude_service(&prefix));

    let node = create_node("alignd-test").unwrap();
    let service = open_or_create_attitude(&node, &prefix).unwrap();
    let settings: Vec<(Setting, QosValue, QosValue)> = service
        .mismatches
        .iter()
        .map(|m| (m.setting, m.found, m.wanted))
        .collect();
    assert_eq!(
        settings,
        [(
            Setting::SubscriberMaxBufferSize,
            QosValue::Count(2),
            QosValue::Count(4096)
        )]
    );
    assert_eq!(service.mismatches[0].service, attitude_service(&prefix));
    assert!(
        service.mismatches[0]
            .to_string()
            .contains("subscriber_max_buffer_size = 2 (wanted 4096)"),
        "{}",
        service.mismatches[0]
    );

    // The ports work on it and report the same.
    let mut publisher = AttitudePublisher::open_with_node(&node, &prefix).unwrap();
    assert_eq!(publisher.qos_mismatches(), service.mismatches.as_slice());
    let mut subscriber =
        AttitudeSubscriber::open_with_node(&node, &prefix, WaitMode::Event).unwrap();
    assert_eq!(subscriber.qos_mismatches().len(), 1);
    publisher.publish(AttitudeSample::default()).unwrap();
    let received = subscriber
        .recv_timeout(std::time::Duration::from_secs(5))
        .unwrap();
    assert_eq!(received.map(|s| s.seq), Some(0));
}

#[test]
fn status_created_with_default_qos_lacks_history_and_buffer() {
    let prefix = unique_prefix("status-defaults");
    let consumer = create_node("default-qos-consumer").unwrap();
    let _created =
        create_with_defaults::<sins_align_client::AlignStatus>(&consumer, &status_service(&prefix));
    let node = create_node("alignd-test").unwrap();
    let publisher = StatusPublisher::open_with_node(&node, &prefix).unwrap();
    let settings: Vec<Setting> = publisher
        .qos_mismatches()
        .iter()
        .map(|m| m.setting)
        .collect();
    assert_eq!(
        settings,
        [Setting::HistorySize, Setting::SubscriberMaxBufferSize]
    );
}

#[test]
fn imu_created_with_default_qos_is_an_error_naming_the_buffer() {
    let prefix = unique_prefix("imu-defaults");
    let consumer = create_node("default-qos-consumer").unwrap();
    let _created = create_with_defaults::<ImuSample>(&consumer, &imu_service(&prefix));

    let node = create_node("alignd").unwrap();
    let error = match open_or_create_imu(&node, &prefix) {
        Ok(_) => panic!("P/imu with a 2-sample buffer was accepted"),
        Err(e) => e,
    };
    match &error {
        ClientError::IncompatibleService {
            mismatch,
            needed_by,
            users,
        } => {
            assert_eq!(mismatch.setting, Setting::SubscriberMaxBufferSize);
            assert_eq!(mismatch.found, QosValue::Count(2));
            assert_eq!(mismatch.wanted, QosValue::Count(4096));
            assert_eq!(needed_by, "alignd");
            assert_eq!(
                users,
                &[format!("default-qos-consumer (pid {})", std::process::id())]
            );
        }
        other => panic!("unexpected error {other:?}"),
    }
    let text = error.to_string();
    assert!(
        text.starts_with(&format!(
            "service \"{prefix}/imu\" was created by another process with \
             subscriber_max_buffer_size = 2 (alignd needs 4096): "
        )),
        "{text}"
    );
    assert!(text.contains("default-qos-consumer (pid "), "{text}");
    // The ports refuse it the same way.
    assert!(matches!(
        ImuSubscriber::open_with_node(&node, &prefix, WaitMode::Event),
        Err(ClientError::IncompatibleService { .. })
    ));
}

#[test]
fn imu_without_safe_overflow_is_an_error_naming_it() {
    let prefix = unique_prefix("imu-blocking");
    let consumer = create_node("blocking-consumer").unwrap();
    let _created = consumer
        .service_builder(&ServiceName::new(&imu_service(&prefix)).unwrap())
        .publish_subscribe::<ImuSample>()
        .subscriber_max_buffer_size(8192)
        .enable_safe_overflow(false)
        .create()
        .unwrap();
    let node = create_node("sensor-replay").unwrap();
    let text = match ImuPublisher::open_with_node(&node, &prefix) {
        Ok(_) => panic!("P/imu without safe overflow was accepted"),
        Err(e) => e.to_string(),
    };
    assert!(
        text.contains("with safe_overflow = false (sensor-replay needs true)"),
        "{text}"
    );
}

#[test]
fn a_second_attitude_or_status_publisher_means_another_alignd() {
    let prefix = unique_prefix("second-alignd");
    let first = create_node("alignd").unwrap();
    let _attitude = AttitudePublisher::open_with_node(&first, &prefix).unwrap();
    let _status = StatusPublisher::open_with_node(&first, &prefix).unwrap();
    let second = create_node("alignd").unwrap();
    for error in [
        AttitudePublisher::open_with_node(&second, &prefix).err(),
        StatusPublisher::open_with_node(&second, &prefix).err(),
    ] {
        let error = error.expect("a second publisher was accepted");
        assert!(
            matches!(error, ClientError::AlreadyServed { .. }),
            "{error:?}"
        );
        assert!(
            error.to_string().starts_with(&format!(
                "another alignd already serves prefix \"{prefix}\""
            )),
            "{error}"
        );
    }
}

#[test]
fn a_second_alignd_is_refused_also_where_the_service_allows_two_publishers() {
    let prefix = unique_prefix("second-alignd-defaults");
    let consumer = create_node("default-qos-consumer").unwrap();
    // iceoryx2's default max_publishers is 2.
    let _created = create_with_defaults::<AttitudeSample>(&consumer, &attitude_service(&prefix));
    let first = create_node("alignd").unwrap();
    let _attitude = AttitudePublisher::open_with_node(&first, &prefix).unwrap();
    let second = create_node("alignd").unwrap();
    assert!(matches!(
        AttitudePublisher::open_with_node(&second, &prefix),
        Err(ClientError::AlreadyServed { .. })
    ));
}

#[test]
fn a_third_imu_publisher_is_told_the_slots_are_taken() {
    let prefix = unique_prefix("imu-publishers");
    let node = create_node("sensor-replay").unwrap();
    let _driver = ImuPublisher::open_with_node(&node, &prefix).unwrap();
    let _replay = ImuPublisher::open_with_node(&node, &prefix).unwrap();
    let text = match ImuPublisher::open_with_node(&node, &prefix) {
        Ok(_) => panic!("a third IMU publisher was accepted"),
        Err(e) => e.to_string(),
    };
    assert!(
        text.contains(&format!(
            "service \"{prefix}/imu\" already has the 2 publisher(s) it allows"
        )),
        "{text}"
    );
}

#[test]
fn every_opener_refuses_a_bad_prefix() {
    let node = create_node("prefix-test").unwrap();
    let empty = |e: ClientError| matches!(e, ClientError::InvalidPrefix(InvalidPrefix::Empty));
    assert!(empty(
        ImuSubscriber::open_with_node(&node, "", WaitMode::Event)
            .err()
            .unwrap()
    ));
    assert!(empty(
        ImuPublisher::open_with_node(&node, "").err().unwrap()
    ));
    assert!(empty(
        AttitudePublisher::open_with_node(&node, "").err().unwrap()
    ));
    assert!(empty(
        StatusPublisher::open_with_node(&node, "").err().unwrap()
    ));
    assert!(empty(
        ControlListener::open_with_node(&node, "").err().unwrap()
    ));
    assert!(empty(sins_align_client::request_restart("").unwrap_err()));
    assert!(matches!(
        open_or_create_status(&node, "a b").err().unwrap(),
        ClientError::InvalidPrefix(InvalidPrefix::Character { character: ' ', .. })
    ));
    assert!(matches!(
        open_or_create_attitude(&node, "a//b").err().unwrap(),
        ClientError::InvalidPrefix(InvalidPrefix::Segment { .. })
    ));
}
