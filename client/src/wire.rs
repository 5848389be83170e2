//! Wire types: the `#[repr(C)]` payloads that cross process (and language) boundaries.
//!
//! Every type starts with a `layout_version: u32` so that a reader can reject a payload written
//! against another revision of the layout, and carries an explicit iceoryx2 `type_name` so that C,
//! C++ and Python peers can name it (iceoryx2 also checks size and alignment at open). There is no
//! implicit padding: where alignment needs it, a `reserved` field makes the bytes explicit, and the
//! `const` assertions below fail the build if the compiler lays a type out differently.
//!
//! Byte order is the host's (shared memory never leaves the machine). Frames: body **RFU**
//! (x right, y forward, z up), navigation **ENU** (x east, y north, z up).

use core::fmt;

use iceoryx2::prelude::ZeroCopySend;

/// Layout revision of [`ImuSample`]; bump it whenever a field moves or changes meaning.
pub const IMU_LAYOUT_VERSION: u32 = 1;
/// Layout revision of [`AttitudeSample`].
pub const ATTITUDE_LAYOUT_VERSION: u32 = 1;
/// Layout revision of [`AlignStatus`]. 2 added `publish_ns` and `started_ns`; 3 the pipeline's
/// load per stage (`queue`, `queue_peak`, `batch`, `batch_peak`).
pub const STATUS_LAYOUT_VERSION: u32 = 3;

/// Pipeline stages reported in [`AlignStatus`]'s load arrays, in their order.
pub const PIPELINE_STAGES: [&str; 5] = ["ingest", "mechanisation", "axes", "solve", "publish"];

/// Length of [`AttitudeSample::method`] in bytes.
pub const METHOD_LEN: usize = 16;

/// What the `gyro` and `accel` fields of an [`ImuSample`] hold (its `kind` field).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u32)]
pub enum SampleKind {
    /// Rates: angular rate in rad/s and specific force in m/s², at `t_ns`.
    Rate = 0,
    /// Increments: angle in rad and velocity in m/s, integrated over the `dt_ns` interval that
    /// ends at `t_ns`.
    Increment = 1,
}

impl SampleKind {
    /// Lower-case name: `"rate"` or `"increment"`.
    pub fn as_str(self) -> &'static str {
        match self {
            SampleKind::Rate => "rate",
            SampleKind::Increment => "increment",
        }
    }
}

impl TryFrom<u32> for SampleKind {
    /// The unknown wire value.
    type Error = u32;

    fn try_from(value: u32) -> Result<Self, u32> {
        match value {
            0 => Ok(SampleKind::Rate),
            1 => Ok(SampleKind::Increment),
            other => Err(other),
        }
    }
}

impl From<SampleKind> for u32 {
    fn from(kind: SampleKind) -> u32 {
        kind as u32
    }
}

impl fmt::Display for SampleKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// State of the alignment daemon (the `state` field of [`AttitudeSample`] and [`AlignStatus`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u32)]
pub enum AlignState {
    /// Collecting the first samples; attitude, quaternion and sigma fields are NaN.
    Initialising = 0,
    /// Coarse alignment running; the attitude is an estimate that is still converging.
    Coarse = 1,
    /// Alignment finished; the attitude meets the configured accuracy.
    Aligned = 2,
    /// The daemon cannot align (for example the IMU stream stopped or is unusable).
    Fault = 3,
}

impl AlignState {
    /// Lower-case name: `"initialising"`, `"coarse"`, `"aligned"` or `"fault"`.
    pub fn as_str(self) -> &'static str {
        match self {
            AlignState::Initialising => "initialising",
            AlignState::Coarse => "coarse",
            AlignState::Aligned => "aligned",
            AlignState::Fault => "fault",
        }
    }
}

impl TryFrom<u32> for AlignState {
    /// The unknown wire value.
    type Error = u32;

    fn try_from(value: u32) -> Result<Self, u32> {
        match value {
            0 => Ok(AlignState::Initialising),
            1 => Ok(AlignState::Coarse),
            2 => Ok(AlignState::Aligned),
            3 => Ok(AlignState::Fault),
            other => Err(other),
        }
    }
}

impl From<AlignState> for u32 {
    fn from(state: AlignState) -> u32 {
        state as u32
    }
}

