//! Rotation-constrained fusion of the three axes' identifications (our addition for exact models).
//!
//! Each axis filter estimates its parameters freely, but for an exact model (eq. 15, 16) the
//! Earth-rotation parameters of every axis are one rotation applied to known i0 vectors:
//! X_i[0..3] = (C_{i0}^{b0} A)_i with A's columns the i0 coefficient vectors of the basis. Fitting that
//! single rotation to the three axes' Gaussian posteriors N(X̂_i, P_i) (weighted least squares on
//! SO(3), Gauss–Newton from the TRIAD solution) uses the information of every column, including the
//! weak t⁴ column that a free per-axis fit must otherwise trade against the heading column.
//!
//! Sensor biases do not fit a rigid rotation: a gyro bias ε tilts C_b^{b0} by ε·t, which adds
//! g(ε × u)·t³/6 to P^{b0} (the shape of the heading column), and an accelerometer bias ∇ adds ∇·t²/2
//! (the shape of the up column). Their components across each column rotate it (the unobservable part
//! that sets the limit of eq. 24); their components along it change its length. The heading and up
//! columns therefore get a free length (λ2, λ3); only their directions are tied to the rotation.
//!
//! A gyro bias also changes the apparent Earth rate: the computed b0 frame drifts at −ε, so gravity
//! turns in it about ω_ie + ε, at a rate off by δω = ε·ω̂_ie, and the first column (∝ ω², as
//! 1 − cos x − x²/2 in position or sin x − x in velocity, times g cL/ω^d) changes its length by
//! 2δω/ω; a vertical accelerometer bias scales every column by ∇_U/g. The first column's length λ1
//! is therefore estimated too, with the prior the sensor's bias specification gives it
//! ([`first_length_sigma`]). That column is worth well under 1″ at 600 s, where the prior holds its
//! length; after an hour the data determine the length to about 1e-3, and a length held at 1 was
//! matched by turning the heading instead (−0.08″/s of yaw after 600 s, docs/alignment.md §13).

use super::filter::AxisSnapshot;
use crate::earth::OMEGA_IE;
use nalgebra::{Matrix3, Rotation3, SMatrix, SVector, Vector3};

/// 1σ of the first column's relative length for a sensor whose biases have 1σ `gyro` (rad/s) and
/// `accel` (m/s²) per axis, at specific force `g` (m/s²): sqrt((2ε/ω_ie)² + (∇/g)²), from
/// δλ1 = 2δω/ω + ∇_U/g with δω = ε·ω̂_ie (one component of ε) and ∇_U (one component of ∇). It does
/// not depend on the time: the length is off by the same factor at any T. Zero holds the length at 1.
pub fn first_length_sigma(gyro: f64, accel: f64, g: f64) -> f64 {
    (2.0 * gyro / OMEGA_IE).hypot(accel / g)
}

/// Gauss–Newton iterations; the start (TRIAD) is within arc-minutes, so two suffice and three are safe.
const ITERATIONS: usize = 3;

/// Refines C_{i0}^{b0} from `c_i0_to_b0` so that C·A·diag(λ1, λ2, λ3) best matches the three axes'
/// first three parameters in their covariance metric, with λ1 = 1 ± `first_length_sigma` a priori
/// (held at 1 when it is 0). Returns the rotation and the 3×3 covariance of the rotation error δ
/// (rad², a small rotation in i0: C = Ĉ·(I + δ×)), or `None` if a matrix is singular.
pub fn fuse(
    axes: &[AxisSnapshot; 3],
    a: &Matrix3<f64>,
    c_i0_to_b0: &Matrix3<f64>,
    first_length_sigma: f64,
) -> Option<(Matrix3<f64>, Matrix3<f64>)> {
    let weights: Vec<Matrix3<f64>> = axes
        .iter()
        .map(|s| Matrix3::from_fn(|r, c| s.p[r][c] * s.noise_var).try_inverse())
        .collect::<Option<_>>()?;
    let mut c = *c_i0_to_b0;
    let mut lambda = [1.0, 1.0, 1.0];
    let mut normal = SMatrix::<f64, 6, 6>::zeros();
    for _ in 0..ITERATIONS {
        normal = SMatrix::zeros();
        let mut rhs = SVector::<f64, 6>::zeros();
        for (i, (s, w)) in axes.iter().zip(&weights).enumerate() {
            let row: Vector3<f64> = c.row(i).transpose();
            let mut jac = SMatrix::<f64, 3, 6>::zeros();
            let mut residual = Vector3::zeros();
            for j in 0..3 {
                let aj: Vector3<f64> = a.column(j) * lambda[j];
                residual[j] = s.x[j] - row.dot(&aj);
                // ∂(C(I + δ×)a_j)_i/∂δ = (a_j × c_i)ᵀ; ∂/∂λ_j = (C a_j)_i / λ_j.
                jac.fixed_view_mut::<1, 3>(j, 0)
                    .copy_from(&aj.cross(&row).transpose());
                jac[(j, 3 + j)] = row.dot(&a.column(j));
            }
            normal += jac.transpose() * w * jac;
            rhs += jac.transpose() * w * residual;
        }
        // The prior λ1 = 1 ± first_length_sigma; a zero σ holds λ1 (its row and column decoupled).
        if first_length_sigma > 0.0 {
            let prior = first_length_sigma.powi(-2);
            normal[(3, 3)] += prior;
            rhs[3] += prior * (1.0 - lambda[0]);
        } else {
            normal.row_mut(3).fill(0.0);
            normal.column_mut(3).fill(0.0);
            normal[(3, 3)] = 1.0;
            rhs[3] = 0.0;
        }
        let step = normal.try_inverse()? * rhs;
        c *= Rotation3::from_scaled_axis(step.fixed_rows::<3>(0).into_owned()).into_inner();
        for (l, d) in lambda.iter_mut().zip(step.fixed_rows::<3>(3).iter()) {
            *l += d;
        }
    }
    let cov = normal.try_inverse()?;
    Some((c, cov.fixed_view::<3, 3>(0, 0).into_owned()))
}
