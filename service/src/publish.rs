//! Last stage of the pipeline: answer every sample on `P/attitude`, publish `P/status`, record.
//!
//! [`Answerer`] turns a solved sample into the `AttitudeSample` wire type (alignment state,
//! angles in deg, NaN before the first estimate) and [`Stats`] keeps the output counters and
//! the end-to-end latency histogram; both are free of IPC. [`Publish`] is the stage, with its
//! ports.
//!
//! The attitude fields are computed exactly like the offline attitude CSV
//! (`sins_align::io::AttitudeWriter`), so streamed and offline rows agree bit for bit on the
//! same estimate.

use std::path::{Path, PathBuf};

use anyhow::Context;
use hdrhistogram::Histogram;
use sins_align::io::recording::{
    AttitudeRecord, AttitudeRecordingWriter, RecordingHeader, Site, Stream,
};
use sins_align::io::AtomicFile;
use sins_align::lifecycle::{AlignedRule, Lifecycle};
use sins_align_client::{
    create_node, monotonic_ns, AlignState, AlignStatus, AttitudePublisher, AttitudeSample,
    StatusPublisher,
};
use tracing::{error, info, warn};

use crate::convert::{self, library_state, wire_state};
use crate::pipeline::{Load, Msg, Output, Sink, Solved};
use sins_align::input::{Counters, Reject, RestartCause};

/// Builds the attitude answers; the state comes from the library's [`Lifecycle`], as the
/// offline tool's rows do.
#[derive(Debug, Clone)]
pub struct Answerer {
    template: AttitudeSample,
    lifecycle: Lifecycle,
    elapsed_s: f64,
}

impl Answerer {
    /// Answers for `method` (at most 16 ASCII characters) under `policy`.
    pub fn new(method: &str, policy: AlignedRule) -> anyhow::Result<Answerer> {
        let mut template = AttitudeSample::default();
        template.set_method(method)?;
        Ok(Answerer {
            template,
            lifecycle: Lifecycle::new(policy),
            elapsed_s: 0.0,
        })
    }

    /// The alignment restarts: counts it, forgets `aligned`, and after a fault cause answers
    /// the next sample with state `fault`.
    pub fn restart(&mut self, cause: RestartCause) {
        self.lifecycle.restart(cause);
        self.template.restarts = self.lifecycle.restarts();
        self.elapsed_s = 0.0;
    }

    /// The answer to one sample (`seq` is stamped by the publisher).
    pub fn answer(&mut self, solved: &Solved) -> AttitudeSample {
        let mut a = AttitudeSample {
            imu_seq: solved.id.seq,
            imu_t_ns: solved.id.t_ns,
            imu_send_ns: solved.id.send_ns,
            elapsed_s: solved.elapsed_s,
            ..self.template
        };
        self.elapsed_s = solved.elapsed_s;
        if let Some(finding) = &solved.finding {
            warn!(
                imu_seq = solved.id.seq,
                "the IMU data do not fit a moored IMU; every answer is `fault` until the alignment restarts: {finding}"
            );
            self.lifecycle.implausible();
        }
        let state = self.lifecycle.answer(solved.estimate.as_ref());
        if let Some(e) = &solved.estimate {
            convert::set_attitude(&mut a, &e.angles());
        }
        a.state = wire_state(state).into();
        a
    }

    /// The state of the latest answer (or `fault`/`initialising` right after a restart).
    pub fn state(&self) -> AlignState {
        wire_state(self.lifecycle.state())
    }

    /// Restarts so far.
    pub fn restarts(&self) -> u32 {
        self.lifecycle.restarts()
    }
}

/// Output counters and end-to-end latency since start.
#[derive(Debug, Clone)]
pub struct Stats {
    /// Attitude samples published.
    pub published: u64,
    /// Attitude samples that could not be sent.
    pub dropped: u64,
    /// IMU `send_ns` → attitude published and its event-mode subscribers notified, ns.
    latency: Histogram<u64>,
}

/// Longest latency the histogram resolves, ns (1 h); longer ones count as this.
const MAX_LATENCY_NS: u64 = 3_600_000_000_000;

