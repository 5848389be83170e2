//! The alignment methods, each a [`Solver`] behind the same staged [`Aligner`].
//!
//! Every method runs the same three stages, which the daemon may place on separate threads:
//! 1. [`Mechanisation`] turns IMU samples into b0 epochs (V^{b0}, P^{b0}, q_b^{b0});
//! 2. optional per-axis identification: three independent [`AxisStage`]s, one per b0 axis;
//! 3. the method's [`Solver`], which accumulates epochs and solves C_{b0}^{i0} on demand.
//!
//! [`Stages`] composes them in order and is the [`Aligner`] used offline.

mod akf;
mod held_axis_heading;
mod identified;
mod moored_heading;
mod oba;
mod pkf;
mod rls;
mod trad;

pub use akf::{AkfConfig, AkfLaw};
pub use identified::{IdentificationConfig, Identified};
use moored_heading::{drift_share, MooredHeading, Weighing};
pub use oba::{Oba, ObaConfig};
pub use pkf::PkfConfig;
pub use rls::RlsConfig;
pub use trad::{TradConfig, Traditional};

use crate::earth::{Earth, OMEGA_IE};
use crate::identification::{
    AxisFilter, AxisSnapshot, Basis, ColouredFilter, Disturbance, Domain, FirstVector, NoiseLaw,
    MAX_PARAMS,
};
use crate::imu::{ImuSample, SampleError};
use crate::mechanisation::{Epoch, Mechanisation, SubsampleError};
use crate::plausibility::{Finding, Monitor};
use nalgebra::{Matrix3, Vector3};

/// An attitude estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// Time since t0 of the epoch it belongs to, s.
    pub t: f64,
    /// Sensor time of the sample that completed that epoch, s.
    pub sample_t: f64,
    /// C_b^n now (at `t`).
    pub c_b_to_n: Matrix3<f64>,
    /// C_b^n at t0 (= C_e^n C_{b0}^{i0}).
    pub c_b_to_n0: Matrix3<f64>,
    /// 1σ uncertainty of [pitch, roll, yaw], rad (see each method for what it means).
    pub sigma: Vector3<f64>,
}

impl Estimate {
    /// The current attitude as the tools report it.
    pub fn angles(&self) -> crate::attitude::Angles {
        crate::attitude::Angles::new(&self.c_b_to_n, &self.sigma)
    }
}

/// An alignment method: push samples, read the current estimate.
pub trait Aligner: Send {
    /// The method's name, as `sins-align methods` prints it.
    fn name(&self) -> &'static str;
    /// Feeds one IMU sample (validated and time-ordered by the mechanisation).
    fn push(&mut self, sample: &ImuSample) -> Result<(), SampleError>;
    /// The current estimate, `None` until the first one exists.
    fn estimate(&self) -> Option<Estimate>;
}

/// Stage 3 of a method: accumulates epochs and solves the attitude.
pub trait Solver: Send {
    /// The method's name.
    fn name(&self) -> &'static str;
    /// Takes one epoch and, for identification methods whose axes updated at it, the three axes'
    /// new snapshots (`None`: the axes kept their previous snapshots, or there are none).
    fn observe(&mut self, epoch: &Epoch, axes: Option<&[AxisSnapshot; 3]>);
    /// Solves the attitude at the latest epoch; `None` before the start time or if degenerate.
    fn solve(&self) -> Option<Estimate>;
    /// [`solve`](Solver::solve)'s estimate with its own σ alone: without the bias specification's
    /// share (eq. 24 at the estimate's attitude, root-sum-squared into every method's σ), for a
    /// solver that weighs answers by their own σ and adds that share once. `solve` is this with
    /// the share added, except that a solver which turns its inner answer (the moored heading)
    /// adds it at the attitude before the turn: the same to first order in the turn.
    fn solve_own(&self) -> Option<Estimate>;
}

/// Stage 2: one b0 axis's parameter identification. Independent of the other two axes.
#[derive(Debug, Clone, PartialEq)]
pub struct AxisStage {
    axis: usize,
    /// The model with its normalisers at T_n, evaluated every update.
    basis: Basis,
    filter: AxisIdentifier,
    /// Disturbance model still to be attached (its coupling needs the first epoch's up direction).
    disturbance: Option<Disturbance>,
    /// Measurement-update interval, s (0 = every epoch).
    interval_s: f64,
    next_t: f64,
}

