//! Swaying-base IMU simulator with truth (docs/alignment.md §10, §12).
//!
//! [`Trajectory`] gives the analytic attitude, rates and specific force of a moored ship; [`Simulator`]
//! integrates them into exact IMU increments per sample (Gauss–Legendre on sub-steps) and adds the
//! PSINS-style [`SensorErrors`] from a seeded, reproducible noise stream. [`Scenario`] names the four
//! public cases, draws random sea states from a seed and serialises every parameter.

mod errors;
mod scenario;
mod trajectory;

pub use errors::{ErrorSpec, SensorErrors};
pub use scenario::{
    Scenario, ScenarioError, SwayTerm, Wave, SCENARIOS, SEA, SEA_ANGULAR_PERIOD_S,
    SEA_LINEAR_PERIOD_S, SEA_MAX_ANGULAR_DEG, SEA_MAX_LATITUDE_DEG, SEA_MAX_LINEAR_M,
    SEA_MAX_TERMS, SEA_MAX_TILT_DEG,
};
pub use trajectory::{Sinusoid, Trajectory};

use crate::attitude::Euler;
use crate::imu::{ImuSample, SampleKind};
use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// Sub-steps per sample; each is integrated with 3-point Gauss–Legendre (exact to degree 5).
const SUBSTEPS: usize = 2;

/// Generates the IMU samples of a scenario, one per call to `next`, at t = ts, 2ts, … until the duration.
pub struct Simulator {
    trajectory: Trajectory,
    errors: SensorErrors,
    kind: SampleKind,
    ts: f64,
    samples: u64,
    k: u64,
    rng: ChaCha8Rng,
}

impl Simulator {
    /// A run of `scenario` with noise seed `seed`.
    pub fn new(scenario: &Scenario, seed: u64) -> Result<Self, ScenarioError> {
        scenario.validate()?;
        let ts = 1.0 / scenario.rate_hz;
        Ok(Simulator {
            trajectory: scenario.trajectory(),
            errors: scenario.errors.to_si(),
            kind: scenario.output_kind(),
            ts,
            samples: (scenario.duration_s * scenario.rate_hz).round() as u64,
            k: 0,
            rng: ChaCha8Rng::seed_from_u64(seed),
        })
    }

    /// The trajectory being simulated.
    pub fn trajectory(&self) -> &Trajectory {
        &self.trajectory
    }

    /// Number of samples the run produces.
    pub fn len(&self) -> u64 {
        self.samples
    }

    /// Whether the run has no samples.
    pub fn is_empty(&self) -> bool {
        self.samples == 0
    }

    /// True attitude [pitch, roll, yaw] at t, rad.
    pub fn truth(&self, t: f64) -> Euler {
        self.trajectory.attitude(t)
    }

    /// Error-free increments (Δθ rad, Δv m/s) over [t0, t1], body frame.
    pub fn exact_increments(&self, t0: f64, t1: f64) -> (Vector3<f64>, Vector3<f64>) {
        // 3-point Gauss–Legendre nodes and weights on [-1, 1].
        const X: [f64; 3] = [-0.774_596_669_241_483_4, 0.0, 0.774_596_669_241_483_4];
        const W: [f64; 3] = [5.0 / 9.0, 8.0 / 9.0, 5.0 / 9.0];
        let h = (t1 - t0) / SUBSTEPS as f64;
        let (mut dth, mut dv) = (Vector3::zeros(), Vector3::zeros());
        for s in 0..SUBSTEPS {
            let mid = t0 + (s as f64 + 0.5) * h;
            for j in 0..3 {
                let t = mid + X[j] * h / 2.0;
                let (w, f) = self.trajectory.imu(t);
                dth += w * (W[j] * h / 2.0);
                dv += f * (W[j] * h / 2.0);
            }
        }
        (dth, dv)
    }
}

impl Iterator for Simulator {
    type Item = ImuSample;

