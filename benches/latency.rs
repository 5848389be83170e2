//! End-to-end latency of `alignd` against the raw iceoryx2 floor (issue 4, item 1).
//!
//! This process plays the sensor: it publishes `ImuSample`s on `P/imu` (stamped with
//! `CLOCK_MONOTONIC` by `ImuPublisher::publish`) and subscribes to `P/attitude`. Per sample it
//! records `now − imu_send_ns` when the answer arrives, in an hdrhistogram. The other process is
//! `alignd run` (the alignment) or `align-echo` (the floor: the same two iceoryx2 hops, no
//! alignment work), each on its own service prefix.
//!
//! Modes: event-driven (every side sleeps in a WaitSet until notified) and busy-poll (every
//! receiver spins), each paced at 200 Hz and unpaced (the next sample goes out as soon as the
//! previous answer is in: one sample in flight, no sleep). In event mode alignd and the floor
//! take turns sample by sample in one stream (each at 200 Hz when paced), so both see the same
//! machine at the same time; in busy-poll mode they run one after the other, since three
//! spinning threads do not fit on two cores; this process runs pinned to CPU 0, the other one
//! to CPU 1 (`taskset`), and spins the last 200 µs before each paced send.
//!
//! ```text
//! cargo build --release --workspace
//! cargo bench --bench latency
//! ```
//!
//! Environment: `LATENCY_SAMPLES` (unpaced samples per target, default 100 000),
//! `LATENCY_PACED_SAMPLES` (paced samples per target, default 10 000 = 50 s at 200 Hz; the
//! issue's 100 000 takes 8.5 min per mode), `LATENCY_WARMUP` (unrecorded samples first,
//! default 200), `SINS_ALIGN_BIN_DIR` (where the release binaries are, default
//! `target/release`). Writes `target/bench-results/latency.json`.

mod common;

use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::thread;
use std::time::{Duration, Instant};

use anyhow::{bail, Context};
use common::{bin_dir, env_count, release_binary, write_results};
use hdrhistogram::Histogram;
use rustix::process::{kill_process, Pid, Signal};
use rustix::thread::{sched_setaffinity, CpuSet};
use serde_json::json;
use sins_align::sim::{Scenario, Simulator};
use sins_align::SampleKind;
use sins_align_client::{
    create_node, AttitudeSubscriber, ImuPublisher, ImuSample as WireImu, SampleKind as WireKind,
    WaitMode,
};

/// 200 Hz.
const PERIOD: Duration = Duration::from_millis(5);
/// Busy-poll pacing sleeps until this long before a send is due, then spins. Spinning the whole
/// period instead leaves no core free on 2 vCPUs beside the spinning receiver (ms stalls).
const SPIN_LEAD: Duration = Duration::from_micros(200);
/// Longest wait for one answer before the run fails.
const ANSWER_TIMEOUT: Duration = Duration::from_secs(10);

fn main() -> anyhow::Result<()> {
    if std::env::args().any(|a| a == "--list") {
        // `cargo bench -- --list` and `cargo test --benches` probe harness=false benches.
        return Ok(());
    }
    let unpaced = env_count("LATENCY_SAMPLES", 100_000)?;
    let paced = env_count("LATENCY_PACED_SAMPLES", 10_000)?;
    let warmup = env_count("LATENCY_WARMUP", 200)?;
    let bins = Bins::find()?;
    let samples = imu_stream(warmup + unpaced.max(paced))?;
    let cpus = thread::available_parallelism().map_or(0, usize::from);
    println!(
        "latency: {cpus} CPUs, {unpaced} unpaced and {paced} paced samples per target, \
         {warmup} warm-up"
    );

    let mut results = Vec::new();
    for wait in [Wait::Event, Wait::BusyPoll] {
        if wait == Wait::BusyPoll && cpus >= 2 {
            // Two spinners on one vCPU ping-pong once per scheduler slice (ms): this thread
            // on CPU 0, the spawned process on CPU 1 (`taskset`), like iceoryx2's benchmark.
            let mut cpu0 = CpuSet::new();
            cpu0.set(0);
            sched_setaffinity(None, &cpu0).context("pinning the bench to CPU 0")?;
        }
        for pace in [true, false] {
            let n = if pace { paced } else { unpaced };
            let run = Run {
                samples: &samples[..warmup + n],
                warmup,
                paced: pace,
                spin: wait == Wait::BusyPoll,
            };
            let mode = format!("{}-{}", wait.name(), if pace { "paced" } else { "unpaced" });
            let (alignd, floor) = match wait {
                Wait::Event => {
                    // alignd by default, alignd --parallel-axes and the floor in turns.
                    let mut targets = [
                        Target::start(&bins, Kind::Alignd, wait)?,
                        Target::start(&bins, Kind::AligndParallelAxes, wait)?,
                        Target::start(&bins, Kind::Floor, wait)?,
                    ];
                    let mut hists = run.measure(&mut targets)?;
                    let floor = hists.pop();
                    let parallel = hists.pop();
                    let parallel_mode = format!("{mode}-parallel-axes");
                    results.push(report(&parallel_mode, n, parallel.as_ref(), floor.as_ref()));
                    (hists.pop(), floor)
                }
                Wait::BusyPoll => {
                    let floor = run
                        .measure(&mut [Target::start(&bins, Kind::Floor, wait)?])?
                        .pop();
                    let alignd = if bins.alignd_busy_poll {
                        run.measure(&mut [Target::start(&bins, Kind::Alignd, wait)?])?
                            .pop()
                    } else {
                        println!("  alignd has no --busy-poll option: floor only");
                        None
                    };
                    (alignd, floor)
                }
            };
            results.push(report(&mode, n, alignd.as_ref(), floor.as_ref()));
        }
    }
    write_results("latency.json", &results)?;
    Ok(())
}

