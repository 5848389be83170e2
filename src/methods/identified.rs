//! Identification methods: per-axis parameter filters, then TRIAD on the reconstructed dual vector.
//! `rls`, `akf` and `pkf` (each in its own file, with its own configuration) are configurations of
//! this one solver.
//!
//! Their 1σ per angle (docs/sigma.md) is the root-sum-square of
//! - the filters' formal σ ([`reconstruct`]; for the fused heading, the level from the first vector's
//!   own covariance), which for the absolute-covariance filter (`pkf`) grows with the data misfit
//!   ([`scaled_by_fit`]: the pooled normalised innovations of the three axes, [`fit_factor`], and for
//!   the heading also the fusion's residual, [`fusion_variance_factor`]); the relative-covariance
//!   laws (`rls`, `akf`) are scaled by their innovation variance already;
//! - what the sensor's bias specification puts into any stationary alignment at the site
//!   ([`crate::limit::bias_sigma`], docs/alignment.md eq. 24).

use super::{
    estimate_from, noise_floor, with_bias_share, Estimate, SensorBiases, SensorNoise, Solver,
};
use crate::attitude::skew;
use crate::earth::Earth;
use crate::identification::moored::HeadingDrift;
use crate::identification::{
    fuse_axes, reconstruct, AxisSnapshot, Basis, Disturbance, FirstVector, Fused, Model, NoiseLaw,
    MAX_PARAMS,
};
use crate::mechanisation::Epoch;
use nalgebra::{Matrix2, Matrix3, Matrix3x2, Vector2, Vector3};
use std::cell::OnceCell;

/// Model, filter law and reconstruction of one identification method.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct IdentificationConfig {
    /// Method name.
    #[serde(skip)]
    pub name: &'static str,
    /// Per-axis model.
    pub model: Model,
    /// Gain law.
    pub law: NoiseLaw,
    /// First reconstructed vector.
    pub first: FirstVector,
    /// Tilt random-walk disturbance states, if modelled.
    pub disturbance: Option<Disturbance>,
    /// Measurement-update interval of the axis filters, s (0 = every epoch).
    pub interval_s: f64,
    /// Heading from the rotation-constrained fusion of the three axes (exact models only).
    pub fused: bool,
}

/// Stage 3 of an identification method: keeps the latest epoch and axis snapshots.
pub struct Identified {
    config: IdentificationConfig,
    /// The configuration's model with its normalisers at T_n, for the per-epoch reconstruction.
    basis: Basis,
    earth: Earth,
    biases: SensorBiases,
    start_s: f64,
    /// The latest epoch (its C_b^{b0} gives the current attitude).
    epoch: Option<Epoch>,
    /// The latest snapshots of the three axes (updated every measurement interval).
    axes: Option<[AxisSnapshot; 3]>,
    /// Their pooled innovations' variance factor ([`fit_factor`]), with the snapshots.
    innovations: f64,
    /// Their fusion, when the method fuses (recomputed with the snapshots, not per epoch).
    fused: Option<Fused>,
    /// The fusion's variance factor for the heading's σ ([`fusion_variance_factor`]), with the
    /// fusion: it depends on the snapshots only, not on the epoch.
    fusion_factor: Option<f64>,
    /// The time of the epoch the snapshots were taken at, s.
    update_t: f64,
    /// C_{b0}^{i0} and its 1σ before the bias specification's share, solved from the snapshots at
    /// `update_t` on the first estimate asked for after they were taken (`None` inside: the
    /// reconstruction was degenerate).
    solved: OnceCell<Option<(Matrix3<f64>, Vector3<f64>)>>,
    /// The vertical gyro bias from the heading's trend, on a moored base (the fusion's
    /// `ShapePrior::moored`).
    drift: Option<HeadingDrift>,
}

