//! Per-rotor limits and rotor failures: every rotor stays inside its own
//! [min, max] (a failed rotor at 0), the solution is the QP's optimum (KKT),
//! a hexa- or octocopter with any one rotor out still hovers exactly, a
//! quadrotor with one rotor out gives up yaw first and its status says so,
//! and the saturation status reports the demanded and achieved wrench and
//! which rotors sit at which limit.

use nalgebra::Vector3;
use proptest::prelude::*;
use quadstep::allocation::{
    AllocStatus, Allocator, AllocatorKind, ExactSolver, Rotor, RotorGeometry, RotorLimits, Spin, TorqueBounds, Wrench,
    ranges,
};

const KF: f64 = 1.57e-5;
const KT: f64 = 7.6e-6;
const WMAX: f64 = 7000.0 * std::f64::consts::PI / 30.0;
const WEIGHTS: [f64; 4] = [10.0, 100.0, 100.0, 1.0];
/// The paper vehicle's weight (N).
const HOVER: f64 = 1.2 * 9.81;

fn ring(n: usize) -> RotorGeometry {
    let rotors = (0..n)
        .map(|i| {
            let a = 2.0 * std::f64::consts::PI * i as f64 / n as f64;
            let spin = if i % 2 == 0 { Spin::Cw } else { Spin::Ccw };
            Rotor { position: Vector3::new(0.277 * a.cos(), 0.277 * a.sin(), 0.0), spin, k_f: KF, k_tau: KT }
        })
        .collect::<Vec<_>>();
    RotorGeometry::new(&rotors).unwrap()
}

fn relative_errors(s: &ExactSolver, d: &Wrench) -> [f64; 4] {
    let mut s = s.clone();
    let r = s.allocate(d).unwrap();
    let e = r.wrench - r.demanded;
    [0, 1, 2, 3].map(|k| e[k].abs() / s.qp().axis_scale[k])
}

#[test]
fn hexa_and_octocopter_hover_with_any_one_rotor_out() {
    for n in [6, 8] {
        let g = ring(n);
        for out in 0..n {
            let limits = RotorLimits::uniform(n, 0.0, WMAX).with_failed(out);
            let mut s = ExactSolver::with_limits(&g, WEIGHTS, 1e-9, &limits).unwrap();
            let d = Wrench::new(HOVER, 0.0, 0.0, 0.0);
            let r = s.allocate(&d).unwrap();
            assert_eq!(r.speeds[out], 0.0, "{n} rotors, rotor {} out", out + 1);
            assert_eq!(r.status, AllocStatus::Exact, "{n} rotors, rotor {} out: {r:?}", out + 1);
            assert!(
                r.rotors_at_min & (1 << out) != 0 && r.rotors_at_max & (1 << out) != 0,
                "a failed rotor is at both"
            );
            // The QP's optimum: the KKT residual of its scaled solution vanishes.
            let x = s.solve_scaled(&d);
            assert!(s.qp().kkt_residual(&x, &d) < 1e-6, "{n} rotors, rotor {} out", out + 1);
            assert_eq!(s.fallbacks(), 0, "a fixed rotor never needs the exhaustive search");
            // And a saturating roll demand is met as far as the remaining rotors go, yaw giving way last of the torques.
            let big = Wrench::new(HOVER, 10.0, 0.0, 0.0);
            let r = s.allocate(&big).unwrap();
            assert!(r.gave_way().roll && r.wrench[1] > 1.0, "{r:?}");
            assert!((0..n).all(|i| r.speeds[i] >= 0.0 && r.speeds[i] <= WMAX));
        }
    }
}

#[test]
fn a_quadrotor_with_one_rotor_out_gives_up_yaw_first_and_says_so() {
    let g = RotorGeometry::plus(0.277, KF, KT).unwrap();
    let d = Wrench::new(HOVER, 0.0, 0.0, 0.0);
    for out in 0..4 {
        let limits = RotorLimits::uniform(4, 0.0, WMAX).with_failed(out);
        let soft = ExactSolver::with_limits(&g, WEIGHTS, 1e-9, &limits).unwrap();
        let r = soft.clone().allocate(&d).unwrap();
        assert!(r.gave_way().yaw, "rotor {} out: the status names yaw: {r:?}", out + 1);
        let e = relative_errors(&soft, &d);
        // Yaw carries most of the loss even with the soft default weights...
        assert!(e[3] > 5.0 * e[0].max(e[1]).max(e[2]), "rotor {} out: {e:?}", out + 1);
        // ... and nearly all of it with near-strict ones.
        let strict = ExactSolver::with_limits(&g, [1e2, 1e4, 1e4, 1e-2], 1e-9, &limits).unwrap();
        let e = relative_errors(&strict, &d);
        assert!(e[3] > 0.3 && e[0].max(e[1]).max(e[2]) < 1e-4, "rotor {} out, strict: {e:?}", out + 1);
    }
}

