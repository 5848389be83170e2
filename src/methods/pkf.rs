//! `pkf` (our variant, the default): a Kalman filter per b0 axis on the apparent POSITION with the
//! exact trigonometric basis and the sway offset terms (eq. 16), the tilt random walk of C_b^{b0}
//! as disturbance states (from the sensor's angle and velocity random walk), the linear sway as a
//! band-pass disturbance, a white variance for what neither models, measurement updates every
//! `interval_s`; the heading from the rotation-constrained fusion of the three axes, the level
//! from the modelled specific force at the current time.

use super::{Context, IdentificationConfig};
use crate::identification::{Disturbance, FirstVector, Model, NoiseLaw, SwayBand};

/// `[method]` of `pkf`.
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
pub struct PkfConfig {
    /// s, normalising time T_n of the basis (conditioning only: the trigonometric basis is exact).
    pub tn: f64,
    /// m², white measurement variance of P^b0 (unmodelled sway displacement).
    pub r: f64,
    /// s, measurement-update interval of the axis filters (0 = every epoch).
    pub interval_s: f64,
    /// The mooring's linear sway as a band-pass disturbance per axis; remove the table to leave it unmodelled.
    pub sway: Option<SwayBand>,
}

impl Default for PkfConfig {
    fn default() -> Self {
        PkfConfig {
            tn: 600.0,
            r: 0.01,
            interval_s: 1.0,
            // Centre of the typical 5–15 s mooring band, damped broadly (ζ = 0.7) so the band is
            // not a guess at one period; 0.1 m displacement. Sensitivity: README, "Accuracy".
            sway: Some(SwayBand {
                period_s: 8.0,
                damping: 0.7,
                displacement_m: 0.1,
            }),
        }
    }
}

impl PkfConfig {
    /// Model, law, disturbance states and reconstruction.
    pub fn identification(&self, ctx: &Context) -> IdentificationConfig {
        IdentificationConfig {
            name: "pkf",
            model: Model::TrigPosition { tn: self.tn },
            law: NoiseLaw::Fixed { r: self.r },
            first: FirstVector::Current,
            disturbance: Some(Disturbance {
                arw: ctx.noise.arw,
                vrw: ctx.noise.vrw,
                g: ctx.earth.g,
                sway: self.sway,
            }),
            interval_s: self.interval_s,
            fused: true,
        }
    }

    /// The values the filter cannot take.
    pub(super) fn invalid(&self) -> Option<String> {
        if !(self.r > 0.0 && self.r.is_finite()) {
            return Some(format!("method.r = {} must be positive (m²)", self.r));
        }
        if !(self.interval_s >= 0.0 && self.interval_s <= 60.0) {
            return Some(format!(
                "method.interval_s = {} must be in [0, 60] s",
                self.interval_s
            ));
        }
        match self.sway {
            Some(b)
                if !(b.period_s > 0.0
                    && b.period_s <= 600.0
                    && b.damping > 0.0
                    && b.damping < 1.0
                    && b.displacement_m > 0.0
                    && b.displacement_m <= 100.0) =>
            {
                Some(format!(
                    "method.sway: need 0 < period_s <= 600 s, 0 < damping < 1, 0 < displacement_m <= 100 m; got {b:?}"
                ))
            }
            _ => None,
        }
    }
}
