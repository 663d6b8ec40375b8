//! One 1 kHz control step of the full closed loop (sensors with noise,
//! position control, attitude law, exact allocation, plant RK4 with rotor
//! lag and disturbances), for every built-in law, the corrected law on
//! the min-snap mission, and the corrected and lag-aware laws on it with the
//! attitude feed-forward. Target: < 0.5 us on one core.

use criterion::{Criterion, criterion_group, criterion_main};
use quadstep::control::LawKind;
use quadstep::params::{Override, Scenario};
use quadstep::sim::ReferenceKind;
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    for law in LawKind::ALL {
        let sc = Scenario::paper().with(&[Override::Law(law)]).unwrap();
        let mut sim = sc.run_builder(1.0).unwrap().seed(7).steps(u64::MAX).build().unwrap();
        // Fly into the mission so the state is not trivial.
        for _ in 0..3000 {
            sim.step().unwrap();
        }
        c.bench_function(&format!("control_step/{}", law.name()), |b| b.iter(|| black_box(sim.step().unwrap())));
    }
    // The min-snap mission (mission.reference = "minsnap"): the reference's cost per step.
    let sc = Scenario::paper()
        .with(&[Override::Law(LawKind::Corrected)])
        .unwrap()
        .edit("mission.reference = \"minsnap\"", |f| f.mission.reference = Some(ReferenceKind::MinSnap))
        .unwrap();
    let mut sim = sc.run_builder(1.0).unwrap().seed(7).steps(u64::MAX).build().unwrap();
    for _ in 0..3000 {
        sim.step().unwrap();
    }
    c.bench_function("control_step/corrected-minsnap", |b| b.iter(|| black_box(sim.step().unwrap())));
    // The same with the attitude feed-forward (the position loop's derivative by jets, and the
    // corrected and lag-aware laws' feed-forward terms).
    for law in [LawKind::Corrected, LawKind::LagAware] {
        let ff = sc
            .with(&[Override::Law(law)])
            .unwrap()
            .edit("attitude_control.feed_forward = true", |f| f.attitude_control.feed_forward = Some(true))
            .unwrap();
        let mut sim = ff.run_builder(1.0).unwrap().seed(7).steps(u64::MAX).build().unwrap();
        for _ in 0..3000 {
            sim.step().unwrap();
        }
        let name = format!("control_step/{}-minsnap-ff", law.name());
        c.bench_function(&name, |b| b.iter(|| black_box(sim.step().unwrap())));
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
