//! Identification methods: per-axis parameter filters, then TRIAD on the reconstructed dual vector.
//! `rls`, `akf` and `pkf` (each in its own file, with its own configuration) are configurations of
//! this one solver.
//!
//! Their 1σ per angle is the root-sum-square of the filters' formal σ ([`reconstruct`]) and of what
//! the sensor's bias specification puts into any stationary alignment at the site
//! ([`crate::limit::bias_sigma`], docs/alignment.md eq. 24), so that it covers the actual error.

use super::{estimate_from, Estimate, SensorBiases, Solver};
use crate::earth::Earth;
use crate::identification::{
    fuse_axes, reconstruct, AxisSnapshot, Disturbance, FirstVector, Fused, Model, NoiseLaw,
};
use crate::mechanisation::Epoch;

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
        let (c, sigma) = reconstruct(
            &self.config.model,
            &self.earth,
            axes,
            epoch.t,
            self.config.first,
            if self.config.fused {
                Some(self.fused.as_ref()?)
            } else {
                None
            },
        )?;
        let mut estimate = estimate_from(&self.earth, epoch, &c, sigma);
        let b = &self.biases;
        let bias = crate::limit::bias_sigma(&self.earth, b.gyro, b.accel, &estimate.c_b_to_n);
        estimate.sigma = estimate.sigma.zip_map(&bias, f64::hypot);
        Some(estimate)
    }
}
