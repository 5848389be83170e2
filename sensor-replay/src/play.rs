//! `sensor-replay play`: publish samples on `P/imu`, paced by their timestamps.
//!
//! * **Subscriber wait.** Nothing is sent before `P/imu` has at least `min_subscribers`
//!   subscribers (bounded by `wait_subscriber`), so nothing goes into the void.
//! * **Pacing.** Sample k is due at `start + (t_k − t_0) / speed`: an absolute schedule that does
//!   not drift, however late one sample is. The thread sleeps until [`SPIN_BEFORE`] before the
//!   deadline, then spins. The lateness of each send (pacing jitter) goes into a histogram.
//! * **Flow control.** The `P/imu` subscriber buffer holds 4096 samples with safe overflow, so an
//!   unpaced burst (`--speed max`, 24 000 samples in well under a second) would overwrite
//!   samples alignd has not taken yet. sensor-replay therefore subscribes to `P/attitude` and
//!   keeps the samples in flight (sent, not yet answered by alignd) below `max_in_flight`
//!   (default 2048, half the buffer). alignd answers every accepted sample in order, so the
//!   latest answer's `imu_seq` marks everything up to it as processed (rejected samples
//!   included). With no alignd publishing `P/attitude` (e.g. only `sensor-replay record`
//!   listens), `--speed max` falls back to pausing [`FALLBACK_PAUSE`] every
//!   [`FALLBACK_BATCH`] samples (at most 100 000 samples/s).

use std::thread;
use std::time::{Duration, Instant};

use anyhow::{bail, Context};
use hdrhistogram::Histogram;
use iceoryx2::node::NodeWaitFailure;
use iceoryx2::prelude::*;
use sins_align_client::services::{open_or_create_attitude, open_or_create_imu, DataService};
use sins_align_client::{create_node, AttitudeSample, AttitudeSubscriber, ImuPublisher, WaitMode};
use tracing::{info, warn};

use crate::source::WireImu;

/// Spin instead of sleeping for the last part of each wait (sleep overshoots by ~50–100 µs).
const SPIN_BEFORE: Duration = Duration::from_micros(300);
/// No-alignd fallback at `--speed max`: a pause of this length...
const FALLBACK_PAUSE: Duration = Duration::from_millis(10);
/// ...every this many samples.
const FALLBACK_BATCH: u64 = 1000;
/// Check for SIGINT/SIGTERM every this many samples.
const SIGNAL_CHECK_EVERY: usize = 64;

/// Replay speed: a factor on real time, or as fast as flow control allows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Speed {
    /// 1 = real time, 10 = ten times faster, 0.5 = half speed.
    Factor(f64),
    /// No pacing.
    Max,
}

impl std::str::FromStr for Speed {
    type Err = String;

    fn from_str(text: &str) -> Result<Speed, String> {
        if text == "max" {
            return Ok(Speed::Max);
        }
        match text.parse::<f64>() {
            Ok(f) if f > 0.0 && f.is_finite() => Ok(Speed::Factor(f)),
            _ => Err(format!("{text:?} is not a positive speed factor or `max`")),
        }
    }
}

impl std::fmt::Display for Speed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Speed::Factor(x) => write!(f, "{x}x"),
            Speed::Max => f.write_str("max"),
        }
    }
}

/// How to play.
#[derive(Debug, Clone)]
pub struct Options {
    /// Service prefix P.
    pub prefix: String,
    /// Pacing.
    pub speed: Speed,
    /// Longest wait for `min_subscribers` subscribers on `P/imu`.
    pub wait_subscriber: Duration,
    /// Subscribers to wait for.
    pub min_subscribers: usize,
    /// Most samples in flight (sent, not yet answered by alignd).
    pub max_in_flight: u64,
    /// Fail when alignd answers nothing for this long while the window is full; at the end,
    /// stop waiting for the last answers after this long without one.
    pub answer_timeout: Duration,
}

