//! Moored `pkf`'s heading over hours: the fused heading combined with the heading of the same fit
//! on the site's Earth-rate axis (issue 12; docs/long-runs.md, "The held-axis heading").
//!
//! The fusion frees the apparent axis (its latitude, rate and first length: what a gyro bias makes of
//! the site's) so that no bias turns the heading; that freedom is worth its cost in noise while the
//! data say little about the axis, but over hours the fusion trades it against the tilt walk and
//! the heading's noise stops falling (noise only, `static`, 50 runs at 4 h: 17.6″ with the
//! freedom, 10.6″ with the axis held). TRIAD on the same fit's apparent velocities at t/2 and t with
//! the site's references holds the axis without that trade: a north gyro bias does not turn it, a
//! vertical one turns it by ε_U·t/2, which the moored heading's trend removes ([`MooredHeading`],
//! as for `trad`). So the answer's heading is the minimum-variance combination of the two, each
//! weighed by its own noise σ (the bias specification's share, common to both, left out), and
//! the level stays the fused answer's (the current specific force; the held pair's lags by the
//! horizontal gyro drift over t/2). The combination is on once the held heading's trend is removed
//! (from about 100 s on `static` and `sway`), early with a small weight (about 0.16 up to an hour).
//! While that trend is refused (a turning ship) the held heading, which would carry ε_U·t/2, is not
//! used, and the answer is the fused one to the bit. The fused heading's moored row has a gate of
//! its own, the same test on its own answer's heading: at a turn both refuse (tested at 0.03 and
//! 1 °/h), but a trend one of them accepts and the other refuses is possible.
//!
//! The two headings come from the same data, so their errors correlate; the σ reported is the
//! weighted sum of the two σ (the combination's σ for perfectly correlated errors), which no
//! correlation exceeds, root-sum-squared with the bias specification's share. The held heading's
//! own σ (the unfused TRIAD's formal σ) is about twice its spread over runs at 4 h, and the fused
//! one's follows its fusion's variance factor from run to run, so the weights under-use the held
//! heading: alone it measured 0.98 × limit_rms at 4 h on `static`, the combination 1.06.

use super::{with_bias_share, Estimate, SensorBiases, Solver};
use crate::attitude::{turned_about_up, yaw_difference};
use crate::earth::Earth;
use crate::identification::AxisSnapshot;
use crate::mechanisation::Epoch;

use super::moored_heading::MooredHeading;

/// The fused solver and the held-axis one on the same axis snapshots, their headings combined (see
/// the module's text).
pub struct HeldAxisHeading {
    fused: Box<dyn Solver>,
    held: MooredHeading,
    earth: Earth,
    /// The bias specification, whose share of σ is added once, to the combination.
    biases: SensorBiases,
}

impl HeldAxisHeading {
    /// Combines `fused` (moored `pkf`) with `held` (the same fit's TRIAD at t/2 and t, its vertical
    /// share removed), for a sensor of bias specification `biases` at `earth`.
    pub fn new(
        fused: Box<dyn Solver>,
        held: MooredHeading,
        earth: Earth,
        biases: SensorBiases,
    ) -> Self {
        HeldAxisHeading {
            fused,
            held,
            earth,
            biases,
        }
    }
}

impl Solver for HeldAxisHeading {
    fn name(&self) -> &'static str {
        self.fused.name()
    }

    fn observe(&mut self, epoch: &Epoch, axes: Option<&[AxisSnapshot; 3]>) {
        self.fused.observe(epoch, axes);
        self.held.observe(epoch, axes);
    }

    /// The combination with the bias specification's share at its attitude.
    fn solve(&self) -> Option<Estimate> {
        let own = self.solve_own()?;
        Some(with_bias_share(own, &self.earth, &self.biases))
    }

    /// The fused and the held answers' own estimates (both without the bias share, which is
    /// common to both) combined, or the fused one alone while the held heading's trend is refused.
    fn solve_own(&self) -> Option<Estimate> {
        let fused = self.fused.solve_own()?;
        let held = self
            .held
            .removes_trend()
            .then(|| self.held.solve_own())
            .flatten();
        Some(match held {
            Some(held) => weighed(fused, &held),
            None => fused,
        })
    }
}