impl fmt::Display for AlignState {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// One IMU sample, published by the sensor driver or `sensor-replay` on `P/imu`.
///
/// iceoryx2 type name `"sins_align::ImuSample"`, 88 bytes, alignment 8.
///
/// | offset | size | field            | type       | unit / meaning                                        |
/// |-------:|-----:|------------------|------------|-------------------------------------------------------|
/// |      0 |    4 | `layout_version` | `u32`      | [`IMU_LAYOUT_VERSION`] (= 1)                          |
/// |      4 |    4 | `kind`           | `u32`      | [`SampleKind`]: 0 = rate, 1 = increment               |
/// |      8 |    8 | `seq`            | `u64`      | sensor sequence number, +1 per sample                 |
/// |     16 |    8 | `t_ns`           | `u64`      | sensor time at the END of the interval, ns            |
/// |     24 |    8 | `dt_ns`          | `u64`      | sample interval, ns                                   |
/// |     32 |   24 | `gyro`           | `[f64; 3]` | body RFU: rad/s (rate) or rad (increment)             |
/// |     56 |   24 | `accel`          | `[f64; 3]` | body RFU: m/s² (rate) or m/s (increment)              |
/// |     80 |    8 | `send_ns`        | `u64`      | publisher's `CLOCK_MONOTONIC` at send, ns (latency)   |
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("sins_align::ImuSample")]
#[repr(C)]
pub struct ImuSample {
    /// [`IMU_LAYOUT_VERSION`] of the writer.
    pub layout_version: u32,
    /// [`SampleKind`] as `u32`; read it with [`ImuSample::kind`].
    pub kind: u32,
    /// Sensor sequence number, incremented by one per sample.
    pub seq: u64,
    /// Sensor timestamp at the end of the sample interval, ns.
    pub t_ns: u64,
    /// Sample interval, ns.
    pub dt_ns: u64,
    /// Angular rate in body RFU, rad/s, or angle increment, rad (see `kind`).
    pub gyro: [f64; 3],
    /// Specific force in body RFU, m/s², or velocity increment, m/s (see `kind`).
    pub accel: [f64; 3],
    /// `CLOCK_MONOTONIC` of the publisher when it sent the sample, ns
    /// (stamped by [`ImuPublisher::publish`](crate::ImuPublisher::publish)).
    pub send_ns: u64,
}

const _: () = assert!(size_of::<ImuSample>() == 88);
const _: () = assert!(align_of::<ImuSample>() == 8);

impl ImuSample {
    /// A sample of the current layout version; `send_ns` is left 0 for the publisher to stamp.
    pub fn new(
        kind: SampleKind,
        seq: u64,
        t_ns: u64,
        dt_ns: u64,
        gyro: [f64; 3],
        accel: [f64; 3],
    ) -> Self {
        Self {
            layout_version: IMU_LAYOUT_VERSION,
            kind: kind.into(),
            seq,
            t_ns,
            dt_ns,
            gyro,
            accel,
            send_ns: 0,
        }
    }

    /// The `kind` field, or the unknown wire value.
    pub fn kind(&self) -> Result<SampleKind, u32> {
        SampleKind::try_from(self.kind)
    }
}

impl Default for ImuSample {
    /// A zero rate sample of the current layout version.
    fn default() -> Self {
        Self::new(SampleKind::Rate, 0, 0, 0, [0.0; 3], [0.0; 3])
    }
}

