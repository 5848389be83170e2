//! # sins-align-client
//!
//! The IPC contract of the sins-align streaming service and typed iceoryx2 ports for both sides
//! of it: the alignment daemon `alignd`, the IMU sources (sensor driver, `sensor-replay`) and
//! consumers such as the `align-client` CLI.
//!
//! ```text
//!  sensor / sensor-replay ──P/imu──▶ alignd ──P/attitude──▶ consumers (align-client watch, ...)
//!                                      │   ──P/status────▶ consumers (align-client status)
//!                                      ◀──P/control─────── align-client restart
//! ```
//!
//! ## Design
//!
//! * **Wire types** ([`wire`]) are `#[repr(C)]`, pointer-free and fixed-size, so iceoryx2 moves
//!   them through shared memory without serialisation and C, C++ or Python (`ctypes`) peers can
//!   read them. Each begins with `layout_version: u32` and has an explicit iceoryx2 type name
//!   (`sins_align::ImuSample`, `sins_align::AttitudeSample`, `sins_align::AlignStatus`);
//!   iceoryx2 itself refuses a peer whose name, size or alignment differ.
//! * **Services and QoS** ([`services`]) live in one place. Every side calls the same
//!   `open_or_create_*` helper with the same constants, so whoever starts first creates the
//!   service with the right buffer sizes. A service another process created with less is
//!   opened as it is when it can work (each port's `qos_mismatches()` lists what it lacks, for
//!   a warning) and refused with [`ClientError::IncompatibleService`] when it cannot.
//! * **Ports** follow iceoryx2's examples: a publisher sends, then notifies the same-named event
//!   service (`alignd --parallel-axes` sends a batch of answers, then notifies once); a
//!   subscriber in [`WaitMode::Event`] sleeps in a WaitSet attached to that event's listener and,
//!   once woken, takes every sample waiting, or spins on `receive()` in [`WaitMode::BusyPoll`]
//!   for the lowest latency.
//!   All ports use `ipc::Service` and are therefore `!Send`: create them on the thread that uses
//!   them.
//! * **iceoryx2's configuration** is looked up once, quietly ([`iceoryx2_config`]): no process
//!   prints iceoryx2's "No config file was loaded" warning; a config file, where there is one,
//!   is used as iceoryx2 uses it.
//! * **Nodes**: `open(prefix, ..)` creates a node named [`DEFAULT_NODE_NAME`];
//!   `open_with_node(&node, prefix, ..)` shares one caller-made node (see [`create_node`], or
//!   build one with iceoryx2's `NodeBuilder`, e.g. with `SignalHandlingMode::Disabled` for a
//!   daemon that owns its signals). Ports keep what they need of the node alive themselves.
//!
//! ## Services (prefix `P`, default [`DEFAULT_PREFIX`] = `"sins-align"`)
//!
//! A prefix is one or more names of ASCII letters, digits, `-`, `_` and `.` separated by `/`, at
//! most [`services::MAX_PREFIX_LEN`] (246) bytes; every `open*` checks it with
//! [`validate_prefix`], and binaries check their `--service-prefix` with [`parse_prefix`].
//!
//! | service      | pattern        | payload          | publishers | subscribers | history | buffer | safe overflow |
//! |--------------|----------------|------------------|-----------:|------------:|--------:|-------:|---------------|
//! | `P/imu`      | pub/sub, event | [`ImuSample`]    |          2 |           8 |       0 |   4096 | yes           |
//! | `P/attitude` | pub/sub, event | [`AttitudeSample`] |        1 |           8 |       0 |   4096 | yes           |
//! | `P/status`   | pub/sub, event | [`AlignStatus`]  |          1 |           8 |       1 |     16 | yes           |
//! | `P/control`  | event          | [`RESTART_EVENT`] = 1 |     — |           — |       — |      — | —             |
//!
//! A 4096-sample buffer is about 20 s of IMU at 200 Hz. With safe overflow a subscriber that
//! falls further behind loses its *oldest* samples (the publisher never blocks); subscribers
//! detect that from gaps in `seq` and report it as [`Subscriber::lost`]. Inside the client
//! nothing is dropped: each call drains everything iceoryx2 holds into a queue first.
//!
//! ## Byte layouts
//!
//! Host byte order, alignment 8, no implicit padding; the full tables with units are on each
//! type. Body frame RFU (right, forward, up), navigation frame ENU.
//!
//! [`ImuSample`], 88 bytes:
//!
//! | offset | field | type | | offset | field | type |
//! |---:|---|---|---|---:|---|---|
//! | 0 | `layout_version` | u32 | | 24 | `dt_ns` | u64 |
//! | 4 | `kind` ([`SampleKind`]) | u32 | | 32 | `gyro` | [f64; 3] |
//! | 8 | `seq` | u64 | | 56 | `accel` | [f64; 3] |
//! | 16 | `t_ns` | u64 | | 80 | `send_ns` | u64 |
//!
//! [`AttitudeSample`], 160 bytes:
//!
//! | offset | field | type | | offset | field | type |
//! |---:|---|---|---|---:|---|---|
//! | 0 | `layout_version` | u32 | | 80 | `roll_deg` | f64 |
//! | 4 | `state` ([`AlignState`]) | u32 | | 88 | `yaw_deg` | f64 |
//! | 8 | `seq` | u64 | | 96 | `heading_deg` | f64 |
//! | 16 | `imu_seq` | u64 | | 104 | `sigma_deg` | [f64; 3] |
//! | 24 | `imu_t_ns` | u64 | | 128 | `elapsed_s` | f64 |
//! | 32 | `imu_send_ns` | u64 | | 136 | `restarts` | u32 |
//! | 40 | `q_b_n` (w, x, y, z) | [f64; 4] | | 140 | `method` | [u8; 16] |
//! | 72 | `pitch_deg` | f64 | | 156 | `reserved` | [u8; 4] |
//!
//! [`AlignStatus`] (layout version 3), 256 bytes: `layout_version` u32 @0, `state` u32 @4, then u64 counters
//! `received` @8, `accepted` @16, `rejected_total` @24, `rejected_non_finite` @32,
//! `rejected_out_of_range` @40, `rejected_time_backwards` @48, `rejected_bad_interval` @56,
//! `rejected_bad_layout` @64, `gaps` @72, `missing_samples` @80, `published` @88, `dropped` @96,
//! `restarts` @104, `elapsed_s` f64 @112, then u64 `latency_p50_ns` @120, `latency_p90_ns` @128,
//! `latency_p99_ns` @136, `latency_max_ns` @144, `latency_count` @152, then the daemon's
//! `CLOCK_MONOTONIC` in ns: `publish_ns` @160 (when it published this status) and `started_ns`
//! @168 (when it started), then the pipeline's load as `[u32; 5]` arrays indexed by stage
//! ([`PIPELINE_STAGES`]: ingest, mechanisation, axes, solve, publish): `queue` @176,
//! `queue_peak` @196, `batch` @216, `batch_peak` @236.
//!
//! ## Latency
//!
//! [`ImuPublisher::publish`] stamps `send_ns` with [`monotonic_ns`] (`CLOCK_MONOTONIC`, one
//! clock for all processes on the machine); `alignd` echoes it as `imu_send_ns`, so a consumer's
//! `monotonic_ns() - imu_send_ns` is the end-to-end latency IMU publish → attitude receive.
//!
//! ## Signals
//!
//! With iceoryx2's default `SignalHandlingMode::HandleTerminationRequests`, SIGINT and SIGTERM
//! end a subscriber's wait with [`ClientError::Interrupted`] ([`ClientError::is_interrupted`]),
//! in both wait modes, so a binary can exit cleanly.
//!
//! ## Example
//!
//! ```no_run
//! use std::time::Duration;
//! use sins_align_client::{AttitudeSubscriber, WaitMode, DEFAULT_PREFIX};
//!
//! # fn main() -> Result<(), sins_align_client::ClientError> {
//! let mut attitude = AttitudeSubscriber::open(DEFAULT_PREFIX, WaitMode::Event)?;
//! loop {
//!     match attitude.recv_timeout(Duration::from_secs(1)) {
//!         Ok(Some(sample)) => println!("{} yaw {:.3} deg", sample.seq, sample.yaw_deg),
//!         Ok(None) => println!("no attitude for 1 s"),
//!         Err(e) if e.is_interrupted() => return Ok(()),
//!         Err(e) => return Err(e),
//!     }
//! }
//! # }
//! ```

