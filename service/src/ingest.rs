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

use sins_align::{ImuSample, SampleError, SampleKind};
use sins_align_client::{
    create_node, ControlListener, ImuSubscriber, WaitMode, IMU_LAYOUT_VERSION,
};
use tracing::{info, warn};

use crate::config::ValidationConfig;
use crate::pipeline::{Accepted, Inlet, Msg, SampleId};

/// The wire type received on `P/imu`.
pub type WireImu = sins_align_client::ImuSample;

/// Why a sample was rejected (one counter each in `AlignStatus`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Reject {
    /// Wrong `layout_version` or unknown `kind`.
    BadLayout,
    /// A NaN or infinite gyro or accelerometer value.
    NonFinite,
    /// `dt_ns` outside the expected interval ± tolerance.
    BadInterval,
    /// `t_ns` does not advance past the previous accepted sample.
    TimeBackwards,
    /// A value beyond the configured sensor range.
    OutOfRange,
}

impl Reject {
    /// Every reason, in counter order.
    pub const ALL: [Reject; 5] = [
        Reject::BadLayout,
        Reject::NonFinite,
        Reject::BadInterval,
        Reject::TimeBackwards,
        Reject::OutOfRange,
    ];

    fn index(self) -> usize {
        self as usize
    }

    /// Lower-case name, as in the status counters.
    pub fn as_str(self) -> &'static str {
        match self {
            Reject::BadLayout => "bad_layout",
            Reject::NonFinite => "non_finite",
            Reject::BadInterval => "bad_interval",
            Reject::TimeBackwards => "time_backwards",
            Reject::OutOfRange => "out_of_range",
        }
    }
}

/// Why the alignment restarts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RestartCause {
    /// A restart request arrived on `P/control`.
    Requested,
    /// More samples than `max_bridged_samples` are missing before the next one.
    Gap {
        /// Sample intervals without an accepted sample.
        missing: u64,
    },
    /// The source started over: `seq` 0 with a timestamp before the previous sample's
    /// (a restarted sensor driver or a second replay).
    NewStream,
    /// The mechanisation refused an accepted sample (a library contract the validation did
    /// not anticipate).
    Mechanisation(SampleError),
}

impl RestartCause {
    /// Whether the sample after the restart is answered with state `fault` (once).
    pub fn is_fault(self) -> bool {
        matches!(
            self,
            RestartCause::Gap { .. } | RestartCause::Mechanisation(_)
        )
    }
}

/// Counters since the daemon started.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counters {
    /// Samples taken from `P/imu`.
    pub received: u64,
    /// Samples passed on to the mechanisation.
    pub accepted: u64,
    /// Rejected samples by reason, indexed like [`Reject::ALL`].
    rejected: [u64; 5],
    /// Gap events (one or more missing samples before an accepted sample).
    pub gaps: u64,
    /// Missing samples, from sequence gaps or, where larger, timestamp gaps.
    pub missing_samples: u64,
}

impl Counters {
    /// Samples rejected for `reason`.
    pub fn rejected(&self, reason: Reject) -> u64 {
        self.rejected[reason.index()]
    }

    /// Samples rejected for any reason.
    pub fn rejected_total(&self) -> u64 {
        self.rejected.iter().sum()
    }
}

/// What to do with a received sample.
#[derive(Debug, Clone, PartialEq)]
pub enum Verdict {
    /// Pass it on; if `restart` is set, the alignment restarts first and this sample is the
    /// first of the new alignment.
    Accept {
        /// The library sample: `t = t_ns / 1e9`, `dt = dt_ns / 1e9` s.
        sample: ImuSample,
        /// Restart the alignment before this sample.
        restart: Option<RestartCause>,
    },
    /// Counted and dropped.
    Reject(Reject),
}

/// The validation limits in wire units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Gyro range, rad/s.
    gyro_rad_s: f64,
    /// Accelerometer range, m/s².
    accel_mps2: f64,
    /// Expected `dt_ns`.
    interval_ns: u64,
    /// Accepted |dt_ns − interval_ns|.
    tolerance_ns: u64,
    /// Longest bridged gap, samples.
    max_bridged: u64,
}

