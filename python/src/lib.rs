//! `sins_align._native`: the library behind the Python package `sins_align` (whose Python
//! modules give the documented API: keyword arguments, result classes, the streams).
//!
//! - [`align`] runs `sins_align::session::Session`, the code of `sins-align align`, on numpy
//!   arrays. The samples reach it through the library's own IMU CSV reader: the arrays are
//!   written as the CSV text (numbers in Rust's shortest round-trip form, which reads back
//!   bit-identical) a few rows at a time as the reader asks for them, so times are taken to the
//!   nanosecond (`t_ns = round(t · 1e9)`), intervals made and faults judged exactly as from a
//!   file, and the answers are those of `sins-align align --output` with `--interval 0`.
//! - [`simulate`] is `sins-align simulate` into arrays, [`limit`] the theoretical accuracy
//!   limit, [`methods`] the method names.
//! - [`wire_layout`] gives the byte layout of the iceoryx2 wire types from the Rust types
//!   themselves, for the ctypes mirrors of `sins_align.stream` to be checked against.
//!
//! Frames and units are the library's: body RFU (or the `body_frame` given, converted to RFU),
//! navigation ENU, angles in deg, q = q_b^n scalar first, times in s.

use std::io::{BufReader, Read};
use std::path::PathBuf;

use anyhow::Context;
use nalgebra::Vector3;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use sins_align::config::AlignmentConfig;
use sins_align::earth::{Earth, DEG};
use sins_align::frames::BodyFrame;
use sins_align::io::{FormatError, ImuCsvReader, IoError};
use sins_align::lifecycle::AlignState;
use sins_align::session::Session;
use sins_align::sim::{ErrorSpec, Scenario, Simulator};
use sins_align::{MethodConfig, SampleKind};

/// An error chain as one message, raised as `ValueError`.
fn value_error(e: anyhow::Error) -> PyErr {
    PyValueError::new_err(format!("{e:#}"))
}

/// The wire value of a state (`sins_align_client::AlignState`: 0 initialising, 1 coarse,
/// 2 aligned, 3 fault).
fn state_code(state: AlignState) -> u8 {
    match state {
        AlignState::Initialising => 0,
        AlignState::Coarse => 1,
        AlignState::Aligned => 2,
        AlignState::Fault => 3,
    }
}

/// Rows of the IMU CSV made from arrays on demand: the header, then a few rows per refill.
struct CsvSource {
    kind: SampleKind,
    frame: BodyFrame,
    t: Vec<f64>,
    /// n×3, row-major.
    gyro: Vec<f64>,
    /// n×3, row-major.
    accel: Vec<f64>,
    next_row: usize,
    header_written: bool,
    buf: Vec<u8>,
    pos: usize,
}

/// Rows formatted per refill.
const ROWS_PER_REFILL: usize = 256;

impl CsvSource {
    fn refill(&mut self) {
        use std::io::Write;
        self.buf.clear();
        self.pos = 0;
        if !self.header_written {
            self.header_written = true;
            let header = match self.kind {
                SampleKind::Increment => "t,dtx,dty,dtz,dvx,dvy,dvz",
                SampleKind::Rate => "t,gx,gy,gz,ax,ay,az",
            };
            self.buf.extend_from_slice(header.as_bytes());
            self.buf.push(b'\n');
        }
        let end = (self.next_row + ROWS_PER_REFILL).min(self.t.len());
        for k in self.next_row..end {
            let row = |v: &[f64]| Vector3::new(v[3 * k], v[3 * k + 1], v[3 * k + 2]);
            let g = self.frame.to_rfu(row(&self.gyro));
            let a = self.frame.to_rfu(row(&self.accel));
            // Writing to a Vec cannot fail.
            let _ = writeln!(
                self.buf,
                "{},{},{},{},{},{},{}",
                self.t[k], g.x, g.y, g.z, a.x, a.y, a.z
            );
        }
        self.next_row = end;
    }
}

impl Read for CsvSource {
    fn read(&mut self, out: &mut [u8]) -> std::io::Result<usize> {
        if self.pos == self.buf.len() {
            self.refill();
        }
        let n = out.len().min(self.buf.len() - self.pos);
        out[..n].copy_from_slice(&self.buf[self.pos..self.pos + n]);
        self.pos += n;
        Ok(n)
    }
}

