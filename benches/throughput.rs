//! Batch throughput and daemon memory (issue 4, items 2 and 3).
//!
//! 1. Offline samples per second per method on one thread (`Aligner::push`, one estimate every
//!    0.5 s of data as the attitude CSV needs), and for the identification methods through the
//!    daemon's own pipeline (`alignd::pipeline`, without IPC) with `parallel_axes`: a thread per
//!    stage and the three per-axis identifications on three workers (checked bit-identical to
//!    the one-thread run); and on one thread with an estimate for every sample, as `alignd`
//!    answers.
//! 2. The whole `sins-align align` process on a 1-hour 200 Hz file (720 000 samples, CSV
//!    written by `sins-align simulate`), wall time.
//! 3. `alignd`'s resident memory (`VmRSS` in `/proc/<pid>/status`) after start and while
//!    `sensor-replay` feeds it 1 hour of data at maximum speed.
//!
//! ```text
//! cargo build --release --workspace
//! cargo bench --bench throughput
//! ```
//!
//! Environment: `THROUGHPUT_SAMPLES` (offline samples per run, default 120 000 = 600 s),
//! `THROUGHPUT_REPEATS` (runs per method, the median is kept, default 5),
//! `THROUGHPUT_FILE_SAMPLES` (file and replay length, default 720 000 = 1 h),
//! `SINS_ALIGN_BIN_DIR` (default `target/release`). Writes
//! `target/bench-results/throughput.json`.

mod common;

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::thread;

use alignd::pipeline::{self, Accepted, Inlet, Method, Msg, Output, SampleId, Sink};
use std::time::{Duration, Instant};

use anyhow::{bail, Context};
use common::{bin_dir, env_count, release_binary, write_results};
use rustix::process::{kill_process, Pid, Signal};
use serde_json::json;
use sins_align::methods::Aligner;
use sins_align::sim::{Scenario, Simulator};
use sins_align::{AlignmentConfig, Estimate, ImuSample, MethodConfig, METHODS};

/// The sample rate of every run, Hz.
const RATE_HZ: f64 = 200.0;

fn main() -> anyhow::Result<()> {
    if std::env::args().any(|a| a == "--list") {
        // `cargo bench -- --list` and `cargo test --benches` probe harness=false benches.
        return Ok(());
    }
    let n = env_count("THROUGHPUT_SAMPLES", 120_000)?;
    let repeats = env_count("THROUGHPUT_REPEATS", 5)?.max(1);
    let file_samples = env_count("THROUGHPUT_FILE_SAMPLES", 720_000)?;
    let bin_dir = bin_dir();
    let cpus = thread::available_parallelism().map_or(0, usize::from);
    println!("throughput: {cpus} CPUs, {n} samples × {repeats} runs per method");

    let samples = simulate(n)?;
    let mut offline = Vec::new();
    for name in METHODS {
        let mut options = AlignmentConfig::at(34.0, 0.0);
        options.method = MethodConfig::by_name(name)?;
        let every = estimate_every();
        let (one, last) = median_rate(repeats, n, || one_thread(&options, &samples, every))?;
        println!("{name:>5}  1 thread : {:>6.2} M samples/s", one / 1e6);
        offline.push(json!({"method": name, "threads": 1, "samples_per_s": one}));
        // What alignd does: an estimate for every sample.
        let (each, _) = median_rate(repeats, n, || one_thread(&options, &samples, 1))?;
        println!(
            "{name:>5}  1 thread, an estimate per sample: {:>6.2} M samples/s",
            each / 1e6
        );
        offline.push(json!({
            "method": name,
            "threads": 1,
            "estimate_per_sample": true,
            "samples_per_s": each,
        }));
        if options.build()?.axes.is_some() {
            let (four, last_parallel) =
                median_rate(repeats, n, || parallel_pipeline(&options, &samples))?;
            if last_parallel != last {
                bail!("{name}: the worker-thread estimate differs from the one-thread one");
            }
            println!(
                "{name:>5}  pipeline with parallel axes (3 threads): {:>6.2} M samples/s",
                four / 1e6
            );
            offline.push(json!({"method": name, "threads": 3, "pipeline": "parallel_axes", "samples_per_s": four}));
        }
    }

    let whole = whole_process(&bin_dir, file_samples)?;
    let memory = alignd_memory(&bin_dir, file_samples)?;
    let results = json!({
        "offline": offline,
        "whole_process": whole,
        "alignd_memory": memory,
    });
    write_results("throughput.json", &results)?;
    Ok(())
}

/// `n` samples of the `sway` scenario (seed 1).
fn simulate(n: usize) -> anyhow::Result<Vec<ImuSample>> {
    let mut scenario = Scenario::by_name("sway")?;
    scenario.duration_s = n as f64 / RATE_HZ + 1.0;
    let samples: Vec<_> = Simulator::new(&scenario, 1)?.take(n).collect();
    if samples.len() < n {
        bail!("the simulator gave {} of {n} samples", samples.len());
    }
    Ok(samples)
}

