//! The alignment's state over its life, shared by the offline tool and the daemon so both label rows alike.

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
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AlignedPolicy {
    /// Declare `aligned` after this alignment time, s.
    pub after_s: f64,
    /// Or once the yaw 1σ falls below this, deg (0 disables).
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
