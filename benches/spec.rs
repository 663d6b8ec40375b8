//! Robustness of a formula with five nested bounded temporal operators over
//! a 37,000-sample trace (the paper's mission at 1 kHz, 37 s), by the
//! linear-time evaluator of src/spec/robustness.rs. Target: well under 1 ms.

use criterion::{Criterion, criterion_group, criterion_main};
use quadstep::spec::robustness::Evaluator;
use quadstep::spec::{Signal, SignalSource, parse, robustness};
use std::hint::black_box;

struct Table {
    cols: Vec<(Signal, Vec<f64>)>,
}

impl SignalSource for Table {
    fn len(&self) -> usize {
        self.cols[0].1.len()
    }
    fn dt(&self) -> f64 {
        1e-3
    }
    fn column(&self, s: Signal) -> &[f64] {
        &self.cols.iter().find(|(c, _)| *c == s).expect("bench signal").1
    }
}

fn bench(c: &mut Criterion) {
    let n = 37_000;
    let wave = |f: f64, a: f64| (0..n).map(|k| a * (1.0 + (k as f64 * 1e-3 * f).sin())).collect::<Vec<_>>();
    let t = Table {
        cols: vec![
            (Signal::Phi, wave(0.7, 3.0)),
            (Signal::Omega, wave(2.3, 0.8)),
            (Signal::Tilt, wave(0.3, 15.0)),
            (Signal::Pinned, wave(5.0, 0.4)),
        ],
    };
    let f = parse(
        "always[0, 30] (eventually[0, 2] (phi < 2 and always[0, 0.5] omega < 1) \
         or not eventually[1, 3] (tilt > 20 until[0, 1] pinned < 0.5))",
    )
    .expect("bench formula parses");
    // A fresh evaluator per call (allocates its buffers), and one reused as a
    // falsification campaign reuses it across runs.
    c.bench_function("robustness_37k_samples_5_nested/fresh", |b| {
        b.iter(|| black_box(robustness(black_box(&f), &t)[0]))
    });
    let mut ev = Evaluator::default();
    for text in [
        "phi < 2",
        "always[0, 30] phi < 2",
        "always[0, 0.5] phi < 2",
        "phi < 2 and omega < 1",
        "tilt > 20 until[0, 1] pinned < 0.5",
    ] {
        let g = parse(text).expect("parses");
        c.bench_function(&format!("part/{text}"), |b| b.iter(|| black_box(ev.eval_at_start(black_box(&g), &t))));
    }
    c.bench_function("robustness_37k_samples_5_nested/reused", |b| {
        b.iter(|| black_box(ev.eval_at_start(black_box(&f), &t)))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