impl Stats {
    /// All zero.
    pub fn new() -> anyhow::Result<Stats> {
        Ok(Stats {
            published: 0,
            dropped: 0,
            // 3 significant digits from 1 ns to 1 h.
            latency: Histogram::new_with_bounds(1, MAX_LATENCY_NS, 3)?,
        })
    }

    /// Records one latency sample: `now_ns − send_ns`, both `CLOCK_MONOTONIC`; unstamped
    /// samples (`send_ns` 0) and clocks that disagree (negative latency) are skipped.
    pub fn record_latency(&mut self, send_ns: u64, now_ns: u64) {
        if send_ns == 0 {
            return;
        }
        if let Some(latency) = now_ns.checked_sub(send_ns) {
            self.latency.saturating_record(latency.max(1));
        }
    }

    /// The status message for these counters and this pipeline load.
    pub fn status(&self, ingest: &Counters, answerer: &Answerer, load: &Load) -> AlignStatus {
        let h = &self.latency;
        let quantile = |q: f64| {
            if h.is_empty() {
                0
            } else {
                h.value_at_quantile(q)
            }
        };
        AlignStatus {
            state: answerer.state().into(),
            received: ingest.received,
            accepted: ingest.accepted,
            rejected_total: ingest.rejected_total(),
            rejected_non_finite: ingest.rejected(Reject::NonFinite),
            rejected_out_of_range: ingest.rejected(Reject::OutOfRange),
            rejected_time_backwards: ingest.rejected(Reject::TimeBackwards),
            rejected_bad_interval: ingest.rejected(Reject::BadInterval),
            rejected_bad_layout: ingest.rejected(Reject::BadLayout),
            gaps: ingest.gaps,
            missing_samples: ingest.missing_samples,
            published: self.published,
            dropped: self.dropped,
            restarts: u64::from(answerer.restarts()),
            elapsed_s: answerer.elapsed_s,
            latency_p50_ns: quantile(0.5),
            latency_p90_ns: quantile(0.9),
            latency_p99_ns: quantile(0.99),
            latency_max_ns: if h.is_empty() { 0 } else { h.max() },
            latency_count: h.len(),
            queue: load.stages.map(|s| s.queue),
            queue_peak: load.stages.map(|s| s.queue_peak),
            batch: load.stages.map(|s| s.batch),
            batch_peak: load.stages.map(|s| s.batch_peak),
            ..AlignStatus::default()
        }
    }
}

/// The attitude recording record of a published sample.
pub fn attitude_record(seq: u64, a: &AttitudeSample, state: AlignState) -> AttitudeRecord {
    AttitudeRecord {
        seq,
        imu_seq: a.imu_seq,
        imu_t_ns: a.imu_t_ns,
        imu_send_ns: a.imu_send_ns,
        state: library_state(state),
        q_b_n: a.q_b_n,
        pitch_deg: a.pitch_deg,
        roll_deg: a.roll_deg,
        yaw_deg: a.yaw_deg,
        heading_deg: a.heading_deg,
        sigma_deg: a.sigma_deg,
        elapsed_s: a.elapsed_s,
        restarts: a.restarts,
        method: a.method_name().to_owned(),
    }
}

/// `error: cause: cause`, for log lines (the error types keep their causes in `source()`).
fn with_causes(e: &dyn std::error::Error) -> String {
    let mut text = e.to_string();
    let mut source = e.source();
    while let Some(cause) = source {
        text.push_str(": ");
        text.push_str(&cause.to_string());
        source = cause.source();
    }
    text
}

/// Settings of the publish stage.
#[derive(Debug, Clone)]
pub struct Settings {
    /// Service prefix P.
    pub prefix: String,
    /// Method name, for the answers.
    pub method: String,
    /// When the alignment counts as done, at the site.
    pub policy: AlignedRule,
    /// Attitude recording to write, if any.
    pub record: Option<PathBuf>,
    /// Site, for the recording header.
    pub site: Site,
    /// Nominal IMU rate, Hz, for the recording header.
    pub rate_hz: f64,
    /// When event-mode subscribers are woken.
    pub notify: Notify,
}

