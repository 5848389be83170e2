//! Service names and QoS: the one place that says how every side opens the services.
//!
//! Given a prefix `P` (default [`DEFAULT_PREFIX`], checked by [`validate_prefix`]) the services
//! are `P/imu`, `P/attitude`, `P/status` (pub/sub with [`IMU_QOS`], [`ATTITUDE_QOS`],
//! [`STATUS_QOS`]) and `P/control` (event only, [`RESTART_EVENT`]); the crate documentation has
//! them in one table.
//!
//! Each pub/sub service has an event service of the same name with as many notifiers as it has
//! publishers and as many listeners as it has subscribers; a publisher sends, then notifies (one
//! notification may stand for several samples: a subscriber takes every sample waiting when it
//! wakes).
//!
//! Every side (daemon, replay, client, tests) calls the same `open_or_create_*` helper with these
//! constants, so whichever of them starts first creates the service with the right QoS. A
//! service created by another process with less (for example a consumer that used iceoryx2's
//! defaults, a subscriber buffer of 2) makes iceoryx2 refuse our request with
//! `DoesNotSupport...`. The helpers then open the service as it is and compare its settings
//! with ours ([`pub_sub_mismatches`], [`event_mismatches`]):
//!
//! * a setting the side cannot work without, `subscriber_max_buffer_size` of `P/imu` (the flow
//!   control of `sensor-replay` relies on it) or a different `safe_overflow` anywhere, is a
//!   [`ClientError::IncompatibleService`] naming the setting, the value found and the value
//!   needed;
//! * any other smaller setting is returned in [`DataService::mismatches`] (and the ports'
//!   `qos_mismatches()`), for the caller to warn about: the service works, with less.
//!
//! A peer in another language should open with at most these values, or with none.

use core::fmt::{self, Debug};

use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;
use iceoryx2::service::builder::event::{EventOpenError, EventOpenOrCreateError};
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
};
use iceoryx2::service::port_factory::{event, publish_subscribe, PortFactory};
use iceoryx2::service::static_config;

use crate::error::ClientError;
use crate::wire::{AlignStatus, AttitudeSample, ImuSample};

/// Service prefix used when none is given.
pub const DEFAULT_PREFIX: &str = "sins-align";

/// Event id on `P/control` that asks the daemon to restart the alignment.
pub const RESTART_EVENT: usize = 1;

/// The longest suffix appended to a prefix: `P/attitude` is the longest service name.
const LONGEST_SUFFIX: &str = "/attitude";

/// The longest prefix [`validate_prefix`] accepts, in bytes: 246, so that the longest service
/// name, `P/attitude`, stays within iceoryx2's limit of 255 bytes.
pub const MAX_PREFIX_LEN: usize =
    iceoryx2::constants::MAX_SERVICE_NAME_LENGTH - LONGEST_SUFFIX.len();

/// Why [`validate_prefix`] refused a service prefix.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum InvalidPrefix {
    /// The prefix is empty.
    #[error("the service prefix is empty")]
    Empty,
    /// The prefix is longer than [`MAX_PREFIX_LEN`].
    #[error(
        "the service prefix is {len} bytes long; at most {MAX_PREFIX_LEN} fit iceoryx2's \
         255-byte service names"
    )]
    TooLong {
        /// Its length, bytes.
        len: usize,
    },
    /// The prefix contains a character outside the allowed set.
    #[error(
        "the service prefix {prefix:?} contains {character:?}; allowed are ASCII letters, \
         digits, '-', '_', '.' and '/' between names"
    )]
    Character {
        /// The rejected prefix.
        prefix: String,
        /// The first character outside the allowed set.
        character: char,
    },
    /// A `/`-separated part of the prefix is empty, `.` or `..`.
    #[error(
        "the service prefix {prefix:?} has an empty, \".\" or \"..\" part; '/' separates \
         non-empty names"
    )]
    Segment {
        /// The rejected prefix.
        prefix: String,
    },
}

