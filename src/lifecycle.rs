//! The alignment's state over its life, shared by the offline tool and the daemon so both label rows alike.

use crate::earth::Earth;
use crate::input::RestartCause;
use crate::limit::sigma_limit;
use crate::methods::{Context, Estimate, MethodConfig, SensorBiases, SensorNoise};

/// Alignment state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AlignState {
    /// No estimate yet (before the start time).
    Initialising,
    /// An estimate exists and is converging.
    Coarse,
    /// Declared aligned by the [`AlignedPolicy`] (σ within a factor of what the site allows, or time).
    Aligned,
    /// The input stopped making sense (e.g. too large a gap); the alignment restarts.
    Fault,
}

impl AlignState {
    /// Lower-case name.
    pub fn as_str(&self) -> &'static str {
        match self {
            AlignState::Initialising => "initialising",
            AlignState::Coarse => "coarse",
            AlignState::Aligned => "aligned",
            AlignState::Fault => "fault",
        }
    }
}

/// When an alignment counts as done (`[aligned]`). The state is `aligned` from the first answer at
/// which any enabled rule holds, and stays so until a restart:
/// - **σ rule** (`sigma_factor`): every angle's 1σ is within `sigma_factor` × the 1σ the site allows
///   at that time ([`crate::limit::sigma_limit`]: the bias specification's share at the site's
///   latitude and the white-noise floor of the configured sensor). It applies to the methods whose σ
///   covers their error (`rls`, `akf`, `pkf`: filter σ scaled by the data fit, plus the bias share);
///   `trad` and `oba` claim only the noise floor, a lower bound, so only the other rules align them;
/// - **time rule** (`after_s`): the alignment has run `after_s` seconds, whatever the σ;
/// - **yaw rule** (`yaw_sigma_deg`, off by default): the yaw 1σ is below an absolute threshold.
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
pub struct AlignedPolicy {
    /// s of alignment after which the state is `aligned` whatever the sigma (the longest wait).
    pub after_s: f64,
    /// aligned once every angle's 1-sigma is within this factor of the 1-sigma the site allows at that time (bias specification at the latitude, sensor noise floor); 0 disables; rls, akf, pkf only.
    pub sigma_factor: f64,
    /// deg: or once the yaw 1-sigma is below this (0 disables).
    pub yaw_sigma_deg: f64,
}

/// The default σ factor: aligned when the answer's claimed 1σ is within 20 % of what any stationary
/// alignment could claim at that site and time, the same 1.2× that `compare` reports the time to.
pub const DEFAULT_SIGMA_FACTOR: f64 = 1.2;

impl Default for AlignedPolicy {
    fn default() -> Self {
        AlignedPolicy {
            after_s: 600.0,
            sigma_factor: DEFAULT_SIGMA_FACTOR,
            yaw_sigma_deg: 0.0,
        }
    }
}

impl AlignedPolicy {
    /// The policy at the site and sensor of `ctx` for `method`. The σ rule applies only to the
    /// method whose σ is shown to cover its error from the first answers on (`pkf`: docs/sigma.md,
    /// tests/sigma.rs); `rls` and `akf` under-state their error early (at 60 s on `static` 12–36 %
    /// of the runs lie outside 3σ, under linear sway far more) and `trad` and `oba` claim only the
    /// noise floor, so they align by time alone: a σ that is too small must not declare `aligned`.
    pub fn at(&self, ctx: &Context, method: &MethodConfig) -> AlignedRule {
        let sigma_covers_error = match method {
            MethodConfig::Pkf(_) => true,
            MethodConfig::Rls(_)
            | MethodConfig::Akf(_)
            | MethodConfig::Trad(_)
            | MethodConfig::Oba(_) => false,
        };
        AlignedRule {
            policy: *self,
            site: sigma_covers_error.then_some((ctx.earth, ctx.noise, ctx.biases)),
        }
    }
}

/// An [`AlignedPolicy`] resolved at a site for a sensor: what the σ rule compares the σ with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AlignedRule {
    policy: AlignedPolicy,
    /// Site, sensor noise and bias specification, when the σ rule applies.
    site: Option<(Earth, SensorNoise, SensorBiases)>,
}