impl Identified {
    /// The solver for `config` at `earth` with a sensor of bias specification `biases`, producing
    /// estimates from `start_s` on.
    pub fn new(
        config: IdentificationConfig,
        earth: Earth,
        biases: SensorBiases,
        start_s: f64,
    ) -> Self {
        let moored = config.fused && config.model.shape_prior().is_some_and(|p| p.moored);
        let drift = match config.disturbance {
            Some(d) if moored && biases.gyro > 0.0 => {
                Some(HeadingDrift::new(earth, d.arw, biases.gyro, biases.accel))
            }
            _ => None,
        };
        Identified {
            drift,
            basis: config.model.basis(),
            config,
            earth,
            biases,
            start_s,
            epoch: None,
            axes: None,
            innovations: 1.0,
            fused: None,
            fusion_factor: None,
            update_t: 0.0,
            solved: OnceCell::new(),
        }
    }

    /// C_{b0}^{i0} and its 1σ (the filters' formal σ, scaled by the fit where the law is
    /// absolute; without the bias specification's share) from the snapshots, at `t`.
    fn solve_at(&self, axes: &[AxisSnapshot; 3], t: f64) -> Option<(Matrix3<f64>, Vector3<f64>)> {
        let c = &self.config;
        let first = self.basis.first_pair(&self.earth, t, c.first);
        let (c_b0_to_i0, mut sigma) = reconstruct(
            &self.basis,
            &self.earth,
            axes,
            t,
            &first,
            if c.fused {
                Some(self.fused.as_ref()?)
            } else {
                None
            },
        )?;
        if c.fused {
            // The level comes from the first vector alone: its σ is that vector's, not the fusion's.
            let level = first_vector_tilt_sigma(axes, &first.w)?;
            sigma[0] = level[0];
            sigma[1] = level[1];
        }
        if let Some(d) = &c.disturbance {
            let noise = SensorNoise {
                arw: d.arw,
                vrw: d.vrw,
            };
            let innovations = self.innovations;
            // The heading also answers to the fusion's own misfit (the three axes against one rotation).
            let fusion = match &self.fused {
                Some(_) if c.fused => self.fusion_factor?,
                _ => 1.0,
            };
            let factor = Vector3::new(innovations, innovations, innovations.max(fusion));
            sigma = scaled_by_fit(&sigma, &noise_floor(&self.earth, &noise, t), &factor);
        }
        Some((c_b0_to_i0, sigma))
    }
}

impl Solver for Identified {
    fn name(&self) -> &'static str {
        self.config.name
    }

    fn observe(&mut self, epoch: &Epoch, axes: Option<&[AxisSnapshot; 3]>) {
        self.epoch = Some(*epoch);
        if let Some(drift) = self.drift.as_mut() {
            drift.sample(epoch);
        }
        if let Some(axes) = axes {
            // The answer's C_{b0}^{i0} at the previous update (held there when `drift` is kept).
            let answered = std::mem::take(&mut self.solved)
                .into_inner()
                .flatten()
                .map(|(c_b0_to_i0, _)| c_b0_to_i0.transpose());
            self.axes = Some(*axes);
            self.update_t = epoch.t;
            self.innovations = fit_factor(axes);
            if self.config.fused {
                // The vertical bias with the heading at the latest answer's C_{i0}^{b0} (one update
                // old): the fused rotation's own level is not the answer's (that is the first
                // vector's), and a tilt turns the heading's trend at ω_ie cos L times it.
                let row = match (self.drift.as_mut(), answered.as_ref()) {
                    (Some(drift), Some(c_i0_to_b0)) => drift
                        .estimate(c_i0_to_b0)
                        .filter(|b| b.consistent)
                        .map(|b| b.row(&self.earth, self.biases.accel)),
                    _ => None,
                };
                let c = &self.config;
                self.fused = fuse_axes(
                    &self.basis,
                    &self.earth,
                    axes,
                    epoch.t,
                    c.first,
                    row.as_ref(),
                );
                if c.disturbance.is_some() {
                    self.fusion_factor = self
                        .fused
                        .as_ref()
                        .and_then(|f| fusion_variance_factor(axes, f));
                }
                if self.drift.is_some() {
                    // The answer's C_{b0}^{i0} is the heading's reference: solved now, and held
                    // for the estimates until the next update.
                    let solved = self.solve_at(axes, epoch.t);
                    self.solved = OnceCell::from(solved);
                    if let (Some(drift), Some(f), Some((c_b0_to_i0, _))) =
                        (self.drift.as_mut(), self.fused.as_ref(), solved)
                    {
                        drift.offer_reference(epoch.t, &c_b0_to_i0.transpose(), &f.cov);
                    }
                }
            }
        }
    }

    /// The attitude at the latest epoch: C_{b0}^{i0} as the latest snapshots give it (solved at
    /// the epoch they were taken, once), carried to the epoch by its C_b^{b0}. Between two
    /// measurement updates the data add nothing to the fit, so the rotation between the two
    /// inertial frames is held, and only the gyros' attitude moves on.
    fn solve(&self) -> Option<Estimate> {
        let estimate = self.solve_own()?;
        Some(with_bias_share(estimate, &self.earth, &self.biases))
    }

    fn solve_own(&self) -> Option<Estimate> {
        let (epoch, axes) = (self.epoch.as_ref()?, self.axes.as_ref()?);
        if epoch.t < self.start_s {
            return None;
        }
        let (c_b0_to_i0, sigma) = (*self
            .solved
            .get_or_init(|| self.solve_at(axes, self.update_t)))?;
        Some(estimate_from(&self.earth, epoch, &c_b0_to_i0, sigma))
    }
}

