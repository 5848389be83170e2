//! `sins-align align`: the input policy, the method and the lifecycle of the library on a file, the
//! way `alignd` runs them on a stream, so the same records give the same rows.

use anyhow::{bail, Context};
use sins_align::config::AlignmentConfig;
use sins_align::identification::{Domain, FirstVector};
use sins_align::input::{InputPolicy, RestartCause, Verdict};
use sins_align::io::recording::{self, ImuRecord};
use sins_align::io::{refuse_same_file, AtomicFile};
use sins_align::io::{AttitudeWriter, ImuCsvReader};
use sins_align::lifecycle::{AlignState, Lifecycle};
use sins_align::ranges::{HEIGHT_M, LATITUDE_DEG, RATE_HZ, TIME_S, TN_S};
use sins_align::{Aligner, Estimate, MethodConfig};
use std::fs::File;
use std::io::{BufReader, Read};
use std::path::{Path, PathBuf};

#[derive(clap::Args)]
pub struct Args {
    /// IMU file: CSV (see README) or a sensor-replay recording (.bin).
    #[arg(long)]
    input: PathBuf,
    /// Configuration: the TOML of `alignd run --config` ([site], [sensor], [mechanisation],
    /// [method], [aligned], [input], [plausibility]; alignd's own sections are skipped). Flags
    /// override it.
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    #[arg(long, value_name = "DEG", allow_hyphen_values = true, value_parser = LATITUDE_DEG.parser(),
          help = LATITUDE_DEG.help("Latitude of the site, deg north; required unless the configuration or the file (a CSV comment `latitude_deg=`, a recording's header) gives it"))]
    latitude: Option<f64>,
    #[arg(long, value_name = "M", allow_hyphen_values = true, value_parser = HEIGHT_M.parser(),
          help = HEIGHT_M.help("Height of the site, m (default: the file's, else 0)"))]
    height: Option<f64>,
    /// Use --latitude/--height (or the configuration's site) even where the file carries another site.
    #[arg(long)]
    override_site: bool,
    #[arg(long, value_name = "HZ", value_parser = RATE_HZ.parser(),
          help = RATE_HZ.help("IMU rate, Hz (default: the configuration's, the file's header, else learned from the first records)"))]
    rate: Option<f64>,
    /// Method (see `sins-align methods`; default: the configuration's, else pkf).
    #[arg(long)]
    method: Option<String>,
    /// Attitude CSV to write (default: none, only the final attitude is printed). Written to a
    /// temporary file beside it and renamed on success; it may not name the input.
    #[arg(long)]
    output: Option<PathBuf>,
    #[arg(long, default_value_t = 0.0, value_parser = TIME_S.parser(),
          help = TIME_S.help("Write a row every this many seconds of data (0 = every update)"))]
    interval: f64,
    #[arg(long, value_parser = TN_S.parser(),
          help = TN_S.help("rls, akf, pkf: normalising time of the identification models, s"))]
    tn: Option<f64>,
    /// Sub-samples per mechanisation update (1-5).
    #[arg(long, value_parser = clap::value_parser!(u8).range(1..=5))]
    subsamples: Option<u8>,
    #[arg(long, value_parser = TIME_S.parser(),
          help = TIME_S.help("Declare `aligned` after this alignment time, s (default 300)"))]
    aligned_after: Option<f64>,
    /// `trad` and `oba`: fit apparent velocities or apparent positions.
    #[arg(long, value_enum)]
    domain: Option<DomainArg>,
    /// `rls` and `akf`: first reconstructed vector at the initial time, at t2/2, or the current specific force.
    #[arg(long, value_enum, alias = "akf-first")]
    first: Option<FirstArg>,
    /// Exit 1 if any record was rejected, a gap bridged or the alignment restarted.
    #[arg(long)]
    strict: bool,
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

/// What a file says about where and how it was recorded.
#[derive(Debug, Default)]
struct FileSite {
    latitude_deg: Option<f64>,
    height_m: Option<f64>,
    rate_hz: Option<f64>,
}

type Records = Box<dyn Iterator<Item = anyhow::Result<ImuRecord>>>;

