//! `pkf` (our variant, the default): a Kalman filter per b0 axis on the apparent POSITION with the
//! exact trigonometric basis and the sway offset terms (eq. 16), the tilt random walk of C_b^{b0}
//! as disturbance states (from the sensor's angle and velocity random walk), the linear sway as a
//! band-pass disturbance or as spectral lines identified from the data, a white variance for what
//! none of them models (identified with the lines from the data), measurement updates every
//! `interval_s`; the heading from the rotation-constrained fusion of the three axes (on a moored
//! base combined with the same fit's heading on the site's axis, `held_axis_heading`), the level
//! from the modelled specific force at the current time.

use super::held_axis_heading::HeldAxisHeading;
use super::moored_heading::{drift_share, MooredHeading, Weighing};
use super::{Context, IdentificationConfig, Identified, Solver};
use crate::identification::fusion::{first_length_sigma, latitude_sigma, rate_sigma, ShapePrior};
use crate::identification::{
    Disturbance, Domain, FirstVector, Model, NoiseLaw, SwayBand, SwayLines,
};

/// Most measurement updates the sway window may hold: they are buffered until the lines are identified
/// and the identification's cost grows with their number times the frequency grid's.
const MAX_WINDOW_UPDATES: f64 = 600.0;

/// `[method]` of `pkf`.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    serde::Serialize,
    serde::Deserialize,
    documented::DocumentedFields,
)]
#[serde(default, deny_unknown_fields)]
pub struct PkfConfig {
    /// s, normalising time T_n of the basis (conditioning only: the trigonometric basis is exact).
    pub tn: f64,
    /// m², white measurement variance of P^b0 (unmodelled sway displacement) until the first sway
    /// window closes; from then on it is identified from the data, as the residual variance of the
    /// window's fit of the trend and the sway lines (used throughout when sway_window_s = 0).
    pub r: f64,
    /// s, measurement-update interval of the axis filters (0 = every epoch).
    pub interval_s: f64,
    /// The linear sway as a fixed band-pass disturbance per axis (absent by default: the sway lines
    /// identified from the data replace it).
    pub sway: Option<SwayBand>,
    /// s, window of each axis's first measurements in which the linear sway's lines (frequencies,
    /// amplitudes) are identified; they are then carried as tuned oscillators (0 = not identified).
    pub sway_window_s: f64,
    /// The tilt walk's share on each axis follows the up direction in b0 as gravity turns with the
    /// Earth (true, the default: gravity turns by 44° in b0 in 4 h at 40°, and with the share held
    /// at the first epoch's the 4 h yaw std on `static` is 77.6″ against 17.5″), or stays at the first
    /// epoch's (false; docs/long-runs.md).
    pub follow_up: bool,
    /// The base is moored (true, the default: it sways about a mean heading, it does not turn):
    /// the trend of the computed heading then measures the vertical gyro bias, which the fusion
    /// takes as a row on the apparent axis's latitude and rate, with the column lengths of an
    /// apparent site (identification::moored, identification::fusion; docs/long-runs.md). An
    /// estimate inconsistent with the bias specification (a turning ship) is not used, and the
    /// answer is then the one of `moored = false` (with `held_axis_heading`, once its own gate on
    /// the held heading's trend refuses too; at a turn both do). Set false for a base that may turn
    /// slowly.
    pub moored: bool,
    /// With `moored`: the heading combines the fused one with TRIAD on the same fit at t/2 and t on
    /// the site's Earth-rate axis, its vertical gyro bias share removed by the heading's trend, each
    /// weighed by its own σ (true, the default: over hours the fused heading's noise stops falling,
    /// docs/long-runs.md "The held-axis heading"); false gives the fused heading alone.
    pub held_axis_heading: bool,
}

impl Default for PkfConfig {
    fn default() -> Self {
        PkfConfig {
            tn: 600.0,
            r: 0.01,
            interval_s: 1.0,
            sway: None,
            sway_window_s: 60.0,
            follow_up: true,
            moored: true,
            held_axis_heading: true,
        }
    }
}