impl AxisStage {
    /// Identification of b0 axis `axis` (0, 1, 2) as `config` says.
    pub fn new(axis: usize, config: &IdentificationConfig, earth: &Earth) -> Self {
        let (n, p0) = (config.model.n(), config.model.p0_sigma(earth));
        let filter = match config.law {
            NoiseLaw::Coloured { order } => {
                AxisIdentifier::Coloured(Box::new(ColouredFilter::new(n, &p0, order)))
            }
            law => AxisIdentifier::Plain(Box::new(AxisFilter::new(n, &p0, law))),
        };
        AxisStage {
            axis,
            basis: config.model.basis(),
            filter,
            disturbance: config.disturbance,
            interval_s: config.interval_s,
            next_t: 0.0,
        }
    }

    /// Updates with this axis's component of the epoch's V^{b0} or P^{b0}, at most once per interval;
    /// returns the new snapshot, or `None` when this epoch fell inside the interval. The three axes of
    /// a method share the interval and see the same epochs, so they update in lockstep.
    pub fn update(&mut self, epoch: &Epoch) -> Option<AxisSnapshot> {
        if let (Some(d), AxisIdentifier::Plain(filter)) =
            (self.disturbance.take(), &mut self.filter)
        {
            // The tilt moves the two axes across gravity; u is the up direction of the first epoch.
            let u = epoch.v_b0.try_normalize(0.0).unwrap_or_else(Vector3::z);
            **filter = filter.as_ref().clone().with_disturbance(
                self.basis.model().domain(),
                &d,
                1.0 - u[self.axis].powi(2),
            );
        }
        if epoch.t + 1e-9 < self.next_t {
            return None;
        }
        self.next_t = epoch.t + self.interval_s;
        let z = match self.basis.model().domain() {
            Domain::Velocity => epoch.v_b0[self.axis],
            Domain::Position => epoch.p_b0[self.axis],
        };
        self.filter
            .update(epoch.t, &self.basis.regressor(epoch.t), z);
        Some(self.filter.snapshot())
    }
}

/// One axis's filter: a plain [`AxisFilter`] or the joint coloured-noise filter (boxed: their
/// sizes differ by kilobytes).
#[derive(Debug, Clone, PartialEq)]
enum AxisIdentifier {
    Plain(Box<AxisFilter>),
    Coloured(Box<ColouredFilter>),
}

impl AxisIdentifier {
    fn update(&mut self, t: f64, h: &[f64; MAX_PARAMS], z: f64) {
        match self {
            AxisIdentifier::Plain(f) => f.update(t, h, z),
            AxisIdentifier::Coloured(f) => f.update(t, h, z),
        }
    }

    fn snapshot(&self) -> AxisSnapshot {
        match self {
            AxisIdentifier::Plain(f) => f.snapshot(),
            AxisIdentifier::Coloured(f) => f.snapshot(),
        }
    }
}

/// The three axes' updates of one epoch, when all three updated (they do in lockstep).
pub fn lockstep(updates: [Option<AxisSnapshot>; 3]) -> Option<[AxisSnapshot; 3]> {
    match updates {
        [Some(x), Some(y), Some(z)] => Some([x, y, z]),
        _ => None,
    }
}

/// A method's three stages, composed in order, and the plausibility monitor on the epochs.
pub struct Stages {
    /// Stage 1.
    pub mechanisation: Mechanisation,
    /// Whole-record physical checks on every epoch (set by `AlignmentConfig::build`).
    pub plausibility: Option<Monitor>,
    /// Stage 2: three axes for identification methods, `None` for direct methods.
    pub axes: Option<[AxisStage; 3]>,
    /// Stage 3.
    pub solver: Box<dyn Solver>,
}

impl Stages {
    /// What the plausibility monitor found, if anything (sticky until the method is rebuilt).
    pub fn finding(&self) -> Option<&Finding> {
        self.plausibility.as_ref()?.finding()
    }
}