impl Limits {
    /// From the `[validation]` section (already validated: positive, finite).
    pub fn new(v: &ValidationConfig) -> Limits {
        let interval_ns = (v.sample_interval_s * 1e9).round() as u64;
        Limits {
            gyro_rad_s: v.gyro_range_dps.to_radians(),
            accel_mps2: v.accel_range_mps2,
            interval_ns,
            tolerance_ns: (interval_ns as f64 * v.interval_tolerance).round() as u64,
            max_bridged: v.max_bridged_samples,
        }
    }
}

/// A run of rejections for one reason.
#[derive(Debug, Clone, Copy)]
struct Burst {
    first_seq: u64,
    count: u64,
}

/// Validation and counters of the IMU input.
#[derive(Debug)]
pub struct Ingest {
    limits: Limits,
    counters: Counters,
    /// `seq` of the previous received sample.
    last_seq: Option<u64>,
    /// `t_ns` and `t` (s) of the previous accepted sample.
    last_accepted: Option<(u64, f64)>,
    /// Samples missing by `seq` since the previous accepted sample.
    seq_missing: u64,
    /// Samples rejected since the previous accepted sample.
    rejected_since: u64,
    /// The next accepted sample starts a new alignment (no bridging decision).
    fresh: bool,
    /// The current run of samples rejected as [`Reject::TimeBackwards`] that form a consistent
    /// stream of their own (`seq` +1 and time advancing each): (length, seq, t_ns of the last).
    backwards_run: Option<(u64, u64, u64)>,
    bursts: [Option<Burst>; 5],
}

impl Ingest {
    /// Nothing received yet.
    pub fn new(limits: Limits) -> Ingest {
        Ingest {
            limits,
            counters: Counters::default(),
            last_seq: None,
            last_accepted: None,
            seq_missing: 0,
            rejected_since: 0,
            fresh: true,
            backwards_run: None,
            bursts: [None; 5],
        }
    }

    /// The counters so far.
    pub fn counters(&self) -> Counters {
        self.counters
    }

    /// A restart was requested: the next accepted sample starts the new alignment, whatever
    /// the gap before it.
    pub fn restart_requested(&mut self) {
        self.fresh = true;
    }

    /// Validates one received sample and updates the counters.
    pub fn check(&mut self, raw: &WireImu) -> Verdict {
        self.counters.received += 1;
        if let Some(step) = self.last_seq.and_then(|last| raw.seq.checked_sub(last)) {
            // Saturating: a corrupted seq (e.g. u64::MAX) must not overflow the counters.
            self.seq_missing = self.seq_missing.saturating_add(step.saturating_sub(1));
        }
        self.last_seq = Some(raw.seq);
        match self.classify(raw) {
            Err((reason, detail)) => {
                self.backwards_run = match (reason, self.backwards_run) {
                    (Reject::TimeBackwards, Some((n, seq, t_ns)))
                        if raw.seq == seq.wrapping_add(1) && raw.t_ns > t_ns =>
                    {
                        Some((n + 1, raw.seq, raw.t_ns))
                    }
                    (Reject::TimeBackwards, _) => Some((1, raw.seq, raw.t_ns)),
                    _ => None,
                };
                self.reject(raw.seq, reason, &detail);
                Verdict::Reject(reason)
            }
            Ok((sample, new_stream)) => {
                self.backwards_run = None;
                let restart = self.accept(raw, sample.t, new_stream);
                Verdict::Accept { sample, restart }
            }
        }
    }

