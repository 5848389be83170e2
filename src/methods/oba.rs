//! `oba`: optimisation-based alignment, the q-method over every (α, β) pair (eq. 22–23; PSINS `alignWahba`).

use super::{
    estimate_from, noise_floor, with_bias_share, Context, Estimate, SensorBiases, SensorNoise,
    Solver,
};
use crate::earth::Earth;
use crate::identification::{AxisSnapshot, Domain};
use crate::mechanisation::Epoch;
use nalgebra::{Matrix4, SymmetricEigen, UnitQuaternion, Vector3};

/// `[method]` of `oba`.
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
pub struct ObaConfig {
    /// velocity | position: the q-method over apparent velocity or apparent position pairs.
    pub domain: Domain,
    /// The base is moored (true, the default: it sways about a mean heading, it does not turn): the
    /// vertical gyro bias is read from the heading's trend and its share of the heading (k·ε_U·t;
    /// methods::moored_heading, docs/long-runs.md, "The methods that hold the site's axis") is
    /// removed. A trend inconsistent with the bias specification is not used. Set false for a base
    /// that may turn slowly.
    pub moored: bool,
}

impl Default for ObaConfig {
    fn default() -> Self {
        ObaConfig {
            domain: Domain::Velocity,
            moored: true,
        }
    }
}

impl ObaConfig {
    /// The solver at the context's site and sensor.
    pub fn solver(&self, ctx: &Context) -> Oba {
        Oba::new(ctx, self.domain)
    }
}

/// Minimises Σ_k T_s |β_k − C α_k|² with α = V^{b0} (or P^{b0}) and β = V^{i0} (or P^{i0}): q_{b0}^{i0} is the
/// eigenvector of the smallest eigenvalue of K = Σ T_s (L(β) − R(α))ᵀ(L(β) − R(α)). Constant memory.
/// Its σ is the white-noise floor of the configured sensor and the bias specification's share at the
/// site, root-sum-square (no covariance of its own: under linear sway, which it does not model, its
/// error can lie far outside that σ; README, "Accuracy").
pub struct Oba {
    earth: Earth,
    domain: Domain,
    start_s: f64,
    noise: SensorNoise,
    biases: SensorBiases,
    k: Matrix4<f64>,
    last_t: f64,
    latest: Option<Epoch>,
}

impl Oba {
    /// `domain` (at the site, sensor and start time of `ctx`) selects velocity or position pairs.
    pub fn new(ctx: &Context, domain: Domain) -> Self {
        Oba {
            earth: ctx.earth,
            domain,
            start_s: ctx.start_s,
            noise: ctx.noise,
            biases: ctx.biases,
            k: Matrix4::zeros(),
            last_t: 0.0,
            latest: None,
        }
    }
}

/// L(p) q = p∘q for a pure quaternion p = [0; v] (scalar first).
fn left(v: &Vector3<f64>) -> Matrix4<f64> {
    Matrix4::new(
        0.0, -v[0], -v[1], -v[2], v[0], 0.0, -v[2], v[1], v[1], v[2], 0.0, -v[0], v[2], -v[1],
        v[0], 0.0,
    )
}

/// R(p) q = q∘p for a pure quaternion p = [0; v] (scalar first).
fn right(v: &Vector3<f64>) -> Matrix4<f64> {
    Matrix4::new(
        0.0, -v[0], -v[1], -v[2], v[0], 0.0, v[2], -v[1], v[1], -v[2], 0.0, v[0], v[2], v[1],
        -v[0], 0.0,
    )
}

impl Solver for Oba {
    fn name(&self) -> &'static str {
        "oba"
    }

    fn observe(&mut self, epoch: &Epoch, _axes: Option<&[AxisSnapshot; 3]>) {
        let (alpha, beta) = match self.domain {
            Domain::Velocity => (epoch.v_b0, self.earth.v_i0(epoch.t)),
            Domain::Position => (epoch.p_b0, self.earth.p_i0(epoch.t)),
        };
        let ts = epoch.t - self.last_t;
        let m = left(&beta) - right(&alpha);
        self.k += m.tr_mul(&m) * ts;
        self.last_t = epoch.t;
        self.latest = Some(*epoch);
    }

    fn solve(&self) -> Option<Estimate> {
        let estimate = self.solve_own()?;
        Some(with_bias_share(estimate, &self.earth, &self.biases))
    }

    fn solve_own(&self) -> Option<Estimate> {
        let epoch = self.latest?;
        if epoch.t < self.start_s {
            return None;
        }
        // K is symmetric positive semi-definite and finite (inputs are validated), so this converges.
        let eig = SymmetricEigen::new(self.k);
        let (imin, _) = eig
            .eigenvalues
            .iter()
            .enumerate()
            .min_by(|a, b| a.1.total_cmp(b.1))?;
        let v = eig.eigenvectors.column(imin);
        let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(v[0], v[1], v[2], v[3]));
        let c = q.to_rotation_matrix().into_inner();
        Some(estimate_from(
            &self.earth,
            &epoch,
            &c,
            noise_floor(&self.earth, &self.noise, epoch.t),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Quaternion;

    #[test]
    fn left_and_right_products_match_quaternion_multiplication() {
        let v = Vector3::new(0.3, -1.2, 2.0);
        let q = Quaternion::new(0.5, -0.1, 0.7, 0.2);
        let p = Quaternion::new(0.0, v[0], v[1], v[2]);
        let qv = nalgebra::Vector4::new(q.w, q.i, q.j, q.k);
        let pq = p * q;
        let qp = q * p;
        assert!((left(&v) * qv - nalgebra::Vector4::new(pq.w, pq.i, pq.j, pq.k)).norm() < 1e-15);
        assert!((right(&v) * qv - nalgebra::Vector4::new(qp.w, qp.i, qp.j, qp.k)).norm() < 1e-15);
    }
}
