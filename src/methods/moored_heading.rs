//! The vertical gyro bias's share of the heading, removed on a moored base, for the methods that hold
//! the site's Earth-rate axis (`trad`, `rls`, `akf`, `oba`, and moored `pkf`'s held-axis heading,
//! `methods::held_axis_heading`; issue 12, docs/long-runs.md, "The methods that hold the site's
//! axis, on a moored base").
//!
//! A vertical gyro bias ε_U turns the computed body frame about up by ε_U·t; to first order it also
//! tilts it about east by ε_U·ω_ie cos L·t²/2 (the commutator with the Earth's rotation), so the
//! computed apparent velocity gains g·ε_U·ω_ie cos L·t³/6 towards north. A method that holds the
//! site's axis turns its C_{b0}^{i0} about up by θ_U to match that, and the heading it reports at t
//! carries the difference, k·ε_U·t with k = 1 − θ_U/(ε_U t). k depends only on how the method weighs
//! gravity's path ([`drift_share`]): 1/2 for TRIAD on the velocities at t/2 and t (`trad`, and `rls`
//! and `akf` with their first vector at t/2), 5/9 for the q-method's least squares over the
//! velocities in [0, t] (`oba`), 5/8 for either on apparent positions; measured within 1 % on
//! bias-only runs up to 1 h (`tests/long_run.rs`).
//!
//! [`MooredHeading`] wraps such a method's solver: it reads the trend from the heading computed with
//! the method's own answer ([`HeadingDrift`], the estimator moored `pkf` uses), weighs it against the
//! bias specification ([`posterior`]: early, a sway's leakage makes the trend worth little) and
//! turns the answer at t about up by −k·ε̃_U·t (and the attitude it implies at t0 by +(1 − k)·ε̃_U·t,
//! the part θ_U of C_{b0}^{i0}), adding (k·σ̃·t)² to the heading's variance. The trend
//! seen with the answer's level includes that level's coupling (ω_ie cos L times the east tilt),
//! which the method's heading carries in the same share, so it is removed with ε_U. An estimate
//! inconsistent with the bias specification (a turning ship) is not used: the answer is then the
//! wrapped method's, unchanged.

use super::{Context, Estimate, Solver};
use crate::attitude::turned_about_up;
use crate::earth::Earth;
use crate::identification::moored::{HeadingDrift, VerticalBias};
use crate::identification::{AxisSnapshot, Domain, FirstVector};
use crate::mechanisation::Epoch;
use nalgebra::{Matrix3, Rotation3};

/// s, how often ε̂_U is refreshed from the wrapped method's answer (the heading is sampled as often).
const REFRESH_S: f64 = 1.0;

/// The pairs a method fits gravity's path with, for its share k of ε_U·t.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Weighing {
    /// TRIAD on the vectors (or their derivative) at two epochs: the second at t, the first where
    /// [`FirstVector`] says.
    Triad(FirstVector),
    /// Least squares over every epoch in [0, t], equally weighted (the q-method of `oba`).
    LeastSquares,
}

/// k, the share of ε_U·t a method holding the site's axis carries into its heading at t (see the
/// module's text; docs/long-runs.md derives each), where it is exact. With V^{b0} gaining c·t³
/// towards north (c·t⁴/4 in position), and a rotation θ_U about up and θ_E about east moving the
/// reference's north component by (θ_U·ω cos L/2)·t² − θ_E·t (velocity; (θ_U·ω cos L/6)·t³ −
/// θ_E·t²/2 in position), the method's fit of θ_U gives k = 1 − θ_U/(ε_U t). `None` for the first
/// vector at t → 0 or at t (`first = "initial"`, `"current"`): to first order in ω_ie·t their k is
/// 2/3 and 1/3, but the cubic's reconstruction moves it with t (0.66 → 0.58 and 0.34 → 0.51 from
/// 600 s to 1 h, biases only), so no share is removed there.
pub fn drift_share(weighing: Weighing, domain: Domain) -> Option<f64> {
    match (weighing, domain) {
        // t³ through t² and t at t/2 and t: θ_U = ε_U·t/2.
        (Weighing::Triad(FirstVector::Half), Domain::Velocity) => Some(0.5),
        // t⁴ through t³ and t² at t/2 and t: θ_U = 3/8·ε_U·t.
        (Weighing::Triad(FirstVector::Half), Domain::Position) => Some(5.0 / 8.0),
        (Weighing::Triad(FirstVector::Initial | FirstVector::Current), _) => None,
        // t³ projected on t², t over [0, t]: 4/3 of t², θ_U = 4/9·ε_U·t.
        (Weighing::LeastSquares, Domain::Velocity) => Some(5.0 / 9.0),
        // t⁴ projected on t³, t² over [0, t]: 3/2 of t³, θ_U = 3/8·ε_U·t.
        (Weighing::LeastSquares, Domain::Position) => Some(5.0 / 8.0),
    }
}

