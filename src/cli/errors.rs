//! `sins-align errors`: attitude error of attitude CSVs against a simulated truth, per angle.

use anyhow::Context;
use sins_align::attitude::{euler_error, euler_to_dcm, wrap_pi, Euler};
use sins_align::earth::ARCSEC;
use sins_align::io::{read_attitude_csv, read_truth_csv};
use std::fs::File;
use std::io::BufReader;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
    /// Truth CSV written by `sins-align simulate`.
    #[arg(long)]
    truth: PathBuf,
    /// Evaluate at this time, s (default: each file's last row).
    #[arg(long)]
    at: Option<f64>,
    /// Attitude CSVs.
    #[arg(required = true)]
    attitude: Vec<PathBuf>,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let truth = read_truth_csv(BufReader::new(
        File::open(&a.truth).with_context(|| format!("opening {}", a.truth.display()))?,
    ))
    .with_context(|| format!("reading {}", a.truth.display()))?;
    println!("| attitude file | t (s) | pitch error (arcsec) | roll error (arcsec) | yaw error (arcsec) |");
    println!("|---|---:|---:|---:|---:|");
    for path in &a.attitude {
        let rows = read_attitude_csv(BufReader::new(
            File::open(path).with_context(|| format!("opening {}", path.display()))?,
        ))
        .with_context(|| format!("reading {}", path.display()))?;
        let row = match a.at {
            Some(t) => rows
                .iter()
                .min_by(|x, y| (x.t - t).abs().total_cmp(&(y.t - t).abs())),
            None => rows.last(),
        }
        .with_context(|| format!("{} has no attitude rows", path.display()))?;
        let att = Euler::new(row.angles_deg[0], row.angles_deg[1], row.angles_deg[2])
            .map(f64::to_radians);
        let true_att = interpolate(&truth, row.t)
            .with_context(|| format!("t = {} s is outside the truth", row.t))?;
        let e = euler_error(&euler_to_dcm(&att), &euler_to_dcm(&true_att)) / ARCSEC;
        println!(
            "| {} | {} | {:.3} | {:.3} | {:.3} |",
            path.display(),
            row.t,
            e[0],
            e[1],
            e[2]
        );
    }
    Ok(())
}

/// Truth at t, linear between rows (yaw differences wrapped), rad.
fn interpolate(truth: &[(f64, Euler)], t: f64) -> Option<Euler> {
    let k = truth.partition_point(|r| r.0 < t - 1e-9);
    let (t1, a1) = *truth.get(k)?;
    if (t1 - t).abs() <= 1e-9 || k == 0 {
        return ((t1 - t).abs() <= 1e-9).then_some(a1);
    }
    let (t0, a0) = truth[k - 1];
    let w = (t - t0) / (t1 - t0);
    Some(a0 + (a1 - a0).map(wrap_pi) * w)
}
