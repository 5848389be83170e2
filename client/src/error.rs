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
    /// The service prefix gives an invalid iceoryx2 service name.
    #[error("invalid iceoryx2 service name {service:?}")]
    ServiceName {
        /// The rejected service name.
        service: String,
        /// Why iceoryx2 rejected it.
        #[source]
        source: ServiceNameError,
    },
    /// The publish-subscribe service could not be opened or created. An `IncompatibleTypes` or
    /// `DoesNotSupport...` cause means another process created it with another payload type or
    /// with less QoS than [`services`](crate::services) asks for.
    #[error("cannot open or create publish-subscribe service {service:?}")]
    OpenPubSub {
        /// The service name.
        service: String,
        /// Why.
        #[source]
        source: PublishSubscribeOpenOrCreateError,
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

impl ClientError {
    /// True for [`ClientError::Interrupted`]: the process was asked to stop, nothing failed.
    pub fn is_interrupted(&self) -> bool {
        matches!(self, ClientError::Interrupted { .. })
    }
}
