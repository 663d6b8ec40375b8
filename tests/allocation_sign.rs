//! The default allocator never reverses or enlarges a torque axis that gives
//! way, meets every attainable demand, and stays inside the rotor limits;
//! its exact solver returns the optimum of the bounded QP (the same as
//! clarabel solving the same constrained problem).
//!
//! The property, for each torque axis k (roll, pitch, yaw) that gives way
//! (delivered off the demand by more than `AXIS_TOLERANCE` of the axis' full
//! scale, the tolerance at which `AllocStatus` calls an axis met): the
//! delivered `tau_k` lies between 0 and `d_k`, to that same tolerance.
//! Thrust may give way either way. It is checked for every allocator whose
//! [`AllocatorKind::preserves_torque_signs`] is true, for any demand and any
//! per-rotor limits, a rotor out included, whenever some speeds inside the
//! limits give zero torque (always when the lower limits are 0).

use nalgebra::Vector3;
use proptest::prelude::*;
use quadstep::allocation::{
    AXIS_TOLERANCE, AllocStatus, Allocation, AllocationError, Allocator, AllocatorKind, ClarabelSolver, ExactSolver,
    QpData, Rotor, RotorGeometry, RotorLimits, RotorVector, Spin, TorqueBounds, Wrench,
};

const KF: f64 = 1.57e-5;
const KT: f64 = 7.6e-6;
const WMAX: f64 = 7000.0 * std::f64::consts::PI / 30.0;
const WEIGHTS: [f64; 4] = [10.0, 100.0, 100.0, 1.0];

fn geometry(kind: usize) -> RotorGeometry {
    match kind {
        0 => RotorGeometry::plus(0.277, KF, KT).unwrap(),
        1 => RotorGeometry::x(0.277, KF, KT).unwrap(),
        n => {
            let n = if n == 2 { 6 } else { 8 };
            let rotors = (0..n)
                .map(|i| {
                    let a = 2.0 * std::f64::consts::PI * i as f64 / n as f64;
                    Rotor {
                        position: Vector3::new(0.3 * a.cos(), 0.3 * a.sin(), 0.0),
                        spin: if i % 2 == 0 { Spin::Cw } else { Spin::Ccw },
                        k_f: KF,
                        k_tau: KT,
                    }
                })
                .collect::<Vec<_>>();
            RotorGeometry::new(&rotors).unwrap()
        }
    }
}

/// The first torque axis that gives way and is reversed or enlarged, with a description.
fn violation(a: &Allocation, axis_scale: &Wrench) -> Option<String> {
    for k in 1..4 {
        let (d, w) = (a.demanded[k], a.wrench[k]);
        // The bound is the QP's own, `min(0, d) - t` to `max(0, d) + t`; the
        // delivered wrench is recomputed from u, which rounds by ~1e-16 of it.
        let tol = AXIS_TOLERANCE * axis_scale[k] * (1.0 + 1e-9) + 1e-12;
        if (w - d).abs() <= tol {
            continue;
        }
        let (lo, hi) = (d.min(0.0), d.max(0.0));
        if w < lo - tol || w > hi + tol {
            let what = if w * d < 0.0 || (d == 0.0) { "reversed or invented" } else { "enlarged" };
            return Some(format!("axis {k}: demanded {d:.6}, delivered {w:.6} ({what})"));
        }
    }
    None
}

fn inside_limits(a: &Allocation, limits: &RotorLimits) -> bool {
    (0..limits.n).all(|i| a.speeds[i] >= limits.min[i] && a.speeds[i] <= limits.max[i])
}

fn limits_strategy(n: usize) -> impl Strategy<Value = RotorLimits> {
    (
        proptest::collection::vec((0.0..0.3f64, 0.6..1.0f64), n),
        prop_oneof![Just(None), (0..n).prop_map(Some)],
        any::<bool>(),
    )
        .prop_map(move |(per, out, zero_min)| {
            let mut l = RotorLimits::uniform(n, 0.0, WMAX);
            for (i, (lo, hi)) in per.into_iter().enumerate() {
                l = l.with_rotor(i, if zero_min { 0.0 } else { lo * WMAX }, hi * WMAX);
            }
            match out {
                Some(i) => l.with_failed(i),
                None => l,
            }
        })
}