/// Checks a service prefix and returns it unchanged.
///
/// A prefix is one or more names separated by `/` (e.g. `sins-align`, `lab/rig-2`); a name is
/// made of ASCII letters, digits, `-`, `_` and `.` and is neither `.` nor `..`. The whole prefix
/// is at most [`MAX_PREFIX_LEN`] bytes. iceoryx2 itself takes any ASCII except NUL in a service
/// name; this narrower set also reads safely in shells, logs and file names (the
/// `--record-attitude` header, test prefixes) and keeps prefixes from looking like iceoryx2's
/// internal `iox2://` names. Every `open_*` of this crate calls it.
pub fn validate_prefix(prefix: &str) -> Result<&str, InvalidPrefix> {
    if prefix.is_empty() {
        return Err(InvalidPrefix::Empty);
    }
    if prefix.len() > MAX_PREFIX_LEN {
        return Err(InvalidPrefix::TooLong { len: prefix.len() });
    }
    let allowed = |c: char| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.' | '/');
    if let Some(character) = prefix.chars().find(|&c| !allowed(c)) {
        return Err(InvalidPrefix::Character {
            prefix: prefix.to_owned(),
            character,
        });
    }
    if prefix
        .split('/')
        .any(|name| name.is_empty() || name == "." || name == "..")
    {
        return Err(InvalidPrefix::Segment {
            prefix: prefix.to_owned(),
        });
    }
    Ok(prefix)
}

/// [`validate_prefix`] for a clap `value_parser`: `--service-prefix ""` then exits 2 with an
/// error naming the flag.
pub fn parse_prefix(text: &str) -> Result<String, InvalidPrefix> {
    validate_prefix(text).map(str::to_owned)
}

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

impl PubSubQos {
    /// The QoS an existing service was created with.
    pub fn of(config: &static_config::publish_subscribe::StaticConfig) -> PubSubQos {
        PubSubQos {
            max_publishers: config.max_publishers(),
            max_subscribers: config.max_subscribers(),
            history_size: config.history_size(),
            subscriber_max_buffer_size: config.subscriber_max_buffer_size(),
            safe_overflow: config.has_safe_overflow(),
        }
    }
}

/// The event QoS of one service.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EventQos {
    /// Maximum number of notifiers at once.
    pub max_notifiers: usize,
    /// Maximum number of listeners at once.
    pub max_listeners: usize,
}

impl EventQos {
    /// The QoS an existing event service was created with.
    pub fn of(config: &static_config::event::StaticConfig) -> EventQos {
        EventQos {
            max_notifiers: config.max_notifiers(),
            max_listeners: config.max_listeners(),
        }
    }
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

/// Settings `P/imu` cannot do without: the replay paces itself by the daemon's answers and
/// relies on the 4096-sample buffer to absorb what it sends ahead.
const IMU_ESSENTIAL: &[Setting] = &[Setting::SubscriberMaxBufferSize, Setting::SafeOverflow];
/// Settings `P/attitude` and `P/status` cannot do without: without safe overflow a slow
/// consumer would block `alignd`. Smaller counts only cost consumers (a shorter buffer, no
/// history) and are opened with a warning.
const OUTPUT_ESSENTIAL: &[Setting] = &[Setting::SafeOverflow];

/// One QoS setting of a service.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Setting {
    /// [`PubSubQos::max_publishers`].
    MaxPublishers,
    /// [`PubSubQos::max_subscribers`].
    MaxSubscribers,
    /// [`PubSubQos::history_size`].
    HistorySize,
    /// [`PubSubQos::subscriber_max_buffer_size`].
    SubscriberMaxBufferSize,
    /// [`PubSubQos::safe_overflow`].
    SafeOverflow,
    /// [`EventQos::max_notifiers`].
    MaxNotifiers,
    /// [`EventQos::max_listeners`].
    MaxListeners,
}

impl Setting {
    /// The field name, e.g. `"subscriber_max_buffer_size"`.
    pub fn as_str(self) -> &'static str {
        match self {
            Setting::MaxPublishers => "max_publishers",
            Setting::MaxSubscribers => "max_subscribers",
            Setting::HistorySize => "history_size",
            Setting::SubscriberMaxBufferSize => "subscriber_max_buffer_size",
            Setting::SafeOverflow => "safe_overflow",
            Setting::MaxNotifiers => "max_notifiers",
            Setting::MaxListeners => "max_listeners",
        }
    }
}

