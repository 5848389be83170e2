//! The input policy: which IMU records reach the alignment, how gaps are bridged, when the
//! alignment restarts. One type, [`InputPolicy`], used by the offline tool and the daemon alike,
//! so a file aligned offline and the same file streamed through `alignd` are judged sample by
//! sample in the same way.
//!
//! Every record is either accepted (passed on exactly once) or rejected for one [`Reject`]
//! reason, so `received = accepted + rejected_total` at all times. The policy works on the
//! record as a sensor stream carries it ([`ImuRecord`]: `seq`, `t_ns` at the end of the
//! interval, `dt_ns`), in integer nanoseconds, so no rounding differs between the two paths.
//!
//! The expected sample interval comes from the configuration ([`InputConfig::rate_hz`]) or is
//! learned: from the first accepted record's interval, then as the mean interval of the first
//! accepted records (1024 intervals, so a host clock's stamping jitter, which the first interval
//! carries twice, is averaged away); a learned interval follows a stream that changes rate
//! (more than the bridging length of consecutive records that agree among themselves on another
//! interval restarts the alignment at the new rate). Gaps of up to [`InputConfig::max_gap_s`]
//! (the same time at any rate) are bridged; longer ones restart the alignment with one `fault`
//! answer. The policy is pure: what a log should say is queued as [`Notice`]s for the caller.

use crate::imu::{ImuSample, SampleError, SampleKind};
use crate::io::recording::ImuRecord;
use crate::ranges::{self, Range};

/// Why a record was rejected (one counter each).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Reject {
    /// A wire record of the wrong `layout_version` or with an unknown `kind` (streams only).
    BadLayout,
    /// A NaN or infinite gyro or accelerometer value.
    NonFinite,
    /// `dt_ns` outside the expected interval ± tolerance.
    BadInterval,
    /// `t_ns` does not advance past the previous accepted record (repeated or backwards).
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

    /// Lower-case name, as in the status counters and the offline summary.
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
    /// A restart was requested (`P/control`).
    Requested,
    /// A gap longer than the bridging limit before this record.
    Gap {
        /// Sample intervals without an accepted record.
        missing: u64,
    },
    /// The source started over: `seq` 0 at an earlier time, or a consistent run of records
    /// behind the last accepted one (that one was a far-future outlier).
    NewStream,
    /// The timestamps and the records disagree: a time hole that no missing `seq` and no
    /// rejected record explains, or a record of new data stamped at an earlier time. Either the
    /// clock stepped or samples vanished unannounced; the integration cannot be trusted across it.
    ClockFault {
        /// Sample intervals the time jumped by (0 for a step back).
        hole: u64,
    },
    /// The stream's sample interval changed (learned rate only).
    RateChanged {
        /// The new interval, ns.
        interval_ns: u64,
    },
    /// The mechanisation refused an accepted sample (a library contract the policy did not
    /// anticipate).
    Mechanisation(SampleError),
}

impl RestartCause {
    /// Whether the record after the restart is answered with state `fault` (once).
    pub fn is_fault(self) -> bool {
        matches!(
            self,
            RestartCause::Gap { .. }
                | RestartCause::ClockFault { .. }
                | RestartCause::Mechanisation(_)
        )
    }
}

/// Counters since the policy was made.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counters {
    /// Records judged.
    pub received: u64,
    /// Records passed on to the alignment.
    pub accepted: u64,
    /// Rejected records by reason, indexed like [`Reject::ALL`].
    rejected: [u64; 5],
    /// Gap events (one or more missing samples before an accepted record).
    pub gaps: u64,
    /// Missing samples, from sequence gaps or, where larger, timestamp gaps.
    pub missing_samples: u64,
    /// Restarts the policy decided (gaps, new streams, rate changes; not requested ones).
    pub restarts: u64,
}

impl Counters {
    /// Records rejected for `reason`.
    pub fn rejected(&self, reason: Reject) -> u64 {
        self.rejected[reason.index()]
    }

    /// Records rejected for any reason.
    pub fn rejected_total(&self) -> u64 {
        self.rejected.iter().sum()
    }

    /// Whether anything was rejected, bridged or restarted.
    pub fn eventful(&self) -> bool {
        self.rejected_total() > 0 || self.gaps > 0 || self.restarts > 0
    }

    /// What to check when a tenth or more of the records had an interval off the expected one:
    /// timestamps that jitter (stamped by a logging host rather than the sensor) or a rate
    /// that is not the one configured.
    pub fn interval_hint(&self) -> Option<&'static str> {
        (self.rejected(Reject::BadInterval) * 10 >= self.received && self.received > 0).then_some(
            "a tenth or more of the records had an interval off the expected one by more than \
             [input] interval_tolerance: if the timestamps jitter (stamped by the logging host) \
             while the sensor samples uniformly, raise it (up to 0.5); else check the rate",
        )
    }

    /// One line: `received N, accepted N, rejected N (reason N, ...), gaps N (N missing samples), restarts N`.
    pub fn summary(&self) -> String {
        let reasons: Vec<String> = Reject::ALL
            .iter()
            .filter(|r| self.rejected(**r) > 0)
            .map(|r| format!("{} {}", r.as_str(), self.rejected(*r)))
            .collect();
        let reasons = if reasons.is_empty() {
            String::new()
        } else {
            format!(" ({})", reasons.join(", "))
        };
        format!(
            "received {}, accepted {}, rejected {}{reasons}, gaps {} ({} missing samples), restarts {}",
            self.received,
            self.accepted,
            self.rejected_total(),
            self.gaps,
            self.missing_samples,
            self.restarts
        )
    }
}