/// One attitude estimate, published by `alignd` on `P/attitude` for every IMU sample it processed.
///
/// iceoryx2 type name `"sins_align::AttitudeSample"`, 160 bytes, alignment 8.
///
/// While `state` is [`AlignState::Initialising`] the attitude, `q_b_n` and `sigma_deg` fields are
/// **not valid** (the daemon sets them to NaN).
///
/// | offset | size | field            | type       | unit / meaning                                               |
/// |-------:|-----:|------------------|------------|--------------------------------------------------------------|
/// |      0 |    4 | `layout_version` | `u32`      | [`ATTITUDE_LAYOUT_VERSION`] (= 1)                            |
/// |      4 |    4 | `state`          | `u32`      | [`AlignState`]: 0 initialising, 1 coarse, 2 aligned, 3 fault |
/// |      8 |    8 | `seq`            | `u64`      | own sequence number: 0, then +1 per published sample         |
/// |     16 |    8 | `imu_seq`        | `u64`      | `seq` of the IMU sample this answers                         |
/// |     24 |    8 | `imu_t_ns`       | `u64`      | `t_ns` of that IMU sample, ns                                |
/// |     32 |    8 | `imu_send_ns`    | `u64`      | `send_ns` of that IMU sample, echoed, ns                     |
/// |     40 |   32 | `q_b_n`          | `[f64; 4]` | w, x, y, z (Hamilton), body RFU → nav ENU                    |
/// |     72 |    8 | `pitch_deg`      | `f64`      | deg                                                          |
/// |     80 |    8 | `roll_deg`       | `f64`      | deg                                                          |
/// |     88 |    8 | `yaw_deg`        | `f64`      | deg, counter-clockwise positive (PSINS)                      |
/// |     96 |    8 | `heading_deg`    | `f64`      | deg, (−yaw) mod 360, clockwise from north                    |
/// |    104 |   24 | `sigma_deg`      | `[f64; 3]` | 1σ of pitch, roll, yaw, deg                                  |
/// |    128 |    8 | `elapsed_s`      | `f64`      | s since the first sample of the current alignment            |
/// |    136 |    4 | `restarts`       | `u32`      | alignment restarts so far                                    |
/// |    140 |   16 | `method`         | `[u8; 16]` | ASCII method name, NUL padded (e.g. `"akf"`)                 |
/// |    156 |    4 | `reserved`       | `[u8; 4]`  | zero; pads to a multiple of 8                                |
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("sins_align::AttitudeSample")]
#[repr(C)]
pub struct AttitudeSample {
    /// [`ATTITUDE_LAYOUT_VERSION`] of the writer.
    pub layout_version: u32,
    /// [`AlignState`] as `u32`; read it with [`AttitudeSample::state`].
    pub state: u32,
    /// Own sequence number: 0 for the first published sample, then +1 per sample
    /// (stamped by [`AttitudePublisher::send`](crate::AttitudePublisher::send), which
    /// [`publish`](crate::AttitudePublisher::publish) calls).
    pub seq: u64,
    /// `seq` of the IMU sample this estimate answers.
    pub imu_seq: u64,
    /// `t_ns` of that IMU sample, ns.
    pub imu_t_ns: u64,
    /// `send_ns` of that IMU sample, echoed for end-to-end latency, ns.
    pub imu_send_ns: u64,
    /// Attitude quaternion body RFU → nav ENU, scalar first (w, x, y, z), Hamilton convention.
    pub q_b_n: [f64; 4],
    /// Pitch, deg.
    pub pitch_deg: f64,
    /// Roll, deg.
    pub roll_deg: f64,
    /// Yaw, deg, counter-clockwise positive (PSINS convention).
    pub yaw_deg: f64,
    /// Heading, deg: (−yaw) mod 360, clockwise from north.
    pub heading_deg: f64,
    /// 1σ uncertainty of pitch, roll and yaw, deg.
    pub sigma_deg: [f64; 3],
    /// Alignment time since the first sample of the current alignment, s.
    pub elapsed_s: f64,
    /// Number of alignment restarts so far.
    pub restarts: u32,
    /// ASCII method name, NUL padded; read and write it with [`AttitudeSample::method_name`] and
    /// [`AttitudeSample::set_method`].
    pub method: [u8; METHOD_LEN],
    /// Zero. Makes the tail padding explicit.
    pub reserved: [u8; 4],
}

const _: () = assert!(size_of::<AttitudeSample>() == 160);
const _: () = assert!(align_of::<AttitudeSample>() == 8);

/// A method name that does not fit [`AttitudeSample::method`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("method name {name:?} must be at most {METHOD_LEN} printable ASCII characters")]
pub struct InvalidMethodName {
    /// The rejected name.
    pub name: String,
}

impl AttitudeSample {
    /// The `state` field, or the unknown wire value.
    pub fn state(&self) -> Result<AlignState, u32> {
        AlignState::try_from(self.state)
    }

    /// The method name up to the first NUL. Bytes that are not UTF-8 end the name early.
    pub fn method_name(&self) -> &str {
        let len = self
            .method
            .iter()
            .position(|&b| b == 0)
            .unwrap_or(METHOD_LEN);
        let bytes = &self.method[..len];
        match core::str::from_utf8(bytes) {
            Ok(name) => name,
            Err(e) => core::str::from_utf8(&bytes[..e.valid_up_to()]).unwrap_or_default(),
        }
    }