impl fmt::Display for Setting {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// The value of a [`Setting`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum QosValue {
    /// A number of ports or samples.
    Count(usize),
    /// On or off.
    Flag(bool),
}

impl fmt::Display for QosValue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            QosValue::Count(n) => write!(f, "{n}"),
            QosValue::Flag(b) => write!(f, "{b}"),
        }
    }
}

/// A setting of an existing service that gives less than this crate asks for: a smaller count
/// or a different `safe_overflow`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Mismatch {
    /// The service, e.g. `sins-align/status`.
    pub service: String,
    /// The setting.
    pub setting: Setting,
    /// Its value in the existing service.
    pub found: QosValue,
    /// The value this crate asks for.
    pub wanted: QosValue,
}

impl fmt::Display for Mismatch {
    /// `service "P/status" was created by another process with history_size = 0 (wanted 1)`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "service {:?} was created by another process with {} = {} (wanted {})",
            self.service, self.setting, self.found, self.wanted
        )
    }
}

/// The settings of `found` that give less than `wanted`: smaller counts, a different
/// `safe_overflow`. Empty when `found` can do everything `wanted` asks for.
pub fn pub_sub_mismatches(service: &str, found: &PubSubQos, wanted: &PubSubQos) -> Vec<Mismatch> {
    let counts = [
        (
            Setting::MaxPublishers,
            found.max_publishers,
            wanted.max_publishers,
        ),
        (
            Setting::MaxSubscribers,
            found.max_subscribers,
            wanted.max_subscribers,
        ),
        (
            Setting::HistorySize,
            found.history_size,
            wanted.history_size,
        ),
        (
            Setting::SubscriberMaxBufferSize,
            found.subscriber_max_buffer_size,
            wanted.subscriber_max_buffer_size,
        ),
    ];
    let mut mismatches = count_mismatches(service, &counts);
    if found.safe_overflow != wanted.safe_overflow {
        mismatches.push(Mismatch {
            service: service.to_owned(),
            setting: Setting::SafeOverflow,
            found: QosValue::Flag(found.safe_overflow),
            wanted: QosValue::Flag(wanted.safe_overflow),
        });
    }
    mismatches
}

/// The settings of `found` that are smaller than in `wanted`.
pub fn event_mismatches(service: &str, found: &EventQos, wanted: &EventQos) -> Vec<Mismatch> {
    count_mismatches(
        service,
        &[
            (
                Setting::MaxNotifiers,
                found.max_notifiers,
                wanted.max_notifiers,
            ),
            (
                Setting::MaxListeners,
                found.max_listeners,
                wanted.max_listeners,
            ),
        ],
    )
}

fn count_mismatches(service: &str, counts: &[(Setting, usize, usize)]) -> Vec<Mismatch> {
    counts
        .iter()
        .filter(|(_, found, wanted)| found < wanted)
        .map(|&(setting, found, wanted)| Mismatch {
            service: service.to_owned(),
            setting,
            found: QosValue::Count(found),
            wanted: QosValue::Count(wanted),
        })
        .collect()
}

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
    /// Settings of the pub/sub or event service, created by another process, that give less
    /// than this crate asks for but that the service can work with; empty when this process
    /// created the services or they match. Callers should warn about each.
    pub mismatches: Vec<Mismatch>,
}

