//! `sins-align errors`: attitude error of attitude CSVs against a simulated truth, per angle.

use anyhow::Context;
use sins_align::attitude::{euler_error, euler_to_dcm, wrap_pi, Euler};
use sins_align::earth::ARCSEC;
use sins_align::io::{read_attitude_csv, read_truth_csv};
use sins_align::ranges;
use std::fs::File;
use std::io::BufReader;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
    /// Truth CSV written by `sins-align simulate`.
    #[arg(long)]
    truth: PathBuf,
    #[arg(
        long,
        allow_negative_numbers = true,
        value_parser = ranges::TIME_S.parser(),
        help = ranges::TIME_S.help("Evaluate at the row nearest this time, s, within each file's rows (default: each file's last row)")
    )]
    at: Option<f64>,
    /// Attitude CSVs.
    #[arg(required = true)]
    attitude: Vec<PathBuf>,
}

/// Times closer than this are the same, s (rows carry nanosecond times).
const TIME_TOLERANCE_S: f64 = 1e-9;

pub fn run(a: Args) -> anyhow::Result<()> {
    let truth = read_truth_csv(BufReader::new(
        File::open(&a.truth).with_context(|| format!("opening {}", a.truth.display()))?,
    ))
    .with_context(|| format!("reading {}", a.truth.display()))?;
    let (Some(&(truth_first, _)), Some(&(truth_last, _))) = (truth.first(), truth.last()) else {
        anyhow::bail!("{} has no rows", a.truth.display());
    };
    // The table is printed once every file has been evaluated: an error prints no partial table.
    let mut table = vec![
        "| attitude file | t (s) | pitch error (arcsec) | roll error (arcsec) | yaw error (arcsec) |".to_owned(),
        "|---|---:|---:|---:|---:|".to_owned(),
    ];
    for path in &a.attitude {
        let rows = read_attitude_csv(BufReader::new(
            File::open(path).with_context(|| format!("opening {}", path.display()))?,
        ))
        .with_context(|| format!("reading {}", path.display()))?;
        let (Some(first), Some(last)) = (rows.first(), rows.last()) else {
            anyhow::bail!("{} has no attitude rows", path.display());
        };
        let row = match a.at {
            Some(t) => {
                anyhow::ensure!(
                    t >= first.t - TIME_TOLERANCE_S && t <= last.t + TIME_TOLERANCE_S,
                    "--at {t} s is outside the data of {}: its rows span {} to {} s",
                    path.display(),
                    first.t,
                    last.t
                );
                rows.iter()
                    .min_by(|x, y| (x.t - t).abs().total_cmp(&(y.t - t).abs()))
                    .unwrap_or(last)
            }
            None => last,
        };
        let att = Euler::new(row.angles_deg[0], row.angles_deg[1], row.angles_deg[2])
            .map(f64::to_radians);
        let (true_att, on_a_row) = interpolate(&truth, row.t).with_context(|| {
            format!(
                "t = {} s (row of {}) is outside the truth {}, which spans {} to {} s",
                row.t,
                path.display(),
                a.truth.display(),
                truth_first,
                truth_last
            )
        })?;
        if !on_a_row {
            eprintln!(
                "note: t = {} s (row of {}) falls between two rows of {}: the truth there is \
                 interpolated linearly, which under sway can be off by more than the error measured",
                row.t,
                path.display(),
                a.truth.display()
            );
        }
        let e = euler_error(&euler_to_dcm(&att), &euler_to_dcm(&true_att)) / ARCSEC;
        table.push(format!(
            "| {} | {} | {:.3} | {:.3} | {:.3} |",
            path.display(),
            row.t,
            e[0],
            e[1],
            e[2]
        ));
    }
    println!("{}", table.join("\n"));
    Ok(())
}

/// Truth at t, rad: a row's own within [`TIME_TOLERANCE_S`] (then `true`), else linear between
/// the rows either side (yaw differences wrapped; then `false`).
fn interpolate(truth: &[(f64, Euler)], t: f64) -> Option<(Euler, bool)> {
    let k = truth.partition_point(|r| r.0 < t - TIME_TOLERANCE_S);
    let (t1, a1) = *truth.get(k)?;
    if (t1 - t).abs() <= TIME_TOLERANCE_S {
        return Some((a1, true));
    }
    let (t0, a0) = *truth.get(k.checked_sub(1)?)?;
    let w = (t - t0) / (t1 - t0);
    Some((a0 + (a1 - a0).map(wrap_pi) * w, false))
}
