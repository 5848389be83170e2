//! Fault injection for `sensor-replay play --inject SPEC`: corrupts, reorders in time or drops
//! chosen samples before they are sent, so that `alignd`'s validation and gap policy can be
//! exercised from outside.
//!
//! `SPEC` is a comma-separated list (the option may also be repeated); `K` is the 0-based index
//! of a sample in the source (CSV row, recording record, simulator step):
//!
//! | fault | what is sent | what `alignd` counts |
//! |---|---|---|
//! | `nan@K` | `gyro[0]` = NaN | `rejected_non_finite` |
//! | `inf@K` | `accel[2]` = +inf | `rejected_non_finite` |
//! | `spike@K` | `gyro[0]` = 1000 °/s (× dt for increments) | `rejected_out_of_range` |
//! | `backwards@K` | `t_ns` two intervals earlier (before sample K−1), K ≥ 1 | `rejected_time_backwards` |
//! | `repeat@K` | `t_ns` of sample K−1, K ≥ 1 | `rejected_time_backwards` |
//! | `future@K` | `t_ns` one hour ahead (a corrupted clock) | a gap (restart), then `rejected_time_backwards` until alignd follows the stream again |
//! | `interval@K` | `dt_ns` doubled | `rejected_bad_interval` |
//! | `layout@K` | `layout_version` 99 | `rejected_bad_layout` |
//! | `gap@K:N` | samples K..K+N not sent (`seq` and time jump) | `gaps` +1, `missing_samples` +N |
//! | `timegap@K:N` | samples K..K+N not sent, later `seq` renumbered (only time jumps) | `gaps` +1, `missing_samples` +N, `restarts` +1 (a hole `seq` does not explain) |
//!
//! A gap is bridged only when explained, at most `[input] max_gap_s` (0.1 s) long and quiet; otherwise it restarts the alignment.

use std::str::FromStr;

use anyhow::{bail, Context};

use crate::source::WireImu;

/// `layout_version` sent by `layout@K`: no alignd reads it.
pub const BAD_LAYOUT_VERSION: u32 = 99;
/// How far `future@K` moves a timestamp ahead: one hour, ns.
pub const FUTURE_NS: u64 = 3_600_000_000_000;
/// Gyro value of `spike@K`, deg/s: beyond any sensor range alignd accepts by default (400 °/s).
pub const SPIKE_DPS: f64 = 1000.0;

/// One injected fault.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fault {
    /// `nan@K`.
    Nan(usize),
    /// `inf@K`.
    Inf(usize),
    /// `spike@K`.
    Spike(usize),
    /// `backwards@K`.
    Backwards(usize),
    /// `repeat@K`.
    Repeat(usize),
    /// `future@K`.
    Future(usize),
    /// `interval@K`.
    Interval(usize),
    /// `layout@K`.
    Layout(usize),
    /// `gap@K:N`.
    Gap(usize, usize),
    /// `timegap@K:N`.
    TimeGap(usize, usize),
}

impl Fault {
    /// The index of the first affected sample.
    pub fn index(self) -> usize {
        match self {
            Fault::Nan(k)
            | Fault::Inf(k)
            | Fault::Spike(k)
            | Fault::Backwards(k)
            | Fault::Repeat(k)
            | Fault::Future(k)
            | Fault::Interval(k)
            | Fault::Layout(k)
            | Fault::Gap(k, _)
            | Fault::TimeGap(k, _) => k,
        }
    }
}

impl FromStr for Fault {
    type Err = String;

    fn from_str(text: &str) -> Result<Fault, String> {
        let usage = "expected nan@K, inf@K, spike@K, backwards@K, repeat@K, future@K, interval@K, \
                     layout@K, gap@K:N or timegap@K:N";
        let (name, at) = text
            .split_once('@')
            .ok_or_else(|| format!("{text:?}: no '@' ({usage})"))?;
        let index = |s: &str| -> Result<usize, String> {
            s.parse::<usize>()
                .map_err(|_| format!("{text:?}: {s:?} is not a sample index"))
        };
        let span = || -> Result<(usize, usize), String> {
            let (k, n) = at
                .split_once(':')
                .ok_or_else(|| format!("{text:?}: {name} needs K:N (N missing samples)"))?;
            let n = index(n)?;
            if n == 0 {
                return Err(format!("{text:?}: a gap of 0 samples"));
            }
            Ok((index(k)?, n))
        };
        let at_least_one = |k: usize| -> Result<usize, String> {
            if k == 0 {
                Err(format!("{text:?}: {name} needs a previous sample (K >= 1)"))
            } else {
                Ok(k)
            }
        };
        Ok(match name {
            "nan" => Fault::Nan(index(at)?),
            "inf" => Fault::Inf(index(at)?),
            "spike" => Fault::Spike(index(at)?),
            "backwards" => Fault::Backwards(at_least_one(index(at)?)?),
            "repeat" => Fault::Repeat(at_least_one(index(at)?)?),
            "future" => Fault::Future(index(at)?),
            "interval" => Fault::Interval(index(at)?),
            "layout" => Fault::Layout(index(at)?),
            "gap" => {
                let (k, n) = span()?;
                Fault::Gap(k, n)
            }
            "timegap" => {
                let (k, n) = span()?;
                Fault::TimeGap(k, n)
            }
            _ => return Err(format!("{text:?}: unknown fault {name:?} ({usage})")),
        })
    }
}

/// Parses `--inject` values: each a comma-separated list.
pub fn parse(specs: &[String]) -> anyhow::Result<Vec<Fault>> {
    let mut faults = Vec::new();
    for spec in specs {
        for part in spec.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            faults.push(
                part.parse::<Fault>()
                    .map_err(anyhow::Error::msg)
                    .context("--inject")?,
            );
        }
    }
    Ok(faults)
}

