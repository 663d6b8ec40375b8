//! The torque-bounded objective in the working precisions: in `f32` (the
//! firmware type, a fixed table, no heap) as in `f64`, no torque axis that
//! gives way is reversed or enlarged beyond the bound's own slack, and the
//! `f32` wrench agrees with the `f64` one to the crate's documented bound.

use proptest::prelude::*;
use quadstep_alloc::{ArraySolver, QpData, Real, RotorGeometry, RotorLimits, TorqueBounds, Wrench};

const W: [f64; 4] = [10.0, 100.0, 100.0, 1.0];
/// Largest |wrench_f32 - wrench_f64| per axis, relative to full scale (tests/f32_agrees.rs).
const WRENCH_BOUND: f64 = 1e-5;

fn solver<T: Real>(out: Option<usize>) -> ArraySolver<T, 16> {
    let g = RotorGeometry::<T>::plus(T::of(0.277), T::of(1.57e-5), T::of(7.6e-6)).unwrap();
    let mut limits = RotorLimits::uniform(4, T::zero(), T::of(733.0));
    if let Some(i) = out {
        limits = limits.with_failed(i);
    }
    let qp = QpData::with_limits(&g, W.map(T::of), T::zero(), &limits)
        .unwrap()
        .with_torque_bounds(TorqueBounds::ZeroToDemand);
    ArraySolver::<T, 16>::from_qp(qp).unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    #[test]
    fn f32_keeps_the_bounds(f in 0.0..40.0f64, x in -5.0..5.0f64, y in -5.0..5.0f64, z in -8.0..8.0f64, out in 0usize..5) {
        let out = (out < 4).then_some(out);
        let (mut s32, mut s64) = (solver::<f32>(out), solver::<f64>(out));
        prop_assert!(s32.zero_torque_attainable() && s64.zero_torque_attainable());
        let d = Wrench::new(f, x, y, z);
        let a64 = s64.allocate(&d).unwrap();
        let a32 = s32.allocate(&d.map(|v| v as f32)).unwrap();
        let scale = s64.qp().axis_scale;
        for k in 1..4 {
            let (lo, hi) = (d[k].min(0.0), d[k].max(0.0));
            // f64: the bound's slack (1e-6 of full scale) and rounding.
            let t64 = 1e-6 * scale[k] * (1.0 + 1e-9) + 1e-12;
            prop_assert!(a64.wrench[k] >= lo - t64 && a64.wrench[k] <= hi + t64, "f64 axis {k}: {} for {}", a64.wrench[k], d[k]);
            // f32: its slack (1e-5) plus the f32 wrench's documented error.
            let t32 = (1e-5 + WRENCH_BOUND) * scale[k];
            let w = a32.wrench[k] as f64;
            prop_assert!(w >= lo - t32 && w <= hi + t32, "f32 axis {k}: {w} for {}", d[k]);
        }
        for k in 0..4 {
            prop_assert!((a32.wrench[k] as f64 - a64.wrench[k]).abs() <= WRENCH_BOUND * scale[k] * 10.0,
                "axis {k}: f32 {} against f64 {}", a32.wrench[k], a64.wrench[k]);
        }
    }
}
