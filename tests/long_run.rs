//! Long runs (issue 12): one to four hours of 200 Hz data. Run with `cargo test --release --test long_run`.
//!
//! Over hours the gyro bias is no longer small: in the computed b0 frame gravity turns about ω_ie + ε,
//! so the apparent Earth-rate axis has another latitude and another rate than the site's, and a fit
//! that holds them carries the difference into the heading, growing with t (docs/alignment.md §13).
//! These tests hold `pkf` to the limit of eq. 24, within what the data can have resolved by then.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use sins_align::attitude::{euler_error, euler_to_dcm};
use sins_align::earth::{Earth, ARCSEC};
use sins_align::evaluation::{evaluate_run, judge_run, Stats};
use sins_align::identification::{AxisSnapshot, Domain};
use sins_align::limit::limit;
use sins_align::mechanisation::Mechanisation;
use sins_align::methods::{noise_floor, Context, MethodConfig, PkfConfig, Solver, Traditional};
use sins_align::sim::{Scenario, Simulator};
use sins_align::triad::triad;
use sins_align::AlignmentConfig;

const HOUR: f64 = 3600.0;

fn scenario(name: &str, bias_only: bool) -> Scenario {
    let mut sc = Scenario::by_name(name).unwrap();
    if bias_only {
        sc = sc.bias_only();
    }
    sc.duration_s = HOUR;
    sc
}

fn context(s: &Scenario) -> Context {
    AlignmentConfig::at(s.latitude_deg, s.height_m)
        .context()
        .unwrap()
}

/// At `t` (arcsec): the yaw bias limit of eq. 24, the vertical gyro drift |ε_U|·t (ε_U: the gyro
/// bias projected on up through the initial attitude) and the noise floor of eq. 25.
fn yaw_limit(sc: &Scenario, t: f64) -> (f64, f64, f64) {
    let earth = Earth::new(sc.latitude_deg.to_radians(), sc.height_m);
    let sim = Simulator::new(sc, 1).unwrap();
    let si = sc.errors.to_si();
    let att0 = sim.truth(0.0);
    let lim = limit(&earth, &si, &att0, &sim.truth(t), t);
    let eps_up = (euler_to_dcm(&att0) * si.gyro_bias)[2];
    (
        lim.bias[2] / ARCSEC,
        (eps_up * t).abs() / ARCSEC,
        lim.floor[2] / ARCSEC,
    )
}

/// Biases only, on `sway`, the scenario's biases and the same with the z gyro bias negated, 4 h.
/// The default (moored, the walk's share following u(t), the held-axis heading combined) at 1 h is
/// on the limit's bias within a fifth of ε·t/2 (ε = the 0.01 °/h specification: 3.6″), and at 4 h
/// within 6 % of it: 54.9″ against 52.5″ and 57.4″ against 59.6″ measured (the fused heading alone:
/// 55.5″ and 56.2″, the fusion's priors' shrinkage, `noise_free_pkf_without_the_walk_is_exact_over_four_hours`).
/// The free fit with the share held (`moored = false, follow_up = false`, stop 20's default)
/// at 1 h within 1.1·|ε_U|·t of it (plus 5 %: eq. 24 is first order) and at 4 h within 8 % (56.1″).
/// Pitch and roll within 3 % throughout. With the site's latitude and rate held the yaw was 146″
/// and 91.5″ at 4 h (docs/alignment.md §13).
#[test]
fn bias_only_pkf_holds_over_four_hours() {
    let default = MethodConfig::by_name(sins_align::DEFAULT_METHOD).unwrap();
    let held = MethodConfig::Pkf(PkfConfig {
        moored: false,
        follow_up: false,
        ..PkfConfig::default()
    });
    for z_gyro in [1.0, -1.0] {
        let mut sc = scenario("sway", true);
        sc.duration_s = 4.0 * HOUR;
        sc.errors.gyro_bias_dph[2] *= z_gyro;
        let ctx = context(&sc);
        let times = [HOUR, 4.0 * HOUR];
        let e = evaluate_run(&sc, 1, &[default, held], &ctx, &times).unwrap();
        for (k, &t) in times.iter().enumerate() {
            let (bias, drift, _) = yaw_limit(&sc, t);
            let spec_half = ctx.biases.gyro * t / 2.0 / ARCSEC;
            for (m, name) in [(0, "default"), (1, "free, share held")] {
                let err = e[m][k].unwrap() / ARCSEC;
                let allowed = match (m, t > HOUR) {
                    (0, false) => 0.2 * spec_half,
                    (0, true) => 0.06 * bias.abs(),
                    (_, false) => 1.1 * drift + 0.05 * bias.abs(),
                    (_, true) => 0.08 * bias.abs(),
                };
                println!(
                    "{name}, z gyro ×{z_gyro}: yaw {:.2}″ at {t} s, limit {bias:.2}″",
                    err[2]
                );
                assert!(
                    (err[2] - bias).abs() < allowed,
                    "{name}, z gyro ×{z_gyro}: yaw {:.1}″ at {t} s, limit {bias:.1}″ (± {allowed:.1}″)",
                    err[2]
                );
                let earth = Earth::new(sc.latitude_deg.to_radians(), sc.height_m);
                let sim = Simulator::new(&sc, 1).unwrap();
                let lim = limit(
                    &earth,
                    &sc.errors.to_si(),
                    &sim.truth(0.0),
                    &sim.truth(t),
                    t,
                )
                .bias
                    / ARCSEC;
                for a in 0..2 {
                    assert!(
                        (err[a] - lim[a]).abs() < 0.03 * lim[a].abs(),
                        "{name}, z gyro ×{z_gyro}, angle {a} at {t} s: {:.2}″ against the limit {:.2}″",
                        err[a],
                        lim[a]
                    );
                }
            }
        }
    }
}

