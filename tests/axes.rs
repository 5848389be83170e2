//! The three per-axis identifications are independent values: updating them on three threads gives
//! bit-identical estimates to the sequential `Stages::push`.

use sins_align::methods::{lockstep, Aligner};
use sins_align::sim::{Scenario, Simulator};
use sins_align::{AlignmentConfig, MethodConfig};

#[test]
fn axes_on_three_threads_are_bit_identical_to_sequential() {
    let mut sc = Scenario::by_name("sway-linear").unwrap();
    sc.duration_s = 30.0;
    for method in ["rls", "akf", "pkf"] {
        let mut config = AlignmentConfig::at(sc.latitude_deg, sc.height_m);
        config.method = MethodConfig::by_name(method).unwrap();
        let mut sequential = config.build().unwrap();
        let mut staged = config.build().unwrap();
        let mut axes = staged
            .axes
            .take()
            .expect("identification methods have axes");
        for sample in Simulator::new(&sc, 5).unwrap() {
            sequential.push(&sample).unwrap();
            if let Some(epoch) = staged.mechanisation.push(&sample).unwrap() {
                let snaps = std::thread::scope(|s| {
                    let handles: Vec<_> = axes
                        .iter_mut()
                        .map(|a| s.spawn(move || a.update(&epoch)))
                        .collect();
                    let v: Vec<_> = handles.into_iter().map(|h| h.join().unwrap()).collect();
                    [v[0], v[1], v[2]]
                });
                staged.solver.observe(&epoch, lockstep(snaps).as_ref());
            }
            assert_eq!(
                sequential.estimate(),
                staged.solver.solve(),
                "{method} at t = {}",
                sample.t
            );
        }
        assert!(sequential.estimate().is_some());
    }
}
