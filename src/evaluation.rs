//! Monte-Carlo evaluation against simulated truth: the errors of several methods on one seeded run,
//! sampled at given alignment times. Pure: the caller decides how runs are scheduled.

use crate::attitude::{euler_error, euler_to_dcm, Euler};
use crate::earth::Earth;
use crate::limit::{limit, Limit};
use crate::methods::{Aligner, Context, MethodConfig, MethodError};
use crate::sim::{Scenario, ScenarioError, Simulator};
use nalgebra::Vector3;

/// Error building or running an evaluation.
#[derive(Debug, thiserror::Error)]
pub enum EvaluationError {
    /// Bad scenario.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// Bad method.
    #[error(transparent)]
    Method(#[from] MethodError),
    /// A simulated sample was rejected (a simulator defect).
    #[error("sample rejected: {0}")]
    Sample(#[from] crate::imu::SampleError),
}

/// Euler errors [pitch, roll, yaw] (estimate − truth, rad) of each method at each requested time;
/// `None` where a method had no estimate yet. Indexed `[method][time]`.
pub type RunErrors = Vec<Vec<Option<Euler>>>;

/// One method's answer at one time of a run, against the truth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Judged {
    /// Euler errors [pitch, roll, yaw], estimate − truth, rad.
    pub error: Euler,
    /// The 1σ the method claimed for them, rad.
    pub sigma: Vector3<f64>,
}

/// [`Judged`] answers indexed `[method][time]`; `None` where a method had no estimate yet.
pub type RunJudged = Vec<Vec<Option<Judged>>>;

/// Runs `scenario` with noise `seed` through every method in `methods`, recording errors at `times`
/// (seconds since t0, ascending; each is taken at the first sample at or after it).
pub fn evaluate_run(
    scenario: &Scenario,
    seed: u64,
    methods: &[MethodConfig],
    ctx: &Context,
    times: &[f64],
) -> Result<RunErrors, EvaluationError> {
    Ok(judge_run(scenario, seed, methods, ctx, times)?
        .into_iter()
        .map(|m| m.into_iter().map(|j| j.map(|j| j.error)).collect())
        .collect())
}

/// As [`evaluate_run`], with each answer's claimed σ beside its error.
pub fn judge_run(
    scenario: &Scenario,
    seed: u64,
    methods: &[MethodConfig],
    ctx: &Context,
    times: &[f64],
) -> Result<RunJudged, EvaluationError> {
    let mut sim = Simulator::new(scenario, seed)?;
    let mut aligners: Vec<_> = methods
        .iter()
        .map(|m| m.build(ctx))
        .collect::<Result<_, _>>()?;
    let mut out = vec![vec![None; times.len()]; methods.len()];
    let mut next = 0;
    let half_ts = 0.5 / scenario.rate_hz;
    while next < times.len() {
        let Some(sample) = sim.next() else { break };
        for a in aligners.iter_mut() {
            a.push(&sample)?;
        }
        while next < times.len() && sample.t + half_ts >= times[next] {
            for (m, a) in aligners.iter().enumerate() {
                out[m][next] = a.estimate().map(|e| {
                    let truth = euler_to_dcm(&sim.truth(e.t));
                    Judged {
                        error: euler_error(&e.c_b_to_n, &truth),
                        sigma: e.sigma,
                    }
                });
            }
            next += 1;
        }
    }
    Ok(out)
}

/// The run's own accuracy limit (`limit_rms` of [`limit`], rad, [pitch, roll, yaw]) at each of
/// `times`: its latitude and height, its sensor errors, the biases projected through its mean attitude.
pub fn run_limits(scenario: &Scenario, times: &[f64]) -> Vec<Vector3<f64>> {
    run_limit_parts(scenario, times)
        .iter()
        .map(|l| l.rms)
        .collect()
}

/// As [`run_limits`], the whole [`Limit`] (bias share and white-noise floor apart) at each time.
pub fn run_limit_parts(scenario: &Scenario, times: &[f64]) -> Vec<Limit> {
    let trajectory = scenario.trajectory();
    let earth = Earth::new(trajectory.latitude, trajectory.height);
    let errors = scenario.errors.to_si();
    times
        .iter()
        .map(|&t| {
            limit(
                &earth,
                &errors,
                &trajectory.att0,
                &trajectory.attitude(t),
                t,
            )
        })
        .collect()
}

/// The fixed alignment times of a report, s: those of the seed paper's Tab. 4, then the half hour
/// and the hour of a long run (issue 12).
pub const REPORT_TIMES_S: [f64; 6] = [60.0, 120.0, 300.0, 600.0, 1800.0, 3600.0];

/// The alignment times (s, ascending) a run of `duration_s` is reported at: the
/// [`REPORT_TIMES_S`] within the run, and the end of the run when it is not one of them. A 30 s
/// run is reported at 30 s; a 4 h run at 60, 120, 300, 600, 1800, 3600 and 14 400 s.
pub fn report_times(duration_s: f64) -> Vec<f64> {
    let mut times: Vec<f64> = REPORT_TIMES_S
        .into_iter()
        .filter(|&t| t <= duration_s)
        .collect();
    if times.last() != Some(&duration_s) {
        times.push(duration_s);
    }
    times
}

/// Mean, standard deviation and RMS of a set of values.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Stats {
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation (n − 1).
    pub std: f64,
    /// Root mean square.
    pub rms: f64,
    /// Number of values.
    pub n: usize,
}

impl Stats {
    /// Statistics of `values` (all zero when empty).
    pub fn of(values: impl IntoIterator<Item = f64>) -> Stats {
        let v: Vec<f64> = values.into_iter().collect();
        let n = v.len();
        if n == 0 {
            return Stats::default();
        }
        let mean = v.iter().sum::<f64>() / n as f64;
        let var = if n > 1 {
            v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64
        } else {
            0.0
        };
        let rms = (v.iter().map(|x| x * x).sum::<f64>() / n as f64).sqrt();
        Stats {
            mean,
            std: var.sqrt(),
            rms,
            n,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_run_is_reported_at_its_end_and_the_fixed_times_within_it() {
        assert_eq!(report_times(30.0), [30.0]);
        assert_eq!(report_times(60.0), [60.0]);
        assert_eq!(report_times(100.0), [60.0, 100.0]);
        assert_eq!(report_times(600.0), [60.0, 120.0, 300.0, 600.0]);
        assert_eq!(report_times(3600.0), REPORT_TIMES_S);
        assert_eq!(
            report_times(14_400.0),
            [60.0, 120.0, 300.0, 600.0, 1800.0, 3600.0, 14_400.0]
        );
    }
}