/// Biases only on `static`, 4 h: the model is exact. With the tilt walk's disturbance states off (a
/// context whose sensor has no random walks, so the filters carry none), the fused heading (moored,
/// `held_axis_heading = false`) and the free fit land on eq. 24's yaw limit within 0.2″ at 1 h and
/// 4 h, for a vertical gyro bias alone and for the scenario's biases (measured at most 0.10″). With
/// the walk states on (the real sensor's), the same noise-free data end up to 3.2″ off at 4 h
/// (5″ before the rate's prior was counted once): not a misfit but the fusion's priors (the bias
/// specification's 1σ on the apparent axis's latitude, rate and first length), towards which the
/// walk's freedom lets the estimate shrink. Widened tenfold (a temporary switch, docs/long-runs.md
/// "The 4 h residual") the free fit ends 0.03″ off.
#[test]
fn noise_free_pkf_without_the_walk_is_exact_over_four_hours() {
    let times = [HOUR, 4.0 * HOUR];
    for along in [Some([0.0, 0.0, 0.01]), None] {
        let mut sc = biases_only("static", along);
        sc.duration_s = 4.0 * HOUR;
        let mut ctx = context(&sc);
        ctx.noise.arw = 0.0;
        ctx.noise.vrw = 0.0;
        let fused = MethodConfig::Pkf(PkfConfig {
            tn: 4.0 * HOUR,
            held_axis_heading: false,
            ..PkfConfig::default()
        });
        let methods = [fused, free_pkf(4.0 * HOUR)];
        let e = evaluate_run(&sc, 1, &methods, &ctx, &times).unwrap();
        for (k, &t) in times.iter().enumerate() {
            let (bias, _, _) = yaw_limit(&sc, t);
            for (m, name) in [(0, "moored"), (1, "free")] {
                let off = e[m][k].unwrap()[2] / ARCSEC - bias;
                println!("{along:?} {name} at {t} s: yaw {off:.3}″ off the limit {bias:.2}″");
                assert!(
                    off.abs() < 0.2,
                    "{along:?} {name} at {t} s: yaw {off:.3}″ off the limit {bias:.2}″"
                );
            }
        }
    }
}

/// With noise, over 4 seeds on `sway`: the RMS of the default's yaw at 1800 s and 3600 s lies
/// between limit_rms and 1.25·limit_rms (measured 63.8″ and 59.9″ against 57.5″ and 55.1″): it does
/// not degrade after 600 s. (The free fit, which carries up to ε_U·t/2 beyond the limit, was held to
/// 1.2·sqrt((|bias| + |ε_U|·t)² + floor²).)
#[test]
fn noisy_pkf_follows_its_limit_over_an_hour() {
    let sc = scenario("sway", false);
    let times = [1800.0, HOUR];
    let method = MethodConfig::by_name("pkf").unwrap().with_tn(HOUR);
    let runs: Vec<_> = (1..=4)
        .map(|s| evaluate_run(&sc, s, &[method], &context(&sc), &times).unwrap())
        .collect();
    for (k, &t) in times.iter().enumerate() {
        let rms = Stats::of(runs.iter().map(|r| r[0][k].unwrap()[2] / ARCSEC)).rms;
        let (bias, _, floor) = yaw_limit(&sc, t);
        let (low, high) = (bias.hypot(floor), 1.25 * bias.hypot(floor));
        println!("{t} s: yaw RMS {rms:.1}″, limit_rms {low:.1}″, bound {high:.1}″");
        assert!(
            (low..high).contains(&rms),
            "{t} s: yaw RMS {rms:.1}″, limit_rms {low:.1}″, bound {high:.1}″"
        );
    }
}