    /// The sample, whether it starts a new stream, or why it is rejected.
    fn classify(&self, raw: &WireImu) -> Result<(ImuSample, bool), (Reject, String)> {
        if raw.layout_version != IMU_LAYOUT_VERSION {
            return Err((
                Reject::BadLayout,
                format!(
                    "layout_version {} (this alignd reads {IMU_LAYOUT_VERSION})",
                    raw.layout_version
                ),
            ));
        }
        let kind = match raw.kind() {
            Ok(sins_align_client::SampleKind::Rate) => SampleKind::Rate,
            Ok(sins_align_client::SampleKind::Increment) => SampleKind::Increment,
            Err(code) => {
                return Err((
                    Reject::BadLayout,
                    format!("unknown kind {code} (0 rate, 1 increment)"),
                ))
            }
        };
        for (field, values) in [("gyro", &raw.gyro), ("accel", &raw.accel)] {
            if let Some((i, v)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                return Err((Reject::NonFinite, format!("{field}[{i}] = {v}")));
            }
        }
        let l = &self.limits;
        if raw.dt_ns.abs_diff(l.interval_ns) > l.tolerance_ns {
            return Err((
                Reject::BadInterval,
                format!(
                    "dt_ns = {}, expected {} ± {}",
                    raw.dt_ns, l.interval_ns, l.tolerance_ns
                ),
            ));
        }
        let t = raw.t_ns as f64 / 1e9;
        let dt = raw.dt_ns as f64 / 1e9;
        let mut new_stream = false;
        if let Some((last_ns, last_t)) = self.last_accepted {
            if raw.t_ns < last_ns && raw.seq == 0 {
                new_stream = true;
            } else if raw.t_ns <= last_ns && self.resyncs(raw) {
                // More than `max_bridged` samples in a row are consistent among themselves
                // but behind the last accepted one: that one was the outlier (a corrupted
                // timestamp far in the future) or the source restarted with a new seq. Follow
                // the stream rather than reject it forever.
                new_stream = true;
            } else if raw.t_ns <= last_ns {
                return Err((
                    Reject::TimeBackwards,
                    format!("t_ns = {} does not advance past {last_ns}", raw.t_ns),
                ));
            } else if t <= last_t {
                return Err((
                    Reject::TimeBackwards,
                    format!(
                        "t_ns = {} and {last_ns} are the same time in f64 seconds",
                        raw.t_ns
                    ),
                ));
            }
        }
        let (gyro_limit, accel_limit) = match kind {
            SampleKind::Rate => (l.gyro_rad_s, l.accel_mps2),
            SampleKind::Increment => (l.gyro_rad_s * dt, l.accel_mps2 * dt),
        };
        for (field, values, limit) in [
            ("gyro", &raw.gyro, gyro_limit),
            ("accel", &raw.accel, accel_limit),
        ] {
            if let Some((i, v)) = values.iter().enumerate().find(|(_, v)| v.abs() > limit) {
                return Err((
                    Reject::OutOfRange,
                    format!(
                        "{field}[{i}] = {v} beyond ±{limit} ({})",
                        kind_unit(kind, field)
                    ),
                ));
            }
        }
        let sample = ImuSample {
            t,
            dt,
            kind,
            gyro: raw.gyro.into(),
            accel: raw.accel.into(),
        };
        // The mechanisation's own checks, so that nothing accepted can fail there.
        sample.validate().map_err(|e| match e {
            SampleError::BadInterval(_) => (Reject::BadInterval, e.to_string()),
            SampleError::TimeNotIncreasing { .. } => (Reject::TimeBackwards, e.to_string()),
            SampleError::NonFinite(_) => (Reject::NonFinite, e.to_string()),
        })?;
        Ok((sample, new_stream))
    }

    /// Whether `raw` continues a run of more than `max_bridged` consistent samples rejected as
    /// going back in time.
    fn resyncs(&self, raw: &WireImu) -> bool {
        matches!(
            self.backwards_run,
            Some((n, seq, t_ns)) if n > self.limits.max_bridged
                && raw.seq == seq.wrapping_add(1)
                && raw.t_ns > t_ns
        )
    }

    fn reject(&mut self, seq: u64, reason: Reject, detail: &str) {
        self.counters.rejected[reason.index()] += 1;
        self.rejected_since += 1;
        match &mut self.bursts[reason.index()] {
            Some(burst) => burst.count += 1,
            slot @ None => {
                warn!(
                    seq,
                    reason = reason.as_str(),
                    "rejected IMU sample: {detail} (further {} rejections are counted, \
                     not logged, until a sample is accepted)",
                    reason.as_str()
                );
                *slot = Some(Burst {
                    first_seq: seq,
                    count: 1,
                });
            }
        }
    }

    /// Logs the size of every burst of rejections still open; `until` says where it ended.
    pub fn end_bursts(&mut self, until: &str) {
        for (reason, slot) in Reject::ALL.iter().zip(self.bursts.iter_mut()) {
            if let Some(burst) = slot.take() {
                if burst.count > 1 {
                    warn!(
                        reason = reason.as_str(),
                        "{} IMU samples rejected in a burst from seq {} {until}",
                        burst.count,
                        burst.first_seq,
                    );
                }
            }
        }
    }

