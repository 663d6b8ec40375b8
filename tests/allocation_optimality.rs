//! The exact allocator returns the optimum of the box QP: it agrees with
//! clarabel (interior point, tolerances 1e-13) to 1e-6 relative on the
//! wrench error and on u, and its KKT residual is below 1e-9, for demands
//! inside and far outside the attainable set, random weights, and layouts of
//! 4, 6 and 8 rotors.

use nalgebra::Vector3;
use proptest::prelude::*;
use quadstep::allocation::{ClarabelSolver, ExactSolver, QpData, Rotor, RotorGeometry, Spin, Wrench};

const KF: f64 = 1.57e-5;
const KT: f64 = 7.6e-6;
const WMAX: f64 = 7000.0 * std::f64::consts::PI / 30.0;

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

fn demand(scale: f64) -> impl Strategy<Value = Wrench> {
    (0.0..30.0f64, -1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64)
        .prop_map(move |(f, x, y, z)| Wrench::new(f * scale, x * scale, y * scale, z * 0.3 * scale))
}

fn weights() -> impl Strategy<Value = [f64; 4]> {
    (0.1..1000.0f64, 0.1..1000.0f64, 0.1..1000.0f64, 0.1..1000.0f64).prop_map(|(a, b, c, d)| [a, b, c, d])
}

fn weighted_error(qp: &QpData, u: &quadstep::allocation::RotorVector, d: &Wrench) -> f64 {
    let e = qp.mixer * u - d;
    (0..4).map(|k| qp.weights[k] * e[k] * e[k]).sum::<f64>().sqrt()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    #[test]
    fn exact_matches_clarabel(kind in 0usize..4, d in prop_oneof![demand(1.0), demand(10.0)], w in weights(), wmin_frac in 0.0..0.3f64) {
        let g = geometry(kind);
        // With more than 4 rotors the wrench fixes only 4 directions of u; the
        // others are set by the regulariser alone, and an interior-point
        // solution is accurate there to about tol / rho. rho = 1e-4 keeps
        // clarabel's 1e-13 tolerances at ~1e-9 of full scale on u.
        let rho = if g.len() > 4 { 1e-4 } else { 1e-6 };
        let mut ex = ExactSolver::new(&g, w, rho, wmin_frac * WMAX, WMAX).unwrap();
        let mut cl = ClarabelSolver::new(&g, w, rho, wmin_frac * WMAX, WMAX).unwrap();
        let xe = ex.solve_scaled(&d);
        let xc = cl.solve_scaled(&d).unwrap();
        let qp = ex.qp().clone();
        // KKT residual of the exact solution (scaled units, H has unit mean diagonal).
        prop_assert!(qp.kkt_residual(&xe, &d) < 1e-9, "kkt {}", qp.kkt_residual(&xe, &d));
        // The exact objective is never worse than the reference's.
        let (fe, fc) = (qp.objective(&xe, &d), qp.objective(&xc, &d));
        prop_assert!(fe <= fc * (1.0 + 1e-12) + 1e-18, "exact objective {fe} above clarabel's {fc}");
        // Same optimum, u relative to full scale. An interior-point solution
        // sits ~mu / z away from a bound whose multiplier z is small, so
        // clarabel's own u can be off by more than 1e-6 there; strong
        // convexity (H >= mu_min I) bounds that distance by
        // sqrt(2 (f_c - f_e) c / mu_min), which the check allows on top of 1e-6.
        let n = g.len();
        let mu = qp.h.view((0, 0), (n, n)).clone_owned().symmetric_eigenvalues().min();
        let slack = (2.0 * (fc - fe).max(0.0) / qp.c / mu).sqrt();
        let dx = (xe - xc).amax();
        prop_assert!(dx < 1e-6 + slack, "u differs by {dx} of full scale (reference suboptimality allows {slack})");
        let ue = xe.component_mul(&qp.scale);
        let uc = xc.component_mul(&qp.scale);
        let (ee, ec) = (weighted_error(&qp, &ue, &d), weighted_error(&qp, &uc, &d));
        // Relative to the error itself; an error below 1e-3 of the weighted
        // full scale (i.e. a demand met to within the regulariser's bias) is
        // compared at 1e-9 of full scale, above clarabel's ~1e-12 precision there.
        let full = (0..4).map(|k| w[k] * qp.axis_scale[k].powi(2)).sum::<f64>().sqrt();
        let scale = ee.max(1e-3 * full);
        // One-sided: the exact error may be the lower one. With weights as
        // unequal as 0.1 against 236 (the case in
        // allocation_optimality.proptest-regressions) clarabel stops ~3e-9 of
        // full scale short of the optimum, its wrench error 5e-4 relative
        // above the exact one, while its objective is higher (checked above),
        // so the difference is the reference's, not the exact solver's.
        prop_assert!(ee - ec <= 1e-6 * scale, "wrench error {ee} vs {ec}");
    }

    /// The lag-aware law's wrench-rate allocation: the same problem in a box
    /// given per call (any signs: a rotor's speed rate may be negative), the
    /// exact solver's `solve_scaled_within` against clarabel built on a copy
    /// of the problem with that box.
    #[test]
    fn exact_in_a_moving_box_matches_clarabel(kind in 0usize..4, d in prop_oneof![demand(10.0), demand(100.0)], w in weights(), ends in prop::collection::vec((-1.0..1.0f64, -1.0..1.0f64), 8)) {
        let g = geometry(kind);
        let rho = if g.len() > 4 { 1e-4 } else { 1e-6 };
        let mut ex = ExactSolver::new(&g, w, rho, 0.0, WMAX).unwrap();
        let mut qp = ex.qp().clone();
        for (i, &(a, b)) in ends.iter().enumerate().take(g.len()) {
            qp.lower[i] = a.min(b);
            qp.upper[i] = a.max(b);
        }
        let xe = ex.solve_scaled_within(&d, &qp.lower, &qp.upper);
        let xc = ClarabelSolver::from_qp(qp.clone()).unwrap().solve_scaled(&d).unwrap();
        for i in 0..g.len() {
            prop_assert!(xe[i] >= qp.lower[i] && xe[i] <= qp.upper[i], "x{i} = {} outside [{}, {}]", xe[i], qp.lower[i], qp.upper[i]);
        }
        prop_assert!(qp.kkt_residual(&xe, &d) < 1e-9, "kkt {}", qp.kkt_residual(&xe, &d));
        let (fe, fc) = (qp.objective(&xe, &d), qp.objective(&xc, &d));
        prop_assert!(fe <= fc * (1.0 + 1e-12) + 1e-18, "exact objective {fe} above clarabel's {fc}");
    }

    #[test]
    fn speeds_always_inside_limits(kind in 0usize..4, d in demand(20.0), w in weights()) {
        let g = geometry(kind);
        let mut ex = ExactSolver::new(&g, w, 1e-9, 0.0, WMAX).unwrap();
        let a = ex.allocate(&d).unwrap();
        for i in 0..g.len() {
            prop_assert!(a.speeds[i] >= 0.0 && a.speeds[i] <= WMAX);
        }
    }
}