/// The `P/control` event service.
pub struct ControlService {
    /// The service name, e.g. `sins-align/control`.
    pub name: String,
    /// Creates notifiers and listeners.
    pub events: event::PortFactory<ipc::Service>,
    /// Settings, created by another process, smaller than [`CONTROL_EVENT_QOS`]; callers should
    /// warn about each.
    pub mismatches: Vec<Mismatch>,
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

/// The QoS of one pub/sub service and what it cannot do without.
struct Spec {
    qos: PubSubQos,
    event_qos: EventQos,
    essential: &'static [Setting],
}

/// Opens or creates `P/imu` (pub/sub [`ImuSample`] + event) with [`IMU_QOS`] and
/// [`IMU_EVENT_QOS`]. A `P/imu` created by another process with a smaller
/// `subscriber_max_buffer_size` or another `safe_overflow` is a
/// [`ClientError::IncompatibleService`]; other smaller settings are in
/// [`DataService::mismatches`].
pub fn open_or_create_imu(
    node: &Node<ipc::Service>,
    prefix: &str,
) -> Result<DataService<ImuSample>, ClientError> {
    let spec = Spec {
        qos: IMU_QOS,
        event_qos: IMU_EVENT_QOS,
        essential: IMU_ESSENTIAL,
    };
    open_or_create_data(node, imu_service(validate_prefix(prefix)?), &spec)
}

/// Opens or creates `P/attitude` (pub/sub [`AttitudeSample`] + event) with [`ATTITUDE_QOS`] and
/// [`ATTITUDE_EVENT_QOS`]. A `P/attitude` created by another process with another
/// `safe_overflow` is a [`ClientError::IncompatibleService`]; smaller settings are in
/// [`DataService::mismatches`].
pub fn open_or_create_attitude(
    node: &Node<ipc::Service>,
    prefix: &str,
) -> Result<DataService<AttitudeSample>, ClientError> {
    let spec = Spec {
        qos: ATTITUDE_QOS,
        event_qos: ATTITUDE_EVENT_QOS,
        essential: OUTPUT_ESSENTIAL,
    };
    open_or_create_data(node, attitude_service(validate_prefix(prefix)?), &spec)
}

/// Opens or creates `P/status` (pub/sub [`AlignStatus`] + event) with [`STATUS_QOS`] and
/// [`STATUS_EVENT_QOS`]. A `P/status` created by another process with another `safe_overflow`
/// is a [`ClientError::IncompatibleService`]; smaller settings are in
/// [`DataService::mismatches`].
pub fn open_or_create_status(
    node: &Node<ipc::Service>,
    prefix: &str,
) -> Result<DataService<AlignStatus>, ClientError> {
    let spec = Spec {
        qos: STATUS_QOS,
        event_qos: STATUS_EVENT_QOS,
        essential: OUTPUT_ESSENTIAL,
    };
    open_or_create_data(node, status_service(validate_prefix(prefix)?), &spec)
}

/// Opens or creates the `P/control` event service with [`CONTROL_EVENT_QOS`]; smaller settings
/// of a service created by another process are in [`ControlService::mismatches`].
pub fn open_or_create_control(
    node: &Node<ipc::Service>,
    prefix: &str,
) -> Result<ControlService, ClientError> {
    let name = control_service(validate_prefix(prefix)?);
    let (events, mismatches) = open_or_create_event(node, &name, CONTROL_EVENT_QOS)?;
    Ok(ControlService {
        name,
        events,
        mismatches,
    })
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
    spec: &Spec,
) -> Result<DataService<T>, ClientError> {
    let (samples, mut mismatches) = open_or_create_pub_sub(node, &name, spec)?;
    let (events, event_mismatches) = open_or_create_event(node, &name, spec.event_qos)?;
    mismatches.extend(event_mismatches);
    Ok(DataService {
        name,
        samples,
        events,
        mismatches,
    })
}

/// Whether iceoryx2 refused to open an existing service because it gives less than we asked.
fn refused_for_qos(e: &PublishSubscribeOpenOrCreateError) -> bool {
    use PublishSubscribeOpenError as E;
    matches!(
        e,
        PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(
            E::DoesNotSupportRequestedMinBufferSize
                | E::DoesNotSupportRequestedMinHistorySize
                | E::DoesNotSupportRequestedAmountOfPublishers
                | E::DoesNotSupportRequestedAmountOfSubscribers
                | E::IncompatibleOverflowBehavior
        )
    )
}

/// An opened pub/sub service and what it lacks.
type OpenedPubSub<T> = (
    publish_subscribe::PortFactory<ipc::Service, T, ()>,
    Vec<Mismatch>,
);

fn open_or_create_pub_sub<T: Debug + ZeroCopySend + 'static>(
    node: &Node<ipc::Service>,
    name: &str,
    spec: &Spec,
) -> Result<OpenedPubSub<T>, ClientError> {
    let service = service_name(name)?;
    let qos = spec.qos;
    let refused = match node
        .service_builder(&service)
        .publish_subscribe::<T>()
        .max_publishers(qos.max_publishers)
        .max_subscribers(qos.max_subscribers)
        .history_size(qos.history_size)
        .subscriber_max_buffer_size(qos.subscriber_max_buffer_size)
        .enable_safe_overflow(qos.safe_overflow)
        .open_or_create()
    {
        Ok(samples) => return Ok((samples, Vec::new())),
        Err(e) if refused_for_qos(&e) => e,
        Err(source) => {
            return Err(ClientError::OpenPubSub {
                service: name.to_owned(),
                source,
            })
        }
    };
    // Someone else created it with less: open it as it is and see what it lacks.
    let samples = node
        .service_builder(&service)
        .publish_subscribe::<T>()
        .open()
        .map_err(|source| ClientError::OpenPubSub {
            service: name.to_owned(),
            source: PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(source),
        })?;
    let found = PubSubQos::of(samples.static_config());
    let mismatches = pub_sub_mismatches(name, &found, &qos);
    if let Some(essential) = mismatches
        .iter()
        .find(|m| spec.essential.contains(&m.setting))
    {
        return Err(ClientError::IncompatibleService {
            mismatch: essential.clone(),
            needed_by: node.name().as_str().to_owned(),
            users: users(&samples, node),
        });
    }
    if mismatches.is_empty() {
        // Refused for a reason this crate does not compare: report iceoryx2's own.
        return Err(ClientError::OpenPubSub {
            service: name.to_owned(),
            source: refused,
        });
    }
    Ok((samples, mismatches))
}

