//! Strapdown mechanisation in the frozen start-up body frame b0 (docs/alignment.md §3; PSINS `cnscl`, `qupdt`).
//!
//! b0 is inertial, so there is no earth-rate term: the gyros' ω_ib^b drives q_b^{b0} directly, and the
//! specific force rotated into b0 integrates to the apparent velocity V^{b0} (m/s) and position P^{b0} (m).

use crate::imu::{ImuSample, SampleError};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};

/// Largest supported number of sub-samples per update.
pub const MAX_SUBSAMPLES: usize = 5;

/// Coning/sculling coefficients (PSINS glv.cs) for n = 2..5 sub-samples.
const CS: [&[f64]; 4] = [
    &[2.0 / 3.0],
    &[9.0 / 20.0, 27.0 / 20.0],
    &[54.0 / 105.0, 92.0 / 105.0, 214.0 / 105.0],
    &[250.0 / 504.0, 525.0 / 504.0, 650.0 / 504.0, 1375.0 / 504.0],
];

/// Mechanisation state after an update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Epoch {
    /// Time since t0 (the start of the first sample's interval), s.
    pub t: f64,
    /// Attitude of the body relative to b0, q_b^{b0}.
    pub q_b_to_b0: UnitQuaternion<f64>,
    /// Apparent velocity V^{b0} = ∫ C_b^{b0} f^b dt, m/s.
    pub v_b0: Vector3<f64>,
    /// Apparent position P^{b0} = ∫ V^{b0} dt, m.
    pub p_b0: Vector3<f64>,
    /// Sample time of the sample that completed this update (sensor clock), s.
    pub sample_t: f64,
}

/// b0 mechanisation with coning and sculling corrections over 1 to 5 sub-samples per update.
#[derive(Debug, Clone)]
pub struct Mechanisation {
    subsamples: usize,
    pending: [(Vector3<f64>, Vector3<f64>); MAX_SUBSAMPLES],
    n_pending: usize,
    pending_dt: f64,
    previous: (Vector3<f64>, Vector3<f64>),
    start: Option<f64>,
    last_t: Option<f64>,
    epoch: Epoch,
}

/// The sub-sample count is outside 1..=5.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("sub-samples per update must be 1 to {MAX_SUBSAMPLES}, got {0}")]
pub struct SubsampleError(pub usize);

impl Mechanisation {
    /// A mechanisation that updates every `subsamples` samples (1 = the single-sample form, which
    /// uses the previous sample for its coning and sculling terms and updates on every sample).
    pub fn new(subsamples: usize) -> Result<Self, SubsampleError> {
        if !(1..=MAX_SUBSAMPLES).contains(&subsamples) {
            return Err(SubsampleError(subsamples));
        }
        Ok(Mechanisation {
            subsamples,
            pending: [(Vector3::zeros(), Vector3::zeros()); MAX_SUBSAMPLES],
            n_pending: 0,
            pending_dt: 0.0,
            previous: (Vector3::zeros(), Vector3::zeros()),
            start: None,
            last_t: None,
            epoch: Epoch {
                t: 0.0,
                q_b_to_b0: UnitQuaternion::identity(),
                v_b0: Vector3::zeros(),
                p_b0: Vector3::zeros(),
                sample_t: 0.0,
            },
        })
    }

    /// Sub-samples per update.
    pub fn subsamples(&self) -> usize {
        self.subsamples
    }

    /// The state after the latest update.
    pub fn epoch(&self) -> &Epoch {
        &self.epoch
    }

    /// Sensor time of t0, once the first sample has arrived, s.
    pub fn start_time(&self) -> Option<f64> {
        self.start
    }

    /// Feeds one sample. Returns the new epoch when this sample completed an update.
    pub fn push(&mut self, sample: &ImuSample) -> Result<Option<Epoch>, SampleError> {
        sample.validate()?;
        if let Some(previous) = self.last_t {
            if sample.t <= previous {
                return Err(SampleError::TimeNotIncreasing {
                    t: sample.t,
                    previous,
                });
            }
        }
        self.last_t = Some(sample.t);
        let start = *self.start.get_or_insert(sample.t - sample.dt);
        self.pending[self.n_pending] = sample.increments();
        self.n_pending += 1;
        self.pending_dt += sample.dt;
        if self.n_pending < self.subsamples {
            return Ok(None);
        }
        let (phi, dv) = self.compensated_increments();
        let ts = self.pending_dt;
        self.n_pending = 0;
        self.pending_dt = 0.0;

        let e = &mut self.epoch;
        let v_prev = e.v_b0;
        // Velocity uses the attitude BEFORE its update (the sculling term is expressed in b_{k-1}).
        e.v_b0 += e.q_b_to_b0.transform_vector(&dv);
        e.p_b0 += (v_prev + e.v_b0) * (ts / 2.0);
        e.q_b_to_b0 =
            UnitQuaternion::new_normalize(e.q_b_to_b0.into_inner() * rotation_vector_to_quat(&phi));
        e.t = sample.t - start;
        e.sample_t = sample.t;
        Ok(Some(*e))
    }

