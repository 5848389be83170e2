//! Subscribers: drain every available sample into a queue, wait by event or by busy polling.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe;
use iceoryx2::waitset::WaitSetRunResult;

use crate::error::ClientError;
use crate::services::{Mismatch, Topic};
use crate::wire::{AlignStatus, AttitudeSample, ImuSample};
use crate::{create_node, DEFAULT_NODE_NAME};

/// Subscribes to `P/imu` (used by `alignd`).
pub type ImuSubscriber = Subscriber<ImuSample>;
/// Subscribes to `P/attitude`.
pub type AttitudeSubscriber = Subscriber<AttitudeSample>;
/// Subscribes to `P/status`.
pub type StatusSubscriber = Subscriber<AlignStatus>;

/// How [`Subscriber::recv_timeout`] waits when no sample is available.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum WaitMode {
    /// Sleep in an iceoryx2 WaitSet until the publisher notifies (no CPU while idle). A peer
    /// that sends without notifying is only seen when the wait times out.
    #[default]
    Event,
    /// Spin on `receive()` with [`core::hint::spin_loop`]: one core at 100 %, lowest latency.
    BusyPoll,
}

/// How long a busy-polling subscriber spins between checks for SIGINT/SIGTERM.
const SIGNAL_CHECK_PERIOD: Duration = Duration::from_millis(1);

/// Receives one wire type in publication order.
///
/// Every call first moves all samples iceoryx2 holds for this subscriber into an internal queue,
/// so the iceoryx2 buffer ([`services`](crate::services) QoS) never fills while the caller is
/// working through a burst. With safe overflow a full buffer loses its oldest samples; for types
/// with a sequence number (IMU, attitude) those losses show up in [`Subscriber::lost`].
///
/// SIGINT and SIGTERM end a wait with [`ClientError::Interrupted`] when the node was created
/// with iceoryx2's default `SignalHandlingMode::HandleTerminationRequests`. Opening then installs
/// iceoryx2's handlers at once (iceoryx2 would otherwise install them at the first wait), so a
/// signal that arrives early is not lost to the default action.
///
/// The underlying iceoryx2 ports are `!Send`: open the subscriber on the thread that uses it.
pub struct Subscriber<T: Topic> {
    service: String,
    /// The service, for its publisher count.
    samples: publish_subscribe::PortFactory<ipc::Service, T, ()>,
    mismatches: Vec<Mismatch>,
    subscriber: iceoryx2::port::subscriber::Subscriber<ipc::Service, T, ()>,
    /// The event listener in [`WaitMode::Event`], `None` when busy polling.
    listener: Option<Listener<ipc::Service>>,
    waitset: WaitSet<ipc::Service>,
    queue: VecDeque<T>,
    last_seq: Option<u64>,
    lost: u64,
}

impl<T: Topic> Subscriber<T> {
    /// Opens this type's service under `prefix` on a new node named [`DEFAULT_NODE_NAME`].
    pub fn open(prefix: &str, mode: WaitMode) -> Result<Self, ClientError> {
        Self::open_with_node(&create_node(DEFAULT_NODE_NAME)?, prefix, mode)
    }

    /// Opens this type's service under `prefix` on the caller's node; the WaitSet follows the
    /// node's signal handling mode.
    pub fn open_with_node(
        node: &Node<ipc::Service>,
        prefix: &str,
        mode: WaitMode,
    ) -> Result<Self, ClientError> {
        let service = T::open_or_create(node, prefix)?;
        let name = service.name;
        // With `HandleTerminationRequests` this installs the SIGINT/SIGTERM handlers now.
        if node.wait(Duration::ZERO).is_err() {
            return Err(ClientError::Interrupted { service: name });
        }
        let subscriber = service
            .samples
            .subscriber_builder()
            .create()
            .map_err(|source| ClientError::CreateSubscriber {
                service: name.clone(),
                source,
            })?;
        let listener = match mode {
            WaitMode::Event => Some(service.events.listener_builder().create().map_err(
                |source| ClientError::CreateListener {
                    service: name.clone(),
                    source,
                },
            )?),
            WaitMode::BusyPoll => None,
        };
        let waitset = WaitSetBuilder::new()
            .signal_handling_mode(node.signal_handling_mode())
            .create::<ipc::Service>()
            .map_err(|source| ClientError::CreateWaitSet {
                service: name.clone(),
                source,
            })?;
        Ok(Self {
            service: name,
            samples: service.samples,
            mismatches: service.mismatches,
            subscriber,
            listener,
            waitset,
            queue: VecDeque::new(),
            last_seq: None,
            lost: 0,
        })
    }

    /// The next sample if one is available, without waiting.
    pub fn try_recv(&mut self) -> Result<Option<T>, ClientError> {
        self.drain()?;
        Ok(self.queue.pop_front())
    }

    /// The next sample, waiting up to `timeout` for one (`Duration::MAX` waits forever).
    /// `Ok(None)` means the timeout passed without a sample.
    pub fn recv_timeout(&mut self, timeout: Duration) -> Result<Option<T>, ClientError> {
        let start = Instant::now();
        let deadline = start.checked_add(timeout);
        let mut next_signal_check = start + SIGNAL_CHECK_PERIOD;
        loop {
            if let Some(sample) = self.try_recv()? {
                return Ok(Some(sample));
            }
            let now = Instant::now();
            let remaining = match deadline {
                Some(deadline) => deadline.saturating_duration_since(now),
                None => Duration::MAX,
            };
            if remaining.is_zero() {
                return Ok(None);
            }
            match &self.listener {
                Some(listener) => self.wait_for_notification(listener, remaining)?,
                None if now >= next_signal_check => {
                    self.check_signals()?;
                    next_signal_check = now + SIGNAL_CHECK_PERIOD;
                }
                None => core::hint::spin_loop(),
            }
        }
    }

