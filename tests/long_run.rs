//! Long runs (issue 12): one hour of 200 Hz data. Run with `cargo test --release --test long_run`.
//!
//! `trad` keeps a decimated history (bounded memory) and interpolates V^{b0} at t2/2: over an
//! hour of noisy `sway` its attitude equals the full-history TRIAD within a tenth of its σ.

use sins_align::attitude::euler_error;
use sins_align::earth::ARCSEC;
use sins_align::identification::{AxisSnapshot, Domain};
use sins_align::mechanisation::Mechanisation;
use sins_align::methods::{noise_floor, Context, Solver, Traditional};
use sins_align::sim::{Scenario, Simulator};
use sins_align::triad::triad;
use sins_align::AlignmentConfig;

const HOUR: f64 = 3600.0;

fn scenario(name: &str) -> Scenario {
    let mut sc = Scenario::by_name(name).unwrap();
    sc.duration_s = HOUR;
    sc
}

fn context(s: &Scenario) -> Context {
    AlignmentConfig::at(s.latitude_deg, s.height_m)
        .context()
        .unwrap()
}

/// `trad` keeps a decimated history (bounded memory) and still equals the full-history TRIAD at
/// t1 = t2/2 within a tenth of its σ over one noisy hour on `sway`.
#[test]
fn decimated_trad_equals_full_history() {
    let sc = scenario("sway");
    let ctx = context(&sc);
    let sim = Simulator::new(&sc, 1).unwrap();
    let mut mech = Mechanisation::new(ctx.subsamples).unwrap();
    let mut solver = Traditional::new(ctx.earth, Domain::Velocity, ctx.start_s, ctx.noise);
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
