//! `sins-align compare`: Monte-Carlo table like the seed paper's Tab. 4, beside the theoretical limit,
//! with how well each method's 1σ covers its error and when its heading comes within 2× and 1.2× of
//! the limit, and (`--spread`, the seed paper's own comparison) the spread of each method's heading and when it
//! falls within 2× and 1.2× of the white-noise floor. `--methods` takes variants of a method
//! (`rls:first=initial`, [`MethodConfig::from_spec`]), so that the filter law and the
//! reconstruction can be compared apart. With `--scenario sea` every run is a new sea state (seed, seed + 1, …), so the
//! statistics are over sea states as well as noise, each run judged against its own limit.

use super::scenario_overrides::ScenarioOverrides;
use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use sins_align::earth::ARCSEC;
use sins_align::evaluation::{judge_run, report_times, run_limit_parts, RunJudged, Stats};
use sins_align::io::AtomicFile;
use sins_align::limit::Limit;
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
    #[command(flatten)]
    overrides: ScenarioOverrides,
    /// First noise seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Comma-separated methods, each NAME[:KEY=VALUE]... with keys of that method's [method] section, e.g. trad,rls:first=initial,akf:law=innovation:first=half (default: all, with their defaults).
    #[arg(long, value_delimiter = ',')]
    methods: Vec<String>,
    /// Worker threads (default: all cores) (allowed: [1, 1024]).
    #[arg(long, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=MAX_THREADS))]
    threads: Option<usize>,
    /// Draw RMS error versus time per method to this SVG file (replaced only when the run succeeds).
    #[arg(long)]
    plot: Option<PathBuf>,
    /// Also print the seed paper's own comparison: each method's yaw mean ± standard deviation over the runs at the report times, and when that standard deviation falls within 2× and 1.2× of the white-noise floor.
    #[arg(long)]
    spread: bool,
}

/// Most Monte-Carlo runs.
const MAX_RUNS: u64 = 100_000;
/// Most worker threads.
const MAX_THREADS: u64 = 1024;
/// Interval of the plotted curves and of the time-to-accuracy search, s.
const PLOT_STEP_S: f64 = 0.5;
/// The multiples of the limit whose time to accuracy is reported, and the multiples of the
/// white-noise floor whose time to spread is.
const ACCURACY_FACTORS: [f64; 2] = [2.0, 1.2];
/// A method's error is covered when |error| ≤ this many σ.
const COVERAGE_SIGMAS: f64 = 3.0;
/// The angles' names, in the order of the error and σ vectors.
const ANGLES: [&str; 3] = ["pitch", "roll", "yaw"];