#[test]
fn failure_ranges_shrink_the_healthy_ones() {
    for n in [4, 6, 8] {
        let g = if n == 4 { RotorGeometry::plus(0.277, KF, KT).unwrap() } else { ring(n) };
        let all = RotorLimits::uniform(n, 0.0, WMAX);
        let healthy = ranges(&g, WEIGHTS, 1e-9, &all, TorqueBounds::Unbounded, HOVER).unwrap();
        assert_eq!(healthy.hover_gives_way, Default::default());
        for out in 0..n {
            let r = ranges(&g, WEIGHTS, 1e-9, &all.with_failed(out), TorqueBounds::Unbounded, HOVER).unwrap();
            assert!(r.thrust_max < healthy.thrust_max, "{n}/{out}");
            for ((lo, hi), (hlo, hhi)) in [(r.roll, healthy.roll), (r.pitch, healthy.pitch), (r.yaw, healthy.yaw)] {
                assert!(lo >= hlo - 1e-9 && hi <= hhi + 1e-9, "{n}/{out}: [{lo}, {hi}] outside [{hlo}, {hhi}]");
            }
        }
    }
}

#[test]
fn bad_per_rotor_limits_are_refused() {
    let g = ring(6);
    let base = RotorLimits::uniform(6, 0.0, WMAX);
    for bad in [base.with_rotor(2, 300.0, 100.0), base.with_rotor(0, -1.0, 100.0), base.with_rotor(5, 0.0, f64::NAN)] {
        let e = ExactSolver::with_limits(&g, WEIGHTS, 1e-9, &bad).unwrap_err().to_string();
        assert!(e.contains("speed limits"), "{e}");
    }
    let dead = (0..6).fold(base, |l, i| l.with_failed(i));
    assert!(ExactSolver::with_limits(&g, WEIGHTS, 1e-9, &dead).is_err(), "no rotor can turn");
    assert!(
        ExactSolver::with_limits(&g, WEIGHTS, 1e-9, &RotorLimits::uniform(4, 0.0, WMAX)).is_err(),
        "4 limits, 6 rotors"
    );
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, failure_persistence: None, ..ProptestConfig::default() })]

    /// Any per-rotor limits and demand: every allocator keeps each rotor in
    /// its own box and reports the demanded wrench, the achieved one and the
    /// rotors at each limit consistently with the speeds.
    #[test]
    fn each_rotor_stays_in_its_own_box(
        n in prop_oneof![Just(6usize), Just(8usize)],
        boxes in proptest::collection::vec((0.0..0.6f64, 0.4..1.0f64), 8),
        failed in proptest::option::of(0usize..6),
        d in (0.0..40.0f64, -3.0..3.0f64, -3.0..3.0f64, -3.0..3.0f64),
    ) {
        let g = ring(n);
        let mut limits = RotorLimits::uniform(n, 0.0, WMAX);
        for (i, (lo, hi)) in boxes.iter().enumerate().take(n) {
            limits = limits.with_rotor(i, lo.min(*hi) * WMAX, hi.max(*lo) * WMAX);
        }
        if let Some(f) = failed {
            limits = limits.with_failed(f);
        }
        let d = Wrench::new(d.0, d.1, d.2, d.3);
        for kind in [AllocatorKind::Exact, AllocatorKind::ExactWls, AllocatorKind::Clip, AllocatorKind::Px4] {
            let mut a = Allocator::with_limits(kind, &g, WEIGHTS, 1e-9, &limits).unwrap();
            let r = a.allocate(&d).unwrap();
            prop_assert_eq!(r.demanded, d);
            for i in 0..n {
                let (lo, hi) = (limits.min[i], limits.max[i]);
                prop_assert!(r.speeds[i] >= lo && r.speeds[i] <= hi, "{:?} rotor {}: {} not in [{}, {}]", kind, i, r.speeds[i], lo, hi);
                let at_min = r.rotors_at_min & (1 << i) != 0;
                let at_max = r.rotors_at_max & (1 << i) != 0;
                prop_assert!(!at_min || (r.speeds[i] - lo).abs() <= 1e-4 * WMAX, "{:?} rotor {} marked at min", kind, i);
                prop_assert!(!at_max || (r.speeds[i] - hi).abs() <= 1e-4 * WMAX, "{:?} rotor {} marked at max", kind, i);
            }
            prop_assert_eq!(r.rotors_at_limit, r.rotors_at_min | r.rotors_at_max);
        }
        // The exact solver's answer is the QP's optimum under these boxes (KKT).
        let mut ex = ExactSolver::with_limits(&g, WEIGHTS, 1e-9, &limits).unwrap();
        let x = ex.solve_scaled(&d);
        prop_assert!(ex.qp().kkt_residual(&x, &d) < 1e-6, "kkt {}", ex.qp().kkt_residual(&x, &d));
    }
}