/// A reader's error about line L is about sample L − 2 (line 1 is the header).
fn sample_error(e: IoError) -> anyhow::Error {
    match e {
        IoError::Format(FormatError {
            line,
            column,
            message,
        }) => {
            let column = column.map(|c| format!(" ({c})")).unwrap_or_default();
            anyhow::anyhow!("sample {}{column}: {message}", line.saturating_sub(2))
        }
        IoError::Io(e) => anyhow::Error::from(e),
    }
}

/// Where the configuration comes from.
enum ConfigSource {
    None,
    Text(String),
    File(PathBuf),
}

/// The configuration of an `align` call: the TOML (text or file, the daemon's own sections
/// skipped as `--config` does), then the arguments, which override it as the flags do.
fn configure(
    source: ConfigSource,
    latitude_deg: f64,
    height_m: Option<f64>,
    rate_hz: Option<f64>,
    method: Option<&str>,
) -> anyhow::Result<AlignmentConfig> {
    let mut config = match source {
        ConfigSource::None => AlignmentConfig::default(),
        ConfigSource::File(path) => AlignmentConfig::from_file(&path)?,
        ConfigSource::Text(text) => {
            AlignmentConfig::from_toml(&text).context("config (TOML text)")?
        }
    };
    config.site.latitude_deg = Some(latitude_deg);
    if let Some(h) = height_m {
        config.site.height_m = Some(h);
    }
    if let Some(r) = rate_hz {
        config.input.rate_hz = Some(r);
    }
    if let Some(name) = method {
        if name != config.method.name() {
            config.method = MethodConfig::by_name(name)?;
        }
    }
    config.validate()?;
    Ok(config)
}

/// Columns of the attitude rows, as `sins-align align --output` writes them.
#[derive(Default)]
struct Rows {
    t: Vec<f64>,
    /// pitch, roll, yaw, heading per row, deg.
    angles: Vec<f64>,
    /// q_b^n w, x, y, z per row.
    q: Vec<f64>,
    /// 1σ pitch, roll, yaw per row, deg.
    sigma: Vec<f64>,
    state: Vec<u8>,
}

/// What an alignment gave: the rows and the summary.
struct Aligned {
    rows: Rows,
    method: &'static str,
    summary: String,
    received: u64,
    accepted: u64,
    rejected: u64,
    gaps: u64,
    restarts: u32,
    finding: Option<String>,
}

fn run_alignment(config: &AlignmentConfig, source: CsvSource) -> anyhow::Result<Aligned> {
    let mut session = Session::new(config)?;
    let n = source.t.len();
    let reader = ImuCsvReader::new(BufReader::new(source)).map_err(sample_error)?;
    let mut rows = Rows::default();
    rows.t.reserve(n);
    for record in reader {
        let record = record.map_err(sample_error)?;
        let Some(answer) = session.record(&record)? else {
            continue;
        };
        // As `align --output --interval 0`: a row per estimate, and the `fault` row of an
        // answer without one.
        let (angles, q, sigma) = match answer.estimate {
            Some(e) => {
                let a = e.angles();
                (
                    [a.pitch_deg, a.roll_deg, a.yaw_deg, a.heading_deg],
                    a.q_b_n,
                    a.sigma_deg,
                )
            }
            None if answer.state == AlignState::Fault => {
                ([f64::NAN; 4], [f64::NAN; 4], [f64::NAN; 3])
            }
            None => continue,
        };
        rows.t.push(answer.t);
        rows.angles.extend(angles);
        rows.q.extend(q);
        rows.sigma.extend(sigma);
        rows.state.push(state_code(answer.state));
    }
    session.end_bursts();
    let counters = session.counters();
    Ok(Aligned {
        rows,
        method: session.method_name(),
        summary: counters.summary(),
        received: counters.received,
        accepted: counters.accepted,
        rejected: counters.rejected_total(),
        gaps: counters.gaps,
        restarts: session.restarts(),
        finding: session.finding().map(ToString::to_string),
    })
}

