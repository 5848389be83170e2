//! `alignd`: the SINS coarse-alignment daemon. Subscribes to `P/imu`, publishes one attitude
//! answer per accepted IMU sample on `P/attitude` and the counters on `P/status` about once a
//! second, restarts on request (`P/control`).
//!
//! This file only parses the command line and wires the library's modules together
//! (`alignd::config`, `alignd::pipeline`, `alignd::ingest`, `alignd::publish`).

use std::io::{IsTerminal, Write};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::Context;
use clap::{Parser, Subcommand};
use sins_align::io::recording::Site;
use sins_align_client::WaitMode;
use tracing::info;
use tracing_subscriber::EnvFilter;

use alignd::config::Config;
use alignd::{ingest, pipeline, publish};
use sins_align::ranges::{HEIGHT_M, LATITUDE_DEG, RATE_HZ};

/// SINS inertial-frame coarse alignment served over iceoryx2.
#[derive(Debug, Parser)]
#[command(name = "alignd", version)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run the daemon until SIGINT or SIGTERM (exit 0 after draining the pipeline).
    Run(RunArgs),
    /// Print the default configuration as commented TOML.
    PrintConfig,
}

#[derive(Debug, clap::Args)]
struct RunArgs {
    /// TOML configuration (see `alignd print-config`); flags override its values.
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    #[arg(long, value_name = "DEG", allow_hyphen_values = true, value_parser = LATITUDE_DEG.parser(),
          help = LATITUDE_DEG.help("Latitude of the site, deg north; required here or as [site] latitude_deg in the configuration"))]
    latitude: Option<f64>,
    #[arg(long, value_name = "M", allow_hyphen_values = true, value_parser = HEIGHT_M.parser(),
          help = HEIGHT_M.help("Height of the site, m (default: the configuration's, else 0)"))]
    height: Option<f64>,
    #[arg(long, value_name = "HZ", value_parser = RATE_HZ.parser(),
          help = RATE_HZ.help("IMU rate, Hz (default: the configuration's, else learned from the first samples)"))]
    rate: Option<f64>,
    /// Alignment method (see `sins-align methods`).
    #[arg(long, value_name = "M")]
    method: Option<String>,
    /// Service prefix P: P/imu, P/attitude, P/status, P/control.
    #[arg(long, value_name = "P", value_parser = sins_align_client::parse_prefix)]
    service_prefix: Option<String>,
    /// Take what waits in P/imu as one batch, notify P/attitude once per batch; a backlog's axes
    /// run on two worker threads when that pays.
    #[arg(long)]
    parallel_axes: bool,
    /// Spin on P/imu instead of sleeping until notified: lowest latency, one core at 100 %.
    #[arg(long)]
    busy_poll: bool,
    /// Record every published attitude sample into this file.
    #[arg(long, value_name = "FILE.bin")]
    record_attitude: Option<PathBuf>,
}

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("info")),
        )
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .with_thread_names(true)
        .init();
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            let _ = writeln!(std::io::stderr(), "alignd: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::PrintConfig => {
            print!("{}", Config::default().to_commented_toml()?);
            Ok(())
        }
        Command::Run(args) => serve(configure(args)?),
    }
}

/// The file (or the defaults), then the flags.
fn configure(args: RunArgs) -> anyhow::Result<Config> {
    let mut config = match &args.config {
        Some(path) => Config::from_file(path)?,
        None => Config::default(),
    };
    let alignment = &mut config.alignment;
    if let Some(latitude) = args.latitude {
        alignment.site.latitude_deg = Some(latitude);
    }
    if let Some(height) = args.height {
        alignment.site.height_m = Some(height);
    }
    if let Some(rate) = args.rate {
        alignment.input.rate_hz = Some(rate);
    }
    if let Some(method) = args.method {
        if method != alignment.method.name() {
            alignment.method = sins_align::MethodConfig::by_name(&method)?;
        }
    }
    let daemon = &mut config.daemon;
    if let Some(prefix) = args.service_prefix {
        daemon.service.prefix = prefix;
    }
    daemon.pipeline.parallel_axes |= args.parallel_axes;
    daemon.pipeline.busy_poll |= args.busy_poll;
    if let Some(path) = args.record_attitude {
        daemon.record.attitude = Some(path);
    }
    config.validate().context("invalid configuration")?;
    Ok(config)
}