/// A method's solver with the vertical gyro bias's share of its heading removed (see the module's
/// text).
pub struct MooredHeading {
    inner: Box<dyn Solver>,
    earth: Earth,
    /// k of [`drift_share`].
    share: f64,
    /// rad/s, 1σ of the gyro biases per axis (the trend's prior).
    gyro: f64,
    drift: HeadingDrift,
    /// How far the answer still moves, for the heading's reference.
    settling: Settling,
    /// s, time of the next refresh of `trend`.
    next_t: f64,
    /// The heading's trend to remove and its 1σ (rad/s, [`posterior`]) at the latest refresh, when
    /// the estimate is consistent with the bias specification.
    trend: Option<(f64, f64)>,
}

impl MooredHeading {
    /// Wraps `inner`, whose heading carries `share`·ε_U·t, at the site and for the sensor (angle
    /// random walk, bias 1σ) of `ctx`.
    pub fn new(inner: Box<dyn Solver>, ctx: &Context, share: f64) -> Self {
        let (gyro, accel) = (ctx.biases.gyro, ctx.biases.accel);
        MooredHeading {
            inner,
            earth: ctx.earth,
            share,
            gyro,
            drift: HeadingDrift::new(ctx.earth, ctx.noise.arw, gyro, accel),
            settling: Settling::default(),
            next_t: 0.0,
            trend: None,
        }
    }

    /// Whether the heading's trend is being removed (it agrees with the bias specification); when
    /// not, the answer is the wrapped method's, which carries its share of ε_U·t.
    pub fn removes_trend(&self) -> bool {
        self.trend.is_some()
    }

    /// `estimate` with the heading's trend removed (its share k at t and 1 − k at t0), and the
    /// trend's σ at t root-sum-squared to the heading's; unchanged while no trend is removed.
    fn correct(&self, estimate: Estimate) -> Estimate {
        match self.trend {
            Some((rate, sigma)) => {
                let drift = rate * estimate.t;
                let (k, t) = (self.share, estimate.t);
                corrected(&estimate, k * drift, (1.0 - k) * drift, k * sigma * t)
            }
            None => estimate,
        }
    }
}

impl Solver for MooredHeading {
    fn name(&self) -> &'static str {
        self.inner.name()
    }

    fn observe(&mut self, epoch: &Epoch, axes: Option<&[AxisSnapshot; 3]>) {
        self.inner.observe(epoch, axes);
        self.drift.sample(epoch);
        if epoch.t < self.next_t {
            return;
        }
        self.next_t = epoch.t + REFRESH_S;
        let Some(answer) = self.inner.solve_own() else {
            return;
        };
        let c_i0_to_b0 = (self.earth.c_e_to_n().transpose() * answer.c_b_to_n0).transpose();
        if let Some(change) = self.settling.change(epoch.t, &c_i0_to_b0) {
            // How far the answer may still move: its own σ per angle (in n; without the bias
            // specification's share, a fixed offset the answer keeps, not a movement) and, since
            // the own σ of `trad` and `oba` is the white-noise floor, at least its change since
            // half its time.
            let own = answer.sigma.component_mul(&answer.sigma);
            let cov = Matrix3::from_diagonal(&own.add_scalar(change * change / 3.0));
            self.drift.offer_reference(epoch.t, &c_i0_to_b0, &cov);
        }
        self.trend = self
            .drift
            .estimate(&c_i0_to_b0)
            .filter(|b| b.consistent)
            .map(|b| posterior(&b, self.gyro));
    }

    fn solve(&self) -> Option<Estimate> {
        Some(self.correct(self.inner.solve()?))
    }

    fn solve_own(&self) -> Option<Estimate> {
        Some(self.correct(self.inner.solve_own()?))
    }
}