impl PkfConfig {
    /// Model, law, disturbance states and reconstruction.
    pub fn identification(&self, ctx: &Context) -> IdentificationConfig {
        let (gyro, accel, g) = (ctx.biases.gyro, ctx.biases.accel, ctx.earth.g);
        let model = Model::TrigPosition {
            tn: self.tn,
            prior: ShapePrior {
                first_length: first_length_sigma(gyro, accel, g),
                latitude: latitude_sigma(gyro, accel, g),
                rate: rate_sigma(gyro),
                moored: self.moored,
            },
        };
        IdentificationConfig {
            name: "pkf",
            model,
            law: NoiseLaw::Fixed { r: self.r },
            first: FirstVector::Current,
            disturbance: Some(Disturbance {
                arw: ctx.noise.arw,
                vrw: ctx.noise.vrw,
                g: ctx.earth.g,
                sway: self.sway,
                lines: (self.sway_window_s > 0.0).then_some(SwayLines {
                    window_s: self.sway_window_s,
                    max_window_s: MAX_WINDOW_UPDATES * self.interval_s,
                    trend_params: model.trend_params(),
                }),
                follow_up: self.follow_up,
            }),
            interval_s: self.interval_s,
            fused: true,
        }
    }

    /// The held-axis heading's reconstruction of the same fit (`held_axis_heading`): TRIAD on the
    /// apparent velocities at t/2 and t against the site's, without the fusion.
    pub fn held_identification(&self, ctx: &Context) -> IdentificationConfig {
        IdentificationConfig {
            first: FirstVector::Half,
            fused: false,
            ..self.identification(ctx)
        }
    }

    /// `fused`, the solver of [`PkfConfig::identification`], with its heading combined with the
    /// held-axis heading when `moored` and `held_axis_heading` (and the sensor has a gyro bias
    /// specification to judge the heading's trend by); unchanged otherwise.
    pub(super) fn with_held_axis_heading(
        &self,
        fused: Box<dyn Solver>,
        ctx: &Context,
    ) -> Box<dyn Solver> {
        if !(self.moored && self.held_axis_heading && ctx.biases.gyro > 0.0) {
            return fused;
        }
        // TRIAD on the reconstructed velocities at t/2 and t: k = 1/2.
        let Some(share) = drift_share(Weighing::Triad(FirstVector::Half), Domain::Velocity) else {
            return fused;
        };
        let held = Identified::new(
            self.held_identification(ctx),
            ctx.earth,
            ctx.biases,
            ctx.start_s,
        );
        let held = MooredHeading::new(Box::new(held), ctx, share);
        Box::new(HeldAxisHeading::new(fused, held, ctx.earth, ctx.biases))
    }

    /// The values the filter cannot take.
    pub(super) fn invalid(&self) -> Option<String> {
        if !(self.r > 0.0 && self.r.is_finite()) {
            return Some(format!("method.r = {} must be positive (m²)", self.r));
        }
        if !(self.interval_s >= 0.0 && self.interval_s <= 60.0) {
            return Some(format!(
                "method.interval_s = {} must be in [0, 60] s",
                self.interval_s
            ));
        }
        if self.sway_window_s != 0.0 {
            let updates = self.sway_window_s / self.interval_s;
            if !(self.sway_window_s > 0.0 && self.sway_window_s <= 600.0) {
                return Some(format!(
                    "method.sway_window_s = {} must be 0 or in (0, 600] s",
                    self.sway_window_s
                ));
            }
            if !(self.interval_s > 0.0 && (10.0..=MAX_WINDOW_UPDATES).contains(&updates)) {
                return Some(format!(
                    "method.sway_window_s = {} s must hold 10 to {MAX_WINDOW_UPDATES} updates of method.interval_s = {} s (or set it to 0)",
                    self.sway_window_s, self.interval_s
                ));
            }
        }
        match self.sway {
            Some(b)
                if !(b.period_s > 0.0
                    && b.period_s <= 600.0
                    && b.damping > 0.0
                    && b.damping < 1.0
                    && b.displacement_m > 0.0
                    && b.displacement_m <= 100.0) =>
            {
                Some(format!(
                    "method.sway: need 0 < period_s <= 600 s, 0 < damping < 1, 0 < displacement_m <= 100 m; got {b:?}"
                ))
            }
            _ => None,
        }
    }
}
