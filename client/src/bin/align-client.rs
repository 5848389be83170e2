//! `align-client`: watch the attitude stream, read the daemon's status, request a restart.

use std::io::{self, Write};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{anyhow, bail};
use clap::{Parser, Subcommand};
use sins_align_client::services::{control_service, imu_service, Topic};
use sins_align_client::{
    monotonic_ns, parse_prefix, request_restart, AlignState, AlignStatus, AttitudeSample,
    AttitudeSubscriber, Mismatch, StatusSubscriber, Subscriber, WaitMode, ATTITUDE_LAYOUT_VERSION,
    DEFAULT_PREFIX, PIPELINE_STAGES, STATUS_LAYOUT_VERSION,
};

/// Client of the sins-align alignment daemon (alignd) over iceoryx2.
#[derive(Debug, Parser)]
#[command(name = "align-client", version)]
struct Cli {
    /// Service prefix P: the services are P/imu, P/attitude, P/status and P/control. Names of
    /// ASCII letters, digits, '-', '_' and '.', separated by '/', at most 246 bytes.
    #[arg(long, global = true, value_name = "P", default_value = DEFAULT_PREFIX,
          value_parser = parse_prefix)]
    service_prefix: String,

    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Print every attitude sample as it arrives, one line each. Exits 0 after --count samples
    /// or on SIGINT/SIGTERM, 1 after --timeout-s without a sample.
    Watch {
        /// Exit after N samples.
        #[arg(long, value_name = "N")]
        count: Option<u64>,
        /// Spin on the subscriber instead of sleeping until notified (one core at 100 %).
        #[arg(long)]
        busy_poll: bool,
        /// Fail (exit 1) when no sample arrives for S seconds; default: wait forever.
        #[arg(long, value_name = "S", value_parser = parse_seconds)]
        timeout_s: Option<Duration>,
        /// Print `t,pitch_deg,roll_deg,yaw_deg,heading_deg,qw,qx,qy,qz,status` with a header,
        /// t = imu_t_ns / 1e9 s, every value at full (shortest round-trip) precision.
        #[arg(long)]
        csv: bool,
    },
    /// Print every status (counters and latency percentiles) as it arrives, one line each.
    /// Exits 0 after --count statuses or on SIGINT/SIGTERM, 1 after --timeout-s without a
    /// current status (no alignd).
    Status {
        /// Exit after N statuses.
        #[arg(long, value_name = "N")]
        count: Option<u64>,
        /// Fail (exit 1) when no current status arrives for S seconds.
        #[arg(long, value_name = "S", value_parser = parse_seconds, default_value = "5")]
        timeout_s: Duration,
        /// Skip a status published more than S seconds ago (3 status intervals at alignd's
        /// default status.interval_s = 1): it is a previous or hung alignd's last word.
        #[arg(long, value_name = "S", value_parser = parse_seconds, default_value = "3")]
        max_age_s: Duration,
    },
    /// Ask alignd to restart the alignment. Fails when no alignd listens on P/control.
    Restart,
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        // `align-client watch | head`: the reader is gone, which is not our failure.
        Err(e) if is_broken_pipe(&e) => ExitCode::SUCCESS,
        Err(e) => {
            let _ = writeln!(io::stderr(), "align-client: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> anyhow::Result<()> {
    let prefix = cli.service_prefix.as_str();
    match cli.command {
        Command::Watch {
            count,
            busy_poll,
            timeout_s,
            csv,
        } => {
            let mode = if busy_poll {
                WaitMode::BusyPoll
            } else {
                WaitMode::Event
            };
            let mut attitude = AttitudeSubscriber::open(prefix, mode)?;
            warn_about(attitude.qos_mismatches());
            let mut out = io::stdout().lock();
            if csv {
                writeln!(
                    out,
                    "t,pitch_deg,roll_deg,yaw_deg,heading_deg,qw,qx,qy,qz,status"
                )?;
            }
            let wait = Wait {
                prefix,
                count,
                timeout: timeout_s,
                silent_publisher: format!(
                    "alignd answers only IMU samples: is a source publishing on {}?",
                    imu_service(prefix)
                ),
            };
            let result = receive_each(&mut attitude, &wait, |sample| {
                let now_ns = monotonic_ns();
                check_layout("attitude", sample.layout_version, ATTITUDE_LAYOUT_VERSION)?;
                let line = if csv {
                    attitude_csv_row(sample)
                } else {
                    attitude_line(sample, now_ns)
                };
                writeln!(out, "{line}")?;
                Ok(Handled::Shown)
            });
            if attitude.lost() > 0 {
                let _ = writeln!(
                    io::stderr(),
                    "align-client: {} attitude samples lost on {} (sequence gaps)",
                    attitude.lost(),
                    attitude.service_name()
                );
            }
            result
        }
        Command::Status {
            count,
            timeout_s,
            max_age_s,
        } => {
            let mut status = StatusSubscriber::open(prefix, WaitMode::Event)?;
            warn_about(status.qos_mismatches());
            let mut out = io::stdout().lock();
            let wait = Wait {
                prefix,
                count,
                timeout: Some(timeout_s),
                silent_publisher: "it may hang, or it was killed and not yet cleaned up".to_owned(),
            };
            receive_each(&mut status, &wait, |status| {
                check_layout("status", status.layout_version, STATUS_LAYOUT_VERSION)?;
                let age_ns = status.age_ns(monotonic_ns());
                if let Some(age_ns) = age_ns.filter(|&ns| Duration::from_nanos(ns) > max_age_s) {
                    return Ok(Handled::Stale { age_ns });
                }
                writeln!(out, "{}", status_line(status, age_ns))?;
                Ok(Handled::Shown)
            })
        }
        Command::Restart => {
            let service = control_service(prefix);
            let listeners = request_restart(prefix)?;
            if listeners == 0 {
                bail!("no alignd listens on {service}; the restart request was not delivered");
            }
            writeln!(
                io::stdout(),
                "restart requested on {service} ({listeners} listener(s) notified)"
            )?;
            Ok(())
        }
    }
}

/// One warning line per setting of a service created by another process that gives less.
fn warn_about(mismatches: &[Mismatch]) {
    for m in mismatches {
        let _ = writeln!(
            io::stderr(),
            "align-client: warning: {m}; opened it as it is"
        );
    }
}

/// How [`receive_each`] waits.
struct Wait<'a> {
    /// The service prefix, for the messages.
    prefix: &'a str,
    /// Stop after this many shown samples.
    count: Option<u64>,
    /// Fail when no sample is shown for this long; `None` waits forever.
    timeout: Option<Duration>,
    /// What to tell the user when the service has a publisher that sent nothing in time.
    silent_publisher: String,
}