impl Aligner for Stages {
    fn name(&self) -> &'static str {
        self.solver.name()
    }

    fn push(&mut self, sample: &ImuSample) -> Result<(), SampleError> {
        if let Some(epoch) = self.mechanisation.push(sample)? {
            if let Some(monitor) = &mut self.plausibility {
                monitor.observe(&epoch);
            }
            let snaps = self.axes.as_mut().and_then(|a| {
                lockstep([
                    a[0].update(&epoch),
                    a[1].update(&epoch),
                    a[2].update(&epoch),
                ])
            });
            self.solver.observe(&epoch, snaps.as_ref());
        }
        Ok(())
    }

    fn estimate(&self) -> Option<Estimate> {
        self.solver.solve()
    }
}

/// Gyro and accelerometer white noise assumed for the σ of methods without a filter covariance.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SensorNoise {
    /// Angle random walk, rad/√s.
    pub arw: f64,
    /// Velocity random walk, m/s/√s.
    pub vrw: f64,
}

/// The sensor's bias specification: 1σ per axis, the same on every axis.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct SensorBiases {
    /// Gyro bias 1σ, rad/s.
    pub gyro: f64,
    /// Accelerometer bias 1σ, m/s².
    pub accel: f64,
}

/// What every method needs besides its own configuration: the site, the sensor, the mechanisation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Context {
    /// The site.
    pub earth: Earth,
    /// Sensor white noise: the σ of `trad` and `oba` (with the biases' share), the tilt random-walk
    /// model of `pkf`.
    pub noise: SensorNoise,
    /// Sensor bias specification: its share of every method's σ, which no stationary alignment can
    /// estimate (docs/alignment.md eq. 24).
    pub biases: SensorBiases,
    /// Sub-samples per mechanisation update (1–5).
    pub subsamples: usize,
    /// No estimate before this time since t0, s (PSINS: 5 s).
    pub start_s: f64,
}

/// `[method]`: the method and its own configuration. In a file: `name = "pkf"` (the default when
/// absent) followed by that method's keys; unknown keys are errors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MethodConfig {
    /// See [`TradConfig`].
    Trad(TradConfig),
    /// See [`RlsConfig`].
    Rls(RlsConfig),
    /// See [`AkfConfig`].
    Akf(AkfConfig),
    /// See [`ObaConfig`].
    Oba(ObaConfig),
    /// See [`PkfConfig`].
    Pkf(PkfConfig),
}

impl Default for MethodConfig {
    fn default() -> Self {
        MethodConfig::Pkf(PkfConfig::default())
    }
}

/// Error building a method.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MethodError {
    /// No method of that name.
    #[error("unknown method '{0}' (available: {list})", list = METHODS.join(", "))]
    Unknown(String),
    /// Bad sub-sample count.
    #[error(transparent)]
    Subsamples(#[from] SubsampleError),
    /// A parameter is out of range.
    #[error("invalid option: {0}")]
    Invalid(String),
}

/// Every method name, in the order `sins-align methods` prints them.
pub const METHODS: &[&str] = &["trad", "rls", "akf", "oba", "pkf"];

/// The method the tools use unless told otherwise.
pub const DEFAULT_METHOD: &str = "pkf";

impl MethodConfig {
    /// The method `name` with its defaults.
    pub fn by_name(name: &str) -> Result<MethodConfig, MethodError> {
        Ok(match name {
            "trad" => MethodConfig::Trad(TradConfig::default()),
            "rls" => MethodConfig::Rls(RlsConfig::default()),
            "akf" => MethodConfig::Akf(AkfConfig::default()),
            "oba" => MethodConfig::Oba(ObaConfig::default()),
            "pkf" => MethodConfig::Pkf(PkfConfig::default()),
            other => return Err(MethodError::Unknown(other.to_string())),
        })
    }