/// What a replay did.
#[derive(Debug, Clone)]
pub struct Summary {
    /// Samples published.
    pub sent: u64,
    /// From the first send to the last.
    pub duration: Duration,
    /// Samples answered by alignd on `P/attitude`.
    pub answered: u64,
    /// Whether an alignd published `P/attitude` at the end.
    pub alignd: bool,
    /// Sending lateness against the schedule, ns (empty at `--speed max`).
    pub jitter: Histogram<u64>,
    /// Ended early by SIGINT/SIGTERM.
    pub interrupted: bool,
    /// The speed played at.
    pub speed: Speed,
}

impl Summary {
    /// An alignd was there, samples were sent and it answered none: it rejected them all.
    pub fn all_rejected(&self) -> bool {
        self.alignd && self.sent > 0 && self.answered == 0 && !self.interrupted
    }

    /// The one line printed at the end.
    pub fn line(&self) -> String {
        let secs = self.duration.as_secs_f64();
        let rate = if secs > 0.0 {
            self.sent as f64 / secs
        } else {
            0.0
        };
        let jitter = if self.jitter.is_empty() {
            "n/a".to_owned()
        } else {
            let us = |q: f64| self.jitter.value_at_quantile(q) as f64 / 1e3;
            format!(
                "p50 {:.1} us p99 {:.1} us max {:.1} us",
                us(0.5),
                us(0.99),
                self.jitter.max() as f64 / 1e3
            )
        };
        format!(
            "sensor-replay: sent {} samples in {secs:.3} s ({rate:.1} samples/s, speed {}), \
             pacing jitter {jitter}, answered {} of {} by alignd{}",
            self.sent,
            self.speed,
            self.answered,
            self.sent,
            if self.interrupted {
                " (interrupted)"
            } else {
                ""
            }
        )
    }
}

/// How a wait for an answer ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Waited {
    Answer,
    Timeout,
    Interrupted,
}

/// Tracks which sent samples alignd has answered.
struct Answers {
    subscriber: AttitudeSubscriber,
    attitude: DataService<AttitudeSample>,
    /// Samples before this index are processed (answered or skipped by alignd).
    processed: usize,
    answered: u64,
}

impl Answers {
    /// Moves `processed` past the answered sample, if it is one of `sent`.
    fn note(&mut self, answer: &AttitudeSample, sent: &[WireImu]) {
        if let Some(offset) = sent[self.processed..]
            .iter()
            .position(|s| s.seq == answer.imu_seq && s.t_ns == answer.imu_t_ns)
        {
            self.processed += offset + 1;
            self.answered += 1;
        }
    }

    /// Takes every answer that has arrived.
    fn drain(&mut self, sent: &[WireImu]) -> anyhow::Result<()> {
        while let Some(answer) = self.subscriber.try_recv()? {
            self.note(&answer, sent);
        }
        Ok(())
    }

    /// Waits up to `timeout` for one answer.
    fn wait(&mut self, sent: &[WireImu], timeout: Duration) -> anyhow::Result<Waited> {
        match self.subscriber.recv_timeout(timeout) {
            Ok(Some(answer)) => {
                self.note(&answer, sent);
                Ok(Waited::Answer)
            }
            Ok(None) => Ok(Waited::Timeout),
            Err(e) if e.is_interrupted() => Ok(Waited::Interrupted),
            Err(e) => Err(e.into()),
        }
    }

    /// Whether an alignd publishes `P/attitude`.
    fn alignd_present(&self) -> bool {
        self.attitude
            .samples
            .dynamic_config()
            .number_of_publishers()
            > 0
    }
}

