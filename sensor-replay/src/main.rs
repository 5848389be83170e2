//! `sensor-replay`: play IMU data into `P/imu` (from a CSV, a recording or the simulator), or
//! record a live `P/imu` stream into a recording.
//!
//! ```text
//! sensor-replay play --input FILE [--format csv|psins|psins-imu|bin] [--body-frame rfu|frd|flu]
//!                    [--gyro-unit rad/s|deg/s|deg/h] [--accel-unit m/s2|g] [--speed 1|N|max] [--service-prefix P]
//! sensor-replay play --scenario NAME [--duration S] [--seed N] [--speed 1|N|max]
//!                    [--inject nan@K,gap@K:N,...] [--from K]
//! sensor-replay record --service-prefix P --out FILE.bin [--count N] [--duration-s S]
//! ```

mod inject;
mod play;
mod record;
mod source;

use std::io::{IsTerminal, Write};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use clap::{Args, Parser, Subcommand};
use sins_align::frames::BodyFrame;
use sins_align::io::recording::Site;
use sins_align::io::{AccelUnit, GyroUnit, ImuConvention, ImuFormat};
use sins_align::ranges::{Range, HEIGHT_M, LATITUDE_DEG, TIME_S};
use sins_align_client::DEFAULT_PREFIX;

/// Length of a simulated replay (a stream may be short: warm-ups, tests).
static REPLAY_S: Range = Range {
    what: "replay length",
    min: 0.01,
    max: 86_400.0,
    unit: "s",
};

/// A wait for another process.
static WAIT_S: Range = Range {
    what: "wait",
    min: 0.001,
    max: 3600.0,
    unit: "s",
};
use tracing_subscriber::EnvFilter;

use crate::play::Speed;

/// Replay or record the IMU stream of the sins-align alignment service (iceoryx2).
#[derive(Debug, Parser)]
#[command(name = "sensor-replay", version)]
struct Cli {
    /// Service prefix P: samples go to (or come from) P/imu.
    #[arg(long, global = true, value_name = "P", default_value = DEFAULT_PREFIX, value_parser = sins_align_client::parse_prefix)]
    service_prefix: String,

    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Publish samples on P/imu paced by their timestamps; prints a summary line at the end.
    Play(PlayArgs),
    /// Record P/imu into a recording until --count, --duration-s or SIGINT/SIGTERM.
    Record(RecordArgs),
}

#[derive(Debug, Args)]
#[group(id = "source", required = true, multiple = false)]
struct SourceArgs {
    /// IMU file: CSV (see `sins-align simulate`), PSINS `[wm vm t]` matrix, PSINS compact log
    /// (.imu) or a recording made by `sensor-replay record`; read as `sins-align align` reads it.
    #[arg(long, value_name = "FILE")]
    input: Option<PathBuf>,
    /// Generate the samples with the simulator: static, sway, sway-linear, sway-heavy, or sea (a
    /// random sea state drawn from --seed, as `sins-align simulate --scenario sea` draws it).
    #[arg(long, value_name = "NAME")]
    scenario: Option<String>,
}

/// How an `--input` file is laid out and logged (the flags of `sins-align align`).
#[derive(Debug, Args)]
struct FileArgs {
    /// The input's format (default: detected: the recording magic is bin, a PSINS SIMU comment
    /// or six numbers on the first data line psins-imu, another line of numbers psins, else csv).
    #[arg(
        long,
        value_name = "csv|psins|psins-imu|bin",
        conflicts_with = "scenario"
    )]
    format: Option<ImuFormat>,
    /// The axes the IMU's gyro and accelerometer columns are logged in (csv, psins, psins-imu).
    #[arg(
        long,
        value_name = "rfu|frd|flu",
        conflicts_with = "scenario",
        default_value = "rfu"
    )]
    body_frame: BodyFrame,
    /// The gyro columns' unit (csv, psins); for increments the same unit times s: rad/s = rad,
    /// deg/s = deg, deg/h = arcsec.
    #[arg(
        long,
        value_name = "rad/s|deg/s|deg/h",
        conflicts_with = "scenario",
        default_value = "rad/s"
    )]
    gyro_unit: GyroUnit,
    /// The accelerometer columns' unit (csv, psins), g = 9.80665 m/s²; for increments the same
    /// unit times s (m/s, g·s).
    #[arg(
        long,
        value_name = "m/s2|g",
        conflicts_with = "scenario",
        default_value = "m/s2"
    )]
    accel_unit: AccelUnit,
}