/// The change of the answer's C_{i0}^{b0} over each doubling of its time: for an estimate whose
/// error falls as a power of t, the change from t/2 to t is of the size of the error at t/2, and more
/// than that at t. Judged once per doubling, so it costs nothing and keeps one rotation.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Settling {
    /// The time (s) and C_{i0}^{b0} of the last judgement.
    anchor: Option<(f64, Matrix3<f64>)>,
}

impl Settling {
    /// The rotation angle (rad) between the answer at `t` and at the last judgement, when `t` is at
    /// least twice that judgement's time and the angle is finite (the first call only anchors).
    fn change(&mut self, t: f64, c_i0_to_b0: &Matrix3<f64>) -> Option<f64> {
        let change = match self.anchor {
            Some((at, _)) if t < 2.0 * at => return None,
            // The rotation vector's norm: `angle()`'s acos is NaN just above 1 for tiny rotations.
            Some((_, c)) => Some(
                Rotation3::from_matrix_unchecked(c.transpose() * c_i0_to_b0)
                    .scaled_axis()
                    .norm(),
            )
            .filter(|a| a.is_finite()),
            None => None,
        };
        self.anchor = Some((t, *c_i0_to_b0));
        change
    }
}

/// The heading's trend and its 1σ (rad/s) given the measurement `b` and the prior: the vertical bias
/// at the specification's 1σ `gyro` (rad/s), and the angle random walk's trend and the level's
/// coupling at theirs (the part of `b.sigma` beyond `b.leakage`), all of which the method's heading
/// carries in its share. Only the sway's leakage is noise. The linear minimum-variance estimate:
/// early, while the leakage dwarfs the specification, little is removed; once it has died away
/// (as T⁻⁵), all of the trend.
fn posterior(b: &VerticalBias, gyro: f64) -> (f64, f64) {
    let noise = b.leakage * b.leakage;
    let prior = gyro * gyro + (b.sigma * b.sigma - noise).max(0.0);
    if !noise.is_finite() || !prior.is_finite() {
        // A trend worth nothing: none of it removed, its share's spread the prior's.
        return (0.0, gyro);
    }
    if prior + noise <= 0.0 {
        return (b.rate, 0.0);
    }
    let gain = prior / (prior + noise);
    (gain * b.rate, (gain * noise).sqrt())
}