/// An open attitude recording.
struct Recorder {
    path: PathBuf,
    writer: AttitudeRecordingWriter<AtomicFile>,
}

impl Recorder {
    fn create(path: &Path, settings: &Settings) -> anyhow::Result<Recorder> {
        // Written beside `path` and renamed when alignd stops cleanly: a recording cut short by
        // a failure never replaces a complete one.
        let file = AtomicFile::create(path)?;
        let header = RecordingHeader::new(
            Stream::Attitude,
            settings.rate_hz,
            format!("alignd {} on {}/imu", settings.method, settings.prefix),
            settings.site.clone(),
        );
        let writer = AttitudeRecordingWriter::new(file, &header)
            .with_context(|| format!("writing attitude recording {}", path.display()))?;
        Ok(Recorder {
            path: path.to_owned(),
            writer,
        })
    }
}

/// The publish stage: answers each solved sample on `P/attitude`, publishes a `P/status` per
/// counter snapshot, records; [`finish`](Sink::finish) publishes a final status and closes the
/// recording. Opened on the thread that feeds it, the ingest thread (the ports are `!Send`).
/// Event-mode subscribers are woken as [`Notify`] says: after every answer by default, once per
/// batch with `--parallel-axes`.
pub struct Publish {
    attitude: AttitudePublisher,
    status: StatusPublisher,
    recorder: Option<Recorder>,
    answerer: Answerer,
    stats: Stats,
    counters: Counters,
    load: Load,
    send_failing: bool,
    notify: Notify,
    held: Held,
    /// The ports' node; dropped after them.
    _node: iceoryx2::node::Node<iceoryx2::prelude::ipc::Service>,
}

impl Publish {
    /// Opens the `P/attitude` and `P/status` publishers and the recording, if any. Fails with
    /// `ClientError::AlreadyServed` when another alignd publishes on them. Every status then
    /// carries this daemon's clock: `StatusPublisher::publish` stamps `publish_ns`, and
    /// `started_ns` with the time it opened here.
    pub fn open(settings: &Settings) -> anyhow::Result<Publish> {
        let node = create_node("alignd")?;
        let attitude = AttitudePublisher::open_with_node(&node, &settings.prefix)?;
        let status = StatusPublisher::open_with_node(&node, &settings.prefix)?;
        // A consumer that created P/attitude or P/status first, with iceoryx2's defaults, gave
        // them less (a 2-sample buffer, no history): they work, so say so and go on.
        for m in attitude
            .qos_mismatches()
            .iter()
            .chain(status.qos_mismatches())
        {
            warn!(
                service = m.service,
                setting = %m.setting,
                found = %m.found,
                wanted = %m.wanted,
                "{m}; opened it as it is"
            );
        }
        let recorder = match &settings.record {
            Some(path) => Some(Recorder::create(path, settings)?),
            None => None,
        };
        info!(
            attitude = attitude.service_name(),
            status = status.service_name(),
            recording = ?settings.record,
            "publishing"
        );
        Ok(Publish {
            attitude,
            status,
            recorder,
            answerer: Answerer::new(&settings.method, settings.policy)?,
            stats: Stats::new()?,
            counters: Counters::default(),
            load: Load::default(),
            send_failing: false,
            notify: settings.notify,
            held: Held::default(),
            _node: node,
        })
    }

    fn answer(&mut self, solved: &Solved) {
        let answer = self.answerer.answer(solved);
        let seq = self.stats.published;
        let sent = match self.attitude.send(answer) {
            Ok(_) => true,
            Err(e) => {
                if !self.send_failing {
                    error!(
                        "attitude sample for IMU seq {} dropped: {}",
                        solved.id.seq,
                        with_causes(&e)
                    );
                }
                false
            }
        };
        self.send_failing = !sent;
        if !sent {
            self.stats.dropped += 1;
            return;
        }
        self.stats.published += 1;
        match self.notify {
            Notify::EachAnswer => {
                self.wake_subscribers();
                self.stats
                    .record_latency(answer.imu_send_ns, monotonic_ns());
            }
            Notify::PerBatch => {
                if self.held.hold(answer.imu_send_ns, monotonic_ns()) {
                    self.release();
                }
            }
        }
        if let Some(r) = &mut self.recorder {
            if let Err(e) = r
                .writer
                .write(&attitude_record(seq, &answer, self.answerer.state()))
            {
                error!(
                    "attitude recording {} stopped: {}; nothing is written at {0}",
                    r.path.display(),
                    with_causes(&e)
                );
                self.recorder = None;
            }
        }
    }