/// n×3 float64 array as a row-major vector, its shape checked against `n`.
fn triads(name: &str, a: &PyReadonlyArray2<'_, f64>, n: usize) -> PyResult<Vec<f64>> {
    let a = a.as_array();
    let shape = a.shape();
    if shape != [n, 3] {
        return Err(PyValueError::new_err(format!(
            "{name} has shape {shape:?}; expected ({n}, 3) like t's {n} samples"
        )));
    }
    Ok(a.iter().copied().collect())
}

fn matrix<'py>(py: Python<'py>, data: Vec<f64>, cols: usize) -> PyResult<Bound<'py, PyAny>> {
    let rows = data.len() / cols;
    let a = Array2::from_shape_vec((rows, cols), data)
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    Ok(a.into_pyarray(py).into_any())
}

/// The alignment of samples given as arrays; see `sins_align.align` for the arguments.
#[pyfunction]
#[pyo3(signature = (t, gyro, accel, latitude_deg, height_m, rate_hz, kind, method, config_text, config_path, body_frame))]
#[allow(clippy::too_many_arguments)]
fn align<'py>(
    py: Python<'py>,
    t: PyReadonlyArray1<'py, f64>,
    gyro: PyReadonlyArray2<'py, f64>,
    accel: PyReadonlyArray2<'py, f64>,
    latitude_deg: f64,
    height_m: Option<f64>,
    rate_hz: Option<f64>,
    kind: &str,
    method: Option<&str>,
    config_text: Option<String>,
    config_path: Option<PathBuf>,
    body_frame: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let kind = match kind {
        "rate" => SampleKind::Rate,
        "increment" => SampleKind::Increment,
        other => {
            return Err(PyValueError::new_err(format!(
                "kind {other:?}: expected \"rate\" (rad/s, m/s²) or \"increment\" (rad, m/s)"
            )))
        }
    };
    let frame: BodyFrame = body_frame
        .parse()
        .map_err(|e: sins_align::frames::UnknownBodyFrame| PyValueError::new_err(e.to_string()))?;
    let source = match (config_text, config_path) {
        (Some(text), _) => ConfigSource::Text(text),
        (None, Some(path)) => ConfigSource::File(path),
        (None, None) => ConfigSource::None,
    };
    let config = configure(source, latitude_deg, height_m, rate_hz, method).map_err(value_error)?;
    let t: Vec<f64> = t.as_array().iter().copied().collect();
    let n = t.len();
    let source = CsvSource {
        kind,
        frame,
        gyro: triads("gyro", &gyro, n)?,
        accel: triads("accel", &accel, n)?,
        t,
        next_row: 0,
        header_written: false,
        buf: Vec::new(),
        pos: 0,
    };
    let aligned = py
        .allow_threads(|| run_alignment(&config, source))
        .map_err(value_error)?;
    let out = PyDict::new(py);
    let rows = aligned.rows;
    out.set_item("t", PyArray1::from_vec(py, rows.t))?;
    out.set_item("angles_deg", matrix(py, rows.angles, 4)?)?;
    out.set_item("q", matrix(py, rows.q, 4)?)?;
    out.set_item("sigma_deg", matrix(py, rows.sigma, 3)?)?;
    out.set_item("state", PyArray1::from_vec(py, rows.state))?;
    out.set_item("method", aligned.method)?;
    out.set_item("summary", aligned.summary)?;
    out.set_item("received", aligned.received)?;
    out.set_item("accepted", aligned.accepted)?;
    out.set_item("rejected", aligned.rejected)?;
    out.set_item("gaps", aligned.gaps)?;
    out.set_item("restarts", aligned.restarts)?;
    out.set_item("finding", aligned.finding)?;
    Ok(out)
}

