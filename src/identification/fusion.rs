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
//! When a moored heading measures the vertical gyro bias ([`AxisRow`]) the lengths follow the
//! apparent site instead (`LENGTH_RATE`): the data are exactly those of a site with another
//! latitude, rate and gravity, and a free length would take up what the row says of the rate.
//!
//! A gyro bias also changes the apparent Earth rate: the computed b0 frame drifts at −ε, so gravity
//! turns in it about ω_ie + ε, at a rate off by δω = ε·ω̂_ie, and the first column (∝ ω², as
//! 1 − cos x − x²/2 in position or sin x − x in velocity, times g cL/ω^d) changes its length by
//! 2δω/ω; a vertical accelerometer bias scales every column by ∇_U/g. The first column's length λ1
//! is therefore estimated too, with the prior the sensor's bias specification gives it
//! ([`first_length_sigma`]), unless the lengths follow the apparent site (with the row, above).
//! That column is worth well under 1″ at 600 s, where the prior holds its length; after an hour
//! the data determine the length to about 1e-3, and a length held at 1 was matched by turning the heading instead (−0.08″/s of yaw after 600 s, docs/alignment.md §13).
//!
//! The same drift tilts the apparent Earth-rate axis: gravity turns about ω_ie + ε, whose direction is
//! off the polar axis by ε_⊥/ω_ie, and in the meridian plane that is a change of the angle between
//! gravity and the axis, the apparent latitude (a north accelerometer bias changes it by ∇_N/g). A
//! rotation holding the site's latitude cannot match both gravity's direction and the axis it turns
//! about; the fit then tilts the axis towards the arc gravity has swept, and the heading follows the
//! arc as it grows (≈ ε_U·t/2 after an hour). The latitude offset δL is therefore estimated too, with
//! the prior the bias specification gives it ([`latitude_sigma`]); the heading is then taken from the
//! fitted axis (`identification::reconstruct`), which does not move when the rate is off.

use super::filter::AxisSnapshot;
use super::Fused;
use crate::earth::OMEGA_IE;
use nalgebra::{DMatrix, DVector, Matrix3, Matrix3x2, Rotation3, SMatrix, SVector, Vector3};

/// 1σ of the first column's relative length for a sensor whose biases have 1σ `gyro` (rad/s) and
/// `accel` (m/s²) per axis, at specific force `g` (m/s²): sqrt((2ε/ω_ie)² + (∇/g)²), from
/// δλ1 = 2δω/ω + ∇_U/g with δω = ε·ω̂_ie (one component of ε) and ∇_U (one component of ∇). It does
/// not depend on the time: the length is off by the same factor at any T. Zero holds the length at 1.
pub fn first_length_sigma(gyro: f64, accel: f64, g: f64) -> f64 {
    (2.0 * gyro / OMEGA_IE).hypot(accel / g)
}

/// 1σ of the apparent latitude's offset (rad) for a sensor whose biases have 1σ `gyro` (rad/s) and
/// `accel` (m/s²) per axis, at specific force `g` (m/s²): sqrt((ε/ω_ie)² + (∇/g)²), from
/// δL = ε_⊥/ω_ie + ∇_N/g with ε_⊥ the component of ε across the polar axis in the meridian plane and
/// ∇_N the north accelerometer bias (one component each). Zero holds the latitude at the site's.
pub fn latitude_sigma(gyro: f64, accel: f64, g: f64) -> f64 {
    (gyro / OMEGA_IE).hypot(accel / g)
}

/// Gauss–Newton iterations; the start (TRIAD) is within arc-minutes, so two suffice and three are safe.
const ITERATIONS: usize = 3;

/// 1σ of the apparent Earth rate's relative offset η = δω/ω_ie for a sensor whose gyro biases have
/// 1σ `gyro` (rad/s) per axis: ε/ω_ie, from δω = ε·ω̂_ie (one component of ε).
pub fn rate_sigma(gyro: f64) -> f64 {
    gyro / OMEGA_IE
}

/// The a-priori 1σ of the fusion's shape parameters, all from the bias specification.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ShapePrior {
    /// Of the first column's relative length λ1 about 1 ([`first_length_sigma`]); 0 holds it at 1.
    pub first_length: f64,
    /// Of the apparent latitude's offset δL about 0, rad ([`latitude_sigma`]); 0 holds it at 0.
    pub latitude: f64,
    /// Of the apparent Earth rate's relative offset η about 0 ([`rate_sigma`]), the prior of the
    /// axis filters' rate columns (each of the two carries √2 times it, so that together they carry
    /// it once, `Model::p0_sigma`); 0 holds it at 0 (and the fusion leaves those columns out).
    pub rate: f64,
    /// Whether the base is moored (a bounded heading): the heading's trend then measures the vertical
    /// gyro bias ([`super::moored`]), a row of the fit on δL and η ([`AxisRow`]).
    pub moored: bool,
}

