//! `sins-align compare`: Monte-Carlo table like the seed paper's Tab. 4, beside the theoretical limit,
//! with how well each method's 1σ covers its error and when its heading comes within 2× and 1.2× of
//! the limit. With `--scenario sea` every run is a new sea state (seed, seed + 1, …), so the
//! statistics are over sea states as well as noise, each run judged against its own limit.

use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use nalgebra::Vector3;
use sins_align::earth::ARCSEC;
use sins_align::evaluation::{judge_run, report_times, run_limits, RunJudged, Stats};
use sins_align::io::AtomicFile;
use sins_align::sim::{Scenario, SEA};
use sins_align::{ranges, AlignmentConfig, MethodConfig, METHODS};
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;

#[derive(clap::Args)]
pub struct Args {
    /// Scenario name: static, sway, sway-linear, sway-heavy, or sea (a new sea state per run).
    #[arg(long)]
    scenario: String,
    /// Number of Monte-Carlo runs (seeds seed, seed+1, …, each the noise and, for sea, the sea state) (allowed: [1, 100000]).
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
/// Interval of the plotted curves and of the time-to-accuracy search, s.
const PLOT_STEP_S: f64 = 0.5;
/// The multiples of the limit whose time to accuracy is reported.
const ACCURACY_FACTORS: [f64; 2] = [2.0, 1.2];
/// A method's error is covered when |error| ≤ this many σ.
const COVERAGE_SIGMAS: f64 = 3.0;
/// The angles' names, in the order of the error and σ vectors.
const ANGLES: [&str; 3] = ["pitch", "roll", "yaw"];

/// One run: its answers and its own limit_rms, both at every time of the grid.
struct Run {
    judged: RunJudged,
    limits: Vec<Vector3<f64>>,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let scenario_of = |seed: u64| -> anyhow::Result<Scenario> {
        let mut s = Scenario::for_run(&a.scenario, seed)?;
        if let Some(d) = a.duration {
            s.duration_s = d;
        }
        Ok(s)
    };
    let first = scenario_of(a.seed)?;
    let duration_s = first.duration_s;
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
        .map(|m| Ok(MethodConfig::by_name(m)?.with_tn(duration_s.max(1.0))))
        .collect::<Result<Vec<_>, sins_align::methods::MethodError>>()?;
    // Each run's own site; the sensor specification is the default one (the public scenarios' 1σ).
    let context_of = |s: &Scenario| AlignmentConfig::at(s.latitude_deg, s.height_m).context();
    let start_s = context_of(&first)?.start_s;
    let mut times: Vec<f64> = (1..=(duration_s / PLOT_STEP_S).floor() as u64)
        .map(|k| k as f64 * PLOT_STEP_S)
        .collect();
    let checkpoints = report_times(duration_s);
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
    bar.set_message(format!("compare {}", a.scenario));
    let next_seed = AtomicU64::new(0);
    let results: Mutex<Vec<(u64, Run)>> = Mutex::new(Vec::new());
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
                        let seed = a.seed + r;
                        let scenario = scenario_of(seed)?;
                        let ctx = context_of(&scenario)?;
                        let judged = judge_run(&scenario, seed, &methods, &ctx, &times)?;
                        let limits = run_limits(&scenario, &times);
                        results
                            .lock()
                            .expect("no worker panics while holding the lock")
                            .push((r, Run { judged, limits }));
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
    let runs: Vec<Run> = results.into_iter().map(|r| r.1).collect();

    let errors = |m: usize, ti: usize, angle: usize| {
        Stats::of(
            runs.iter()
                .filter_map(|r| r.judged[m][ti].map(|j| j.error[angle] / ARCSEC)),
        )
    };
    // sqrt(mean((error / own limit_rms)²)) over the runs with an estimate.
    let ratio = |m: usize, ti: usize, angle: usize| {
        Stats::of(
            runs.iter()
                .filter_map(|r| r.judged[m][ti].map(|j| j.error[angle] / r.limits[ti][angle])),
        )
    };
    let normalised = |m: usize, ti: usize, angle: usize| {
        Stats::of(
            runs.iter()
                .filter_map(|r| r.judged[m][ti].map(|j| j.error[angle] / j.sigma[angle])),
        )
    };
    let covered = |m: usize, ti: usize, angle: usize| {
        let (n, inside) =
            runs.iter()
                .filter_map(|r| r.judged[m][ti])
                .fold((0usize, 0usize), |(n, k), j| {
                    let ok = j.error[angle].abs() <= COVERAGE_SIGMAS * j.sigma[angle];
                    (n + 1, k + usize::from(ok))
                });
        100.0 * inside as f64 / n.max(1) as f64
    };
    let limit_rms =
        |ti: usize, angle: usize| Stats::of(runs.iter().map(|r| r.limits[ti][angle] / ARCSEC)).rms;
    let at = |c: f64| {
        times
            .iter()
            .position(|&t| (t - c).abs() < 1e-9)
            .context("checkpoint missing")
    };

