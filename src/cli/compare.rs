//! `sins-align compare`: Monte-Carlo table like the seed paper's Tab. 4, beside the theoretical limit.

use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use sins_align::earth::ARCSEC;
use sins_align::evaluation::{evaluate_run, report_times, RunErrors, Stats};
use sins_align::io::AtomicFile;
use sins_align::limit::limit;
use sins_align::sim::{Scenario, Simulator};
use sins_align::{ranges, AlignmentConfig, MethodConfig, METHODS};
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;

#[derive(clap::Args)]
pub struct Args {
    /// Scenario name.
    #[arg(long)]
    scenario: String,
    /// Number of Monte-Carlo runs (noise seeds seed, seed+1, …) (allowed: [1, 100000]).
    #[arg(long, default_value_t = 50, value_parser = clap::value_parser!(u64).range(1..=MAX_RUNS))]
    runs: u64,
    #[arg(
        long,
        allow_negative_numbers = true,
        value_parser = ranges::DURATION_S.parser(),
        help = ranges::DURATION_S.help("Length of each run, s (default: the scenario's 600 s); reported at 60, 120, 300, 600 s within it and at its end")
    )]
    duration: Option<f64>,
    /// First noise seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Comma-separated methods (default: all).
    #[arg(long, value_delimiter = ',')]
    methods: Vec<String>,
    /// Worker threads (default: all cores) (allowed: [1, 1024]).
    #[arg(long, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=MAX_THREADS))]
    threads: Option<usize>,
    /// Draw RMS error versus time per method to this SVG file (replaced only when the run succeeds).
    #[arg(long)]
    plot: Option<PathBuf>,
}

/// Most Monte-Carlo runs.
const MAX_RUNS: u64 = 100_000;
/// Most worker threads.
const MAX_THREADS: u64 = 1024;
/// Interval of the plotted curves, s.
const PLOT_STEP_S: f64 = 0.5;

