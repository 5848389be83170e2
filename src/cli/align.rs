//! `sins-align align`.

use anyhow::Context;
use sins_align::attitude::{dcm_to_euler, heading};
use sins_align::identification::{Domain, FirstVector};
use sins_align::io::{recording, AttitudeWriter, ImuCsvReader};
use sins_align::lifecycle::AlignedPolicy;
use sins_align::{build, Aligner, ImuSample, MethodOptions};
use std::fs::File;
use std::io::{BufReader, BufWriter, Read, Write};
use std::path::{Path, PathBuf};

#[derive(clap::Args)]
pub struct Args {
    /// IMU file: CSV (see README) or a sensor-replay recording (.bin).
    #[arg(long)]
    input: PathBuf,
    /// Latitude, deg.
    #[arg(long, allow_hyphen_values = true)]
    latitude: f64,
    /// Height, m.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    height: f64,
    /// Method (see `sins-align methods`).
    #[arg(long, default_value = sins_align::methods::DEFAULT_METHOD)]
    method: String,
    /// Attitude CSV to write (default: none, only the final attitude is printed).
    #[arg(long)]
    output: Option<PathBuf>,
    /// Write a row every this many seconds of data (0 = every update).
    #[arg(long, default_value_t = 0.0)]
    interval: f64,
    /// Normalising time of the identification models, s (the planned alignment length).
    #[arg(long, default_value_t = 600.0)]
    tn: f64,
    /// Sub-samples per mechanisation update (1-5).
    #[arg(long, default_value_t = 1)]
    subsamples: usize,
    /// Declare `aligned` after this alignment time, s.
    #[arg(long, default_value_t = 300.0)]
    aligned_after: f64,
    /// `trad` and `oba`: fit apparent velocities or apparent positions.
    #[arg(long, value_enum, default_value_t = DomainArg::Velocity)]
    domain: DomainArg,
    /// `akf`: first reconstructed vector at the initial time, at t2/2, or the current specific force.
    #[arg(long, value_enum, default_value_t = FirstArg::Initial)]
    akf_first: FirstArg,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum DomainArg {
    Velocity,
    Position,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum FirstArg {
    Initial,
    Half,
    Current,
}

/// The samples of a CSV file or, recognised by its magic bytes, a `sensor-replay` recording.
fn samples(path: &Path) -> anyhow::Result<Box<dyn Iterator<Item = anyhow::Result<ImuSample>>>> {
    let open = || File::open(path).with_context(|| format!("opening {}", path.display()));
    let mut magic = [0u8; 8];
    let is_recording = open()?.read_exact(&mut magic).is_ok() && magic == recording::MAGIC;
    if is_recording {
        let reader = recording::ImuRecordingReader::new(open()?)
            .with_context(|| format!("reading {}", path.display()))?;
        Ok(Box::new(reader.map(|r| Ok(r?.to_sample()?))))
    } else {
        let reader = ImuCsvReader::new(BufReader::new(open()?))
            .with_context(|| format!("reading {}", path.display()))?;
        Ok(Box::new(reader.map(|r| Ok(r?))))
    }
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let opts = MethodOptions {
        latitude: a.latitude.to_radians(),
        height: a.height,
        tn: a.tn,
        subsamples: a.subsamples,
        domain: match a.domain {
            DomainArg::Velocity => Domain::Velocity,
            DomainArg::Position => Domain::Position,
        },
        akf_first: match a.akf_first {
            FirstArg::Initial => FirstVector::Initial,
            FirstArg::Half => FirstVector::Half,
            FirstArg::Current => FirstVector::Current,
        },
        ..MethodOptions::default()
    };
    let mut aligner = build(&a.method, &opts)?;
    let policy = AlignedPolicy {
        after_s: a.aligned_after,
        ..AlignedPolicy::default()
    };
    let mut writer = match &a.output {
        Some(p) => Some(AttitudeWriter::new(BufWriter::new(
            File::create(p).with_context(|| format!("creating {}", p.display()))?,
        ))?),
        None => None,
    };
    let (mut aligned, mut next_row, mut n, mut last) = (false, f64::NEG_INFINITY, 0u64, None);
    for sample in samples(&a.input)? {
        let sample = sample.with_context(|| format!("reading {}", a.input.display()))?;
        aligner
            .push(&sample)
            .with_context(|| format!("sample at t = {} s", sample.t))?;
        n += 1;
        let Some(e) = aligner.estimate() else {
            continue;
        };
        let state = policy.state(Some(&e), aligned);
        aligned = state == sins_align::lifecycle::AlignState::Aligned;
        if let Some(w) = writer.as_mut() {
            if e.t >= next_row {
                w.write(sample.t, &e, state)?;
                if a.interval > 0.0 {
                    next_row = ((e.t / a.interval).floor() + 1.0) * a.interval;
                }
            }
        }
        last = Some((e, state));
    }
    if let Some(w) = writer {
        w.finish()?.flush()?;
    }
    let (e, state) = last.context("no estimate: the input is shorter than the start time (5 s)")?;
    let att = dcm_to_euler(&e.c_b_to_n).map(f64::to_degrees);
    let s = e.sigma.map(f64::to_degrees);
    println!(
        "method {} samples {n} t {:.3} s state {}",
        aligner.name(),
        e.t,
        state.as_str()
    );
    println!(
        "pitch {:.6} deg  roll {:.6} deg  yaw {:.6} deg  heading {:.6} deg",
        att[0],
        att[1],
        att[2],
        heading(att[2].to_radians()).to_degrees()
    );
    println!(
        "1-sigma pitch {:.2e} deg  roll {:.2e} deg  yaw {:.2e} deg",
        s[0], s[1], s[2]
    );
    Ok(())
}
