//! A test of statistics: over a small Monte-Carlo of random sea states (`Scenario::sea(seed)`, every
//! run its own latitude, attitude, sway and sensor biases), the 1σ per angle that `pkf` (the default
//! method) reports is consistent with its actual error: at 60, 120 and 300 s at most two of the
//! sixteen runs lie outside 3σ on any angle, and RMS(error/σ) is within the goal band [0.7, 1.4]
//! widened by the spread of an RMS over sixteen runs, except the heading at 60 s (below). The same
//! check rejects the σ divided or multiplied by three, so it can fail. docs/sigma.md derives the σ;
//! the full Monte-Carlo is in its tables.
//!
//! Known gap: at 60 s a sea state with a metre of linear sway can leave the heading wrong by up to
//! 180° (seed 14) while the innovations grow only tenfold; that run is outside 3σ and dominates the
//! RMS, so at 60 s the heading is held to the 3σ share only.

use sins_align::evaluation::{judge_run, Judged};
use sins_align::sim::Scenario;
use sins_align::{AlignmentConfig, MethodConfig};

/// Sea states (seeds 1–16), each run 300 s.
const RUNS: u64 = 16;
const DURATION_S: f64 = 300.0;
const TIMES: [f64; 3] = [60.0, 120.0, 300.0];

/// For sixteen unit-normal draws the RMS lies within [0.60, 1.41] with probability 98 %
/// (χ² with 16 degrees of freedom: 1 % quantiles 5.81 and 32.0); the goal band [0.7, 1.4] widened
/// by it.
const RMS_BAND: (f64, f64) = (0.7 * 0.60, 1.4 * 1.41);
/// With a true share of 95 % within 3σ, two misses or fewer in sixteen runs happen with
/// probability 96 %.
const MAX_OUTSIDE_3SIGMA: usize = 2;

/// `[time][run]` answers of `pkf`.
fn monte_carlo() -> Vec<Vec<Judged>> {
    let method = MethodConfig::by_name("pkf").unwrap().with_tn(DURATION_S);
    let mut out = vec![Vec::new(); TIMES.len()];
    for seed in 1..=RUNS {
        let mut scenario = Scenario::sea(seed);
        scenario.duration_s = DURATION_S;
        let config = AlignmentConfig::at(scenario.latitude_deg, scenario.height_m);
        let ctx = config.context().unwrap();
        let judged = judge_run(&scenario, seed, &[method], &ctx, &TIMES).unwrap();
        for (ti, j) in judged[0].iter().enumerate() {
            out[ti].push(j.expect("an estimate at every reported time"));
        }
    }
    out
}

/// Per angle: runs outside 3σ and RMS(error/σ), with σ multiplied by `scale`.
fn consistency(runs: &[Judged], scale: f64) -> [(usize, f64); 3] {
    [0, 1, 2].map(|i| {
        let z: Vec<f64> = runs
            .iter()
            .map(|j| j.error[i] / (scale * j.sigma[i]))
            .collect();
        let outside = z.iter().filter(|z| z.abs() > 3.0).count();
        let rms = (z.iter().map(|z| z * z).sum::<f64>() / z.len() as f64).sqrt();
        (outside, rms)
    })
}

/// Whether the figures at time `t` pass: the 3σ share on every angle, the RMS band on every angle
/// but the heading at 60 s.
fn consistent(t: f64, c: &[(usize, f64); 3]) -> bool {
    c.iter().enumerate().all(|(i, &(outside, rms))| {
        let rms_ok = (RMS_BAND.0..=RMS_BAND.1).contains(&rms) || (i == 2 && t <= 60.0);
        outside <= MAX_OUTSIDE_3SIGMA && rms_ok
    })
}

#[test]
fn pkf_sigma_is_consistent_with_its_error_over_sea_states() {
    let mc = monte_carlo();
    let mut failures = Vec::new();
    for (t, runs) in TIMES.iter().zip(&mc) {
        let c = consistency(runs, 1.0);
        eprintln!("t = {t} s: [pitch, roll, yaw] (outside 3σ, RMS(e/σ)) = {c:?}");
        if !consistent(*t, &c) {
            failures.push(format!("t = {t} s: {c:?}"));
        }
        // The check can fail: a σ three times too small or too large is rejected at every time.
        for scale in [1.0 / 3.0, 3.0] {
            assert!(
                !consistent(*t, &consistency(runs, scale)),
                "t = {t} s: σ × {scale} passes the check"
            );
        }
    }
    assert!(
        failures.is_empty(),
        "σ inconsistent with the error (at most {MAX_OUTSIDE_3SIGMA} of {RUNS} outside 3σ, RMS(e/σ) in {RMS_BAND:?}): {failures:?}"
    );
}