/// `trad` keeps a decimated history (bounded memory) and still equals the full-history TRIAD at
/// t1 = t2/2 within a tenth of its σ over one noisy hour on `sway`.
#[test]
fn decimated_trad_equals_full_history() {
    let sc = scenario("sway", false);
    let ctx = context(&sc);
    let sim = Simulator::new(&sc, 1).unwrap();
    let mut mech = Mechanisation::new(ctx.subsamples).unwrap();
    let mut solver = Traditional::new(&ctx, Domain::Velocity);
    let mut full: Vec<(f64, nalgebra::Vector3<f64>)> = Vec::new();
    let mut checks = vec![600.0, 1800.0, HOUR];
    let mut most_kept = 0;
    for sample in sim {
        let Some(epoch) = mech.push(&sample).unwrap() else {
            continue;
        };
        solver.observe(&epoch, None::<&[AxisSnapshot; 3]>);
        full.push((epoch.t, epoch.v_b0));
        most_kept = most_kept.max(solver.kept_epochs());
        if checks.first().is_some_and(|&t| epoch.t + 1e-9 >= t) {
            let t = checks.remove(0);
            let k1 = full.partition_point(|&(t1, _)| t1 <= epoch.t / 2.0) - 1;
            let (t1, o1) = full[k1];
            let c = triad(
                &ctx.earth.v_i0(t1),
                &ctx.earth.v_i0(epoch.t),
                &o1,
                &epoch.v_b0,
            )
            .unwrap();
            let reference = ctx.earth.c_e_to_n() * c;
            let est = solver.solve().unwrap();
            let diff = euler_error(&est.c_b_to_n0, &reference);
            let sigma = noise_floor(&ctx.earth, &ctx.noise, epoch.t);
            for a in 0..3 {
                let tol = sigma[a] / 10.0;
                assert!(
                    diff[a].abs() < tol,
                    "{t} s angle {a}: {:.3}″ off the full history (tolerance {:.3}″)",
                    diff[a] / ARCSEC,
                    tol / ARCSEC
                );
            }
        }
    }
    assert!(checks.is_empty());
    assert!(
        most_kept < 3000,
        "kept up to {most_kept} epochs of {}",
        full.len()
    );
}

/// Biases only (no noise), one hour on `static` and `sway`, three seeded draws of biases at the
/// scenarios' 1σ (0.01 °/h, 100 µg per axis, random signs and sizes): `pkf`'s pitch and roll at
/// 3600 s equal the closed-form limit of eq. 24 within 3 % (+0.3″), and its yaw equals it within 5 %
/// plus 0.45·(|ε_U| + |ε_N|)·t, the part of the apparent Earth-rate axis's tilt the fit has not yet
/// resolved after an hour (docs/alignment.md §13; with the site's latitude held it was ε_U·t/2 for ε_U
/// alone and grew without bound).
#[test]
fn random_biases_land_on_the_limit_after_an_hour() {
    let method = MethodConfig::by_name(sins_align::DEFAULT_METHOD).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    for name in ["static", "sway"] {
        for _ in 0..3 {
            let mut sc = scenario(name, true);
            let mut draw =
                |s: f64| std::array::from_fn(|_| s * rng.sample::<f64, _>(StandardNormal));
            sc.errors.gyro_bias_dph = draw(0.01);
            sc.errors.accel_bias_ug = draw(100.0);
            let e = evaluate_run(&sc, 1, &[method], &context(&sc), &[HOUR]).unwrap();
            let err = e[0][0].unwrap() / ARCSEC;
            let earth = Earth::new(sc.latitude_deg.to_radians(), sc.height_m);
            let sim = Simulator::new(&sc, 1).unwrap();
            let si = sc.errors.to_si();
            let att0 = sim.truth(0.0);
            let lim = limit(&earth, &si, &att0, &sim.truth(HOUR), HOUR).bias / ARCSEC;
            let eps = euler_to_dcm(&att0) * si.gyro_bias;
            let tilt = 0.45 * (eps[1].abs() + eps[2].abs()) * HOUR / ARCSEC;
            println!("{name}: error {err:.1?}″, limit {lim:.1?}″, allowance {tilt:.1}″");
            for a in 0..2 {
                assert!(
                    (err[a] - lim[a]).abs() < 0.03 * lim[a].abs() + 0.3,
                    "{name} angle {a}: {:.2}″ against the limit {:.2}″",
                    err[a],
                    lim[a]
                );
            }
            assert!(
                (err[2] - lim[2]).abs() < 0.05 * lim[2].abs() + tilt,
                "{name} yaw: {:.1}″ against the limit {:.1}″ (+ up to {tilt:.1}″)",
                err[2],
                lim[2]
            );
        }
    }
}