/// How the data fit the three axes' model: the pooled normalised innovations squared,
/// χ² = Σ_i Σ_k e_ik² / S_ik over Σ_i n_i degrees of freedom, as the variance factor it vouches
/// for at 95 % confidence ([`variance_factor`]): above 1 when the data misfit the model (σ grows),
/// below 1 when the configured R and sway claim more than the data show (σ shrinks, never below
/// the sensor's own noise floor, which [`scaled_by_fit`] keeps).
pub fn fit_factor(axes: &[AxisSnapshot; 3]) -> f64 {
    let n: u64 = axes.iter().map(|a| a.updates).sum();
    let nis: f64 = axes.iter().map(|a| a.nis_sum).sum();
    if n == 0 {
        return 1.0;
    }
    variance_factor(nis, n as f64)
}

/// The variance factor that a χ² of `dof` degrees of freedom vouches for at 95 % confidence (the
/// innovations' [`fit_factor`], hundreds of degrees of freedom):
/// χ² / χ²_{dof}(5 %), the one-sided upper bound of σ²_true/σ²_model (the 5 % quantile by the
/// Wilson–Hilferty approximation, within 3 % of the exact one from 4 degrees of freedom on). Many
/// degrees of freedom give χ²/dof; few cannot vouch for much less than the model claims (4: 1.4×
/// the plain ratio's 0.25 χ²), so a fit that happens to look good early does not shrink σ.
fn variance_factor(chi2: f64, dof: f64) -> f64 {
    /// The standard-normal 95 % quantile.
    const Z95: f64 = 1.644_853_626_951_472_2;
    let a = 2.0 / (9.0 * dof);
    let quantile = dof * (1.0 - a - Z95 * a.sqrt()).max(0.0).powi(3);
    if quantile > 0.0 {
        chi2 / quantile
    } else {
        f64::INFINITY
    }
}

/// The filter's formal 1σ per angle with the part the data misfit inflates scaled by `factor` (per
/// angle): σ² = min(σ_f², floor²) + factor · max(σ_f² − floor², 0). The share up to the
/// white-noise floor (eq. 25: what the sensor's own random walks leave, carried by the tilt states
/// from the sensor specification) is kept as it is; the rest of the formal variance comes from the
/// measurement and sway model (R, the sway band, the prior) and grows with the misfit.
pub fn scaled_by_fit(
    formal: &Vector3<f64>,
    floor: &Vector3<f64>,
    factor: &Vector3<f64>,
) -> Vector3<f64> {
    Vector3::from_fn(|i, _| {
        let (s2, f2) = (formal[i] * formal[i], floor[i] * floor[i]);
        (s2.min(f2) + factor[i] * (s2 - f2).max(0.0)).sqrt()
    })
}

