//! `akf`: the seed paper's method as we reconstruct it (§6.2): the `rls` model, with the gain
//! computed from the recursively estimated innovation variance Λ in place of a configured R, so
//! that no noise statistics are needed; first reconstructed vector at the initial time (eq. 18).
//!
//! Valid up to about 600 s–30 min: it extrapolates the truncated cubic to t = 0, so the truncation
//! (growing as T⁴) costs more than in `rls`. Measured on error-free `static` data with T_n = T:
//! below 0.1″ at 600 s, 23″ of yaw and 8″ of level at 3600 s, about 200″ at 14 400 s
//! (docs/alignment.md §13).

use super::{Context, IdentificationConfig};
use crate::identification::{FirstVector, Model, NoiseLaw};

/// `[method]` of `akf`.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    serde::Serialize,
    serde::Deserialize,
    documented::DocumentedFields,
)]
#[serde(default, deny_unknown_fields)]
pub struct AkfConfig {
    /// s, normalising time T_n of the basis (the planned alignment length).
    pub tn: f64,
    /// (m/s)², initial innovation variance Λ_0 of the adaptive law.
    pub lambda0: f64,
    /// initial | half | current: where the first reconstructed vector is taken (t1 -> 0, t2/2, or dV/dt at t2).
    pub first: FirstVector,
}

impl Default for AkfConfig {
    fn default() -> Self {
        AkfConfig {
            tn: 600.0,
            lambda0: 1.0,
            first: FirstVector::Initial,
        }
    }
}

impl AkfConfig {
    /// Model, law and reconstruction.
    pub fn identification(&self, _ctx: &Context) -> IdentificationConfig {
        IdentificationConfig {
            name: "akf",
            model: Model::PolyVelocity { tn: self.tn },
            law: NoiseLaw::Adaptive {
                lambda0: self.lambda0,
                fading: 1.0,
            },
            first: self.first,
            disturbance: None,
            interval_s: 0.0,
            fused: false,
        }
    }
}
