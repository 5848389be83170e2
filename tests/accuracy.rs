//! Alignment accuracy against simulated truth and the theoretical limit (docs/alignment.md §8, §11).
//! Long simulations: run with `cargo test --release`.

use sins_align::earth::{Earth, ARCSEC};
use sins_align::evaluation::evaluate_run;
use sins_align::identification::Domain;
use sins_align::limit::limit;
use sins_align::methods::{Context, MethodConfig, ObaConfig, PkfConfig, TradConfig};
use sins_align::sim::{Scenario, Simulator};
use sins_align::AlignmentConfig;

const TIMES: [f64; 4] = [60.0, 120.0, 300.0, 600.0];

fn context(s: &Scenario) -> Context {
    AlignmentConfig::at(s.latitude_deg, s.height_m)
        .context()
        .unwrap()
}

/// The methods by name, with their defaults (T_n = 600 s).
fn by_name(methods: &[&str]) -> Vec<MethodConfig> {
    methods
        .iter()
        .map(|m| MethodConfig::by_name(m).unwrap())
        .collect()
}

/// Errors (arcsec, [pitch, roll, yaw]) of `methods` on `scenario`, noise seed 1, at `times`.
fn errors(scenario: &Scenario, methods: &[&str], times: &[f64]) -> Vec<Vec<[f64; 3]>> {
    evaluate_run(scenario, 1, &by_name(methods), &context(scenario), times)
        .unwrap()
        .into_iter()
        .map(|m| {
            m.into_iter()
                .map(|e| (e.expect("an estimate exists after 5 s") / ARCSEC).into())
                .collect()
        })
        .collect()
}

/// Error-free data at 600 s: the direct methods, on velocities and on positions, are exact to 2″
/// (level) and 10″ (yaw).
#[test]
fn error_free_direct_methods_are_near_exact() {
    for name in ["static", "sway"] {
        let sc = Scenario::by_name(name).unwrap().error_free();
        for domain in [Domain::Velocity, Domain::Position] {
            let methods = [
                MethodConfig::Trad(TradConfig {
                    domain,
                    ..TradConfig::default()
                }),
                MethodConfig::Oba(ObaConfig {
                    domain,
                    ..ObaConfig::default()
                }),
            ];
            let e = evaluate_run(&sc, 1, &methods, &context(&sc), &[600.0]).unwrap();
            for (m, method) in ["trad", "oba"].iter().enumerate() {
                let [p, r, y]: [f64; 3] = (e[m][0].unwrap() / ARCSEC).into();
                assert!(
                    p.abs() < 2.0 && r.abs() < 2.0 && y.abs() < 10.0,
                    "{name} {method} {domain:?}: {p} {r} {y}"
                );
            }
        }
    }
}

/// Error-free data at 600 s, identification methods, bounded by their model-truncation error.
///
/// `rls` and `akf` fit V^{b0} = B[τ, τ², τ³]: the first neglected term of V^{i0} is the east
/// −g cL ω³ t⁴/24 (§5.1), (ωT)²/12 = 1.6e-4 rad (33″) of the yaw lever g cL ω T²/2 at T = 600 s if
/// left unabsorbed. A cubic fit absorbs its projection on [t, t², t³]; the rest is at most the
/// Chebyshev residual of t⁴ on [0, T], T⁴/2⁷ of T⁴, i.e. 33″/128 ≈ 0.26″. `pkf`'s trigonometric
/// basis is exact (eq. 16): its only errors are the mechanisation's (< 1″ over 600 s, see sim tests).
/// Bound used for all three: 1″ per angle.
#[test]
fn error_free_identification_methods_within_model_error() {
    for name in ["static", "sway"] {
        let sc = Scenario::by_name(name).unwrap().error_free();
        let methods = ["rls", "akf", "pkf"];
        let e = errors(&sc, &methods, &[600.0]);
        for (m, method) in methods.iter().enumerate() {
            let [p, r, y] = e[m][0];
            assert!(
                p.abs() < 1.0 && r.abs() < 1.0 && y.abs() < 1.0,
                "{name} {method}: {p} {r} {y}"
            );
        }
    }
}