    /// Coning-compensated rotation vector φ_m and rotation+sculling-compensated Δv_m over the update.
    fn compensated_increments(&mut self) -> (Vector3<f64>, Vector3<f64>) {
        let n = self.subsamples;
        let samples = &self.pending[..n];
        if n == 1 {
            let (dth, dv) = samples[0];
            let (pth, pv) = self.previous;
            self.previous = (dth, dv);
            let phi = dth + pth.cross(&dth) / 12.0;
            let dvm = dv + dth.cross(&dv) / 2.0 + (pth.cross(&dv) + pv.cross(&dth)) / 12.0;
            return (phi, dvm);
        }
        let cs = CS[n - 2];
        let (mut c_th, mut c_v) = (Vector3::zeros(), Vector3::zeros());
        for (k, &(dth, dv)) in samples[..n - 1].iter().enumerate() {
            c_th += dth * cs[k];
            c_v += dv * cs[k];
        }
        let sum_th: Vector3<f64> = samples.iter().map(|s| s.0).sum();
        let sum_v: Vector3<f64> = samples.iter().map(|s| s.1).sum();
        let (last_th, last_v) = samples[n - 1];
        let phi = sum_th + c_th.cross(&last_th);
        let dvm = sum_v + sum_th.cross(&sum_v) / 2.0 + c_th.cross(&last_v) + c_v.cross(&last_th);
        (phi, dvm)
    }
}

/// q(φ) = [cos(|φ|/2); sin(|φ|/2) φ/|φ|], with a Taylor series for |φ|² < 1e-8 (PSINS `rv2q`).
pub fn rotation_vector_to_quat(phi: &Vector3<f64>) -> Quaternion<f64> {
    let n2 = phi.norm_squared();
    let (c, s) = if n2 < 1e-8 {
        (1.0 - n2 / 8.0, 0.5 - n2 / 48.0)
    } else {
        let n = n2.sqrt();
        let (sin, cos) = (n / 2.0).sin_cos();
        (cos, sin / n)
    };
    Quaternion::new(c, s * phi[0], s * phi[1], s * phi[2])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::imu::SampleKind;

    fn increment(t: f64, dt: f64, gyro: Vector3<f64>, accel: Vector3<f64>) -> ImuSample {
        ImuSample {
            t,
            dt,
            kind: SampleKind::Increment,
            gyro,
            accel,
        }
    }

    #[test]
    fn rejects_bad_subsample_counts() {
        assert!(Mechanisation::new(0).is_err());
        assert!(Mechanisation::new(6).is_err());
        for n in 1..=5 {
            assert!(Mechanisation::new(n).is_ok());
        }
    }

    /// Constant specific force and no rotation: V = f t and P = f t²/2 exactly, for every sub-sample count.
    #[test]
    fn constant_force_integrates_to_closed_forms() {
        let f = Vector3::new(0.1, -0.2, 9.8);
        for n in 1..=5 {
            let mut m = Mechanisation::new(n).unwrap();
            let dt = 0.005;
            for k in 1..=1200 {
                m.push(&increment(k as f64 * dt, dt, Vector3::zeros(), f * dt))
                    .unwrap();
            }
            let e = m.epoch();
            assert!((e.t - 6.0).abs() < 1e-12);
            assert!((e.v_b0 - f * 6.0).norm() < 1e-10);
            assert!((e.p_b0 - f * 18.0).norm() < 1e-9);
        }
    }

    /// A constant rate about a fixed axis: the attitude is exactly the accumulated angle.
    #[test]
    fn constant_rate_integrates_to_closed_form() {
        let w = Vector3::new(0.01, -0.02, 0.03);
        for n in [1, 2, 3, 4, 5] {
            let mut m = Mechanisation::new(n).unwrap();
            let dt = 0.005;
            for k in 1..=6000 {
                let s = ImuSample {
                    t: k as f64 * dt,
                    dt,
                    kind: SampleKind::Rate,
                    gyro: w,
                    accel: Vector3::zeros(),
                };
                m.push(&s).unwrap();
            }
            let expected = UnitQuaternion::from_scaled_axis(w * 30.0);
            assert!(m.epoch().q_b_to_b0.angle_to(&expected) < 1e-12);
        }
    }

    #[test]
    fn rejects_non_increasing_time_and_non_finite_values() {
        let mut m = Mechanisation::new(1).unwrap();
        m.push(&increment(1.0, 0.005, Vector3::zeros(), Vector3::zeros()))
            .unwrap();
        let err = m.push(&increment(1.0, 0.005, Vector3::zeros(), Vector3::zeros()));
        assert!(matches!(err, Err(SampleError::TimeNotIncreasing { .. })));
        let err = m.push(&increment(
            1.1,
            0.005,
            Vector3::new(f64::NAN, 0.0, 0.0),
            Vector3::zeros(),
        ));
        assert_eq!(err, Err(SampleError::NonFinite("gyro")));
        let err = m.push(&increment(1.1, 0.0, Vector3::zeros(), Vector3::zeros()));
        assert_eq!(err, Err(SampleError::BadInterval(0.0)));
    }
}