/// What is sent for `samples` with `faults`, starting at source index `from` (earlier samples
/// are not sent; `seq` and times stay those of the source, so a replay started with
/// `--from K` after a crashed one continues the same stream).
pub fn apply(samples: &[WireImu], faults: &[Fault], from: usize) -> anyhow::Result<Vec<WireImu>> {
    for f in faults {
        if f.index() >= samples.len() {
            bail!(
                "--inject {f:?}: sample index {} beyond the {} samples of the source",
                f.index(),
                samples.len()
            );
        }
    }
    let mut out = Vec::with_capacity(samples.len().saturating_sub(from));
    // Samples removed by timegap so far: later seq numbers move down by this.
    let mut seq_shift = 0u64;
    let mut skip_until = 0usize;
    for (k, original) in samples.iter().enumerate() {
        let mut s = *original;
        let mut dropped = k < skip_until;
        for f in faults.iter().filter(|f| f.index() == k) {
            match *f {
                Fault::Nan(_) => s.gyro[0] = f64::NAN,
                Fault::Inf(_) => s.accel[2] = f64::INFINITY,
                Fault::Spike(_) => {
                    let rate = SPIKE_DPS.to_radians();
                    s.gyro[0] = match s.kind() {
                        Ok(sins_align_client::SampleKind::Increment) => rate * s.dt_ns as f64 / 1e9,
                        _ => rate,
                    };
                }
                Fault::Backwards(_) => s.t_ns = s.t_ns.saturating_sub(2 * s.dt_ns),
                Fault::Repeat(_) => s.t_ns = samples[k - 1].t_ns,
                Fault::Future(_) => s.t_ns = s.t_ns.saturating_add(FUTURE_NS),
                Fault::Interval(_) => s.dt_ns = s.dt_ns.saturating_mul(2),
                Fault::Layout(_) => s.layout_version = BAD_LAYOUT_VERSION,
                Fault::Gap(_, n) => {
                    skip_until = skip_until.max(k + n);
                    dropped = true;
                }
                Fault::TimeGap(_, n) => {
                    skip_until = skip_until.max(k + n);
                    seq_shift += n as u64;
                    dropped = true;
                }
            }
        }
        if dropped || k < from {
            continue;
        }
        s.seq -= seq_shift.min(s.seq);
        out.push(s);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use sins_align_client::SampleKind;

    const DT: u64 = 5_000_000;

    fn stream(n: u64) -> Vec<WireImu> {
        (0..n)
            .map(|k| {
                WireImu::new(
                    SampleKind::Increment,
                    k,
                    (k + 1) * DT,
                    DT,
                    [0.0; 3],
                    [0.0, 0.0, 0.049],
                )
            })
            .collect()
    }

    #[test]
    fn specs_parse_and_bad_ones_say_why() {
        let faults = parse(&["nan@3, spike@4,gap@10:5".into(), "timegap@20:2".into()]).unwrap();
        assert_eq!(
            faults,
            [
                Fault::Nan(3),
                Fault::Spike(4),
                Fault::Gap(10, 5),
                Fault::TimeGap(20, 2)
            ]
        );
        for (bad, needle) in [
            ("nan", "no '@'"),
            ("nan@x", "not a sample index"),
            ("gap@3", "needs K:N"),
            ("gap@3:0", "0 samples"),
            ("backwards@0", "K >= 1"),
            ("melt@3", "unknown fault"),
        ] {
            let err = format!("{:#}", parse(&[bad.into()]).unwrap_err());
            assert!(err.contains(needle), "{bad}: {err}");
        }
    }

    #[test]
    fn each_fault_changes_exactly_its_sample() {
        let clean = stream(40);
        let faults = parse(&[
            "nan@1,inf@2,spike@3,backwards@4,repeat@5,interval@6,layout@7,future@8,gap@10:3,timegap@20:2"
                .into(),
        ])
        .unwrap();
        let out = apply(&clean, &faults, 0).unwrap();
        assert_eq!(out.len(), 40 - 5);
        assert!(out[1].gyro[0].is_nan());
        assert_eq!(out[2].accel[2], f64::INFINITY);
        assert!((out[3].gyro[0] - 1000f64.to_radians() * 0.005).abs() < 1e-12);
        assert_eq!(out[4].t_ns, 3 * DT);
        assert_eq!(out[5].t_ns, clean[4].t_ns);
        assert_eq!(out[6].dt_ns, 2 * DT);
        assert_eq!(out[7].layout_version, BAD_LAYOUT_VERSION);
        assert_eq!(out[8].t_ns, clean[8].t_ns + FUTURE_NS);
        assert_eq!(out[9], clean[9]);
        // gap: seq and time jump from 9 to 13.
        assert_eq!((out[9].seq, out[10].seq), (9, 13));
        assert_eq!(out[10].t_ns, clean[13].t_ns);
        // timegap: time jumps from sample 19 to 22, seq stays contiguous.
        let i = out.iter().position(|s| s.t_ns == clean[19].t_ns).unwrap();
        assert_eq!((out[i].seq, out[i + 1].seq), (19, 20));
        assert_eq!(out[i + 1].t_ns, clean[22].t_ns);
        assert_eq!(out.last().unwrap().seq, 37);
    }

    #[test]
    fn from_skips_the_start_and_keeps_seq_and_time() {
        let clean = stream(10);
        let out = apply(&clean, &[], 6).unwrap();
        assert_eq!(out, clean[6..]);
        assert!(apply(&clean, &[Fault::Nan(10)], 0).is_err());
    }
}
