//! The alignment's state over its life, shared by the offline tool and the daemon so both label rows alike.

use crate::input::RestartCause;
use crate::methods::Estimate;

/// Alignment state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AlignState {
    /// No estimate yet (before the start time).
    Initialising,
    /// An estimate exists and is converging.
    Coarse,
    /// Declared aligned: after the configured time or once the yaw 1σ is below the threshold.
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

/// When an alignment counts as done.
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
    /// s of alignment after which the state is `aligned`.
    pub after_s: f64,
    /// deg: or once the yaw 1-sigma is below this (0 disables).
    pub yaw_sigma_deg: f64,
}

impl Default for AlignedPolicy {
    fn default() -> Self {
        AlignedPolicy {
            after_s: 300.0,
            yaw_sigma_deg: 0.0,
        }
    }
}

impl AlignedPolicy {
    /// The state for the current estimate; `aligned` is sticky once reached (`was_aligned`).
    pub fn state(&self, estimate: Option<&Estimate>, was_aligned: bool) -> AlignState {
        match estimate {
            None => AlignState::Initialising,
            Some(_) if was_aligned => AlignState::Aligned,
            Some(e) if e.t >= self.after_s => AlignState::Aligned,
            Some(e) if self.yaw_sigma_deg > 0.0 && e.sigma[2].to_degrees() < self.yaw_sigma_deg => {
                AlignState::Aligned
            }
            Some(_) => AlignState::Coarse,
        }
    }
}

/// The state of every answer over the life of an alignment, restarts included: the offline tool
/// labels its rows with it and the daemon its answers, so both say the same thing of the same
/// sample. `initialising` before the first estimate, then `coarse` until the [`AlignedPolicy`]
/// says `aligned` (sticky until a restart); the one answer after a restart caused by a fault
/// (a long gap) is `fault`, and so is every answer while the data are implausible (see
/// [`Lifecycle::implausible`]).
#[derive(Debug, Clone)]
pub struct Lifecycle {
    policy: AlignedPolicy,
    aligned: bool,
    fault_pending: bool,
    implausible: bool,
    restarts: u32,
    state: AlignState,
}

impl Lifecycle {
    /// Nothing answered yet.
    pub fn new(policy: AlignedPolicy) -> Lifecycle {
        Lifecycle {
            policy,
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
            let state = self.policy.state(estimate, self.aligned);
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