/// The release binaries this bench spawns.
struct Bins {
    alignd: PathBuf,
    echo: PathBuf,
    /// Whether `alignd run` accepts `--busy-poll`.
    alignd_busy_poll: bool,
}

impl Bins {
    fn find() -> anyhow::Result<Bins> {
        let dir = bin_dir();
        let alignd = release_binary(&dir, "alignd")?;
        let echo = release_binary(&dir, "align-echo")?;
        let help = Command::new(&alignd)
            .args(["run", "--help"])
            .output()
            .with_context(|| format!("running {} run --help", alignd.display()))?;
        let alignd_busy_poll = String::from_utf8_lossy(&help.stdout).contains("--busy-poll");
        Ok(Bins {
            alignd,
            echo,
            alignd_busy_poll,
        })
    }
}

/// The simulated `sway` stream (increments at 200 Hz, seed 1) as wire samples.
fn imu_stream(n: usize) -> anyhow::Result<Vec<WireImu>> {
    let mut scenario = Scenario::by_name("sway")?;
    scenario.duration_s = n as f64 / scenario.rate_hz + 1.0;
    let samples: Vec<_> = Simulator::new(&scenario, 1)?
        .take(n)
        .enumerate()
        .map(|(k, s)| {
            let kind = match s.kind {
                SampleKind::Rate => WireKind::Rate,
                SampleKind::Increment => WireKind::Increment,
            };
            WireImu::new(
                kind,
                k as u64,
                (s.t * 1e9).round() as u64,
                (s.dt * 1e9).round() as u64,
                s.gyro.into(),
                s.accel.into(),
            )
        })
        .collect();
    if samples.len() < n {
        bail!("the simulator gave {} of {n} samples", samples.len());
    }
    Ok(samples)
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Wait {
    Event,
    BusyPoll,
}

impl Wait {
    fn name(self) -> &'static str {
        match self {
            Wait::Event => "event",
            Wait::BusyPoll => "busy-poll",
        }
    }

    fn mode(self) -> WaitMode {
        match self {
            Wait::Event => WaitMode::Event,
            Wait::BusyPoll => WaitMode::BusyPoll,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    /// `alignd run` with the default method.
    Alignd,
    /// The same with `--parallel-axes`.
    AligndParallelAxes,
    /// `align-echo`: no alignment work.
    Floor,
}

/// One spawned process and this side's ports on its prefix.
struct Target {
    kind: Kind,
    child: Child,
    imu: ImuPublisher,
    attitude: AttitudeSubscriber,
}

impl Target {
    /// Opens the ports on a fresh prefix, spawns the process and waits until it is ready.
    fn start(bins: &Bins, kind: Kind, wait: Wait) -> anyhow::Result<Target> {
        let tag = match kind {
            Kind::Alignd => "alignd",
            Kind::AligndParallelAxes => "alignd-parallel",
            Kind::Floor => "floor",
        };
        let prefix = format!("bench-latency-{}-{tag}", std::process::id());
        let node = create_node("bench-latency")?;
        let imu = ImuPublisher::open_with_node(&node, &prefix)?;
        let attitude = AttitudeSubscriber::open_with_node(&node, &prefix, wait.mode())?;
        let binary = match kind {
            Kind::Alignd | Kind::AligndParallelAxes => &bins.alignd,
            Kind::Floor => &bins.echo,
        };
        let mut command = if wait == Wait::BusyPoll {
            let mut c = Command::new("taskset");
            c.args(["-c", "1"]).arg(binary);
            c
        } else {
            Command::new(binary)
        };
        if kind != Kind::Floor {
            command.args(["run", "--latitude", "34"]);
        }
        if kind == Kind::AligndParallelAxes {
            command.arg("--parallel-axes");
        }
        command.args(["--service-prefix", &prefix]);
        if wait == Wait::BusyPoll {
            command.arg("--busy-poll");
        }
        let mut child = command
            .env("RUST_LOG", "info")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .with_context(|| format!("spawning {command:?}"))?;
        let stderr = child.stderr.take().context("no stderr pipe")?;
        // alignd logs `alignd ready` (ingest) and `publishing` (publish) once its ports are
        // open; align-echo one `align-echo ready` line. The thread then keeps draining.
        let needed: &[&str] = match kind {
            Kind::Alignd | Kind::AligndParallelAxes => &["alignd ready", "publishing"],
            Kind::Floor => &["align-echo ready"],
        };
        let (ready_tx, ready_rx) = mpsc::channel();
        let mut missing: Vec<&'static str> = needed.to_vec();
        thread::spawn(move || {
            for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                missing.retain(|m| !line.contains(m));
                if missing.is_empty() {
                    let _ = ready_tx.send(());
                }
            }
        });
        let mut target = Target {
            kind,
            child,
            imu,
            attitude,
        };
        if ready_rx.recv_timeout(Duration::from_secs(10)).is_err() {
            target.stop();
            bail!("{command:?} did not get ready within 10 s");
        }
        Ok(target)
    }

    /// Sends one sample (stamping `send_ns`).
    fn send(&self, sample: WireImu) -> anyhow::Result<()> {
        Ok(self.imu.publish(sample)?)
    }

    /// Waits for the answer to `seq`; returns its latency (receipt − IMU send), ns.
    fn answer(&mut self, seq: u64) -> anyhow::Result<u64> {
        let deadline = Instant::now() + ANSWER_TIMEOUT;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.attitude.recv_timeout(left)? {
                Some(a) if a.imu_seq == seq => {
                    let now = sins_align_client::monotonic_ns();
                    return Ok(now.saturating_sub(a.imu_send_ns).max(1));
                }
                Some(_) => {}
                None => bail!("{:?}: no answer to IMU seq {seq} within 10 s", self.kind),
            }
        }
    }

    /// SIGTERM, then wait for the exit.
    fn stop(&mut self) {
        let _ = kill_process(Pid::from_child(&self.child), Signal::TERM);
        let _ = self.child.wait();
    }
}