    /// Notifies `P/attitude`'s event-mode subscribers. A failed notification is logged: the
    /// samples were sent (and numbered), and those subscribers see them at their next wake-up.
    fn wake_subscribers(&self) {
        if let Err(e) = self.attitude.notify() {
            warn!("{}", with_causes(&e));
        }
    }

    /// Notifies for the held answers and records their latencies at this moment, the one at
    /// which event-mode subscribers see them.
    fn release(&mut self) {
        if self.held.send_ns.is_empty() {
            return;
        }
        self.wake_subscribers();
        let now = monotonic_ns();
        for send_ns in self.held.send_ns.drain(..) {
            self.stats.record_latency(send_ns, now);
        }
    }
}

/// When `P/attitude`'s event-mode subscribers are woken. Busy-polling subscribers see every
/// answer as it is sent either way, and the answers are the same.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Notify {
    /// After every answer (the default pipeline): the lowest latency for each sample.
    EachAnswer,
    /// Once per batch (`--parallel-axes`): at the end of each batch ([`Sink::flush`]: a full
    /// batch, or the end of the ingest stage's wake-up), before a status or a restart, and when
    /// an answer is sent once the oldest answer held has waited [`HOLD_AT_MOST_NS`]. A paced
    /// stream's batch is its one sample, notified when the ingest stage has found nothing more
    /// waiting; a backlog pays one notification (a system call, and a wake-up of each
    /// subscriber) per batch instead of per sample. Samples the ingest stage rejects produce no
    /// answer, so within a wake-up's run of rejected samples the answers before it wait for the
    /// next answer or the wake-up's end (at most the 50 ms between its restart checks).
    PerBatch,
}

/// How long the oldest held answer waits under [`Notify::PerBatch`] before the next answer
/// sent releases them all, ns: short against the 5 ms of one sample at 200 Hz, long against
/// the µs a sample of a backlog takes.
pub const HOLD_AT_MOST_NS: u64 = 100_000;

/// Answers sent and not yet notified ([`Notify::PerBatch`]).
#[derive(Debug, Default)]
struct Held {
    /// The IMU `send_ns` of each, for the latency histogram when they are notified.
    send_ns: Vec<u64>,
    /// When the first of them was sent, `CLOCK_MONOTONIC` ns.
    since_ns: u64,
}

impl Held {
    /// Holds one answer sent at `now_ns`; true when the held answers are due for their
    /// notification.
    fn hold(&mut self, send_ns: u64, now_ns: u64) -> bool {
        if self.send_ns.is_empty() {
            self.since_ns = now_ns;
        }
        self.send_ns.push(send_ns);
        now_ns.saturating_sub(self.since_ns) >= HOLD_AT_MOST_NS
    }
}

impl Sink for Publish {
    fn put(&mut self, msg: Output) -> anyhow::Result<()> {
        match msg {
            Msg::Sample(solved) => self.answer(&solved),
            Msg::Restart(cause) => {
                self.release();
                self.answerer.restart(cause);
                info!(
                    ?cause,
                    restarts = self.answerer.restarts(),
                    "alignment restarted"
                );
            }
            Msg::Status(c) => {
                // Every answer it counts as published is notified, its latency recorded.
                self.release();
                self.counters = c;
                let status = self
                    .stats
                    .status(&self.counters, &self.answerer, &self.load);
                if let Err(e) = self.status.publish(status) {
                    warn!("status not published: {}", with_causes(&e));
                }
            }
        }
        Ok(())
    }

    fn load(&mut self, load: &Load) {
        self.load = *load;
    }

    fn flush(&mut self) -> anyhow::Result<()> {
        self.release();
        Ok(())
    }