/// The a-posteriori variance factor of the rotation-constrained fusion, variance-matched for its
/// few degrees of freedom ([`t_variance_factor`]): the weighted residual χ² of the three axes'
/// Earth-rotation parameters against the fused rotation of the basis's i0 vectors (the heading and
/// up columns' free lengths refitted, linear given the rotation), over ν − 2 with ν = 4 degrees of
/// freedom (9 values, 3 + 2 fitted), or ν = 5 with the lengths tied (one length for both columns,
/// their ratio the fit's). Its covariance is that of a least-squares fit, which scales
/// with this factor when the axes disagree with one rotation more than their covariances allow.
/// `None` when a covariance is singular (the fusion would have failed too).
pub fn fusion_variance_factor(axes: &[AxisSnapshot; 3], fused: &Fused) -> Option<f64> {
    // Degrees of freedom: 3 parameters per axis, less the rotation and the free lengths.
    let free = if fused.lengths_tied { 1 } else { 2 };
    let dof = (9 - 3 - free) as f64;
    let a = fused.coefficients;
    let mut normal = Matrix2::zeros();
    let mut rhs = Vector2::zeros();
    let mut parts = Vec::with_capacity(3);
    for (i, s) in axes.iter().enumerate() {
        let w = Matrix3::from_fn(|r, k| s.p[r][k] * s.noise_var).try_inverse()?;
        let row: Vector3<f64> = fused.c_i0_to_b0.row(i).transpose();
        // Axis i's model: x_ij = λ_j (C a_j)_i with λ_0 = 1 and λ_1, λ_2 free, or with the lengths
        // tied one λ for both (the second free length then held at 0).
        let g = Vector3::from_fn(|j, _| row.dot(&a.column(j)));
        let x = Vector3::new(s.x[0] - g[0], s.x[1], s.x[2]);
        let m = if fused.lengths_tied {
            Matrix3x2::new(0.0, 0.0, g[1], 0.0, g[2], 0.0)
        } else {
            Matrix3x2::new(0.0, 0.0, g[1], 0.0, 0.0, g[2])
        };
        normal += m.transpose() * w * m;
        rhs += m.transpose() * w * x;
        parts.push((w, x, m));
    }
    if fused.lengths_tied {
        // The second free length is not in the model: hold it at 0.
        normal[(1, 1)] = 1.0;
    }
    let lengths = normal.try_inverse()? * rhs;
    let chi2: f64 = parts
        .iter()
        .map(|(w, x, m)| {
            let r = x - m * lengths;
            (r.transpose() * w * r)[0]
        })
        .sum();
    Some(t_variance_factor(chi2, dof))
}

/// The variance factor χ²/(ν − 2) of a χ² of ν > 2 degrees of freedom: an error scaled by a σ
/// whose variance factor is estimated as χ²/ν is Student-t with ν degrees of freedom, of variance
/// ν/(ν − 2), so σ² = σ_model² · χ²/(ν − 2) is the one for which RMS(error/σ) is 1 (and
/// |error| > 3σ has probability 1.3 % for ν = 4). For the fusion's four degrees of freedom it is
/// χ²/2: the 95 % bound χ²/χ²_4(5 %) = χ²/0.71 left the heading's σ 1.6× too large at 60 s over
/// the sea states (docs/sigma.md §2).
fn t_variance_factor(chi2: f64, dof: f64) -> f64 {
    chi2 / (dof - 2.0)
}