/// Plays `samples` (sorted by time) and returns the summary. SIGINT/SIGTERM end it early
/// (not an error).
pub fn play(samples: &[WireImu], options: &Options) -> anyhow::Result<Summary> {
    let prefix = options.prefix.as_str();
    let node = create_node("sensor-replay")?;
    let imu = open_or_create_imu(&node, prefix)?;
    let publisher = ImuPublisher::open_with_node(&node, prefix)?;
    let mut answers = Answers {
        subscriber: AttitudeSubscriber::open_with_node(&node, prefix, WaitMode::Event)?,
        attitude: open_or_create_attitude(&node, prefix)?,
        processed: 0,
        answered: 0,
    };
    let mut summary = Summary {
        sent: 0,
        duration: Duration::ZERO,
        answered: 0,
        alignd: false,
        // 1 ns to 1 h, 3 significant digits.
        jitter: Histogram::new_with_bounds(1, 3_600_000_000_000, 3)?,
        interrupted: false,
        speed: options.speed,
    };
    if !wait_for_subscribers(&node, &imu, options)? {
        summary.interrupted = true;
        return Ok(summary);
    }
    let Some(first) = samples.first() else {
        return Ok(summary);
    };
    info!(
        service = publisher.service_name(),
        samples = samples.len(),
        speed = %options.speed,
        "replaying"
    );
    let start = Instant::now();
    let mut last_send = start;
    let mut stalled_since: Option<Instant> = None;
    'samples: for (k, sample) in samples.iter().enumerate() {
        if k % SIGNAL_CHECK_EVERY == 0 && terminated(&node, Duration::ZERO) {
            summary.interrupted = true;
            break;
        }
        // Flow control.
        answers.drain(&samples[..k])?;
        while (k - answers.processed) as u64 >= options.max_in_flight {
            if !answers.alignd_present() {
                if options.speed == Speed::Max && (k as u64).is_multiple_of(FALLBACK_BATCH) {
                    thread::sleep(FALLBACK_PAUSE);
                }
                break;
            }
            let since = *stalled_since.get_or_insert_with(Instant::now);
            match answers.wait(&samples[..k], Duration::from_millis(100))? {
                Waited::Answer => stalled_since = None,
                Waited::Interrupted => {
                    summary.interrupted = true;
                    break 'samples;
                }
                Waited::Timeout if since.elapsed() < options.answer_timeout => {}
                Waited::Timeout => {
                    bail!(
                        "alignd answered nothing on {prefix}/attitude for {:?} with {} samples \
                         in flight (sent {k}, processed {}): is it rejecting the samples? (see \
                         `align-client --service-prefix {prefix} status`)",
                        options.answer_timeout,
                        k - answers.processed,
                        answers.processed
                    );
                }
            }
        }
        stalled_since = None;
        // Pacing on the absolute schedule.
        if let Speed::Factor(speed) = options.speed {
            let offset_ns = sample.t_ns.saturating_sub(first.t_ns) as f64 / speed;
            let deadline = start + Duration::from_nanos(offset_ns as u64);
            wait_until(deadline);
            let late = Instant::now().saturating_duration_since(deadline);
            summary
                .jitter
                .saturating_record(late.as_nanos().max(1) as u64);
        }
        publisher
            .publish(*sample)
            .with_context(|| format!("publishing IMU sample seq {}", sample.seq))?;
        last_send = Instant::now();
        summary.sent += 1;
    }
    summary.duration = last_send.duration_since(start);
    finish_answers(&mut answers, &samples[..summary.sent as usize], options)?;
    summary.answered = answers.answered;
    summary.alignd = answers.alignd_present();
    Ok(summary)
}

/// Waits for the last answers, until none came for `answer_timeout`.
fn finish_answers(
    answers: &mut Answers,
    sent: &[WireImu],
    options: &Options,
) -> anyhow::Result<()> {
    answers.drain(sent)?;
    if !answers.alignd_present() {
        return Ok(());
    }
    let mut last_progress = Instant::now();
    while answers.processed < sent.len() && last_progress.elapsed() < options.answer_timeout {
        match answers.wait(sent, Duration::from_millis(100))? {
            Waited::Answer => last_progress = Instant::now(),
            Waited::Timeout => {}
            Waited::Interrupted => break,
        }
    }
    if answers.processed < sent.len() {
        warn!(
            "{} of {} samples not answered by alignd within {:?} (rejected samples get no answer)",
            sent.len() - answers.processed,
            sent.len(),
            options.answer_timeout
        );
    }
    Ok(())
}

