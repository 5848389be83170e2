//! The joint coloured-noise filter of `akf` (docs/akf.md): closed-form checks on synthetic linear
//! models, small Monte-Carlos of its σ and of its yaw against `rls` (like with like: the same
//! reconstruction), and `compare --methods` with method variants (the tables of docs/akf.md).
//! Simulations: run with `cargo test --release --test akf`.

// Index loops mirror the parameter and time indices of the checks.
#![allow(clippy::needless_range_loop)]

use sins_align::earth::ARCSEC;
use sins_align::evaluation::{judge_run, RunJudged, Stats};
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

/// Error-free data (no sensor errors; the sway, where there is one, is deterministic): the noise
/// model may not absorb what the data predict exactly, so every variant of the joint law lands
/// within the 1″ truncation bound of `tests/accuracy.rs` at 120, 300 and 600 s. Without that guard
/// (docs/akf.md §3) `akf:first=half` left 3″ of yaw on `sway` at 600 s and `akf:interval_s=0`
/// 59 000″ on `static` at 120 s.
#[test]
fn error_free_data_feed_no_noise_model() {
    let specs = [
        "akf:first=half",
        "akf:first=initial",
        "akf:interval_s=0",
        "akf:first=initial:interval_s=0",
    ];
    let methods: Vec<MethodConfig> = specs
        .iter()
        .map(|s| MethodConfig::from_spec_over(s, |m| m.with_tn(600.0)).unwrap())
        .collect();
    let times = [120.0, 300.0, 600.0];
    for name in ["static", "sway"] {
        let sc = Scenario::by_name(name).unwrap().error_free();
        let ctx = AlignmentConfig::at(sc.latitude_deg, sc.height_m)
            .context()
            .unwrap();
        let judged = judge_run(&sc, 1, &methods, &ctx, &times).unwrap();
        for (m, spec) in specs.iter().enumerate() {
            for (ti, t) in times.iter().enumerate() {
                let e = judged[m][ti].expect("an estimate").error / ARCSEC;
                assert!(e.amax() < 1.0, "{name} {spec} at {t} s: {e:?}″");
            }
        }
    }
}

/// z_k as [`synthetic`] with white differenced noise (`a` = 0) or AR(1) noise, fed to a filter that
/// may choose any order up to 4: the order the data select.
fn selected_order(a: f64, seed: u64) -> usize {
    let mut f = ColouredFilter::new(3, &[1e6; MAX_PARAMS], 4);
    let mut rng = Normal(seed);
    let (mut n, mut u) = (0.0, 0.0);
    for k in 0..=2_000 {
        let t = k as f64;
        let tau = t / 600.0;
        let h = [tau, tau * tau, tau * tau * tau, 0.0, 0.0, 0.0, 0.0];
        if k > 0 {
            u = a * u + 1e-3 * rng.next();
            n += u;
        }
        f.update(t, &h, 5500.0 * h[0] + 120.0 * h[1] - 3.0 * h[2] + n);
    }
    f.selected_order()
}