/// A measurement of the apparent axis's offsets: `value` = `latitude`·δL + `rate`·η, within
/// `variance` (the vertical gyro bias from a moored heading, [`super::moored::VerticalBias::row`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisRow {
    /// The measured combination (rad).
    pub value: f64,
    /// Its variance (rad²).
    pub variance: f64,
    /// Coefficient of δL.
    pub latitude: f64,
    /// Coefficient of η; with η held (no rate columns) its part, at η's prior σ, is noise.
    pub rate: f64,
}

/// How the first two columns' lengths follow the up column's λ3 and the rate offset η on an apparent
/// site (a static base whose gyro bias turns gravity about ω_ie + ε): λ_j = λ3·(1 + η)^k_j, as the
/// leading terms of the first two columns go as ω² and ω (docs/alignment.md §6.5, "The lengths of
/// an apparent site"). Used when the row is given: without it, η is only its prior until the data
/// resolve it after hours, and free lengths keep the heading from following η's error.
const LENGTH_RATE: [i32; 2] = [2, 1];

/// Unknowns of the fit: the rotation δ (3), the column lengths λ1..λ3, the latitude offset δL and the
/// rate offset η.
const UNKNOWNS: usize = 8;

/// Refines C_{i0}^{b0} from `c_i0_to_b0` so that C·(A + δL·A_L)·diag(λ1, λ2, λ3) best matches the
/// three axes' first three parameters, and η·λ_j·C·A_η e_j their rate columns (`a_rate`, when the
/// model has them and `prior.rate` > 0), in their covariance metric (A_L = ∂A/∂L, `a_lat`), with
/// λ1 = 1 and δL = 0 a priori within `prior` (a zero σ holds its parameter; η's prior is already in
/// the axes' rate columns), and `row` as one more measurement of δL and η when given. With a row and
/// the rate columns, λ1 and λ2 are not fitted but follow λ3 and η as on an apparent site
/// (`LENGTH_RATE`; λ1's prior is then not used). Returns the rotation, the 3×3 covariance of the
/// rotation error δ (rad², a small rotation in i0: C = Ĉ·(I + δ×)), the fitted shape (A + δL·A_L
/// with its first column at the fitted length λ1 and, when the lengths are tied, its second at
/// λ2/λ3 = 1 + η) and whether they were tied, as [`Fused`], or `None` if a matrix is singular.
pub fn fuse(
    axes: &[AxisSnapshot; 3],
    a: &Matrix3<f64>,
    a_lat: &Matrix3<f64>,
    a_rate: Option<&Matrix3x2<f64>>,
    c_i0_to_b0: &Matrix3<f64>,
    prior: ShapePrior,
    row: Option<&AxisRow>,
) -> Option<Fused> {
    let a_rate = a_rate.filter(|_| prior.rate > 0.0);
    // The axes' parameters the fit uses: the three rotation columns, then the two rate columns.
    let used: &[usize] = if a_rate.is_some() {
        &[0, 1, 2, 5, 6]
    } else {
        &[0, 1, 2]
    };
    let m = used.len();
    let weights: Vec<DMatrix<f64>> = axes
        .iter()
        .map(|s| DMatrix::from_fn(m, m, |r, c| s.p[used[r]][used[c]] * s.noise_var).try_inverse())
        .collect::<Option<_>>()?;
    let mut c = *c_i0_to_b0;
    let mut lambda = [1.0, 1.0, 1.0];
    let mut lat = 0.0;
    let mut eta = 0.0;
    // With the vertical gyro bias measured (and the rate fitted), the lengths follow the apparent
    // site (see `LENGTH_RATE`); with η held a tie would make them follow η's error.
    let tied = row.is_some() && a_rate.is_some();
    let mut normal = SMatrix::<f64, UNKNOWNS, UNKNOWNS>::zeros();
    for _ in 0..ITERATIONS {
        normal = SMatrix::zeros();
        let mut rhs = SVector::<f64, UNKNOWNS>::zeros();
        for (i, (s, w)) in axes.iter().zip(&weights).enumerate() {
            let row: Vector3<f64> = c.row(i).transpose();
            let mut jac = DMatrix::<f64>::zeros(m, UNKNOWNS);
            let mut residual = DVector::<f64>::zeros(m);
            for j in 0..3 {
                let shape: Vector3<f64> = a.column(j) + a_lat.column(j) * lat;
                let aj = shape * lambda[j];
                residual[j] = s.x[j] - row.dot(&aj);
                // ∂(C(I + δ×)a_j)_i/∂δ = (a_j × c_i)ᵀ; ∂/∂λ_j = (C shape_j)_i; ∂/∂δL = λ_j (C A_L e_j)_i.
                jac.view_mut((j, 0), (1, 3))
                    .copy_from(&aj.cross(&row).transpose());
                jac[(j, 3 + j)] = row.dot(&shape);
                jac[(j, 6)] = lambda[j] * row.dot(&a_lat.column(j));
            }
            if let Some(ar) = a_rate {
                // Rate column k (of the first two columns): x = η λ_k (C A_η e_k)_i.
                for k in 0..2 {
                    let rk: Vector3<f64> = ar.column(k).into_owned();
                    residual[3 + k] = s.x[5 + k] - eta * lambda[k] * row.dot(&rk);
                    jac.view_mut((3 + k, 0), (1, 3))
                        .copy_from(&(rk * (eta * lambda[k])).cross(&row).transpose());
                    jac[(3 + k, 3 + k)] = eta * row.dot(&rk);
                    jac[(3 + k, 7)] = lambda[k] * row.dot(&rk);
                }
            }
            if tied {
                // λ_j = λ3 (1 + η)^k_j: ∂/∂λ3 and ∂/∂η take over the first two lengths' columns.
                for r in 0..m {
                    for (j, &k) in LENGTH_RATE.iter().enumerate() {
                        let d = std::mem::take(&mut jac[(r, 3 + j)]);
                        jac[(r, 5)] += (1.0 + eta).powi(k) * d;
                        jac[(r, 7)] += f64::from(k) * lambda[2] * (1.0 + eta).powi(k - 1) * d;
                    }
                }
            }
            let jw = jac.transpose() * w;
            normal += &jw * &jac;
            rhs += &jw * &residual;
        }
        if let Some(r) = row {
            // value = a·δL + b·η; with η held its part is noise at η's prior σ.
            let (b, variance) = match a_rate {
                Some(_) => (r.rate, r.variance),
                None => (0.0, r.variance + (r.rate * prior.rate).powi(2)),
            };
            let (jac, information) = ([(6, r.latitude), (7, b)], variance.recip());
            let residual = r.value - r.latitude * lat - b * eta;
            for (k, a) in jac {
                rhs[k] += information * a * residual;
                for (l, c) in jac {
                    normal[(k, l)] += information * a * c;
                }
            }
        }
        // The priors λ1 = 1 ± σ and δL = 0 ± σ; a zero σ holds the parameter (row and column
        // decoupled), and so does the absence of rate columns for η.
        let held_rate = if a_rate.is_some() { None } else { Some(0.0) };
        for (k, sigma, value, nominal) in [
            (3, Some(prior.first_length), lambda[0], 1.0),
            (6, Some(prior.latitude), lat, 0.0),
            (7, held_rate, eta, 0.0),
        ] {
            match sigma {
                Some(sigma) if sigma > 0.0 => {
                    let information = sigma.powi(-2);
                    normal[(k, k)] += information;
                    rhs[k] += information * (nominal - value);
                }
                Some(_) => {
                    normal.row_mut(k).fill(0.0);
                    normal.column_mut(k).fill(0.0);
                    normal[(k, k)] = 1.0;
                    rhs[k] = 0.0;
                }
                None => {}
            }
        }
        if tied {
            // λ1 and λ2 are no unknowns of their own (λ1's prior, added above, goes with its row).
            for k in [3, 4] {
                normal.row_mut(k).fill(0.0);
                normal.column_mut(k).fill(0.0);
                normal[(k, k)] = 1.0;
                rhs[k] = 0.0;
            }
        }
        let step = normal.try_inverse()? * rhs;
        c *= Rotation3::from_scaled_axis(step.fixed_rows::<3>(0).into_owned()).into_inner();
        for (l, d) in lambda.iter_mut().zip(step.fixed_rows::<3>(3).iter()) {
            *l += d;
        }
        lat += step[6];
        eta += step[7];
        if tied {
            for (j, &k) in LENGTH_RATE.iter().enumerate() {
                lambda[j] = lambda[2] * (1.0 + eta).powi(k);
            }
        }
    }
    let cov = normal.try_inverse()?;
    let mut shape = a + a_lat * lat;
    shape.column_mut(0).scale_mut(lambda[0]);
    if tied {
        shape.column_mut(1).scale_mut(lambda[1] / lambda[2]);
    }
    Some(Fused {
        c_i0_to_b0: c,
        cov: cov.fixed_view::<3, 3>(0, 0).into_owned(),
        coefficients: shape,
        lengths_tied: tied,
    })
}