    /// The method's name.
    pub fn name(&self) -> &'static str {
        match self {
            MethodConfig::Trad(_) => "trad",
            MethodConfig::Rls(_) => "rls",
            MethodConfig::Akf(_) => "akf",
            MethodConfig::Oba(_) => "oba",
            MethodConfig::Pkf(_) => "pkf",
        }
    }

    /// The same method with normalising time `tn` (s), for the methods that have one.
    pub fn with_tn(mut self, tn: f64) -> MethodConfig {
        match &mut self {
            MethodConfig::Rls(c) => c.tn = tn,
            MethodConfig::Akf(c) => c.tn = tn,
            MethodConfig::Pkf(c) => c.tn = tn,
            MethodConfig::Trad(_) | MethodConfig::Oba(_) => {}
        }
        self
    }

    /// The method's keys as a TOML table (without `name`).
    fn keys(&self) -> Result<toml::Table, toml::ser::Error> {
        match self {
            MethodConfig::Trad(c) => toml::Table::try_from(c),
            MethodConfig::Rls(c) => toml::Table::try_from(c),
            MethodConfig::Akf(c) => toml::Table::try_from(c),
            MethodConfig::Oba(c) => toml::Table::try_from(c),
            MethodConfig::Pkf(c) => toml::Table::try_from(c),
        }
    }

    /// The documentation of the method's key `key` (doc comments of its configuration struct).
    pub fn key_doc(&self, key: &str) -> Option<&'static str> {
        use documented::DocumentedFields;
        match self {
            MethodConfig::Trad(_) => TradConfig::get_field_docs(key).ok(),
            MethodConfig::Rls(_) => RlsConfig::get_field_docs(key).ok(),
            MethodConfig::Akf(_) => AkfConfig::get_field_docs(key).ok(),
            MethodConfig::Oba(_) => ObaConfig::get_field_docs(key).ok(),
            MethodConfig::Pkf(_) => PkfConfig::get_field_docs(key).ok(),
        }
    }

    /// The method's stages for `ctx` (checks the method's own values).
    pub fn build(&self, ctx: &Context) -> Result<Stages, MethodError> {
        let tn = match self {
            MethodConfig::Rls(c) => Some(c.tn),
            MethodConfig::Akf(c) => Some(c.tn),
            MethodConfig::Pkf(c) => Some(c.tn),
            MethodConfig::Trad(_) | MethodConfig::Oba(_) => None,
        };
        if let Some(Err(e)) = tn.map(|tn| crate::ranges::TN_S.check(tn)) {
            return Err(MethodError::Invalid(format!("method.tn: {e}")));
        }
        if let MethodConfig::Akf(c) = self {
            if let Some(e) = c.invalid() {
                return Err(MethodError::Invalid(e));
            }
        }
        if let MethodConfig::Pkf(c) = self {
            if let Some(e) = c.invalid() {
                return Err(MethodError::Invalid(e));
            }
        }
        let mechanisation = Mechanisation::new(ctx.subsamples)?;
        let identified = |config: IdentificationConfig| {
            let axes = [0, 1, 2].map(|i| AxisStage::new(i, &config, &ctx.earth));
            let solver: Box<dyn Solver> =
                Box::new(Identified::new(config, ctx.earth, ctx.biases, ctx.start_s));
            (Some(axes), solver)
        };
        let (axes, solver) = match self {
            MethodConfig::Trad(c) => (None, Box::new(c.solver(ctx)) as Box<dyn Solver>),
            MethodConfig::Oba(c) => (None, Box::new(c.solver(ctx)) as Box<dyn Solver>),
            MethodConfig::Rls(c) => identified(c.identification(ctx)),
            MethodConfig::Akf(c) => identified(c.identification(ctx)),
            MethodConfig::Pkf(c) => {
                let (axes, fused) = identified(c.identification(ctx));
                (axes, c.with_held_axis_heading(fused, ctx))
            }
        };
        Ok(Stages {
            mechanisation,
            plausibility: None,
            axes,
            solver: self.moored_heading(solver, ctx),
        })
    }

    /// `solver` with the vertical gyro bias's share of its heading removed, for the methods that
    /// hold the site's Earth-rate axis when `moored` (moored `pkf` fits the apparent axis, and its held-axis heading is wrapped in `PkfConfig::with_held_axis_heading`);
    /// unchanged where that share is not exact ([`drift_share`]) or without a gyro bias
    /// specification to judge the heading's trend by.
    fn moored_heading(&self, solver: Box<dyn Solver>, ctx: &Context) -> Box<dyn Solver> {
        let weighing = match self {
            MethodConfig::Trad(c) if c.moored => {
                Some((Weighing::Triad(FirstVector::Half), c.domain))
            }
            MethodConfig::Rls(c) if c.moored => Some((Weighing::Triad(c.first), Domain::Velocity)),
            MethodConfig::Akf(c) if c.moored => Some((Weighing::Triad(c.first), Domain::Velocity)),
            MethodConfig::Oba(c) if c.moored => Some((Weighing::LeastSquares, c.domain)),
            _ => None,
        };
        match weighing.and_then(|(w, d)| drift_share(w, d)) {
            Some(share) if ctx.biases.gyro > 0.0 => {
                Box::new(MooredHeading::new(solver, ctx, share))
            }
            _ => solver,
        }
    }
}