/// Runs `f` `repeats` times; the median rate in samples/s and the last run's final estimate.
fn median_rate(
    repeats: usize,
    n: usize,
    mut f: impl FnMut() -> anyhow::Result<Option<Estimate>>,
) -> anyhow::Result<(f64, Option<Estimate>)> {
    let mut rates = Vec::with_capacity(repeats);
    let mut last = None;
    for _ in 0..repeats {
        let start = Instant::now();
        last = std::hint::black_box(f()?);
        rates.push(n as f64 / start.elapsed().as_secs_f64());
    }
    rates.sort_by(f64::total_cmp);
    Ok((rates[rates.len() / 2], last))
}

/// Samples between two estimate reads (0.5 s of data).
fn estimate_every() -> usize {
    (0.5 * RATE_HZ) as usize
}

/// One thread: `Stages::push`, an estimate every `every` samples.
fn one_thread(
    options: &AlignmentConfig,
    samples: &[ImuSample],
    every: usize,
) -> anyhow::Result<Option<Estimate>> {
    let mut a = options.build()?;
    for (k, s) in samples.iter().enumerate() {
        a.push(s)?;
        if k % every == 0 {
            std::hint::black_box(a.estimate());
        }
    }
    Ok(a.estimate())
}

/// The daemon's pipeline with `parallel_axes` (batches of 1024, axes 1 and 2 of each batch on
/// two workers), fed from memory: what `alignd --parallel-axes` does with a backlog, without IPC. Returns the
/// estimate answered to the last sample.
fn parallel_pipeline(
    options: &AlignmentConfig,
    samples: &[ImuSample],
) -> anyhow::Result<Option<Estimate>> {
    /// Keeps the estimate of the last answer.
    struct Last(mpsc::Sender<Option<Estimate>>, Option<Estimate>);
    impl Sink for Last {
        fn put(&mut self, msg: Output) -> anyhow::Result<()> {
            if let Msg::Sample(solved) = msg {
                self.1 = solved.estimate;
            }
            Ok(())
        }
        fn load(&mut self, _: &pipeline::Load) {}
        fn finish(self) -> anyhow::Result<()> {
            self.0
                .send(self.1)
                .map_err(|_| anyhow::anyhow!("the bench has ended"))
        }
    }
    let settings = pipeline::Settings {
        method: Method {
            config: options.clone(),
        },
        parallel_axes: true,
        queue_capacity: 1024,
    };
    let (tx, rx) = mpsc::channel();
    pipeline::run(
        &settings,
        |inlet: &mut dyn Inlet| {
            for (k, sample) in samples.iter().enumerate() {
                let id = SampleId {
                    seq: k as u64,
                    t_ns: (sample.t * 1e9).round() as u64,
                    send_ns: 0,
                };
                inlet.send(Msg::Sample(Accepted {
                    id,
                    sample: *sample,
                }))?;
            }
            Ok(())
        },
        || Ok(Last(tx, None)),
    )?;
    rx.recv().context("the pipeline gave no last answer")
}

/// Runs `command` to completion; fails with its stderr if it fails.
fn run_ok(command: &mut Command) -> anyhow::Result<()> {
    let out = command
        .stdin(Stdio::null())
        .output()
        .with_context(|| format!("running {command:?}"))?;
    if !out.status.success() {
        bail!(
            "{command:?} failed ({}): {}",
            out.status,
            String::from_utf8_lossy(&out.stderr)
        );
    }
    Ok(())
}

