//! The alignment methods, each a [`Solver`] behind the same staged [`Aligner`].
//!
//! Every method runs the same three stages, which the daemon may place on separate threads:
//! 1. [`Mechanisation`] turns IMU samples into b0 epochs (V^{b0}, P^{b0}, q_b^{b0});
//! 2. optional per-axis identification: three independent [`AxisStage`]s, one per b0 axis;
//! 3. the method's [`Solver`], which accumulates epochs and solves C_{b0}^{i0} on demand.
//!
//! [`Stages`] composes them in order and is the [`Aligner`] used offline.

mod identified;
mod oba;
mod trad;

pub use identified::{IdentificationConfig, Identified};
pub use oba::Oba;
pub use trad::Traditional;

use crate::earth::{Earth, OMEGA_IE};
use crate::identification::{
    AxisFilter, AxisSnapshot, Disturbance, Domain, FirstVector, Model, SwayBand,
};
use crate::imu::{ImuSample, SampleError};
use crate::mechanisation::{Epoch, Mechanisation, SubsampleError};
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
}

/// Stage 2: one b0 axis's parameter identification. Independent of the other two axes.
#[derive(Debug, Clone, PartialEq)]
pub struct AxisStage {
    axis: usize,
    model: Model,
    filter: AxisFilter,
    /// Disturbance model still to be attached (its coupling needs the first epoch's up direction).
    disturbance: Option<Disturbance>,
    /// Measurement-update interval, s (0 = every epoch).
    interval_s: f64,
    next_t: f64,
}

impl AxisStage {
    /// Identification of b0 axis `axis` (0, 1, 2) as `config` says.
    pub fn new(axis: usize, config: &IdentificationConfig, earth: &Earth) -> Self {
        let filter = AxisFilter::new(config.model.n(), &config.model.p0_sigma(earth), config.law);
        AxisStage {
            axis,
            model: config.model,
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
        if let Some(d) = self.disturbance.take() {
            // The tilt moves the two axes across gravity; u is the up direction of the first epoch.
            let u = epoch.v_b0.try_normalize(0.0).unwrap_or_else(Vector3::z);
            self.filter = self.filter.clone().with_disturbance(
                self.model.domain(),
                &d,
                1.0 - u[self.axis].powi(2),
            );
        }
        if epoch.t + 1e-9 < self.next_t {
            return None;
        }
        self.next_t = epoch.t + self.interval_s;
        let z = match self.model.domain() {
            Domain::Velocity => epoch.v_b0[self.axis],
            Domain::Position => epoch.p_b0[self.axis],
        };
        self.filter
            .update(epoch.t, &self.model.regressor(epoch.t), z);
        Some(self.filter.snapshot())
    }
}

/// The three axes' updates of one epoch, when all three updated (they do in lockstep).
pub fn lockstep(updates: [Option<AxisSnapshot>; 3]) -> Option<[AxisSnapshot; 3]> {
    match updates {
        [Some(x), Some(y), Some(z)] => Some([x, y, z]),
        _ => None,
    }
}

/// A method's three stages, composed in order.
pub struct Stages {
    /// Stage 1.
    pub mechanisation: Mechanisation,
    /// Stage 2: three axes for identification methods, `None` for direct methods.
    pub axes: Option<[AxisStage; 3]>,
    /// Stage 3.
    pub solver: Box<dyn Solver>,
}

impl Aligner for Stages {
    fn name(&self) -> &'static str {
        self.solver.name()
    }