/// The 1σ tilt of the first reconstructed vector o1 = X·w1 in b0 about the b0 right and forward axes
/// (rad): the three axes are independent, var(o1)_i = w1ᵀ P_i w1, and a change δo1 tilts the unit
/// vector u = o1/|o1| by u × δo1 / |o1|.
fn first_vector_tilt_sigma(axes: &[AxisSnapshot; 3], w1: &[f64; MAX_PARAMS]) -> Option<[f64; 2]> {
    let o1 = Vector3::from_fn(|i, _| axes[i].dot_x(w1));
    let var = Vector3::from_fn(|i, _| axes[i].quadratic_form(w1));
    let u = o1.try_normalize(0.0)?;
    let m = skew(&u) / o1.norm();
    let cov = m * Matrix3::from_diagonal(&var) * m.transpose();
    Some([cov[(0, 0)].max(0.0).sqrt(), cov[(1, 1)].max(0.0).sqrt()])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn axis(nis_sum: f64, updates: u64) -> AxisSnapshot {
        AxisSnapshot {
            n: 1,
            x: [0.0; MAX_PARAMS],
            p: [[0.0; MAX_PARAMS]; MAX_PARAMS],
            noise_var: 1.0,
            nis_sum,
            updates,
        }
    }

    /// The pooled χ² of the three axes, as the factor it vouches for at 95 %: above the plain ratio
    /// χ²/dof, by much for few degrees of freedom and little for many, and below 1 when the data fit
    /// better than the model claims.
    #[test]
    fn the_fit_factor_pools_the_axes_at_95_percent_confidence() {
        let pooled = fit_factor(&[axis(40.0, 10), axis(10.0, 10), axis(10.0, 10)]);
        assert_eq!(pooled, variance_factor(60.0, 30.0));
        assert!(pooled > 2.0 && pooled < 2.0 * 1.7, "{pooled}");
        let good = fit_factor(&[axis(1.0, 1000), axis(2.0, 1000), axis(3.0, 1000)]);
        assert!(good > 0.002 && good < 0.002 * 1.1, "{good}");
        assert_eq!(fit_factor(&[axis(0.0, 0), axis(0.0, 0), axis(0.0, 0)]), 1.0);
        // Against the exact 5 % quantiles of χ²: 4 dof 0.7107, 30 dof 18.493.
        assert!((4.0 / variance_factor(4.0, 4.0) / 0.7107 - 1.0).abs() < 0.03);
        assert!((30.0 / variance_factor(30.0, 30.0) / 18.493 - 1.0).abs() < 0.01);
    }

    /// σ² = σ_model² · χ²/(ν − 2) gives E[(error/σ)²] = E[(ν − 2)/χ²_ν] = 1 for an error of the
    /// model's variance: checked by quadrature over the χ² density of four degrees of freedom,
    /// x e^{−x/2} / 4, against the 95 % bound, which gives about 0.36.
    #[test]
    fn the_fusion_factor_gives_a_unit_rms_of_error_over_sigma() {
        let expect = |factor: &dyn Fn(f64) -> f64| {
            let (dx, mut sum) = (1e-4, 0.0);
            for k in 0..400_000 {
                let x = (k as f64 + 0.5) * dx;
                sum += x * (-x / 2.0).exp() / 4.0 / factor(x) * dx;
            }
            sum
        };
        let t = expect(&|x| t_variance_factor(x, 4.0));
        assert!((t - 1.0).abs() < 1e-3, "{t}");
        let bound = expect(&|x| variance_factor(x, 4.0));
        assert!(bound > 0.3 && bound < 0.4, "{bound}");
    }

    /// Only the formal variance above the noise floor grows with the factor.
    #[test]
    fn the_share_up_to_the_noise_floor_is_kept() {
        let formal = Vector3::new(5.0, 2.0, 1.0);
        let floor = Vector3::new(3.0, 3.0, 3.0);
        let s = scaled_by_fit(&formal, &floor, &Vector3::new(4.0, 4.0, 4.0));
        assert!((s[0] - (9.0f64 + 4.0 * 16.0).sqrt()).abs() < 1e-12);
        assert_eq!(s[1], 2.0);
        assert_eq!(s[2], 1.0);
        assert_eq!(
            scaled_by_fit(&formal, &floor, &Vector3::repeat(1.0)),
            formal
        );
    }
}