impl AlignedRule {
    /// Whether `estimate` satisfies a rule (before stickiness).
    pub fn holds(&self, e: &Estimate) -> bool {
        let p = &self.policy;
        if e.t >= p.after_s {
            return true;
        }
        if p.yaw_sigma_deg > 0.0 && e.sigma[2].to_degrees() < p.yaw_sigma_deg {
            return true;
        }
        match self.site {
            Some((earth, noise, biases)) if p.sigma_factor > 0.0 => {
                let allowed = sigma_limit(&earth, &noise, &biases, &e.c_b_to_n, e.t);
                (0..3).all(|i| e.sigma[i] <= p.sigma_factor * allowed[i])
            }
            _ => false,
        }
    }

    /// The state for the current estimate; `aligned` is sticky once reached (`was_aligned`).
    pub fn state(&self, estimate: Option<&Estimate>, was_aligned: bool) -> AlignState {
        match estimate {
            None => AlignState::Initialising,
            Some(_) if was_aligned => AlignState::Aligned,
            Some(e) if self.holds(e) => AlignState::Aligned,
            Some(_) => AlignState::Coarse,
        }
    }
}

/// The state of every answer over the life of an alignment, restarts included: the offline tool
/// labels its rows with it and the daemon its answers, so both say the same thing of the same
/// sample. `initialising` before the first estimate, then `coarse` until the [`AlignedPolicy`]
/// (resolved at the site, [`AlignedRule`]) says `aligned` (sticky until a restart); the one answer after a restart caused by a fault
/// (a long gap) is `fault`, and so is every answer while the data are implausible (see
/// [`Lifecycle::implausible`]).
#[derive(Debug, Clone)]
pub struct Lifecycle {
    rule: AlignedRule,
    aligned: bool,
    fault_pending: bool,
    implausible: bool,
    restarts: u32,
    state: AlignState,
}

impl Lifecycle {
    /// Nothing answered yet; `aligned` as `rule` says (from [`AlignedPolicy::at`]).
    pub fn new(rule: AlignedRule) -> Lifecycle {
        Lifecycle {
            rule,
            aligned: false,
            fault_pending: false,
            implausible: false,
            restarts: 0,
            state: AlignState::Initialising,
        }
    }

    /// The alignment restarts: counts it, forgets `aligned` and the implausibility, and after a
    /// fault cause answers the next sample with `fault`.
    pub fn restart(&mut self, cause: RestartCause) {
        self.restarts = self.restarts.saturating_add(1);
        self.aligned = false;
        self.implausible = false;
        self.fault_pending = cause.is_fault();
        self.state = if self.fault_pending {
            AlignState::Fault
        } else {
            AlignState::Initialising
        };
    }

    /// The data stopped making physical sense (`sins_align::plausibility`): every answer is
    /// `fault` until the next restart.
    pub fn implausible(&mut self) {
        self.implausible = true;
    }

    /// The state of the answer with `estimate` (`None` before the first one).
    pub fn answer(&mut self, estimate: Option<&Estimate>) -> AlignState {
        let state = if self.fault_pending {
            self.fault_pending = false;
            AlignState::Fault
        } else if estimate.is_some() && self.implausible {
            AlignState::Fault
        } else {
            let state = self.rule.state(estimate, self.aligned);
            self.aligned = state == AlignState::Aligned;
            state
        };
        self.state = state;
        state
    }

    /// The state of the latest answer (or `fault`/`initialising` right after a restart).
    pub fn state(&self) -> AlignState {
        self.state
    }

