//! End to end: simulator → b0 mechanisation → plausibility monitor. Physical sea states, however
//! heavy, give no finding; gyros in deg/s, accelerometers in g or with a 20 % scale error are named
//! within 60 s; one huge sample is not a finding. Detection times print with `--nocapture`.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sins_align::earth::{Earth, G0};
use sins_align::mechanisation::Mechanisation;
use sins_align::plausibility::{Finding, Monitor, PlausibilityConfig};
use sins_align::sim::{Scenario, Simulator, SwayTerm, SCENARIOS};
use sins_align::ImuSample;

/// Sample rate of the detection runs, Hz.
const RATE_HZ: f64 = 100.0;

/// Sample rate of the 600 s runs, Hz: the lowest the tools accept, still 100 samples per period of
/// the fastest sway, and half the debug-build time.
const LONG_RATE_HZ: f64 = 50.0;

/// The four public scenarios, a static base at 60° S (where the Earth turns gravity slowest), and
/// eight sea states drawn from the envelope the monitor must accept: angular sway up to 10° per axis
/// at 3–25 s, linear sway up to 1 m per axis at 2–20 s, mean pitch and roll within ±15°, any
/// heading, |L| ≤ 60°; all at `rate_hz`.
fn sea_states(rate_hz: f64) -> Vec<Scenario> {
    let mut states: Vec<Scenario> = SCENARIOS
        .iter()
        .map(|name| Scenario::by_name(name).unwrap())
        .collect();
    states.push(Scenario {
        name: "static-60S".to_string(),
        latitude_deg: -60.0,
        ..Scenario::by_name("static").unwrap()
    });
    let mut rng = ChaCha8Rng::seed_from_u64(20261216);
    for i in 0..8 {
        let mut s = Scenario::by_name("sway-heavy").unwrap();
        s.name = format!("random-{i}");
        s.latitude_deg = rng.gen_range(-60.0..=60.0);
        s.initial_attitude_deg = [
            rng.gen_range(-15.0..=15.0),
            rng.gen_range(-15.0..=15.0),
            rng.gen_range(0.0..360.0),
        ];
        s.angular_sway = std::array::from_fn(|_| SwayTerm {
            amplitude: rng.gen_range(0.0..=10.0),
            period_s: rng.gen_range(3.0..=25.0),
        });
        s.linear_sway = std::array::from_fn(|_| SwayTerm {
            amplitude: rng.gen_range(0.0..=1.0),
            period_s: rng.gen_range(2.0..=20.0),
        });
        states.push(s);
    }
    for s in &mut states {
        s.rate_hz = rate_hz;
    }
    states
}

/// Runs `seconds` of `scenario` (noise seed 1), each sample passed through `corrupt`, and returns
/// the first finding with its time.
fn first_finding(
    scenario: &Scenario,
    seconds: f64,
    corrupt: impl Fn(&mut ImuSample),
) -> Option<(f64, Finding)> {
    let scenario = Scenario {
        duration_s: seconds,
        ..scenario.clone()
    };
    let earth = Earth::new(scenario.latitude_deg.to_radians(), scenario.height_m);
    let mut monitor = Monitor::new(&PlausibilityConfig::default(), &earth);
    let mut mechanisation = Mechanisation::new(1).unwrap();
    for mut sample in Simulator::new(&scenario, 1).unwrap() {
        corrupt(&mut sample);
        let epoch = mechanisation.push(&sample).unwrap().unwrap();
        if let Some(finding) = monitor.observe(&epoch) {
            return Some((epoch.t, finding));
        }
    }
    None
}

/// No finding over 600 s on `states` (two tests, so that the harness runs them in parallel).
fn no_finding_over_600_s(states: &[Scenario]) {
    for s in states {
        let found = first_finding(s, 600.0, |_| {});
        assert!(found.is_none(), "{}: {:?}", s.name, found);
    }
}

#[test]
fn public_scenarios_give_no_finding_over_600_s() {
    no_finding_over_600_s(&sea_states(LONG_RATE_HZ)[..5]);
}

#[test]
fn random_sea_states_give_no_finding_over_600_s() {
    no_finding_over_600_s(&sea_states(LONG_RATE_HZ)[5..]);
}

/// Runs every sea state with `corrupt` for 60 s and checks that `expect` accepts the finding.
fn detected_within_60_s(
    what: &str,
    corrupt: impl Fn(&mut ImuSample),
    expect: fn(&Finding) -> bool,
) {
    for s in sea_states(RATE_HZ) {
        let (t, finding) = first_finding(&s, 60.0, &corrupt)
            .unwrap_or_else(|| panic!("{what}, {}: no finding within 60 s", s.name));
        eprintln!("{what}, {}: {t:.2} s: {finding}", s.name);
        assert!(expect(&finding), "{what}, {}: {finding}", s.name);
    }
}

#[test]
fn gyro_in_deg_per_s_is_named() {
    detected_within_60_s(
        "gyro in deg/s",
        |s| s.gyro *= 180.0 / std::f64::consts::PI,
        |f| {
            matches!(f, Finding::GyroInDegPerSecond(_))
                && f.to_string()
                    .starts_with("gyro data look like deg/s, not rad/s")
        },
    );
}

#[test]
fn accelerometers_in_g_are_named() {
    detected_within_60_s(
        "accel in g",
        |s| s.accel /= G0,
        |f| {
            matches!(f, Finding::AccelInG { .. })
                && f.to_string()
                    .starts_with("accelerometer data look like g, not m/s²")
        },
    );
}

#[test]
fn a_20_percent_accelerometer_scale_error_is_named() {
    detected_within_60_s(
        "accel × 1.2",
        |s| s.accel *= 1.2,
        |f| matches!(f, Finding::GravityMagnitude { .. }) && f.to_string().contains("scale factor"),
    );
}

/// One sample of 150 m/s² on one accelerometer axis (in range, but 15 g) is a glitch, not a
/// wrong record: it moves a 20 s window mean by at most 2 × 1.5 m/s / 20 s = 0.15 m/s². One spike
/// per axis, 30 s apart, so that no window holds two.
#[test]
fn a_single_huge_sample_is_not_a_finding() {
    for name in ["static", "sway-heavy"] {
        let s = Scenario {
            rate_hz: RATE_HZ,
            ..Scenario::by_name(name).unwrap()
        };
        let spike = |sample: &mut ImuSample| {
            for axis in 0..3 {
                let t = 25.0 + 30.0 * axis as f64;
                if (sample.t - t).abs() < 0.5 / RATE_HZ {
                    sample.accel[axis] = 150.0 * sample.dt;
                }
            }
        };
        let found = first_finding(&s, 110.0, spike);
        assert!(found.is_none(), "{name}: {found:?}");
    }
}