/// One run: its answers and its own limit, both at every time of the grid.
struct Run {
    judged: RunJudged,
    limits: Vec<Limit>,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let scenario_of = |seed: u64| -> anyhow::Result<Scenario> {
        let mut s = Scenario::for_run(&a.scenario, seed)?;
        if let Some(d) = a.duration {
            s.duration_s = d;
        }
        a.overrides.apply(&mut s);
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
    // Each method's label is its spec as given.
    let names: Vec<String> = if a.methods.is_empty() {
        METHODS.iter().map(|m| m.to_string()).collect()
    } else {
        a.methods.iter().map(|m| m.trim().to_owned()).collect()
    };
    // Each run's own site; the sensor specification is the default one (the public scenarios' 1σ).
    let context_of = |s: &Scenario| AlignmentConfig::at(s.latitude_deg, s.height_m).context();
    let first_context = context_of(&first)?;
    let start_s = first_context.start_s;
    // The identification methods are normalised to the run's length unless the spec sets tn.
    let methods = names
        .iter()
        .map(|spec| {
            let m = MethodConfig::from_spec_over(spec, |m| m.with_tn(duration_s.max(1.0)))
                .context("--methods")?;
            // Built once here, so that a value out of its range fails before the runs.
            m.build(&first_context)
                .with_context(|| format!("--methods: method spec '{spec}'"))?;
            Ok(m)
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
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
                        let limits = run_limit_parts(&scenario, &times);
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
                .filter_map(|r| r.judged[m][ti].map(|j| j.error[angle] / r.limits[ti].rms[angle])),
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
    let limit_rms = |ti: usize, angle: usize| {
        Stats::of(runs.iter().map(|r| r.limits[ti].rms[angle] / ARCSEC)).rms
    };
    // The spread of the errors in units of each run's white-noise floor (eq. 25): over sea states
    // the floor differs from run to run.
    let spread =
        |m: usize, ti: usize, angle: usize| {
            Stats::of(runs.iter().filter_map(|r| {
                r.judged[m][ti].map(|j| j.error[angle] / r.limits[ti].floor[angle])
            }))
        };
    let floor_rms = |ti: usize, angle: usize| {
        Stats::of(runs.iter().map(|r| r.limits[ti].floor[angle] / ARCSEC)).rms
    };
    // The first grid time from which `ok` holds to the end of the run.
    let from = |ok: &dyn Fn(usize) -> bool| {
        (0..times.len())
            .rev()
            .take_while(|&ti| ok(ti))
            .last()
            .map(|ti| times[ti])
    };
    let at = |c: f64| {
        times
            .iter()
            .position(|&t| (t - c).abs() < 1e-9)
            .context("checkpoint missing")
    };

    println!(
        "## compare --scenario {} --runs {} --duration {}{} (seeds {}..={}), errors in arcsec (estimate - truth)\n",
        a.scenario,
        a.runs,
        duration_s,
        a.overrides.flags(),
        a.seed,
        last_seed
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
            match from(&ok) {
                Some(t) => format!("from {t} s"),
                None => format!("not within {duration_s} s"),
            }
        });
        println!(
            "- {name}: < {}× {}, < {}× {}",
            ACCURACY_FACTORS[0], cells[0], ACCURACY_FACTORS[1], cells[1]
        );
    }

    if a.spread {
        println!(
            "\nSpread, the seed paper's comparison: yaw mean ± standard deviation over the runs (arcsec), and the first time after which the standard deviation of the yaw error over each run's white-noise floor (eq. 25: what the sensor's random walks leave, the *floor* row) stays below {}× and {}× (on the {PLOT_STEP_S} s grid, every run with an estimate).\n",
            ACCURACY_FACTORS[0], ACCURACY_FACTORS[1]
        );
        let columns: Vec<String> = checkpoints.iter().map(|c| format!("{c} s")).collect();
        println!(
            "| method | {} | std < {}× floor | std < {}× floor |",
            columns.join(" | "),
            ACCURACY_FACTORS[0],
            ACCURACY_FACTORS[1]
        );
        println!("|---|{}---:|---:|", "---:|".repeat(checkpoints.len()));
        let floors = checkpoints
            .iter()
            .map(|&c| Ok(format!("± {:.1}", floor_rms(at(c)?, 2))))
            .collect::<anyhow::Result<Vec<_>>>()?;
        println!("| *floor* | {} | | |", floors.join(" | "));
        for (m, name) in names.iter().enumerate() {
            let cells = checkpoints
                .iter()
                .map(|&c| {
                    let s = errors(m, at(c)?, 2);
                    Ok(if s.n == 0 {
                        "no estimate".to_owned()
                    } else {
                        format!("{:.1} ± {:.1}", s.mean, s.std)
                    })
                })
                .collect::<anyhow::Result<Vec<_>>>()?;
            let reach = ACCURACY_FACTORS.map(|f| {
                let ok = |ti: usize| {
                    let s = spread(m, ti, 2);
                    s.n == runs.len() && s.std < f
                };
                match from(&ok) {
                    Some(t) => format!("{t} s"),
                    None => format!("> {duration_s} s"),
                }
            });
            println!(
                "| {name} | {} | {} | {} |",
                cells.join(" | "),
                reach[0],
                reach[1]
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