    /// Writes `name` into `method`, NUL padded. The name must be at most [`METHOD_LEN`]
    /// printable ASCII characters; otherwise `method` is left unchanged.
    pub fn set_method(&mut self, name: &str) -> Result<(), InvalidMethodName> {
        if name.len() > METHOD_LEN || !name.bytes().all(|b| b.is_ascii_graphic() || b == b' ') {
            return Err(InvalidMethodName {
                name: name.to_owned(),
            });
        }
        self.method = [0; METHOD_LEN];
        self.method[..name.len()].copy_from_slice(name.as_bytes());
        Ok(())
    }
}

impl Default for AttitudeSample {
    /// An [`AlignState::Initialising`] sample of the current layout version: attitude,
    /// quaternion and sigma NaN, counters and times 0, no method name.
    fn default() -> Self {
        Self {
            layout_version: ATTITUDE_LAYOUT_VERSION,
            state: AlignState::Initialising.into(),
            seq: 0,
            imu_seq: 0,
            imu_t_ns: 0,
            imu_send_ns: 0,
            q_b_n: [f64::NAN; 4],
            pitch_deg: f64::NAN,
            roll_deg: f64::NAN,
            yaw_deg: f64::NAN,
            heading_deg: f64::NAN,
            sigma_deg: [f64::NAN; 3],
            elapsed_s: 0.0,
            restarts: 0,
            method: [0; METHOD_LEN],
            reserved: [0; 4],
        }
    }
}