/// Biases only on `static`, one gyro bias of 0.01 °/h along one navigation axis (no accelerometer
/// bias), one hour. A vertical bias ε_U turns the computed b0 frame about the vertical, which over
/// the window looks like a heading change: only its commutator with the Earth's rotation (the t⁴ term
/// of gravity's path) tells them apart. A method holding the site's Earth-rate axis matches gravity's
/// path at mid-window and carries ε_U·(t − t/2) into the heading at t: `trad` (`moored = false`)
/// within 5 % of ε_U·t/2 (moored, the default, it is removed: the test after the next).
/// `pkf` with `moored = false` fits the apparent axis from gravity's path alone, and by 1 h the data
/// have resolved part of it: its yaw lies between 0 and ε_U·t/2 (docs/alignment.md §13, "What is
/// left"; moored `pkf`, the default, reads ε_U from the heading's trend: the tests below). A north bias of the same size changes the
/// apparent latitude comparably but not the vertical rate, and turns neither heading by more than 2″.
#[test]
fn vertical_gyro_bias_turns_the_heading_by_half_its_drift() {
    let base = scenario("static", true);
    let c_b_n = euler_to_dcm(&Simulator::new(&base, 1).unwrap().truth(0.0));
    let methods = [free(MethodConfig::by_name("trad").unwrap()), free_pkf(HOUR)];
    let times = [1800.0, HOUR];
    let eps = 0.01;
    for (axis, name) in [(2, "up"), (1, "north")] {
        let mut sc = base.clone();
        let mut along = nalgebra::Vector3::zeros();
        along[axis] = eps;
        sc.errors.gyro_bias_dph = (c_b_n.transpose() * along).into();
        sc.errors.accel_bias_ug = [0.0; 3];
        let e = evaluate_run(&sc, 1, &methods, &context(&sc), &times).unwrap();
        for (k, &t) in times.iter().enumerate() {
            let (bias, drift, _) = yaw_limit(&sc, t);
            let [trad, pkf] = [0, 1].map(|m| e[m][k].unwrap()[2] / ARCSEC - bias);
            if axis == 2 {
                let half = drift / 2.0;
                assert!(
                    (trad - half).abs() < 0.05 * half,
                    "ε_U at {t} s: trad's yaw {trad:.2}″ off the limit, ε_U·t/2 = {half:.2}″"
                );
                assert!(
                    pkf > 0.0 && pkf < 1.02 * half,
                    "ε_U at {t} s: pkf's yaw {pkf:.2}″ off the limit, ε_U·t/2 = {half:.2}″"
                );
            } else {
                assert!(
                    trad.abs() < 2.0 && pkf.abs() < 2.0,
                    "ε_{name} at {t} s: yaw off the limit by {trad:.2}″ (trad), {pkf:.2}″ (pkf)"
                );
            }
        }
    }
}

