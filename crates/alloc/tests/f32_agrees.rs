//! The `f32` allocator agrees with the `f64` one to a stated bound.
//!
//! Both solve the same QP: construction is computed in `f64` and rounded once
//! (crate docs), so the difference is the rounding of the per-solve
//! arithmetic in `f32` (unit roundoff 6e-8) amplified by the QP's
//! sensitivity (the solution of a strictly convex QP is Lipschitz in its
//! data, with a constant near the condition number of the scaled Hessian,
//! about 100 for the default weights). With more than 4 rotors the
//! regulariser alone decides how the rotors share a wrench, and f32 rounding
//! moves that share by about `1e-6 / rho` of full speed (`Real::MIN_RHO_REDUNDANT`).
//!
//! Measured by `measure_the_bounds` over 100,000 random cases of each kind
//! (layout, arm, coefficients, demand from hover to twice beyond reach, a
//! rotor out), largest difference relative to full scale:
//!
//! | case | speeds | wrench |
//! |---|---|---|
//! | quadrotor, rho 0 or 1e-9 | 2.70e-5 | 1.42e-6 |
//! | hexa/octocopter, rho 1e-4, a rotor out or not | 1.07e-2 | 2.56e-6 |
//!
//! The bounds asserted below leave a margin of 4x to 7x over those figures;
//! they are the bounds the crate documents for `f32`.

use proptest::prelude::*;
use quadstep_alloc::{ArraySolver, Real, Rotor, RotorGeometry, RotorLimits, Spin, Wrench};

/// Largest |speed_f32 - speed_f64| of a quadrotor, relative to the highest rotor speed.
const SPEED_BOUND: f64 = 1e-4;
/// The same with more than 4 rotors (the share among redundant rotors).
const REDUNDANT_SPEED_BOUND: f64 = 5e-2;
/// Largest |wrench_f32 - wrench_f64| per axis, relative to the axis' full scale.
const WRENCH_BOUND: f64 = 1e-5;

const W: [f64; 4] = [10.0, 100.0, 100.0, 1.0];

fn ring<T: Real>(n: usize, l: f64, k_f: f64, k_tau: f64) -> RotorGeometry<T> {
    let rotors: Vec<Rotor<T>> = (0..n)
        .map(|i| {
            let a = 2.0 * std::f64::consts::PI * i as f64 / n as f64;
            Rotor {
                position: nalgebra::Vector3::new(T::of(l * a.cos()), T::of(l * a.sin()), T::zero()),
                spin: if i % 2 == 0 { Spin::Cw } else { Spin::Ccw },
                k_f: T::of(k_f),
                k_tau: T::of(k_tau),
            }
        })
        .collect();
    RotorGeometry::new(&rotors).unwrap()
}

/// Largest relative differences (speed, wrench) between the two precisions for one case.
fn compare(n: usize, rho: f64, failed: Option<usize>, l: f64, k_f: f64, k_tau: f64, demand: [f64; 4]) -> (f64, f64) {
    let wmax = 733.0;
    let g64 = ring::<f64>(n, l, k_f, k_tau);
    let g32 = ring::<f32>(n, l, k_f, k_tau);
    let mut l64 = RotorLimits::uniform(n, 0.0, wmax);
    let mut l32 = RotorLimits::uniform(n, 0.0f32, wmax as f32);
    if let Some(i) = failed {
        l64 = l64.with_failed(i);
        l32 = l32.with_failed(i);
    }
    let mut s64 = ArraySolver::<f64, 256>::with_limits(&g64, W, rho, &l64).unwrap();
    let mut s32 = ArraySolver::<f32, 256>::with_limits(&g32, W.map(|w| w as f32), rho as f32, &l32).unwrap();
    let scale = s64.qp().axis_scale;
    // The demand as fractions of each axis' full scale (thrust >= 0), rounded to f32 for both.
    let d32 = Wrench::<f32>::new(
        (demand[0] * scale[0]) as f32,
        (demand[1] * scale[1]) as f32,
        (demand[2] * scale[2]) as f32,
        (demand[3] * scale[3]) as f32,
    );
    let d64 = d32.map(|x| x as f64);
    let a64 = s64.allocate(&d64).unwrap();
    let a32 = s32.allocate(&d32).unwrap();
    let mut ds: f64 = 0.0;
    for i in 0..n {
        ds = ds.max((a32.speeds[i] as f64 - a64.speeds[i]).abs() / wmax);
    }
    let mut dw: f64 = 0.0;
    for k in 0..4 {
        dw = dw.max((a32.wrench[k] as f64 - a64.wrench[k]).abs() / scale[k]);
    }
    // Status: an axis the f64 solver meets to 1e-7 of scale is met in f32;
    // an axis f64 misses by more than 1e-3 of scale is reported in f32 too.
    let e64 = a64.wrench - d64;
    let gave32 = a32.gave_way();
    let gave32 = [gave32.thrust, gave32.roll, gave32.pitch, gave32.yaw];
    for k in 0..4 {
        let rel = e64[k].abs() / scale[k];
        if rel < 1e-7 {
            assert!(!gave32[k], "axis {k}: f64 meets it ({rel:e}) but f32 says it gave way");
        }
        if rel > 1e-3 {
            assert!(gave32[k], "axis {k}: f64 misses it by {rel:e} but f32 says it was met");
        }
    }
    (ds, dw)
}

