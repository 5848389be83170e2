//! A minimal INS consumer of the sins-align attitude stream.
//!
//! ```text
//! cargo run --release -p sins-align-client --example consumer -- [--prefix P] [--count N] [--timeout-s S]
//! ```
//!
//! Subscribes to `P/attitude` (event mode: sleeps until alignd notifies), prints each sample's
//! IMU sequence number, state, attitude (deg, body RFU → nav ENU; yaw counter-clockwise,
//! heading clockwise from north), 1σ and end-to-end latency, and exits 0 after `N` samples or
//! on SIGINT/SIGTERM. Exits 1 if no sample arrives for `S` seconds. An INS would take the
//! first `aligned` sample's `q_b_n` as its initial attitude.

use std::process::ExitCode;
use std::time::Duration;

use clap::Parser;
use sins_align_client::{
    monotonic_ns, AlignState, AttitudeSubscriber, WaitMode, ATTITUDE_LAYOUT_VERSION, DEFAULT_PREFIX,
};

/// Print attitude samples from alignd.
#[derive(Debug, Parser)]
struct Args {
    /// Service prefix P (alignd's --service-prefix).
    #[arg(long, default_value = DEFAULT_PREFIX)]
    prefix: String,
    /// Exit 0 after N samples.
    #[arg(long, default_value_t = 10)]
    count: u64,
    /// Exit 1 when no sample arrives for S seconds.
    #[arg(long, default_value_t = 10.0)]
    timeout_s: f64,
}

fn main() -> ExitCode {
    match run(Args::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("consumer: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(args: Args) -> anyhow::Result<()> {
    let timeout = Duration::try_from_secs_f64(args.timeout_s)?;
    let mut attitude = AttitudeSubscriber::open(&args.prefix, WaitMode::Event)?;
    let mut received = 0;
    while received < args.count {
        let sample = match attitude.recv_timeout(timeout) {
            Ok(Some(sample)) => sample,
            Ok(None) => anyhow::bail!(
                "no attitude on {} for {timeout:?} (after {received} samples); is alignd running?",
                attitude.service_name()
            ),
            Err(e) if e.is_interrupted() => break,
            Err(e) => return Err(e.into()),
        };
        anyhow::ensure!(
            sample.layout_version == ATTITUDE_LAYOUT_VERSION,
            "attitude layout_version {} (this consumer reads {ATTITUDE_LAYOUT_VERSION})",
            sample.layout_version
        );
        let latency_us = monotonic_ns().saturating_sub(sample.imu_send_ns) as f64 / 1e3;
        match sample.state() {
            Ok(AlignState::Initialising) | Ok(AlignState::Fault) | Err(_) => println!(
                "imu_seq={} state={} (no attitude yet) latency_us={latency_us:.1}",
                sample.imu_seq,
                sample.state().map_or("unknown", AlignState::as_str),
            ),
            Ok(state) => println!(
                "imu_seq={} state={state} pitch={:.4} roll={:.4} heading={:.4} deg \
                 sigma_yaw={:.4} deg q_b_n={:?} latency_us={latency_us:.1}",
                sample.imu_seq,
                sample.pitch_deg,
                sample.roll_deg,
                sample.heading_deg,
                sample.sigma_deg[2],
                sample.q_b_n,
            ),
        }
        received += 1;
    }
    if attitude.lost() > 0 {
        eprintln!("consumer: {} samples lost (sequence gaps)", attitude.lost());
    }
    Ok(())
}
