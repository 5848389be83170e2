//! [`ClientError`]: every failure of this crate's ports, naming the operation and the service.

use iceoryx2::node::NodeCreationFailure;
use iceoryx2::port::listener::{ListenerCreateError, ListenerWaitError};
use iceoryx2::port::notifier::{NotifierCreateError, NotifierNotifyError};
use iceoryx2::port::publisher::PublisherCreateError;
use iceoryx2::port::subscriber::SubscriberCreateError;
use iceoryx2::port::{ReceiveError, SendError};
use iceoryx2::prelude::SemanticStringError;
use iceoryx2::service::builder::event::EventOpenOrCreateError;
use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenOrCreateError;
use iceoryx2::service::service_name::ServiceNameError;
use iceoryx2::waitset::{WaitSetAttachmentError, WaitSetCreateError, WaitSetRunError};

use crate::services::{InvalidPrefix, Mismatch};

/// What failed, on which iceoryx2 node or service, and the iceoryx2 error behind it.
#[derive(Debug, thiserror::Error)]
pub enum ClientError {
    /// The node name is not a valid iceoryx2 node name.
    #[error("invalid iceoryx2 node name {node:?}")]
    NodeName {
        /// The rejected name.
        node: String,
        /// Why iceoryx2 rejected it.
        #[source]
        source: SemanticStringError,
    },
    /// The iceoryx2 node could not be created.
    #[error("cannot create iceoryx2 node {node:?}")]
    CreateNode {
        /// The node name.
        node: String,
        /// Why.
        #[source]
        source: NodeCreationFailure,
    },
    /// The service prefix is empty, too long or has characters outside the allowed set
    /// ([`validate_prefix`](crate::services::validate_prefix)).
    #[error(transparent)]
    InvalidPrefix(#[from] InvalidPrefix),
    /// The service prefix gives an invalid iceoryx2 service name.
    #[error("invalid iceoryx2 service name {service:?}")]
    ServiceName {
        /// The rejected service name.
        service: String,
        /// Why iceoryx2 rejected it.
        #[source]
        source: ServiceNameError,
    },
    /// The publish-subscribe service could not be opened or created. An `IncompatibleTypes`
    /// cause means another process created it with another payload type name, size or
    /// alignment (for example a peer built against another layout version). Smaller QoS is
    /// [`ClientError::IncompatibleService`] or a mismatch list instead (see
    /// [`services`](crate::services)).
    #[error("cannot open or create publish-subscribe service {service:?}")]
    OpenPubSub {
        /// The service name.
        service: String,
        /// Why.
        #[source]
        source: PublishSubscribeOpenOrCreateError,
    },
    /// Another process created the service with a setting this side cannot work with: a
    /// smaller `subscriber_max_buffer_size` on `P/imu`, or another `safe_overflow`.
    #[error(
        "service {:?} was created by another process with {} = {} ({needed_by} needs {}): \
         stop the processes that use it{}, so that it is created anew with the sins-align QoS",
        .mismatch.service,
        .mismatch.setting,
        .mismatch.found,
        .mismatch.wanted,
        users_list(.users)
    )]
    IncompatibleService {
        /// The setting, the value found and the value needed.
        mismatch: Mismatch,
        /// The iceoryx2 node name of this side, e.g. `alignd`.
        needed_by: String,
        /// The other live nodes on the service, `name (pid N)`.
        users: Vec<String>,
    },
    /// The event service could not be opened or created.
    #[error("cannot open or create event service {service:?}")]
    OpenEvent {
        /// The service name.
        service: String,
        /// Why.
        #[source]
        source: EventOpenOrCreateError,
    },
    /// No publisher port could be created (for example `max_publishers` is reached).
    #[error("cannot create a publisher on service {service:?}")]
    CreatePublisher {
        /// The service name.
        service: String,
        /// Why.
        #[source]
        source: PublisherCreateError,
    },
    /// The single publisher of `P/attitude` or `P/status` is taken: another `alignd` serves this
    /// prefix.
    #[error(
        "another alignd already serves prefix {prefix:?} (it publishes on {service:?}); stop it \
         or choose another --service-prefix"
    )]
    AlreadyServed {
        /// The service prefix.
        prefix: String,
        /// The service whose publisher is taken.
        service: String,
    },
    /// All publishers `P/imu` allows are taken (a sensor driver and `sensor-replay`, say).
    #[error(
        "service {service:?} already has the {max_publishers} publisher(s) it allows: another \
         IMU source (a sensor driver or sensor-replay) is publishing on it"
    )]
    PublishersTaken {
        /// The service name.
        service: String,
        /// Its `max_publishers`.
        max_publishers: usize,
    },
    /// No subscriber port could be created (for example `max_subscribers` is reached).
    #[error("cannot create a subscriber on service {service:?}")]
    CreateSubscriber {
        /// The service name.
        service: String,
        /// Why.
        #[source]
        source: SubscriberCreateError,
    },
    /// No notifier port could be created on the event service.
    #[error("cannot create a notifier on event service {service:?}")]
    CreateNotifier {
        /// The service name.
        service: String,
        /// Why.
        #[source]
        source: NotifierCreateError,
    },
    /// No listener port could be created on the event service.
    #[error("cannot create a listener on event service {service:?}")]
    CreateListener {
        /// The service name.
        service: String,
        /// Why.
        #[source]
        source: ListenerCreateError,
    },
    /// The WaitSet for a subscriber could not be created.
    #[error("cannot create the WaitSet for service {service:?}")]
    CreateWaitSet {
        /// The service name.
        service: String,
        /// Why.
        #[source]
        source: WaitSetCreateError,
    },
    /// The listener could not be attached to the WaitSet.
    #[error("cannot attach to the WaitSet for service {service:?}")]
    AttachWaitSet {
        /// The service name.
        service: String,
        /// Why.
        #[source]
        source: WaitSetAttachmentError,
    },
    /// Waiting on the WaitSet failed.
    #[error("cannot wait for samples on service {service:?}")]
    Wait {
        /// The service name.
        service: String,
        /// Why.
        #[source]
        source: WaitSetRunError,
    },
    /// Reading the pending events of a listener failed.
    #[error("cannot read events of event service {service:?}")]
    ReadEvents {
        /// The service name.
        service: String,
        /// Why.
        #[source]
        source: ListenerWaitError,
    },
    /// A sample could not be sent.
    #[error("cannot send a sample on service {service:?}")]
    Send {
        /// The service name.
        service: String,
        /// Why.
        #[source]
        source: SendError,
    },
    /// Listeners could not be notified (the sample itself was sent).
    #[error("cannot notify the listeners of event service {service:?}")]
    Notify {
        /// The service name.
        service: String,
        /// Why.
        #[source]
        source: NotifierNotifyError,
    },
    /// A sample could not be received.
    #[error("cannot receive a sample from service {service:?}")]
    Receive {
        /// The service name.
        service: String,
        /// Why.
        #[source]
        source: ReceiveError,
    },
    /// SIGINT or SIGTERM arrived while waiting; a binary should shut down cleanly.
    #[error("interrupted by SIGINT or SIGTERM while waiting on service {service:?}")]
    Interrupted {
        /// The service that was being waited on.
        service: String,
    },
}

/// `" (iceoryx2 nodes: a (pid 1), b (pid 2))"`, or nothing when none are known.
fn users_list(users: &[String]) -> String {
    if users.is_empty() {
        String::new()
    } else {
        format!(" (iceoryx2 nodes: {})", users.join(", "))
    }
}

impl ClientError {
    /// True for [`ClientError::Interrupted`]: the process was asked to stop, nothing failed.
    pub fn is_interrupted(&self) -> bool {
        matches!(self, ClientError::Interrupted { .. })
    }
}