pub fn run(a: Args) -> anyhow::Result<()> {
    let mut scenario = Scenario::by_name(&a.scenario)?;
    if let Some(d) = a.duration {
        scenario.duration_s = d;
    }
    let last_seed = a.seed.checked_add(a.runs - 1).with_context(|| {
        format!(
            "--seed {} with --runs {} goes past the largest seed {}",
            a.seed,
            a.runs,
            u64::MAX
        )
    })?;
    // Created before the runs, so that an unwritable --plot fails at once, not after them.
    let plot = a.plot.as_ref().map(AtomicFile::create).transpose()?;
    let names: Vec<&str> = if a.methods.is_empty() {
        METHODS.to_vec()
    } else {
        a.methods.iter().map(String::as_str).collect()
    };
    // The identification methods are normalised to the run's length.
    let methods = names
        .iter()
        .map(|m| Ok(MethodConfig::by_name(m)?.with_tn(scenario.duration_s.max(1.0))))
        .collect::<Result<Vec<_>, sins_align::methods::MethodError>>()?;
    let mut config = AlignmentConfig::default();
    config.site.latitude_deg = Some(scenario.latitude_deg);
    config.site.height_m = Some(scenario.height_m);
    let ctx = config.context()?;
    let mut times: Vec<f64> = (1..=(scenario.duration_s / PLOT_STEP_S).floor() as u64)
        .map(|k| k as f64 * PLOT_STEP_S)
        .collect();
    let checkpoints = report_times(scenario.duration_s);
    for &c in &checkpoints {
        if !times.iter().any(|&t| (t - c).abs() < 1e-9) {
            times.push(c);
        }
    }
    times.sort_by(f64::total_cmp);

    let bar = ProgressBar::new(a.runs);
    bar.set_style(ProgressStyle::with_template(
        "{msg} [{bar:40}] {pos}/{len} runs, eta {eta}",
    )?);
    bar.set_message(format!("compare {}", scenario.name));
    let next_seed = AtomicU64::new(0);
    let results: Mutex<Vec<(u64, RunErrors)>> = Mutex::new(Vec::new());
    let threads = a
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    std::thread::scope(|s| -> anyhow::Result<()> {
        let workers: Vec<_> = (0..threads)
            .map(|_| {
                s.spawn(|| -> anyhow::Result<()> {
                    loop {
                        let r = next_seed.fetch_add(1, Ordering::Relaxed);
                        if r >= a.runs {
                            return Ok(());
                        }
                        let errs = evaluate_run(&scenario, a.seed + r, &methods, &ctx, &times)?;
                        results
                            .lock()
                            .expect("no worker panics while holding the lock")
                            .push((r, errs));
                        bar.inc(1);
                    }
                })
            })
            .collect();
        for w in workers {
            w.join()
                .map_err(|_| anyhow::anyhow!("a worker panicked"))??;
        }
        Ok(())
    })?;
    bar.finish_and_clear();
    let mut results = results.into_inner().expect("workers have finished");
    results.sort_by_key(|r| r.0);
    let runs: Vec<RunErrors> = results.into_iter().map(|r| r.1).collect();

    let earth = ctx.earth;
    let errors = scenario.errors.to_si();
    let sim = Simulator::new(&scenario, a.seed)?;
    let att0 = sim.truth(0.0);
    let stats = |m: usize, ti: usize, angle: usize| {
        Stats::of(
            runs.iter()
                .filter_map(|r| r[m][ti].map(|e| e[angle] / ARCSEC)),
        )
    };

    println!(
        "## compare --scenario {} --runs {} --duration {} (seeds {}..={}), errors in arcsec (estimate - truth)\n",
        scenario.name,
        a.runs,
        scenario.duration_s,
        a.seed,
        last_seed
    );
    println!("| t (s) | method | pitch mean | pitch std | roll mean | roll std | yaw mean | yaw std | pitch RMS/limit | roll RMS/limit | yaw RMS | yaw limit_rms | yaw ratio |");
    println!("|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    for &c in &checkpoints {
        let ti = times
            .iter()
            .position(|&t| (t - c).abs() < 1e-9)
            .context("checkpoint missing")?;
        let lim = limit(&earth, &errors, &att0, &sim.truth(c), c);
        let (lb, lf, lr) = (lim.bias / ARCSEC, lim.floor / ARCSEC, lim.rms / ARCSEC);
        println!(
            "| {c} | *limit* | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | | {:.1} | 1.00 |",
            lb[0], lf[0], lb[1], lf[1], lb[2], lf[2], lr[0], lr[1], lr[2]
        );
        for (m, name) in names.iter().enumerate() {
            let s = [stats(m, ti, 0), stats(m, ti, 1), stats(m, ti, 2)];
            if s[2].n == 0 {
                println!("| {c} | {name} | no estimate |");
                continue;
            }
            println!(
                "| {c} | {name} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.2} | {:.2} | {:.1} | {:.1} | {:.2} |",
                s[0].mean,
                s[0].std,
                s[1].mean,
                s[1].std,
                s[2].mean,
                s[2].std,
                s[0].rms / lr[0],
                s[1].rms / lr[1],
                s[2].rms,
                lr[2],
                s[2].rms / lr[2]
            );
        }
    }
    if let Some(plot) = plot {
        let curves: Vec<(String, super::plot::Points)> = names
            .iter()
            .enumerate()
            .map(|(m, name)| {
                let pts = (0..times.len())
                    .filter_map(|ti| {
                        let s = [stats(m, ti, 0), stats(m, ti, 1), stats(m, ti, 2)];
                        (s[2].n > 0).then(|| (times[ti], [s[0].rms, s[1].rms, s[2].rms]))
                    })
                    .collect();
                (name.to_string(), pts)
            })
            .collect();
        let limit_curve: super::plot::Points = times
            .iter()
            .filter(|&&t| t >= ctx.start_s)
            .map(|&t| {
                let l = limit(&earth, &errors, &att0, &sim.truth(t), t).rms / ARCSEC;
                (t, [l[0], l[1], l[2]])
            })
            .collect();
        let path = plot.path().to_owned();
        super::plot::draw(plot, &scenario.name, &curves, &limit_curve)?;
        println!("\nplot: {}", path.display());
    }
    Ok(())
}