/// On the standard demand set of reports/allocation.md, where the reference
/// is well conditioned, the two agree to 1e-6 of full scale without slack.
#[test]
fn exact_matches_clarabel_on_the_standard_demands() {
    let g = geometry(0);
    let w = [10.0, 100.0, 100.0, 1.0];
    let mut ex = ExactSolver::new(&g, w, 1e-9, 0.0, WMAX).unwrap();
    let mut cl = ClarabelSolver::new(&g, w, 1e-9, 0.0, WMAX).unwrap();
    for d in quadstep::allocation::standard_demands() {
        let (xe, xc) = (ex.solve_scaled(&d), cl.solve_scaled(&d).unwrap());
        assert!((xe - xc).amax() < 1e-6, "demand {d:?}: {}", (xe - xc).amax());
        assert!(ex.qp().kkt_residual(&xe, &d) < 1e-9);
    }
}

/// Inside the attainable set the demand is met exactly and the allocation
/// inverts the wrench map.
#[test]
fn attainable_demands_are_met_exactly() {
    let g = geometry(0);
    let mut ex = ExactSolver::new(&g, [10.0, 100.0, 100.0, 1.0], 1e-9, 0.0, WMAX).unwrap();
    let d = Wrench::new(11.772, 0.05, -0.03, 0.01);
    let a = ex.allocate(&d).unwrap();
    assert_eq!(a.status, quadstep::allocation::AllocStatus::Exact);
    // rho = 1e-9 moves the optimum by ~1e-9 of full scale: 1e-6 relative is ample.
    assert!((g.wrench_of_speeds(&a.speeds) - d).amax() < 1e-6 * d.amax());
    assert_eq!(ex.fallbacks(), 0);
}

/// Bad demands are refused with an error naming the axis.
#[test]
fn bad_demands_are_refused() {
    let g = geometry(0);
    let mut ex = ExactSolver::new(&g, [1.0; 4], 1e-9, 0.0, WMAX).unwrap();
    let e = ex.allocate(&Wrench::new(f64::NAN, 0.0, 0.0, 0.0)).unwrap_err();
    assert!(e.to_string().contains("thrust"), "{e}");
    let e = ex.allocate(&Wrench::new(-1.0, 0.0, 0.0, 0.0)).unwrap_err();
    assert!(e.to_string().contains(">= 0"), "{e}");
    let e = ex.allocate(&Wrench::new(1.0, 0.0, f64::INFINITY, 0.0)).unwrap_err();
    assert!(e.to_string().contains("tau_y"), "{e}");
    assert!(
        ExactSolver::new(&g, [1.0, 0.0, 1.0, 1.0], 1e-9, 0.0, WMAX).unwrap_err().to_string().contains("weight_roll")
    );
    assert!(ExactSolver::new(&g, [1.0, 1.0, f64::NAN, 1.0], 1e-9, 0.0, WMAX).is_err());
    assert!(ExactSolver::new(&g, [1.0; 4], 1e-9, 100.0, 50.0).is_err());
    // Six rotors without a regulariser: no unique optimum, refused.
    let e = ExactSolver::new(&geometry(2), [1.0; 4], 0.0, 0.0, WMAX).unwrap_err().to_string();
    assert!(e.contains("unique") && e.contains("6 rotors"), "{e}");
    // Four rotors need none.
    assert!(ExactSolver::new(&g, [1.0; 4], 0.0, 0.0, WMAX).is_ok());
}
