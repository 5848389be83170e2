//! Apparent-velocity parameter identification (docs/alignment.md §5, §6).
//!
//! Each b0 axis i carries its own linear model z_i(t) = H(t)·X_i (the measurement is that axis of
//! V^{b0} or P^{b0}) and its own filter. The three axes share nothing mutable: [`AxisFilter`] is a
//! plain value, so a caller may update the three on three threads and get bit-identical results.
//! Stacking the three parameter rows gives the 3×n matrix X whose columns are b0 vectors;
//! [`reconstruct`] rebuilds the dual vector from X and solves C_{b0}^{i0} by TRIAD (eq. 17, 18).

pub mod basis;
pub mod coloured;
pub mod filter;
pub mod fusion;
pub mod sway;

pub use basis::{Domain, Model, MAX_PARAMS};
pub use coloured::{ColouredFilter, MAX_AR_ORDER};
pub use filter::{AxisFilter, AxisSnapshot, Disturbance, NoiseLaw, SwayBand, SwayLines};

use crate::earth::Earth;
use crate::triad::triad;
use nalgebra::{Matrix3, Vector3};

/// Where the first vector of the reconstructed pair is taken (§5.3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FirstVector {
    /// t1 = t2/2, the traditional choice.
    Half,
    /// t1 → 0: the model's limiting direction, the up specific force at t0 (eq. 18).
    Initial,
    /// The model's specific force at t2, dV̂/dt(t2) against f^{i0}(t2): the current up direction, which
    /// carries the gyro drift accumulated in C_b^{b0} up to t2, so the level of the CURRENT attitude
    /// is not lagged by the drift (our variant; §11 reading (b) shows the lag of the other choices).
    Current,
}

/// The rotation-constrained fusion of three axis snapshots (exact models only, see [`fusion`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fused {
    /// C_{i0}^{b0} fitted to the three axes.
    pub c_i0_to_b0: Matrix3<f64>,
    /// Covariance of its error δ (rad², a small rotation in i0).
    pub cov: Matrix3<f64>,
}

/// Fuses the snapshots, starting from the TRIAD solution at `t`; `None` for the truncated power basis or
/// when a covariance is singular. It depends only on the snapshots, so a caller computes it once per
/// measurement update rather than once per epoch.
pub fn fuse_axes(
    model: &Model,
    earth: &Earth,
    axes: &[AxisSnapshot; 3],
    t: f64,
    first: FirstVector,
) -> Option<Fused> {
    let a = model.rotation_coefficients(earth)?;
    let pairs = model.pairs(earth, t, first);
    let obs = |w: &[f64; MAX_PARAMS]| Vector3::from_fn(|i, _| axes[i].dot_x(w));
    let start = triad(&pairs.r1, &pairs.r2, &obs(&pairs.w1), &obs(&pairs.w2))?;
    let (c_i0_to_b0, cov) =
        fusion::fuse(axes, &a, &start.transpose(), model.first_length_sigma()?)?;
    Some(Fused { c_i0_to_b0, cov })
}

/// C_{b0}^{i0} from three axis snapshots, with 1σ uncertainties [pitch-like, roll-like, yaw-like] (rad).
///
/// The σ are formal: each axis's parameter covariance P_i (scaled by its innovation variance where P is
/// relative), propagated to the tilt of the first vector and the rotation of the second about it.
/// With `fused` (from [`fuse_axes`] on the same snapshots), the heading comes from the
/// rotation-constrained fusion of the three axes and the first vector still sets the level.
pub fn reconstruct(
    model: &Model,
    earth: &Earth,
    axes: &[AxisSnapshot; 3],
    t2: f64,
    first: FirstVector,
    fused: Option<&Fused>,
) -> Option<(Matrix3<f64>, Vector3<f64>)> {
    let pairs = model.pairs(earth, t2, first);
    let obs = |w: &[f64; MAX_PARAMS]| Vector3::from_fn(|i, _| axes[i].dot_x(w));
    let o1 = obs(&pairs.w1);
    if let Some(Fused { c_i0_to_b0, cov }) = fused {
        let east = Vector3::y();
        let c = triad(&pairs.r1, &east, &o1, &(c_i0_to_b0 * east))?;
        // δ is a rotation in i0; project on the body's t0 right and forward axes and on up at t0.
        let up0 = earth.f_i0(0.0).normalize();
        let along = |d: Vector3<f64>| (d.transpose() * cov * d)[0].max(0.0).sqrt();
        let sigma = Vector3::new(
            along(c.column(0).into_owned()),
            along(c.column(1).into_owned()),
            along(up0),
        );
        return Some((c, sigma));
    }
    // Only the unfused path uses the second reconstructed vector.
    let o2 = obs(&pairs.w2);
    let c_b0_to_i0 = triad(&pairs.r1, &pairs.r2, &o1, &o2)?;

    // Formal uncertainty: independent axes, var(o_k)_i = w_kᵀ P_i w_k · s_i².
    let var = |w: &[f64; MAX_PARAMS]| Vector3::from_fn(|i, _| axes[i].quadratic_form(w));
    let (var1, var2) = (var(&pairs.w1), var(&pairs.w2));
    let u = o1.normalize();
    let o2_perp = o2 - u * o2.dot(&u);
    let m = u.cross(&o2_perp).normalize();
    let n = m.cross(&u);
    let proj = |dir: &Vector3<f64>, v: &Vector3<f64>| dir.component_mul(dir).dot(v).sqrt();
    let sigma = Vector3::new(
        proj(&n, &var1) / o1.norm(),
        proj(&m, &var1) / o1.norm(),
        proj(&m, &var2) / o2_perp.norm(),
    );
    Some((c_b0_to_i0, sigma))
}