    /// Samples lost so far, counted from gaps in the sequence number: iceoryx2's safe overflow
    /// drops the oldest samples when the buffer is full. Losses before the first received
    /// sample cannot be seen, a sequence number that goes backwards (a restarted publisher)
    /// starts the count afresh, and the count is only meaningful with a single publisher.
    /// Always 0 for [`AlignStatus`], which has no sequence number.
    pub fn lost(&self) -> u64 {
        self.lost
    }

    /// The service name, e.g. `sins-align/attitude`.
    pub fn service_name(&self) -> &str {
        &self.service
    }

    /// Publishers on the service now, including those of processes that died and were not
    /// cleaned up yet. 0 on `P/attitude` or `P/status` means no `alignd` serves the prefix.
    pub fn publishers(&self) -> usize {
        self.samples.dynamic_config().number_of_publishers()
    }

    /// Settings of a service created by another process that give less than this crate asks
    /// for (see [`services`](crate::services)); the caller should warn about each.
    pub fn qos_mismatches(&self) -> &[Mismatch] {
        &self.mismatches
    }

    fn drain(&mut self) -> Result<(), ClientError> {
        while let Some(sample) =
            self.subscriber
                .receive()
                .map_err(|source| ClientError::Receive {
                    service: self.service.clone(),
                    source,
                })?
        {
            self.push(*sample);
        }
        Ok(())
    }

    fn push(&mut self, sample: T) {
        if let Some(seq) = sample.sequence() {
            if let Some(step) = self.last_seq.and_then(|last| seq.checked_sub(last)) {
                self.lost += step.saturating_sub(1);
            }
            self.last_seq = Some(seq);
        }
        self.queue.push_back(sample);
    }

    /// Sleeps until the publisher notifies, `timeout` passes or a signal arrives, and consumes
    /// the notifications so that the next wait sleeps again.
    fn wait_for_notification(
        &self,
        listener: &Listener<ipc::Service>,
        timeout: Duration,
    ) -> Result<(), ClientError> {
        // Attached per wait: the guard borrows both the WaitSet and the listener, so it cannot
        // be stored beside them. Costs two epoll_ctl calls, only when the queue is empty.
        let guard = self
            .waitset
            .attach_notification(listener)
            .map_err(|source| ClientError::AttachWaitSet {
                service: self.service.clone(),
                source,
            })?;
        let mut read_error = None;
        let result = self
            .waitset
            .wait_and_process_once_with_timeout(
                |id| {
                    if id.has_event_from(&guard) {
                        if let Err(e) = listener.try_wait(|_| {}) {
                            read_error = Some(e);
                            return CallbackProgression::Stop;
                        }
                    }
                    CallbackProgression::Continue
                },
                timeout,
            )
            .map_err(|source| ClientError::Wait {
                service: self.service.clone(),
                source,
            })?;
        if let Some(source) = read_error {
            return Err(ClientError::ReadEvents {
                service: self.service.clone(),
                source,
            });
        }
        self.interrupted_by(result)
    }

    /// Busy-poll mode has nothing to wait on; a zero-timeout WaitSet round reports a pending
    /// SIGINT/SIGTERM.
    fn check_signals(&self) -> Result<(), ClientError> {
        let tick = self
            .waitset
            .attach_interval(SIGNAL_CHECK_PERIOD)
            .map_err(|source| ClientError::AttachWaitSet {
                service: self.service.clone(),
                source,
            })?;
        let result = self
            .waitset
            .wait_and_process_once_with_timeout(|_| CallbackProgression::Continue, Duration::ZERO)
            .map_err(|source| ClientError::Wait {
                service: self.service.clone(),
                source,
            })?;
        let interrupted = self.interrupted_by(result);
        drop(tick);
        interrupted
    }

    /// `Err(Interrupted)` for SIGINT/SIGTERM. Call with an attachment still attached.
    ///
    /// iceoryx2 reports any signal that interrupts the wait (`EINTR`) as
    /// [`WaitSetRunResult::Interrupt`], also SIGCONT after SIGSTOP (a stalled process
    /// continuing) or SIGCHLD; only SIGINT and SIGTERM mean "stop". A zero-timeout round tells
    /// them apart: it starts by asking iceoryx2's signal handler whether a termination was
    /// requested.
    fn interrupted_by(&self, result: WaitSetRunResult) -> Result<(), ClientError> {
        let result = match result {
            WaitSetRunResult::Interrupt => self
                .waitset
                .wait_and_process_once_with_timeout(
                    |_| CallbackProgression::Continue,
                    Duration::ZERO,
                )
                .map_err(|source| ClientError::Wait {
                    service: self.service.clone(),
                    source,
                })?,
            other => other,
        };
        match result {
            WaitSetRunResult::TerminationRequest => Err(ClientError::Interrupted {
                service: self.service.clone(),
            }),
            // Another signal in between: the caller waits again, and that wait sees a
            // termination request.
            WaitSetRunResult::Interrupt
            | WaitSetRunResult::StopRequest
            | WaitSetRunResult::AllEventsHandled => Ok(()),
        }
    }
}