/// What the callback of [`receive_each`] did with a sample.
enum Handled {
    /// Printed: counts towards `--count` and restarts the timeout.
    Shown,
    /// Skipped, published this long ago.
    Stale {
        /// Age of the sample, ns.
        age_ns: u64,
    },
}

/// Calls `each` for every sample until `count` samples were shown or a signal arrives; fails
/// when none is shown within the timeout, saying whether an alignd serves the prefix at all.
fn receive_each<T: Topic>(
    subscriber: &mut Subscriber<T>,
    wait: &Wait,
    mut each: impl FnMut(&T) -> anyhow::Result<Handled>,
) -> anyhow::Result<()> {
    let mut shown = 0;
    let mut youngest_stale_ns: Option<u64> = None;
    let mut deadline = wait.timeout.and_then(|t| Instant::now().checked_add(t));
    while wait.count.is_none_or(|count| shown < count) {
        let remaining = deadline.map_or(Duration::MAX, |d| {
            d.saturating_duration_since(Instant::now())
        });
        match subscriber.recv_timeout(remaining) {
            Ok(Some(sample)) => match each(&sample)? {
                Handled::Shown => {
                    shown += 1;
                    deadline = wait.timeout.and_then(|t| Instant::now().checked_add(t));
                }
                Handled::Stale { age_ns } => {
                    youngest_stale_ns = Some(youngest_stale_ns.map_or(age_ns, |y| y.min(age_ns)));
                }
            },
            Ok(None) => return Err(silence(subscriber, wait, shown, youngest_stale_ns)),
            Err(e) if e.is_interrupted() => break,
            Err(e) => return Err(e.into()),
        }
    }
    Ok(())
}

