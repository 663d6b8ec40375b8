//! One 1 kHz control step of the full closed loop (sensors with noise,
//! position control, attitude law, exact allocation, plant RK4 with rotor
//! lag and disturbances), for both laws. Target: < 0.5 us on one core.

use criterion::{Criterion, criterion_group, criterion_main};
use quadstep::params::{LawKind, Scenario};
use quadstep::sim::Simulator;
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    for law in [LawKind::Paper, LawKind::Corrected] {
        let mut sc = Scenario::paper();
        sc.attitude.law = law;
        let mut sim = Simulator::new(&sc, 1.0, 7).unwrap();
        sim.set_steps(u64::MAX);
        // Fly into the mission so the state is not trivial.
        for _ in 0..3000 {
            sim.step().unwrap();
        }
        c.bench_function(&format!("control_step/{}", law.name()), |b| b.iter(|| black_box(sim.step().unwrap())));
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
