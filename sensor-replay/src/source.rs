//! Where the replayed samples come from: an IMU file (CSV, PSINS matrix, PSINS compact log,
//! recording), or the simulator. All of them are loaded and converted up front, so a malformed
//! row fails before the first sample is sent; a file's records are sent as the offline reader
//! yields them (`sins_align::io::ImuFile`, the same conversion of axes and units, dirty rows
//! included), so the daemon's input policy judges exactly what `sins-align align` judges on the
//! same file.

use std::path::Path;

use alignd::convert::{to_wire as record_to_wire, wire_kind};
use anyhow::{bail, Context};
use sins_align::io::{to_ns, ImuConvention, ImuFile, ImuFormat};
use sins_align::sim::{Scenario, Simulator};
use sins_align::ImuSample;

/// The wire type published on `P/imu`.
pub type WireImu = sins_align_client::ImuSample;

/// The wire sample with `seq`, `t_ns = (t * 1e9).round()`, `dt_ns = (dt * 1e9).round()`.
pub fn to_wire(seq: u64, s: &ImuSample) -> anyhow::Result<WireImu> {
    let Some(t_ns) = to_ns(s.t) else {
        bail!("sample {seq}: t = {} s is not a time in ns >= 0", s.t);
    };
    let dt_ns = match to_ns(s.dt) {
        Some(ns) if ns > 0 => ns,
        _ => bail!(
            "sample {seq} (t = {} s): dt = {} s is not a positive interval in ns",
            s.t,
            s.dt
        ),
    };
    Ok(WireImu::new(
        wire_kind(s.kind),
        seq,
        t_ns,
        dt_ns,
        s.gyro.into(),
        s.accel.into(),
    ))
}

/// Loads `path` in `format` (`None`: detected as `sins-align align` detects it), its columns
/// logged in `convention`.
pub fn from_file(
    path: &Path,
    format: Option<ImuFormat>,
    convention: ImuConvention,
) -> anyhow::Result<Vec<WireImu>> {
    let file = ImuFile::open(path, format, convention)
        .with_context(|| format!("reading {}", path.display()))?;
    let how = file.describe();
    file.records
        .map(|record| {
            let record = record.with_context(|| format!("reading {} as {how}", path.display()))?;
            Ok(record_to_wire(&record))
        })
        .collect()
}

/// Simulates scenario `name` (see `sins-align simulate`), optionally shortened or lengthened
/// to `duration_s`, with noise seed `seed` (for `sea`, also the seed of the sea state).
pub fn from_scenario(
    name: &str,
    duration_s: Option<f64>,
    seed: u64,
) -> anyhow::Result<Vec<WireImu>> {
    let mut scenario = Scenario::for_run(name, seed)?;
    if let Some(duration) = duration_s {
        scenario.duration_s = duration;
    }
    let simulator = Simulator::new(&scenario, seed).with_context(|| format!("scenario {name}"))?;
    simulator
        .enumerate()
        .map(|(k, s)| to_wire(k as u64, &s))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;
    use sins_align::SampleKind;
    use std::fs::File;

    #[test]
    fn csv_and_simulator_samples_map_to_the_same_wire_samples() {
        let dir = std::env::temp_dir().join(format!("sensor-replay-source-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("imu.csv");
        let mut scenario = Scenario::by_name("sway").unwrap();
        scenario.duration_s = 2.0;
        let samples: Vec<_> = Simulator::new(&scenario, 3).unwrap().collect();
        sins_align::io::write_imu_csv(
            File::create(&path).unwrap(),
            &[],
            SampleKind::Increment,
            samples.clone(),
        )
        .unwrap();
        let from_csv = from_file(&path, None, ImuConvention::default()).unwrap();
        let simulated = from_scenario("sway", Some(2.0), 3).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!(from_csv.len(), 400);
        assert_eq!(from_csv, simulated);
        for (k, w) in simulated.iter().enumerate() {
            assert_eq!(
                (w.seq, w.t_ns, w.dt_ns),
                (k as u64, (k as u64 + 1) * 5_000_000, 5_000_000)
            );
        }
    }

    #[test]
    fn bad_times_are_errors_naming_the_sample() {
        let s = ImuSample {
            t: -0.5,
            dt: 0.005,
            kind: SampleKind::Rate,
            gyro: Vector3::zeros(),
            accel: Vector3::zeros(),
        };
        let err = to_wire(7, &s).unwrap_err().to_string();
        assert!(err.contains("sample 7") && err.contains("-0.5"), "{err}");
        let s = ImuSample {
            t: 1.0,
            dt: 0.0,
            ..s
        };
        assert!(to_wire(8, &s).unwrap_err().to_string().contains("dt = 0"));
    }

    #[test]
    fn a_psins_matrix_in_frd_axes_and_deg_replays_the_csvs_wire_samples() {
        use sins_align::frames::BodyFrame;
        use sins_align::io::GyroUnit;
        let dir = std::env::temp_dir().join(format!("sensor-replay-psins-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut scenario = Scenario::by_name("sway").unwrap();
        scenario.duration_s = 1.0;
        let samples: Vec<_> = Simulator::new(&scenario, 4).unwrap().collect();
        let csv = dir.join("imu.csv");
        sins_align::io::write_imu_csv(
            File::create(&csv).unwrap(),
            &[],
            SampleKind::Increment,
            samples.clone(),
        )
        .unwrap();
        // The same samples as a PSINS [wm vm t] matrix, FRD axes, angle increments in degrees.
        let mut text = String::from("% [wm vm t], FRD, deg\n");
        for s in &samples {
            let w = BodyFrame::Frd.from_rfu(s.gyro).map(f64::to_degrees);
            let v = BodyFrame::Frd.from_rfu(s.accel);
            text += &format!("{} {} {} {} {} {} {}\n", w.x, w.y, w.z, v.x, v.y, v.z, s.t);
        }
        let psins = dir.join("imu.txt");
        std::fs::write(&psins, text).unwrap();
        let convention = ImuConvention {
            body_frame: BodyFrame::Frd,
            gyro_unit: GyroUnit::DegPerS,
            ..ImuConvention::default()
        };
        let from_csv = from_file(&csv, None, ImuConvention::default()).unwrap();
        let from_psins = from_file(&psins, None, convention).unwrap();
        let wrong = from_file(&psins, Some(ImuFormat::Bin), convention).unwrap_err();
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!(from_psins.len(), from_csv.len());
        for (a, b) in from_csv.iter().zip(&from_psins) {
            assert_eq!(
                (a.seq, a.t_ns, a.dt_ns, a.accel),
                (b.seq, b.t_ns, b.dt_ns, b.accel)
            );
            for k in 0..3 {
                // Degrees and back: equal to rounding.
                assert!((a.gyro[k] - b.gyro[k]).abs() <= 4.0 * f64::EPSILON * a.gyro[k].abs());
            }
        }
        assert!(format!("{wrong:#}").contains("--body-frame frd does not apply to the bin format"));
    }
}