/// The error for a wait that timed out.
fn silence<T: Topic>(
    subscriber: &Subscriber<T>,
    wait: &Wait,
    shown: u64,
    youngest_stale_ns: Option<u64>,
) -> anyhow::Error {
    let seconds = wait.timeout.unwrap_or(Duration::MAX).as_secs_f64();
    let service = subscriber.service_name();
    let stale = youngest_stale_ns.map_or(String::new(), |ns| {
        format!(
            "; skipped a stale sample published {:.1} s ago",
            ns as f64 / 1e9
        )
    });
    if subscriber.publishers() == 0 {
        anyhow!(
            "no alignd on prefix {:?} (nothing received on {service} in {seconds} s{stale})",
            wait.prefix
        )
    } else {
        anyhow!(
            "the alignd on prefix {:?} sent nothing on {service} for {seconds} s (after \
             {shown} samples{stale}): {}",
            wait.prefix,
            wait.silent_publisher
        )
    }
}

fn check_layout(what: &str, found: u32, expected: u32) -> anyhow::Result<()> {
    if found != expected {
        bail!("{what} sample has layout_version {found}, this align-client reads {expected}");
    }
    Ok(())
}

fn parse_seconds(text: &str) -> Result<Duration, String> {
    let seconds: f64 = text
        .parse()
        .map_err(|e| format!("{text:?} is not a number of seconds: {e}"))?;
    Duration::try_from_secs_f64(seconds).map_err(|e| format!("{text:?} seconds: {e}"))
}

fn state_name(state: Result<AlignState, u32>) -> String {
    match state {
        Ok(state) => state.as_str().to_owned(),
        Err(raw) => format!("unknown({raw})"),
    }
}

fn attitude_line(sample: &AttitudeSample, now_ns: u64) -> String {
    let latency_us = match now_ns.checked_sub(sample.imu_send_ns) {
        Some(ns) if sample.imu_send_ns != 0 => format!("{:.1}", ns as f64 / 1e3),
        _ => "n/a".to_owned(),
    };
    let [sigma_pitch, sigma_roll, sigma_yaw] = sample.sigma_deg;
    format!(
        "seq={} imu_seq={} state={} elapsed_s={:.3} pitch_deg={:.6} roll_deg={:.6} \
         yaw_deg={:.6} heading_deg={:.6} sigma_deg=[{sigma_pitch:.6},{sigma_roll:.6},{sigma_yaw:.6}] \
         method={} restarts={} latency_us={latency_us}",
        sample.seq,
        sample.imu_seq,
        state_name(sample.state()),
        sample.elapsed_s,
        sample.pitch_deg,
        sample.roll_deg,
        sample.yaw_deg,
        sample.heading_deg,
        sample.method_name(),
        sample.restarts,
    )
}

fn attitude_csv_row(sample: &AttitudeSample) -> String {
    // Division, not `* 1e-9`: the quotient of two exact values is correctly rounded, so
    // t_ns = 5_000_000 prints as 0.005 like the offline CSV, not 0.005000000000000001.
    let t = sample.imu_t_ns as f64 / 1e9;
    let [qw, qx, qy, qz] = sample.q_b_n;
    format!(
        "{t},{},{},{},{},{qw},{qx},{qy},{qz},{}",
        sample.pitch_deg,
        sample.roll_deg,
        sample.yaw_deg,
        sample.heading_deg,
        state_name(sample.state()),
    )
}