fn demand() -> impl Strategy<Value = Wrench> {
    (0.0..60.0f64, -6.0..6.0f64, -6.0..6.0f64, -10.0..10.0f64, 0u8..8).prop_map(|(f, x, y, z, zeros)| {
        // Some demands ask for exactly zero on an axis: the bound is then an equality.
        let pick = |v: f64, bit: u8| if zeros & bit != 0 { 0.0 } else { v };
        Wrench::new(f, pick(x, 1), pick(y, 2), pick(z, 4))
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    /// No torque axis that gives way is reversed or enlarged, for every
    /// allocator that claims it, any layout, limits and rotor out.
    #[test]
    fn no_axis_reversed_or_enlarged(
        (kind, limits) in (0usize..4).prop_flat_map(|k| (Just(k), limits_strategy(geometry(k).len()))),
        d in demand(),
    ) {
        let g = geometry(kind);
        let n = g.len();
        // clarabel meets its 1e-13 tolerances with these regularisers (see
        // bounded_exact_matches_clarabel).
        let rho = if n > 4 { 1e-4 } else { 1e-6 };
        let exact = ExactSolver::from_qp(
            QpData::with_limits(&g, WEIGHTS, rho, &limits).unwrap().with_torque_bounds(TorqueBounds::ZeroToDemand),
        ).unwrap();
        let zero_min = (0..n).all(|i| limits.min[i] == 0.0);
        prop_assert!(!zero_min || exact.zero_torque_attainable(), "lower limits 0 always admit zero torque");
        if !exact.zero_torque_attainable() {
            return Ok(());
        }
        for k in AllocatorKind::ALL.into_iter().filter(|k| k.preserves_torque_signs()) {
            let mut a = Allocator::with_limits(k, &g, WEIGHTS, rho, &limits).unwrap();
            let scale = a.qp().axis_scale;
            let r = match a.allocate(&d) {
                Ok(r) => r,
                // clarabel may stop short of its 1e-13 tolerances on these
                // near-degenerate boxes; it then says so and allocates nothing.
                Err(AllocationError::Solver(_)) if k == AllocatorKind::Clarabel => continue,
                Err(e) => panic!("{}: {e}", k.name()),
            };
            prop_assert!(violation(&r, &scale).is_none(), "{}: {}", k.name(), violation(&r, &scale).unwrap());
            prop_assert!(inside_limits(&r, &limits), "{}: outside the limits", k.name());
        }
    }

    /// A demand the rotors can give (the wrench of speeds inside the limits)
    /// is met exactly, a rotor out included.
    #[test]
    fn attainable_demand_is_met(kind in 0usize..4, u in proptest::collection::vec(0.0..1.0f64, 8), out in 0usize..9) {
        let g = geometry(kind);
        let n = g.len();
        let mut limits = RotorLimits::uniform(n, 0.0, WMAX);
        if out < n {
            limits = limits.with_failed(out);
        }
        let mut speeds = RotorVector::zeros();
        for i in 0..n {
            speeds[i] = u[i] * limits.max[i];
        }
        let d = g.mixer() * speeds.component_mul(&speeds);
        // The regulariser moves an attainable optimum by about rho of full
        // scale; 1e-9 keeps that far inside the 1e-6 at which an axis is met.
        let rho = 1e-9;
        // clarabel's 1e-13 tolerances need rho >= 1e-4 with more than 4 rotors
        // (see bounded_exact_matches_clarabel): the exact solver alone there.
        for k in AllocatorKind::ALL.into_iter().filter(|k| k.preserves_torque_signs() && (n == 4 || *k == AllocatorKind::Exact)) {
            let mut a = Allocator::with_limits(k, &g, WEIGHTS, rho, &limits).unwrap();
            let r = match a.allocate(&d) {
                Ok(r) => r,
                // clarabel says when it stops short of its tolerances; nothing to check then.
                Err(AllocationError::Solver(_)) if k == AllocatorKind::Clarabel => continue,
                Err(e) => panic!("{}: {e}", k.name()),
            };
            prop_assert_eq!(r.status, AllocStatus::Exact, "{}: {:?} for attainable {:?}", k.name(), r.wrench, d);
            prop_assert!(inside_limits(&r, &limits));
        }
    }

    /// The exact solver's optimum of the bounded QP is clarabel's: the
    /// objective no worse (to clarabel's accuracy), the bounds held, the
    /// same u to 1e-6 of full scale plus the interior-point slack.
    #[test]
    fn bounded_exact_matches_clarabel(kind in 0usize..4, d in demand(), wmin_frac in 0.0..0.3f64, out in 0usize..9) {
        let g = geometry(kind);
        let n = g.len();
        let rho = if n > 4 { 1e-4 } else { 1e-6 };
        let mut limits = RotorLimits::uniform(n, 0.0, WMAX).with_rotor(0, wmin_frac * WMAX, WMAX);
        if out < n {
            limits = limits.with_failed(out);
        }
        let qp = QpData::with_limits(&g, WEIGHTS, rho, &limits).unwrap().with_torque_bounds(TorqueBounds::ZeroToDemand);
        let mut ex = ExactSolver::from_qp(qp.clone()).unwrap();
        if !ex.zero_torque_attainable() {
            return Ok(());
        }
        let mut cl = ClarabelSolver::from_qp(qp.clone()).unwrap();
        let xe = ex.solve_scaled(&d);
        // clarabel may stop short of its 1e-13 tolerances on a near-degenerate
        // box (it says so: a Solver error); there is then nothing to compare.
        // The exact solver is still held to the bounds below.
        let a = ex.allocate(&d).unwrap();
        prop_assert!(violation(&a, &qp.axis_scale).is_none(), "{}", violation(&a, &qp.axis_scale).unwrap());
        let Ok(xc) = cl.solve_scaled(&d) else { return Ok(()) };
        let (fe, fc) = (qp.objective(&xe, &d), qp.objective(&xc, &d));
        prop_assert!(fe <= fc * (1.0 + 1e-9) + 1e-12, "exact objective {fe} above clarabel's {fc}");
        let mu = qp.h.view((0, 0), (n, n)).clone_owned().symmetric_eigenvalues().min();
        let slack = (2.0 * (fc - fe).abs() / qp.c / mu).sqrt();
        let dx = (xe - xc).amax();
        prop_assert!(dx <= 1e-6 + slack, "u differs by {dx:e} (slack {slack:e})");
    }
}

/// A deterministic stream of uniform numbers in [0, 1) (splitmix64).
struct Uniform(u64);
impl Uniform {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// The figure: 10^6 random demands of the paper's vehicle (thrust
/// 2-30 N, roll and pitch within +-4 N m, yaw within +-6 N m), of which the
/// saturating ones are counted: the default allocator reverses or enlarges
/// none, and the unbounded QP (`exact-wls`) does on a large share of them
/// (so the check can tell the two apart). Every 500th saturating demand is
/// also solved by clarabel: same objective, same bounds.
#[test]
fn a_million_saturating_demands() {
    let g = geometry(0);
    let mut exact = Allocator::new(AllocatorKind::Exact, &g, WEIGHTS, 1e-9, 0.0, WMAX).unwrap();
    let mut wls = Allocator::new(AllocatorKind::ExactWls, &g, WEIGHTS, 1e-9, 0.0, WMAX).unwrap();
    let mut clarabel = Allocator::new(AllocatorKind::Clarabel, &g, WEIGHTS, 1e-9, 0.0, WMAX).unwrap();
    let scale = exact.qp().axis_scale;
    let mut rng = Uniform(2026);
    let (mut saturating, mut bad, mut wls_bad, mut compared) = (0u64, 0u64, 0u64, 0u64);
    for _ in 0..1_000_000 {
        let d = Wrench::new(
            2.0 + 28.0 * rng.next(),
            8.0 * rng.next() - 4.0,
            8.0 * rng.next() - 4.0,
            12.0 * rng.next() - 6.0,
        );
        let a = exact.allocate(&d).unwrap();
        if a.status == AllocStatus::Exact {
            continue;
        }
        saturating += 1;
        if let Some(v) = violation(&a, &scale) {
            bad += 1;
            assert!(bad < 5, "exact: {v} for {d:?}");
        }
        wls_bad += u64::from(violation(&wls.allocate(&d).unwrap(), &scale).is_some());
        if saturating % 500 == 0 {
            compared += 1;
            let c = clarabel.allocate(&d).unwrap();
            let qp = exact.qp();
            let (fe, fc) = (qp.objective(&(a.u / qp.scale[0]), &d), qp.objective(&(c.u / qp.scale[0]), &d));
            assert!(fe <= fc * (1.0 + 1e-9) + 1e-12, "exact objective {fe} above clarabel's {fc} for {d:?}");
            assert!(violation(&c, &scale).is_none(), "clarabel: {}", violation(&c, &scale).unwrap());
        }
    }
    println!(
        "{saturating} saturating demands of 10^6: exact reverses or enlarges {bad}, exact-wls {wls_bad}; \
         {compared} compared with clarabel"
    );
    assert_eq!(bad, 0);
    assert!(saturating > 100_000, "the demand set saturates ({saturating})");
    assert!(wls_bad > saturating / 10, "the unbounded QP does reverse or enlarge ({wls_bad} of {saturating})");
}
