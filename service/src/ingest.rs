//! Stage 1 of the pipeline: receive IMU samples from `P/imu`, validate them, count everything.
//!
//! [`Ingest`] is the validation and bookkeeping, free of IPC so that it can be tested alone;
//! [`serve`] is the stage's loop: iceoryx2 subscriber (event-driven or busy-polling), restart
//! requests from `P/control`, periodic counter snapshots, shutdown on SIGINT/SIGTERM. By default
//! the method stages and the publish step run on the same thread, inside its [`Inlet`].
//!
//! Every received sample is either accepted (passed on, exactly once) or rejected for one
//! [`Reject`] reason, so `received = accepted + rejected_total` at all times. Rejections are
//! logged once per burst (the first one with its details, then a count when the burst ends).

use std::time::{Duration, Instant};

use sins_align::input::{InputConfig, InputPolicy, Notice, Reject, RestartCause, Verdict};
use sins_align_client::{create_node, ControlListener, ImuSubscriber, WaitMode};

use crate::convert::to_record;
use tracing::{info, warn};

use crate::pipeline::{Accepted, Inlet, Msg, SampleId};

/// The wire type received on `P/imu`.
pub type WireImu = sins_align_client::ImuSample;

/// Judges one wire sample: its layout here, the rest by the library's input policy.
pub fn judge(policy: &mut InputPolicy, raw: &WireImu) -> Verdict {
    match to_record(raw) {
        Ok(record) => policy.check(&record),
        Err(detail) => {
            policy.reject_layout(raw.seq, detail);
            Verdict::Reject(Reject::BadLayout)
        }
    }
}

/// Logs what the policy noticed (rejections once per burst, gaps, restarts).
pub fn log_notices(policy: &mut InputPolicy) {
    for notice in policy.take_notices() {
        match notice {
            Notice::Rejected {
                seq,
                reason,
                detail,
            } => warn!(
                seq,
                reason = reason.as_str(),
                "rejected IMU sample: {detail} (further {} rejections are counted, not logged, \
                 until a sample is accepted)",
                reason.as_str()
            ),
            Notice::BurstEnded {
                reason,
                count,
                first_seq,
            } => warn!(
                reason = reason.as_str(),
                "{count} IMU samples rejected in a burst from seq {first_seq}"
            ),
            Notice::Bridged { seq, missing } => {
                info!(seq, missing, "bridged a gap in the IMU stream")
            }
            Notice::Restart { seq, cause, detail } => warn!(seq, ?cause, "{detail}"),
            Notice::IntervalLearned { interval_ns } => info!(
                interval_ns,
                rate_hz = 1e9 / interval_ns as f64,
                "IMU sample interval learned from the stream"
            ),
        }
    }
}

/// Settings of the ingest stage.
#[derive(Debug, Clone)]
pub struct Settings {
    /// Service prefix P.
    pub prefix: String,
    /// The input policy.
    pub input: InputConfig,
    /// Interval between two counter snapshots (one `P/status` each).
    pub status_interval: Duration,
    /// How to wait for `P/imu`: sleep until notified, or spin (`--busy-poll`: one core at
    /// 100 %, the loop still checks signals, restart requests and the status timer).
    pub wait: WaitMode,
}

/// How often `P/control` is polled for restart requests.
const CONTROL_PERIOD: Duration = Duration::from_millis(50);

/// The ingest stage: runs until SIGINT/SIGTERM (then drains what iceoryx2 still holds and
/// returns `Ok`) or until the next stage is gone. Everything accepted goes to `out`: the method
/// stages and the publish step on this thread (per message, or with `--parallel-axes` per
/// wake-up's batch when batches pay).
pub fn serve(settings: &Settings, mut out: impl Inlet) -> anyhow::Result<()> {
    // Default signal handling: SIGINT/SIGTERM end the subscriber's wait with `Interrupted`.
    let node = create_node("alignd")?;
    wait_for_answers(&node, &settings.prefix)?;
    let mut imu = ImuSubscriber::open_with_node(&node, &settings.prefix, settings.wait)?;
    let control = ControlListener::open_with_node(&node, &settings.prefix)?;
    for m in imu.qos_mismatches().iter().chain(control.qos_mismatches()) {
        warn!(
            service = m.service,
            setting = %m.setting,
            found = %m.found,
            wanted = %m.wanted,
            "{m}; opened it as it is"
        );
    }
    info!(
        imu = imu.service_name(),
        control = control.service_name(),
        busy_poll = settings.wait == WaitMode::BusyPoll,
        "alignd ready"
    );
    let mut ingest = InputPolicy::new(&settings.input);
    let mut next_status = Instant::now() + settings.status_interval;
    let mut next_control = Instant::now();
    loop {
        let now = Instant::now();
        if now >= next_control {
            if control.restart_requested()? {
                info!("restart requested on {}", control.service_name());
                ingest.restart_requested();
                out.send(Msg::Restart(RestartCause::Requested))?;
            }
            next_control = now + CONTROL_PERIOD;
        }
        if now >= next_status {
            clean_up_dead_nodes(&node);
            out.send(Msg::Status(ingest.counters()))?;
            next_status += settings.status_interval;
            if next_status <= now {
                // Blocked for longer than an interval (backpressure): resume the 1 s rhythm
                // from now rather than sending the missed statuses in a burst.
                next_status = now + settings.status_interval;
            }
        }
        let timeout = next_control.min(next_status).saturating_duration_since(now);
        match imu.recv_timeout(timeout) {
            Ok(Some(raw)) => {
                // Everything waiting, in one go (a batch for `--parallel-axes`, which bounds
                // it; by default each sample is answered as it is taken), until a restart
                // check or a status is due.
                forward(&mut ingest, &raw, &mut out)?;
                let due = next_control.min(next_status);
                while Instant::now() < due {
                    let Some(raw) = imu.try_recv()? else { break };
                    forward(&mut ingest, &raw, &mut out)?;
                }
                out.flush()?;
            }
            Ok(None) => out.flush()?,
            Err(e) if e.is_interrupted() => {
                info!("SIGINT/SIGTERM: draining and shutting down");
                while let Some(raw) = imu.try_recv()? {
                    forward(&mut ingest, &raw, &mut out)?;
                }
                ingest.end_bursts();
                log_notices(&mut ingest);
                out.send(Msg::Status(ingest.counters()))?;
                out.flush()?;
                return Ok(());
            }
            Err(e) => return Err(e.into()),
        }
    }
}