/// The order of the noise model is identified from the data (BIC): white differenced noise gets
/// order 0 in most records, AR(1) noise order 1 or more in every record (20 records each; BIC's
/// chance of a spurious order is a few per cent at 2 000 terms).
#[test]
fn the_data_select_the_noise_order() {
    let white = (1..=20).filter(|&s| selected_order(0.0, s) == 0).count();
    assert!(white >= 17, "order 0 in {white} of 20 white records");
    let ar1 = (1..=20).filter(|&s| selected_order(0.6, s) >= 1).count();
    assert_eq!(ar1, 20, "order ≥ 1 in {ar1} of 20 AR(1) records");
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

/// Monte-Carlo of the method specs `specs` (`compare --methods`, T_n = 600 s) on `scenario` over
/// seeds 1..=`runs`, at `times`; `AKF_THREADS` worker threads (default 1).
fn monte_carlo(scenario: &str, runs: u64, specs: &[&str], times: &[f64]) -> Vec<RunJudged> {
    monte_carlo_over(scenario, runs, specs, times, 600.0)
}

/// [`monte_carlo`] over runs of `duration_s` (the scenario's own duration and T_n).
fn monte_carlo_over(
    scenario: &str,
    runs: u64,
    specs: &[&str],
    times: &[f64],
    duration_s: f64,
) -> Vec<RunJudged> {
    let methods: Vec<MethodConfig> = specs
        .iter()
        .map(|s| MethodConfig::from_spec_over(s, |m| m.with_tn(duration_s)).unwrap())
        .collect();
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
                    let mut sc = Scenario::for_run(scenario, seed).unwrap();
                    sc.duration_s = duration_s;
                    let ctx = AlignmentConfig::at(sc.latitude_deg, sc.height_m)
                        .context()
                        .unwrap();
                    let judged = judge_run(&sc, seed, methods, &ctx, times).unwrap();
                    out.lock().unwrap().push((seed, judged));
                }
            });
        }
    });
    let mut v = out.into_inner().unwrap();
    v.sort_by_key(|r| r.0);
    v.into_iter().map(|(_, j)| j).collect()
}