    fn finish(mut self) -> anyhow::Result<()> {
        self.release();
        let last = self
            .stats
            .status(&self.counters, &self.answerer, &self.load);
        self.status
            .publish(last)
            .context("publishing the final status")?;
        info!(
            received = last.received,
            accepted = last.accepted,
            rejected = last.rejected_total,
            published = last.published,
            dropped = last.dropped,
            latency_p50_us = last.latency_p50_ns as f64 / 1e3,
            latency_p99_us = last.latency_p99_ns as f64 / 1e3,
            "stopped"
        );
        if let Some(r) = self.recorder {
            let records = r.writer.records();
            r.writer
                .finish()
                .with_context(|| format!("closing attitude recording {}", r.path.display()))?
                .commit()?;
            info!("wrote {records} attitude records to {}", r.path.display());
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pipeline::SampleId;
    use nalgebra::{Matrix3, Vector3};
    use sins_align::attitude::euler_to_dcm;
    use sins_align::lifecycle::AlignedPolicy;
    use sins_align::{AlignmentConfig, Estimate};

    /// Held answers are due for their notification once the first of them has waited
    /// [`HOLD_AT_MOST_NS`], however many came since; the next one held starts a new wait.
    #[test]
    fn held_answers_are_due_after_the_longest_wait() {
        let mut held = Held::default();
        let t0 = 1_000_000_000;
        assert!(!held.hold(1, t0));
        assert!(!held.hold(2, t0 + HOLD_AT_MOST_NS - 1));
        assert!(held.hold(3, t0 + HOLD_AT_MOST_NS));
        assert_eq!(held.send_ns, [1, 2, 3]);
        held.send_ns.clear();
        // A first answer long after the last release waits again from its own time.
        assert!(!held.hold(4, t0 + 10 * HOLD_AT_MOST_NS));
        assert!(held.hold(5, t0 + 11 * HOLD_AT_MOST_NS));
    }

    /// `policy` at 34° N with the default sensor and method.
    fn rule(policy: AlignedPolicy) -> AlignedRule {
        let mut config = AlignmentConfig::at(34.0, 0.0);
        config.aligned = policy;
        config.aligned_rule().unwrap()
    }

    fn solved(seq: u64, t: f64, estimate: Option<Estimate>) -> Solved {
        Solved {
            id: SampleId {
                seq,
                t_ns: seq * 5_000_000,
                send_ns: 42,
            },
            elapsed_s: t,
            estimate,
            finding: None,
        }
    }

    fn estimate(t: f64, yaw_sigma_deg: f64) -> Estimate {
        let c = euler_to_dcm(&Vector3::new(1.0, -2.0, 30.0).map(f64::to_radians));
        Estimate {
            t,
            sample_t: t,
            c_b_to_n: c,
            c_b_to_n0: Matrix3::identity(),
            sigma: Vector3::new(0.01, 0.02, yaw_sigma_deg).map(f64::to_radians),
        }
    }

    #[test]
    fn answers_echo_the_imu_sample_and_are_nan_before_the_first_estimate() {
        let mut a = Answerer::new("pkf", rule(AlignedPolicy::default())).unwrap();
        let first = a.answer(&solved(7, 0.005, None));
        assert_eq!(
            (first.imu_seq, first.imu_t_ns, first.imu_send_ns),
            (7, 35_000_000, 42)
        );
        assert_eq!(first.state(), Ok(AlignState::Initialising));
        assert!(first.yaw_deg.is_nan() && first.q_b_n.iter().all(|q| q.is_nan()));
        assert_eq!(first.method_name(), "pkf");

        let coarse = a.answer(&solved(8, 10.0, Some(estimate(10.0, 1.0))));
        assert_eq!(coarse.state(), Ok(AlignState::Coarse));
        assert!((coarse.yaw_deg - 30.0).abs() < 1e-9, "{}", coarse.yaw_deg);
        assert!((coarse.heading_deg - 330.0).abs() < 1e-9);
        assert!((coarse.sigma_deg[2] - 1.0).abs() < 1e-12);
        let norm: f64 = coarse.q_b_n.iter().map(|q| q * q).sum();
        assert!((norm - 1.0).abs() < 1e-12);
    }

    #[test]
    fn aligned_after_the_time_or_the_yaw_sigma_and_reset_by_a_restart() {
        let policy = AlignedPolicy {
            after_s: 300.0,
            yaw_sigma_deg: 0.5,
            ..AlignedPolicy::default()
        };
        let mut a = Answerer::new("pkf", rule(policy)).unwrap();
        assert_eq!(
            a.answer(&solved(0, 10.0, Some(estimate(10.0, 1.0))))
                .state(),
            Ok(AlignState::Coarse)
        );
        assert_eq!(
            a.answer(&solved(1, 20.0, Some(estimate(20.0, 0.4))))
                .state(),
            Ok(AlignState::Aligned)
        );
        // Sticky once aligned.
        assert_eq!(
            a.answer(&solved(2, 21.0, Some(estimate(21.0, 0.9))))
                .state(),
            Ok(AlignState::Aligned)
        );
        a.restart(RestartCause::Requested);
        assert_eq!(a.state(), AlignState::Initialising);
        let next = a.answer(&solved(3, 22.0, Some(estimate(22.0, 0.9))));
        assert_eq!(next.state(), Ok(AlignState::Coarse));
        assert_eq!(next.restarts, 1);
        assert_eq!(
            a.answer(&solved(4, 301.0, Some(estimate(301.0, 0.9))))
                .state(),
            Ok(AlignState::Aligned)
        );
    }

    #[test]
    fn a_gap_restart_answers_fault_once_then_initialising() {
        let mut a = Answerer::new("trad", rule(AlignedPolicy::default())).unwrap();
        a.answer(&solved(0, 10.0, Some(estimate(10.0, 1.0))));
        a.restart(RestartCause::Gap { missing: 50 });
        assert_eq!(a.state(), AlignState::Fault);
        let fault = a.answer(&solved(51, 0.005, None));
        assert_eq!(fault.state(), Ok(AlignState::Fault));
        assert!(fault.pitch_deg.is_nan());
        assert_eq!(
            a.answer(&solved(52, 0.01, None)).state(),
            Ok(AlignState::Initialising)
        );
        assert_eq!(a.restarts(), 1);
    }

    #[test]
    fn status_carries_counters_and_latency_percentiles() {
        let mut stats = Stats::new().unwrap();
        for us in 1..=100u64 {
            stats.record_latency(1_000, 1_000 + us * 1_000);
        }
        stats.record_latency(0, 5_000); // unstamped
        stats.record_latency(9_000, 5_000); // clocks disagree
        stats.published = 100;
        let a = Answerer::new("pkf", rule(AlignedPolicy::default())).unwrap();
        let status = stats.status(&Counters::default(), &a, &Load::default());
        assert_eq!(status.latency_count, 100);
        assert_eq!(status.published, 100);
        let near = |got: u64, want: u64| got.abs_diff(want) <= want / 500;
        assert!(
            near(status.latency_p50_ns, 50_000),
            "{}",
            status.latency_p50_ns
        );
        assert!(
            near(status.latency_p99_ns, 99_000),
            "{}",
            status.latency_p99_ns
        );
        assert!(
            near(status.latency_max_ns, 100_000),
            "{}",
            status.latency_max_ns
        );
        let empty = Stats::new()
            .unwrap()
            .status(&Counters::default(), &a, &Load::default());
        assert_eq!((empty.latency_p50_ns, empty.latency_count), (0, 0));
    }

    #[test]
    fn recording_records_mirror_the_wire_sample() {
        let mut a = Answerer::new("pkf", rule(AlignedPolicy::default())).unwrap();
        let answer = a.answer(&solved(3, 10.0, Some(estimate(10.0, 1.0))));
        let record = attitude_record(17, &answer, a.state());
        assert_eq!(record.seq, 17);
        assert_eq!(record.imu_seq, 3);
        assert_eq!(record.state, sins_align::lifecycle::AlignState::Coarse);
        assert_eq!(record.yaw_deg.to_bits(), answer.yaw_deg.to_bits());
        assert_eq!(record.q_b_n, answer.q_b_n);
        assert_eq!(record.method, "pkf");
    }
}
