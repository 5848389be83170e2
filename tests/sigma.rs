//! A test of statistics over the sea-state Monte-Carlo of issue 9 itself: the hundred random sea
//! states of `sins-align compare --scenario sea --runs 100` (seeds 1–100, every run its own
//! latitude, attitude, sway and sensor biases, 600 s, `pkf` normalised to the run's length as
//! `compare` does), judged as `compare` judges them. It checks
//! - **σ consistency** at 60, 120, 300 and 600 s, every angle: at least 95 of the 100 runs within
//!   3σ and RMS(error/σ) in [0.7, 1.4] — the goal, no allowance; the same check rejects the
//!   σ divided or multiplied by three, so it can fail;
//! - **the accuracy goals**, each run's error over its own limit_rms pooled as sqrt(mean(ratio²)):
//!   heading ≤ 2.0 at 120 s, ≤ 1.3 at 300 s, ≤ 1.1 at 600 s; pitch and roll ≤ 1.2 at 120, 300 and
//!   600 s. The level's limit is the physical one (`limit::level_floor`: the gyro's angle random
//!   walk keeps tilting the attitude, so the current level cannot be known better than
//!   √(ARW·VRW/g), 0.35″ with this sensor, where eq. 25's VRW/(g√T) gave 0.19″ at 120 s); with it
//!   and the measurement variance identified with the sway lines the level is 1.09 / 1.15 at 120 s
//!   (1.36 / 1.36 against eq. 25 with the configured R, docs/sigma.md §4).
//!
//! Why all hundred and not a smaller sample: the per-run ratio is heavy-tailed (a run whose limit
//! component is 0.3″ weighs as much as sixty ordinary ones), so small samples are not
//! representative: seeds 1–16 hold four of the six worst headings at 300 s (pooled 1.52 against
//! 1.08 over the hundred), seeds 1–32 give pitch 1.38 at 600 s (1.14 over the hundred). T_n is not
//! the cause (300 or 600 s give the same figures at 120 and 300 s). The hundred runs cost about 40 s
//! of CPU in release, on as many threads as there are cores; in a debug build the test is ignored.

use nalgebra::Vector3;
use sins_align::evaluation::{judge_run, run_limits, Judged};
use sins_align::sim::Scenario;
use sins_align::{AlignmentConfig, MethodConfig};

/// Sea states (seeds 1–100, as `compare --scenario sea --runs 100`), each run 600 s.
const RUNS: u64 = 100;
const DURATION_S: f64 = 600.0;
const TIMES: [f64; 4] = [60.0, 120.0, 300.0, 600.0];

/// The goal: at least 95 % of the runs within 3σ, RMS(error/σ) within this band.
const MAX_OUTSIDE_3SIGMA: usize = 5;
const RMS_BAND: (f64, f64) = (0.7, 1.4);

/// The accuracy goals per time: the largest pooled ratio to the limit for [pitch, roll, yaw]
/// (`None`: no goal).
const RATIO_GOALS: [[Option<f64>; 3]; 4] = [
    [None, None, None],
    [Some(1.2), Some(1.2), Some(2.0)],
    [Some(1.2), Some(1.2), Some(1.3)],
    [Some(1.2), Some(1.2), Some(1.1)],
];

/// One run at every reported time: the answer of `pkf` and the run's own limit_rms.
type Run = Vec<(Judged, Vector3<f64>)>;

fn run(seed: u64) -> Run {
    let method = MethodConfig::by_name("pkf").unwrap().with_tn(DURATION_S);
    let mut scenario = Scenario::sea(seed);
    scenario.duration_s = DURATION_S;
    let config = AlignmentConfig::at(scenario.latitude_deg, scenario.height_m);
    let ctx = config.context().unwrap();
    let judged = judge_run(&scenario, seed, &[method], &ctx, &TIMES).unwrap();
    let limits = run_limits(&scenario, &TIMES);
    judged[0]
        .iter()
        .zip(limits)
        .map(|(j, l)| (j.expect("an estimate at every reported time"), l))
        .collect()
}

/// `[time][run]`, the runs in seed order whatever the number of threads.
fn monte_carlo() -> Vec<Vec<(Judged, Vector3<f64>)>> {
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get()) as u64;
    let mut runs: Vec<(u64, Run)> = std::thread::scope(|s| {
        let workers: Vec<_> = (0..threads)
            .map(|w| {
                s.spawn(move || {
                    (1 + w..=RUNS)
                        .step_by(threads as usize)
                        .map(|seed| (seed, run(seed)))
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        workers
            .into_iter()
            .flat_map(|w| w.join().unwrap())
            .collect()
    });
    runs.sort_by_key(|(seed, _)| *seed);
    (0..TIMES.len())
        .map(|ti| runs.iter().map(|(_, r)| r[ti]).collect())
        .collect()
}

/// Per angle: runs outside 3σ and RMS(error/σ), with σ multiplied by `scale`.
fn consistency(runs: &[(Judged, Vector3<f64>)], scale: f64) -> [(usize, f64); 3] {
    [0, 1, 2].map(|i| {
        let z: Vec<f64> = runs
            .iter()
            .map(|(j, _)| j.error[i] / (scale * j.sigma[i]))
            .collect();
        let outside = z.iter().filter(|z| z.abs() > 3.0).count();
        (outside, rms(&z))
    })
}

fn consistent(c: &[(usize, f64); 3]) -> bool {
    c.iter().all(|&(outside, rms)| {
        outside <= MAX_OUTSIDE_3SIGMA && (RMS_BAND.0..=RMS_BAND.1).contains(&rms)
    })
}

/// Per angle, sqrt(mean over runs of (error / the run's limit_rms)²), as `compare` pools it.
fn pooled_ratio(runs: &[(Judged, Vector3<f64>)]) -> [f64; 3] {
    [0, 1, 2].map(|i| {
        let r: Vec<f64> = runs.iter().map(|(j, l)| j.error[i] / l[i]).collect();
        rms(&r)
    })
}

fn rms(v: &[f64]) -> f64 {
    (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt()
}

#[test]
#[cfg_attr(
    debug_assertions,
    ignore = "a hundred 600 s runs: run it in release (cargo test --release --test sigma)"
)]
fn pkf_meets_the_sea_state_goals_with_a_consistent_sigma() {
    let mc = monte_carlo();
    let mut failures = Vec::new();
    for ((t, runs), goals) in TIMES.iter().zip(&mc).zip(RATIO_GOALS) {
        let c = consistency(runs, 1.0);
        let ratio = pooled_ratio(runs);
        eprintln!(
            "t = {t} s: [pitch, roll, yaw] (outside 3σ, RMS(e/σ)) = {c:?}, ratio to the limit {ratio:.2?}"
        );
        if !consistent(&c) {
            failures.push(format!("t = {t} s: σ inconsistent, {c:?}"));
        }
        for scale in [1.0 / 3.0, 3.0] {
            assert!(
                !consistent(&consistency(runs, scale)),
                "t = {t} s: σ × {scale} passes the check"
            );
        }
        for ((angle, goal), r) in ["pitch", "roll", "yaw"].iter().zip(goals).zip(ratio) {
            if let Some(goal) = goal {
                if r > goal {
                    failures.push(format!("t = {t} s: {angle} ratio {r:.3} > {goal}"));
                }
            }
        }
    }
    assert!(
        failures.is_empty(),
        "sea-state goals (≤ {MAX_OUTSIDE_3SIGMA} of {RUNS} outside 3σ, RMS(e/σ) in {RMS_BAND:?}, ratios {RATIO_GOALS:?}): {failures:?}"
    );
}
