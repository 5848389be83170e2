//! `trad`: the traditional dual-vector alignment on raw apparent velocity (or position), t1 = t2/2
//! (eq. 11; PSINS `aligni0`).

use super::{
    estimate_from, noise_floor, with_bias_share, Context, Estimate, SensorBiases, SensorNoise,
    Solver,
};
use crate::earth::Earth;
use crate::identification::{AxisSnapshot, Domain};
use crate::mechanisation::Epoch;
use crate::triad::triad;
use nalgebra::Vector3;
use std::collections::VecDeque;

/// Relative spacing of the kept history: an epoch is kept when it is at least this fraction of its
/// time after the last kept one. The kept epochs around t2/2 are then 0.025 % of t2/2 apart (0.45 s
/// at 1 h), short against the sway periods, so interpolating between them changes the first vector
/// by far less than the method's σ/10 (measured:
/// `tests/long_run.rs`), and at most ln 2 / 2.5e-4 ≈ 2 800 epochs lie in [t2/2, t2] whatever the length.
const HISTORY_SPACING: f64 = 2.5e-4;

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
    /// The base is moored (true, the default: it sways about a mean heading, it does not turn): the
    /// vertical gyro bias is read from the heading's trend and its share of the heading (k·ε_U·t;
    /// methods::moored_heading, docs/long-runs.md, "The methods that hold the site's axis") is
    /// removed. A trend inconsistent with the bias specification is not used. Set false for a base
    /// that may turn slowly.
    pub moored: bool,
}

impl Default for TradConfig {
    fn default() -> Self {
        TradConfig {
            domain: Domain::Velocity,
            moored: true,
        }
    }
}

impl TradConfig {
    /// The solver at the context's site and sensor.
    pub fn solver(&self, ctx: &Context) -> Traditional {
        Traditional::new(ctx, self.domain)
    }
}

/// Traditional TRIAD on (V^{i0}(t1), V^{b0}(t1)), (V^{i0}(t2), V^{b0}(t2)) with t1 = t2/2, V^{b0}(t1)
/// interpolated linearly between the kept epochs around it. It keeps a decimated history of its
/// integrals: epochs spaced by
/// [`HISTORY_SPACING`] of their time, and only from the last one at or before t2/2 on, since t2/2 only
/// grows. Its memory is therefore bounded (≈ 2 800 epochs, 90 kB) however long it runs.
/// Its σ is the white-noise floor of the configured sensor and the bias specification's share at the
/// site, root-sum-square (it has no covariance of its own: under linear sway, which it does not
/// model, its error can lie far outside that σ; README, "Accuracy").
pub struct Traditional {
    earth: Earth,
    domain: Domain,
    start_s: f64,
    noise: SensorNoise,
    biases: SensorBiases,
    /// (t, V^{b0} or P^{b0}) at the kept epochs, from the last one at or before t2/2 on.
    history: VecDeque<(f64, Vector3<f64>)>,
    latest: Option<Epoch>,
}

impl Traditional {
    /// `domain` (at the site, sensor and start time of `ctx`) selects velocity (PSINS `attkv`) or position (`attk`) vectors.
    pub fn new(ctx: &Context, domain: Domain) -> Self {
        Traditional {
            earth: ctx.earth,
            domain,
            start_s: ctx.start_s,
            noise: ctx.noise,
            biases: ctx.biases,
            history: VecDeque::new(),
            latest: None,
        }
    }

    /// Epochs currently kept for the t1 lookup (bounded by about ln 2 / [`HISTORY_SPACING`]).
    pub fn kept_epochs(&self) -> usize {
        self.history.len()
    }

    fn observed(&self, epoch: &Epoch) -> Vector3<f64> {
        match self.domain {
            Domain::Velocity => epoch.v_b0,
            Domain::Position => epoch.p_b0,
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
        let v = self.observed(epoch);
        if self
            .history
            .back()
            .is_none_or(|&(t, _)| epoch.t - t >= HISTORY_SPACING * epoch.t)
        {
            self.history.push_back((epoch.t, v));
        }
        // t2/2 never decreases: epochs before the last one at or before it are never needed again.
        while self
            .history
            .get(1)
            .is_some_and(|&(t, _)| t <= epoch.t / 2.0)
        {
            self.history.pop_front();
        }
        self.latest = Some(*epoch);
    }

    fn solve(&self) -> Option<Estimate> {
        let estimate = self.solve_own()?;
        Some(with_bias_share(estimate, &self.earth, &self.biases))
    }

    fn solve_own(&self) -> Option<Estimate> {
        let epoch = self.latest?;
        if epoch.t < self.start_s {
            return None;
        }
        let (t2, o2) = (epoch.t, self.observed(&epoch));
        let t1 = t2 / 2.0;
        let &(ta, oa) = self.history.front().filter(|&&(t, _)| t <= t1)?;
        // Linear between the kept epochs around t2/2: the spacing is short against the sway periods.
        let (tb, ob) = self.history.get(1).copied().unwrap_or((t2, o2));
        let o1 = if tb > ta {
            oa + (ob - oa) * ((t1 - ta) / (tb - ta))
        } else {
            oa
        };
        let c = triad(&self.reference(t1), &self.reference(t2), &o1, &o2)?;
        Some(estimate_from(
            &self.earth,
            &epoch,
            &c,
            noise_floor(&self.earth, &self.noise, epoch.t),
        ))
    }
}
