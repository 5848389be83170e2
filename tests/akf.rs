//! The joint coloured-noise filter of `akf` (docs/akf.md): closed-form checks on synthetic linear
//! models, a small Monte-Carlo of its σ, and (ignored) the like-with-like measurement tables.
//! Simulations: run with `cargo test --release --test akf`.

// Index loops mirror the parameter and time indices of the checks.
#![allow(clippy::needless_range_loop)]

use sins_align::earth::ARCSEC;
use sins_align::evaluation::{judge_run, run_limits, RunJudged, Stats};
use sins_align::identification::{ColouredFilter, MAX_PARAMS};
use sins_align::methods::MethodConfig;
use sins_align::sim::Scenario;
use sins_align::AlignmentConfig;

/// A deterministic standard normal sequence (xorshift + Box–Muller), so the tests need no crate.
struct Normal(u64);

impl Normal {
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        ((self.0 >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    fn next(&mut self) -> f64 {
        let (u, v) = (self.uniform(), self.uniform());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

/// z_k = H(t_k)·x + n_k on t = k·dt with H = [τ, τ², τ³], τ = t/600, where the differenced noise
/// u_k = n_k − n_{k−1} is AR(1) with coefficient `a` and innovation σ `sigma_w`.
fn synthetic(x: [f64; 3], a: f64, sigma_w: f64, steps: usize, seed: u64) -> ColouredFilter {
    let mut f = ColouredFilter::new(3, &[1e6; MAX_PARAMS], 1);
    let mut rng = Normal(seed);
    let (mut n, mut u) = (0.0, 0.0);
    for k in 0..=steps {
        let t = k as f64;
        let tau = t / 600.0;
        let h = [tau, tau * tau, tau * tau * tau, 0.0, 0.0, 0.0, 0.0];
        if k > 0 {
            u = a * u + sigma_w * rng.next();
            n += u;
        }
        let z = x[0] * h[0] + x[1] * h[1] + x[2] * h[2] + n;
        f.update(t, &h, z);
    }
    f
}

#[test]
fn noise_free_data_are_identified_exactly() {
    let x = [5500.0, 120.0, -3.0];
    let f = synthetic(x, 0.0, 0.0, 600, 1);
    let s = f.snapshot();
    for j in 0..3 {
        assert!(
            (s.x[j] - x[j]).abs() < 1e-6 * x[j].abs().max(1.0),
            "x{j} = {} against {}",
            s.x[j],
            x[j]
        );
    }
}

/// On a linear model with AR(1) differenced noise the filter recovers the model and the AR
/// coefficient within a few of its own σ, and Λ near the innovation variance.
#[test]
fn recovers_model_and_ar_parameters_within_sigma() {
    let x = [5500.0, 120.0, -3.0];
    let (a, sigma_w) = (0.8, 1e-3);
    let f = synthetic(x, a, sigma_w, 20_000, 7);
    let s = f.snapshot();
    for j in 0..3 {
        let sigma = s.p[j][j].sqrt() * s.noise_var.sqrt();
        assert!(
            (s.x[j] - x[j]).abs() < 4.0 * sigma,
            "x{j} = {} ± {sigma} against {}",
            s.x[j],
            x[j]
        );
    }
    // The AR estimate's σ from least-squares theory: sqrt((1 − a²)/N).
    let (ar, ar_sigma) = (f.ar()[0], ((1.0 - a * a) / 20_000.0f64).sqrt());
    assert!(
        (ar - a).abs() < 4.0 * ar_sigma,
        "a = {ar} against {a} ± {ar_sigma}"
    );
    let lambda = f.innovation_variance();
    assert!(
        (lambda / (sigma_w * sigma_w) - 1.0).abs() < 0.1,
        "Λ = {lambda} against {}",
        sigma_w * sigma_w
    );
}

/// Over independent noise records the normalised errors of the parameters have an RMS near 1 and
/// at least 95 % of them lie within 3σ: the filter's formal covariance is honest.
#[test]
fn formal_covariance_is_honest_over_a_monte_carlo() {
    let x = [5500.0, 120.0, -3.0];
    let mut z = Vec::new();
    for seed in 1..=200u64 {
        let f = synthetic(x, 0.6, 1e-3, 2_000, seed * 7919);
        let s = f.snapshot();
        for j in 0..3 {
            z.push((s.x[j] - x[j]) / (s.p[j][j] * s.noise_var).sqrt());
        }
    }
    let rms = (z.iter().map(|v| v * v).sum::<f64>() / z.len() as f64).sqrt();
    let inside = z.iter().filter(|v| v.abs() <= 3.0).count() as f64 / z.len() as f64;
    assert!((0.8..1.25).contains(&rms), "RMS(e/σ) = {rms}");
    assert!(inside >= 0.95, "{:.1} % within 3σ", 100.0 * inside);
}

/// A variant of a method: `name` then `key=value` pairs of its `[method]` table, separated by `,`
/// (values that are not numbers are strings), e.g. `akf,first=half,ar_order=0`.
fn variant(spec: &str) -> MethodConfig {
    let mut parts = spec.split(',');
    let mut toml = format!("name = \"{}\"\n", parts.next().unwrap_or_default());
    for kv in parts {
        let (k, v) = kv.split_once('=').expect("key=value");
        if v.parse::<f64>().is_ok() {
            toml.push_str(&format!("{k} = {v}\n"));
        } else {
            toml.push_str(&format!("{k} = \"{v}\"\n"));
        }
    }
    toml::from_str(&toml).unwrap_or_else(|e| panic!("variant '{spec}': {e}"))
}

/// Monte-Carlo of `specs` on `scenario` over `runs` seeds, at `times`.
fn monte_carlo(
    scenario: &str,
    runs: u64,
    specs: &[&str],
    times: &[f64],
) -> Vec<(RunJudged, Vec<nalgebra::Vector3<f64>>)> {
    let methods: Vec<MethodConfig> = specs.iter().map(|s| variant(s).with_tn(600.0)).collect();
    let seeds: Vec<u64> = (1..=runs).collect();
    let threads = std::env::var("AKF_THREADS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1usize);
    let out = std::sync::Mutex::new(Vec::new());
    std::thread::scope(|s| {
        for chunk in seeds.chunks(seeds.len().div_ceil(threads)) {
            let (out, methods) = (&out, &methods);
            s.spawn(move || {
                for &seed in chunk {
                    let sc = Scenario::for_run(scenario, seed).unwrap();
                    let ctx = AlignmentConfig::at(sc.latitude_deg, sc.height_m)
                        .context()
                        .unwrap();
                    let judged = judge_run(&sc, seed, methods, &ctx, times).unwrap();
                    let limits = run_limits(&sc, times);
                    out.lock().unwrap().push((seed, judged, limits));
                }
            });
        }
    });
    let mut v = out.into_inner().unwrap();
    v.sort_by_key(|r| r.0);
    v.into_iter().map(|(_, j, l)| (j, l)).collect()
}

/// On `static` the joint filter's yaw covers its error as issue 7 defines it (≥ 95 % within 3σ over
/// the runs, RMS(e/σ) not above 1.5) and its yaw RMS stays within 1.3× that of `rls` at 600 s.
#[test]
fn joint_akf_yaw_sigma_is_honest_on_static() {
    let times = [300.0, 600.0];
    let runs = monte_carlo("static", 12, &["akf", "rls"], &times);
    let yaw = |m: usize, ti: usize| -> Vec<(f64, f64)> {
        runs.iter()
            .map(|(j, _)| {
                let j = j[m][ti].expect("an estimate at 300 s");
                (j.error[2], j.sigma[2])
            })
            .collect()
    };
    for ti in 0..times.len() {
        let akf = yaw(0, ti);
        let inside = akf.iter().filter(|(e, s)| e.abs() <= 3.0 * s).count();
        let z = Stats::of(akf.iter().map(|(e, s)| e / s)).rms;
        assert!(
            inside * 100 >= 95 * akf.len(),
            "{inside}/{} within 3σ at {} s",
            akf.len(),
            times[ti]
        );
        assert!(z < 1.5, "RMS(e/σ) = {z} at {} s", times[ti]);
    }
    let rms = |m: usize| Stats::of(yaw(m, 1).iter().map(|(e, _)| *e)).rms;
    assert!(
        rms(0) < 1.3 * rms(1),
        "yaw RMS at 600 s: akf {}″, rls {}″",
        rms(0) / ARCSEC,
        rms(1) / ARCSEC
    );
}

/// The tables of docs/akf.md. `AKF_SCENARIO` (default static), `AKF_RUNS` (50), `AKF_VARIANTS`
/// (`;`-separated [`variant`] specs), `AKF_THREADS` (1), `AKF_STD` (arcsec targets of yaw std,
/// `,`-separated). Run:
/// `cargo test --release --test akf -- --ignored --nocapture tables`.
#[test]
#[ignore = "measurement: prints the tables of docs/akf.md"]
fn tables() {
    let env = |k: &str, d: &str| std::env::var(k).unwrap_or_else(|_| d.to_owned());
    let scenario = env("AKF_SCENARIO", "static");
    let runs: u64 = env("AKF_RUNS", "50").parse().unwrap();
    let specs_s = env(
        "AKF_VARIANTS",
        "trad;rls,first=half;rls,first=initial;akf,first=initial;akf,first=half;\
         akf,law=innovation,first=initial;akf,law=innovation,first=half",
    );
    let specs: Vec<&str> = specs_s.split(';').collect();
    let targets: Vec<f64> = env("AKF_STD", "150,100,60")
        .split(',')
        .map(|v| v.parse().unwrap())
        .collect();
    let step = 2.5;
    let times: Vec<f64> = (1..=(600.0 / step) as u64)
        .map(|k| k as f64 * step)
        .collect();
    let res = monte_carlo(&scenario, runs, &specs, &times);
    let at = |t: f64| times.iter().position(|&x| (x - t).abs() < 1e-9).unwrap();
    println!("\n### {scenario}, {runs} runs (seeds 1..={runs}), yaw in arcsec\n");
    println!("| t (s) | variant | yaw mean | yaw std | yaw RMS | yaw ratio | pitch ratio | roll ratio | yaw ≤3σ | yaw e/σ |");
    println!("|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|");
    for t in [60.0, 120.0, 300.0, 600.0] {
        let ti = at(t);
        for (m, spec) in specs.iter().enumerate() {
            let js: Vec<_> = res
                .iter()
                .filter_map(|(j, l)| j[m][ti].map(|j| (j, l[ti])))
                .collect();
            let err = Stats::of(js.iter().map(|(j, _)| j.error[2] / ARCSEC));
            let ratio = |a: usize| Stats::of(js.iter().map(|(j, l)| j.error[a] / l[a])).rms;
            let z = Stats::of(js.iter().map(|(j, _)| j.error[2] / j.sigma[2])).rms;
            let inside = js
                .iter()
                .filter(|(j, _)| j.error[2].abs() <= 3.0 * j.sigma[2])
                .count();
            println!(
                "| {t} | `{spec}` | {:.1} | {:.1} | {:.1} | {:.2} | {:.2} | {:.2} | {:.0} % | {:.2} |",
                err.mean,
                err.std,
                err.rms,
                ratio(2),
                ratio(0),
                ratio(1),
                100.0 * inside as f64 / js.len().max(1) as f64,
                z
            );
        }
    }
    println!(
        "\nTime from which the yaw standard deviation over the runs stays below the target:\n"
    );
    println!(
        "| variant | {} |",
        targets
            .iter()
            .map(|t| format!("std < {t}″"))
            .collect::<Vec<_>>()
            .join(" | ")
    );
    println!("|---|{}", "---:|".repeat(targets.len()));
    for (m, spec) in specs.iter().enumerate() {
        let std_at = |ti: usize| {
            let s = Stats::of(
                res.iter()
                    .filter_map(|(j, _)| j[m][ti].map(|j| j.error[2] / ARCSEC)),
            );
            (s.n == res.len()).then_some(s.std)
        };
        let cells: Vec<String> = targets
            .iter()
            .map(|&target| {
                let ok = |ti: usize| std_at(ti).is_some_and(|s| s < target);
                match (0..times.len()).rev().take_while(|&ti| ok(ti)).last() {
                    Some(ti) => format!("{} s", times[ti]),
                    None => "> 600 s".to_owned(),
                }
            })
            .collect();
        println!("| `{spec}` | {} |", cells.join(" | "));
    }
}
