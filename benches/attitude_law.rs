//! One evaluation of each attitude law (generated code), tau_b and alpha1.
//! Target: < 100 ns per tau_b evaluation.

use criterion::{Criterion, criterion_group, criterion_main};
use quadstep::control::generated::{corrected_law, paper_law};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let qb = [0.1, -0.2, 0.3, 0.927_361_849_549_570_4];
    let qd = [0.05, 0.1, -0.2, 0.972_496_786_627_366_4];
    let w = [0.3, -0.5, 1.2];
    let j = [22.595e-3, 22.185e-3, 37.615e-3, -0.284e-6, 8.114e-6, 70.249e-6];
    c.bench_function("tau_b/paper", |b| {
        b.iter(|| paper_law::tau_b(black_box(&qb), black_box(&qd), black_box(&w), black_box(&j), 12.0, 4.0))
    });
    c.bench_function("tau_b/corrected", |b| {
        b.iter(|| corrected_law::tau_b(black_box(&qb), black_box(&qd), black_box(&w), black_box(&j), 12.0, 4.0))
    });
    c.bench_function("tau_b/paper_matrix_reference", |b| {
        b.iter(|| {
            quadstep::control::reference::paper_tau_b(
                black_box(&qb),
                black_box(&qd),
                black_box(&w),
                black_box(&j),
                12.0,
                4.0,
            )
        })
    });
    c.bench_function("alpha1/paper", |b| b.iter(|| paper_law::alpha1(black_box(&qb), black_box(&qd), 12.0)));
    c.bench_function("alpha1/corrected", |b| b.iter(|| corrected_law::alpha1(black_box(&qb), black_box(&qd), 12.0)));
}

criterion_group!(benches, bench);
criterion_main!(benches);