/// The heading's 1σ from the gyros' angle random walk alone under a model with one walk for the three
/// axes, on the noise-free trajectory of `name`, at each of `times` (arcsec). The tilt walk φ of the
/// computed b0 frame is one 3-vector, and a correction of the model is one small rotation δ of
/// C_{i0}^{b0}: V̂^{b0}(t) = V^{b0}(t) + [V^{b0}(t)×]δ + v(t) with v' = f^{b0} × φ (+ ∇) and
/// φ' = N w (+ ε). The linear Kalman filter of δ, φ, v (with `bias_freedom` also ε and ∇ north and
/// up at the specification's 1σ, the freedom `pkf`'s fusion has in the apparent axis) gives the σ
/// of the heading error u(t)·(δ − φ(t)) that the noise alone leaves (the bias prior's share not
/// counted: the same gains propagate the noise's covariance separately).
fn shared_walk_heading_sigma(name: &str, bias_freedom: bool, times: &[f64]) -> Vec<f64> {
    use nalgebra::{Matrix3, SMatrix, Vector3};
    const S: usize = 15;
    type M = SMatrix<f64, S, S>;
    let mut sc = scenario(name, true);
    sc.duration_s = times.iter().fold(0.0, |a: f64, &t| a.max(t));
    sc.errors.gyro_bias_dph = [0.0; 3];
    sc.errors.accel_bias_ug = [0.0; 3];
    let ctx = context(&scenario(name, false));
    let (n, eye) = (ctx.noise.arw, Matrix3::<f64>::identity());
    let sim = Simulator::new(&sc, 1).unwrap();
    let skew = |v: Vector3<f64>| sins_align::attitude::skew(&v);
    // `p` the whole posterior, `noise` the share of the noise alone (same gains, no bias prior).
    let (mut p, mut noise) = (M::zeros(), M::zeros());
    for k in 0..3 {
        p[(k, k)] = 1e-4;
        noise[(k, k)] = 1e-4;
    }
    if bias_freedom {
        let c_b_n = euler_to_dcm(&sim.truth(0.0));
        let north_up =
            c_b_n.transpose() * Matrix3::from_diagonal(&Vector3::new(0.0, 1.0, 1.0)) * c_b_n;
        p.view_mut((9, 9), (3, 3))
            .copy_from(&(north_up * ctx.biases.gyro.powi(2)));
        p.view_mut((12, 12), (3, 3))
            .copy_from(&(north_up * ctx.biases.accel.powi(2)));
    }
    // A white 0.1 mm/s on each V^{b0} sample, small against the walk's g N t^{3/2}/√3 (2.5 cm/s at 600 s).
    let r = 1e-4f64.powi(2);
    let mut mech = Mechanisation::new(ctx.subsamples).unwrap();
    let (mut last, mut next, mut out) = (None::<(f64, Vector3<f64>)>, 1.0, Vec::new());
    for sample in sim {
        let Some(epoch) = mech.push(&sample).unwrap() else {
            continue;
        };
        if epoch.t + 1e-9 < next {
            continue;
        }
        next = epoch.t + 1.0;
        let Some((t0, v0)) = last.replace((epoch.t, epoch.v_b0)) else {
            continue;
        };
        let dt = epoch.t - t0;
        let f = (epoch.v_b0 - v0) / dt;
        let fx = skew(f);
        // States: δ, φ (φ' = ε + N w), v (v' = f × φ + ∇), ε, ∇.
        let mut phi = M::identity();
        phi.view_mut((6, 3), (3, 3)).copy_from(&(fx * dt));
        phi.view_mut((3, 9), (3, 3)).copy_from(&(eye * dt));
        phi.view_mut((6, 9), (3, 3))
            .copy_from(&(fx * dt * dt / 2.0));
        phi.view_mut((6, 12), (3, 3)).copy_from(&(eye * dt));
        let mut q = M::zeros();
        let q2 = n * n;
        q.view_mut((3, 3), (3, 3)).copy_from(&(eye * q2 * dt));
        q.view_mut((6, 3), (3, 3))
            .copy_from(&(fx * q2 * dt * dt / 2.0));
        q.view_mut((3, 6), (3, 3))
            .copy_from(&(fx.transpose() * q2 * dt * dt / 2.0));
        q.view_mut((6, 6), (3, 3))
            .copy_from(&(fx * fx.transpose() * q2 * dt.powi(3) / 3.0));
        let mut h = SMatrix::<f64, 3, S>::zeros();
        h.view_mut((0, 0), (3, 3)).copy_from(&skew(epoch.v_b0));
        h.view_mut((0, 6), (3, 3)).copy_from(&eye);
        p = phi * p * phi.transpose() + q;
        noise = phi * noise * phi.transpose() + q;
        let gain = p * h.transpose() * (h * p * h.transpose() + eye * r).try_inverse().unwrap();
        let a = M::identity() - gain * h;
        p = a * p * a.transpose() + gain * r * gain.transpose();
        noise = a * noise * a.transpose() + gain * r * gain.transpose();
        if times.get(out.len()).is_some_and(|&t| epoch.t + 1e-9 >= t) {
            let u = f.normalize();
            let mut w = SMatrix::<f64, S, 1>::zeros();
            w.fixed_rows_mut::<3>(0).copy_from(&u);
            w.fixed_rows_mut::<3>(3).copy_from(&(-u));
            out.push((w.transpose() * noise * w)[0].sqrt() / ARCSEC);
        }
    }
    out
}

/// The gyros' angle random walk alone, `static`, 4 h, 10 seeds. The shared-walk model of
/// [`shared_walk_heading_sigma`] without bias freedom reaches the floor of eq. 25 (within 5 %):
/// the floor is what one walk of the three axes leaves. With the freedom in the apparent axis that
/// `pkf`'s fusion needs to hold the biases over hours, the same model's heading σ is the reference,
/// and the fused heading's yaw std at 4 h (`held_axis_heading = false`; `follow_up`: the walk's
/// share follows u(t)) is within 1.2× of it (measured 13.9″ against 19.2″; 17.4″ in stop 22, before
/// the rate's prior was counted once). With the walk's share
/// on each axis held at the first epoch's (1 − u_i(0)², 0 for the axis then vertical, about a half
/// after 4 h as gravity turns in b0) it was 27.1″. The default combines that heading with the
/// held-axis one, which has no such freedom: its std is within 1.6× of the shared-walk model
/// without bias freedom (8.5″, eq. 25's floor 8.3″; measured 11.7″) and below the fused heading's.
#[test]
fn arw_only_pkf_heading_follows_the_shared_walk_model() {
    let times = [1800.0, HOUR, 4.0 * HOUR];
    let free = shared_walk_heading_sigma("static", false, &times);
    let held = shared_walk_heading_sigma("static", true, &times);
    let mut sc = scenario("static", false);
    sc.duration_s = 4.0 * HOUR;
    sc.errors.gyro_bias_dph = [0.0; 3];
    sc.errors.accel_bias_ug = [0.0; 3];
    sc.errors.vrw_ugpshz = 0.0;
    let ctx = context(&sc);
    for (k, &t) in times.iter().enumerate() {
        let floor = noise_floor(&ctx.earth, &ctx.noise, t)[2] / ARCSEC;
        assert!(
            (free[k] / floor - 1.0).abs() < 0.05,
            "{t} s: shared walk {:.2}″ against the floor {floor:.2}″",
            free[k]
        );
    }
    let combined = PkfConfig {
        tn: 4.0 * HOUR,
        ..PkfConfig::default()
    };
    let fused = PkfConfig {
        held_axis_heading: false,
        ..combined
    };
    let methods = [fused, combined].map(MethodConfig::Pkf);
    let runs: Vec<_> = (1..=10)
        .map(|s| evaluate_run(&sc, s, &methods, &ctx, &[4.0 * HOUR]).unwrap())
        .collect();
    let [fused, combined] =
        [0, 1].map(|m| Stats::of(runs.iter().map(|r| r[m][0].unwrap()[2] / ARCSEC)).std);
    println!(
        "yaw std fused {fused:.1}″, combined {combined:.1}″; shared walk {held:.1?}″ (floor reached: {free:.1?}″)"
    );
    assert!(
        fused < 1.2 * held[2],
        "fused yaw std {fused:.1}″ at 4 h against the shared-walk model's {:.1}″",
        held[2]
    );
    assert!(
        combined < 1.6 * free[2] && combined < fused,
        "combined yaw std {combined:.1}″ at 4 h against the floor's {:.1}″ and the fused {fused:.1}″",
        free[2]
    );
}