    fn push(&mut self, sample: &ImuSample) -> Result<(), SampleError> {
        if let Some(epoch) = self.mechanisation.push(sample)? {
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

/// Everything a method needs besides the samples.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct MethodOptions {
    /// Latitude, rad.
    pub latitude: f64,
    /// Height, m.
    pub height: f64,
    /// Sub-samples per mechanisation update (1–5).
    pub subsamples: usize,
    /// No estimate before this time since t0, s (PSINS: 5 s).
    pub start_s: f64,
    /// Normalising time T_n of the identification models, s (the planned alignment length).
    pub tn: f64,
    /// `trad` and `oba`: fit velocities or positions.
    pub domain: Domain,
    /// `akf`: where the first reconstructed vector is taken.
    pub akf_first: FirstVector,
    /// `akf`: initial Λ.
    pub akf_lambda0: f64,
    /// Sensor noise: the σ of `trad` and `oba`, and the tilt random-walk model of `pkf`.
    pub noise: SensorNoise,
    /// `pkf`: white measurement variance of P^{b0} (unmodelled sway displacement), m².
    pub pkf_r: f64,
    /// `pkf`: measurement-update interval of its axis filters, s.
    pub pkf_interval_s: f64,
    /// `pkf`: the mooring's linear sway band (None: not modelled).
    pub pkf_sway: Option<SwayBand>,
}

impl Default for MethodOptions {
    fn default() -> Self {
        MethodOptions {
            latitude: 34f64.to_radians(),
            height: 0.0,
            subsamples: 1,
            start_s: 5.0,
            tn: 600.0,
            domain: Domain::Velocity,
            akf_first: FirstVector::Initial,
            akf_lambda0: 1.0,
            noise: SensorNoise {
                arw: 0.001 * crate::earth::DPSH,
                vrw: 10.0 * crate::earth::UGPSHZ,
            },
            pkf_r: 0.01,
            pkf_interval_s: 1.0,
            // Centre of the typical 5–15 s mooring band, damped broadly (ζ = 0.7) so the band is not a
            // guess at one period; 0.1 m displacement. Sensitivity: README, "Accuracy".
            pkf_sway: Some(SwayBand {
                period_s: 8.0,
                damping: 0.7,
                displacement_m: 0.1,
            }),
        }
    }
}

impl MethodOptions {
    /// The site.
    pub fn earth(&self) -> Earth {
        Earth::new(self.latitude, self.height)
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

/// Builds a method by name.
pub fn build(name: &str, opts: &MethodOptions) -> Result<Stages, MethodError> {
    if !(opts.tn > 0.0
        && opts.start_s >= 0.0
        && opts.latitude.abs() < 89f64.to_radians()
        && opts.pkf_r > 0.0
        && opts.pkf_interval_s >= 0.0
        && opts.noise.arw >= 0.0
        && opts.noise.vrw >= 0.0
        && opts.pkf_sway.is_none_or(|b| {
            b.period_s > 0.0 && b.damping > 0.0 && b.damping < 1.0 && b.displacement_m > 0.0
        }))
    {
        return Err(MethodError::Invalid(format!(
            "need tn > 0, start_s >= 0, |latitude| < 89°, pkf_r > 0, pkf_interval_s >= 0, noise >= 0, sway period > 0, 0 < damping < 1, displacement > 0; got {opts:?}"
        )));
    }
    let mechanisation = Mechanisation::new(opts.subsamples)?;
    let earth = opts.earth();
    let identified = |config: IdentificationConfig| {
        let axes = [0, 1, 2].map(|i| AxisStage::new(i, &config, &earth));
        let solver: Box<dyn Solver> = Box::new(Identified::new(config, earth, opts.start_s));
        (Some(axes), solver)
    };
    let (axes, solver) = match name {
        "trad" => (
            None,
            Box::new(Traditional::new(
                earth,
                opts.domain,
                opts.start_s,
                opts.noise,
            )) as Box<dyn Solver>,
        ),
        "oba" => (
            None,
            Box::new(Oba::new(earth, opts.domain, opts.start_s, opts.noise)) as Box<dyn Solver>,
        ),
        "rls" => identified(IdentificationConfig::rls(opts.tn)),
        "akf" => identified(IdentificationConfig::akf(
            opts.tn,
            opts.akf_lambda0,
            opts.akf_first,
        )),
        "pkf" => identified(IdentificationConfig::pkf(opts, earth.g)),
        other => return Err(MethodError::Unknown(other.to_string())),
    };
    Ok(Stages {
        mechanisation,
        axes,
        solver,
    })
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

/// The white-noise floor of §8 at time t: [VRW/(g√t), VRW/(g√t), ARW/(ω cos L √t)], rad.
pub fn noise_floor(earth: &Earth, noise: &SensorNoise, t: f64) -> Vector3<f64> {
    let st = t.max(1e-9).sqrt();
    let level = noise.vrw / (earth.g * st);
    Vector3::new(level, level, noise.arw / (OMEGA_IE * earth.cos_lat() * st))
}