impl serde::Serialize for MethodConfig {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut table = toml::Table::new();
        table.insert("name".into(), toml::Value::String(self.name().into()));
        table.extend(self.keys().map_err(serde::ser::Error::custom)?);
        table.serialize(serializer)
    }
}

impl<'de> serde::Deserialize<'de> for MethodConfig {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        let mut table = toml::Table::deserialize(deserializer)?;
        let name = match table.remove("name") {
            None => DEFAULT_METHOD.to_owned(),
            Some(toml::Value::String(name)) => name,
            Some(other) => {
                return Err(D::Error::custom(format!(
                    "method.name must be a string, found {other}"
                )))
            }
        };
        let keys = toml::Value::Table(table);
        let context = |e: toml::de::Error| {
            D::Error::custom(format!("[method] name = \"{name}\": {}", e.message()))
        };
        Ok(match name.as_str() {
            "trad" => MethodConfig::Trad(keys.try_into().map_err(context)?),
            "rls" => MethodConfig::Rls(keys.try_into().map_err(context)?),
            "akf" => MethodConfig::Akf(keys.try_into().map_err(context)?),
            "oba" => MethodConfig::Oba(keys.try_into().map_err(context)?),
            "pkf" => MethodConfig::Pkf(keys.try_into().map_err(context)?),
            other => return Err(D::Error::custom(MethodError::Unknown(other.to_owned()))),
        })
    }
}

/// C_b^n(t) = C_{i0}^n(t) C_{b0}^{i0} C_b^{b0}(t) and C_b^n(0) = C_e^n C_{b0}^{i0} (eq. 12).
pub(crate) fn estimate_from(
    earth: &Earth,
    epoch: &Epoch,
    c_b0_to_i0: &Matrix3<f64>,
    sigma: Vector3<f64>,
) -> Estimate {
    let c_b_to_b0 = epoch.q_b_to_b0.to_rotation_matrix().into_inner();
    Estimate {
        t: epoch.t,
        sample_t: epoch.sample_t,
        c_b_to_n: earth.c_i0_to_n(epoch.t) * c_b0_to_i0 * c_b_to_b0,
        c_b_to_n0: earth.c_e_to_n() * c_b0_to_i0,
        sigma,
    }
}

/// `estimate` with the bias specification's share at the site (`biases`, eq. 24) root-sum-squared to
/// its σ: what no stationary alignment can estimate, which every method's σ carries.
pub(crate) fn with_bias_share(
    mut estimate: Estimate,
    earth: &Earth,
    biases: &SensorBiases,
) -> Estimate {
    let bias = crate::limit::bias_sigma(earth, biases.gyro, biases.accel, &estimate.c_b_to_n);
    // The root-sum-square: the values are angles, far from overflow, so without `hypot`'s cost.
    estimate.sigma = estimate.sigma.zip_map(&bias, |a, b| (a * a + b * b).sqrt());
    estimate
}

/// The white-noise floor at time t, rad: for pitch and roll the tilt random walk observed in the
/// accelerometers' white noise ([`crate::limit::level_floor`], VRW/(g√t) early, √(ARW·VRW/g) from
/// a few VRW/(g·ARW) on), for the heading ARW/(ω_ie cos L √t) (eq. 25).
pub fn noise_floor(earth: &Earth, noise: &SensorNoise, t: f64) -> Vector3<f64> {
    let level = crate::limit::level_floor(noise.arw, noise.vrw, earth.g, t);
    let heading = noise.arw / (OMEGA_IE * earth.cos_lat() * t.max(1e-9).sqrt());
    Vector3::new(level, level, heading)
}