/// One hour of `name` with biases only: one gyro bias `along` the navigation axes (°/h, through the
/// initial attitude; no accelerometer bias), or the scenario's own biases (`None`).
fn biases_only(name: &str, along: Option<[f64; 3]>) -> Scenario {
    let mut sc = scenario(name, true);
    if let Some(along) = along {
        let c_b_n = euler_to_dcm(&Simulator::new(&sc, 1).unwrap().truth(0.0));
        sc.errors.gyro_bias_dph = (c_b_n.transpose() * nalgebra::Vector3::from(along)).into();
        sc.errors.accel_bias_ug = [0.0; 3];
    }
    sc
}

/// `pkf` as by default (moored: the vertical gyro bias from the heading's trend), normalised at `tn`.
fn moored_pkf(tn: f64) -> MethodConfig {
    MethodConfig::Pkf(PkfConfig {
        tn,
        ..PkfConfig::default()
    })
}

/// `pkf` with `moored = false`: the heading's trend not read, the apparent axis from gravity's path
/// alone (the answer moored `pkf` falls back to).
fn free_pkf(tn: f64) -> MethodConfig {
    MethodConfig::Pkf(PkfConfig {
        tn,
        moored: false,
        ..PkfConfig::default()
    })
}

/// Biases only, one hour, on `static` and `sway` (4° of yaw sway at 12 s): ε_U alone (0.01 °/h along
/// up), ε_N alone, and the scenario's own biases (every one at +0.01 °/h and +100 µg in the body).
/// With ε_U, `pkf` with `moored = false` carries up to ε_U·t/2 (9″ at 1800 s, 18″ at 3600 s) beyond
/// the limit, as the fit of the apparent axis sees ε_U only through gravity's t⁴ term; moored `pkf`
/// (the default) measures ε_U from the heading's trend, fits the apparent site (the column lengths
/// tied to its rate), and is on the limit within a fifth of ε·t/2 for ε = 0.01 °/h in every case,
/// inside its own 3σ. (With free column lengths the row on the apparent axis moved ε_N's heading by
/// −8″ at 1 h, docs/long-runs.md.)
#[test]
fn moored_pkf_measures_the_vertical_gyro_bias() {
    let times = [1800.0, HOUR];
    let eps_dph = 0.01;
    for name in ["static", "sway"] {
        for along in [Some([0.0, 0.0, eps_dph]), Some([0.0, eps_dph, 0.0]), None] {
            let sc = biases_only(name, along);
            let methods = [free_pkf(HOUR), moored_pkf(HOUR)];
            let e = judge_run(&sc, 1, &methods, &context(&sc), &times).unwrap();
            for (k, &t) in times.iter().enumerate() {
                let (bias, drift, _) = yaw_limit(&sc, t);
                let half = drift / 2.0;
                let spec_half = (eps_dph * sins_align::earth::DPH * t / 2.0) / ARCSEC;
                let [plain, moored] = [0, 1].map(|m| e[m][k].unwrap());
                let off = |j: &sins_align::evaluation::Judged| j.error[2] / ARCSEC - bias;
                println!(
                    "{name} {along:?} {t} s: off the limit pkf {:.2}″, moored {:.2}″ (σ {:.1}″), ε_U·t/2 = {half:.2}″",
                    off(&plain),
                    off(&moored),
                    moored.sigma[2] / ARCSEC
                );
                if along.is_some_and(|a| a[2] > 0.0) {
                    assert!(
                        off(&plain) > 0.4 * half,
                        "{name} {t} s: plain pkf {:.2}″ off the limit, ε_U·t/2 = {half:.2}″",
                        off(&plain)
                    );
                }
                assert!(
                    off(&moored).abs() < 0.2 * spec_half,
                    "{name} {along:?} {t} s: moored pkf {:.2}″ off the limit, ε·t/2 = {spec_half:.2}″",
                    off(&moored)
                );
                assert!(moored.error[2].abs() < 3.0 * moored.sigma[2]);
                // The row was used (a refused one gives the free fit's answer to the bit).
                assert_ne!(plain.error, moored.error, "{name} {along:?} {t} s");
            }
        }
    }
}

