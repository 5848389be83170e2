//! One alignment over a stream of IMU records, record by record: the input policy, the method's
//! stages, the plausibility monitor and the lifecycle, with the restarts the policy asks for.
//!
//! This is the sequential heart of `sins-align align` and what the Python package
//! (`sins_align.align`) runs, so that a file aligned offline and the same samples aligned from
//! Python give the same numbers bit for bit. `alignd` runs the same policy, stages and
//! lifecycle on a stream, split over its pipeline (`service/src/pipeline.rs`), and answers alike.
//!
//! ```
//! use sins_align::config::AlignmentConfig;
//! use sins_align::io::recording::ImuRecord;
//! use sins_align::session::Session;
//! use sins_align::SampleKind;
//!
//! let mut session = Session::new(&AlignmentConfig::at(34.0, 0.0)).unwrap();
//! for k in 1..=2000u64 {
//!     // A level IMU at rest, 200 Hz (no Earth rate: a fault the plausibility monitor may name).
//!     let record = ImuRecord {
//!         seq: k - 1,
//!         t_ns: k * 5_000_000,
//!         dt_ns: 5_000_000,
//!         kind: SampleKind::Rate,
//!         gyro: [0.0; 3],
//!         accel: [0.0, 0.0, 9.79],
//!     };
//!     if let Some(answer) = session.record(&record).unwrap() {
//!         assert_eq!(answer.t, record.t_ns as f64 / 1e9);
//!     }
//! }
//! assert_eq!(session.counters().accepted, 2000);
//! assert_eq!(session.method_name(), "pkf");
//! ```

use crate::config::{AlignmentConfig, ConfigError};
use crate::imu::SampleError;
use crate::input::{Counters, InputPolicy, RestartCause, Verdict};
use crate::io::recording::ImuRecord;
use crate::lifecycle::{AlignState, Lifecycle};
use crate::methods::{Aligner, Estimate, Stages};
use crate::plausibility::Finding;

/// Why a session cannot go on.
#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    /// The configuration does not build a method (checked again at every restart).
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The first sample of a restarted alignment was refused by the mechanisation (a library
    /// contract the input policy did not anticipate).
    #[error("record {seq} at t = {t} s")]
    Sample {
        /// The record's `seq`.
        seq: u64,
        /// Its sensor time, s.
        t: f64,
        /// Why the mechanisation refused it.
        #[source]
        source: SampleError,
    },
}

/// The answer to one accepted record.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Answer {
    /// Sensor time of the record, s (`t_ns / 1e9`, as the wire and the CSV reader give it).
    pub t: f64,
    /// The attitude after this record, `None` before the start time of the current alignment
    /// or on the record a mechanisation fault restarted at.
    pub estimate: Option<Estimate>,
    /// The state of this answer (`fault` on the record after a faulty gap, and from a
    /// plausibility finding on).
    pub state: AlignState,
    /// The alignment restarted at this record (before it, or, after a mechanisation fault, on
    /// it): what came before belongs to the previous alignment.
    pub restarted: bool,
}

/// One alignment over a stream of records, restarted as the input policy says.
pub struct Session {
    config: AlignmentConfig,
    aligner: Stages,
    policy: InputPolicy,
    lifecycle: Lifecycle,
    /// The latest estimate of the current alignment and its state.
    last: Option<(Estimate, AlignState)>,
    /// What the plausibility monitor found in the current alignment.
    finding: Option<Finding>,
}

impl Session {
    /// A new alignment with `config` (its site and method included), checked.
    pub fn new(config: &AlignmentConfig) -> Result<Session, SessionError> {
        Ok(Session {
            config: config.clone(),
            aligner: config.build()?,
            policy: InputPolicy::new(&config.input),
            lifecycle: Lifecycle::new(config.aligned_rule()?),
            last: None,
            finding: None,
        })
    }