    println!(
        "## compare --scenario {} --runs {} --duration {} (seeds {}..={}), errors in arcsec (estimate - truth)\n",
        a.scenario, a.runs, duration_s, a.seed, last_seed
    );
    if a.scenario == SEA {
        println!("Every run is its own sea state (`sins-align simulate --scenario sea --seed N` writes it to scenario.toml): its own latitude, attitude, sway and sensor biases, judged against its own limit. *ratio* = sqrt(mean over runs of (error / the run's limit_rms)²); the *limit* row gives the RMS over runs of limit_rms.\n");
    } else {
        println!(
            "*ratio* = sqrt(mean over runs of (error / limit_rms)²) = RMS error / limit_rms.\n"
        );
    }
    println!("Per angle, *≤3σ* is the share of runs with |error| ≤ {COVERAGE_SIGMAS}σ and *e/σ* is RMS(error/σ) (1 for a σ that tells the truth).\n");
    println!("| t (s) | method | pitch mean | pitch std | roll mean | roll std | yaw mean | yaw std | yaw RMS | pitch ratio | roll ratio | yaw ratio | pitch ≤3σ | roll ≤3σ | yaw ≤3σ | pitch e/σ | roll e/σ | yaw e/σ |");
    println!("|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    for &c in &checkpoints {
        let ti = at(c)?;
        println!(
            "| {c} | *limit* | | {:.1} | | {:.1} | | {:.1} | {:.1} | 1.00 | 1.00 | 1.00 | | | | | | |",
            limit_rms(ti, 0),
            limit_rms(ti, 1),
            limit_rms(ti, 2),
            limit_rms(ti, 2),
        );
        for (m, name) in names.iter().enumerate() {
            let s = [errors(m, ti, 0), errors(m, ti, 1), errors(m, ti, 2)];
            if s[2].n == 0 {
                println!("| {c} | {name} | no estimate |");
                continue;
            }
            let cov = [0, 1, 2].map(|i| covered(m, ti, i));
            let z = [0, 1, 2].map(|i| normalised(m, ti, i).rms);
            println!(
                "| {c} | {name} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.2} | {:.2} | {:.2} | {:.0} % | {:.0} % | {:.0} % | {:.2} | {:.2} | {:.2} |",
                s[0].mean,
                s[0].std,
                s[1].mean,
                s[1].std,
                s[2].mean,
                s[2].std,
                s[2].rms,
                ratio(m, ti, 0).rms,
                ratio(m, ti, 1).rms,
                ratio(m, ti, 2).rms,
                cov[0],
                cov[1],
                cov[2],
                z[0],
                z[1],
                z[2],
            );
        }
    }

    println!(
        "\nTime to accuracy: the first time after which the {} ratio (on the {PLOT_STEP_S} s grid, every run with an estimate) stays below {}× and {}× the limit.\n",
        ANGLES[2], ACCURACY_FACTORS[0], ACCURACY_FACTORS[1]
    );
    for (m, name) in names.iter().enumerate() {
        let cells = ACCURACY_FACTORS.map(|f| {
            let ok = |ti: usize| {
                let r = ratio(m, ti, 2);
                r.n == runs.len() && r.rms < f
            };
            match (0..times.len()).rev().take_while(|&ti| ok(ti)).last() {
                Some(ti) => format!("from {} s", times[ti]),
                None => format!("not within {duration_s} s"),
            }
        });
        println!(
            "- {name}: < {}× {}, < {}× {}",
            ACCURACY_FACTORS[0], cells[0], ACCURACY_FACTORS[1], cells[1]
        );
    }

    if let Some(plot) = plot {
        let curves: Vec<(String, super::plot::Points)> = names
            .iter()
            .enumerate()
            .map(|(m, name)| {
                let pts = (0..times.len())
                    .filter_map(|ti| {
                        let s = [errors(m, ti, 0), errors(m, ti, 1), errors(m, ti, 2)];
                        (s[2].n > 0).then(|| (times[ti], [s[0].rms, s[1].rms, s[2].rms]))
                    })
                    .collect();
                (name.to_string(), pts)
            })
            .collect();
        let limit_curve: super::plot::Points = (0..times.len())
            .filter(|&ti| times[ti] >= start_s)
            .map(|ti| (times[ti], [0, 1, 2].map(|i| limit_rms(ti, i))))
            .collect();
        let path = plot.path().to_owned();
        super::plot::draw(plot, &a.scenario, &curves, &limit_curve)?;
        println!("\nplot: {}", path.display());
    }
    Ok(())
}
