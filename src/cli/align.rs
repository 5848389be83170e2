//! `sins-align align`: the input policy, the method and the lifecycle of the library on a file, the
//! way `alignd` runs them on a stream, so the same records give the same rows.

use anyhow::{bail, Context};
use sins_align::config::AlignmentConfig;
use sins_align::frames::{BodyFrame, NavFrame};
use sins_align::identification::{Domain, FirstVector};
use sins_align::io::recording::ImuRecord;
use sins_align::io::{refuse_same_file, AtomicFile};
use sins_align::io::{AccelUnit, GyroUnit, ImuConvention, ImuFile, ImuFormat};
use sins_align::io::{AttitudeWriter, ImuCsvChunks};
use sins_align::lifecycle::AlignState;
use sins_align::ranges::{HEIGHT_M, LATITUDE_DEG, RATE_HZ, TIME_S, TN_S};
use sins_align::session::Session;
use sins_align::{Estimate, MethodConfig};
use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};

#[derive(clap::Args)]
pub struct Args {
    /// IMU file: CSV, PSINS `[wm vm t]` matrix, PSINS compact log (.imu) or a sensor-replay
    /// recording (.bin); see README, "File formats".
    #[arg(long)]
    input: PathBuf,
    /// The input's format (default: detected: the recording magic is bin, a PSINS SIMU comment
    /// or six numbers on the first data line psins-imu, another line of numbers psins, else csv).
    #[arg(long, value_name = "csv|psins|psins-imu|bin")]
    format: Option<ImuFormat>,
    /// The axes the IMU's gyro and accelerometer columns are logged in (csv, psins, psins-imu).
    #[arg(long, value_name = "rfu|frd|flu", default_value = "rfu")]
    body_frame: BodyFrame,
    /// The gyro columns' unit (csv, psins); for increments the same unit times s: rad/s = rad,
    /// deg/s = deg, deg/h = arcsec.
    #[arg(long, value_name = "rad/s|deg/s|deg/h", default_value = "rad/s")]
    gyro_unit: GyroUnit,
    /// The accelerometer columns' unit (csv, psins), g = 9.80665 m/s²; for increments the same
    /// unit times s (m/s, g·s).
    #[arg(long, value_name = "m/s2|g", default_value = "m/s2")]
    accel_unit: AccelUnit,
    /// The navigation frame of the attitude CSV: enu (PSINS pitch, roll, yaw, heading; q_b^n
    /// for an RFU body) or ned (aerospace roll, pitch, heading; q_b^ned for an FRD body).
    #[arg(long, value_name = "enu|ned", default_value = "enu")]
    nav_frame: NavFrame,
    /// Configuration: the TOML of `alignd run --config` ([site], [sensor], [mechanisation],
    /// [method], [aligned], [input], [plausibility]; alignd's own sections are skipped). Flags
    /// override it.
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    #[arg(long, value_name = "DEG", allow_hyphen_values = true, value_parser = LATITUDE_DEG.parser(),
          help = LATITUDE_DEG.help("Latitude of the site, deg north; required unless the configuration or the file (a CSV or psins comment `latitude_deg=`, a PSINS compact log's or a recording's header) gives it"))]
    latitude: Option<f64>,
    #[arg(long, value_name = "M", allow_hyphen_values = true, value_parser = HEIGHT_M.parser(),
          help = HEIGHT_M.help("Height of the site, m (default: the file's, else 0)"))]
    height: Option<f64>,
    /// Use --latitude/--height/--rate (or the configuration's site and rate) even where the file
    /// carries another site or rate.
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
          help = TIME_S.help("Declare `aligned` after this alignment time, s (default 600; the σ rule of [aligned] sigma_factor usually aligns sooner)"))]
    aligned_after: Option<f64>,
    /// `trad` and `oba`: fit apparent velocities or apparent positions.
    #[arg(long, value_enum)]
    domain: Option<DomainArg>,
    /// `rls` and `akf`: first reconstructed vector at the initial time (the paper's t1 → 0), at t2/2 (both methods' default), or the current specific force.
    #[arg(long, value_enum, alias = "akf-first")]
    first: Option<FirstArg>,
    /// Exit 1 if any record was rejected, a gap bridged or the alignment restarted.
    #[arg(long)]
    strict: bool,
    /// Threads of the staged pipeline on a CSV file (parsing, the alignment, formatting the
    /// attitude rows); the output is the same for every count (default: the cores available).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u16).range(1..=256))]
    threads: Option<u16>,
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

