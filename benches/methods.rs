//! Offline throughput per method on one core: IMU samples pushed per second (criterion reports
//! elements/s), with one estimate read every 0.5 s of data as the attitude CSV needs.

use criterion::{black_box, criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use sins_align::methods::Aligner;
use sins_align::sim::{Scenario, Simulator};
use sins_align::{AlignmentConfig, MethodConfig, METHODS};

fn methods(c: &mut Criterion) {
    let mut sc = Scenario::by_name("sway-linear").unwrap();
    sc.duration_s = 60.0;
    let samples: Vec<_> = Simulator::new(&sc, 1).unwrap().collect();
    let every = (0.5 * sc.rate_hz) as usize;
    let mut group = c.benchmark_group("push");
    group.throughput(Throughput::Elements(samples.len() as u64));
    for name in METHODS {
        group.bench_with_input(BenchmarkId::from_parameter(name), name, |b, name| {
            b.iter(|| {
                let mut config = AlignmentConfig::at(sc.latitude_deg, sc.height_m);
                config.method = MethodConfig::by_name(name).unwrap();
                let mut a = config.build().unwrap();
                for (k, s) in samples.iter().enumerate() {
                    a.push(s).unwrap();
                    if k % every == 0 {
                        black_box(a.estimate());
                    }
                }
                black_box(a.estimate())
            })
        });
    }
    group.finish();
}

criterion_group!(benches, methods);
criterion_main!(benches);
