//! The exact allocator and clarabel on the same 10,000 demands (half inside
//! the attainable set, half saturating), side by side in one run. Targets:
//! exact median <= 0.2 us per solve and >= 100x faster than clarabel.
//! Each iteration solves the whole set; per-solve time = reported / 10,000.
//! `exact_precision_10k_demands` runs the no_std core in f32 and f64 on the
//! same demands. `exact` is the default, torque-bounded QP (each torque axis
//! between zero and its demand); `exact_5k_demands/wls_*` is the unbounded
//! QP (`exact-wls`, the default before) on the same demands, side by side.

use criterion::{Criterion, criterion_group, criterion_main};
use quadstep::allocation::{ClarabelSolver, ExactSolver, QpData, RotorGeometry, TorqueBounds, Wrench};
use rand::{RngExt, SeedableRng};
use std::hint::black_box;

fn demands() -> Vec<Wrench> {
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(1);
    (0..10_000)
        .map(|i| {
            if i % 2 == 0 {
                // Inside: near hover, moderate torques.
                Wrench::new(
                    rng.random_range(8.0..16.0),
                    rng.random_range(-0.5..0.5),
                    rng.random_range(-0.5..0.5),
                    rng.random_range(-0.5..0.5),
                )
            } else {
                // Saturating: thrust or torque beyond what the rotors give.
                Wrench::new(
                    rng.random_range(0.0..45.0),
                    rng.random_range(-4.0..4.0),
                    rng.random_range(-4.0..4.0),
                    rng.random_range(-10.0..10.0),
                )
            }
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let g = RotorGeometry::plus(0.277, 1.57e-5, 7.6e-6).unwrap();
    let wmax = 7000.0 * std::f64::consts::PI / 30.0;
    let w = [10.0, 100.0, 100.0, 1.0];
    let ds = demands();
    let bounded = QpData::new(&g, w, 1e-9, 0.0, wmax).unwrap().with_torque_bounds(TorqueBounds::ZeroToDemand);
    let mut ex = ExactSolver::from_qp(bounded.clone()).unwrap();
    let mut wls = ExactSolver::new(&g, w, 1e-9, 0.0, wmax).unwrap();
    let mut cl = ClarabelSolver::from_qp(bounded).unwrap();
    let mut group = c.benchmark_group("allocation_10k_demands");
    group.sample_size(20);
    group.bench_function("exact", |b| {
        b.iter(|| {
            for d in &ds {
                black_box(ex.allocate(black_box(d)).unwrap());
            }
        })
    });
    group.sample_size(10);
    group.bench_function("clarabel", |b| {
        b.iter(|| {
            for d in &ds {
                black_box(cl.allocate(black_box(d)).unwrap());
            }
        })
    });
    group.finish();
    let inside: Vec<Wrench> = ds.iter().step_by(2).copied().collect();
    let outside: Vec<Wrench> = ds.iter().skip(1).step_by(2).copied().collect();
    let mut group = c.benchmark_group("exact_5k_demands");
    group.bench_function("inside", |b| {
        b.iter(|| {
            for d in &inside {
                black_box(ex.allocate(black_box(d)).unwrap());
            }
        })
    });
    group.bench_function("saturating", |b| {
        b.iter(|| {
            for d in &outside {
                black_box(ex.allocate(black_box(d)).unwrap());
            }
        })
    });
    group.bench_function("wls_inside", |b| {
        b.iter(|| {
            for d in &inside {
                black_box(wls.allocate(black_box(d)).unwrap());
            }
        })
    });
    group.bench_function("wls_saturating", |b| {
        b.iter(|| {
            for d in &outside {
                black_box(wls.allocate(black_box(d)).unwrap());
            }
        })
    });
    group.finish();
    eprintln!("bounded exact solver: solves that left the primal-dual iteration: {}", ex.fallbacks());

    // The no_std core in f32 (what firmware runs) beside f64, both with a
    // table sized for 4 rotors, on the same 10,000 demands rounded to f32.
    let g32 = quadstep_alloc::RotorGeometry::<f32>::plus(0.277, 1.57e-5, 7.6e-6).unwrap();
    let w32 = w.map(|x| x as f32);
    let mut e32 = quadstep_alloc::ArraySolver::<f32, 16>::new(&g32, w32, 1e-9, 0.0, wmax as f32).unwrap();
    let mut e64 = quadstep_alloc::ArraySolver::<f64, 16>::new(&g, w, 1e-9, 0.0, wmax).unwrap();
    let ds32: Vec<quadstep_alloc::Wrench<f32>> = ds.iter().map(|d| d.map(|x| x as f32)).collect();
    let ds64: Vec<Wrench> = ds32.iter().map(|d| d.map(|x| x as f64)).collect();
    let mut group = c.benchmark_group("exact_precision_10k_demands");
    group.bench_function("f64", |b| {
        b.iter(|| {
            for d in &ds64 {
                black_box(e64.allocate(black_box(d)).unwrap());
            }
        })
    });
    group.bench_function("f32", |b| {
        b.iter(|| {
            for d in &ds32 {
                black_box(e32.allocate(black_box(d)).unwrap());
            }
        })
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