/// A simulated run, as `sins-align simulate` writes it; see `sins_align.simulate`.
#[pyfunction]
#[pyo3(signature = (scenario, duration_s, seed, rate_hz, kind))]
fn simulate<'py>(
    py: Python<'py>,
    scenario: &str,
    duration_s: Option<f64>,
    seed: u64,
    rate_hz: Option<f64>,
    kind: Option<&str>,
) -> PyResult<Bound<'py, PyDict>> {
    let value = |e: &dyn std::fmt::Display| PyValueError::new_err(e.to_string());
    let mut sc = Scenario::for_run(scenario, seed).map_err(|e| value(&e))?;
    for (what, v, range) in [
        ("duration_s", duration_s, &sins_align::ranges::DURATION_S),
        ("rate_hz", rate_hz, &sins_align::ranges::RATE_HZ),
    ] {
        if let Some(v) = v {
            range
                .check(v)
                .map_err(|e| PyValueError::new_err(format!("{what}: {e}")))?;
        }
    }
    if let Some(d) = duration_s {
        sc.duration_s = d;
    }
    if let Some(r) = rate_hz {
        sc.rate_hz = r;
    }
    match kind {
        None => {}
        Some(k @ ("rate" | "increment")) => sc.output = k.to_owned(),
        Some(other) => {
            return Err(PyValueError::new_err(format!(
                "kind {other:?}: expected \"rate\" or \"increment\""
            )))
        }
    }
    let sim = Simulator::new(&sc, seed).map_err(|e| value(&e))?;
    let toml_text = toml::to_string(&sc).map_err(|e| value(&e))?;
    let (latitude_deg, height_m, rate, output) =
        (sc.latitude_deg, sc.height_m, sc.rate_hz, sc.output.clone());
    let (t, gyro, accel, truth) = py.allow_threads(move || {
        let n = sim.len() as usize;
        let (mut t, mut gyro, mut accel, mut truth) = (
            Vec::with_capacity(n),
            Vec::with_capacity(3 * n),
            Vec::with_capacity(3 * n),
            Vec::with_capacity(3 * n),
        );
        let trajectory = sim.trajectory().clone();
        for s in sim {
            t.push(s.t);
            gyro.extend(s.gyro.iter());
            accel.extend(s.accel.iter());
            truth.extend(trajectory.attitude(s.t).map(f64::to_degrees).iter());
        }
        (t, gyro, accel, truth)
    });
    let out = PyDict::new(py);
    out.set_item("t", PyArray1::from_vec(py, t))?;
    out.set_item("gyro", matrix(py, gyro, 3)?)?;
    out.set_item("accel", matrix(py, accel, 3)?)?;
    out.set_item("truth_deg", matrix(py, truth, 3)?)?;
    out.set_item("kind", output)?;
    out.set_item("latitude_deg", latitude_deg)?;
    out.set_item("height_m", height_m)?;
    out.set_item("rate_hz", rate)?;
    out.set_item("scenario", toml_text)?;
    Ok(out)
}

/// The theoretical accuracy limit (docs/alignment.md §8) at times `t` (s); see `sins_align.limit`.
#[pyfunction]
#[pyo3(signature = (t, latitude_deg, height_m, attitude_deg, mean_attitude_deg, gyro_bias_dph, accel_bias_ug, arw_dpsh, vrw_ugpshz))]
#[allow(clippy::too_many_arguments)]
fn limit<'py>(
    py: Python<'py>,
    t: PyReadonlyArray1<'py, f64>,
    latitude_deg: f64,
    height_m: f64,
    attitude_deg: [f64; 3],
    mean_attitude_deg: [f64; 3],
    gyro_bias_dph: f64,
    accel_bias_ug: f64,
    arw_dpsh: f64,
    vrw_ugpshz: f64,
) -> PyResult<Bound<'py, PyDict>> {
    for (what, v, range) in [
        (
            "latitude_deg",
            latitude_deg,
            &sins_align::ranges::LATITUDE_DEG,
        ),
        ("height_m", height_m, &sins_align::ranges::HEIGHT_M),
    ] {
        range
            .check(v)
            .map_err(|e| PyValueError::new_err(format!("{what}: {e}")))?;
    }
    let figures = [gyro_bias_dph, accel_bias_ug, arw_dpsh, vrw_ugpshz];
    if figures.iter().any(|v| !(v.is_finite() && *v >= 0.0)) {
        return Err(PyValueError::new_err(format!(
            "the sensor figures (gyro_bias_dph, accel_bias_ug, arw_dpsh, vrw_ugpshz) = {figures:?} must be finite and >= 0"
        )));
    }
    let times: Vec<f64> = t.as_array().iter().copied().collect();
    if let Some(bad) = times.iter().find(|t| !(t.is_finite() && **t > 0.0)) {
        return Err(PyValueError::new_err(format!(
            "t = {bad} s: alignment times must be finite and > 0"
        )));
    }
    let errors = ErrorSpec {
        gyro_bias_dph: [gyro_bias_dph; 3],
        accel_bias_ug: [accel_bias_ug; 3],
        arw_dpsh,
        vrw_ugpshz,
        ..ErrorSpec::none()
    }
    .to_si();
    let earth = Earth::new(latitude_deg.to_radians(), height_m);
    let (now, mean) = (
        Vector3::from(attitude_deg) * DEG,
        Vector3::from(mean_attitude_deg) * DEG,
    );
    let (mut rms, mut bias, mut floor) = (Vec::new(), Vec::new(), Vec::new());
    for &t in &times {
        let l = sins_align::limit::limit(&earth, &errors, &mean, &now, t);
        rms.extend(l.rms.map(f64::to_degrees).iter());
        bias.extend(l.bias.map(f64::to_degrees).iter());
        floor.extend(l.floor.map(f64::to_degrees).iter());
    }
    let out = PyDict::new(py);
    out.set_item("t", PyArray1::from_vec(py, times))?;
    out.set_item("rms_deg", matrix(py, rms, 3)?)?;
    out.set_item("bias_deg", matrix(py, bias, 3)?)?;
    out.set_item("floor_deg", matrix(py, floor, 3)?)?;
    Ok(out)
}

