//! `trad`: the traditional dual-vector alignment on raw apparent velocity (or position), t1 = t2/2
//! (eq. 11; PSINS `aligni0`).

use super::{estimate_from, noise_floor, Context, Estimate, SensorNoise, Solver};
use crate::earth::Earth;
use crate::identification::{AxisSnapshot, Domain};
use crate::mechanisation::Epoch;
use crate::triad::triad;
use nalgebra::Vector3;

/// `[method]` of `trad`.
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
pub struct TradConfig {
    /// velocity | position: TRIAD on the apparent velocities (PSINS attkv) or positions (attk).
    pub domain: Domain,
}

impl Default for TradConfig {
    fn default() -> Self {
        TradConfig {
            domain: Domain::Velocity,
        }
    }
}

impl TradConfig {
    /// The solver at the context's site and sensor.
    pub fn solver(&self, ctx: &Context) -> Traditional {
        Traditional::new(ctx.earth, self.domain, ctx.start_s, ctx.noise)
    }
}

/// Traditional TRIAD on (V^{i0}(t1), V^{b0}(t1)), (V^{i0}(t2), V^{b0}(t2)) with t1 the epoch nearest
/// below t2/2. It keeps the history of its integrals, so its memory grows with the alignment time.
/// Its σ is the white-noise floor of the configured sensor (it has no covariance of its own).
pub struct Traditional {
    earth: Earth,
    domain: Domain,
    start_s: f64,
    noise: SensorNoise,
    /// (t, V^{b0} or P^{b0}) at every epoch.
    history: Vec<(f64, Vector3<f64>)>,
    latest: Option<Epoch>,
}

impl Traditional {
    /// `domain` selects velocity (PSINS `attkv`) or position (`attk`) vectors.
    pub fn new(earth: Earth, domain: Domain, start_s: f64, noise: SensorNoise) -> Self {
        Traditional {
            earth,
            domain,
            start_s,
            noise,
            history: Vec::new(),
            latest: None,
        }
    }

    fn reference(&self, t: f64) -> Vector3<f64> {
        match self.domain {
            Domain::Velocity => self.earth.v_i0(t),
            Domain::Position => self.earth.p_i0(t),
        }
    }
}

impl Solver for Traditional {
    fn name(&self) -> &'static str {
        "trad"
    }

    fn observe(&mut self, epoch: &Epoch, _axes: Option<&[AxisSnapshot; 3]>) {
        let v = match self.domain {
            Domain::Velocity => epoch.v_b0,
            Domain::Position => epoch.p_b0,
        };
        self.history.push((epoch.t, v));
        self.latest = Some(*epoch);
    }

    fn solve(&self) -> Option<Estimate> {
        let epoch = self.latest?;
        if epoch.t < self.start_s {
            return None;
        }
        let k1 = self
            .history
            .partition_point(|&(t, _)| t <= epoch.t / 2.0)
            .checked_sub(1)?;
        let (t1, o1) = self.history[k1];
        let (t2, o2) = *self.history.last()?;
        let c = triad(&self.reference(t1), &self.reference(t2), &o1, &o2)?;
        Some(estimate_from(
            &self.earth,
            &epoch,
            &c,
            noise_floor(&self.earth, &self.noise, epoch.t),
        ))
    }
}
