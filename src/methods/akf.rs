//! `akf`: the seed paper's method as we reconstruct it. Per axis the paper's apparent-velocity model
//! V^{b0} = B·[τ, τ², τ³], τ = t/T_n, identified by one of two laws:
//!
//! * `joint` (default; docs/akf.md): an extended Kalman filter of B jointly with an AR model of the
//!   coloured noise of the differenced measurement (its order selected from the data), Λ its
//!   recursively estimated innovation variance: our reading of the paper's reference (Panuska
//!   1980, parameter estimation with correlated noise);
//! * `innovation` (the earlier reading, §6.2): the `rls` filter with the running mean of the squared
//!   innovations Λ in place of a configured R.
//!
//! Neither needs noise statistics. The first reconstructed vector is taken at t2/2 as in `rls`
//! (`first = "half"`, the default: measured better than the paper's t1 → 0, eq. 18, on four of the
//! five Monte-Carlo scenarios, by 11–53 % in yaw RMS, docs/akf.md §6); `first = "initial"` is the
//! paper's. At t1 → 0 the vector extrapolates the truncated cubic, so the truncation (growing as T⁴)
//! costs more: measured on error-free `static` data with T_n = T and the `innovation` law, below
//! 0.1″ at 600 s, 23″ of yaw and 8″ of level at 3600 s, about 200″ at 14 400 s (docs/alignment.md
//! §13).

use super::{Context, IdentificationConfig};
use crate::identification::{FirstVector, Model, NoiseLaw};

/// The identification law of `akf`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AkfLaw {
    /// The joint extended Kalman filter of the model and the AR noise model (docs/akf.md).
    Joint,
    /// The running innovation variance in place of R (docs/alignment.md §6.2, eq. 20).
    Innovation,
}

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
    /// joint | innovation: the joint filter of the model and the coloured noise (docs/akf.md), or the running innovation variance in place of R (§6.2).
    pub law: AkfLaw,
    /// joint law: largest order of the AR model of the differenced measurement's noise, 0-16 (0: white); the order used is selected from the data (BIC) at every update.
    pub ar_order: usize,
    /// s, joint law: step of the differenced measurement (the AR model's sampling step; 0 = every epoch).
    pub interval_s: f64,
    /// (m/s)², innovation law: initial innovation variance Λ_0.
    pub lambda0: f64,
    /// half | initial | current: where the first reconstructed vector is taken (t2/2, t1 -> 0 as the paper, or dV/dt at t2).
    pub first: FirstVector,
    /// The base is moored (true, the default: it sways about a mean heading, it does not turn): the
    /// vertical gyro bias is read from the heading's trend and its share of the heading (k·ε_U·t;
    /// methods::moored_heading, docs/long-runs.md, "The methods that hold the site's axis") is
    /// removed. A trend inconsistent with the bias specification is not used. Nothing is removed
    /// with `first = "initial"` or `"current"`, whose share is not exact. Set false for a base that
    /// may turn slowly.
    pub moored: bool,
}

impl Default for AkfConfig {
    fn default() -> Self {
        AkfConfig {
            tn: 600.0,
            law: AkfLaw::Joint,
            // Up to eight resonances (a pair of poles each) for the sway lines an axis sees, the
            // order itself selected from the data (docs/akf.md §3): a sea state (up to three sinusoids
            // of angular and of linear sway per axis, mixed by the attitude) puts more than four
            // lines on an axis, and the lines the model leaves out both bias the cubic and make
            // Λ, hence σ, too large (§9: the bound 8 left the heading's
            // σ 2–3× too large over sea states).
            ar_order: 16,
            // 5-15 samples per period of a 5-15 s mooring sway, so the AR poles stay off the unit circle.
            interval_s: 1.0,
            lambda0: 1.0,
            // t2/2, as `rls`: better than the paper's t1 -> 0 on four of five scenarios (docs/akf.md §6).
            first: FirstVector::Half,
            moored: true,
        }
    }
}

impl AkfConfig {
    /// The first value out of range, as `method.<key> ...`, if any.
    pub fn invalid(&self) -> Option<String> {
        if !(self.lambda0 > 0.0 && self.lambda0.is_finite()) {
            return Some(format!(
                "method.lambda0 = {} must be positive",
                self.lambda0
            ));
        }
        if self.ar_order > crate::identification::MAX_AR_ORDER {
            return Some(format!(
                "method.ar_order = {} must be at most {}",
                self.ar_order,
                crate::identification::MAX_AR_ORDER
            ));
        }
        if !(self.interval_s >= 0.0 && self.interval_s.is_finite()) {
            return Some(format!(
                "method.interval_s = {} must be a finite number of seconds >= 0",
                self.interval_s
            ));
        }
        None
    }

    /// Model, law and reconstruction.
    pub fn identification(&self, _ctx: &Context) -> IdentificationConfig {
        let (law, interval_s) = match self.law {
            AkfLaw::Joint => (
                NoiseLaw::Coloured {
                    order: self.ar_order,
                },
                self.interval_s,
            ),
            AkfLaw::Innovation => (
                NoiseLaw::Adaptive {
                    lambda0: self.lambda0,
                    fading: 1.0,
                },
                0.0,
            ),
        };
        IdentificationConfig {
            name: "akf",
            model: Model::PolyVelocity { tn: self.tn },
            law,
            first: self.first,
            disturbance: None,
            interval_s,
            fused: false,
        }
    }
}
