//! One whole Monte Carlo run (paper law, 1 m/s: 37,000 control steps).

use criterion::{Criterion, criterion_group, criterion_main};
use quadstep::params::Scenario;

fn bench(c: &mut Criterion) {
    let sc = Scenario::paper();
    let mut group = c.benchmark_group("monte_carlo_run");
    group.sample_size(10);
    group.bench_function("paper_law_1mps", |b| {
        b.iter(|| {
            let mut sim = sc.simulator(1.0, 7).unwrap();
            let mut peak: f64 = 0.0;
            sim.run(|s| peak = peak.max(s.phi)).unwrap();
            peak
        })
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