/// What to do with a record.
#[derive(Debug, Clone, PartialEq)]
pub enum Verdict {
    /// Pass it on; if `restart` is set, the alignment restarts first and this record is the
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

/// Something a log should say (the policy itself writes nothing).
#[derive(Debug, Clone, PartialEq)]
pub enum Notice {
    /// The first record of a burst of rejections for one reason; the rest of the burst is
    /// counted, not noticed, until a record is accepted.
    Rejected {
        /// The record's `seq`.
        seq: u64,
        /// Why.
        reason: Reject,
        /// What was wrong, with the value.
        detail: String,
    },
    /// A burst of more than one rejection ended.
    BurstEnded {
        /// Why they were rejected.
        reason: Reject,
        /// How many.
        count: u64,
        /// `seq` of the first.
        first_seq: u64,
    },
    /// A gap within the bridging limit was bridged.
    Bridged {
        /// `seq` of the record after the gap.
        seq: u64,
        /// Missing samples.
        missing: u64,
    },
    /// The policy restarts the alignment before this record.
    Restart {
        /// The record's `seq`.
        seq: u64,
        /// Why.
        cause: RestartCause,
        /// Why, in words.
        detail: String,
    },
    /// The expected interval was learned from the stream.
    IntervalLearned {
        /// The interval, ns.
        interval_ns: u64,
    },
}

/// `[input]`: which IMU records are accepted, and how gaps are handled.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    serde::Serialize,
    serde::Deserialize,
    documented::DocumentedFields,
)]
#[serde(default, deny_unknown_fields)]
pub struct InputConfig {
    /// Gyro range, deg/s per axis; increments are checked against range × the record's dt.
    pub gyro_range_dps: f64,
    /// Accelerometer range, m/s² per axis; increments against range × dt.
    pub accel_range_mps2: f64,
    /// IMU sample rate, Hz (50-2000); unset: learned from the stream (the first record's interval,
    /// then the mean of the first 1024; logged).
    pub rate_hz: Option<f64>,
    /// Accepted deviation of a record's dt from the expected interval, as a fraction of it. The
    /// default 0.4 takes a host clock's stamping jitter of up to a fifth of the interval (±1 ms
    /// at 200 Hz: each interval off by up to 40 %), and still tells a missing sample (twice the
    /// interval, less that jitter) from a late stamp.
    pub interval_tolerance: f64,
    /// Gaps of up to this long (s) may be bridged and are counted; a longer one restarts the
    /// alignment (one `fault` answer, then a new alignment). 0.1 s is 20 samples at 200 Hz.
    pub max_gap_s: f64,
    /// rad: a gap is bridged only if the attitude error it can put into C_b^b0 stays below this
    /// (bound: half the change of the gyro rate across the gap times its length). Any such error
    /// reaches the heading as about δθ/(ω_ie cos L t): 2e-6 rad is 22" at 300 s and 34°, below
    /// the noise floor; a swaying base exceeds it within two samples, a still one does not.
    pub max_gap_rotation_rad: f64,
    /// m/s: likewise for the velocity error in V^b0 (half the change of the specific force
    /// times the gap); it reaches the heading as about δv/(g cos L ω_ie t²/2): 3e-4 m/s is 13" at
    /// 120 s.
    pub max_gap_velocity_mps: f64,
}

impl Default for InputConfig {
    fn default() -> Self {
        InputConfig {
            gyro_range_dps: 400.0,
            accel_range_mps2: 200.0,
            rate_hz: None,
            interval_tolerance: 0.4,
            max_gap_s: 0.1,
            max_gap_rotation_rad: 2e-6,
            max_gap_velocity_mps: 3e-4,
        }
    }
}

/// Gyro range of the input check.
pub static GYRO_RANGE_DPS: Range = Range {
    what: "gyro range",
    min: 1.0,
    max: 100_000.0,
    unit: "deg/s",
};

/// Accelerometer range of the input check.
pub static ACCEL_RANGE_MPS2: Range = Range {
    what: "accelerometer range",
    min: 1.0,
    max: 100_000.0,
    unit: "m/s²",
};

/// Interval tolerance of the input check.
pub static INTERVAL_TOLERANCE: Range = Range {
    what: "interval tolerance",
    min: 0.0,
    max: 0.5,
    unit: "(fraction of the interval)",
};

/// Largest attitude error a bridged gap may introduce.
pub static MAX_GAP_ROTATION_RAD: Range = Range {
    what: "largest bridged rotation error",
    min: 0.0,
    max: 0.1,
    unit: "rad",
};

/// Largest velocity error a bridged gap may introduce.
pub static MAX_GAP_VELOCITY_MPS: Range = Range {
    what: "largest bridged velocity error",
    min: 0.0,
    max: 10.0,
    unit: "m/s",
};

/// Longest bridged gap.
pub static MAX_GAP_S: Range = Range {
    what: "longest bridged gap",
    min: 0.0,
    max: 10.0,
    unit: "s",
};

impl InputConfig {
    /// Checks every value against its range; the error names the key.
    pub fn validate(&self) -> Result<(), (&'static str, ranges::RangeError)> {
        let key = |k: &'static str| move |e| (k, e);
        GYRO_RANGE_DPS
            .check(self.gyro_range_dps)
            .map_err(key("gyro_range_dps"))?;
        ACCEL_RANGE_MPS2
            .check(self.accel_range_mps2)
            .map_err(key("accel_range_mps2"))?;
        if let Some(rate) = self.rate_hz {
            ranges::RATE_HZ.check(rate).map_err(key("rate_hz"))?;
        }
        INTERVAL_TOLERANCE
            .check(self.interval_tolerance)
            .map_err(key("interval_tolerance"))?;
        MAX_GAP_S.check(self.max_gap_s).map_err(key("max_gap_s"))?;
        MAX_GAP_ROTATION_RAD
            .check(self.max_gap_rotation_rad)
            .map_err(key("max_gap_rotation_rad"))?;
        MAX_GAP_VELOCITY_MPS
            .check(self.max_gap_velocity_mps)
            .map_err(key("max_gap_velocity_mps"))?;
        Ok(())
    }
}

/// A run of rejections for one reason.
#[derive(Debug, Clone, Copy)]
struct Burst {
    first_seq: u64,
    count: u64,
}

/// Sample intervals a learned interval is averaged over before it is kept (see
/// `InputPolicy::refine_interval`).
const LEARNING_INTERVALS: u64 = 1024;

/// A run of consecutive rejected records that are consistent among themselves: `seq` +1 and
/// time advancing each, and (for a rate change) the same interval.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Run {
    reason: Reject,
    len: u64,
    seq: u64,
    t_ns: u64,
    dt_ns: u64,
}

