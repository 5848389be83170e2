//! `sins-align simulate`.

use super::scenario_overrides::ScenarioOverrides;
use anyhow::Context;
use sins_align::io::{commit_together, write_imu_csv, write_truth_csv, AtomicFile, NewDir};
use sins_align::ranges;
use sins_align::sim::{Scenario, Simulator};
use std::io::Write;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
    /// Scenario name: static, sway, sway-linear, sway-heavy, or sea (a sea state drawn from --seed, every drawn value written to scenario.toml).
    #[arg(long)]
    scenario: String,
    #[arg(
        long,
        allow_negative_numbers = true,
        value_parser = ranges::DURATION_S.parser(),
        help = ranges::DURATION_S.help("Length of the run, s (default: the scenario's 600 s)")
    )]
    duration: Option<f64>,
    #[command(flatten)]
    overrides: ScenarioOverrides,
    /// Noise seed (for sea also the seed of the sea state).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Write rates (gx..az) instead of increments (dtx..dvz).
    #[arg(long)]
    rates: bool,
    /// Output directory (created if missing); its three files are replaced together, and only
    /// when the run succeeds.
    #[arg(long)]
    out: PathBuf,
}

/// The truth is written at the multiples of this interval, s.
const TRUTH_INTERVAL_S: f64 = 0.5;

/// The times of the truth rows, s: every multiple of [`TRUTH_INTERVAL_S`] from 0 to the last
/// sample at `end_s`, then `end_s` itself. The truth is analytic, so the rows need not fall on
/// samples: an attitude row at a whole multiple of the interval meets a truth row at any rate
/// (at 125 Hz a row every 63 samples fell at 0.504 s steps, and `errors` interpolated across
/// sway of 3 s periods, an error of minutes of arc).
fn truth_times(end_s: f64) -> impl Iterator<Item = f64> {
    // A time within a nanosecond of the end (the rows carry nanosecond times) is the end.
    let steps = ((end_s + 1e-9) / TRUTH_INTERVAL_S).floor() as u64;
    let end_on_grid = end_s - steps as f64 * TRUTH_INTERVAL_S <= 1e-9;
    (0..=steps)
        .map(|k| k as f64 * TRUTH_INTERVAL_S)
        .chain((!end_on_grid).then_some(end_s))
}

/// Writes DIR/imu.csv, DIR/truth.csv and DIR/scenario.toml: all three or, on any failure, none
/// (files already there are left as they were, a directory the run created is removed).
pub fn run(a: Args) -> anyhow::Result<()> {
    let mut scenario = Scenario::for_run(&a.scenario, a.seed)?;
    if let Some(d) = a.duration {
        scenario.duration_s = d;
    }
    a.overrides.apply(&mut scenario);
    if a.rates {
        scenario.output = "rate".into();
    }
    let sim = Simulator::new(&scenario, a.seed)?;
    let dir = NewDir::create(&a.out)?;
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
    let n = sim.len();
    let truth: Vec<_> = truth_times(n as f64 / scenario.rate_hz)
        .map(|t| (t, sim.truth(t)))
        .collect();

    let mut imu = AtomicFile::create(&imu_path)?;
    write_imu_csv(&mut imu, &comments, kind, sim)
        .with_context(|| format!("writing {}", imu_path.display()))?;
    let mut truth_file = AtomicFile::create(a.out.join("truth.csv"))?;
    write_truth_csv(&mut truth_file, truth)
        .with_context(|| format!("writing {}", truth_file.path().display()))?;
    let mut toml_text = format!(
        "# sins-align simulate, noise seed {}\nseed = {}\n",
        a.seed, a.seed
    );
    toml_text.push_str(&toml::to_string(&scenario)?);
    let mut toml_file = AtomicFile::create(a.out.join("scenario.toml"))?;
    toml_file
        .write_all(toml_text.as_bytes())
        .with_context(|| format!("writing {}", toml_file.path().display()))?;
    commit_together([imu, truth_file, toml_file])?;
    dir.keep();
    println!(
        "wrote {n} samples to {} (+ truth.csv, scenario.toml)",
        imu_path.display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::truth_times;

    #[test]
    fn the_truth_is_on_the_half_seconds_and_at_the_last_sample() {
        let at = |end: f64| truth_times(end).collect::<Vec<_>>();
        assert_eq!(at(1.5), [0.0, 0.5, 1.0, 1.5]);
        // 125 Hz, 1.6 s: 200 samples, the last at 1.6 s, off the grid.
        assert_eq!(at(200.0 / 125.0), [0.0, 0.5, 1.0, 1.5, 1.6]);
        // 300 s at 125 Hz: 601 rows on the grid, the last one the last sample.
        let rows = at(37_500.0 / 125.0);
        assert_eq!((rows.len(), rows[480], rows[600]), (601, 240.0, 300.0));
    }
}