/// Biases only (no noise) on `static`: pitch and roll within 2″ of the limit (eq. 24), yaw within
/// 15 % of it, at every epoch from 60 s to 600 s — for `pkf`, whose first vector is the current
/// specific force. The methods whose first vector lies in the past (`trad`, `oba`, `rls`, `akf`:
/// t2/2 or t0) carry the gyro drift accumulated since then, ε·t/2 ≈ 3″ per axis at 600 s; they are
/// held to the yaw bound and to 2″ + ε·t in level.
#[test]
fn bias_only_static_lands_on_the_limit() {
    let sc = Scenario::by_name("static").unwrap().bias_only();
    let methods = ["pkf", "trad", "rls", "akf", "oba"];
    let e = errors(&sc, &methods, &TIMES);
    let earth = Earth::new(sc.latitude_deg.to_radians(), 0.0);
    let sim = Simulator::new(&sc, 1).unwrap();
    let si = sc.errors.to_si();
    for (m, method) in methods.iter().enumerate() {
        for (k, &t) in TIMES.iter().enumerate() {
            let lim = limit(&earth, &si, &sim.truth(0.0), &sim.truth(t), t).bias / ARCSEC;
            let [p, r, y] = e[m][k];
            let level_tol = if *method == "pkf" {
                2.0
            } else {
                2.0 + si.gyro_bias.norm() * t / ARCSEC
            };
            assert!(
                (p - lim[0]).abs() < level_tol,
                "{method} {t} s pitch {p} vs limit {}",
                lim[0]
            );
            assert!(
                (r - lim[1]).abs() < level_tol,
                "{method} {t} s roll {r} vs limit {}",
                lim[1]
            );
            assert!(
                (y - lim[2]).abs() < 0.15 * lim[2].abs(),
                "{method} {t} s yaw {y} vs limit {}",
                lim[2]
            );
        }
    }
}

/// Under linear sway, fitting the position with the offset terms beats raw dual vectors by far (§2.3):
/// on `sway-heavy` at 600 s `trad` is off by > 10′ while `pkf` stays within 3× the limit's yaw.
#[test]
fn pkf_suppresses_linear_sway() {
    let sc = Scenario::by_name("sway-heavy").unwrap();
    let e = errors(&sc, &["trad", "pkf"], &[600.0]);
    let earth = Earth::new(sc.latitude_deg.to_radians(), 0.0);
    let sim = Simulator::new(&sc, 1).unwrap();
    let lim = limit(
        &earth,
        &sc.errors.to_si(),
        &sim.truth(0.0),
        &sim.truth(600.0),
        600.0,
    );
    assert!(e[0][0][2].abs() > 600.0, "trad yaw {}", e[0][0][2]);
    assert!(
        e[1][0][2].abs() < 3.0 * lim.rms[2] / ARCSEC,
        "pkf yaw {} vs limit_rms {}",
        e[1][0][2],
        lim.rms[2] / ARCSEC
    );
}

/// The sway lines identified from the data (tuned oscillators per axis) are what keep `pkf` near the
/// limit early under heavy linear sway: at 120 s on `sway-heavy` (seeds 1–4) they cut the mean yaw
/// error by more than half against the same filter without them.
#[test]
fn sway_lines_suppress_the_oscillation() {
    let sc = Scenario::by_name("sway-heavy").unwrap();
    let mean_abs_yaw = |pkf: PkfConfig| {
        (1..=4)
            .map(|seed| {
                let e = evaluate_run(
                    &sc,
                    seed,
                    &[MethodConfig::Pkf(pkf)],
                    &context(&sc),
                    &[120.0],
                )
                .unwrap();
                (e[0][0].unwrap()[2] / ARCSEC).abs()
            })
            .sum::<f64>()
            / 4.0
    };
    let with = mean_abs_yaw(PkfConfig::default());
    let without = mean_abs_yaw(PkfConfig {
        sway_window_s: 0.0,
        ..PkfConfig::default()
    });
    assert!(
        with < 0.5 * without,
        "with the sway lines {with}″, without {without}″"
    );
}