fn open_or_create_event(
    node: &Node<ipc::Service>,
    name: &str,
    qos: EventQos,
) -> Result<(event::PortFactory<ipc::Service>, Vec<Mismatch>), ClientError> {
    let service = service_name(name)?;
    let refused = match node
        .service_builder(&service)
        .event()
        .max_notifiers(qos.max_notifiers)
        .max_listeners(qos.max_listeners)
        .open_or_create()
    {
        Ok(events) => return Ok((events, Vec::new())),
        Err(
            e @ EventOpenOrCreateError::EventOpenError(
                EventOpenError::DoesNotSupportRequestedAmountOfNotifiers
                | EventOpenError::DoesNotSupportRequestedAmountOfListeners,
            ),
        ) => e,
        Err(source) => {
            return Err(ClientError::OpenEvent {
                service: name.to_owned(),
                source,
            })
        }
    };
    let events = node
        .service_builder(&service)
        .event()
        .open()
        .map_err(|source| ClientError::OpenEvent {
            service: name.to_owned(),
            source: EventOpenOrCreateError::EventOpenError(source),
        })?;
    let mismatches = event_mismatches(name, &EventQos::of(events.static_config()), &qos);
    if mismatches.is_empty() {
        return Err(ClientError::OpenEvent {
            service: name.to_owned(),
            source: refused,
        });
    }
    Ok((events, mismatches))
}