/// `sins-align align` on a simulated file of `samples` samples, wall time of the process.
fn whole_process(bin_dir: &Path, samples: usize) -> anyhow::Result<serde_json::Value> {
    let cli = release_binary(bin_dir, "sins-align")?;
    let dir = std::env::temp_dir().join(format!("sins-align-bench-{}", std::process::id()));
    let duration = format!("{}", samples as f64 / RATE_HZ);
    run_ok(
        Command::new(&cli)
            .args(["simulate", "--scenario", "sway", "--duration", &duration])
            .arg("--out")
            .arg(&dir),
    )?;
    let input = dir.join("imu.csv");
    let align = |threads: usize, output: bool| -> anyhow::Result<f64> {
        let mut command = Command::new(&cli);
        command.arg("align").arg("--input").arg(&input).args([
            "--latitude",
            "34",
            "--threads",
            &threads.to_string(),
        ]);
        if output {
            command.arg("--output").arg(dir.join("attitude.csv"));
        }
        let start = Instant::now();
        run_ok(&mut command)?;
        Ok(start.elapsed().as_secs_f64())
    };
    let start = Instant::now();
    let bytes = std::fs::read(&input)
        .with_context(|| format!("reading {}", input.display()))?
        .len();
    let raw_read_s = start.elapsed().as_secs_f64();
    let cpus = thread::available_parallelism().map_or(1, usize::from);
    let seconds = align(cpus, false)?;
    let mut by_threads = Vec::new();
    for threads in [1, 2] {
        let (bare, written) = (align(threads, false)?, align(threads, true)?);
        println!(
            "sins-align align --threads {threads}, {samples} samples: {bare:.2} s \
             ({:.2} M samples/s), with the attitude CSV {written:.2} s ({:.2} M samples/s)",
            samples as f64 / bare / 1e6,
            samples as f64 / written / 1e6
        );
        by_threads.push(json!({
            "threads": threads,
            "whole_process_s": bare,
            "with_attitude_csv_s": written,
            "samples_per_s_with_attitude_csv": samples as f64 / written,
        }));
    }
    let _ = std::fs::remove_dir_all(&dir);
    println!(
        "sins-align align, {samples} samples: {seconds:.2} s ({:.2} M samples/s); raw read of \
         the {bytes} B file {raw_read_s:.3} s",
        samples as f64 / seconds / 1e6
    );
    Ok(json!({
        "whole_process_s": seconds,
        "samples": samples,
        "file_bytes": bytes,
        "raw_read_s": raw_read_s,
        "by_threads": by_threads,
    }))
}

/// `VmRSS` of `pid`, KiB.
fn rss_kib(pid: u32) -> anyhow::Result<u64> {
    let path = format!("/proc/{pid}/status");
    let status = std::fs::read_to_string(&path).with_context(|| format!("reading {path}"))?;
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .with_context(|| format!("no VmRSS in {path}"))
}

/// A child process that gets SIGTERM and is waited for when dropped.
struct Stopping(Child);

impl Drop for Stopping {
    fn drop(&mut self) {
        let _ = kill_process(Pid::from_child(&self.0), Signal::TERM);
        let _ = self.0.wait();
    }
}

/// alignd's RSS after start, then every 0.5 s while `sensor-replay` plays `samples` samples at
/// maximum speed, and at the end.
fn alignd_memory(bin_dir: &Path, samples: usize) -> anyhow::Result<serde_json::Value> {
    let alignd = release_binary(bin_dir, "alignd")?;
    let replay = release_binary(bin_dir, "sensor-replay")?;
    let prefix = format!("bench-memory-{}", std::process::id());
    let mut child = Command::new(&alignd)
        .args(["run", "--latitude", "34", "--service-prefix", &prefix])
        .env("RUST_LOG", "info")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .with_context(|| format!("spawning {}", alignd.display()))?;
    let stderr = child.stderr.take().context("no stderr pipe")?;
    let daemon = Stopping(child);
    let pid = daemon.0.id();
    let (ready_tx, ready_rx) = mpsc::channel();
    thread::spawn(move || {
        let mut missing = vec!["alignd ready", "publishing"];
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            missing.retain(|m| !line.contains(m));
            if missing.is_empty() {
                let _ = ready_tx.send(());
            }
        }
    });
    ready_rx
        .recv_timeout(Duration::from_secs(10))
        .map_err(|_| anyhow::anyhow!("alignd did not get ready within 10 s"))?;
    thread::sleep(Duration::from_millis(500));
    let after_start = rss_kib(pid)?;
    let duration = format!("{}", samples as f64 / RATE_HZ);
    let start = Instant::now();
    let mut player = Stopping(
        Command::new(&replay)
            .args(["--service-prefix", &prefix, "play", "--scenario", "sway"])
            .args(["--duration", &duration, "--speed", "max"])
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .with_context(|| format!("spawning {}", replay.display()))?,
    );
    let mut series = Vec::new();
    let status = loop {
        if let Some(status) = player.0.try_wait()? {
            break status;
        }
        series.push(rss_kib(pid)?);
        thread::sleep(Duration::from_millis(500));
    };
    let replay_s = start.elapsed().as_secs_f64();
    if !status.success() {
        bail!("sensor-replay failed ({status})");
    }
    thread::sleep(Duration::from_millis(500));
    let after_replay = rss_kib(pid)?;
    let peak = series
        .iter()
        .copied()
        .chain([after_replay])
        .max()
        .unwrap_or(after_replay);
    drop(daemon);
    println!(
        "alignd RSS: {after_start} KiB after start, {after_replay} KiB after {samples} samples \
         ({replay_s:.1} s at max speed; peak while replaying {peak} KiB); growth {} KiB",
        after_replay as i64 - after_start as i64
    );
    Ok(json!({
        "samples": samples,
        "replay_s": replay_s,
        "rss_after_start_kib": after_start,
        "rss_after_replay_kib": after_replay,
        "rss_peak_kib": peak,
        "rss_series_kib": series,
    }))
}