/// Validation, gap policy and counters of an IMU input.
#[derive(Debug, Clone)]
pub struct InputPolicy {
    config: InputConfig,
    /// Expected interval, ns: configured, or learned from the stream (`learning`).
    interval_ns: Option<u64>,
    /// Whether `interval_ns` was learned (and so may follow a rate change).
    learned: bool,
    /// While a learned interval is being averaged: the anchor record's `t_ns` and the sample
    /// intervals accepted since it ([`LEARNING_INTERVALS`]).
    learning: Option<(u64, u64)>,
    counters: Counters,
    /// `seq` of the previous record.
    last_seq: Option<u64>,
    /// `t_ns` and `t` (s) of the previous accepted record.
    last_accepted: Option<(u64, f64)>,
    /// The previous accepted record's values as rates (rad/s, m/s²), body frame, and the record
    /// itself (to tell a repeated record from new data at a wrong time).
    last_values: Option<([f64; 3], [f64; 3], ImuRecord)>,
    /// Records of new data rejected for their time since the previous accepted record: their
    /// data are lost although the time line shows no hole for them.
    misplaced_since: u64,
    /// Samples missing by `seq` since the previous accepted record.
    seq_missing: u64,
    /// Records rejected since the previous accepted record.
    rejected_since: u64,
    /// The next accepted record starts a new alignment (no bridging decision).
    fresh: bool,
    /// The current run of consistent rejected records (time behind, or another interval).
    run: Option<Run>,
    bursts: [Option<Burst>; 5],
    notices: Vec<Notice>,
}

impl InputPolicy {
    /// Nothing received yet; `config` must have passed [`InputConfig::validate`].
    pub fn new(config: &InputConfig) -> InputPolicy {
        InputPolicy {
            config: *config,
            interval_ns: config.rate_hz.map(|r| (1e9 / r).round() as u64),
            learned: config.rate_hz.is_none(),
            learning: None,
            counters: Counters::default(),
            last_seq: None,
            last_accepted: None,
            last_values: None,
            misplaced_since: 0,
            seq_missing: 0,
            rejected_since: 0,
            fresh: true,
            run: None,
            bursts: [None; 5],
            notices: Vec::new(),
        }
    }

    /// The counters so far.
    pub fn counters(&self) -> Counters {
        self.counters
    }

    /// The expected interval, ns (`None` until learned).
    pub fn interval_ns(&self) -> Option<u64> {
        self.interval_ns
    }

