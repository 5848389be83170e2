//! Identification methods: per-axis parameter filters, then TRIAD on the reconstructed dual vector.
//! `rls`, `akf` and `pkf` are configurations of this one solver.

use super::MethodOptions;
use super::{estimate_from, Estimate, Solver};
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

impl IdentificationConfig {
    /// `rls`: the RLS predecessor (§6.1): power basis [τ, τ², τ³] in velocity, fixed R, t1 = t2/2.
    pub fn rls(tn: f64) -> Self {
        IdentificationConfig {
            name: "rls",
            model: Model::PolyVelocity { tn },
            law: NoiseLaw::Fixed { r: 1.0 },
            first: FirstVector::Half,
            disturbance: None,
            interval_s: 0.0,
            fused: false,
        }
    }

    /// `akf`: the seed paper's method as reconstructed (§6.2): the same model, gain with the recursive
    /// innovation variance Λ in place of R, first vector at the initial time (or t2/2).
    pub fn akf(tn: f64, lambda0: f64, first: FirstVector) -> Self {
        IdentificationConfig {
            name: "akf",
            model: Model::PolyVelocity { tn },
            law: NoiseLaw::Adaptive {
                lambda0,
                fading: 1.0,
            },
            first,
            disturbance: None,
            interval_s: 0.0,
            fused: false,
        }
    }

    /// `pkf` (our variant): a Kalman filter on apparent POSITION with the exact trigonometric basis and
    /// the sway offset terms (eq. 16), the tilt random walk of C_b^{b0} as disturbance states (from the
    /// gyro ARW and accelerometer VRW), the linear sway as a band-pass disturbance (`pkf_sway`), a fixed
    /// white variance `pkf_r` (m²) for what neither models,
    /// measurement updates every `pkf_interval_s`, the heading from the rotation-constrained fusion of the
    /// three axes, and the level from the modelled specific force at the current time.
    pub fn pkf(opts: &MethodOptions, g: f64) -> Self {
        IdentificationConfig {
            name: "pkf",
            model: Model::TrigPosition { tn: opts.tn },
            law: NoiseLaw::Fixed { r: opts.pkf_r },
            first: FirstVector::Current,
            disturbance: Some(Disturbance {
                arw: opts.noise.arw,
                vrw: opts.noise.vrw,
                g,
                sway: opts.pkf_sway,
            }),
            interval_s: opts.pkf_interval_s,
            fused: true,
        }
    }
}

/// Stage 3 of an identification method: keeps the latest epoch and axis snapshots.
pub struct Identified {
    config: IdentificationConfig,
    earth: Earth,
    start_s: f64,
    /// The latest epoch (its C_b^{b0} gives the current attitude).
    epoch: Option<Epoch>,
    /// The latest snapshots of the three axes (updated every measurement interval).
    axes: Option<[AxisSnapshot; 3]>,
    /// Their fusion, when the method fuses (recomputed with the snapshots, not per epoch).
    fused: Option<Fused>,
}

impl Identified {
    /// The solver for `config` at `earth`, producing estimates from `start_s` on.
    pub fn new(config: IdentificationConfig, earth: Earth, start_s: f64) -> Self {
        Identified {
            config,
            earth,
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
        Some(estimate_from(&self.earth, epoch, &c, sigma))
    }
}