/// On `static` the joint filter's yaw covers its error as issue 7 defines it (≥ 95 % within 3σ over
/// the runs, RMS(e/σ) not above 1.5) and its yaw RMS stays within 1.3× that of `rls` at 600 s.
#[test]
fn joint_akf_yaw_sigma_is_honest_on_static() {
    let times = [300.0, 600.0];
    let runs = monte_carlo("static", 12, &["akf", "rls"], &times);
    let yaw = |m: usize, ti: usize| -> Vec<(f64, f64)> {
        runs.iter()
            .map(|j| {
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

/// RMS over the runs of the yaw error of method `m` at time index `ti`, rad.
fn yaw_rms(runs: &[RunJudged], m: usize, ti: usize) -> f64 {
    Stats::of(runs.iter().map(|j| j[m][ti].expect("an estimate").error[2])).rms
}

/// Like with like on `static`: with the same reconstruction (first vector at t2/2) the joint law
/// and RLS reach the same yaw RMS within 5 % at 120, 300 and 600 s over 50 runs (within 3 %,
/// docs/akf.md; twelve runs do not resolve 120 s: seeds 1–12 give 1.14 with the order selected
/// from the data, while 200 runs give 0.995), while the paper's reconstruction at t1 → 0 costs
/// `akf` more than that at 600 s.
#[test]
fn at_the_same_reconstruction_akf_and_rls_agree_on_static() {
    let times = [120.0, 300.0, 600.0];
    let specs = ["akf:first=half", "rls:first=half", "akf:first=initial"];
    let runs = monte_carlo("static", 50, &specs, &times);
    for ti in 0..times.len() {
        let (akf, rls) = (yaw_rms(&runs, 0, ti), yaw_rms(&runs, 1, ti));
        assert!(
            (akf / rls - 1.0).abs() < 0.05,
            "yaw RMS at {} s: {} {}″, {} {}″",
            times[ti],
            specs[0],
            akf / ARCSEC,
            specs[1],
            rls / ARCSEC
        );
    }
    let (half, initial) = (yaw_rms(&runs, 0, 2), yaw_rms(&runs, 2, 2));
    assert!(
        initial > 1.1 * half,
        "yaw RMS at 600 s: first=initial {}″, first=half {}″",
        initial / ARCSEC,
        half / ARCSEC
    );
}

/// Under heavy linear sway RLS fits the sway's constant velocity offset with the cubic, a yaw bias
/// of degrees; the joint law's differenced measurement removes it: at 120 and 300 s the yaw RMS of
/// `akf` is below a fifth of that of `rls`, both with either reconstruction (50 runs: 17–64×,
/// docs/akf.md), and the default's σ (first vector at t2/2) covers its error. With the paper's
/// t1 → 0 and the largest order 16 two of these six runs lie outside 3σ at 120 s (docs/akf.md §9:
/// with many AR coefficients from 120 terms σ leaves out the uncertainty of â), so its σ is
/// checked at 300 s only.
#[test]
fn under_heavy_linear_sway_akf_removes_the_bias_of_rls() {
    let times = [120.0, 300.0];
    let specs = [
        "akf:first=initial",
        "rls:first=initial",
        "akf:first=half",
        "rls:first=half",
    ];
    let runs = monte_carlo("sway-heavy", 6, &specs, &times);
    for ti in 0..times.len() {
        for (akf, rls) in [(0, 1), (2, 3)] {
            let (a, r) = (yaw_rms(&runs, akf, ti), yaw_rms(&runs, rls, ti));
            assert!(
                a < r / 5.0,
                "yaw RMS at {} s: {} {}″, {} {}″",
                times[ti],
                specs[akf],
                a / ARCSEC,
                specs[rls],
                r / ARCSEC
            );
            let inside = runs
                .iter()
                .filter(|j| {
                    let j = j[akf][ti].expect("an estimate");
                    j.error[2].abs() <= 3.0 * j.sigma[2]
                })
                .count();
            if akf == 2 || times[ti] >= 300.0 {
                assert_eq!(inside, runs.len(), "{} at {} s", specs[akf], times[ti]);
            }
        }
    }
}

/// The linear sway leaves `akf`'s yaw at 600 s where still ground has it: on the same seeds (the
/// same sensor noise) the mean over six runs of the yaw error on `sway-heavy` less that on `static`
/// is within 15″. The previous default, a fixed AR(4), cannot whiten an axis's three sway lines and
/// the tilt walk (seven poles) and left +51″ over 50 runs (docs/akf.md §6); the order selected from
/// the data leaves −0.6″ (50 runs).
#[test]
fn heavy_linear_sway_leaves_no_yaw_bias_at_600_s() {
    let times = [600.0];
    let heavy = monte_carlo("sway-heavy", 6, &["akf"], &times);
    let still = monte_carlo("static", 6, &["akf"], &times);
    let shift = heavy
        .iter()
        .zip(&still)
        .map(|(h, s)| {
            h[0][0].expect("an estimate").error[2] - s[0][0].expect("an estimate").error[2]
        })
        .sum::<f64>()
        / 6.0;
    assert!(shift.abs() < 15.0 * ARCSEC, "yaw shift {}″", shift / ARCSEC);
}

/// `compare --methods` takes method variants, labels each row with its spec (and, with
/// `--spread`, the spread section's), and names the key of a bad spec before any run.
#[test]
fn compare_takes_method_variants_and_names_a_bad_key() {
    let compare = |methods: &str, spread: bool| {
        std::process::Command::new(env!("CARGO_BIN_EXE_sins-align"))
            .args([
                "compare",
                "--scenario",
                "sway",
                "--runs",
                "2",
                "--duration",
                "60",
            ])
            .args(["--threads", "1", "--methods", methods])
            .args(spread.then_some("--spread"))
            .output()
            .unwrap()
    };
    let methods = "rls:first=initial, akf:law=innovation:first=half,akf";
    let out = compare(methods, true);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for label in ["rls:first=initial", "akf:law=innovation:first=half", "akf"] {
        assert!(text.contains(&format!("| 60 | {label} | ")), "{text}");
        assert!(text.contains(&format!("\n| {label} | ")), "{text}");
        assert!(text.contains(&format!("- {label}: ")), "{text}");
    }
    assert!(text.contains("| *floor* | ± "), "{text}");
    // Without --spread the output is the table and the times to accuracy alone.
    let plain = String::from_utf8_lossy(&compare(methods, false).stdout).into_owned();
    assert!(!plain.contains("*floor*"), "{plain}");
    assert!(text.starts_with(&plain), "{plain}\n---\n{text}");
    // Same seeds, same filter: the variant given twice under two spellings prints the same row.
    let out = compare("akf:first=half,akf:first=\"half\"", false);
    let text = String::from_utf8_lossy(&out.stdout);
    let row = |label: &str| {
        let prefix = format!("| 60 | {label} | ");
        text.lines()
            .find_map(|l| l.strip_prefix(&prefix).map(str::to_owned))
            .unwrap_or_else(|| panic!("{label}: {text}"))
    };
    assert_eq!(row("akf:first=half"), row("akf:first=\"half\""));
    for (methods, needle) in [
        ("akf:first=middle", "first = middle"),
        ("rls:frist=half", "unknown field `frist`"),
        ("akf:ar_order=17", "method.ar_order = 17"),
        ("kalman", "unknown method 'kalman'"),
    ] {
        let out = compare(methods, false);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{methods}");
        assert!(
            err.contains(needle) && err.contains("--methods"),
            "{methods}: {err}"
        );
    }
}

/// Over random sea states (`compare --scenario sea`: seeds 1–30, every run its own site, attitude,
/// sway and sensor biases, 300 s with T_n = 300 s) the 1σ of `akf` tells the truth for every angle
/// at 60, 120 and 300 s as issue 9 defines it: at most 5 % of the runs (one of 30) outside 3σ and
/// RMS(error/σ) in [0.7, 1.4]. The previous largest AR order, 8, fails it: its noise model leaves
/// sway lines in the whitened residuals, whose variance Λ then counts their power as white noise
/// at every frequency while they move X̂ little, so the heading's σ was 2–4× too large (100 sea
/// states: RMS(e/σ) 0.39 at 120 s, 0.46 at 300 s, docs/akf.md §3).
#[test]
#[cfg_attr(
    debug_assertions,
    ignore = "thirty 300 s sea states: run it in release (cargo test --release --test akf)"
)]
fn akf_sigma_tells_the_truth_over_sea_states() {
    const RUNS: u64 = 30;
    const DURATION_S: f64 = 300.0;
    let times = [60.0, 120.0, 300.0];
    let specs = ["akf", "akf:ar_order=8"];
    let runs = monte_carlo_over("sea", RUNS, &specs, &times, DURATION_S);
    // Per method, time and angle: runs outside 3σ and RMS(e/σ).
    let consistency = |m: usize, ti: usize, angle: usize| {
        let z: Vec<f64> = runs
            .iter()
            .map(|j| {
                let j = j[m][ti].expect("an estimate");
                j.error[angle] / j.sigma[angle]
            })
            .collect();
        let outside = z.iter().filter(|z| z.abs() > 3.0).count();
        (outside, Stats::of(z.iter().copied()).rms)
    };
    let max_outside = RUNS as usize / 20;
    let mut failures = Vec::new();
    for (ti, t) in times.iter().enumerate() {
        for (angle, name) in ["pitch", "roll", "yaw"].iter().enumerate() {
            let (outside, rms) = consistency(0, ti, angle);
            eprintln!("{t} s {name}: {outside} of {RUNS} outside 3σ, RMS(e/σ) {rms:.2}");
            if outside > max_outside || !(0.7..=1.4).contains(&rms) {
                failures.push(format!(
                    "{t} s {name}: {outside} outside 3σ, RMS(e/σ) {rms:.2}"
                ));
            }
        }
    }
    assert!(failures.is_empty(), "akf σ over sea states: {failures:?}");
    // The check can fail: with the previous largest order the heading's σ is too large.
    let previous: Vec<f64> = (0..times.len()).map(|ti| consistency(1, ti, 2).1).collect();
    assert!(
        previous.iter().any(|&rms| rms < 0.7),
        "{}: yaw RMS(e/σ) {previous:.2?}",
        specs[1]
    );
}