/// `estimate` with the share of the heading's trend removed: C_b^n at t turned about up by −`now`
/// (rad: its yaw, counter-clockwise about up, less `now`) and C_b^n at t0 by +`start` (rad), the
/// heading's σ root-sum-squared with `sigma` (rad). At t the heading carries k·ε_U·t: the
/// gyro-propagated frame's ε_U·t less the θ_U the method turned C_{b0}^{i0} by; at t0, C_{b0}^{i0}
/// alone, −θ_U = −(1 − k)·ε_U·t. The two no longer compose through the propagated C_b^{b0}, whose own
/// ε_U·t is what the correction at t accounts for. Both turn about their own frame's up, so pitch and
/// roll stay as they were.
fn corrected(estimate: &Estimate, now: f64, start: f64, sigma: f64) -> Estimate {
    let mut s = estimate.sigma;
    s[2] = s[2].hypot(sigma);
    Estimate {
        c_b_to_n: turned_about_up(-now, &estimate.c_b_to_n),
        c_b_to_n0: turned_about_up(start, &estimate.c_b_to_n0),
        sigma: s,
        ..*estimate
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::attitude::dcm_to_euler;
    use crate::earth::DEG;
    use nalgebra::Vector3;

    #[test]
    fn the_correction_turns_each_heading_alone() {
        let earth = Earth::new(40.0 * DEG, 0.0);
        let t = 1234.0;
        let c_b0_to_i0 = Rotation3::from_euler_angles(0.1, -0.2, 0.7).into_inner();
        let c_b_to_b0 = Rotation3::from_euler_angles(0.01, 0.02, -0.03).into_inner();
        let estimate = Estimate {
            t,
            sample_t: t,
            c_b_to_n: earth.c_i0_to_n(t) * c_b0_to_i0 * c_b_to_b0,
            c_b_to_n0: earth.c_e_to_n() * c_b0_to_i0,
            sigma: Vector3::new(1e-4, 2e-4, 3e-4),
        };
        let (now, start) = (1e-3, 2e-3);
        let c = corrected(&estimate, now, start, 4e-4);
        // [pitch, roll, yaw]: at t the yaw less `now`, at t0 the yaw plus `start`.
        for (before, after, turn) in [
            (&estimate.c_b_to_n, &c.c_b_to_n, -now),
            (&estimate.c_b_to_n0, &c.c_b_to_n0, start),
        ] {
            let (before, after) = (dcm_to_euler(before), dcm_to_euler(after));
            assert!((after[0] - before[0]).abs() < 1e-12);
            assert!((after[1] - before[1]).abs() < 1e-12);
            assert!((after[2] - (before[2] + turn)).abs() < 1e-12);
        }
        assert_eq!(c.sigma.xy(), estimate.sigma.xy());
        assert!((c.sigma[2] - 5e-4).abs() < 1e-15);
        for m in [c.c_b_to_n, c.c_b_to_n0] {
            assert!((m * m.transpose() - Matrix3::identity()).norm() < 1e-12);
        }
    }

    #[test]
    fn the_trend_is_removed_whole_without_leakage_and_weighed_against_it() {
        let gyro = 1e-8;
        let b = |leakage: f64| VerticalBias {
            rate: 2e-8,
            sigma: (leakage * leakage + 9e-18).sqrt(),
            leakage,
            consistent: true,
        };
        // No leakage: the trend (bias, walk and level alike) is the heading's, all of it removed.
        assert_eq!(posterior(&b(0.0), gyro), (2e-8, 0.0));
        // Leakage equal to the prior's spread (bias 1e-8, the rest 3e-9): half of it, at σ/√2.
        let prior: f64 = 1e-16 + 9e-18;
        let (rate, sigma) = posterior(&b(prior.sqrt()), gyro);
        assert!((rate - 1e-8).abs() < 1e-20);
        assert!((sigma - (prior / 2.0).sqrt()).abs() < 1e-20);
        // Leakage far above the specification: almost nothing, at the prior's spread; none with
        // no bound on it.
        let (rate, sigma) = posterior(&b(1e-6), gyro);
        assert!(rate < 1e-11 && (sigma - prior.sqrt()).abs() < 1e-11);
        assert_eq!(posterior(&b(f64::INFINITY), gyro), (0.0, gyro));
    }

    #[test]
    fn the_answer_is_judged_once_per_doubling_of_its_time() {
        let mut s = Settling::default();
        let turn = |angle| turned_about_up(angle, &Matrix3::identity());
        assert_eq!(s.change(10.0, &turn(0.0)), None);
        assert_eq!(s.change(19.0, &turn(0.1)), None);
        let c = s.change(20.0, &turn(0.01)).unwrap();
        assert!((c - 0.01).abs() < 1e-12);
        assert_eq!(s.change(39.0, &turn(0.0)), None);
        assert!((s.change(40.0, &turn(0.0)).unwrap() - 0.01).abs() < 1e-12);
        // A rotation far below acos's resolution is still a number.
        assert!(s.change(80.0, &turn(1e-12)).unwrap() < 1e-11);
    }
}
