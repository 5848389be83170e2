//! `P/control`: asking `alignd` to restart the alignment.

use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::*;

use crate::error::ClientError;
use crate::services::{open_or_create_control, Mismatch, RESTART_EVENT};
use crate::{create_node, DEFAULT_NODE_NAME};

/// Listens for restart requests on `P/control` (used by `alignd`).
pub struct ControlListener {
    service: String,
    listener: Listener<ipc::Service>,
    mismatches: Vec<Mismatch>,
}

impl ControlListener {
    /// Opens `P/control` on a new node named [`DEFAULT_NODE_NAME`].
    pub fn open(prefix: &str) -> Result<Self, ClientError> {
        Self::open_with_node(&create_node(DEFAULT_NODE_NAME)?, prefix)
    }

    /// Opens `P/control` on the caller's node.
    pub fn open_with_node(node: &Node<ipc::Service>, prefix: &str) -> Result<Self, ClientError> {
        let control = open_or_create_control(node, prefix)?;
        let listener = control
            .events
            .listener_builder()
            .create()
            .map_err(|source| ClientError::CreateListener {
                service: control.name.clone(),
                source,
            })?;
        Ok(Self {
            service: control.name,
            listener,
            mismatches: control.mismatches,
        })
    }

    /// Whether a restart was requested since the last call (without waiting). Several requests
    /// in between count as one; other event ids are ignored.
    pub fn restart_requested(&self) -> Result<bool, ClientError> {
        let mut requested = false;
        self.listener
            .try_wait(|activation| requested |= activation.id.as_value() == RESTART_EVENT)
            .map_err(|source| ClientError::ReadEvents {
                service: self.service.clone(),
                source,
            })?;
        Ok(requested)
    }

    /// The service name, e.g. `sins-align/control`.
    pub fn service_name(&self) -> &str {
        &self.service
    }

    /// Settings of `P/control`, created by another process, smaller than this crate asks for;
    /// the caller should warn about each.
    pub fn qos_mismatches(&self) -> &[Mismatch] {
        &self.mismatches
    }
}

/// Sends [`RESTART_EVENT`] on `P/control` from a new node named [`DEFAULT_NODE_NAME`].
/// Returns how many listeners were notified: 0 means no `alignd` is listening on this prefix.
pub fn request_restart(prefix: &str) -> Result<usize, ClientError> {
    let node = create_node(DEFAULT_NODE_NAME)?;
    let control = open_or_create_control(&node, prefix)?;
    let notifier = control
        .events
        .notifier_builder()
        .create()
        .map_err(|source| ClientError::CreateNotifier {
            service: control.name.clone(),
            source,
        })?;
    notifier
        .notify_with_custom_event_id(EventId::new(RESTART_EVENT))
        .map_err(|source| ClientError::Notify {
            service: control.name,
            source,
        })
}