/// The records of a CSV file or, recognised by its magic bytes, a `sensor-replay` recording.
fn records(path: &Path) -> anyhow::Result<(Records, FileSite)> {
    let open = || File::open(path).with_context(|| format!("opening {}", path.display()));
    let mut magic = [0u8; 8];
    let is_recording = open()?.read_exact(&mut magic).is_ok() && magic == recording::MAGIC;
    let name = path.display().to_string();
    if is_recording {
        let reader = recording::ImuRecordingReader::new(BufReader::new(open()?))
            .with_context(|| format!("reading {name}"))?;
        let h = reader.header();
        // A recording made without a site (`sensor-replay record` without --latitude) says NaN.
        let known = |v: f64| v.is_finite().then_some(v);
        let site = FileSite {
            latitude_deg: known(h.site.latitude_deg),
            height_m: known(h.site.height_m),
            rate_hz: known(h.rate_hz).filter(|r| *r > 0.0),
        };
        let records = reader.map(move |r| r.with_context(|| format!("reading {name}")));
        Ok((Box::new(records), site))
    } else {
        let reader = ImuCsvReader::new(BufReader::new(open()?))
            .with_context(|| format!("reading {name}"))?;
        let m = reader.metadata();
        let site = FileSite {
            latitude_deg: m.latitude_deg,
            height_m: m.height_m,
            rate_hz: m.rate_hz,
        };
        let records = reader.map(move |r| r.with_context(|| format!("reading {name}")));
        Ok((Box::new(records), site))
    }
}

/// The configuration: the file (or the defaults), the file's site and rate, then the flags.
fn configure(a: &Args, file: &FileSite) -> anyhow::Result<AlignmentConfig> {
    let mut config = match &a.config {
        Some(path) => AlignmentConfig::from_file(path)?,
        None => AlignmentConfig::default(),
    };
    let given_latitude = a.latitude.or(config.site.latitude_deg);
    let given_height = a.height.or(config.site.height_m);
    if !a.override_site {
        for (what, given, found, unit) in [
            ("latitude", given_latitude, file.latitude_deg, "deg"),
            ("height", given_height, file.height_m, "m"),
        ] {
            if let (Some(given), Some(found)) = (given, found) {
                if (given - found).abs() > 1e-6 {
                    bail!(
                        "{} says the {what} is {found} {unit}, but {given} {unit} was given; \
                         pass --override-site to use {given} {unit}",
                        a.input.display()
                    );
                }
            }
        }
    }
    config.site.latitude_deg = given_latitude.or(file.latitude_deg);
    config.site.height_m = given_height.or(file.height_m);
    if let Some(rate) = a.rate {
        config.input.rate_hz = Some(rate);
    } else if config.input.rate_hz.is_none() {
        config.input.rate_hz = file.rate_hz;
    }
    if let Some(name) = &a.method {
        if name != config.method.name() {
            config.method = MethodConfig::by_name(name)?;
        }
    }
    if let Some(n) = a.subsamples {
        config.mechanisation.subsamples = n.into();
    }
    if let Some(after) = a.aligned_after {
        config.aligned.after_s = after;
    }
    let method = config.method.name();
    if let Some(tn) = a.tn {
        match &mut config.method {
            MethodConfig::Rls(c) => c.tn = tn,
            MethodConfig::Akf(c) => c.tn = tn,
            MethodConfig::Pkf(c) => c.tn = tn,
            _ => bail!("--tn applies to rls, akf and pkf, not {method}"),
        }
    }
    if let Some(d) = a.domain {
        let domain = match d {
            DomainArg::Velocity => Domain::Velocity,
            DomainArg::Position => Domain::Position,
        };
        match &mut config.method {
            MethodConfig::Trad(c) => c.domain = domain,
            MethodConfig::Oba(c) => c.domain = domain,
            _ => bail!("--domain applies to trad and oba, not {method}"),
        }
    }
    if let Some(f) = a.first {
        let first = match f {
            FirstArg::Initial => FirstVector::Initial,
            FirstArg::Half => FirstVector::Half,
            FirstArg::Current => FirstVector::Current,
        };
        match &mut config.method {
            MethodConfig::Rls(c) => c.first = first,
            MethodConfig::Akf(c) => c.first = first,
            _ => bail!("--first applies to rls and akf, not {method}"),
        }
    }
    config.validate()?;
    Ok(config)
}

/// One row of the attitude CSV per update (or per `interval` of data), fault rows always.
struct Rows {
    writer: Option<AttitudeWriter<AtomicFile>>,
    interval: f64,
    next: f64,
}

impl Rows {
    fn answer(
        &mut self,
        t: f64,
        estimate: Option<&Estimate>,
        state: AlignState,
    ) -> anyhow::Result<()> {
        let Some(w) = self.writer.as_mut() else {
            return Ok(());
        };
        match estimate {
            Some(e) if e.t >= self.next => {
                w.write(t, e, state)?;
                if self.interval > 0.0 {
                    self.next = ((e.t / self.interval).floor() + 1.0) * self.interval;
                }
            }
            Some(_) => {}
            None if state == AlignState::Fault => w.write_fault(t)?,
            None => {}
        }
        Ok(())
    }

