//! No silently wrong answer: for every class of input fault, with the sensor otherwise within its
//! specification, `sins-align align` either fails (non-zero exit, nothing written) or ends with a
//! yaw error within 3 × its own 1σ. Each class is tried on several seeds and scenarios.

use std::path::Path;
use std::process::Command;

use sins_align::attitude::{euler_error, euler_to_dcm};
use sins_align::io::{read_attitude_csv, write_imu_csv};
use sins_align::sim::{Scenario, Simulator};
use sins_align::SampleKind;

mod common;

use common::TempDir;

/// One data row: t, gyro (rad/s), accel (m/s²), as text cells.
type Rows = Vec<Vec<String>>;

/// The scenario's samples as rate rows, and its comment lines.
fn clean(scenario: &Scenario, seed: u64) -> (Vec<String>, Rows) {
    let mut buf = Vec::new();
    let sim = Simulator::new(scenario, seed).unwrap();
    let comments = vec![format!(
        "latitude_deg={} height_m={} rate_hz={}",
        scenario.latitude_deg, scenario.height_m, scenario.rate_hz
    )];
    write_imu_csv(
        &mut buf,
        &comments,
        SampleKind::Rate,
        sim.map(|mut s| {
            s.gyro /= s.dt;
            s.accel /= s.dt;
            s.kind = SampleKind::Rate;
            s
        }),
    )
    .unwrap();
    let text = String::from_utf8(buf).unwrap();
    let mut head = Vec::new();
    let mut rows = Vec::new();
    for line in text.lines() {
        if line.starts_with('#') || line.starts_with("t,") {
            head.push(line.to_owned());
        } else {
            rows.push(line.split(',').map(str::to_owned).collect());
        }
    }
    (head, rows)
}

fn write(path: &Path, head: &[String], rows: &Rows) {
    let mut text = head.join("\n") + "\n";
    for r in rows {
        text.push_str(&r.join(","));
        text.push('\n');
    }
    std::fs::write(path, text).unwrap();
}

fn scale(rows: &mut Rows, cols: std::ops::Range<usize>, factor: f64) {
    for r in rows.iter_mut() {
        for c in cols.clone() {
            r[c] = format!("{}", r[c].parse::<f64>().unwrap() * factor);
        }
    }
}

fn shift_time(rows: &mut Rows, from: usize, shift: f64) {
    for r in rows.iter_mut().skip(from) {
        r[0] = format!("{}", r[0].parse::<f64>().unwrap() + shift);
    }
}

/// A fault: applied to the clean rows, it returns the shift that maps a time in the faulty file
/// back to the simulation's time.
type Fault = fn(&mut Rows) -> f64;

/// Every fault class, by name.
fn faults() -> Vec<(&'static str, Fault)> {
    vec![
        ("clean", |_| 0.0),
        ("nan cells", |r| {
            for k in [300, 301, 2000, 5000] {
                r[k][2] = "NaN".into();
            }
            0.0
        }),
        ("infinite cell", |r| {
            r[1234][5] = "inf".into();
            0.0
        }),
        ("gyro cell 1e30", |r| {
            r[999][1] = "1e30".into();
            0.0
        }),
        ("accel cell 1000 m/s2", |r| {
            r[4321][6] = "1000".into();
            0.0
        }),
        ("repeated times", |r| {
            for k in [700, 3000, 3001] {
                r[k][0] = r[k - 1][0].clone();
            }
            0.0
        }),
        ("backward times", |r| {
            r[2500][0] = "0.5".into();
            r[6000][0] = "3".into();
            0.0
        }),
        ("bridged hole", |r| {
            r.drain(3000..3015);
            0.0
        }),
        ("one-hour jump", |r| {
            shift_time(r, 1000, 3600.0);
            3600.0
        }),
        ("jump back in time", |r| {
            shift_time(r, 4000, -10.0);
            -10.0
        }),
        ("gyro in deg/s", |r| {
            scale(r, 1..4, 180.0 / std::f64::consts::PI);
            0.0
        }),
        ("gyro in deg/h", |r| {
            scale(r, 1..4, 180.0 / std::f64::consts::PI * 3600.0);
            0.0
        }),
        ("accel in g", |r| {
            scale(r, 4..7, 1.0 / 9.80665);
            0.0
        }),
        ("accel scale 1.2", |r| {
            scale(r, 4..7, 1.2);
            0.0
        }),
        ("malformed cell", |r| {
            r[100][3] = "0.1.2".into();
            0.0
        }),
    ]
}

#[test]
fn no_fault_class_ends_with_exit_0_and_a_yaw_error_beyond_3_sigma() {
    let dir = TempDir::new("classes");
    let mut tried = 0;
    let mut failed_runs = 0;
    for (name, seed) in [("sway", 11), ("sway-linear", 12), ("static", 13)] {
        let mut scenario = Scenario::by_name(name).unwrap();
        scenario.duration_s = 60.0;
        let (head, rows) = clean(&scenario, seed);
        for (fault, apply) in faults() {
            let mut faulty = rows.clone();
            let shift = apply(&mut faulty);
            let input = dir.path("in.csv");
            let output = dir.path("att.csv");
            let _ = std::fs::remove_file(&output);
            write(&input, &head, &faulty);
            let out = Command::new(env!("CARGO_BIN_EXE_sins-align"))
                .args(["align", "--input"])
                .arg(&input)
                .arg("--output")
                .arg(&output)
                .output()
                .unwrap();
            tried += 1;
            let stderr = String::from_utf8_lossy(&out.stderr);
            if !out.status.success() {
                failed_runs += 1;
                assert!(
                    !output.exists(),
                    "{name}/{fault}: a failed run left {output:?}"
                );
                assert!(!stderr.is_empty(), "{name}/{fault}: failed silently");
                assert_ne!(fault, "clean", "{stderr}");
                continue;
            }
            let att = read_attitude_csv(std::io::BufReader::new(
                std::fs::File::open(&output).unwrap(),
            ))
            .unwrap();
            let last = att.last().unwrap();
            let sim = Simulator::new(&scenario, seed).unwrap();
            let truth = euler_to_dcm(&sim.truth(last.t - shift));
            let [p, r, y] =
                [last.angles_deg[0], last.angles_deg[1], last.angles_deg[2]].map(f64::to_radians);
            let est = euler_to_dcm(&nalgebra::Vector3::new(p, r, y));
            let err = euler_error(&est, &truth)[2].to_degrees().abs();
            let text = std::fs::read_to_string(&output).unwrap();
            let sigma_yaw: f64 = text
                .lines()
                .last()
                .unwrap()
                .rsplit(',')
                .next()
                .unwrap()
                .parse()
                .unwrap();
            assert!(
                err <= 3.0 * sigma_yaw,
                "{name}/{fault}: exit 0 with yaw error {err}° beyond 3σ = {}° ({stderr})",
                3.0 * sigma_yaw
            );
        }
    }
    assert!(
        tried >= 45 && failed_runs >= 12,
        "tried {tried}, failed {failed_runs}"
    );
}