    /// Counts gaps and decides on a restart for an accepted sample.
    fn accept(&mut self, raw: &WireImu, t: f64, new_stream: bool) -> Option<RestartCause> {
        self.end_bursts(&format!("to before seq {}", raw.seq));
        let mut restart = None;
        if new_stream {
            info!(
                seq = raw.seq,
                t_ns = raw.t_ns,
                "the IMU stream started over (seq 0 or a consistent run of samples before the \
                 last accepted time): restarting the alignment"
            );
            restart = Some(RestartCause::NewStream);
        } else if let Some((last_ns, _)) = self.last_accepted {
            let steps = ((raw.t_ns - last_ns) as f64 / self.limits.interval_ns as f64).round();
            let hole = (steps as u64).saturating_sub(1);
            let missing = self
                .seq_missing
                .max(hole.saturating_sub(self.rejected_since));
            if missing > 0 {
                self.counters.gaps += 1;
                self.counters.missing_samples =
                    self.counters.missing_samples.saturating_add(missing);
            }
            if hole > self.limits.max_bridged && !self.fresh {
                warn!(
                    seq = raw.seq,
                    missing = hole,
                    "{hole} sample intervals without data (bridging limit {}): restarting the alignment",
                    self.limits.max_bridged
                );
                restart = Some(RestartCause::Gap { missing: hole });
            } else if missing > 0 {
                info!(seq = raw.seq, missing, "bridged a gap in the IMU stream");
            }
        }
        self.fresh = false;
        self.seq_missing = 0;
        self.rejected_since = 0;
        self.last_accepted = Some((raw.t_ns, t));
        self.counters.accepted += 1;
        restart
    }
}

fn kind_unit(kind: SampleKind, field: &str) -> &'static str {
    match (kind, field) {
        (SampleKind::Rate, "gyro") => "rad/s",
        (SampleKind::Rate, _) => "m/s²",
        (SampleKind::Increment, "gyro") => "rad",
        (SampleKind::Increment, _) => "m/s",
    }
}

/// Settings of the ingest stage.
#[derive(Debug, Clone)]
pub struct Settings {
    /// Service prefix P.
    pub prefix: String,
    /// Validation limits.
    pub limits: Limits,
    /// Interval between two counter snapshots (one `P/status` each).
    pub status_interval: Duration,
    /// How to wait for `P/imu`: sleep until notified, or spin (`--busy-poll`: one core at
    /// 100 %, the loop still checks signals, restart requests and the status timer).
    pub wait: WaitMode,
}

/// How often `P/control` is polled for restart requests.
const CONTROL_PERIOD: Duration = Duration::from_millis(50);

/// The ingest stage: runs until SIGINT/SIGTERM (then drains what iceoryx2 still holds and
/// returns `Ok`) or until the next stage is gone. Everything accepted goes to `out`: the first
/// queue, or the method stages and the publish step on this thread.
pub fn serve(settings: &Settings, mut out: impl Inlet) -> anyhow::Result<()> {
    // Default signal handling: SIGINT/SIGTERM end the subscriber's wait with `Interrupted`.
    let node = create_node("alignd")?;
    wait_for_answers(&node, &settings.prefix)?;
    let mut imu = ImuSubscriber::open_with_node(&node, &settings.prefix, settings.wait)?;
    let control = ControlListener::open_with_node(&node, &settings.prefix)?;
    info!(
        imu = imu.service_name(),
        control = control.service_name(),
        busy_poll = settings.wait == WaitMode::BusyPoll,
        "alignd ready"
    );
    let mut ingest = Ingest::new(settings.limits);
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
            Ok(Some(raw)) => forward(&mut ingest, &raw, &mut out)?,
            Ok(None) => {}
            Err(e) if e.is_interrupted() => {
                info!("SIGINT/SIGTERM: draining and shutting down");
                while let Some(raw) = imu.try_recv()? {
                    forward(&mut ingest, &raw, &mut out)?;
                }
                ingest.end_bursts("to the end");
                out.send(Msg::Status(ingest.counters()))?;
                return Ok(());
            }
            Err(e) => return Err(e.into()),
        }
    }
}

/// How long the ingest stage waits for the publish stage's `P/attitude` publisher.
const PUBLISHER_WAIT: Duration = Duration::from_secs(10);

/// Waits until `P/attitude` has a publisher (the publish stage: already open on this thread by
/// default, started at the same time on its own with `--parallel-axes`) before subscribing to
/// `P/imu`: a source such as `sensor-replay` starts sending once `P/imu` has a subscriber and
/// then paces itself by the answers, so alignd must be able to answer by then. Gives up (with a warning) after [`PUBLISHER_WAIT`]; the publish stage reports its own
/// error.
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