/// The other live nodes on a service, `name (pid N)`, to say who created it.
fn users(service: &impl PortFactory, own: &Node<ipc::Service>) -> Vec<String> {
    let mut users = Vec::new();
    // Best effort: a listing failure only leaves the names out of the error message.
    let _ = service.nodes(|state| {
        if let NodeState::Alive(view) = &state {
            if view.id() != own.id() {
                users.push(match view.details() {
                    Some(details) => {
                        format!("{} (pid {})", details.name().as_str(), details.process_id())
                    }
                    None => "unnamed node".to_owned(),
                });
            }
        }
        CallbackProgression::Continue
    });
    users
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

    #[test]
    fn prefixes_are_validated() {
        for good in [
            "sins-align",
            "a/b",
            "lab/rig_2.v3",
            "x",
            "test-123-cli-status",
        ] {
            assert_eq!(validate_prefix(good), Ok(good));
        }
        assert_eq!(validate_prefix(""), Err(InvalidPrefix::Empty));
        for (bad, character) in [("a b", ' '), ("a:b", ':'), ("é", 'é'), ("a\0", '\0')] {
            assert_eq!(
                validate_prefix(bad),
                Err(InvalidPrefix::Character {
                    prefix: bad.to_owned(),
                    character
                })
            );
        }
        for bad in ["/a", "a/", "a//b", ".", "a/../b", "/"] {
            assert!(
                matches!(validate_prefix(bad), Err(InvalidPrefix::Segment { .. })),
                "{bad:?}"
            );
        }
        let longest = "p".repeat(MAX_PREFIX_LEN);
        assert_eq!(validate_prefix(&longest), Ok(longest.as_str()));
        let too_long = "p".repeat(MAX_PREFIX_LEN + 1);
        assert_eq!(
            validate_prefix(&too_long),
            Err(InvalidPrefix::TooLong {
                len: MAX_PREFIX_LEN + 1
            })
        );
        assert_eq!(parse_prefix("a/b"), Ok("a/b".to_owned()));
        assert!(parse_prefix("").unwrap_err().to_string().contains("empty"));
    }

    #[test]
    fn the_longest_prefix_gives_valid_service_names() {
        let longest = "p".repeat(MAX_PREFIX_LEN);
        for name in [
            imu_service(&longest),
            attitude_service(&longest),
            status_service(&longest),
            control_service(&longest),
        ] {
            assert!(service_name(&name).is_ok(), "{} bytes", name.len());
        }
        let too_long = "p".repeat(MAX_PREFIX_LEN + 1);
        assert!(service_name(&attitude_service(&too_long)).is_err());
    }

    #[test]
    fn qos_comparison_names_what_is_smaller() {
        assert_eq!(pub_sub_mismatches("s", &IMU_QOS, &IMU_QOS), []);
        let bigger = PubSubQos {
            max_subscribers: 64,
            history_size: 5,
            ..STATUS_QOS
        };
        assert_eq!(pub_sub_mismatches("s", &bigger, &STATUS_QOS), []);
        // iceoryx2's defaults.
        let defaults = PubSubQos {
            max_publishers: 2,
            max_subscribers: 8,
            history_size: 0,
            subscriber_max_buffer_size: 2,
            safe_overflow: true,
        };
        assert_eq!(
            pub_sub_mismatches("p/status", &defaults, &STATUS_QOS),
            [
                Mismatch {
                    service: "p/status".into(),
                    setting: Setting::HistorySize,
                    found: QosValue::Count(0),
                    wanted: QosValue::Count(1),
                },
                Mismatch {
                    service: "p/status".into(),
                    setting: Setting::SubscriberMaxBufferSize,
                    found: QosValue::Count(2),
                    wanted: QosValue::Count(16),
                },
            ]
        );
        let blocking = PubSubQos {
            max_publishers: 1,
            safe_overflow: false,
            ..IMU_QOS
        };
        let found = pub_sub_mismatches("p/imu", &blocking, &IMU_QOS);
        let settings: Vec<Setting> = found.iter().map(|m| m.setting).collect();
        assert_eq!(settings, [Setting::MaxPublishers, Setting::SafeOverflow]);
        assert_eq!(
            found[1].to_string(),
            "service \"p/imu\" was created by another process with safe_overflow = false \
             (wanted true)"
        );

        let few = EventQos {
            max_notifiers: 1,
            max_listeners: 16,
        };
        assert_eq!(
            event_mismatches("p/imu", &few, &IMU_EVENT_QOS),
            [Mismatch {
                service: "p/imu".into(),
                setting: Setting::MaxNotifiers,
                found: QosValue::Count(1),
                wanted: QosValue::Count(2),
            }]
        );
        assert_eq!(event_mismatches("p/control", &few, &few), []);
    }
}