/// Every method name, in the order `sins-align methods` prints them.
#[pyfunction]
fn methods() -> Vec<&'static str> {
    sins_align::METHODS.to_vec()
}

/// The byte layout of the wire types, from the Rust types: `{type: {"size", "align",
/// "layout_version", "fields": {name: offset}}}`.
#[pyfunction]
fn wire_layout(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    use core::mem::{align_of, offset_of, size_of};
    use sins_align_client::{AlignStatus, AttitudeSample, ImuSample};
    macro_rules! layout {
        ($ty:ty, $version:expr, [$($field:ident),* $(,)?]) => {{
            let d = PyDict::new(py);
            d.set_item("size", size_of::<$ty>())?;
            d.set_item("align", align_of::<$ty>())?;
            d.set_item("layout_version", $version)?;
            let fields = PyDict::new(py);
            $(fields.set_item(stringify!($field), offset_of!($ty, $field))?;)*
            d.set_item("fields", fields)?;
            d
        }};
    }
    let out = PyDict::new(py);
    out.set_item(
        "ImuSample",
        layout!(
            ImuSample,
            sins_align_client::IMU_LAYOUT_VERSION,
            [layout_version, kind, seq, t_ns, dt_ns, gyro, accel, send_ns]
        ),
    )?;
    out.set_item(
        "AttitudeSample",
        layout!(
            AttitudeSample,
            sins_align_client::ATTITUDE_LAYOUT_VERSION,
            [
                layout_version,
                state,
                seq,
                imu_seq,
                imu_t_ns,
                imu_send_ns,
                q_b_n,
                pitch_deg,
                roll_deg,
                yaw_deg,
                heading_deg,
                sigma_deg,
                elapsed_s,
                restarts,
                method,
                reserved,
            ]
        ),
    )?;
    out.set_item(
        "AlignStatus",
        layout!(
            AlignStatus,
            sins_align_client::STATUS_LAYOUT_VERSION,
            [
                layout_version,
                state,
                received,
                accepted,
                rejected_total,
                rejected_non_finite,
                rejected_out_of_range,
                rejected_time_backwards,
                rejected_bad_interval,
                rejected_bad_layout,
                gaps,
                missing_samples,
                published,
                dropped,
                restarts,
                elapsed_s,
                latency_p50_ns,
                latency_p90_ns,
                latency_p99_ns,
                latency_max_ns,
                latency_count,
                publish_ns,
                started_ns,
                queue,
                queue_peak,
                batch,
                batch_peak,
            ]
        ),
    )?;
    Ok(out)
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(align, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(limit, m)?)?;
    m.add_function(wrap_pyfunction!(methods, m)?)?;
    m.add_function(wrap_pyfunction!(wire_layout, m)?)?;
    m.add("DEFAULT_PREFIX", sins_align_client::DEFAULT_PREFIX)?;
    m.add(
        "PIPELINE_STAGES",
        sins_align_client::PIPELINE_STAGES.to_vec(),
    )?;
    Ok(())
}