/// How long the ingest stage waits for the publish stage's `P/attitude` publisher.
const PUBLISHER_WAIT: Duration = Duration::from_secs(10);

/// Waits until `P/attitude` has a publisher (the publish stage, opened on this thread before
/// [`serve`] is called) before subscribing to `P/imu`: a source such as `sensor-replay` starts
/// sending once `P/imu` has a subscriber and then paces itself by the answers, so alignd must
/// be able to answer by then. Gives up (with a warning) after [`PUBLISHER_WAIT`]; the publish
/// stage reports its own error.
fn wait_for_answers(
    node: &iceoryx2::node::Node<iceoryx2::prelude::ipc::Service>,
    prefix: &str,
) -> anyhow::Result<()> {
    use iceoryx2::service::port_factory::PortFactory as _;
    let attitude = sins_align_client::services::open_or_create_attitude(node, prefix)?;
    let start = Instant::now();
    while attitude.samples.dynamic_config().number_of_publishers() == 0 {
        if start.elapsed() > PUBLISHER_WAIT {
            warn!(
                "no publisher on {} after {PUBLISHER_WAIT:?}: subscribing to the IMU anyway",
                attitude.name
            );
            break;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    Ok(())
}

/// Removes the iceoryx2 resources of peers killed without releasing them (a replay or a
/// consumer after SIGKILL): their ports stop counting against the services' limits, so a new
/// replay can publish at once.
fn clean_up_dead_nodes(node: &iceoryx2::node::Node<iceoryx2::prelude::ipc::Service>) {
    let cleanup = node.try_cleanup_dead_nodes();
    if cleanup.cleanups > 0 || cleanup.failed_cleanups > 0 {
        warn!(
            cleanups = cleanup.cleanups,
            failed = cleanup.failed_cleanups,
            "removed the iceoryx2 resources of dead node(s) (a peer was killed)"
        );
    }
}

fn forward(ingest: &mut InputPolicy, raw: &WireImu, out: &mut impl Inlet) -> anyhow::Result<()> {
    let verdict = judge(ingest, raw);
    log_notices(ingest);
    if let Verdict::Accept { sample, restart } = verdict {
        if let Some(cause) = restart {
            out.send(Msg::Restart(cause))?;
        }
        let id = SampleId {
            seq: raw.seq,
            t_ns: raw.t_ns,
            send_ns: raw.send_ns,
        };
        out.send(Msg::Sample(Accepted { id, sample }))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use sins_align_client::SampleKind as WireKind;

    const DT: u64 = 5_000_000;

    /// A still increment sample: gravity on z.
    fn sample(seq: u64) -> WireImu {
        WireImu::new(
            WireKind::Increment,
            seq,
            (seq + 1) * DT,
            DT,
            [1e-7, -2e-7, 3e-7],
            [1e-4, 2e-4, 9.8 * 0.005],
        )
    }

    #[test]
    fn unreadable_layouts_are_counted_by_the_policy() {
        let mut policy = InputPolicy::new(&InputConfig::default());
        let mut s = sample(0);
        s.layout_version = 2;
        assert_eq!(judge(&mut policy, &s), Verdict::Reject(Reject::BadLayout));
        s = sample(1);
        s.kind = 7;
        assert_eq!(judge(&mut policy, &s), Verdict::Reject(Reject::BadLayout));
        assert!(matches!(
            judge(&mut policy, &sample(2)),
            Verdict::Accept { .. }
        ));
        let c = policy.counters();
        assert_eq!(
            (c.received, c.accepted, c.rejected(Reject::BadLayout)),
            (3, 1, 2)
        );
    }
}
