//! `rls`: the seed paper's predecessor (§6.1): per-axis recursive least squares on
//! V^{b0} = B·[τ, τ², τ³], τ = t/T_n, with a fixed unit measurement variance, then TRIAD on the
//! reconstructed dual vector.
//!
//! Valid up to about 1 h: the cubic in t truncates V^{i0} (§5.1), an error that grows as T⁴. Measured
//! on error-free `static` data with T_n = T: below 0.1″ at 600 s, 1.4″ (level) and 0.2″ (yaw) at
//! 3600 s, 80″ (level) and 18″ (yaw) at 14 400 s (docs/alignment.md §13).

use super::{Context, IdentificationConfig};
use crate::identification::{FirstVector, Model, NoiseLaw};

/// `[method]` of `rls`.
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
pub struct RlsConfig {
    /// s, normalising time T_n of the basis (the planned alignment length; the cubic holds up to about T_n).
    pub tn: f64,
    /// half | initial | current: where the first reconstructed vector is taken (t2/2, t1 -> 0, or dV/dt at t2).
    pub first: FirstVector,
    /// The base is moored (true, the default: it sways about a mean heading, it does not turn): the
    /// vertical gyro bias is read from the heading's trend and its share of the heading (k·ε_U·t;
    /// methods::moored_heading, docs/long-runs.md, "The methods that hold the site's axis") is
    /// removed. A trend inconsistent with the bias specification is not used. Nothing is removed
    /// with `first = "initial"` or `"current"`, whose share is not exact. Set false for a base that
    /// may turn slowly.
    pub moored: bool,
}

impl Default for RlsConfig {
    fn default() -> Self {
        RlsConfig {
            tn: 600.0,
            first: FirstVector::Half,
            moored: true,
        }
    }
}

impl RlsConfig {
    /// Model, law and reconstruction.
    pub fn identification(&self, _ctx: &Context) -> IdentificationConfig {
        IdentificationConfig {
            name: "rls",
            model: Model::PolyVelocity { tn: self.tn },
            law: NoiseLaw::Fixed { r: 1.0 },
            first: self.first,
            disturbance: None,
            interval_s: 0.0,
            fused: false,
        }
    }
}