pub mod services;
pub mod wire;

mod clock;
mod control;
mod error;
mod publisher;
mod subscriber;

use iceoryx2::prelude::*;

pub use clock::monotonic_ns;
pub use control::{request_restart, ControlListener};
pub use error::ClientError;
pub use publisher::{AttitudePublisher, ImuPublisher, StatusPublisher};
pub use services::{
    parse_prefix, validate_prefix, InvalidPrefix, Mismatch, DEFAULT_PREFIX, RESTART_EVENT,
};
pub use subscriber::{AttitudeSubscriber, ImuSubscriber, StatusSubscriber, Subscriber, WaitMode};
pub use wire::{
    AlignState, AlignStatus, AttitudeSample, ImuSample, SampleKind, ATTITUDE_LAYOUT_VERSION,
    IMU_LAYOUT_VERSION, PIPELINE_STAGES, STATUS_LAYOUT_VERSION,
};

/// Node name used by the `open(..)` constructors and [`request_restart`].
pub const DEFAULT_NODE_NAME: &str = "sins-align-client";

/// iceoryx2's global configuration, loaded once, without iceoryx2's warning "No config file was
/// loaded, a config with default values will be used".
///
/// The first time a process asks, iceoryx2 looks for `./config/iceoryx2.toml` (relative to the
/// working directory), `$HOME/.config/iceoryx2/iceoryx2.toml` and `/etc/iceoryx2/iceoryx2.toml`,
/// loads the first it finds, and warns when there is none: the usual case, since iceoryx2's
/// defaults are what every process of this project uses. That one lookup runs here at log
/// level Error; then the level is iceoryx2's default, Info. `IOX2_LOG_LEVEL` (trace, debug,
/// info, warn, error, fatal) overrides both, e.g. `IOX2_LOG_LEVEL=debug` shows the lookup.
/// A config file that exists is loaded as iceoryx2 loads it.
///
/// [`create_node`], and so every `open` of this crate, calls it first; a binary that reads the
/// configuration before it makes a node calls this instead of `Config::global_config()`.
pub fn iceoryx2_config() -> &'static Config {
    static LOOKUP: std::sync::Once = std::sync::Once::new();
    LOOKUP.call_once(|| {
        set_log_level_from_env_or(LogLevel::Error);
        Config::global_config();
        set_log_level_from_env_or(LogLevel::Info);
    });
    Config::global_config()
}

/// Creates an `ipc` node named `name` (e.g. `"alignd"`, `"align-client"`) with iceoryx2's
/// defaults ([`iceoryx2_config`]), to share between several ports via their `open_with_node`
/// constructors.
pub fn create_node(name: &str) -> Result<Node<ipc::Service>, ClientError> {
    iceoryx2_config();
    let node_name = NodeName::new(name).map_err(|source| ClientError::NodeName {
        node: name.to_owned(),
        source,
    })?;
    NodeBuilder::new()
        .name(&node_name)
        .create::<ipc::Service>()
        .map_err(|source| ClientError::CreateNode {
            node: name.to_owned(),
            source,
        })
}