/// Daemon health and counters, published by `alignd` on `P/status` about once per second.
///
/// iceoryx2 type name `"sins_align::AlignStatus"`, 256 bytes, alignment 8. Counters count since
/// the daemon started; latency is IMU `send_ns` → the attitude answer published and its
/// event-mode subscribers notified, on the daemon's clock.
///
/// `publish_ns` tells a reader how old a status is (`monotonic_ns() - publish_ns`, the same
/// clock in every process): with history 1 on `P/status`, the first status a subscriber gets
/// can be one published long ago. `started_ns` is the same in every status of one daemon run
/// and changes when the daemon is restarted.
///
/// | offset | size | field                     | type  | unit / meaning                                       |
/// |-------:|-----:|---------------------------|-------|------------------------------------------------------|
/// |      0 |    4 | `layout_version`          | `u32` | [`STATUS_LAYOUT_VERSION`] (= 3)                      |
/// |      4 |    4 | `state`                   | `u32` | [`AlignState`]                                       |
/// |      8 |    8 | `received`                | `u64` | IMU samples received                                 |
/// |     16 |    8 | `accepted`                | `u64` | IMU samples accepted                                 |
/// |     24 |    8 | `rejected_total`          | `u64` | IMU samples rejected, all reasons                    |
/// |     32 |    8 | `rejected_non_finite`     | `u64` | rejected: NaN or infinite value                      |
/// |     40 |    8 | `rejected_out_of_range`   | `u64` | rejected: value beyond the sensor range              |
/// |     48 |    8 | `rejected_time_backwards` | `u64` | rejected: timestamp backwards or repeated            |
/// |     56 |    8 | `rejected_bad_interval`   | `u64` | rejected: `dt_ns` inconsistent                       |
/// |     64 |    8 | `rejected_bad_layout`     | `u64` | rejected: wrong `layout_version` or unknown `kind`   |
/// |     72 |    8 | `gaps`                    | `u64` | gap events in the IMU stream                         |
/// |     80 |    8 | `missing_samples`         | `u64` | samples missing by sequence number or time           |
/// |     88 |    8 | `published`               | `u64` | attitude samples published                           |
/// |     96 |    8 | `dropped`                 | `u64` | attitude samples that could not be published         |
/// |    104 |    8 | `restarts`                | `u64` | alignment restarts                                   |
/// |    112 |    8 | `elapsed_s`               | `f64` | s since the first sample of the current alignment    |
/// |    120 |    8 | `latency_p50_ns`          | `u64` | median latency since start, ns                       |
/// |    128 |    8 | `latency_p90_ns`          | `u64` | 90th percentile, ns                                  |
/// |    136 |    8 | `latency_p99_ns`          | `u64` | 99th percentile, ns                                  |
/// |    144 |    8 | `latency_max_ns`          | `u64` | maximum, ns                                          |
/// |    152 |    8 | `latency_count`           | `u64` | latency measurements behind the percentiles          |
/// |    160 |    8 | `publish_ns`              | `u64` | daemon's `CLOCK_MONOTONIC` at publish, ns            |
/// |    168 |    8 | `started_ns`              | `u64` | daemon's `CLOCK_MONOTONIC` at start-up, ns           |
/// |    176 |   20 | `queue`                   | `[u32; 5]` | per stage: messages waiting when it took its latest batch |
/// |    196 |   20 | `queue_peak`              | `[u32; 5]` | per stage: the most ever waiting                |
/// |    216 |   20 | `batch`                   | `[u32; 5]` | per stage: messages (axes: epochs) in its latest batch |
/// |    236 |   20 | `batch_peak`              | `[u32; 5]` | per stage: the largest batch                    |
///
/// The load arrays are indexed by stage, in the order of [`PIPELINE_STAGES`]: ingest,
/// mechanisation, axes, solve, publish. Run to completion per sample (alignd's default), every
/// batch is 1; with `--parallel-axes` a batch is what waited in `P/imu` at one wake-up (at most
/// the configured `queue_capacity` for the stages after ingest; the ingest stage's figure is the
/// whole wake-up's), so a batch (or peak) that grows means the daemon is falling behind its
/// input.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("sins_align::AlignStatus")]
#[repr(C)]
pub struct AlignStatus {
    /// [`STATUS_LAYOUT_VERSION`] of the writer.
    pub layout_version: u32,
    /// [`AlignState`] as `u32`; read it with [`AlignStatus::state`].
    pub state: u32,
    /// IMU samples received.
    pub received: u64,
    /// IMU samples accepted into the alignment.
    pub accepted: u64,
    /// IMU samples rejected, all reasons.
    pub rejected_total: u64,
    /// Rejected: a NaN or infinite value.
    pub rejected_non_finite: u64,
    /// Rejected: a value beyond the configured sensor range.
    pub rejected_out_of_range: u64,
    /// Rejected: timestamp backwards or repeated.
    pub rejected_time_backwards: u64,
    /// Rejected: sample interval inconsistent with the timestamps or the configured rate.
    pub rejected_bad_interval: u64,
    /// Rejected: wrong `layout_version` or unknown `kind`.
    pub rejected_bad_layout: u64,
    /// Number of gap events in the IMU stream.
    pub gaps: u64,
    /// Samples missing, by sequence number or time.
    pub missing_samples: u64,
    /// Attitude samples published.
    pub published: u64,
    /// Attitude samples that could not be published.
    pub dropped: u64,
    /// Alignment restarts.
    pub restarts: u64,
    /// Alignment time since the first sample of the current alignment, s.
    pub elapsed_s: f64,
    /// Median latency since start, ns.
    pub latency_p50_ns: u64,
    /// 90th percentile latency since start, ns.
    pub latency_p90_ns: u64,
    /// 99th percentile latency since start, ns.
    pub latency_p99_ns: u64,
    /// Maximum latency since start, ns.
    pub latency_max_ns: u64,
    /// Number of latency measurements behind the percentiles.
    pub latency_count: u64,
    /// `CLOCK_MONOTONIC` of the daemon when it published this status, ns (stamped by
    /// [`StatusPublisher::publish`](crate::StatusPublisher::publish)).
    pub publish_ns: u64,
    /// `CLOCK_MONOTONIC` of the daemon when it started (opened its status publisher), ns: the
    /// same in every status of one daemon run.
    pub started_ns: u64,
    /// Per stage ([`PIPELINE_STAGES`]): messages waiting for it when it took its latest batch.
    pub queue: [u32; 5],
    /// Per stage: the most messages ever waiting for it.
    pub queue_peak: [u32; 5],
    /// Per stage: messages (for the axes: epochs) in its latest batch.
    pub batch: [u32; 5],
    /// Per stage: its largest batch.
    pub batch_peak: [u32; 5],
}

const _: () = assert!(size_of::<AlignStatus>() == 256);
const _: () = assert!(align_of::<AlignStatus>() == 8);

impl AlignStatus {
    /// The `state` field, or the unknown wire value.
    pub fn state(&self) -> Result<AlignState, u32> {
        AlignState::try_from(self.state)
    }

    /// How long ago, on the clock [`monotonic_ns`](crate::monotonic_ns) at `now_ns`, the daemon
    /// published this status; `None` for a status without `publish_ns` (0) or from the future.
    pub fn age_ns(&self, now_ns: u64) -> Option<u64> {
        if self.publish_ns == 0 {
            return None;
        }
        now_ns.checked_sub(self.publish_ns)
    }