/// An opened input: records streamed one by one (a recording, a PSINS file), or a CSV file read
/// in chunks, to be parsed on several threads, in the convention its columns are logged in.
enum Input {
    Records(Records),
    Csv(Box<ImuCsvChunks<BufReader<File>>>),
}

/// The records of the input in its format (`--format`, else detected), converted at the reader
/// from `--body-frame`, `--gyro-unit` and `--accel-unit` to body RFU, SI.
fn open_input(a: &Args) -> anyhow::Result<(Input, FileSite)> {
    let path = &a.input;
    let name = path.display().to_string();
    let convention = ImuConvention {
        body_frame: a.body_frame,
        gyro_unit: a.gyro_unit,
        accel_unit: a.accel_unit,
    };
    let (format, detected) = match a.format {
        Some(f) => (f, false),
        None => (
            ImuFormat::detect_file(path).with_context(|| format!("opening {name}"))?,
            true,
        ),
    };
    if format == ImuFormat::Csv {
        let file = File::open(path).with_context(|| format!("opening {name}"))?;
        let csv = ImuCsvChunks::new(BufReader::new(file))
            .with_context(|| format!("reading {name}"))?
            .with_convention(convention);
        let m = csv.metadata();
        let site = FileSite {
            latitude_deg: m.latitude_deg,
            height_m: m.height_m,
            rate_hz: m.rate_hz,
        };
        return Ok((Input::Csv(Box::new(csv)), site));
    }
    let how = format.describe(detected);
    let file = ImuFile::open(path, Some(format), convention)
        .with_context(|| format!("reading {name} as {how}"))?;
    let m = file.metadata;
    let site = FileSite {
        latitude_deg: m.latitude_deg,
        height_m: m.height_m,
        rate_hz: m.rate_hz,
    };
    let records = file
        .records
        .map(move |r| r.with_context(|| format!("reading {name} as {how}")));
    Ok((Input::Records(Box::new(records)), site))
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
    let given_rate = a.rate.or(config.input.rate_hz);
    if let (false, Some(given), Some(found)) = (a.override_site, given_rate, file.rate_hz) {
        // Rates from an interval in ms (a PSINS header) are equal to rounding only.
        if (given - found).abs() > 1e-9 * found {
            bail!(
                "{} says the rate is {found} Hz, but {given} Hz was given; \
                 pass --override-site to use {given} Hz",
                a.input.display()
            );
        }
    }
    config.site.latitude_deg = given_latitude.or(file.latitude_deg);
    config.site.height_m = given_height.or(file.height_m);
    config.input.rate_hz = given_rate.or(file.rate_hz);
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

/// One line of the attitude CSV.
#[derive(Debug, Clone, Copy)]
enum Line {
    /// An estimate at sensor time `t`, s.
    Estimate(f64, Estimate, AlignState),
    /// The `fault` row of a sample without an estimate at sensor time `t`, s.
    Fault(f64),
}

impl Line {
    fn write<W: std::io::Write>(&self, w: &mut AttitudeWriter<W>) -> std::io::Result<()> {
        match self {
            Line::Estimate(t, e, state) => w.write(*t, e, *state),
            Line::Fault(t) => w.write_fault(*t),
        }
    }
}

/// Which answers become rows: one per update (or per `interval` of data), fault rows always.
struct Rows {
    wanted: bool,
    interval: f64,
    next: f64,
}

impl Rows {
    fn answer(&mut self, t: f64, estimate: Option<&Estimate>, state: AlignState) -> Option<Line> {
        if !self.wanted {
            return None;
        }
        match estimate {
            Some(e) if e.t >= self.next => {
                if self.interval > 0.0 {
                    self.next = ((e.t / self.interval).floor() + 1.0) * self.interval;
                }
                Some(Line::Estimate(t, *e, state))
            }
            Some(_) => None,
            None if state == AlignState::Fault => Some(Line::Fault(t)),
            None => None,
        }
    }

    fn restart(&mut self) {
        self.next = f64::NEG_INFINITY;
    }
}

/// The sequential heart of `align`, record by record: the library's [`Session`] (the input
/// policy, the method, the lifecycle, exactly as alignd runs them on a stream) and the choice
/// of rows.
struct Alignment {
    session: Session,
    rows: Rows,
}

impl Alignment {
    fn new(config: &AlignmentConfig, a: &Args) -> anyhow::Result<Alignment> {
        Ok(Alignment {
            session: Session::new(config)?,
            rows: Rows {
                wanted: a.output.is_some(),
                interval: a.interval,
                next: f64::NEG_INFINITY,
            },
        })
    }

    /// One record; its row, if any, goes to `out`.
    fn record(
        &mut self,
        record: &ImuRecord,
        out: &mut impl FnMut(Line) -> anyhow::Result<()>,
    ) -> anyhow::Result<()> {
        let Some(answer) = self.session.record(record)? else {
            return Ok(());
        };
        if answer.restarted {
            self.rows.restart();
        }
        if let Some(line) = self
            .rows
            .answer(answer.t, answer.estimate.as_ref(), answer.state)
        {
            out(line)?;
        }
        Ok(())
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
    let (input, file_site) = open_input(&a)?;
    let config = configure(&a, &file_site)?;
    let mut output = match &a.output {
        Some(p) => {
            Some(AtomicFile::create(p).with_context(|| format!("creating {}", p.display()))?)
        }
        None => None,
    };
    let mut alignment = Alignment::new(&config, &a)?;
    let threads = match a.threads {
        Some(n) => usize::from(n),
        None => std::thread::available_parallelism().map_or(1, usize::from),
    };
    let mut writer = match output.as_mut() {
        Some(file) => Some(AttitudeWriter::in_frame(file, a.nav_frame)?),
        None => None,
    };
    match input {
        Input::Records(records) => {
            for record in records {
                alignment.record(&record?, &mut |line| {
                    if let Some(w) = writer.as_mut() {
                        line.write(w)?;
                    }
                    Ok(())
                })?;
            }
        }
        Input::Csv(csv) => {
            // The header is written; the staged pipeline appends the rows, formatted apart.
            let rows = writer.take().map(AttitudeWriter::finish).transpose()?;
            staged::run(*csv, &a.input, threads, &mut alignment, rows, a.nav_frame)?;
        }
    }
    let mut session = alignment.session;
    session.end_bursts();
    let counters = session.counters();
    if counters.eventful() {
        eprintln!(
            "sins-align align: {}: {}",
            a.input.display(),
            counters.summary()
        );
    }
    if let Some(hint) = counters.interval_hint() {
        eprintln!("sins-align align: {}: {hint}", a.input.display());
    }
    if counters.accepted == 0 && counters.received > 0 {
        bail!(
            "every record of {} was rejected ({}); see README, \"Failure behaviour\"",
            a.input.display(),
            counters.summary()
        );
    }
    let (e, state) = session.last().with_context(|| {
        format!(
            "no estimate: {} holds less than the start time ({} s) of data after its last restart",
            a.input.display(),
            config.mechanisation.start_s
        )
    })?;
    if let Some(f) = session.finding() {
        bail!(
            "{}: the data do not fit a moored IMU (every answer from then on is `fault`): {f}",
            a.input.display()
        );
    }
    if a.strict && counters.eventful() {
        bail!("--strict: the input was not clean ({})", counters.summary());
    }
    if let Some(file) = output.take() {
        file.commit().with_context(|| {
            format!(
                "writing {}",
                a.output.as_deref().unwrap_or(Path::new("")).display()
            )
        })?;
    }
    let angles = e.angles();
    println!(
        "method {} samples {} t {:.3} s (alignment time {:.3} s) state {}",
        session.method_name(),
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

/// `align` on a CSV file with several threads: the file is read in chunks of whole lines, and
/// each thread takes whatever is most urgent next:
///
/// 1. the alignment of the next parsed chunk, in file order (the interval rule, the input
///    policy, the method, the lifecycle: [`Alignment::record`], sequential by nature, so one
///    thread at a time);
/// 2. formatting the attitude rows of an aligned chunk, then writing every formatted chunk
///    that is next in file order;
/// 3. reading the next chunk (in file order, one thread at a time) and parsing it, at most a
///    window of chunks ahead of the alignment.
///
/// So parsing, the alignment and formatting overlap, the chunks' parsing and formatting run on
/// every thread, and the records, the rows and their order are those of one thread. Memory is
/// bounded whatever the file's length: the window's chunks, their buffers reused.
mod staged {
    use super::{Alignment, Line};
    use anyhow::Context;
    use sins_align::frames::NavFrame;
    use sins_align::io::{AtomicFile, AttitudeWriter, CsvRows, ImuCsvChunks};
    use std::collections::BTreeMap;
    use std::io::{BufRead, Write};
    use std::path::Path;
    use std::sync::{Condvar, Mutex, MutexGuard, PoisonError};

    /// Bytes of CSV per chunk, about: enough rows (~7 000) that taking a task costs nothing
    /// beside it, small enough that every thread starts at once and the alignment never waits
    /// long for the next chunk.
    const CHUNK_BYTES: usize = 1 << 20;

    /// Chunks parsed ahead of the alignment, per thread.
    const AHEAD_PER_THREAD: usize = 4;

    /// A task a thread took.
    enum Task {
        Parse,
        Align(usize, CsvRows),
        Format(usize, Vec<Line>),
    }

    /// What the threads share, under one lock (taken once per chunk-sized task).
    struct Board {
        /// Chunks in the file, known once the reader has reached its end.
        chunks: Option<usize>,
        ahead: usize,
        /// Parse tasks taken.
        parsing: usize,
        /// Parsed chunks waiting for the alignment, by index.
        parsed: BTreeMap<usize, CsvRows>,
        next_align: usize,
        aligning: bool,
        to_format: Vec<(usize, Vec<Line>)>,
        /// Formatted rows waiting to be written in order, by index (text from `from` on).
        formatted: BTreeMap<usize, (Vec<u8>, usize)>,
        next_write: usize,
        /// Buffers of chunks parsed, of lines formatted and of rows written, for the next ones.
        spare_chunks: Vec<Vec<u8>>,
        spare_lines: Vec<Vec<Line>>,
        spare_rows: Vec<Vec<u8>>,
        /// The first failure; every thread stops.
        failed: Option<anyhow::Error>,
    }

    impl Board {
        /// The most urgent task, `None` when there is nothing to do now.
        fn take(&mut self) -> Option<Task> {
            if !self.aligning {
                if let Some(rows) = self.parsed.remove(&self.next_align) {
                    self.aligning = true;
                    return Some(Task::Align(self.next_align, rows));
                }
            }
            if let Some((k, lines)) = self.to_format.pop() {
                return Some(Task::Format(k, lines));
            }
            if self.chunks.is_none() && self.parsing < self.next_align + self.ahead {
                self.parsing += 1;
                return Some(Task::Parse);
            }
            None
        }

        /// Every chunk aligned and written, or a failure.
        fn done(&self) -> bool {
            self.failed.is_some() || self.chunks == Some(self.next_write)
        }
    }

    fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
        m.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Runs `alignment` over the records of the CSV file `csv` (read from `path`) on `threads`
    /// threads, appending the attitude rows (formatted exactly as [`AttitudeWriter`] does in
    /// `frame`) to `rows`, whose header is written.
    pub(super) fn run<R: BufRead + Send>(
        csv: ImuCsvChunks<R>,
        path: &Path,
        threads: usize,
        alignment: &mut Alignment,
        rows: Option<&mut AtomicFile>,
        frame: NavFrame,
    ) -> anyhow::Result<()> {
        let name = path.display();
        let (parser, mut intervals) = (csv.parser(), csv.intervals());
        let wanted = rows.is_some();
        let header = AttitudeWriter::in_frame(Vec::new(), frame)?.finish()?.len();
        // The reader and the number of chunks it has read.
        let reader = Mutex::new((csv, 0));
        // The sequential part: records of a parsed chunk, in order, then the method on each.
        let mut records = Vec::new();
        let align = Mutex::new(|parsed, lines: &mut Vec<Line>| -> anyhow::Result<()> {
            records.clear();
            let read = intervals.records(parsed, &mut records);
            for record in &records {
                alignment.record(record, &mut |line| {
                    lines.push(line);
                    Ok(())
                })?;
            }
            read.with_context(|| format!("reading {name}"))
        });
        let output = Mutex::new(rows);
        let board = Mutex::new(Board {
            chunks: None,
            ahead: AHEAD_PER_THREAD * threads,
            parsing: 0,
            parsed: BTreeMap::new(),
            next_align: 0,
            aligning: false,
            to_format: Vec::new(),
            formatted: BTreeMap::new(),
            next_write: 0,
            spare_chunks: Vec::new(),
            spare_lines: Vec::new(),
            spare_rows: Vec::new(),
            failed: None,
        });
        let wake = Condvar::new();
        let work = || loop {
            let task = {
                let mut b = lock(&board);
                loop {
                    if b.done() {
                        return;
                    }
                    match b.take() {
                        Some(task) => break task,
                        None => b = wake.wait(b).unwrap_or_else(PoisonError::into_inner),
                    }
                }
            };
            let result = match task {
                Task::Parse => {
                    let mut chunk = lock(&board).spare_chunks.pop().unwrap_or_default();
                    let read = {
                        let mut r = lock(&reader);
                        let (csv, count) = &mut *r;
                        let k = *count;
                        let more = csv.next_chunk(&mut chunk, CHUNK_BYTES);
                        *count += usize::from(matches!(more, Ok(true)));
                        more.map(|more| (k, more))
                    };
                    match read {
                        Ok((k, true)) => {
                            let parsed = parser.parse(&chunk);
                            let mut b = lock(&board);
                            b.parsed.insert(k, parsed);
                            b.spare_chunks.push(chunk);
                            Ok(())
                        }
                        Ok((k, false)) => {
                            lock(&board).chunks = Some(k);
                            Ok(())
                        }
                        Err(e) => Err(anyhow::Error::new(e).context(format!("reading {name}"))),
                    }
                }
                Task::Align(k, parsed) => {
                    let mut lines = lock(&board).spare_lines.pop().unwrap_or_default();
                    let result = (*lock(&align))(parsed, &mut lines);
                    let mut b = lock(&board);
                    b.aligning = false;
                    b.next_align += 1;
                    if wanted {
                        b.to_format.push((k, lines));
                    } else {
                        b.formatted.insert(k, (Vec::new(), 0));
                        b.spare_lines.push(lines);
                    }
                    drop(b);
                    result.and_then(|()| write_ready(&board, &output))
                }
                Task::Format(k, mut lines) => {
                    let text = lock(&board).spare_rows.pop().unwrap_or_default();
                    format(text, &lines, frame).and_then(|text| {
                        lines.clear();
                        let mut b = lock(&board);
                        b.formatted.insert(k, (text, header));
                        b.spare_lines.push(lines);
                        drop(b);
                        write_ready(&board, &output)
                    })
                }
            };
            let mut b = lock(&board);
            if let Err(e) = result {
                b.failed.get_or_insert(e);
            }
            drop(b);
            wake.notify_all();
        };
        std::thread::scope(|scope| {
            for _ in 1..threads {
                scope.spawn(work);
            }
            work();
        });
        let board = board.into_inner().unwrap_or_else(PoisonError::into_inner);
        if let Some(e) = board.failed {
            return Err(e);
        }
        intervals
            .finish()
            .with_context(|| format!("reading {name}"))
    }

    /// `lines` as [`AttitudeWriter`] writes them in `frame`, into `text` (cleared first, its
    /// capacity reused), after the writer's header.
    fn format(mut text: Vec<u8>, lines: &[Line], frame: NavFrame) -> anyhow::Result<Vec<u8>> {
        text.clear();
        let mut w = AttitudeWriter::in_frame(text, frame)?;
        for line in lines {
            line.write(&mut w)?;
        }
        Ok(w.finish()?)
    }

    /// Writes every formatted chunk that is next in file order; one writer at a time.
    fn write_ready(
        board: &Mutex<Board>,
        output: &Mutex<Option<&mut AtomicFile>>,
    ) -> anyhow::Result<()> {
        let mut out = lock(output);
        loop {
            let (text, from) = {
                let mut b = lock(board);
                let k = b.next_write;
                match b.formatted.remove(&k) {
                    Some(text) => {
                        b.next_write += 1;
                        text
                    }
                    None => return Ok(()),
                }
            };
            if let Some(file) = out.as_mut() {
                file.write_all(&text[from..])?;
            }
            lock(board).spare_rows.push(text);
        }
    }
}
