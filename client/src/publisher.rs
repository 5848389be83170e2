//! Publishers: send a sample, then notify the same-named event service (or, for a batch of
//! attitude answers, send each and notify once).

use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::{Publisher, PublisherCreateError};
use iceoryx2::prelude::*;

use crate::clock::monotonic_ns;
use crate::error::ClientError;
use crate::services::{Mismatch, Topic};
use crate::wire::{AlignStatus, AttitudeSample, ImuSample};
use crate::{create_node, DEFAULT_NODE_NAME};

/// Who may publish on a service.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Publishers {
    /// Only one `alignd` per prefix (`P/attitude`, `P/status`): any other publisher on the
    /// service means another `alignd` serves the prefix.
    OneAlignd,
    /// Up to the service's `max_publishers` sources (`P/imu`).
    Shared,
}

/// A publisher and the notifier that wakes event-mode subscribers.
struct Sender<T: Topic> {
    service: String,
    publisher: Publisher<ipc::Service, T, ()>,
    notifier: Notifier<ipc::Service>,
    mismatches: Vec<Mismatch>,
}

impl<T: Topic> Sender<T> {
    fn open(
        node: &Node<ipc::Service>,
        prefix: &str,
        publishers: Publishers,
    ) -> Result<Self, ClientError> {
        let service = T::open_or_create(node, prefix)?;
        let already_served = || ClientError::AlreadyServed {
            prefix: prefix.to_owned(),
            service: service.name.clone(),
        };
        let publisher = service
            .samples
            .publisher_builder()
            .create()
            .map_err(|source| match (source, publishers) {
                (PublisherCreateError::ExceedsMaxSupportedPublishers, Publishers::OneAlignd) => {
                    already_served()
                }
                (PublisherCreateError::ExceedsMaxSupportedPublishers, Publishers::Shared) => {
                    ClientError::PublishersTaken {
                        service: service.name.clone(),
                        max_publishers: service.samples.static_config().max_publishers(),
                    }
                }
                (source, _) => ClientError::CreatePublisher {
                    service: service.name.clone(),
                    source,
                },
            })?;
        // A service created by another process may allow more than one publisher.
        if publishers == Publishers::OneAlignd
            && service.samples.dynamic_config().number_of_publishers() > 1
        {
            return Err(already_served());
        }
        let notifier = service
            .events
            .notifier_builder()
            .create()
            .map_err(|source| ClientError::CreateNotifier {
                service: service.name.clone(),
                source,
            })?;
        Ok(Self {
            service: service.name,
            publisher,
            notifier,
            mismatches: service.mismatches,
        })
    }

    fn send(&self, sample: T) -> Result<(), ClientError> {
        self.publisher
            .send_copy(sample)
            .map_err(|source| ClientError::Send {
                service: self.service.clone(),
                source,
            })?;
        Ok(())
    }

    fn notify(&self) -> Result<(), ClientError> {
        self.notifier
            .notify()
            .map_err(|source| ClientError::Notify {
                service: self.service.clone(),
                source,
            })?;
        Ok(())
    }
}

/// Publishes [`ImuSample`]s on `P/imu` (used by the sensor driver and `sensor-replay`).
pub struct ImuPublisher {
    sender: Sender<ImuSample>,
}

impl ImuPublisher {
    /// Opens `P/imu` on a new node named [`DEFAULT_NODE_NAME`].
    pub fn open(prefix: &str) -> Result<Self, ClientError> {
        Self::open_with_node(&create_node(DEFAULT_NODE_NAME)?, prefix)
    }

    /// Opens `P/imu` on the caller's node. Fails with [`ClientError::PublishersTaken`] when the
    /// service's publishers are all taken.
    pub fn open_with_node(node: &Node<ipc::Service>, prefix: &str) -> Result<Self, ClientError> {
        Ok(Self {
            sender: Sender::open(node, prefix, Publishers::Shared)?,
        })
    }

    /// Stamps `send_ns` with [`monotonic_ns`], sends the sample and notifies.
    pub fn publish(&self, mut sample: ImuSample) -> Result<(), ClientError> {
        sample.send_ns = monotonic_ns();
        self.publish_raw(sample)
    }

    /// Sends the sample exactly as given (`send_ns` included) and notifies; for replaying
    /// recorded streams and for tests.
    pub fn publish_raw(&self, sample: ImuSample) -> Result<(), ClientError> {
        self.sender.send(sample)?;
        self.sender.notify()
    }

    /// The service name, e.g. `sins-align/imu`.
    pub fn service_name(&self) -> &str {
        &self.sender.service
    }

    /// Settings of a service created by another process that give less than this crate asks
    /// for (see [`services`](crate::services)); the caller should warn about each.
    pub fn qos_mismatches(&self) -> &[Mismatch] {
        &self.sender.mismatches
    }
}