    fn next(&mut self) -> Option<ImuSample> {
        if self.k >= self.samples {
            return None;
        }
        let t0 = self.k as f64 * self.ts;
        self.k += 1;
        let t1 = self.k as f64 * self.ts;
        let (dth, dv) = self.exact_increments(t0, t1);
        let mut normal = || Vector3::from_fn(|_, _| StandardNormal.sample(&mut self.rng));
        let (n_g, n_a) = (normal(), normal());
        let (dth, dv) = self.errors.apply(dth, dv, self.ts, &n_g, &n_a);
        let (gyro, accel) = match self.kind {
            SampleKind::Increment => (dth, dv),
            SampleKind::Rate => (dth / self.ts, dv / self.ts),
        };
        Some(ImuSample {
            t: t1,
            dt: self.ts,
            kind: self.kind,
            gyro,
            accel,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::attitude::euler_to_dcm;
    use crate::earth::{Earth, ARCSEC};
    use crate::mechanisation::Mechanisation;
    use nalgebra::Matrix3;

    /// C_b^{b0}(t) from the truth: C_{b0}^{i0} = C_n^{i0}(0) C_b^n(0) and C_b^{b0} = C_{i0}^{b0} C_n^{i0}(t) C_b^n(t).
    fn truth_c_b_to_b0(sim: &Simulator, earth: &Earth, t: f64) -> Matrix3<f64> {
        let c_b0_to_i0 = earth.c_i0_to_n(0.0).transpose() * euler_to_dcm(&sim.truth(0.0));
        c_b0_to_i0.transpose() * earth.c_i0_to_n(t).transpose() * euler_to_dcm(&sim.truth(t))
    }

    /// Ideal sway data integrated by the mechanisation returns to the true attitude within 1″ over 600 s,
    /// and its apparent velocity is the closed form C_{i0}^{b0} V^{i0}.
    #[test]
    fn ideal_sway_integrates_back_to_truth() {
        let scenario = Scenario::by_name("sway").unwrap().error_free();
        let sim = Simulator::new(&scenario, 1).unwrap();
        let earth = Earth::new(scenario.latitude_deg.to_radians(), scenario.height_m);
        let c_b0_to_i0 = earth.c_i0_to_n(0.0).transpose() * euler_to_dcm(&sim.truth(0.0));
        let mut mech = Mechanisation::new(1).unwrap();
        let mut samples = Simulator::new(&scenario, 1).unwrap();
        let mut worst = 0.0f64;
        let mut last = None;
        for s in samples.by_ref() {
            let e = mech.push(&s).unwrap().unwrap();
            if (s.t as u64).is_multiple_of(60) && (s.t - s.t.round()).abs() < 1e-9 {
                let c = truth_c_b_to_b0(&sim, &earth, e.t);
                let err = (c.transpose() * e.q_b_to_b0.to_rotation_matrix().into_inner()
                    - Matrix3::identity())
                .norm();
                worst = worst.max(err);
            }
            last = Some(e);
        }
        assert!(worst < ARCSEC, "attitude drift {} arcsec", worst / ARCSEC);
        let e = last.unwrap();
        assert!((e.t - 600.0).abs() < 1e-9);
        let v_want = c_b0_to_i0.transpose() * earth.v_i0(e.t);
        assert!(
            (e.v_b0 - v_want).norm() < 1e-3,
            "V error {}",
            (e.v_b0 - v_want).norm()
        );
    }

    #[test]
    fn runs_are_reproducible_by_seed() {
        let sc = Scenario::by_name("sway-linear").unwrap();
        let a: Vec<_> = Simulator::new(&sc, 7).unwrap().take(50).collect();
        let b: Vec<_> = Simulator::new(&sc, 7).unwrap().take(50).collect();
        let c: Vec<_> = Simulator::new(&sc, 8).unwrap().take(50).collect();
        assert_eq!(a, b);
        assert_ne!(a, c);
    }
}
