//! `sensor-replay record`: capture a live `P/imu` stream into a recording
//! (`sins_align::io::recording`), exactly as it crossed the wire (seq, t_ns, dt_ns, values),
//! so that `sensor-replay play --input FILE.bin` reproduces it.
//!
//! The recording is written under a temporary name and renamed into place when the run ends
//! normally (`--count`, `--duration-s`, SIGINT/SIGTERM); a run that fails leaves no file behind
//! and a previous recording at that path untouched.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::Context;
use sins_align::io::recording::{ImuRecord, ImuRecordingWriter, RecordingHeader, Site, Stream};
use sins_align::io::AtomicFile;
use sins_align_client::{create_node, ImuSubscriber, WaitMode};
use tracing::{info, warn};

use crate::source::WireImu;

/// When to stop (besides SIGINT/SIGTERM).
#[derive(Debug, Clone)]
pub struct Options {
    /// Service prefix P.
    pub prefix: String,
    /// The recording to write.
    pub out: PathBuf,
    /// Stop after this many samples.
    pub count: Option<u64>,
    /// Stop after this long.
    pub duration: Option<Duration>,
    /// Site written into the header.
    pub site: Site,
}

/// What a recording run did.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    /// Samples written.
    pub recorded: u64,
    /// Samples received with another layout version or an unknown kind (not recordable).
    pub skipped: u64,
    /// Samples lost before reaching the recorder (sequence gaps).
    pub lost: u64,
    /// Wall time recorded.
    pub duration: Duration,
}

/// The IMU record of a wire sample, or `None` for a foreign layout or an unknown kind (the
/// daemon's conversion, so a recording holds exactly what alignd would judge).
pub fn to_record(s: &WireImu) -> Option<ImuRecord> {
    alignd::convert::to_record(s).ok()
}

/// The header is written with the first sample, whose `dt_ns` gives the nominal rate; the file
/// appears at its path on [`finish`](Output::finish) only.
struct Output {
    path: PathBuf,
    file: Option<AtomicFile>,
    writer: Option<ImuRecordingWriter<AtomicFile>>,
    sensor: String,
    site: Site,
}

impl Output {
    fn create(path: &Path, sensor: String, site: Site) -> anyhow::Result<Output> {
        let file = AtomicFile::create(path)?;
        Ok(Output {
            path: path.to_owned(),
            file: Some(file),
            writer: None,
            sensor,
            site,
        })
    }

    fn writer(&mut self, rate_hz: f64) -> anyhow::Result<&mut ImuRecordingWriter<AtomicFile>> {
        if let Some(file) = self.file.take() {
            let header =
                RecordingHeader::new(Stream::Imu, rate_hz, self.sensor.clone(), self.site.clone());
            self.writer = Some(
                ImuRecordingWriter::new(file, &header)
                    .with_context(|| format!("writing {}", self.path.display()))?,
            );
        }
        self.writer
            .as_mut()
            .with_context(|| format!("recording {} is already closed", self.path.display()))
    }

    fn write(&mut self, record: &ImuRecord) -> anyhow::Result<()> {
        let rate_hz = 1e9 / record.dt_ns as f64;
        let path = self.path.display().to_string();
        self.writer(rate_hz)?
            .write(record)
            .with_context(|| format!("writing {path}"))
    }

    /// Flushes and renames the recording into place; a recording without samples gets a header
    /// with rate 0 (unknown).
    fn finish(mut self) -> anyhow::Result<()> {
        self.writer(0.0)?;
        if let Some(writer) = self.writer.take() {
            writer
                .finish()
                .with_context(|| format!("closing {}", self.path.display()))?
                .commit()?;
        }
        Ok(())
    }
}