    /// How long the daemon had been running when it published this status, ns.
    pub fn uptime_ns(&self) -> u64 {
        self.publish_ns.saturating_sub(self.started_ns)
    }
}

impl Default for AlignStatus {
    /// An [`AlignState::Initialising`] status of the current layout version, all counters 0.
    fn default() -> Self {
        Self {
            layout_version: STATUS_LAYOUT_VERSION,
            state: AlignState::Initialising.into(),
            received: 0,
            accepted: 0,
            rejected_total: 0,
            rejected_non_finite: 0,
            rejected_out_of_range: 0,
            rejected_time_backwards: 0,
            rejected_bad_interval: 0,
            rejected_bad_layout: 0,
            gaps: 0,
            missing_samples: 0,
            published: 0,
            dropped: 0,
            restarts: 0,
            elapsed_s: 0.0,
            latency_p50_ns: 0,
            latency_p90_ns: 0,
            latency_p99_ns: 0,
            latency_max_ns: 0,
            latency_count: 0,
            publish_ns: 0,
            started_ns: 0,
            queue: [0; 5],
            queue_peak: [0; 5],
            batch: [0; 5],
            batch_peak: [0; 5],
        }
    }
}

#[cfg(test)]
mod tests {
    use core::mem::offset_of;

    use super::*;

    #[test]
    fn imu_sample_offsets() {
        assert_eq!(offset_of!(ImuSample, layout_version), 0);
        assert_eq!(offset_of!(ImuSample, kind), 4);
        assert_eq!(offset_of!(ImuSample, seq), 8);
        assert_eq!(offset_of!(ImuSample, t_ns), 16);
        assert_eq!(offset_of!(ImuSample, dt_ns), 24);
        assert_eq!(offset_of!(ImuSample, gyro), 32);
        assert_eq!(offset_of!(ImuSample, accel), 56);
        assert_eq!(offset_of!(ImuSample, send_ns), 80);
        assert_eq!(size_of::<ImuSample>(), 88);
    }

    #[test]
    fn attitude_sample_offsets() {
        assert_eq!(offset_of!(AttitudeSample, layout_version), 0);
        assert_eq!(offset_of!(AttitudeSample, state), 4);
        assert_eq!(offset_of!(AttitudeSample, seq), 8);
        assert_eq!(offset_of!(AttitudeSample, imu_seq), 16);
        assert_eq!(offset_of!(AttitudeSample, imu_t_ns), 24);
        assert_eq!(offset_of!(AttitudeSample, imu_send_ns), 32);
        assert_eq!(offset_of!(AttitudeSample, q_b_n), 40);
        assert_eq!(offset_of!(AttitudeSample, pitch_deg), 72);
        assert_eq!(offset_of!(AttitudeSample, roll_deg), 80);
        assert_eq!(offset_of!(AttitudeSample, yaw_deg), 88);
        assert_eq!(offset_of!(AttitudeSample, heading_deg), 96);
        assert_eq!(offset_of!(AttitudeSample, sigma_deg), 104);
        assert_eq!(offset_of!(AttitudeSample, elapsed_s), 128);
        assert_eq!(offset_of!(AttitudeSample, restarts), 136);
        assert_eq!(offset_of!(AttitudeSample, method), 140);
        assert_eq!(offset_of!(AttitudeSample, reserved), 156);
        assert_eq!(size_of::<AttitudeSample>(), 160);
    }