    /// Restarts so far.
    pub fn restarts(&self) -> u32 {
        self.restarts
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::attitude::euler_to_dcm;
    use crate::earth::DEG;
    use crate::AlignmentConfig;
    use nalgebra::{Matrix3, Vector3};

    /// An estimate at `t` whose σ is `factor` × what the site of `config` allows.
    fn estimate(config: &AlignmentConfig, t: f64, factor: f64) -> Estimate {
        let ctx = config.context().unwrap();
        let c = euler_to_dcm(&(Vector3::new(3.0, -5.0, 120.0) * DEG));
        let allowed = sigma_limit(&ctx.earth, &ctx.noise, &ctx.biases, &c, t);
        Estimate {
            t,
            sample_t: t,
            c_b_to_n: c,
            c_b_to_n0: Matrix3::identity(),
            sigma: allowed * factor,
        }
    }

    fn state(config: &AlignmentConfig, e: &Estimate) -> AlignState {
        config.aligned_rule().unwrap().state(Some(e), false)
    }

    #[test]
    fn aligned_once_the_sigma_is_within_the_factor_of_what_the_site_allows() {
        let config = AlignmentConfig::at(34.0, 0.0);
        let f = DEFAULT_SIGMA_FACTOR;
        assert_eq!(
            state(&config, &estimate(&config, 90.0, f * 0.99)),
            AlignState::Aligned
        );
        assert_eq!(
            state(&config, &estimate(&config, 90.0, f * 1.01)),
            AlignState::Coarse
        );
        // One angle above the factor keeps the alignment coarse.
        let mut e = estimate(&config, 90.0, 1.0);
        e.sigma[0] *= f * 1.01;
        assert_eq!(state(&config, &e), AlignState::Coarse);
        // The time rule aligns whatever the σ; 0 disables the σ rule.
        assert_eq!(
            state(&config, &estimate(&config, 600.0, 50.0)),
            AlignState::Aligned
        );
        let mut off = config.clone();
        off.aligned.sigma_factor = 0.0;
        assert_eq!(state(&off, &estimate(&off, 90.0, 1.0)), AlignState::Coarse);
    }

    /// The threshold follows the site: the σ a 60° site allows is out of reach at the equator, and a
    /// σ that aligns at the equator is far below what 60° can ever reach.
    #[test]
    fn the_threshold_follows_the_latitude() {
        let (equator, north) = (
            AlignmentConfig::at(0.0, 0.0),
            AlignmentConfig::at(60.0, 0.0),
        );
        let at_north = estimate(&north, 200.0, 1.0);
        assert_eq!(state(&north, &at_north), AlignState::Aligned);
        assert_eq!(state(&equator, &at_north), AlignState::Coarse);
        // Even after an hour the bias share keeps 60° N above the equator's allowance.
        let late = estimate(&north, 3600.0, 1.0);
        let ctx = equator.context().unwrap();
        let eq = sigma_limit(&ctx.earth, &ctx.noise, &ctx.biases, &late.c_b_to_n, 3600.0);
        assert!(
            late.sigma[2] > 1.5 * eq[2],
            "{} vs {}",
            late.sigma[2],
            eq[2]
        );
    }

    /// Only `pkf`'s σ is shown to cover its error early: the σ rule does not apply to the others.
    #[test]
    fn the_sigma_rule_is_only_for_methods_whose_sigma_covers_the_error() {
        for (name, want) in [
            ("trad", AlignState::Coarse),
            ("oba", AlignState::Coarse),
            ("rls", AlignState::Coarse),
            ("akf", AlignState::Coarse),
            ("pkf", AlignState::Aligned),
        ] {
            let mut config = AlignmentConfig::at(34.0, 0.0);
            config.method = crate::MethodConfig::by_name(name).unwrap();
            assert_eq!(
                state(&config, &estimate(&config, 90.0, 1.0)),
                want,
                "{name}"
            );
        }
    }

    #[test]
    fn aligned_is_sticky_until_a_restart() {
        let config = AlignmentConfig::at(34.0, 0.0);
        let mut life = Lifecycle::new(config.aligned_rule().unwrap());
        assert_eq!(life.answer(None), AlignState::Initialising);
        assert_eq!(
            life.answer(Some(&estimate(&config, 50.0, 3.0))),
            AlignState::Coarse
        );
        assert_eq!(
            life.answer(Some(&estimate(&config, 80.0, 1.0))),
            AlignState::Aligned
        );
        assert_eq!(
            life.answer(Some(&estimate(&config, 81.0, 3.0))),
            AlignState::Aligned
        );
        life.restart(RestartCause::Requested);
        assert_eq!(
            life.answer(Some(&estimate(&config, 6.0, 3.0))),
            AlignState::Coarse
        );
    }
}