/// `Ok(false)` if interrupted by SIGINT/SIGTERM.
fn wait_for_subscribers(
    node: &Node<ipc::Service>,
    imu: &DataService<WireImu>,
    options: &Options,
) -> anyhow::Result<bool> {
    let deadline = Instant::now() + options.wait_subscriber;
    loop {
        let subscribers = imu.samples.dynamic_config().number_of_subscribers();
        if subscribers >= options.min_subscribers {
            return Ok(true);
        }
        if Instant::now() >= deadline {
            bail!(
                "{} has {subscribers} subscriber(s) after {:?}, waiting for {}: start alignd \
                 (alignd run --service-prefix {}) first",
                imu.name,
                options.wait_subscriber,
                options.min_subscribers,
                options.prefix
            );
        }
        if terminated(node, Duration::from_millis(10)) {
            return Ok(false);
        }
    }
}

/// Sleeps on the node for `cycle`; `true` once SIGINT or SIGTERM arrived. iceoryx2 reports any
/// signal that cuts the sleep short as `Interrupt`, also SIGCONT after SIGSTOP: a zero-length
/// second wait asks its signal handler whether it was a termination request.
fn terminated(node: &Node<ipc::Service>, cycle: Duration) -> bool {
    match node.wait(cycle) {
        Ok(()) => false,
        Err(NodeWaitFailure::Interrupt) => matches!(
            node.wait(Duration::ZERO),
            Err(NodeWaitFailure::TerminationRequest)
        ),
        Err(_) => true,
    }
}

/// Sleeps until shortly before `deadline`, then spins.
fn wait_until(deadline: Instant) {
    let now = Instant::now();
    if let Some(sleep) = deadline
        .checked_duration_since(now)
        .and_then(|left| left.checked_sub(SPIN_BEFORE))
    {
        thread::sleep(sleep);
    }
    while Instant::now() < deadline {
        std::hint::spin_loop();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn speeds_parse() {
        assert_eq!("max".parse::<Speed>(), Ok(Speed::Max));
        assert_eq!("1".parse::<Speed>(), Ok(Speed::Factor(1.0)));
        assert_eq!("2.5".parse::<Speed>(), Ok(Speed::Factor(2.5)));
        for bad in ["0", "-1", "fast", "inf", "NaN"] {
            assert!(bad.parse::<Speed>().is_err(), "{bad}");
        }
    }

    #[test]
    fn the_schedule_is_absolute_and_does_not_drift() {
        // 100 deadlines 2 ms apart, with 1 ms of other work before each: on the absolute
        // schedule the run takes the last deadline (200 ms); sleeping 2 ms per sample would take
        // about 300 ms.
        let start = Instant::now();
        for k in 1..=100u32 {
            thread::sleep(Duration::from_millis(1));
            let deadline = start + Duration::from_millis(2) * k;
            wait_until(deadline);
            assert!(Instant::now() >= deadline);
        }
        let total = start.elapsed();
        assert!(total >= Duration::from_millis(200));
        assert!(total < Duration::from_millis(260), "{total:?}");
    }

    #[test]
    fn the_summary_line_reports_rate_and_jitter() {
        let mut jitter = Histogram::new_with_bounds(1, 3_600_000_000_000, 3).unwrap();
        for us in 1..=100 {
            jitter.record(us * 1000).unwrap();
        }
        let summary = Summary {
            sent: 200,
            duration: Duration::from_secs(1),
            answered: 200,
            alignd: true,
            jitter,
            interrupted: false,
            speed: Speed::Factor(1.0),
        };
        let line = summary.line();
        assert!(
            line.starts_with(
                "sensor-replay: sent 200 samples in 1.000 s (200.0 samples/s, speed 1x)"
            ),
            "{line}"
        );
        assert!(line.contains("p99 99.0 us"), "{line}");
        assert!(line.ends_with("answered 200 of 200 by alignd"), "{line}");
        assert!(!summary.all_rejected());
        let rejected = Summary {
            answered: 0,
            ..summary
        };
        assert!(rejected.all_rejected());
    }
}
