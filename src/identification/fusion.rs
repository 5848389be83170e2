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

use super::filter::AxisSnapshot;
use nalgebra::{Matrix3, Rotation3, SMatrix, SVector, Vector3};

/// Gauss–Newton iterations; the start (TRIAD) is within arc-minutes, so two suffice and three are safe.
const ITERATIONS: usize = 3;

/// Refines C_{i0}^{b0} from `c_i0_to_b0` so that C·A·diag(1, λ2, λ3) best matches the three axes' first
/// three parameters in their covariance metric. Returns the rotation and the 3×3 covariance of the
/// rotation error δ (rad², a small rotation in i0: C = Ĉ·(I + δ×)), or `None` if a matrix is singular.
pub fn fuse(
    axes: &[AxisSnapshot; 3],
    a: &Matrix3<f64>,
    c_i0_to_b0: &Matrix3<f64>,
) -> Option<(Matrix3<f64>, Matrix3<f64>)> {
    let weights: Vec<Matrix3<f64>> = axes
        .iter()
        .map(|s| Matrix3::from_fn(|r, c| s.p[r][c] * s.noise_var).try_inverse())
        .collect::<Option<_>>()?;
    let mut c = *c_i0_to_b0;
    let mut lambda = [1.0, 1.0, 1.0];
    let mut normal = SMatrix::<f64, 5, 5>::zeros();
    for _ in 0..ITERATIONS {
        normal = SMatrix::zeros();
        let mut rhs = SVector::<f64, 5>::zeros();
        for (i, (s, w)) in axes.iter().zip(&weights).enumerate() {
            let row: Vector3<f64> = c.row(i).transpose();
            let mut jac = SMatrix::<f64, 3, 5>::zeros();
            let mut residual = Vector3::zeros();
            for j in 0..3 {
                let aj: Vector3<f64> = a.column(j) * lambda[j];
                residual[j] = s.x[j] - row.dot(&aj);
                // ∂(C(I + δ×)a_j)_i/∂δ = (a_j × c_i)ᵀ; ∂/∂λ_j = (C a_j)_i / λ_j.
                jac.fixed_view_mut::<1, 3>(j, 0)
                    .copy_from(&aj.cross(&row).transpose());
                if j > 0 {
                    jac[(j, 2 + j)] = row.dot(&a.column(j));
                }
            }
            normal += jac.transpose() * w * jac;
            rhs += jac.transpose() * w * residual;
        }
        let step = normal.try_inverse()? * rhs;
        c *= Rotation3::from_scaled_axis(step.fixed_rows::<3>(0).into_owned()).into_inner();
        lambda[1] += step[3];
        lambda[2] += step[4];
    }
    let cov = normal.try_inverse()?;
    Some((c, cov.fixed_view::<3, 3>(0, 0).into_owned()))
}