    /// What happened since the last call, in order.
    pub fn take_notices(&mut self) -> std::vec::Drain<'_, Notice> {
        self.notices.drain(..)
    }

    /// A restart was requested: the next accepted record starts the new alignment, whatever
    /// the gap before it.
    pub fn restart_requested(&mut self) {
        self.fresh = true;
    }

    /// Counts a record that could not even be read as a sample (a wire layout the reader does
    /// not know); `detail` says what was wrong.
    pub fn reject_layout(&mut self, seq: u64, detail: String) {
        self.counters.received += 1;
        self.note_seq(seq);
        self.run = None;
        self.reject(seq, Reject::BadLayout, detail);
    }

    /// Judges one record and updates the counters.
    pub fn check(&mut self, r: &ImuRecord) -> Verdict {
        self.counters.received += 1;
        self.note_seq(r.seq);
        match self.classify(r) {
            Err((reason, detail)) => {
                self.run = self.extend_run(r, reason);
                if reason == Reject::TimeBackwards && !self.repeats_last(r) {
                    self.misplaced_since += 1;
                }
                self.reject(r.seq, reason, detail);
                Verdict::Reject(reason)
            }
            Ok((mut sample, restart)) => {
                self.run = None;
                let restart = self.accept(r, &mut sample, restart);
                Verdict::Accept { sample, restart }
            }
        }
    }

    fn note_seq(&mut self, seq: u64) {
        if let Some(step) = self.last_seq.and_then(|last| seq.checked_sub(last)) {
            // Saturating: a corrupted seq (e.g. u64::MAX) must not overflow the counters.
            self.seq_missing = self.seq_missing.saturating_add(step.saturating_sub(1));
        }
        self.last_seq = Some(seq);
    }

    /// Longest bridged gap, in sample intervals of `interval_ns`.
    fn max_bridged(&self, interval_ns: u64) -> u64 {
        (self.config.max_gap_s * 1e9 / interval_ns as f64).round() as u64
    }

    /// The run `r` extends (or starts) when rejected for `reason`.
    fn extend_run(&self, r: &ImuRecord, reason: Reject) -> Option<Run> {
        let tracked = matches!(reason, Reject::TimeBackwards)
            || (reason == Reject::BadInterval && self.learned && r.dt_ns > 0);
        if !tracked {
            return None;
        }
        let continues = |run: &Run| {
            run.reason == reason
                && r.seq == run.seq.wrapping_add(1)
                && r.t_ns > run.t_ns
                && (reason != Reject::BadInterval
                    || r.dt_ns.abs_diff(run.dt_ns) <= self.tolerance(run.dt_ns))
        };
        Some(match self.run {
            Some(run) if continues(&run) => Run {
                len: run.len + 1,
                seq: r.seq,
                t_ns: r.t_ns,
                ..run
            },
            _ => Run {
                reason,
                len: 1,
                seq: r.seq,
                t_ns: r.t_ns,
                dt_ns: r.dt_ns,
            },
        })
    }

    /// Whether `r` continues a run of more than the bridging length of consistent records
    /// rejected for `reason`: then the stream, not the record, has changed.
    fn run_resyncs(&self, r: &ImuRecord, reason: Reject) -> bool {
        let Some(run) = self.run else { return false };
        let limit = self.max_bridged(if reason == Reject::BadInterval {
            run.dt_ns
        } else {
            self.interval_ns.unwrap_or(run.dt_ns.max(1))
        });
        self.extend_run(r, reason)
            .is_some_and(|next| next.len > 1 && run.len > limit)
    }

    fn tolerance(&self, interval_ns: u64) -> u64 {
        (interval_ns as f64 * self.config.interval_tolerance).round() as u64
    }

    /// The sample and the restart it starts, or why it is rejected.
    fn classify(
        &mut self,
        r: &ImuRecord,
    ) -> Result<(ImuSample, Option<RestartCause>), (Reject, String)> {
        for (field, values) in [("gyro", &r.gyro), ("accel", &r.accel)] {
            if let Some((i, v)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                return Err((Reject::NonFinite, format!("{field}[{i}] = {v}")));
            }
        }
        let mut restart = None;
        match self.interval_ns {
            None => {
                if r.dt_ns == 0 {
                    return Err((Reject::BadInterval, "dt_ns = 0".into()));
                }
                let rate = 1e9 / r.dt_ns as f64;
                if ranges::RATE_HZ.check(rate).is_err() {
                    return Err((
                        Reject::BadInterval,
                        format!(
                            "dt_ns = {} is a rate of {rate} Hz, outside {}",
                            r.dt_ns,
                            ranges::RATE_HZ
                        ),
                    ));
                }
                self.interval_ns = Some(r.dt_ns);
                self.learning = Some((r.t_ns, 0));
                self.notices.push(Notice::IntervalLearned {
                    interval_ns: r.dt_ns,
                });
            }
            Some(interval_ns) if r.dt_ns.abs_diff(interval_ns) > self.tolerance(interval_ns) => {
                if self.learned && self.run_resyncs(r, Reject::BadInterval) {
                    self.interval_ns = Some(r.dt_ns);
                    self.learning = Some((r.t_ns, 0));
                    self.notices.push(Notice::IntervalLearned {
                        interval_ns: r.dt_ns,
                    });
                    restart = Some(RestartCause::RateChanged {
                        interval_ns: r.dt_ns,
                    });
                } else {
                    return Err((
                        Reject::BadInterval,
                        format!(
                            "dt_ns = {}, expected {interval_ns} ± {}",
                            r.dt_ns,
                            self.tolerance(interval_ns)
                        ),
                    ));
                }
            }
            Some(_) => {}
        }
        let t = r.t_ns as f64 / 1e9;
        let dt = r.dt_ns as f64 / 1e9;
        if let (None, Some((last_ns, last_t))) = (restart, self.last_accepted) {
            if r.t_ns < last_ns && r.seq == 0 {
                restart = Some(RestartCause::NewStream);
            } else if r.t_ns <= last_ns && self.run_resyncs(r, Reject::TimeBackwards) {
                // More than the bridging length of records in a row are consistent among
                // themselves but behind the last accepted one: that one was the outlier (a
                // corrupted timestamp far in the future) or the source restarted with a new
                // seq. Follow the stream rather than reject it for ever.
                restart = Some(RestartCause::NewStream);
            } else if r.t_ns <= last_ns {
                return Err((
                    Reject::TimeBackwards,
                    format!("t_ns = {} does not advance past {last_ns}", r.t_ns),
                ));
            } else if t <= last_t {
                return Err((
                    Reject::TimeBackwards,
                    format!(
                        "t_ns = {} and {last_ns} are the same time in f64 seconds",
                        r.t_ns
                    ),
                ));
            }
        }
        let gyro_rad_s = self.config.gyro_range_dps.to_radians();
        let (gyro_limit, accel_limit) = match r.kind {
            SampleKind::Rate => (gyro_rad_s, self.config.accel_range_mps2),
            SampleKind::Increment => (gyro_rad_s * dt, self.config.accel_range_mps2 * dt),
        };
        for (field, values, limit) in [
            ("gyro", &r.gyro, gyro_limit),
            ("accel", &r.accel, accel_limit),
        ] {
            if let Some((i, v)) = values.iter().enumerate().find(|(_, v)| v.abs() > limit) {
                return Err((
                    Reject::OutOfRange,
                    format!(
                        "{field}[{i}] = {v} beyond ±{limit} ({}){}",
                        kind_unit(r.kind, field),
                        unit_hint(r.kind, field, *v, dt)
                    ),
                ));
            }
        }
        let sample = ImuSample {
            t,
            dt,
            kind: r.kind,
            gyro: r.gyro.into(),
            accel: r.accel.into(),
        };
        // The mechanisation's own checks, so that nothing accepted can fail there.
        sample.validate().map_err(|e| match e {
            SampleError::BadInterval(_) => (Reject::BadInterval, e.to_string()),
            SampleError::TimeNotIncreasing { .. } => (Reject::TimeBackwards, e.to_string()),
            SampleError::NonFinite(_) => (Reject::NonFinite, e.to_string()),
        })?;
        Ok((sample, restart))
    }

    fn reject(&mut self, seq: u64, reason: Reject, detail: String) {
        self.counters.rejected[reason.index()] += 1;
        self.rejected_since += 1;
        match &mut self.bursts[reason.index()] {
            Some(burst) => burst.count += 1,
            slot @ None => {
                self.notices.push(Notice::Rejected {
                    seq,
                    reason,
                    detail,
                });
                *slot = Some(Burst {
                    first_seq: seq,
                    count: 1,
                });
            }
        }
    }

    /// Ends every open burst of rejections (at an accepted record, or at the end of the input).
    pub fn end_bursts(&mut self) {
        for (reason, slot) in Reject::ALL.iter().zip(self.bursts.iter_mut()) {
            if let Some(burst) = slot.take() {
                if burst.count > 1 {
                    self.notices.push(Notice::BurstEnded {
                        reason: *reason,
                        count: burst.count,
                        first_seq: burst.first_seq,
                    });
                }
            }
        }
    }

    /// Whether `r` repeats the previous accepted record (the same values: a duplicate, which
    /// loses nothing), rather than carrying new data at a wrong time.
    fn repeats_last(&self, r: &ImuRecord) -> bool {
        self.last_values
            .as_ref()
            .is_some_and(|(_, _, last)| last.gyro == r.gyro && last.accel == r.accel)
    }

    /// Counts gaps and decides on a restart for an accepted record.
    ///
    /// A hole in the time line is bridged only when it is explained (missing `seq` numbers or
    /// rejected records account for it), short (`max_gap_s`) and quiet: the attitude and
    /// velocity errors that filling it can leave (half the change of the gyro rate and of the
    /// specific force across it, times its length) stay below `max_gap_rotation_rad` and
    /// `max_gap_velocity_mps`. It is then integrated, not lost: the mean of the rates before and
    /// after is held over the missing span and the record's own rate over its own interval (its
    /// `dt` becomes the whole span, its increments are scaled to it). A hole nothing explains, or
    /// data rejected for their time while the time line shows no hole, is a clock fault; a hole
    /// too long or too lively to fill is a gap: both restart the alignment with a `fault`.
    fn accept(
        &mut self,
        r: &ImuRecord,
        sample: &mut ImuSample,
        restart: Option<RestartCause>,
    ) -> Option<RestartCause> {
        let t = sample.t;
        self.end_bursts();
        let (gyro_rate, accel_rate) = match sample.kind {
            SampleKind::Rate => (sample.gyro, sample.accel),
            SampleKind::Increment => (sample.gyro / sample.dt, sample.accel / sample.dt),
        };
        let mut restart = restart;
        if let (None, Some((last_ns, _)), Some(interval_ns)) =
            (restart, self.last_accepted, self.interval_ns)
        {
            let steps = ((r.t_ns - last_ns) as f64 / interval_ns as f64).round();
            let hole = (steps as u64).saturating_sub(1);
            let explained = self.seq_missing.saturating_add(self.rejected_since);
            let missing = self
                .seq_missing
                .max(hole.saturating_sub(self.rejected_since));
            if missing > 0 {
                self.counters.gaps += 1;
                self.counters.missing_samples =
                    self.counters.missing_samples.saturating_add(missing);
            }
            if !self.fresh {
                let misplaced = self.misplaced_since > hole;
                if hole > explained || misplaced {
                    restart = Some(RestartCause::ClockFault { hole });
                } else if hole > 0 {
                    let missing_s = (r.t_ns - last_ns) as f64 / 1e9 - sample.dt;
                    let (last_gyro, last_accel, _) =
                        self.last_values.expect("set with last_accepted");
                    let change = |a: &[f64; 3], b: &nalgebra::Vector3<f64>| {
                        (nalgebra::Vector3::from(*a) - b).norm()
                    };
                    let rotation = 0.5 * change(&last_gyro, &gyro_rate) * missing_s;
                    let velocity = 0.5 * change(&last_accel, &accel_rate) * missing_s;
                    if hole > self.max_bridged(interval_ns)
                        || rotation > self.config.max_gap_rotation_rad
                        || velocity > self.config.max_gap_velocity_mps
                    {
                        restart = Some(RestartCause::Gap { missing: hole });
                    } else {
                        if missing > 0 {
                            self.notices.push(Notice::Bridged {
                                seq: r.seq,
                                missing,
                            });
                        }
                        let span = missing_s + sample.dt;
                        let fill = |last: &[f64; 3], now: &nalgebra::Vector3<f64>| {
                            ((nalgebra::Vector3::from(*last) + now) * 0.5 * missing_s
                                + now * sample.dt)
                                / span
                        };
                        let (gyro, accel) =
                            (fill(&last_gyro, &gyro_rate), fill(&last_accel, &accel_rate));
                        (sample.gyro, sample.accel) = match sample.kind {
                            SampleKind::Rate => (gyro, accel),
                            SampleKind::Increment => (gyro * span, accel * span),
                        };
                        sample.dt = span;
                    }
                }
            }
        }
        if let Some(cause) = restart {
            if !self.fresh {
                self.counters.restarts += 1;
                let detail = self.explain(cause);
                self.notices.push(Notice::Restart {
                    seq: r.seq,
                    cause,
                    detail,
                });
            }
        }
        self.refine_interval(r.t_ns, restart.is_some());
        let restart = restart.filter(|_| !self.fresh);
        self.fresh = false;
        self.seq_missing = 0;
        self.rejected_since = 0;
        self.misplaced_since = 0;
        self.last_accepted = Some((r.t_ns, t));
        self.last_values = Some((gyro_rate.into(), accel_rate.into(), *r));
        self.counters.accepted += 1;
        restart
    }
}