/// The status as one line; `age_ns` is how long ago the daemon published it, if known.
fn status_line(status: &AlignStatus, age_ns: Option<u64>) -> String {
    let us = |ns: u64| ns as f64 / 1e3;
    let age_s = age_ns.map_or("n/a".to_owned(), |ns| format!("{:.3}", ns as f64 / 1e9));
    format!(
        "state={} elapsed_s={:.3} received={} accepted={} rejected_total={} \
         rejected_non_finite={} rejected_out_of_range={} rejected_time_backwards={} \
         rejected_bad_interval={} rejected_bad_layout={} gaps={} missing_samples={} \
         published={} dropped={} restarts={} latency_p50_us={:.1} latency_p90_us={:.1} \
         latency_p99_us={:.1} latency_max_us={:.1} latency_count={} age_s={age_s} \
         uptime_s={:.3}",
        state_name(status.state()),
        status.elapsed_s,
        status.received,
        status.accepted,
        status.rejected_total,
        status.rejected_non_finite,
        status.rejected_out_of_range,
        status.rejected_time_backwards,
        status.rejected_bad_interval,
        status.rejected_bad_layout,
        status.gaps,
        status.missing_samples,
        status.published,
        status.dropped,
        status.restarts,
        us(status.latency_p50_ns),
        us(status.latency_p90_ns),
        us(status.latency_p99_ns),
        us(status.latency_max_ns),
        status.latency_count,
        status.uptime_ns() as f64 / 1e9,
    ) + &load_words(status)
}

/// The pipeline's load, one word per stage: ` load_<stage>=queue/peak,batch/peak`.
fn load_words(status: &AlignStatus) -> String {
    PIPELINE_STAGES
        .iter()
        .enumerate()
        .map(|(k, stage)| {
            format!(
                " load_{stage}={}/{},{}/{}",
                status.queue[k], status.queue_peak[k], status.batch[k], status.batch_peak[k]
            )
        })
        .collect()
}

fn is_broken_pipe(error: &anyhow::Error) -> bool {
    error
        .downcast_ref::<io::Error>()
        .is_some_and(|e| e.kind() == io::ErrorKind::BrokenPipe)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_row_prints_full_precision_and_the_state_name() {
        let mut sample = AttitudeSample {
            state: AlignState::Coarse.into(),
            imu_t_ns: 5_000_000,
            q_b_n: [1.0, 0.0, -0.0, 0.1],
            pitch_deg: 0.1 + 0.2,
            roll_deg: -1.5,
            yaw_deg: 12.345678901234567,
            heading_deg: 359.99999999999994,
            ..AttitudeSample::default()
        };
        assert_eq!(
            attitude_csv_row(&sample),
            "0.005,0.30000000000000004,-1.5,12.345678901234567,359.99999999999994,1,0,-0,0.1,coarse"
        );
        sample.state = 9;
        assert!(attitude_csv_row(&sample).ends_with(",unknown(9)"));
    }

    #[test]
    fn watch_line_reports_latency_only_for_stamped_samples() {
        let mut sample = AttitudeSample {
            imu_send_ns: 1_000,
            ..AttitudeSample::default()
        };
        assert!(attitude_line(&sample, 13_500).ends_with("latency_us=12.5"));
        sample.imu_send_ns = 0;
        assert!(attitude_line(&sample, 13_500).ends_with("latency_us=n/a"));
        assert!(attitude_line(&sample, 13_500).contains("state=initialising"));
    }

    #[test]
    fn seconds_parse_or_fail_without_panicking() {
        assert_eq!(parse_seconds("1.5"), Ok(Duration::from_millis(1500)));
        assert!(parse_seconds("-1").is_err());
        assert!(parse_seconds("soon").is_err());
        assert!(parse_seconds("inf").is_err());
    }
}