/// The assumption fails: `static` with noise and every bias, the ship turning slowly at a constant
/// rate (a yaw wave of one day's period through its zero). At 1 °/h the heading's trend is
/// inconsistent with the bias specification and moored `pkf` falls back to the prior: its answer is
/// plain `pkf`'s to the bit (and so it is at 0.03 °/h, which with the scenario's own ε_U of
/// 0.0105 °/h lies beyond the gate). At 0.015 °/h the sum is within the gate (3σ of 0.01 °/h): the
/// turn is taken for a bias and moves the heading by up to the gate's 3σ·t/2 (plus half for the
/// north bias's and the level's parts), and the σ still covers the error (within 3σ, seeds 1–4).
#[test]
fn moored_pkf_on_a_turning_ship_is_not_confidently_wrong() {
    let times = [1800.0, HOUR];
    for rate_dph in [1.0, 0.03, 0.015] {
        let mut sc = scenario("static", false);
        let period = 24.0 * HOUR;
        let amplitude = rate_dph / 3600.0 * period / std::f64::consts::TAU;
        sc.angular_waves[2] = vec![sins_align::sim::Wave {
            amplitude,
            period_s: period,
            phase_deg: 0.0,
        }];
        let plain = free_pkf(HOUR);
        let methods = [plain, moored_pkf(HOUR)];
        for seed in 1..=4 {
            let e = judge_run(&sc, seed, &methods, &context(&sc), &times).unwrap();
            for (k, &t) in times.iter().enumerate() {
                let [plain, moored] = [0, 1].map(|m| e[m][k].unwrap());
                println!(
                    "{rate_dph} °/h, seed {seed}, {t} s: yaw pkf {:.1}″, moored {:.1}″ (σ {:.1}″)",
                    plain.error[2] / ARCSEC,
                    moored.error[2] / ARCSEC,
                    moored.sigma[2] / ARCSEC
                );
                if rate_dph >= 0.03 {
                    assert_eq!(plain.error, moored.error, "{rate_dph} °/h at {t} s");
                } else {
                    // The largest rate the gate lets through, 3σ of the bias specification, taken
                    // for ε_U, turns the heading by up to its ·t/2; half as much again for the
                    // north bias's and the level's parts (docs/long-runs.md).
                    let gate = 3.0 * context(&sc).biases.gyro * t / 2.0 / ARCSEC;
                    let shift = (moored.error[2] - plain.error[2]) / ARCSEC;
                    assert!(
                        shift.abs() < 1.5 * gate,
                        "{rate_dph} °/h, seed {seed}, {t} s: moored moved the yaw by {shift:.1}″ (the gate's 3σ·t/2 = {gate:.1}″)"
                    );
                }
                assert!(
                    moored.error[2].abs() < 3.0 * moored.sigma[2],
                    "{rate_dph} °/h, seed {seed}, {t} s: yaw {:.1}″, σ {:.1}″",
                    moored.error[2] / ARCSEC,
                    moored.sigma[2] / ARCSEC
                );
            }
        }
    }
}

/// `spec` (a method with its `[method]` keys, e.g. `oba:domain=position`) as by default otherwise:
/// moored, normalised at one hour.
fn method(spec: &str) -> MethodConfig {
    MethodConfig::from_spec_over(spec, |m| m.with_tn(HOUR)).unwrap()
}

/// The same method with `moored = false` (the heading's trend not read).
fn free(m: MethodConfig) -> MethodConfig {
    let mut m = m;
    match &mut m {
        MethodConfig::Trad(c) => c.moored = false,
        MethodConfig::Rls(c) => c.moored = false,
        MethodConfig::Akf(c) => c.moored = false,
        MethodConfig::Oba(c) => c.moored = false,
        MethodConfig::Pkf(c) => c.moored = false,
    }
    m.with_tn(HOUR)
}

/// The methods that hold the site's Earth-rate axis, each with the share k of ε_U·t its heading
/// carries (methods::moored_heading, docs/long-runs.md): TRIAD at t/2 and t 1/2 on velocities and
/// 5/8 on positions, the q-method 5/9 and 5/8.
const HELD_AXIS: [(&str, f64); 6] = [
    ("trad", 0.5),
    ("trad:domain=position", 0.625),
    ("oba", 5.0 / 9.0),
    ("oba:domain=position", 0.625),
    ("rls", 0.5),
    ("akf", 0.5),
];

/// The [`HELD_AXIS`] methods as by default (moored), then each with `moored = false`.
fn held_axis_moored_then_free() -> Vec<MethodConfig> {
    let moored: Vec<MethodConfig> = HELD_AXIS.iter().map(|(m, _)| method(m)).collect();
    let free = moored.iter().map(|&m| free(m));
    moored.iter().copied().chain(free).collect()
}