impl InputPolicy {
    /// While a learned interval is averaged: takes the accepted record at `t_ns` (which
    /// `restarted` the alignment or not) into the mean interval since the anchor, the time
    /// between them over the sample intervals it spans; a restart re-anchors the mean. The
    /// first record's interval alone carries the stamps' jitter twice (a host's clock stamping
    /// a regular sensor): after [`LEARNING_INTERVALS`] intervals the mean is left with that
    /// jitter over their number, and is kept.
    fn refine_interval(&mut self, t_ns: u64, restarted: bool) {
        let (Some((anchor_ns, intervals)), Some(interval_ns), Some((last_ns, _))) =
            (self.learning, self.interval_ns, self.last_accepted)
        else {
            return;
        };
        if restarted || t_ns <= anchor_ns {
            self.learning = Some((t_ns, 0));
            return;
        }
        let steps = ((t_ns - last_ns) as f64 / interval_ns as f64)
            .round()
            .max(1.0) as u64;
        let intervals = intervals + steps;
        let mean = ((t_ns - anchor_ns) as f64 / intervals as f64).round() as u64;
        self.interval_ns = Some(mean.max(1));
        self.learning = (intervals < LEARNING_INTERVALS).then_some((anchor_ns, intervals));
        if self.learning.is_none() && mean != interval_ns {
            self.notices
                .push(Notice::IntervalLearned { interval_ns: mean });
        }
    }

