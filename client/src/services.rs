//! Service names and QoS: the one place that says how every side opens the services.
//!
//! Given a prefix `P` (default [`DEFAULT_PREFIX`]) the services are `P/imu`, `P/attitude`,
//! `P/status` (pub/sub with [`IMU_QOS`], [`ATTITUDE_QOS`], [`STATUS_QOS`]) and `P/control`
//! (event only, [`RESTART_EVENT`]); the crate documentation has them in one table.
//!
//! Each pub/sub service has an event service of the same name with as many notifiers as it has
//! publishers and as many listeners as it has subscribers; a publisher sends, then notifies.
//!
//! Every side (daemon, replay, client, tests) calls the same `open_or_create_*` helper with these
//! constants, so no opener ever asks for more than the creator set (iceoryx2 refuses that with
//! `DoesNotSupport...`), whichever process starts first. A peer in another language must open
//! with at most these values (or with none).

use core::fmt::Debug;

use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{event, publish_subscribe};

use crate::error::ClientError;
use crate::wire::{AlignStatus, AttitudeSample, ImuSample};

/// Service prefix used when none is given.
pub const DEFAULT_PREFIX: &str = "sins-align";

/// Event id on `P/control` that asks the daemon to restart the alignment.
pub const RESTART_EVENT: usize = 1;

/// The publish-subscribe QoS of one service.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PubSubQos {
    /// Maximum number of publishers at once.
    pub max_publishers: usize,
    /// Maximum number of subscribers at once.
    pub max_subscribers: usize,
    /// Samples a late subscriber receives on connection.
    pub history_size: usize,
    /// Samples a subscriber can hold before it falls behind (iceoryx2's default is only 2).
    pub subscriber_max_buffer_size: usize,
    /// When a subscriber's buffer is full, overwrite its oldest sample instead of blocking the
    /// publisher. Subscribers see such losses as gaps in `seq`.
    pub safe_overflow: bool,
}

/// The event QoS of one service.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EventQos {
    /// Maximum number of notifiers at once.
    pub max_notifiers: usize,
    /// Maximum number of listeners at once.
    pub max_listeners: usize,
}

/// `P/imu`: the sensor driver and `sensor-replay` may run at once; the buffer holds about 20 s
/// at 200 Hz, so a stalled daemon does not lose samples.
pub const IMU_QOS: PubSubQos = PubSubQos {
    max_publishers: 2,
    max_subscribers: 8,
    history_size: 0,
    subscriber_max_buffer_size: 4096,
    safe_overflow: true,
};

/// `P/attitude`: only `alignd` publishes.
pub const ATTITUDE_QOS: PubSubQos = PubSubQos {
    max_publishers: 1,
    max_subscribers: 8,
    history_size: 0,
    subscriber_max_buffer_size: 4096,
    safe_overflow: true,
};

/// `P/status`: only `alignd` publishes; a late subscriber gets the last status at once.
pub const STATUS_QOS: PubSubQos = PubSubQos {
    max_publishers: 1,
    max_subscribers: 8,
    history_size: 1,
    subscriber_max_buffer_size: 16,
    safe_overflow: true,
};

/// Event QoS that pairs with a pub/sub QoS: one notifier per publisher, one listener per subscriber.
const fn paired_event_qos(qos: PubSubQos) -> EventQos {
    EventQos {
        max_notifiers: qos.max_publishers,
        max_listeners: qos.max_subscribers,
    }
}

/// The `P/imu` event service.
pub const IMU_EVENT_QOS: EventQos = paired_event_qos(IMU_QOS);
/// The `P/attitude` event service.
pub const ATTITUDE_EVENT_QOS: EventQos = paired_event_qos(ATTITUDE_QOS);
/// The `P/status` event service.
pub const STATUS_EVENT_QOS: EventQos = paired_event_qos(STATUS_QOS);
/// `P/control`: any number of tools may ask for a restart; `alignd` (plus one observer) listens.
pub const CONTROL_EVENT_QOS: EventQos = EventQos {
    max_notifiers: 8,
    max_listeners: 2,
};

/// `P/imu`.
pub fn imu_service(prefix: &str) -> String {
    format!("{prefix}/imu")
}

/// `P/attitude`.
pub fn attitude_service(prefix: &str) -> String {
    format!("{prefix}/attitude")
}

/// `P/status`.
pub fn status_service(prefix: &str) -> String {
    format!("{prefix}/status")
}

/// `P/control`.
pub fn control_service(prefix: &str) -> String {
    format!("{prefix}/control")
}

/// A pub/sub service and its same-named event service.
pub struct DataService<T: Debug + ZeroCopySend + 'static> {
    /// The service name, e.g. `sins-align/imu`.
    pub name: String,
    /// Creates publishers and subscribers.
    pub samples: publish_subscribe::PortFactory<ipc::Service, T, ()>,
    /// Creates notifiers and listeners.
    pub events: event::PortFactory<ipc::Service>,
}

/// The `P/control` event service.
pub struct ControlService {
    /// The service name, e.g. `sins-align/control`.
    pub name: String,
    /// Creates notifiers and listeners.
    pub events: event::PortFactory<ipc::Service>,
}