fn demand() -> impl Strategy<Value = [f64; 4]> {
    // From well inside the attainable set to twice beyond it on every axis.
    (0.0..1.5f64, -1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64).prop_map(|(f, x, y, z)| [f, x, y, z])
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn quadrotor(l in 0.1..0.5f64, k_f in 5e-6..3e-5f64, ratio in 0.2..0.8f64, d in demand(), layout in 0..2usize) {
        let (ds, dw) = compare(4, if layout == 0 { 0.0 } else { 1e-9 }, None, l, k_f, k_f * ratio, d);
        prop_assert!(ds <= SPEED_BOUND, "speed differs by {ds:e} of full scale");
        prop_assert!(dw <= WRENCH_BOUND, "wrench differs by {dw:e} of full scale");
    }

    #[test]
    fn hex_and_octo_with_a_rotor_out(l in 0.1..0.5f64, k_f in 5e-6..3e-5f64, ratio in 0.2..0.8f64, d in demand(), eight in proptest::bool::ANY, out in proptest::option::of(0..6usize)) {
        let n = if eight { 8 } else { 6 };
        let (ds, dw) = compare(n, <f32 as Real>::MIN_RHO_REDUNDANT, out, l, k_f, k_f * ratio, d);
        prop_assert!(ds <= REDUNDANT_SPEED_BOUND, "speed differs by {ds:e} of full scale");
        prop_assert!(dw <= WRENCH_BOUND, "wrench differs by {dw:e} of full scale");
    }
}

#[test]
#[ignore = "measurement behind the bounds in the module docs: cargo test -p quadstep-alloc --release -- --ignored --nocapture"]
fn measure_the_bounds() {
    use proptest::strategy::ValueTree;
    use proptest::test_runner::TestRunner;
    let mut runner = TestRunner::deterministic();
    let (mut q, mut r) = ((0.0f64, 0.0f64), (0.0f64, 0.0f64));
    let strat =
        (0.1..0.5f64, 5e-6..3e-5f64, 0.2..0.8f64, demand(), proptest::bool::ANY, proptest::option::of(0..6usize));
    for _ in 0..100_000 {
        let (l, k_f, ratio, d, eight, out) = strat.new_tree(&mut runner).unwrap().current();
        let a = compare(4, 0.0, None, l, k_f, k_f * ratio, d);
        q = (q.0.max(a.0), q.1.max(a.1));
        let b = compare(if eight { 8 } else { 6 }, 1e-4, out, l, k_f, k_f * ratio, d);
        r = (r.0.max(b.0), r.1.max(b.1));
    }
    assert!(q.0 <= SPEED_BOUND && r.0 <= REDUNDANT_SPEED_BOUND && q.1.max(r.1) <= WRENCH_BOUND);
    println!("quadrotor: speed {:.2e}, wrench {:.2e}; hex/octo: speed {:.2e}, wrench {:.2e}", q.0, q.1, r.0, r.1);
}
