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
pub mod moored;
pub mod sway;

pub use basis::{Basis, Domain, Model, Pair, MAX_PARAMS};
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
    /// The fitted i0 coefficient vectors: A + δL·∂A/∂L (the basis's A at the apparent latitude) with
    /// the first column at its fitted length λ1 and the other two at 1, or with the lengths tied the
    /// second at λ2/λ3 (the free lengths, λ2 and λ3 or λ3 alone, are refitted where the axes'
    /// residual is judged).
    pub coefficients: Matrix3<f64>,
    /// Whether the lengths followed the apparent site (a moored row was used): λ3 alone is free.
    pub lengths_tied: bool,
}

/// Fuses the snapshots, starting from the TRIAD solution at `t`; `None` for the truncated power basis or
/// when a covariance is singular. It depends only on the snapshots, so a caller computes it once per
/// measurement update rather than once per epoch. `row` is a further measurement of the apparent
/// axis's offsets (a moored heading's vertical gyro bias, [`moored`]), if any.
pub fn fuse_axes(
    basis: &Basis,
    earth: &Earth,
    axes: &[AxisSnapshot; 3],
    t: f64,
    first: FirstVector,
    row: Option<&fusion::AxisRow>,
) -> Option<Fused> {
    let model = basis.model();
    let a = model.rotation_coefficients(earth)?;
    let (p1, p2) = (
        basis.first_pair(earth, t, first),
        basis.second_pair(earth, t),
    );
    let obs = |w: &[f64; MAX_PARAMS]| Vector3::from_fn(|i, _| axes[i].dot_x(w));
    let start = triad(&p1.r, &p2.r, &obs(&p1.w), &obs(&p2.w))?;
    let a_lat = model.latitude_coefficients(earth)?;
    let a_rate = model.rate_coefficients(earth);
    fusion::fuse(
        axes,
        &a,
        &a_lat,
        a_rate.as_ref(),
        &start.transpose(),
        model.shape_prior()?,
        row,
    )
}

/// C_{b0}^{i0} from three axis snapshots, with 1σ uncertainties [pitch-like, roll-like, yaw-like] (rad).
///
/// The σ are formal: each axis's parameter covariance P_i (scaled by its innovation variance where P is
/// relative), propagated to the tilt of the first vector and the rotation of the second about it.
/// With `fused` (from [`fuse_axes`] on the same snapshots), the heading comes from the
/// rotation-constrained fusion of the three axes and the first vector still sets the level.
/// `first` is the first reconstructed pair at t2 ([`Basis::first_pair`]).
pub fn reconstruct(
    basis: &Basis,
    earth: &Earth,
    axes: &[AxisSnapshot; 3],
    t2: f64,
    first: &Pair,
    fused: Option<&Fused>,
) -> Option<(Matrix3<f64>, Vector3<f64>)> {
    let obs = |w: &[f64; MAX_PARAMS]| Vector3::from_fn(|i, _| axes[i].dot_x(w));
    let o1 = obs(&first.w);
    if let Some(Fused {
        c_i0_to_b0, cov, ..
    }) = fused
    {
        // The second pair is the polar axis: the axis gravity is seen to turn about in b0 (§6.5). It
        // does not move with the Earth's rotation, so a rate off by the gyro bias does not turn it.
        let polar = Vector3::z();
        let c = triad(&first.r, &polar, &o1, &(c_i0_to_b0 * polar))?;
        // δ is a rotation in i0; it turns the axis's horizontal part (length cos L) about up at t2 by
        // −δ·x(t2)/cos L, with x(t2) the equatorial axis under the site at t2.
        let (sx, cx) = (crate::earth::OMEGA_IE * t2).sin_cos();
        let across = Vector3::new(cx, sx, 0.0) / earth.cos_lat();
        let along = |d: Vector3<f64>| (d.transpose() * cov * d)[0].max(0.0).sqrt();
        let sigma = Vector3::new(
            along(c.column(0).into_owned()),
            along(c.column(1).into_owned()),
            along(across),
        );
        return Some((c, sigma));
    }
    // Only the unfused path uses the second reconstructed vector.
    let second = basis.second_pair(earth, t2);
    let o2 = obs(&second.w);
    let c_b0_to_i0 = triad(&first.r, &second.r, &o1, &o2)?;

    // Formal uncertainty: independent axes, var(o_k)_i = w_kᵀ P_i w_k · s_i².
    let var = |w: &[f64; MAX_PARAMS]| Vector3::from_fn(|i, _| axes[i].quadratic_form(w));
    let (var1, var2) = (var(&first.w), var(&second.w));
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