    /// Takes one record: `None` when the input policy rejected it (it is counted), else its
    /// answer. A restart the policy asks for happens before the record, which then starts the
    /// new alignment; a record the mechanisation refuses is answered without an estimate and
    /// the new alignment starts at the next one (as `alignd` does).
    pub fn record(&mut self, record: &ImuRecord) -> Result<Option<Answer>, SessionError> {
        let Verdict::Accept { sample, restart } = self.policy.check(record) else {
            return Ok(None);
        };
        let mut restart = restart;
        if restart.is_none() {
            if let Err(e) = self.aligner.push(&sample) {
                restart = Some(RestartCause::Mechanisation(e));
            }
        }
        let restarted = restart.is_some();
        let estimate = match restart {
            Some(cause @ RestartCause::Mechanisation(_)) => {
                self.restart(cause)?;
                None
            }
            Some(cause) => {
                self.restart(cause)?;
                self.aligner
                    .push(&sample)
                    .map_err(|source| SessionError::Sample {
                        seq: record.seq,
                        t: sample.t,
                        source,
                    })?;
                self.aligner.estimate()
            }
            None => self.aligner.estimate(),
        };
        if let (None, Some(f)) = (self.finding, self.aligner.finding()) {
            self.finding = Some(*f);
            self.lifecycle.implausible();
        }
        let state = self.lifecycle.answer(estimate.as_ref());
        if let Some(e) = estimate {
            self.last = Some((e, state));
        }
        Ok(Some(Answer {
            t: sample.t,
            estimate,
            state,
            restarted,
        }))
    }

    fn restart(&mut self, cause: RestartCause) -> Result<(), SessionError> {
        self.aligner = self.config.build()?;
        self.lifecycle.restart(cause);
        self.finding = None;
        // What the session reports at the end is the alignment in force then.
        self.last = None;
        Ok(())
    }

    /// After the last record: closes the bursts of rejections, so that [`Session::counters`]
    /// counts every record.
    pub fn end_bursts(&mut self) {
        self.policy.end_bursts();
    }

    /// The input policy's counters: records received, accepted, rejected by reason, gaps.
    pub fn counters(&self) -> Counters {
        self.policy.counters()
    }

    /// The latest estimate of the current alignment and the state it was answered with
    /// (`None` before its start time).
    pub fn last(&self) -> Option<(Estimate, AlignState)> {
        self.last
    }

    /// What the plausibility monitor found in the current alignment (every answer from then
    /// on is `fault`).
    pub fn finding(&self) -> Option<&Finding> {
        self.finding.as_ref()
    }

    /// Restarts of the alignment so far.
    pub fn restarts(&self) -> u32 {
        self.lifecycle.restarts()
    }

    /// The method's name (`trad`, `rls`, `akf`, `oba`, `pkf`).
    pub fn method_name(&self) -> &'static str {
        self.aligner.name()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::to_ns;
    use crate::sim::{Scenario, Simulator};

    /// 20 s of the `static` scenario with a 1 s hole after 8 s: one restart, answered once with
    /// `fault` and no estimate, then a new alignment that starts over.
    #[test]
    fn a_long_gap_restarts_the_alignment_with_one_fault_answer() {
        let mut scenario = Scenario::by_name("static").unwrap();
        scenario.duration_s = 20.0;
        let config = AlignmentConfig::at(scenario.latitude_deg, scenario.height_m);
        let mut session = Session::new(&config).unwrap();
        let mut answers = Vec::new();
        for (k, s) in Simulator::new(&scenario, 1).unwrap().enumerate() {
            if (1600..1800).contains(&k) {
                continue;
            }
            let record = ImuRecord {
                seq: k as u64,
                t_ns: to_ns(s.t).unwrap(),
                dt_ns: to_ns(s.dt).unwrap(),
                kind: s.kind,
                gyro: s.gyro.into(),
                accel: s.accel.into(),
            };
            answers.push(session.record(&record).unwrap().unwrap());
        }
        let restarted: Vec<&Answer> = answers.iter().filter(|a| a.restarted).collect();
        assert_eq!(restarted.len(), 1);
        let at = restarted[0];
        assert_eq!((at.state, at.estimate), (AlignState::Fault, None));
        assert!((at.t - 9.005).abs() < 1e-9, "{}", at.t);
        assert_eq!(session.restarts(), 1);
        assert_eq!(session.counters().gaps, 1);
        // Before the restart the first alignment had estimates; after it, none for 5 s.
        let before = answers.iter().take_while(|a| !a.restarted);
        assert!(before.clone().any(|a| a.estimate.is_some()));
        let after: Vec<&Answer> = answers
            .iter()
            .skip_while(|a| !a.restarted)
            .skip(1)
            .collect();
        let first = after.iter().position(|a| a.estimate.is_some()).unwrap();
        assert!(after[..first]
            .iter()
            .all(|a| a.state == AlignState::Initialising));
        assert!(
            (after[first].t - at.t - 5.0).abs() < 0.01,
            "{}",
            after[first].t
        );
        let (last, state) = session.last().unwrap();
        assert_eq!((last.sample_t, state), (20.0, AlignState::Coarse));
        assert!(session.finding().is_none());
    }
}