#[derive(Debug, Args)]
struct PlayArgs {
    #[command(flatten)]
    source: SourceArgs,
    #[command(flatten)]
    file: FileArgs,
    #[arg(long, value_name = "S", requires = "scenario", value_parser = REPLAY_S.parser(),
          help = REPLAY_S.help("With --scenario: length of the run, s (default: the scenario's 600 s)"))]
    duration: Option<f64>,
    /// With --scenario: noise seed (and, for sea, the seed of the sea state).
    #[arg(long, value_name = "N", default_value_t = 1, requires = "scenario")]
    seed: u64,
    /// 1 = real time, N = N times faster, max = as fast as alignd answers.
    #[arg(long, value_name = "1|N|max", default_value = "1")]
    speed: Speed,
    #[arg(long, value_name = "S", default_value_t = 10.0, value_parser = WAIT_S.parser(),
          help = WAIT_S.help("Wait at most this long for subscribers on P/imu before sending, s"))]
    wait_subscriber_s: f64,
    /// Subscribers on P/imu to wait for (e.g. 2 for alignd plus a recorder).
    #[arg(long, value_name = "N", default_value_t = 1)]
    min_subscribers: usize,
    /// Most samples sent but not yet answered by alignd on P/attitude (flow control; keep it
    /// below the P/imu subscriber buffer of 4096).
    #[arg(long, value_name = "N", default_value_t = 2048, value_parser = clap::value_parser!(u64).range(1..))]
    max_in_flight: u64,
    #[arg(long, value_name = "S", default_value_t = 5.0, value_parser = WAIT_S.parser(),
          help = WAIT_S.help("Fail if alignd answers nothing for this long while the window is full, s"))]
    answer_timeout_s: f64,
    /// Inject faults at source sample index K (comma-separated, repeatable): nan@K, inf@K,
    /// spike@K, backwards@K, repeat@K, future@K, interval@K, layout@K, gap@K:N (N samples not sent),
    /// timegap@K:N (not sent, seq kept contiguous).
    #[arg(long, value_name = "SPEC")]
    inject: Vec<String>,
    /// Start at source sample index K, keeping the source's seq and times (resume a stream
    /// after a crashed replay).
    #[arg(long, value_name = "K", default_value_t = 0)]
    from: usize,
}

#[derive(Debug, Args)]
struct RecordArgs {
    /// The recording to write.
    #[arg(long, value_name = "FILE.bin")]
    out: PathBuf,
    /// Stop after N samples.
    #[arg(long, value_name = "N")]
    count: Option<u64>,
    #[arg(long, value_name = "S", value_parser = TIME_S.parser(), help = TIME_S.help("Stop after S seconds"))]
    duration_s: Option<f64>,
    #[arg(long, value_name = "DEG", allow_hyphen_values = true, value_parser = LATITUDE_DEG.parser(),
          help = LATITUDE_DEG.help("Site latitude for the header, deg (default: unknown, written as NaN)"))]
    latitude: Option<f64>,
    #[arg(long, value_name = "M", allow_hyphen_values = true, value_parser = HEIGHT_M.parser(),
          help = HEIGHT_M.help("Site height for the header, m (default: unknown, written as NaN)"))]
    height: Option<f64>,
    /// Site description for the header.
    #[arg(long, value_name = "TEXT", default_value = "")]
    site: String,
}

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("info")),
        )
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .init();
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            let _ = writeln!(std::io::stderr(), "sensor-replay: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn seconds(what: &str, s: f64) -> anyhow::Result<Duration> {
    Duration::try_from_secs_f64(s).map_err(|e| anyhow::anyhow!("{what} = {s} s: {e}"))
}

fn run(cli: Cli) -> anyhow::Result<()> {
    let prefix = cli.service_prefix;
    match cli.command {
        Command::Play(args) => {
            let samples = match (&args.source.input, &args.source.scenario) {
                (Some(path), _) => {
                    let convention = ImuConvention {
                        body_frame: args.file.body_frame,
                        gyro_unit: args.file.gyro_unit,
                        accel_unit: args.file.accel_unit,
                    };
                    source::from_file(path, args.file.format, convention)?
                }
                (None, Some(name)) => source::from_scenario(name, args.duration, args.seed)?,
                (None, None) => anyhow::bail!("give --input or --scenario"),
            };
            let faults = inject::parse(&args.inject)?;
            let samples = if faults.is_empty() && args.from == 0 {
                samples
            } else {
                if !faults.is_empty() {
                    tracing::warn!(?faults, "injecting faults");
                }
                inject::apply(&samples, &faults, args.from)?
            };
            let options = play::Options {
                prefix,
                speed: args.speed,
                wait_subscriber: seconds("--wait-subscriber-s", args.wait_subscriber_s)?,
                min_subscribers: args.min_subscribers,
                max_in_flight: args.max_in_flight,
                answer_timeout: seconds("--answer-timeout-s", args.answer_timeout_s)?,
            };
            let summary = play::play(&samples, &options)?;
            writeln!(std::io::stdout(), "{}", summary.line())?;
            if summary.all_rejected() {
                anyhow::bail!(
                    "alignd rejected all {} samples (`align-client --service-prefix {} status` \
                     counts them by reason; a wrong rate, units or time stamps?)",
                    summary.sent,
                    options.prefix
                );
            }
            Ok(())
        }
        Command::Record(args) => {
            let options = record::Options {
                prefix,
                out: args.out,
                count: args.count,
                duration: args
                    .duration_s
                    .map(|s| seconds("--duration-s", s))
                    .transpose()?,
                site: Site {
                    latitude_deg: args.latitude.unwrap_or(f64::NAN),
                    height_m: args.height.unwrap_or(f64::NAN),
                    text: args.site,
                },
            };
            let summary = record::record(&options)?;
            writeln!(
                std::io::stdout(),
                "sensor-replay: recorded {} samples into {} in {:.3} s, lost {} (sequence gaps), skipped {} (unknown layout or kind)",
                summary.recorded,
                options.out.display(),
                summary.duration.as_secs_f64(),
                summary.lost,
                summary.skipped
            )?;
            Ok(())
        }
    }
}
