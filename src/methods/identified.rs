//! Identification methods: per-axis parameter filters, then TRIAD on the reconstructed dual vector.
//! `rls`, `akf` and `pkf` (each in its own file, with its own configuration) are configurations of
//! this one solver.
//!
//! Their 1σ per angle (docs/sigma.md) is the root-sum-square of
//! - the filters' formal σ ([`reconstruct`]; for the fused heading, the level from the first vector's
//!   own covariance), which for the absolute-covariance filter (`pkf`) grows with the data misfit
//!   ([`scaled_by_fit`]: the pooled normalised innovations of the three axes); the relative-covariance
//!   laws (`rls`, `akf`) are scaled by their innovation variance already;
//! - what the sensor's bias specification puts into any stationary alignment at the site
//!   ([`crate::limit::bias_sigma`], docs/alignment.md eq. 24).

use super::{estimate_from, noise_floor, Estimate, SensorBiases, SensorNoise, Solver};
use crate::attitude::skew;
use crate::earth::Earth;
use crate::identification::{
    fuse_axes, reconstruct, AxisSnapshot, Disturbance, FirstVector, Fused, Model, NoiseLaw,
};
use crate::mechanisation::Epoch;
use nalgebra::{Matrix3, Vector3};

/// Model, filter law and reconstruction of one identification method.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct IdentificationConfig {
    /// Method name.
    #[serde(skip)]
    pub name: &'static str,
    /// Per-axis model.
    pub model: Model,
    /// Gain law.
    pub law: NoiseLaw,
    /// First reconstructed vector.
    pub first: FirstVector,
    /// Tilt random-walk disturbance states, if modelled.
    pub disturbance: Option<Disturbance>,
    /// Measurement-update interval of the axis filters, s (0 = every epoch).
    pub interval_s: f64,
    /// Heading from the rotation-constrained fusion of the three axes (exact models only).
    pub fused: bool,
}

/// Stage 3 of an identification method: keeps the latest epoch and axis snapshots.
pub struct Identified {
    config: IdentificationConfig,
    earth: Earth,
    biases: SensorBiases,
    start_s: f64,
    /// The latest epoch (its C_b^{b0} gives the current attitude).
    epoch: Option<Epoch>,
    /// The latest snapshots of the three axes (updated every measurement interval).
    axes: Option<[AxisSnapshot; 3]>,
    /// Their fusion, when the method fuses (recomputed with the snapshots, not per epoch).
    fused: Option<Fused>,
}

impl Identified {
    /// The solver for `config` at `earth` with a sensor of bias specification `biases`, producing
    /// estimates from `start_s` on.
    pub fn new(
        config: IdentificationConfig,
        earth: Earth,
        biases: SensorBiases,
        start_s: f64,
    ) -> Self {
        Identified {
            config,
            earth,
            biases,
            start_s,
            epoch: None,
            axes: None,
            fused: None,
        }
    }
}

impl Solver for Identified {
    fn name(&self) -> &'static str {
        self.config.name
    }

    fn observe(&mut self, epoch: &Epoch, axes: Option<&[AxisSnapshot; 3]>) {
        self.epoch = Some(*epoch);
        if let Some(axes) = axes {
            self.axes = Some(*axes);
            if self.config.fused {
                let c = &self.config;
                self.fused = fuse_axes(&c.model, &self.earth, axes, epoch.t, c.first);
            }
        }
    }

    fn solve(&self) -> Option<Estimate> {
        let (epoch, axes) = (self.epoch.as_ref()?, self.axes.as_ref()?);
        if epoch.t < self.start_s {
            return None;
        }
        let c = &self.config;
        let (c_b0_to_i0, mut sigma) = reconstruct(
            &c.model,
            &self.earth,
            axes,
            epoch.t,
            c.first,
            if c.fused {
                Some(self.fused.as_ref()?)
            } else {
                None
            },
        )?;
        if c.fused {
            // The level comes from the first vector alone: its σ is that vector's, not the fusion's.
            let level = first_vector_tilt_sigma(&c.model, &self.earth, axes, epoch.t, c.first)?;
            sigma[0] = level[0];
            sigma[1] = level[1];
        }
        if let Some(d) = &c.disturbance {
            let noise = SensorNoise {
                arw: d.arw,
                vrw: d.vrw,
            };
            sigma = scaled_by_fit(&sigma, &noise_floor(&self.earth, &noise, epoch.t), axes);
        }
        let mut estimate = estimate_from(&self.earth, epoch, &c_b0_to_i0, sigma);
        let b = &self.biases;
        let bias = crate::limit::bias_sigma(&self.earth, b.gyro, b.accel, &estimate.c_b_to_n);
        estimate.sigma = estimate.sigma.zip_map(&bias, f64::hypot);
        Some(estimate)
    }
}

/// How badly the data fit the three axes' model: the pooled mean of the normalised innovations
/// squared, Σ_i Σ_k e_ik² / S_ik over Σ_i n_i (a χ² per degree of freedom, 1 when the model is
/// right), never below 1: the model's own claim (the sensor's noise, the configured sway and R) is
/// kept where the data fit it better, since a χ² of few degrees of freedom cannot vouch for less.
pub fn fit_factor(axes: &[AxisSnapshot; 3]) -> f64 {
    let n: u64 = axes.iter().map(|a| a.updates).sum();
    let nis: f64 = axes.iter().map(|a| a.nis_sum).sum();
    if n == 0 {
        return 1.0;
    }
    (nis / n as f64).max(1.0)
}

/// The filter's formal 1σ per angle with the part the data misfit inflates scaled by
/// [`fit_factor`]: σ² = min(σ_f², floor²) + c · max(σ_f² − floor², 0). The share up to the white-noise
/// floor (eq. 25: what the sensor's own random walks leave, carried by the tilt states from the sensor
/// specification) is kept as it is; the rest of the formal variance comes from the measurement and
/// sway model (R, the sway band, the prior) and grows with the misfit.
pub fn scaled_by_fit(
    formal: &Vector3<f64>,
    floor: &Vector3<f64>,
    axes: &[AxisSnapshot; 3],
) -> Vector3<f64> {
    let c = fit_factor(axes);
    formal.zip_map(floor, |s, f| {
        let (s2, f2) = (s * s, f * f);
        (s2.min(f2) + c * (s2 - f2).max(0.0)).sqrt()
    })
}

/// The 1σ tilt of the first reconstructed vector o1 = X·w1 in b0 about the b0 right and forward axes
/// (rad): the three axes are independent, var(o1)_i = w1ᵀ P_i w1, and a change δo1 tilts the unit
/// vector u = o1/|o1| by u × δo1 / |o1|.
fn first_vector_tilt_sigma(
    model: &Model,
    earth: &Earth,
    axes: &[AxisSnapshot; 3],
    t: f64,
    first: FirstVector,
) -> Option<[f64; 2]> {
    let w1 = model.pairs(earth, t, first).w1;
    let o1 = Vector3::from_fn(|i, _| axes[i].dot_x(&w1));
    let var = Vector3::from_fn(|i, _| axes[i].quadratic_form(&w1));
    let u = o1.try_normalize(0.0)?;
    let m = skew(&u) / o1.norm();
    let cov = m * Matrix3::from_diagonal(&var) * m.transpose();
    Some([cov[(0, 0)].max(0.0).sqrt(), cov[(1, 1)].max(0.0).sqrt()])
}