impl Drop for Target {
    fn drop(&mut self) {
        self.stop();
    }
}

/// One measurement over a set of targets that take turns.
struct Run<'a> {
    samples: &'a [WireImu],
    warmup: usize,
    paced: bool,
    /// Spin the last [`SPIN_LEAD`] before each send instead of sleeping up to it (busy-poll
    /// mode: a busy-polling driver is awake when its sample is due).
    spin: bool,
}

impl Run<'_> {
    /// Sends every sample to every target in turn; one histogram per target (warm-up excluded).
    fn measure(&self, targets: &mut [Target]) -> anyhow::Result<Vec<Histogram<u64>>> {
        let mut hists = targets
            .iter()
            .map(|_| Histogram::new_with_bounds(1, 60_000_000_000, 3))
            .collect::<Result<Vec<_>, _>>()?;
        // Each target at 200 Hz when paced: the turns are PERIOD / targets apart.
        let step = PERIOD / targets.len() as u32;
        let start = Instant::now();
        let mut tick = 0u32;
        for (k, sample) in self.samples.iter().enumerate() {
            for (target, hist) in targets.iter_mut().zip(&mut hists) {
                if self.paced {
                    let at = start + step * tick;
                    tick += 1;
                    let lead = if self.spin { SPIN_LEAD } else { Duration::ZERO };
                    if let Some(wait) = at.checked_duration_since(Instant::now() + lead) {
                        thread::sleep(wait);
                    }
                    while Instant::now() < at {
                        std::hint::spin_loop();
                    }
                }
                target.send(*sample)?;
                let latency = target.answer(sample.seq)?;
                if k >= self.warmup {
                    hist.saturating_record(latency);
                }
            }
        }
        Ok(hists)
    }
}

/// Prints one mode's line and returns its JSON record.
fn report(
    mode: &str,
    samples: usize,
    alignd: Option<&Histogram<u64>>,
    floor: Option<&Histogram<u64>>,
) -> serde_json::Value {
    let q = |h: Option<&Histogram<u64>>, q: f64| h.map(|h| h.value_at_quantile(q));
    let max = |h: Option<&Histogram<u64>>| h.map(Histogram::max);
    let us = |ns: Option<u64>| ns.map_or("—".to_owned(), |ns| format!("{:.1}", ns as f64 / 1e3));
    for (name, h) in [("alignd", alignd), ("floor", floor)] {
        println!(
            "{mode:>17} {name:>6}: p50 {:>8} µs  p90 {:>8}  p99 {:>8}  p99.9 {:>8}  max {:>9}  (n={})",
            us(q(h, 0.5)),
            us(q(h, 0.9)),
            us(q(h, 0.99)),
            us(q(h, 0.999)),
            us(max(h)),
            h.map_or(0, Histogram::len),
        );
    }
    json!({
        "mode": mode,
        "samples": samples,
        "p50_ns": q(alignd, 0.5),
        "p90_ns": q(alignd, 0.9),
        "p99_ns": q(alignd, 0.99),
        "p999_ns": q(alignd, 0.999),
        "max_ns": max(alignd),
        "floor_p50_ns": q(floor, 0.5),
        "floor_p90_ns": q(floor, 0.9),
        "floor_p99_ns": q(floor, 0.99),
        "floor_p999_ns": q(floor, 0.999),
        "floor_max_ns": max(floor),
    })
}