    #[test]
    fn align_status_offsets() {
        let u64_fields = [
            (offset_of!(AlignStatus, received), 8),
            (offset_of!(AlignStatus, accepted), 16),
            (offset_of!(AlignStatus, rejected_total), 24),
            (offset_of!(AlignStatus, rejected_non_finite), 32),
            (offset_of!(AlignStatus, rejected_out_of_range), 40),
            (offset_of!(AlignStatus, rejected_time_backwards), 48),
            (offset_of!(AlignStatus, rejected_bad_interval), 56),
            (offset_of!(AlignStatus, rejected_bad_layout), 64),
            (offset_of!(AlignStatus, gaps), 72),
            (offset_of!(AlignStatus, missing_samples), 80),
            (offset_of!(AlignStatus, published), 88),
            (offset_of!(AlignStatus, dropped), 96),
            (offset_of!(AlignStatus, restarts), 104),
            (offset_of!(AlignStatus, elapsed_s), 112),
            (offset_of!(AlignStatus, latency_p50_ns), 120),
            (offset_of!(AlignStatus, latency_p90_ns), 128),
            (offset_of!(AlignStatus, latency_p99_ns), 136),
            (offset_of!(AlignStatus, latency_max_ns), 144),
            (offset_of!(AlignStatus, latency_count), 152),
            (offset_of!(AlignStatus, publish_ns), 160),
            (offset_of!(AlignStatus, started_ns), 168),
        ];
        assert_eq!(offset_of!(AlignStatus, layout_version), 0);
        assert_eq!(offset_of!(AlignStatus, state), 4);
        for (actual, expected) in u64_fields {
            assert_eq!(actual, expected);
        }
        assert_eq!(offset_of!(AlignStatus, queue), 176);
        assert_eq!(offset_of!(AlignStatus, queue_peak), 196);
        assert_eq!(offset_of!(AlignStatus, batch), 216);
        assert_eq!(offset_of!(AlignStatus, batch_peak), 236);
        assert_eq!(size_of::<AlignStatus>(), 256);
        assert_eq!(align_of::<AlignStatus>(), 8);
    }

    #[test]
    fn status_age_and_uptime_come_from_the_daemon_clock() {
        let status = AlignStatus {
            publish_ns: 5_000,
            started_ns: 1_000,
            ..AlignStatus::default()
        };
        assert_eq!(status.age_ns(7_500), Some(2_500));
        assert_eq!(status.age_ns(4_000), None);
        assert_eq!(status.uptime_ns(), 4_000);
        assert_eq!(AlignStatus::default().age_ns(7_500), None);
    }

    #[test]
    fn enums_round_trip_and_reject_unknown_values() {
        for state in [
            AlignState::Initialising,
            AlignState::Coarse,
            AlignState::Aligned,
            AlignState::Fault,
        ] {
            assert_eq!(AlignState::try_from(u32::from(state)), Ok(state));
        }
        assert_eq!(AlignState::try_from(4), Err(4));
        assert_eq!(AlignState::Initialising.to_string(), "initialising");
        assert_eq!(AlignState::Fault.as_str(), "fault");

        for kind in [SampleKind::Rate, SampleKind::Increment] {
            assert_eq!(SampleKind::try_from(u32::from(kind)), Ok(kind));
        }
        assert_eq!(SampleKind::try_from(7), Err(7));
        let mut imu = ImuSample::new(SampleKind::Increment, 1, 2, 3, [0.0; 3], [0.0; 3]);
        assert_eq!(imu.kind(), Ok(SampleKind::Increment));
        imu.kind = 9;
        assert_eq!(imu.kind(), Err(9));
    }

    #[test]
    fn defaults_carry_the_layout_version_and_invalid_attitude() {
        assert_eq!(ImuSample::default().layout_version, IMU_LAYOUT_VERSION);
        let attitude = AttitudeSample::default();
        assert_eq!(attitude.layout_version, ATTITUDE_LAYOUT_VERSION);
        assert_eq!(attitude.state(), Ok(AlignState::Initialising));
        assert!(attitude.q_b_n.iter().all(|v| v.is_nan()));
        assert!(attitude.sigma_deg.iter().all(|v| v.is_nan()));
        assert!(attitude.yaw_deg.is_nan());
        assert_eq!(AlignStatus::default().layout_version, STATUS_LAYOUT_VERSION);
    }

    #[test]
    fn method_name_round_trips_and_rejects_bad_names() {
        let mut attitude = AttitudeSample::default();
        assert_eq!(attitude.method_name(), "");
        attitude.set_method("akf").unwrap();
        assert_eq!(attitude.method_name(), "akf");
        assert_eq!(&attitude.method[..4], b"akf\0");
        attitude.set_method("sixteen-chars-ok").unwrap();
        assert_eq!(attitude.method_name(), "sixteen-chars-ok");

        assert!(attitude.set_method("seventeen-chars-x").is_err());
        assert!(attitude.set_method("héllo").is_err());
        assert!(attitude.set_method("a\0b").is_err());
        assert_eq!(attitude.method_name(), "sixteen-chars-ok");

        attitude.method = *b"ok\xffjunk\0\0\0\0\0\0\0\0\0";
        assert_eq!(attitude.method_name(), "ok");
    }
}