/// A wire type together with the service that carries it.
pub trait Topic: Debug + Copy + ZeroCopySend + 'static {
    /// Opens or creates this type's service under `prefix` with its QoS.
    fn open_or_create(
        node: &Node<ipc::Service>,
        prefix: &str,
    ) -> Result<DataService<Self>, ClientError>;

    /// The sequence number that the publisher increments by one per sample, if the type has one.
    /// Subscribers count gaps in it as lost samples.
    fn sequence(&self) -> Option<u64>;
}

impl Topic for ImuSample {
    fn open_or_create(
        node: &Node<ipc::Service>,
        prefix: &str,
    ) -> Result<DataService<Self>, ClientError> {
        open_or_create_imu(node, prefix)
    }

    fn sequence(&self) -> Option<u64> {
        Some(self.seq)
    }
}

impl Topic for AttitudeSample {
    fn open_or_create(
        node: &Node<ipc::Service>,
        prefix: &str,
    ) -> Result<DataService<Self>, ClientError> {
        open_or_create_attitude(node, prefix)
    }

    fn sequence(&self) -> Option<u64> {
        Some(self.seq)
    }
}

impl Topic for AlignStatus {
    fn open_or_create(
        node: &Node<ipc::Service>,
        prefix: &str,
    ) -> Result<DataService<Self>, ClientError> {
        open_or_create_status(node, prefix)
    }

    fn sequence(&self) -> Option<u64> {
        None
    }
}

/// Opens or creates `P/imu` (pub/sub [`ImuSample`] + event) with [`IMU_QOS`] and [`IMU_EVENT_QOS`].
pub fn open_or_create_imu(
    node: &Node<ipc::Service>,
    prefix: &str,
) -> Result<DataService<ImuSample>, ClientError> {
    open_or_create_data(node, imu_service(prefix), IMU_QOS, IMU_EVENT_QOS)
}

/// Opens or creates `P/attitude` (pub/sub [`AttitudeSample`] + event) with [`ATTITUDE_QOS`] and
/// [`ATTITUDE_EVENT_QOS`].
pub fn open_or_create_attitude(
    node: &Node<ipc::Service>,
    prefix: &str,
) -> Result<DataService<AttitudeSample>, ClientError> {
    open_or_create_data(
        node,
        attitude_service(prefix),
        ATTITUDE_QOS,
        ATTITUDE_EVENT_QOS,
    )
}

/// Opens or creates `P/status` (pub/sub [`AlignStatus`] + event) with [`STATUS_QOS`] and
/// [`STATUS_EVENT_QOS`].
pub fn open_or_create_status(
    node: &Node<ipc::Service>,
    prefix: &str,
) -> Result<DataService<AlignStatus>, ClientError> {
    open_or_create_data(node, status_service(prefix), STATUS_QOS, STATUS_EVENT_QOS)
}

/// Opens or creates the `P/control` event service with [`CONTROL_EVENT_QOS`].
pub fn open_or_create_control(
    node: &Node<ipc::Service>,
    prefix: &str,
) -> Result<ControlService, ClientError> {
    let name = control_service(prefix);
    let events = open_or_create_event(node, &name, CONTROL_EVENT_QOS)?;
    Ok(ControlService { name, events })
}

fn service_name(name: &str) -> Result<ServiceName, ClientError> {
    ServiceName::new(name).map_err(|source| ClientError::ServiceName {
        service: name.to_owned(),
        source,
    })
}

fn open_or_create_data<T: Debug + ZeroCopySend + 'static>(
    node: &Node<ipc::Service>,
    name: String,
    qos: PubSubQos,
    event_qos: EventQos,
) -> Result<DataService<T>, ClientError> {
    let samples = node
        .service_builder(&service_name(&name)?)
        .publish_subscribe::<T>()
        .max_publishers(qos.max_publishers)
        .max_subscribers(qos.max_subscribers)
        .history_size(qos.history_size)
        .subscriber_max_buffer_size(qos.subscriber_max_buffer_size)
        .enable_safe_overflow(qos.safe_overflow)
        .open_or_create()
        .map_err(|source| ClientError::OpenPubSub {
            service: name.clone(),
            source,
        })?;
    let events = open_or_create_event(node, &name, event_qos)?;
    Ok(DataService {
        name,
        samples,
        events,
    })
}

fn open_or_create_event(
    node: &Node<ipc::Service>,
    name: &str,
    qos: EventQos,
) -> Result<event::PortFactory<ipc::Service>, ClientError> {
    node.service_builder(&service_name(name)?)
        .event()
        .max_notifiers(qos.max_notifiers)
        .max_listeners(qos.max_listeners)
        .open_or_create()
        .map_err(|source| ClientError::OpenEvent {
            service: name.to_owned(),
            source,
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn service_names_follow_the_prefix() {
        assert_eq!(imu_service(DEFAULT_PREFIX), "sins-align/imu");
        assert_eq!(attitude_service("p"), "p/attitude");
        assert_eq!(status_service("a/b"), "a/b/status");
        assert_eq!(control_service("p"), "p/control");
    }
}
