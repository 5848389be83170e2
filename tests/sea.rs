//! Random sea states (`--scenario sea`): the public scenarios' samples are unchanged by the
//! sum-of-sinusoids simulator, a sea state is drawn reproducibly from its seed within the documented
//! envelope, and `simulate` writes every drawn value. The Monte-Carlo over sea states (σ
//! consistency and the accuracy goals of `pkf`) is tests/sigma.rs.

use sins_align::sim::{Scenario, Simulator, SCENARIOS};

/// FNV-1a over the bits of every gyro and accelerometer value of the first 20 s (noise seed 3) and
/// of the truth every 0.5 s.
fn fingerprint(name: &str) -> u64 {
    let mut scenario = Scenario::by_name(name).unwrap();
    scenario.duration_s = 20.0;
    let sim = Simulator::new(&scenario, 3).unwrap();
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |x: f64| {
        for b in x.to_bits().to_le_bytes() {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    };
    for k in 0..=40 {
        let a = sim.truth(k as f64 * 0.5);
        (0..3).for_each(|i| eat(a[i]));
    }
    for s in Simulator::new(&scenario, 3).unwrap() {
        eat(s.t);
        (0..3).for_each(|i| {
            eat(s.gyro[i]);
            eat(s.accel[i]);
        });
    }
    h
}

/// Recorded on the single-sinusoid simulator before sums of sinusoids were added.
#[test]
fn public_scenarios_are_bit_identical_to_the_single_sinusoid_simulator() {
    let want = [
        ("static", 0x7b16_0fd1_d8f9_888d),
        ("sway", 0xde58_946e_c7d8_d4e4),
        ("sway-linear", 0x1914_7087_058c_bfac),
        ("sway-heavy", 0x5971_7cf1_f591_4023),
    ];
    assert_eq!(SCENARIOS.len(), want.len());
    for (name, h) in want {
        assert_eq!(fingerprint(name), h, "{name} changed");
    }
}

/// Two hundred sea states: every drawn value within the documented envelope, both hemispheres and
/// every heading quadrant drawn, the biases spread as their 1σ says, each state reproducible from
/// its seed and different from the next.
#[test]
fn sea_states_fill_the_documented_envelope() {
    use sins_align::sim::{
        SEA_ANGULAR_PERIOD_S, SEA_LINEAR_PERIOD_S, SEA_MAX_ANGULAR_DEG, SEA_MAX_LATITUDE_DEG,
        SEA_MAX_LINEAR_M, SEA_MAX_TERMS, SEA_MAX_TILT_DEG,
    };
    let states: Vec<Scenario> = (1..=200).map(Scenario::sea).collect();
    assert_eq!(states[6], Scenario::sea(7));
    assert_ne!(states[6], states[7]);
    let (mut south, mut north, mut quadrants) = (0, 0, [0; 4]);
    let (mut gyro, mut accel) = (Vec::new(), Vec::new());
    for s in &states {
        s.validate().unwrap();
        assert!(s.latitude_deg.abs() <= SEA_MAX_LATITUDE_DEG);
        south += usize::from(s.latitude_deg < 0.0);
        north += usize::from(s.latitude_deg > 0.0);
        let [pitch, roll, yaw] = s.initial_attitude_deg;
        assert!(pitch.abs() <= SEA_MAX_TILT_DEG && roll.abs() <= SEA_MAX_TILT_DEG);
        assert!((0.0..360.0).contains(&yaw));
        quadrants[(yaw / 90.0) as usize] += 1;
        for (waves, max, (t0, t1)) in [
            (&s.angular_waves, SEA_MAX_ANGULAR_DEG, SEA_ANGULAR_PERIOD_S),
            (&s.linear_waves, SEA_MAX_LINEAR_M, SEA_LINEAR_PERIOD_S),
        ] {
            for axis in waves {
                assert!((1..=SEA_MAX_TERMS).contains(&axis.len()));
                let total: f64 = axis.iter().map(|w| w.amplitude).sum();
                assert!((0.0..=max * (1.0 + 1e-12)).contains(&total));
                assert!(axis.iter().all(|w| (t0..=t1).contains(&w.period_s)));
            }
        }
        gyro.extend(s.errors.gyro_bias_dph);
        accel.extend(s.errors.accel_bias_ug);
    }
    assert!(south > 60 && north > 60, "{south} south, {north} north");
    assert!(quadrants.iter().all(|&q| q > 25), "{quadrants:?}");
    let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt();
    // 600 draws: the RMS is within ±10 % of the 1σ with overwhelming probability.
    assert!((rms(&gyro) / 0.01 - 1.0).abs() < 0.1, "{}", rms(&gyro));
    assert!((rms(&accel) / 100.0 - 1.0).abs() < 0.1, "{}", rms(&accel));
}

// σ consistency and the accuracy goals over the hundred sea states of `compare` are tests/sigma.rs.

/// `sins-align simulate --scenario sea --seed N` writes the sea state `Scenario::sea(N)` draws,
/// every value of it, to scenario.toml.
#[test]
fn simulate_writes_every_drawn_value_to_scenario_toml() {
    let dir = std::env::temp_dir().join(format!("sins-align-sea-{}", std::process::id()));
    let status = std::process::Command::new(env!("CARGO_BIN_EXE_sins-align"))
        .args([
            "simulate",
            "--scenario",
            "sea",
            "--seed",
            "5",
            "--duration",
            "6",
        ])
        .arg("--out")
        .arg(&dir)
        .output()
        .unwrap();
    assert!(status.status.success(), "{status:?}");
    let text = std::fs::read_to_string(dir.join("scenario.toml")).unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    let mut table: toml::Table = toml::from_str(&text).unwrap();
    assert_eq!(table.remove("seed"), Some(toml::Value::Integer(5)));
    let written: Scenario = table.try_into().unwrap();
    let mut want = Scenario::sea(5);
    want.duration_s = 6.0;
    assert_eq!(written, want);
}