/// Records until `count`, `duration` or SIGINT/SIGTERM.
pub fn record(options: &Options) -> anyhow::Result<Summary> {
    let node = create_node("sensor-replay")?;
    let mut imu = ImuSubscriber::open_with_node(&node, &options.prefix, WaitMode::Event)?;
    let sensor = format!("sensor-replay record {}", imu.service_name());
    let mut output = Output::create(&options.out, sensor, options.site.clone())?;
    info!(service = imu.service_name(), out = %options.out.display(), "recording");
    let start = Instant::now();
    let deadline = options.duration.and_then(|d| start.checked_add(d));
    let mut summary = Summary {
        recorded: 0,
        skipped: 0,
        lost: 0,
        duration: Duration::ZERO,
    };
    while options.count.is_none_or(|n| summary.recorded < n) {
        let timeout = match deadline {
            Some(deadline) => match deadline.checked_duration_since(Instant::now()) {
                Some(left) if !left.is_zero() => left.min(Duration::from_millis(100)),
                _ => break,
            },
            None => Duration::from_millis(100),
        };
        match imu.recv_timeout(timeout) {
            Ok(Some(sample)) => match to_record(&sample) {
                Some(record) => {
                    output.write(&record)?;
                    summary.recorded += 1;
                }
                None => {
                    if summary.skipped == 0 {
                        warn!(
                            seq = sample.seq,
                            layout_version = sample.layout_version,
                            kind = sample.kind,
                            "skipping a sample with an unknown layout or kind"
                        );
                    }
                    summary.skipped += 1;
                }
            },
            Ok(None) => {}
            Err(e) if e.is_interrupted() => break,
            Err(e) => return Err(e.into()),
        }
    }
    summary.duration = start.elapsed();
    summary.lost = imu.lost();
    output.finish()?;
    Ok(summary)
}

#[cfg(test)]
mod tests {
    use super::*;
    use sins_align::io::recording::read_imu_recording;
    use sins_align_client::SampleKind;
    use std::fs::File;

    #[test]
    fn wire_samples_record_exactly_and_foreign_ones_are_skipped() {
        let wire = WireImu::new(
            SampleKind::Increment,
            9,
            50_000_000,
            5_000_000,
            [1e-9, -2.0, 0.5],
            [0.1, 0.2, f64::MIN_POSITIVE],
        );
        let record = to_record(&wire).unwrap();
        assert_eq!(alignd::convert::to_wire(&record), wire);
        let mut foreign = wire;
        foreign.layout_version = 2;
        assert_eq!(to_record(&foreign), None);
        foreign = wire;
        foreign.kind = 5;
        assert_eq!(to_record(&foreign), None);
    }

    #[test]
    fn the_header_takes_the_rate_of_the_first_sample() {
        let dir = std::env::temp_dir().join(format!("sensor-replay-record-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("rec.bin");
        let mut out = Output::create(&path, "test".into(), Site::default()).unwrap();
        let record = to_record(&WireImu::new(
            SampleKind::Rate,
            0,
            10_000_000,
            10_000_000,
            [0.0; 3],
            [0.0; 3],
        ))
        .unwrap();
        out.write(&record).unwrap();
        out.finish().unwrap();
        let (header, records) = read_imu_recording(File::open(&path).unwrap()).unwrap();
        assert_eq!(header.rate_hz, 100.0);
        assert_eq!(records, [record]);

        // A run that ends in an error (the output dropped unfinished) leaves the previous
        // recording as it was, and no temporary file.
        let mut failed = Output::create(&path, "test".into(), Site::default()).unwrap();
        failed.write(&record).unwrap();
        failed.write(&record).unwrap();
        drop(failed);
        let (_, records) = read_imu_recording(File::open(&path).unwrap()).unwrap();
        assert_eq!(records, [record]);
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);

        let empty = dir.join("empty.bin");
        Output::create(&empty, "test".into(), Site::default())
            .unwrap()
            .finish()
            .unwrap();
        let (header, records) = read_imu_recording(File::open(&empty).unwrap()).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!((header.rate_hz, records.len()), (0.0, 0));
    }
}