/// `fused` and `held` (own estimates: σ without the bias share) combined by the inverse
/// variances of their heading σ: the held heading's weight is a²/(a² + b²), a and b the fused and
/// held σ. `fused` unchanged where either σ or either attitude is not finite.
fn weighed(fused: Estimate, held: &Estimate) -> Estimate {
    let finite = |e: &Estimate| {
        e.c_b_to_n
            .iter()
            .chain(e.c_b_to_n0.iter())
            .all(|v| v.is_finite())
    };
    let (a, b) = (fused.sigma[2], held.sigma[2]);
    let weight = a * a / (a * a + b * b);
    let usable = a.is_finite() && b.is_finite() && weight.is_finite() && weight > 0.0;
    if !(usable && finite(&fused) && finite(held)) {
        return fused;
    }
    combined(&fused, held, weight)
}

/// `fused` with its headings at t and t0 moved towards `held`'s by `weight` (0 = fused, 1 = held),
/// each turned about its own frame's up so that pitch and roll stay `fused`'s; the heading's σ the
/// weighted sum of the two (own) σ.
fn combined(fused: &Estimate, held: &Estimate, weight: f64) -> Estimate {
    let now = weight * yaw_difference(&held.c_b_to_n, &fused.c_b_to_n);
    let start = weight * yaw_difference(&held.c_b_to_n0, &fused.c_b_to_n0);
    let mut sigma = fused.sigma;
    sigma[2] = (1.0 - weight) * fused.sigma[2] + weight * held.sigma[2];
    Estimate {
        c_b_to_n: turned_about_up(now, &fused.c_b_to_n),
        c_b_to_n0: turned_about_up(start, &fused.c_b_to_n0),
        sigma,
        ..*fused
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::attitude::{dcm_to_euler, euler_to_dcm, wrap_pi};
    use nalgebra::Vector3;

    fn estimate(yaw: f64, yaw0: f64, level: f64, sigma: f64) -> Estimate {
        let c = |y: f64| euler_to_dcm(&Vector3::new(level, -level, y));
        Estimate {
            t: 100.0,
            sample_t: 100.0,
            c_b_to_n: c(yaw),
            c_b_to_n0: c(yaw0),
            sigma: Vector3::new(1e-5, 2e-5, sigma),
        }
    }

    /// The headings at t and t0 move by the weight's share of the difference, the level stays the
    /// fused one's, and the σ is the weighted sum of the two σ.
    #[test]
    fn the_headings_move_by_the_weight_and_the_level_stays() {
        let fused = estimate(0.3, 0.2, 1e-3, 4e-5);
        let mut held = estimate(0.3 + 1e-4, 0.2 - 2e-4, 1e-3, 2e-5);
        held.sigma.x = 9.0;
        let c = combined(&fused, &held, 0.8);
        let (e, e0) = (dcm_to_euler(&c.c_b_to_n), dcm_to_euler(&c.c_b_to_n0));
        assert!((e[2] - (0.3 + 0.8e-4)).abs() < 1e-12);
        assert!((e0[2] - (0.2 - 1.6e-4)).abs() < 1e-12);
        // The held pair's level 4e-3 rad (825″) off: the Euler yaws still move by the weight's share.
        let lagging = estimate(0.3 + 1e-4, 0.2 - 2e-4, 5e-3, 2e-5);
        let yaw = dcm_to_euler(&combined(&fused, &lagging, 0.8).c_b_to_n)[2];
        assert!((yaw - (0.3 + 0.8e-4)).abs() < 1e-12, "{yaw}");
        for (got, want) in [(e, &fused.c_b_to_n), (e0, &fused.c_b_to_n0)] {
            let want = dcm_to_euler(want);
            assert!((got.xy() - want.xy()).norm() < 1e-12);
        }
        assert_eq!(c.sigma.xy(), fused.sigma.xy());
        assert!((c.sigma[2] - (0.2 * 4e-5 + 0.8 * 2e-5)).abs() < 1e-18);
        // Weight 0 is the fused answer's heading.
        let c = combined(&fused, &held, 0.0);
        assert!((dcm_to_euler(&c.c_b_to_n)[2] - 0.3).abs() < 1e-12);
    }

    /// The heading with the smaller σ gets the larger weight; a σ or an attitude that is not a
    /// number leaves the fused answer as it is.
    #[test]
    fn the_smaller_sigma_weighs_more_and_nan_falls_back() {
        let fused = estimate(0.3, 0.2, 1e-3, 3e-5);
        let held = estimate(0.3 + 1e-4, 0.2, 1e-3, 1e-5);
        // Weight 9/10 on the held heading (σ 1e-5 against 3e-5).
        let c = weighed(fused, &held);
        assert!((dcm_to_euler(&c.c_b_to_n)[2] - (0.3 + 0.9e-4)).abs() < 1e-12);
        assert!((c.sigma[2] - (0.1 * 3e-5 + 0.9 * 1e-5)).abs() < 1e-18);
        for bad in [f64::NAN, f64::INFINITY] {
            let mut h = held;
            h.sigma[2] = bad;
            assert_eq!(weighed(fused, &h), fused);
            let mut h = held;
            h.c_b_to_n[(0, 1)] = bad;
            assert_eq!(weighed(fused, &h), fused);
        }
    }

    /// A solver with a fixed own estimate.
    struct Fixed(Estimate);

    impl Solver for Fixed {
        fn name(&self) -> &'static str {
            "fixed"
        }
        fn observe(&mut self, _: &Epoch, _: Option<&[AxisSnapshot; 3]>) {}
        fn solve(&self) -> Option<Estimate> {
            unreachable!("the held-axis heading combines own estimates")
        }
        fn solve_own(&self) -> Option<Estimate> {
            Some(self.0)
        }
    }

    /// The bias specification's share is added once, at the answer's attitude: while the held
    /// heading's trend is refused the answer is the fused own estimate with that share, and
    /// `solve_own` is the fused own estimate itself.
    #[test]
    fn the_bias_share_is_added_once() {
        use crate::config::AlignmentConfig;
        let ctx = AlignmentConfig::at(34.0, 0.0).context().unwrap();
        let own = estimate(0.3, 0.2, 1e-3, 4e-5);
        let held = MooredHeading::new(Box::new(Fixed(estimate(0.31, 0.2, 1e-3, 2e-5))), &ctx, 0.5);
        let h = HeldAxisHeading::new(Box::new(Fixed(own)), held, ctx.earth, ctx.biases);
        assert_eq!(h.solve_own(), Some(own));
        let answer = h.solve().unwrap();
        let bias =
            crate::limit::bias_sigma(&ctx.earth, ctx.biases.gyro, ctx.biases.accel, &own.c_b_to_n);
        for i in 0..3 {
            let want = (own.sigma[i].powi(2) + bias[i].powi(2)).sqrt();
            assert!((answer.sigma[i] - want).abs() < 1e-15 * want, "angle {i}");
        }
        assert_eq!(answer.c_b_to_n, own.c_b_to_n);
    }

    /// Across ±π the headings combine along the short way.
    #[test]
    fn headings_either_side_of_pi_combine_the_short_way() {
        let pi = std::f64::consts::PI;
        let fused = estimate(pi - 1e-4, 0.0, 0.0, 1e-4);
        let held = estimate(-pi + 1e-4, 0.0, 0.0, 1e-4);
        let c = combined(&fused, &held, 0.5);
        assert!(wrap_pi(dcm_to_euler(&c.c_b_to_n)[2] - pi).abs() < 1e-12);
    }
}