fn forward(ingest: &mut Ingest, raw: &WireImu, out: &mut impl Inlet) -> anyhow::Result<()> {
    if let Verdict::Accept { sample, restart } = ingest.check(raw) {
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

    fn ingest() -> Ingest {
        Ingest::new(Limits::new(&ValidationConfig::default()))
    }

    /// A still increment sample: gravity on z.
    fn sample(seq: u64, k: u64) -> WireImu {
        WireImu::new(
            WireKind::Increment,
            seq,
            (k + 1) * DT,
            DT,
            [1e-7, -2e-7, 3e-7],
            [1e-4, 2e-4, 9.8 * 0.005],
        )
    }

    fn accept(i: &mut Ingest, raw: &WireImu) -> Option<RestartCause> {
        match i.check(raw) {
            Verdict::Accept { sample, restart } => {
                assert_eq!(sample.t, raw.t_ns as f64 / 1e9);
                assert_eq!(sample.dt, raw.dt_ns as f64 / 1e9);
                restart
            }
            other => panic!("sample {raw:?} not accepted: {other:?}"),
        }
    }

    fn assert_balanced(i: &Ingest) {
        let c = i.counters();
        assert_eq!(c.received, c.accepted + c.rejected_total(), "{c:?}");
    }

    #[test]
    fn a_clean_stream_is_accepted_without_gaps() {
        let mut i = ingest();
        for k in 0..1000 {
            assert_eq!(accept(&mut i, &sample(k, k)), None);
        }
        let c = i.counters();
        assert_eq!(
            (c.received, c.accepted, c.rejected_total()),
            (1000, 1000, 0)
        );
        assert_eq!((c.gaps, c.missing_samples), (0, 0));
    }

    #[test]
    fn each_reason_is_counted_and_nothing_reaches_the_alignment() {
        let mut i = ingest();
        accept(&mut i, &sample(0, 0));
        let mut cases: Vec<(WireImu, Reject)> = Vec::new();
        let mut s = sample(1, 1);
        s.layout_version = 2;
        cases.push((s, Reject::BadLayout));
        s = sample(2, 2);
        s.kind = 7;
        cases.push((s, Reject::BadLayout));
        s = sample(3, 3);
        s.gyro[1] = f64::NAN;
        cases.push((s, Reject::NonFinite));
        s = sample(4, 4);
        s.accel[2] = f64::NEG_INFINITY;
        cases.push((s, Reject::NonFinite));
        s = sample(5, 5);
        s.dt_ns = 6_000_000;
        cases.push((s, Reject::BadInterval));
        s = sample(6, 6);
        s.dt_ns = 0;
        cases.push((s, Reject::BadInterval));
        cases.push((sample(7, 0), Reject::TimeBackwards)); // repeated time
        cases.push((sample(8, 0).with_t(1), Reject::TimeBackwards)); // backwards
        s = sample(9, 9);
        s.gyro[0] = 401f64.to_radians() * 0.005; // increment beyond 400 °/s × dt
        cases.push((s, Reject::OutOfRange));
        s = sample(10, 10);
        s.kind = WireKind::Rate.into();
        s.accel = [0.0, 0.0, 201.0];
        cases.push((s, Reject::OutOfRange));
        for (raw, reason) in &cases {
            assert_eq!(i.check(raw), Verdict::Reject(*reason), "{raw:?}");
        }
        let c = i.counters();
        assert_eq!(c.rejected(Reject::BadLayout), 2);
        assert_eq!(c.rejected(Reject::NonFinite), 2);
        assert_eq!(c.rejected(Reject::BadInterval), 2);
        assert_eq!(c.rejected(Reject::TimeBackwards), 2);
        assert_eq!(c.rejected(Reject::OutOfRange), 2);
        assert_eq!(c.accepted, 1);
        assert_balanced(&i);

        // In range: 399 °/s rate and increments, 199 m/s².
        let mut s = sample(11, 11);
        s.kind = WireKind::Rate.into();
        s.gyro = [399f64.to_radians(), 0.0, -399f64.to_radians()];
        s.accel = [199.0, -199.0, 9.8];
        // The rejected samples 1..=10 were received, so they are not missing; their hole of
        // 10 intervals is within the bridging limit of 20.
        assert_eq!(accept(&mut i, &s), None);
        assert_eq!(i.counters().gaps, 0);
        assert_balanced(&i);
    }

    #[test]
    fn sequence_and_time_gaps_are_bridged_up_to_the_limit() {
        let mut i = ingest();
        accept(&mut i, &sample(0, 0));
        // 3 samples lost in transport: seq and time both jump.
        assert_eq!(accept(&mut i, &sample(4, 4)), None);
        // The sensor skipped 2 samples but kept seq contiguous: only time tells.
        assert_eq!(accept(&mut i, &sample(5, 7)), None);
        let c = i.counters();
        assert_eq!((c.gaps, c.missing_samples), (2, 5));
        // 20 missing is still bridged, 21 restarts with a fault.
        assert_eq!(accept(&mut i, &sample(26, 28)), None);
        assert_eq!(
            accept(&mut i, &sample(48, 50)),
            Some(RestartCause::Gap { missing: 21 })
        );
        let c = i.counters();
        assert_eq!((c.gaps, c.missing_samples), (4, 46));
        assert!(RestartCause::Gap { missing: 21 }.is_fault());
        assert_balanced(&i);
    }

    #[test]
    fn after_a_restart_request_a_gap_does_not_restart_again() {
        let mut i = ingest();
        accept(&mut i, &sample(0, 0));
        i.restart_requested();
        assert_eq!(accept(&mut i, &sample(100, 100)), None);
        assert_eq!(i.counters().missing_samples, 99);
        assert!(!RestartCause::Requested.is_fault());
    }

    #[test]
    fn a_source_that_starts_over_restarts_the_alignment() {
        let mut i = ingest();
        for k in 0..10 {
            accept(&mut i, &sample(k, k));
        }
        assert_eq!(accept(&mut i, &sample(0, 0)), Some(RestartCause::NewStream));
        assert_eq!(accept(&mut i, &sample(1, 1)), None);
        // A repeated seq 0 at the same time is a repeat, not a new stream.
        assert_eq!(
            i.check(&sample(0, 1)),
            Verdict::Reject(Reject::TimeBackwards)
        );
        assert_balanced(&i);
        assert_eq!(i.counters().missing_samples, 0);
    }

    #[test]
    fn a_timestamp_far_in_the_future_does_not_block_the_stream_for_ever() {
        let mut i = ingest();
        for k in 0..10 {
            accept(&mut i, &sample(k, k));
        }
        // One corrupted timestamp an hour ahead: accepted (a long gap, restart) ...
        let future = sample(10, 10).with_t(3_600_000_000_000);
        assert!(matches!(
            accept(&mut i, &future),
            Some(RestartCause::Gap { .. })
        ));
        // ... then the real stream is behind it: rejected while it could be a burst of
        // repeats, followed once more than 20 consistent samples say otherwise.
        for k in 11..32 {
            assert_eq!(
                i.check(&sample(k, k)),
                Verdict::Reject(Reject::TimeBackwards),
                "{k}"
            );
        }
        assert_eq!(
            accept(&mut i, &sample(32, 32)),
            Some(RestartCause::NewStream)
        );
        assert_eq!(accept(&mut i, &sample(33, 33)), None);
        assert_eq!(i.counters().rejected(Reject::TimeBackwards), 21);
        assert_balanced(&i);
        // An isolated backwards sample is still only rejected.
        assert_eq!(
            i.check(&sample(34, 30)),
            Verdict::Reject(Reject::TimeBackwards)
        );
        assert_eq!(accept(&mut i, &sample(35, 35)), None);
    }

    #[test]
    fn a_corrupted_seq_does_not_overflow_the_counters() {
        let mut i = ingest();
        accept(&mut i, &sample(0, 0));
        accept(&mut i, &sample(u64::MAX, 1));
        accept(&mut i, &sample(u64::MAX - 1, 2).with_t(3 * DT));
        accept(&mut i, &sample(u64::MAX, 3).with_t(4 * DT));
        let c = i.counters();
        assert_eq!(c.accepted, 4);
        assert_eq!(c.missing_samples, u64::MAX - 1);
        assert_balanced(&i);
    }

    trait WithT {
        fn with_t(self, t_ns: u64) -> Self;
    }

    impl WithT for WireImu {
        fn with_t(mut self, t_ns: u64) -> Self {
            self.t_ns = t_ns;
            self
        }
    }
}