/// Publishes [`AttitudeSample`]s on `P/attitude` (used by `alignd`, the only publisher).
pub struct AttitudePublisher {
    sender: Sender<AttitudeSample>,
    next_seq: u64,
}

impl AttitudePublisher {
    /// Opens `P/attitude` on a new node named [`DEFAULT_NODE_NAME`].
    pub fn open(prefix: &str) -> Result<Self, ClientError> {
        Self::open_with_node(&create_node(DEFAULT_NODE_NAME)?, prefix)
    }

    /// Opens `P/attitude` on the caller's node. Fails with [`ClientError::AlreadyServed`] when
    /// the service has another publisher: another `alignd` serves the prefix.
    pub fn open_with_node(node: &Node<ipc::Service>, prefix: &str) -> Result<Self, ClientError> {
        Ok(Self {
            sender: Sender::open(node, prefix, Publishers::OneAlignd)?,
            next_seq: 0,
        })
    }

    /// Stamps `seq` (0 for this publisher's first sample, then +1 per sample sent), sends the
    /// sample and notifies. Returns the stamped `seq`. A sample that could not be sent does not
    /// use up a sequence number, so gaps subscribers see are transport losses only. A
    /// [`ClientError::Notify`] means the sample was sent (and numbered) but event-mode
    /// subscribers may see it only at their next wake-up.
    pub fn publish(&mut self, sample: AttitudeSample) -> Result<u64, ClientError> {
        let seq = self.send(sample)?;
        self.notify()?;
        Ok(seq)
    }

    /// Stamps `seq` and sends the sample as [`publish`](Self::publish) does, without notifying:
    /// busy-polling subscribers see it at once, event-mode subscribers at the next
    /// [`notify`](Self::notify) (or their next wake-up). For a batch of answers: send each,
    /// notify once.
    pub fn send(&mut self, mut sample: AttitudeSample) -> Result<u64, ClientError> {
        let seq = self.next_seq;
        sample.seq = seq;
        self.sender.send(sample)?;
        self.next_seq += 1;
        Ok(seq)
    }

    /// Wakes the event-mode subscribers for everything sent so far.
    pub fn notify(&self) -> Result<(), ClientError> {
        self.sender.notify()
    }

    /// The service name, e.g. `sins-align/attitude`.
    pub fn service_name(&self) -> &str {
        &self.sender.service
    }

    /// Settings of a service created by another process that give less than this crate asks
    /// for (see [`services`](crate::services)); the caller should warn about each.
    pub fn qos_mismatches(&self) -> &[Mismatch] {
        &self.sender.mismatches
    }
}

/// Publishes [`AlignStatus`] on `P/status` (used by `alignd`, about once per second).
pub struct StatusPublisher {
    sender: Sender<AlignStatus>,
    /// [`monotonic_ns`] when this publisher opened.
    started_ns: u64,
}

impl StatusPublisher {
    /// Opens `P/status` on a new node named [`DEFAULT_NODE_NAME`].
    pub fn open(prefix: &str) -> Result<Self, ClientError> {
        Self::open_with_node(&create_node(DEFAULT_NODE_NAME)?, prefix)
    }

    /// Opens `P/status` on the caller's node. Fails with [`ClientError::AlreadyServed`] when
    /// the service has another publisher: another `alignd` serves the prefix. The time of
    /// opening becomes the `started_ns` of every status published.
    pub fn open_with_node(node: &Node<ipc::Service>, prefix: &str) -> Result<Self, ClientError> {
        Ok(Self {
            sender: Sender::open(node, prefix, Publishers::OneAlignd)?,
            started_ns: monotonic_ns(),
        })
    }

    /// Stamps `publish_ns` with [`monotonic_ns`] and `started_ns` with the time this publisher
    /// opened, sends the status and notifies.
    pub fn publish(&self, mut status: AlignStatus) -> Result<(), ClientError> {
        status.publish_ns = monotonic_ns();
        status.started_ns = self.started_ns;
        self.publish_raw(status)
    }

    /// Sends the status exactly as given (`publish_ns` and `started_ns` included) and
    /// notifies; for tests.
    pub fn publish_raw(&self, status: AlignStatus) -> Result<(), ClientError> {
        self.sender.send(status)?;
        self.sender.notify()
    }

    /// The service name, e.g. `sins-align/status`.
    pub fn service_name(&self) -> &str {
        &self.sender.service
    }

    /// Settings of a service created by another process that give less than this crate asks
    /// for (see [`services`](crate::services)); the caller should warn about each.
    pub fn qos_mismatches(&self) -> &[Mismatch] {
        &self.sender.mismatches
    }
}