    fn restart(&mut self) {
        self.next = f64::NEG_INFINITY;
    }
}

pub fn run(a: Args) -> anyhow::Result<()> {
    // The arguments first, before any file is opened.
    if let Some(name) = &a.method {
        MethodConfig::by_name(name)?;
    }
    if let Some(output) = &a.output {
        refuse_same_file(&a.input, output)?;
    }
    let (records, file_site) = records(&a.input)?;
    let config = configure(&a, &file_site)?;
    let mut aligner = config.build()?;
    let mut policy = InputPolicy::new(&config.input);
    let mut lifecycle = Lifecycle::new(config.aligned);
    let mut rows = Rows {
        writer: match &a.output {
            Some(p) => Some(AttitudeWriter::new(
                AtomicFile::create(p).with_context(|| format!("creating {}", p.display()))?,
            )?),
            None => None,
        },
        interval: a.interval,
        next: f64::NEG_INFINITY,
    };
    let mut last = None;
    // What the plausibility monitor found in the current alignment.
    let mut finding = None;
    for record in records {
        let record = record?;
        let Verdict::Accept { sample, restart } = policy.check(&record) else {
            continue;
        };
        let mut restart = restart;
        if restart.is_none() {
            if let Err(e) = aligner.push(&sample) {
                restart = Some(RestartCause::Mechanisation(e));
            }
        }
        let estimate = match restart {
            // As alignd: a restart before the sample rebuilds the method, which takes the sample;
            // a sample the mechanisation refused is answered without an estimate and the new
            // alignment starts at the next one.
            Some(cause @ RestartCause::Mechanisation(_)) => {
                aligner = config.build()?;
                lifecycle.restart(cause);
                rows.restart();
                finding = None;
                last = None;
                None
            }
            Some(cause) => {
                aligner = config.build()?;
                lifecycle.restart(cause);
                rows.restart();
                finding = None;
                last = None;
                aligner
                    .push(&sample)
                    .with_context(|| format!("record {} at t = {} s", record.seq, sample.t))?;
                aligner.estimate()
            }
            None => aligner.estimate(),
        };
        if let (None, Some(f)) = (finding, aligner.finding()) {
            finding = Some(*f);
            lifecycle.implausible();
        }
        let state = lifecycle.answer(estimate.as_ref());
        rows.answer(sample.t, estimate.as_ref(), state)?;
        if let Some(e) = estimate {
            last = Some((e, state));
        }
    }
    policy.end_bursts();
    let counters = policy.counters();
    if counters.eventful() {
        eprintln!(
            "sins-align align: {}: {}",
            a.input.display(),
            counters.summary()
        );
    }
    if counters.accepted == 0 && counters.received > 0 {
        bail!(
            "every record of {} was rejected ({}); see README, \"Failure behaviour\"",
            a.input.display(),
            counters.summary()
        );
    }
    let (e, state) = last.with_context(|| {
        format!(
            "no estimate: {} holds less than the start time ({} s) of data after its last restart",
            a.input.display(),
            config.mechanisation.start_s
        )
    })?;
    if let Some(f) = finding {
        bail!(
            "{}: the data do not fit a moored IMU (every answer from then on is `fault`): {f}",
            a.input.display()
        );
    }
    if a.strict && counters.eventful() {
        bail!("--strict: the input was not clean ({})", counters.summary());
    }
    if let Some(w) = rows.writer.take() {
        w.finish()?.commit().with_context(|| {
            format!(
                "writing {}",
                a.output.as_deref().unwrap_or(Path::new("")).display()
            )
        })?;
    }
    let angles = e.angles();
    println!(
        "method {} samples {} t {:.3} s (alignment time {:.3} s) state {}",
        aligner.name(),
        counters.accepted,
        e.sample_t,
        e.t,
        state.as_str()
    );
    println!(
        "pitch {:.6} deg  roll {:.6} deg  yaw {:.6} deg  heading {:.6} deg",
        angles.pitch_deg, angles.roll_deg, angles.yaw_deg, angles.heading_deg
    );
    let s = angles.sigma_deg;
    println!(
        "1-sigma pitch {:.2e} deg  roll {:.2e} deg  yaw {:.2e} deg",
        s[0], s[1], s[2]
    );
    Ok(())
}
