//! The wire ↔ library conversions, one function each: sample kinds, alignment states, IMU records
//! and the attitude fields of an answer. The daemon, `sensor-replay` and the tests all convert
//! here, so no two places can disagree.

use sins_align::attitude::Angles;
use sins_align::io::recording::ImuRecord;
use sins_align::lifecycle;
use sins_align::SampleKind;
use sins_align_client::{AlignState, AttitudeSample, ImuSample as WireImu, IMU_LAYOUT_VERSION};

/// The wire code of a library sample kind.
pub fn wire_kind(kind: SampleKind) -> sins_align_client::SampleKind {
    match kind {
        SampleKind::Rate => sins_align_client::SampleKind::Rate,
        SampleKind::Increment => sins_align_client::SampleKind::Increment,
    }
}

/// The library kind of a wire kind.
pub fn library_kind(kind: sins_align_client::SampleKind) -> SampleKind {
    match kind {
        sins_align_client::SampleKind::Rate => SampleKind::Rate,
        sins_align_client::SampleKind::Increment => SampleKind::Increment,
    }
}

/// The wire state of a library state.
pub fn wire_state(state: lifecycle::AlignState) -> AlignState {
    match state {
        lifecycle::AlignState::Initialising => AlignState::Initialising,
        lifecycle::AlignState::Coarse => AlignState::Coarse,
        lifecycle::AlignState::Aligned => AlignState::Aligned,
        lifecycle::AlignState::Fault => AlignState::Fault,
    }
}

/// The library state of a wire state.
pub fn library_state(state: AlignState) -> lifecycle::AlignState {
    match state {
        AlignState::Initialising => lifecycle::AlignState::Initialising,
        AlignState::Coarse => lifecycle::AlignState::Coarse,
        AlignState::Aligned => lifecycle::AlignState::Aligned,
        AlignState::Fault => lifecycle::AlignState::Fault,
    }
}

/// The record of a wire IMU sample, or why its layout cannot be read.
pub fn to_record(raw: &WireImu) -> Result<ImuRecord, String> {
    if raw.layout_version != IMU_LAYOUT_VERSION {
        return Err(format!(
            "layout_version {} (this alignd reads {IMU_LAYOUT_VERSION})",
            raw.layout_version
        ));
    }
    let kind = match raw.kind() {
        Ok(kind) => library_kind(kind),
        Err(code) => return Err(format!("unknown kind {code} (0 rate, 1 increment)")),
    };
    Ok(ImuRecord {
        seq: raw.seq,
        t_ns: raw.t_ns,
        dt_ns: raw.dt_ns,
        kind,
        gyro: raw.gyro,
        accel: raw.accel,
    })
}

/// The wire sample of a record, exactly (same `seq`, `t_ns`, `dt_ns`, values).
pub fn to_wire(r: &ImuRecord) -> WireImu {
    WireImu::new(wire_kind(r.kind), r.seq, r.t_ns, r.dt_ns, r.gyro, r.accel)
}

/// Writes an attitude into an answer's fields.
pub fn set_attitude(a: &mut AttitudeSample, angles: &Angles) {
    a.pitch_deg = angles.pitch_deg;
    a.roll_deg = angles.roll_deg;
    a.yaw_deg = angles.yaw_deg;
    a.heading_deg = angles.heading_deg;
    a.q_b_n = angles.q_b_n;
    a.sigma_deg = angles.sigma_deg;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_kind_and_state_converts_both_ways() {
        for kind in [SampleKind::Rate, SampleKind::Increment] {
            assert_eq!(library_kind(wire_kind(kind)), kind);
        }
        for state in [
            lifecycle::AlignState::Initialising,
            lifecycle::AlignState::Coarse,
            lifecycle::AlignState::Aligned,
            lifecycle::AlignState::Fault,
        ] {
            assert_eq!(library_state(wire_state(state)), state);
            assert_eq!(wire_state(state).as_str(), state.as_str());
        }
    }

    #[test]
    fn records_and_wire_samples_convert_exactly() {
        let r = ImuRecord {
            seq: 9,
            t_ns: 50_000_000,
            dt_ns: 5_000_000,
            kind: SampleKind::Rate,
            gyro: [1e-3, -2e-3, f64::NAN],
            accel: [0.1, 0.2, 9.8],
        };
        let back = to_record(&to_wire(&r)).unwrap();
        assert_eq!(
            (back.seq, back.t_ns, back.dt_ns, back.kind),
            (9, 50_000_000, 5_000_000, SampleKind::Rate)
        );
        assert_eq!(back.accel, r.accel);
        assert!(back.gyro[2].is_nan());
        let mut w = to_wire(&r);
        w.layout_version = 9;
        assert!(to_record(&w).unwrap_err().contains("layout_version 9"));
    }
}