/// Biases only, one hour, on `static` and `sway`: ε_U alone, ε_N alone and the scenario's own biases
/// (every one at +0.01 °/h and +100 µg). With `moored = false` each method holding the site's axis
/// carries k·ε_U·t beyond the limit (within 2 % and 0.6″, the methods' own residual with ε_N alone;
/// measured 0.1–2.4 %); moored (the
/// default) it reads ε_U from the heading's trend, removes that share, and is on the limit within
/// a tenth of ε·t/2 (ε = the 0.01 °/h specification: 0.9″ at 1800 s, 1.8″ at 1 h; measured at most
/// 0.58″ and 0.71″) in every case, with pitch and roll untouched and the heading's σ not smaller.
#[test]
fn moored_methods_remove_the_vertical_bias_share() {
    let times = [1800.0, HOUR];
    let eps_dph = 0.01;
    let (methods, n) = (held_axis_moored_then_free(), HELD_AXIS.len());
    for name in ["static", "sway"] {
        for along in [Some([0.0, 0.0, eps_dph]), Some([0.0, eps_dph, 0.0]), None] {
            let sc = biases_only(name, along);
            let e = judge_run(&sc, 1, &methods, &context(&sc), &times).unwrap();
            for (k, &t) in times.iter().enumerate() {
                let (bias, drift, _) = yaw_limit(&sc, t);
                let spec_half = (eps_dph * sins_align::earth::DPH * t / 2.0) / ARCSEC;
                for (i, &(label, share)) in HELD_AXIS.iter().enumerate() {
                    let [m, f] = [e[i][k].unwrap(), e[n + i][k].unwrap()];
                    let off = |j: &sins_align::evaluation::Judged| j.error[2] / ARCSEC - bias;
                    println!(
                        "{name} {along:?} {t} s {label}: off the limit moored {:.2}″ (σ {:.1}″), free {:.2}″, k·ε_U·t = {:.2}″",
                        off(&m),
                        m.sigma[2] / ARCSEC,
                        off(&f),
                        share * drift
                    );
                    if along.is_some_and(|a| a[2] > 0.0) {
                        assert!(
                            (off(&f) - share * drift).abs() < 0.02 * share * drift + 0.6,
                            "{name} {t} s {label}: free {:.2}″ off the limit, k·ε_U·t = {:.2}″",
                            off(&f),
                            share * drift
                        );
                    }
                    assert!(
                        off(&m).abs() < 0.1 * spec_half,
                        "{name} {along:?} {t} s {label}: moored {:.2}″ off the limit, ε·t/2 = {spec_half:.2}″",
                        off(&m)
                    );
                    assert!(m.sigma[2] >= f.sigma[2], "{name} {t} s {label}: σ shrank");
                    assert!(
                        (m.error.xy() - f.error.xy()).abs().max() < 1e-12,
                        "{name} {t} s {label}: the level moved"
                    );
                }
            }
        }
    }
}

/// The assumption fails for the held-axis methods too: `static` with noise and every bias, the
/// ship turning at 1 °/h (a yaw wave of one day's period through its zero). The heading's trend is
/// inconsistent with the bias specification, nothing is removed, and every moored method's answer
/// is its `moored = false` answer to the bit (seeds 1–2); without the turn the same runs differ (the
/// correction is at work, and the refusal is what makes them equal).
#[test]
fn moored_methods_on_a_turning_ship_answer_as_free_ones() {
    let times = [1800.0, HOUR];
    let mut sc = scenario("static", false);
    let period = 24.0 * HOUR;
    sc.angular_waves[2] = vec![sins_align::sim::Wave {
        amplitude: 1.0 / 3600.0 * period / std::f64::consts::TAU,
        period_s: period,
        phase_deg: 0.0,
    }];
    let (methods, n) = (held_axis_moored_then_free(), HELD_AXIS.len());
    let still = scenario("static", false);
    for seed in 1..=2 {
        let e = judge_run(&sc, seed, &methods, &context(&sc), &times).unwrap();
        let e_still = judge_run(&still, seed, &methods, &context(&still), &times).unwrap();
        for k in 0..times.len() {
            for (i, (label, _)) in HELD_AXIS.iter().enumerate() {
                let [m, f] = [e[i][k].unwrap(), e[n + i][k].unwrap()];
                assert_eq!(m.error, f.error, "seed {seed}, {} s, {label}", times[k]);
                assert_eq!(m.sigma, f.sigma, "seed {seed}, {} s, {label}", times[k]);
                let [m, f] = [e_still[i][k].unwrap(), e_still[n + i][k].unwrap()];
                assert_ne!(
                    m.error, f.error,
                    "seed {seed}, {} s, {label}: still",
                    times[k]
                );
            }
        }
    }
}
