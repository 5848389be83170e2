//! `align-echo`: the latency floor of `alignd`. Subscribes to `P/imu` and answers every sample on
//! `P/attitude` with an `AttitudeSample` that echoes its `seq`, `t_ns` and `send_ns`, doing no
//! alignment work, so that a benchmark can measure the same two iceoryx2 hops (IMU in, attitude
//! out) with nothing between them (`benches/latency.rs`). Exits 0 on SIGINT/SIGTERM.

use std::io::{self, Write};
use std::process::ExitCode;
use std::time::Duration;

use clap::Parser;
use sins_align_client::{
    create_node, AttitudePublisher, AttitudeSample, ImuSubscriber, WaitMode, DEFAULT_PREFIX,
};

/// Echo every IMU sample as an attitude sample (no alignment): the raw iceoryx2 floor.
#[derive(Debug, Parser)]
#[command(name = "align-echo", version)]
struct Cli {
    /// Service prefix P: reads P/imu, writes P/attitude.
    #[arg(long, value_name = "P", default_value = DEFAULT_PREFIX)]
    service_prefix: String,
    /// Spin on the IMU subscriber instead of sleeping until notified (one core at 100 %).
    #[arg(long)]
    busy_poll: bool,
}

fn main() -> ExitCode {
    match run(&Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            let _ = writeln!(io::stderr(), "align-echo: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: &Cli) -> anyhow::Result<()> {
    let mode = if cli.busy_poll {
        WaitMode::BusyPoll
    } else {
        WaitMode::Event
    };
    let node = create_node("align-echo")?;
    let mut imu = ImuSubscriber::open_with_node(&node, &cli.service_prefix, mode)?;
    let mut attitude = AttitudePublisher::open_with_node(&node, &cli.service_prefix)?;
    // The benchmark waits for this line before it starts sending.
    writeln!(
        io::stderr(),
        "align-echo ready: {} -> {}",
        imu.service_name(),
        attitude.service_name()
    )?;
    loop {
        match imu.recv_timeout(Duration::MAX) {
            Ok(Some(sample)) => {
                attitude.publish(AttitudeSample {
                    imu_seq: sample.seq,
                    imu_t_ns: sample.t_ns,
                    imu_send_ns: sample.send_ns,
                    ..AttitudeSample::default()
                })?;
            }
            Ok(None) => {}
            Err(e) if e.is_interrupted() => return Ok(()),
            Err(e) => return Err(e.into()),
        }
    }
}
