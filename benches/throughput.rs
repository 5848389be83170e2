//! Batch throughput and daemon memory (issue 4, items 2 and 3).
//!
//! 1. Offline samples per second per method on one thread (`Aligner::push`, one estimate every
//!    0.5 s of data as the attitude CSV needs), and for the identification methods through the
//!    daemon's own pipeline (`alignd::pipeline`, without IPC) with `parallel_axes`, fed one
//!    backlog, which goes straight on on one thread (`"threads": 1`; checked
//!    bit-identical to the one-thread run); and on one thread with an estimate for every
//!    sample, as `alignd` answers.
//! 2. The whole `sins-align align` process on a 1-hour 200 Hz file (720 000 samples, CSV
//!    written by `sins-align simulate`), wall time: one and two threads, with and without the
//!    attitude CSV, alternating, the median of several rounds.
//! 3. `alignd`'s resident memory (`VmRSS` in `/proc/<pid>/status`) after start and while
//!    `sensor-replay` feeds it 1 hour of data at maximum speed.
//! 4. `alignd` by default and with `--parallel-axes`, 600 s of `sway` replayed at maximum speed
//!    (`sensor-replay play --speed max`, every sample answered), the two modes alternating, on
//!    an otherwise idle machine and with two CPU-bound neighbours (two spinning threads of this
//!    process, as co-located navigation processes would take the cores): the median time per
//!    mode, the ratio of the modes' throughputs (the pairs alternate which mode runs first),
//!    and alignd's CPU time per replay (all its threads, from `/proc/<pid>/task/*/schedstat`)
//!    with the median of the pairs' CPU ratios.
//!
//! ```text
//! cargo build --release --workspace
//! cargo bench --bench throughput
//! ```
//!
//! Environment: `THROUGHPUT_SAMPLES` (offline samples per run, default 120 000 = 600 s),
//! `THROUGHPUT_REPEATS` (runs per method, the median is kept, default 5),
//! `THROUGHPUT_FILE_SAMPLES` (file and replay length, default 720 000 = 1 h),
//! `THROUGHPUT_REPLAY_REPEATS` (replays per mode and load, default 5),
//! `THROUGHPUT_ALIGN_ROUNDS` (rounds of the whole-process runs, every configuration once per
//! round, the median kept; default 5),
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
            let (pipelined, last_parallel) =
                median_rate(repeats, n, || parallel_pipeline(&options, &samples))?;
            if last_parallel != last {
                bail!("{name}: the pipeline's estimate differs from the one-thread one");
            }
            println!(
                "{name:>5}  pipeline with parallel axes, one backlog (straight on): {:>6.2} M samples/s",
                pipelined / 1e6
            );
            offline.push(json!({"method": name, "threads": 1, "pipeline": "parallel_axes", "samples_per_s": pipelined}));
        }
    }

    let whole = whole_process(
        &bin_dir,
        file_samples,
        env_count("THROUGHPUT_ALIGN_ROUNDS", 5)?.max(1),
    )?;
    let memory = alignd_memory(&bin_dir, file_samples)?;
    let replay = alignd_replay(&bin_dir, env_count("THROUGHPUT_REPLAY_REPEATS", 5)?.max(1))?;
    let results = json!({
        "offline": offline,
        "whole_process": whole,
        "alignd_memory": memory,
        "alignd_replay": replay,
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
    Ok((median(&mut rates), last))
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

/// The daemon's pipeline with `parallel_axes` (capacity 1024), fed from memory in one
/// wake-up: what `alignd --parallel-axes` does with a backlog before a batch is tried (a
/// batch is only collected after a wake-up ends, and this one never does), so every message
/// goes straight on and the workers are not started. Returns the estimate answered to the last sample.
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

/// `sins-align align` on a simulated file of `samples` samples, wall time of the process: every
/// configuration (the cores available without output; one and two threads, each without output and
/// with the attitude CSV written beside the input) once per round, the configurations alternating,
/// `rounds` rounds; the median per configuration is kept, so a slow phase of a shared host spreads
/// over all of them instead of deciding one.
fn whole_process(
    bin_dir: &Path,
    samples: usize,
    rounds: usize,
) -> anyhow::Result<serde_json::Value> {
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
    // (threads, attitude CSV written): the cores available first, then one and two threads.
    let configurations = [(cpus, false), (1, false), (1, true), (2, false), (2, true)];
    let mut times = vec![Vec::with_capacity(rounds); configurations.len()];
    for _ in 0..rounds {
        for (&(threads, output), t) in configurations.iter().zip(&mut times) {
            t.push(align(threads, output)?);
        }
    }
    let medians: Vec<f64> = times.iter_mut().map(|t| median(t)).collect();
    let seconds = medians[0];
    let mut by_threads = Vec::new();
    for (threads, k) in [(1, 1), (2, 3)] {
        let (bare, written) = (medians[k], medians[k + 1]);
        println!(
            "sins-align align --threads {threads}, {samples} samples, median of {rounds}: \
             {bare:.2} s ({:.2} M samples/s), with the attitude CSV {written:.2} s ({:.2} M samples/s)",
            samples as f64 / bare / 1e6,
            samples as f64 / written / 1e6
        );
        by_threads.push(json!({
            "threads": threads,
            "whole_process_s": bare,
            "with_attitude_csv_s": written,
            "samples_per_s_with_attitude_csv": samples as f64 / written,
            "runs_s": times[k],
            "runs_with_attitude_csv_s": times[k + 1],
        }));
    }
    let _ = std::fs::remove_dir_all(&dir);
    println!(
        "sins-align align, {samples} samples, median of {rounds}: {seconds:.2} s ({:.2} M samples/s); \
         raw read of the {bytes} B file {raw_read_s:.3} s",
        samples as f64 / seconds / 1e6
    );
    Ok(json!({
        "whole_process_s": seconds,
        "samples": samples,
        "file_bytes": bytes,
        "raw_read_s": raw_read_s,
        "rounds": rounds,
        "by_threads": by_threads,
    }))
}

/// The median of `values` (sorted in place; the mean of the middle two for an even count).
fn median(values: &mut [f64]) -> f64 {
    values.sort_by(f64::total_cmp);
    let n = values.len();
    match n {
        0 => f64::NAN,
        _ if n % 2 == 1 => values[n / 2],
        _ => 0.5 * (values[n / 2 - 1] + values[n / 2]),
    }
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

/// CPU time of every thread of `pid` so far, s (`/proc/<pid>/task/*/schedstat`, ns on a CPU).
fn cpu_s(pid: u32) -> anyhow::Result<f64> {
    let tasks = format!("/proc/{pid}/task");
    let mut ns = 0u64;
    for task in std::fs::read_dir(&tasks).with_context(|| format!("reading {tasks}"))? {
        let path = task?.path().join("schedstat");
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("reading {}", path.display()))?;
        ns += text
            .split_whitespace()
            .next()
            .and_then(|v| v.parse::<u64>().ok())
            .with_context(|| format!("no CPU time in {}: {text:?}", path.display()))?;
    }
    Ok(ns as f64 / 1e9)
}

/// A child process that gets SIGTERM and is waited for when dropped.
struct Stopping(Child);

impl Drop for Stopping {
    fn drop(&mut self) {
        let _ = kill_process(Pid::from_child(&self.0), Signal::TERM);
        let _ = self.0.wait();
    }
}

/// `alignd run --latitude 34` on `prefix` with `extra` flags, once it is ready.
fn start_alignd(alignd: &Path, prefix: &str, extra: &[&str]) -> anyhow::Result<Stopping> {
    let mut child = Command::new(alignd)
        .args(["run", "--latitude", "34", "--service-prefix", prefix])
        .args(extra)
        .env("RUST_LOG", "info")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .with_context(|| format!("spawning {}", alignd.display()))?;
    let stderr = child.stderr.take().context("no stderr pipe")?;
    let daemon = Stopping(child);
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
    Ok(daemon)
}

/// Samples of the max-speed replays of [`alignd_replay`] (600 s at 200 Hz).
const REPLAY_SAMPLES: usize = 120_000;

/// Item 4: the default mode against `--parallel-axes` at maximum replay speed, alternating,
/// `repeats` replays per mode, idle and with two spinning neighbours.
fn alignd_replay(bin_dir: &Path, repeats: usize) -> anyhow::Result<serde_json::Value> {
    let alignd = release_binary(bin_dir, "alignd")?;
    let replay = release_binary(bin_dir, "sensor-replay")?;
    let modes: [(&str, &[&str]); 2] = [("default", &[]), ("parallel_axes", &["--parallel-axes"])];
    let mut loads = Vec::new();
    for neighbours in [0, 2] {
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let spinners: Vec<_> = (0..neighbours)
            .map(|_| {
                let stop = stop.clone();
                thread::spawn(move || {
                    let mut x = 0u64;
                    while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                        x = std::hint::black_box(
                            x.wrapping_mul(6364136223846793005).wrapping_add(1),
                        );
                    }
                })
            })
            .collect();
        let mut seconds = vec![Vec::new(); modes.len()];
        let mut cpu = vec![Vec::new(); modes.len()];
        let mut run = || -> anyhow::Result<()> {
            for k in 0..repeats {
                // The order alternates too (default first, then parallel first: ABBA), so
                // neither mode always runs right after the other's daemon or first in a pair.
                let mut order: Vec<usize> = (0..modes.len()).collect();
                if k % 2 == 1 {
                    order.reverse();
                }
                for m in order {
                    let (mode, flags) = modes[m];
                    let prefix = format!(
                        "bench-replay-{}-{neighbours}-{k}-{mode}",
                        std::process::id()
                    );
                    let daemon = start_alignd(&alignd, &prefix, flags)?;
                    let before = cpu_s(daemon.0.id())?;
                    seconds[m].push(max_speed_replay(&replay, &prefix)?);
                    cpu[m].push(cpu_s(daemon.0.id())? - before);
                }
            }
            Ok(())
        };
        let result = run();
        stop.store(true, std::sync::atomic::Ordering::Relaxed);
        for s in spinners {
            let _ = s.join();
        }
        result?;
        // The replays alternate, so each pair ran in the same phase of a shared host: the median
        // of the pairs' ratios is less exposed to a slow phase than the ratio of the medians
        // (taken before `median` sorts the runs).
        let mut pairs: Vec<f64> = seconds[0]
            .iter()
            .zip(&seconds[1])
            .map(|(d, p)| d / p)
            .collect();
        let mut cpu_pairs: Vec<f64> = cpu[1].iter().zip(&cpu[0]).map(|(p, d)| p / d).collect();
        let by_mode: Vec<_> = modes
            .iter()
            .zip(seconds.iter_mut().zip(&mut cpu))
            .map(|((mode, _), (s, c))| {
                let median_s = median(s);
                let cpu_median = median(c);
                println!(
                    "alignd {mode}, {neighbours} CPU-bound neighbours: {REPLAY_SAMPLES} samples \
                     at max speed in {median_s:.3} s median ({:.0} samples/s; runs {s:.3?}), \
                     alignd CPU {cpu_median:.3} s median",
                    REPLAY_SAMPLES as f64 / median_s
                );
                json!({"mode": mode, "seconds": s, "median_s": median_s,
                       "samples_per_s": REPLAY_SAMPLES as f64 / median_s,
                       "cpu_s": c, "cpu_median_s": cpu_median})
            })
            .collect();
        let paired_ratio = median(&mut pairs);
        let ratio = median(&mut seconds[0]) / median(&mut seconds[1]);
        let cpu_ratio = median(&mut cpu_pairs);
        println!(
            "--parallel-axes / default throughput, {neighbours} neighbours: {ratio:.2}× \
             (median of the {} alternating pairs' ratios {paired_ratio:.2}×); alignd CPU \
             {cpu_ratio:.2}× the default's (median of the pairs' ratios)",
            pairs.len()
        );
        loads.push(json!({"neighbours": neighbours, "by_mode": by_mode,
                          "parallel_over_default_throughput": ratio,
                          "paired_ratio_median": paired_ratio,
                          "paired_cpu_ratio_median": cpu_ratio}));
    }
    Ok(json!({"samples": REPLAY_SAMPLES, "repeats": repeats, "by_load": loads}))
}

/// One `sensor-replay play --scenario sway --speed max` into the alignd on `prefix`: the
/// seconds it reports, after checking that alignd answered every sample.
fn max_speed_replay(replay: &Path, prefix: &str) -> anyhow::Result<f64> {
    let duration = format!("{}", REPLAY_SAMPLES as f64 / RATE_HZ);
    let out = Command::new(replay)
        .args(["--service-prefix", prefix, "play", "--scenario", "sway"])
        .args(["--duration", &duration, "--speed", "max"])
        .stdin(Stdio::null())
        .output()
        .with_context(|| format!("running {}", replay.display()))?;
    let text = String::from_utf8_lossy(&out.stdout) + String::from_utf8_lossy(&out.stderr);
    if !out.status.success() {
        bail!("sensor-replay failed ({}): {text}", out.status);
    }
    let line = text
        .lines()
        .find(|l| l.contains("sensor-replay: sent"))
        .with_context(|| format!("no summary from sensor-replay: {text}"))?;
    let seconds: f64 = line
        .split(" samples in ")
        .nth(1)
        .and_then(|r| r.split(' ').next())
        .and_then(|v| v.parse().ok())
        .with_context(|| format!("no time in {line:?}"))?;
    let all = format!("answered {REPLAY_SAMPLES} of {REPLAY_SAMPLES} ");
    if !line.contains(&all) {
        bail!("alignd did not answer every sample: {line:?}");
    }
    Ok(seconds)
}

/// alignd's RSS after start, then every 0.5 s while `sensor-replay` plays `samples` samples at
/// maximum speed, and at the end.
fn alignd_memory(bin_dir: &Path, samples: usize) -> anyhow::Result<serde_json::Value> {
    let alignd = release_binary(bin_dir, "alignd")?;
    let replay = release_binary(bin_dir, "sensor-replay")?;
    let prefix = format!("bench-memory-{}", std::process::id());
    let daemon = start_alignd(&alignd, &prefix, &[])?;
    let pid = daemon.0.id();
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