fn serve(config: Config) -> anyhow::Result<()> {
    let (alignment, daemon) = (&config.alignment, &config.daemon);
    let prefix = daemon.service.prefix.clone();
    let method = alignment.method.name();
    let settings = pipeline::Settings {
        method: pipeline::Method {
            config: alignment.clone(),
        },
        parallel_axes: daemon.pipeline.parallel_axes,
        queue_capacity: daemon.pipeline.queue_capacity,
    };
    let ingest = ingest::Settings {
        prefix: prefix.clone(),
        input: alignment.input,
        status_interval: Duration::from_secs_f64(daemon.status.interval_s),
        wait: if daemon.pipeline.busy_poll {
            WaitMode::BusyPoll
        } else {
            WaitMode::Event
        },
    };
    let latitude_deg = alignment.latitude_deg()?;
    let publish = publish::Settings {
        prefix: prefix.clone(),
        method: method.to_owned(),
        policy: alignment.aligned_rule()?,
        record: daemon.record.attitude.clone(),
        site: Site {
            latitude_deg,
            height_m: alignment.site.height_m.unwrap_or(0.0),
            text: alignment.site.name.clone(),
        },
        rate_hz: alignment.input.rate_hz.unwrap_or(0.0),
        notify: if daemon.pipeline.parallel_axes {
            publish::Notify::PerBatch
        } else {
            publish::Notify::EachAnswer
        },
    };
    info!(
        prefix,
        method,
        latitude_deg,
        height_m = alignment.site.height_m.unwrap_or(0.0),
        rate_hz = ?alignment.input.rate_hz,
        parallel_axes = daemon.pipeline.parallel_axes,
        busy_poll = daemon.pipeline.busy_poll,
        "alignd starting"
    );
    // Load iceoryx2's global config once, here, quietly (no "No config file was loaded"
    // warning): the stage threads would otherwise race to do it.
    sins_align_client::iceoryx2_config();
    clean_up_dead_nodes()?;
    pipeline::run(
        &settings,
        |out| ingest::serve(&ingest, out),
        || publish::Publish::open(&publish),
    )?;
    info!("alignd stopped cleanly");
    Ok(())
}

/// Removes the iceoryx2 resources of processes that died without releasing them (a previous
/// alignd killed with SIGKILL, a crashed replay or consumer), so that this alignd can take the
/// single `P/attitude` and `P/status` publisher slots again and the services' port counts are
/// right. Subscribers of the dead alignd stay connected to the services and receive from this
/// one. The ingest stage repeats the cleanup once per status interval.
fn clean_up_dead_nodes() -> anyhow::Result<()> {
    use iceoryx2::node::NodeView;
    use iceoryx2::prelude::*;
    let node = sins_align_client::create_node("alignd-cleanup")?;
    let mut dead = Vec::new();
    let listed = Node::<ipc::Service>::list(node.config(), |state| {
        if let NodeState::Dead(view) = state {
            let name = view
                .details()
                .as_ref()
                .map(|d| d.name().to_string())
                .unwrap_or_else(|| "?".into());
            dead.push(format!("{name} ({:?})", view.id()));
        }
        CallbackProgression::Continue
    });
    if let Err(e) = listed {
        tracing::warn!("cannot list iceoryx2 nodes: {e:?}");
    }
    let cleanup = node.try_cleanup_dead_nodes();
    if !dead.is_empty() || cleanup.cleanups > 0 || cleanup.failed_cleanups > 0 {
        tracing::warn!(
            cleanups = cleanup.cleanups,
            failed = cleanup.failed_cleanups,
            "removed the iceoryx2 resources of {} dead node(s): {}",
            dead.len(),
            dead.join(", ")
        );
    }
    Ok(())
}