    /// A restart the policy decided, in words.
    fn explain(&self, cause: RestartCause) -> String {
        match cause {
            RestartCause::Gap { missing } => format!(
                "{missing} sample intervals without data (bridged only up to {} s = {} intervals, \
                 and only while the motion across them is quiet enough to fill): restarting the \
                 alignment",
                self.config.max_gap_s,
                self.interval_ns.map_or(0, |i| self.max_bridged(i))
            ),
            RestartCause::ClockFault { hole: 0 } => "a record of new data was stamped before the \
                 previous one and the time line shows no hole for it: the clock stepped back; \
                 restarting the alignment"
                .into(),
            RestartCause::ClockFault { hole } => format!(
                "the time jumped by {hole} sample intervals that no missing seq and no rejected \
                 record explain (a clock step, or samples lost unannounced): restarting the \
                 alignment"
            ),
            RestartCause::NewStream => {
                "the IMU stream started over (seq 0, or a consistent run of \
                 records before the last accepted time): restarting the alignment"
                    .into()
            }
            RestartCause::RateChanged { interval_ns } => format!(
                "the IMU stream's interval changed to {interval_ns} ns ({} Hz): restarting the \
                 alignment at the new rate",
                1e9 / interval_ns as f64
            ),
            RestartCause::Requested => "restart requested: restarting the alignment".into(),
            RestartCause::Mechanisation(e) => {
                format!("the mechanisation refused a sample ({e}): restarting the alignment")
            }
        }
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

/// A hint at the unit mistake a value beyond the range suggests.
fn unit_hint(kind: SampleKind, field: &str, value: f64, dt: f64) -> &'static str {
    let rate = match kind {
        SampleKind::Rate => value.abs(),
        SampleKind::Increment => value.abs() / dt,
    };
    match field {
        // 400 °/s in rad/s is 7; a sway of a few °/s logged in deg/s or deg/h lands beyond it.
        "gyro" if rate < 1e5 => ": are the gyro columns in deg/s or deg/h instead of rad/s?",
        "gyro" => "",
        // Rates where increments were expected (or the reverse) are off by the sample rate.
        _ if kind == SampleKind::Increment => {
            ": are these specific forces (m/s²) instead of velocity increments?"
        }
        _ => "",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: u64 = 5_000_000;

    fn policy() -> InputPolicy {
        InputPolicy::new(&InputConfig {
            rate_hz: Some(200.0),
            ..InputConfig::default()
        })
    }

    /// A still increment record: gravity on z.
    fn record(seq: u64, k: u64) -> ImuRecord {
        ImuRecord {
            seq,
            t_ns: (k + 1) * DT,
            dt_ns: DT,
            kind: SampleKind::Increment,
            gyro: [1e-7, -2e-7, 3e-7],
            accel: [1e-4, 2e-4, 9.8 * 0.005],
        }
    }

    fn at(mut r: ImuRecord, t_ns: u64) -> ImuRecord {
        r.t_ns = t_ns;
        r
    }

    fn accept(p: &mut InputPolicy, r: &ImuRecord) -> Option<RestartCause> {
        match p.check(r) {
            Verdict::Accept { sample, restart } => {
                assert_eq!(sample.t, r.t_ns as f64 / 1e9);
                assert!(sample.dt >= r.dt_ns as f64 / 1e9);
                restart
            }
            other => panic!("record {r:?} not accepted: {other:?}"),
        }
    }

    #[test]
    fn a_bridged_gap_is_integrated_with_the_mean_rate_over_it() {
        let mut p = policy();
        accept(&mut p, &record(0, 0));
        // Records 1 and 2 missing, record 3 rejected: record 4 spans 4 intervals, the missing
        // 3 at the mean of the rates before and after, its own at its own rate.
        let mut bad = record(3, 3);
        bad.gyro[0] = f64::NAN;
        p.check(&bad);
        let mut r = record(4, 4);
        r.gyro[1] += 2e-9;
        r.accel[0] += 1e-7;
        let dt = DT as f64 / 1e9;
        let expect = |before: f64, after: f64| ((before + after) / 2.0 * 3.0 + after) * dt / dt;
        match p.check(&r) {
            Verdict::Accept {
                sample,
                restart: None,
            } => {
                assert!((sample.dt - 4.0 * dt).abs() < 1e-15);
                let b = record(0, 0);
                for (got, want) in [
                    (sample.gyro[1], expect(b.gyro[1], r.gyro[1])),
                    (sample.accel[0], expect(b.accel[0], r.accel[0])),
                    (sample.accel[2], expect(b.accel[2], r.accel[2])),
                ] {
                    assert!((got - want).abs() <= 1e-15 * want.abs(), "{got} vs {want}");
                }
            }
            other => panic!("{other:?}"),
        }
        // The next record is a plain one again.
        match p.check(&record(5, 5)) {
            Verdict::Accept { sample, .. } => assert_eq!(sample.dt, dt),
            other => panic!("{other:?}"),
        }
    }

    fn assert_balanced(p: &InputPolicy) {
        let c = p.counters();
        assert_eq!(c.received, c.accepted + c.rejected_total(), "{c:?}");
    }

    #[test]
    fn a_clean_stream_is_accepted_without_gaps() {
        let mut p = policy();
        for k in 0..1000 {
            assert_eq!(accept(&mut p, &record(k, k)), None);
        }
        let c = p.counters();
        assert_eq!(
            (c.received, c.accepted, c.rejected_total()),
            (1000, 1000, 0)
        );
        assert_eq!((c.gaps, c.missing_samples, c.restarts), (0, 0, 0));
        assert!(!c.eventful());
    }

    /// Records of a sensor sampling every `DT` stamped by a host clock with up to `jitter_ns`
    /// of uniform jitter, each with the interval since the previous stamp (as the CSV reader
    /// gives them), through a policy that learns the interval; the policy and the index of the
    /// last record it rejected.
    fn jittered(jitter_ns: u64, n: u64, seed: u64) -> (InputPolicy, Option<u64>) {
        let mut p = InputPolicy::new(&InputConfig::default());
        let (mut last_ns, mut lcg, mut last_rejected) = (0, seed, None);
        for k in 0..n {
            lcg = lcg.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
            let t_ns = (k + 1) * DT + (lcg >> 33) % (2 * jitter_ns + 1) - jitter_ns;
            let mut r = at(record(k, k), t_ns);
            r.dt_ns = t_ns.saturating_sub(last_ns).max(1);
            last_ns = t_ns;
            if let Verdict::Reject(_) = p.check(&r) {
                last_rejected = Some(k);
            }
        }
        (p, last_rejected)
    }

    /// ±1 ms of stamping jitter on a 5 ms interval (each interval off by up to ±40 %) is taken
    /// by default: the interval learned from the first record may be off by the jitter, so a
    /// few records of the first second can be rejected (and the alignment restart), but once
    /// the interval is averaged every record is accepted, and the learned interval is the
    /// sensor's to about 2 µs. ±2 ms (up to ±80 %) is beyond the default, and the summary names
    /// the tolerance as the likely cause.
    #[test]
    fn jittering_timestamps_are_taken_and_beyond_the_tolerance_named() {
        let mut early = 0;
        for seed in 1..=50 {
            let (p, last_rejected) = jittered(1_000_000, 4000, seed);
            let c = p.counters();
            assert!(
                last_rejected.is_none_or(|k| k < 200),
                "seed {seed}: last rejected record {last_rejected:?}, {}",
                c.summary()
            );
            early += u64::from(last_rejected.is_some());
            assert_eq!(c.received, c.accepted + c.rejected_total());
            // The mean over 1024 intervals: off by at most the two end stamps' jitter over 1024.
            let off = p.interval_ns().unwrap().abs_diff(DT);
            assert!(off <= 2_000_000 / 1024 + 1, "seed {seed}: {off} ns");
        }
        assert!(
            early < 25,
            "{early} of 50 streams lost records at the start"
        );
        let (clean, none) = jittered(0, 1000, 1);
        assert_eq!((clean.interval_ns(), none), (Some(DT), None));
        assert_eq!(clean.counters().interval_hint(), None);
        let c = jittered(2_000_000, 1000, 1).0.counters();
        assert!(
            c.rejected(Reject::BadInterval) * 10 >= c.received,
            "{}",
            c.summary()
        );
        assert!(c.interval_hint().unwrap().contains("interval_tolerance"));
    }

    #[test]
    fn each_reason_is_counted_and_nothing_reaches_the_alignment() {
        let mut p = policy();
        accept(&mut p, &record(0, 0));
        let mut cases: Vec<(ImuRecord, Reject)> = Vec::new();
        let mut r = record(3, 3);
        r.gyro[1] = f64::NAN;
        cases.push((r, Reject::NonFinite));
        r = record(4, 4);
        r.accel[2] = f64::NEG_INFINITY;
        cases.push((r, Reject::NonFinite));
        r = record(5, 5);
        r.dt_ns = 7_500_000;
        cases.push((r, Reject::BadInterval));
        r = record(6, 6);
        r.dt_ns = 0;
        cases.push((r, Reject::BadInterval));
        cases.push((record(7, 0), Reject::TimeBackwards)); // repeated time
        cases.push((at(record(8, 0), 1), Reject::TimeBackwards)); // backwards
        r = record(9, 9);
        r.gyro[0] = 401f64.to_radians() * 0.005; // increment beyond 400 °/s × dt
        cases.push((r, Reject::OutOfRange));
        r = record(10, 10);
        r.kind = SampleKind::Rate;
        r.accel = [0.0, 0.0, 201.0];
        cases.push((r, Reject::OutOfRange));
        for (raw, reason) in &cases {
            assert_eq!(p.check(raw), Verdict::Reject(*reason), "{raw:?}");
        }
        p.reject_layout(11, "layout_version 9".into());
        let c = p.counters();
        assert_eq!(c.rejected(Reject::BadLayout), 1);
        assert_eq!(c.rejected(Reject::NonFinite), 2);
        assert_eq!(c.rejected(Reject::BadInterval), 2);
        assert_eq!(c.rejected(Reject::TimeBackwards), 2);
        assert_eq!(c.rejected(Reject::OutOfRange), 2);
        assert_eq!(c.accepted, 1);
        assert_balanced(&p);
        assert!(
            c.summary()
                .contains("rejected 9 (bad_layout 1, non_finite 2"),
            "{}",
            c.summary()
        );

        // Seq 1 and 2 are missing, the rejected 3..=11 were received: the hole of 11
        // intervals is explained, within the bridging limit of 20, and the data are still.
        assert_eq!(accept(&mut p, &record(12, 12)), None);
        assert_eq!(p.counters().missing_samples, 2);
        assert_balanced(&p);

        // In range: 399 °/s rates, 199 m/s².
        let mut r = record(0, 0);
        r.kind = SampleKind::Rate;
        r.gyro = [399f64.to_radians(), 0.0, -399f64.to_radians()];
        r.accel = [199.0, -199.0, 9.8];
        assert_eq!(accept(&mut policy(), &r), None);
    }

    #[test]
    fn a_gyro_in_degrees_is_named_in_the_rejection() {
        let mut p = policy();
        let mut r = record(0, 0);
        r.kind = SampleKind::Rate;
        r.gyro = [12.0, 0.0, 0.0]; // 12 °/s of roll written as rad/s
        assert_eq!(p.check(&r), Verdict::Reject(Reject::OutOfRange));
        let notices: Vec<Notice> = p.take_notices().collect();
        match &notices[..] {
            [Notice::Rejected { detail, .. }] => assert!(detail.contains("deg/s"), "{detail}"),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn explained_quiet_gaps_are_bridged_up_to_the_limit_and_unexplained_ones_are_clock_faults() {
        let mut p = policy();
        accept(&mut p, &record(0, 0));
        // 3 samples lost in transport: seq and time both jump.
        assert_eq!(accept(&mut p, &record(4, 4)), None);
        // 20 missing (0.1 s) is still bridged, 21 restarts with a fault.
        assert_eq!(accept(&mut p, &record(25, 25)), None);
        assert_eq!(
            accept(&mut p, &record(47, 47)),
            Some(RestartCause::Gap { missing: 21 })
        );
        // Time jumps by 2 samples but seq is contiguous: a clock step or samples lost
        // unannounced; nothing tells which, so the alignment restarts.
        assert_eq!(
            accept(&mut p, &record(48, 50)),
            Some(RestartCause::ClockFault { hole: 2 })
        );
        let c = p.counters();
        assert_eq!(
            (c.gaps, c.missing_samples, c.restarts),
            (4, 3 + 20 + 21 + 2, 2)
        );
        assert!(RestartCause::Gap { missing: 21 }.is_fault());
        assert!(RestartCause::ClockFault { hole: 2 }.is_fault());
        assert_balanced(&p);
    }

    #[test]
    fn a_gap_over_lively_motion_restarts_and_a_clock_step_back_is_a_fault() {
        let mut p = policy();
        accept(&mut p, &record(0, 0));
        // One sample lost while the rate changes by 1 rad/s: filling it could leave
        // 0.5 · 1 · 0.005 = 2.5 mrad in the attitude, far beyond 2 µrad.
        let mut r = record(2, 2);
        r.gyro[0] += 1.0 * 0.005;
        assert_eq!(accept(&mut p, &r), Some(RestartCause::Gap { missing: 1 }));
        // New data stamped at the previous time (the clock stepped back by one sample): its
        // data are lost although the time line has no hole.
        let mut back = record(3, 2);
        back.gyro[1] = 1e-5;
        assert_eq!(p.check(&back), Verdict::Reject(Reject::TimeBackwards));
        assert_eq!(
            accept(&mut p, &record(4, 3)),
            Some(RestartCause::ClockFault { hole: 0 })
        );
        // A duplicate of the previous record loses nothing.
        assert_eq!(
            p.check(&record(4, 3)),
            Verdict::Reject(Reject::TimeBackwards)
        );
        assert_eq!(accept(&mut p, &record(5, 4)), None);
        assert_balanced(&p);
    }

    #[test]
    fn the_bridging_limit_is_a_time_at_any_rate() {
        for rate in [50.0, 100.0, 400.0, 2000.0] {
            let dt = (1e9 / rate) as u64;
            let mut p = InputPolicy::new(&InputConfig::default());
            let rec = |seq: u64, k: u64| ImuRecord {
                t_ns: (k + 1) * dt,
                dt_ns: dt,
                ..record(seq, k)
            };
            accept(&mut p, &rec(0, 0));
            assert_eq!(p.interval_ns(), Some(dt), "{rate} Hz learned");
            let limit = (0.1 * rate) as u64;
            assert_eq!(
                accept(&mut p, &rec(1 + limit, 1 + limit)),
                None,
                "{rate} Hz"
            );
            assert_eq!(
                accept(&mut p, &rec(3 + 2 * limit, 3 + 2 * limit)),
                Some(RestartCause::Gap { missing: limit + 1 }),
                "{rate} Hz"
            );
        }
    }

    #[test]
    fn a_learned_rate_follows_a_stream_that_changes_rate_and_a_configured_one_does_not() {
        let mut p = InputPolicy::new(&InputConfig::default());
        for k in 0..10 {
            accept(&mut p, &record(k, k));
        }
        // From seq 10 on the stream runs at 100 Hz.
        let slow = |seq: u64| ImuRecord {
            t_ns: 10 * DT + (seq - 9) * 2 * DT,
            dt_ns: 2 * DT,
            ..record(seq, 0)
        };
        // 0.1 s at 100 Hz is 10 intervals: rejected while it could be a burst of bad records.
        for seq in 10..21 {
            assert_eq!(
                p.check(&slow(seq)),
                Verdict::Reject(Reject::BadInterval),
                "{seq}"
            );
        }
        assert_eq!(
            accept(&mut p, &slow(21)),
            Some(RestartCause::RateChanged {
                interval_ns: 2 * DT
            })
        );
        assert_eq!(accept(&mut p, &slow(22)), None);
        assert_eq!(p.interval_ns(), Some(2 * DT));
        assert_balanced(&p);

        let mut p = policy();
        accept(&mut p, &record(0, 0));
        for seq in 1..100 {
            assert_eq!(
                p.check(&slow(seq + 9)),
                Verdict::Reject(Reject::BadInterval)
            );
        }
    }

    #[test]
    fn after_a_restart_request_a_gap_does_not_restart_again() {
        let mut p = policy();
        accept(&mut p, &record(0, 0));
        p.restart_requested();
        assert_eq!(accept(&mut p, &record(100, 100)), None);
        assert_eq!(p.counters().missing_samples, 99);
        assert!(!RestartCause::Requested.is_fault());
    }

    #[test]
    fn a_source_that_starts_over_restarts_the_alignment() {
        let mut p = policy();
        for k in 0..10 {
            accept(&mut p, &record(k, k));
        }
        assert_eq!(accept(&mut p, &record(0, 0)), Some(RestartCause::NewStream));
        assert_eq!(accept(&mut p, &record(1, 1)), None);
        // A repeated seq 0 at the same time is a repeat, not a new stream.
        assert_eq!(
            p.check(&record(0, 1)),
            Verdict::Reject(Reject::TimeBackwards)
        );
        assert_balanced(&p);
        assert_eq!(p.counters().missing_samples, 0);
    }

    #[test]
    fn a_timestamp_far_in_the_future_does_not_block_the_stream_for_ever() {
        let mut p = policy();
        for k in 0..10 {
            accept(&mut p, &record(k, k));
        }
        // One corrupted timestamp an hour ahead: accepted (a clock fault, restart) ...
        let future = at(record(10, 10), 3_600_000_000_000);
        assert!(matches!(
            accept(&mut p, &future),
            Some(RestartCause::ClockFault { .. })
        ));
        // ... then the real stream is behind it: rejected while it could be a burst of
        // repeats, followed once more than 20 consistent records say otherwise.
        for k in 11..32 {
            assert_eq!(
                p.check(&record(k, k)),
                Verdict::Reject(Reject::TimeBackwards),
                "{k}"
            );
        }
        assert_eq!(
            accept(&mut p, &record(32, 32)),
            Some(RestartCause::NewStream)
        );
        assert_eq!(accept(&mut p, &record(33, 33)), None);
        assert_eq!(p.counters().rejected(Reject::TimeBackwards), 21);
        assert_balanced(&p);
        // An isolated backwards record is still only rejected.
        assert_eq!(
            p.check(&record(34, 30)),
            Verdict::Reject(Reject::TimeBackwards)
        );
        assert_eq!(accept(&mut p, &record(35, 35)), None);
    }

    #[test]
    fn a_corrupted_seq_does_not_overflow_the_counters() {
        let mut p = policy();
        accept(&mut p, &record(0, 0));
        accept(&mut p, &record(u64::MAX, 1));
        accept(&mut p, &at(record(u64::MAX - 1, 2), 3 * DT));
        accept(&mut p, &at(record(u64::MAX, 3), 4 * DT));
        let c = p.counters();
        assert_eq!(c.accepted, 4);
        assert_eq!(c.missing_samples, u64::MAX - 1);
        assert_balanced(&p);
    }

    #[test]
    fn bursts_are_noticed_once_and_their_size_when_they_end() {
        let mut p = policy();
        accept(&mut p, &record(0, 0));
        p.take_notices().for_each(drop);
        for k in 1..6 {
            let mut r = record(k, k);
            r.gyro[0] = f64::NAN;
            p.check(&r);
        }
        accept(&mut p, &record(6, 6));
        let notices: Vec<Notice> = p.take_notices().collect();
        assert!(matches!(
            notices[0],
            Notice::Rejected {
                seq: 1,
                reason: Reject::NonFinite,
                ..
            }
        ));
        assert_eq!(
            notices[1],
            Notice::BurstEnded {
                reason: Reject::NonFinite,
                count: 5,
                first_seq: 1
            }
        );
        assert_eq!(notices.len(), 2, "{notices:?}");
    }
}
