//! `sins-align simulate`.

use anyhow::Context;
use sins_align::io::{write_imu_csv, write_truth_csv};
use sins_align::sim::{Scenario, Simulator};
use std::fs::File;
use std::io::BufWriter;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
    /// Scenario name: static, sway, sway-linear, sway-heavy.
    #[arg(long)]
    scenario: String,
    /// Length of the run, s (default: the scenario's 600 s).
    #[arg(long)]
    duration: Option<f64>,
    /// Sample rate, Hz (default 200).
    #[arg(long)]
    rate: Option<f64>,
    /// Noise seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Write rates (gx..az) instead of increments (dtx..dvz).
    #[arg(long)]
    rates: bool,
    /// Output directory (created if missing).
    #[arg(long)]
    out: PathBuf,
}

/// The truth is written at this interval, s.
const TRUTH_INTERVAL_S: f64 = 0.5;

pub fn run(a: Args) -> anyhow::Result<()> {
    let mut scenario = Scenario::by_name(&a.scenario)?;
    if let Some(d) = a.duration {
        scenario.duration_s = d;
    }
    if let Some(r) = a.rate {
        scenario.rate_hz = r;
    }
    if a.rates {
        scenario.output = "rate".into();
    }
    let sim = Simulator::new(&scenario, a.seed)?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let imu_path = a.out.join("imu.csv");
    let comments = vec![
        format!(
            "sins-align simulate --scenario {} --seed {}",
            scenario.name, a.seed
        ),
        format!(
            "latitude_deg={} height_m={} rate_hz={}",
            scenario.latitude_deg, scenario.height_m, scenario.rate_hz
        ),
    ];
    let kind = scenario.output_kind();
    let truth_step = (TRUTH_INTERVAL_S * scenario.rate_hz).round().max(1.0) as u64;
    let truth: Vec<_> = (0..=sim.len() / truth_step)
        .map(|k| {
            let t = (k * truth_step) as f64 / scenario.rate_hz;
            (t, sim.truth(t))
        })
        .collect();
    let n = sim.len();
    write_imu_csv(
        BufWriter::new(File::create(&imu_path)?),
        &comments,
        kind,
        sim,
    )
    .with_context(|| format!("writing {}", imu_path.display()))?;
    write_truth_csv(
        BufWriter::new(File::create(a.out.join("truth.csv"))?),
        truth,
    )?;
    let mut toml_text = format!(
        "# sins-align simulate, noise seed {}\nseed = {}\n",
        a.seed, a.seed
    );
    toml_text.push_str(&toml::to_string(&scenario)?);
    std::fs::write(a.out.join("scenario.toml"), toml_text)?;
    println!(
        "wrote {n} samples to {} (+ truth.csv, scenario.toml)",
        imu_path.display()
    );
    Ok(())
}
