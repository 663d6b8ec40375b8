//! The code `proofs` emitted into src/control/laws/generated/ against independent
//! evaluations at random states: forward-mode AD (num-dual) for the
//! Jacobians and time derivatives, and the matrix-form reference
//! (src/control/reference.rs) for alpha1 and tau_b.
//!
//! Tolerance 1e-11 absolute: every quantity is O(1..100) (k5 <= 50, |w| <= 5,
//! J ~ 0.02), computed along different operation orders with a few hundred
//! roundings, so agreement is ~1e-13; AD is exact to rounding (no step size).

use num_dual::{Dual64, DualNum};
use proptest::prelude::*;
use quadstep::control::generated::{corrected_law, lag_aware_law, paper_law};
use quadstep::control::reference;

/// Paper alpha1 = k5 P(q_b)^T Q(conj q_d)^T z1, written directly from the
/// equations, generic over the number type (for AD).
fn paper_alpha1_generic<T: DualNum<Primitive = f64> + Copy>(qb: [T; 4], qd: [f64; 4], k5: f64) -> [T; 3] {
    let c = |x: f64| T::from(x);
    let p = [-qd[0], -qd[1], -qd[2], qd[3]]; // conj q_d
    // e = Q(p) q_b (eq. 3), rows of Q(p).
    let qm =
        [[p[3], p[2], -p[1], p[0]], [-p[2], p[3], p[0], p[1]], [p[1], -p[0], p[3], p[2]], [-p[0], -p[1], -p[2], p[3]]];
    let mut e = [c(0.0); 4];
    for i in 0..4 {
        for k in 0..4 {
            e[i] += qb[k] * qm[i][k];
        }
    }
    let z1 = [e[0], e[1], e[2], c(1.0) - e[3]];
    // y = Q^T z1
    let mut y = [c(0.0); 4];
    for i in 0..4 {
        for k in 0..4 {
            y[i] += z1[k] * qm[k][i];
        }
    }
    // P(q_b) rows (eq. 28); alpha1 = k5 P^T y.
    let (q1, q2, q3, q4) = (qb[0], qb[1], qb[2], qb[3]);
    let pm = [[-q4, q3, -q2], [-q3, -q4, q1], [q2, -q1, -q4], [-q1, -q2, -q3]];
    let mut a = [c(0.0); 3];
    for j in 0..3 {
        for i in 0..4 {
            a[j] += pm[i][j] * y[i];
        }
        a[j] *= k5;
    }
    a
}

/// Corrected alpha1 = -k5 S(q_b)^T q_d, generic.
fn corrected_alpha1_generic<T: DualNum<Primitive = f64> + Copy>(qb: [T; 4], qd: [f64; 4], k5: f64) -> [T; 3] {
    let (q1, q2, q3, q4) = (qb[0], qb[1], qb[2], qb[3]);
    let s = [[-q4, q3, -q2], [-q3, -q4, q1], [q2, -q1, -q4], [q1, q2, q3]];
    let mut a = [T::from(0.0); 3];
    for j in 0..3 {
        for i in 0..4 {
            a[j] += s[i][j] * qd[i];
        }
        a[j] *= -k5;
    }
    a
}

/// The corrected tau_b = w x Jw - (1/2 + k5 k6) eps - k6 w - k5 J eps_dot,
/// eps = S(q_b)^T q_d, eps_dot = S(q_b_dot)^T q_d, q_b_dot = -1/2 S(q_b) w,
/// generic in q_b and w (for AD along a trajectory).
fn corrected_tau_generic<T: DualNum<Primitive = f64> + Copy>(
    qb: [T; 4],
    qd: [f64; 4],
    w: [T; 3],
    j: &[f64; 6],
    k5: f64,
    k6: f64,
) -> [T; 3] {
    let s_of = |q: [T; 4]| {
        let (q1, q2, q3, q4) = (q[0], q[1], q[2], q[3]);
        [[-q4, q3, -q2], [-q3, -q4, q1], [q2, -q1, -q4], [q1, q2, q3]]
    };
    let st_qd = |s: [[T; 3]; 4]| -> [T; 3] {
        std::array::from_fn(|c| (0..4).fold(T::from(0.0), |acc, r| acc + s[r][c] * qd[r]))
    };
    let s = s_of(qb);
    let eps = st_qd(s);
    let qbd: [T; 4] = std::array::from_fn(|r| (0..3).fold(T::from(0.0), |acc, c| acc + s[r][c] * w[c]) * (-0.5));
    let eps_dot = st_qd(s_of(qbd));
    let jm = [[j[0], j[3], j[4]], [j[3], j[1], j[5]], [j[4], j[5], j[2]]];
    let mul =
        |v: [T; 3]| -> [T; 3] { std::array::from_fn(|r| (0..3).fold(T::from(0.0), |acc, c| acc + v[c] * jm[r][c])) };
    let jw = mul(w);
    let jed = mul(eps_dot);
    let cross = [w[1] * jw[2] - w[2] * jw[1], w[2] * jw[0] - w[0] * jw[2], w[0] * jw[1] - w[1] * jw[0]];
    std::array::from_fn(|i| cross[i] - eps[i] * (0.5 + k5 * k6) - w[i] * k6 - jed[i] * k5)
}

fn unit(v: [f64; 4]) -> [f64; 4] {
    let n = v.iter().map(|x| x * x).sum::<f64>().sqrt();
    v.map(|x| x / n)
}

fn quat() -> impl Strategy<Value = [f64; 4]> {
    prop::array::uniform4(-1.0..1.0f64)
        .prop_filter("nonzero", |v| v.iter().map(|x| x * x).sum::<f64>() > 1e-2)
        .prop_map(unit)
}

fn inertia() -> impl Strategy<Value = [f64; 6]> {
    (0.015..0.04f64, 0.015..0.04f64, 0.03..0.05f64, -1e-3..1e-3f64, -1e-3..1e-3f64, -1e-3..1e-3f64)
        .prop_map(|(a, b, c, d, e, f)| [a, b, c, d, e, f])
}

fn close(a: &[f64], b: &[f64], tol: f64) -> bool {
    a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol)
}

fn qb_dot(qb: &[f64; 4], w: &[f64; 3]) -> [f64; 4] {
    let q = nalgebra::Vector4::from(*qb);
    let r = quadstep::quat::kinematics(&q, &nalgebra::Vector3::from(*w));
    [r[0], r[1], r[2], r[3]]
}

proptest! {
    #[test]
    fn jacobians_match_forward_mode_ad(qb in quat(), qd in quat(), k5 in 1.0..50.0f64) {
        let jp = paper_law::alpha1_jacobian(&qb, &qd, k5);
        let jc = corrected_law::alpha1_jacobian(&qd, k5);
        for k in 0..4 {
            let mut x = qb.map(Dual64::from_re);
            x[k] = x[k].derivative();
            let ap = paper_alpha1_generic(x, qd, k5);
            let ac = corrected_alpha1_generic(x, qd, k5);
            for i in 0..3 {
                prop_assert!((jp[i][k] - ap[i].eps).abs() < 1e-11, "paper d{}_{}: {} vs AD {}", i + 1, k + 1, jp[i][k], ap[i].eps);
                prop_assert!((jc[i][k] - ac[i].eps).abs() < 1e-11, "corrected d{}_{}", i + 1, k + 1);
                prop_assert!((paper_law::alpha1(&qb, &qd, k5)[i] - ap[i].re).abs() < 1e-11);
            }
        }
    }

    #[test]
    fn alpha1_and_tau_match_the_matrix_reference(qb in quat(), qd in quat(), w in prop::array::uniform3(-5.0..5.0f64), j in inertia(), k5 in 1.0..50.0f64, k6 in 0.3..20.0f64) {
        prop_assert!(close(&paper_law::alpha1(&qb, &qd, k5), &reference::paper_alpha1(&qb, &qd, k5), 1e-11));
        prop_assert!(close(&corrected_law::alpha1(&qb, &qd, k5), &reference::corrected_alpha1(&qb, &qd, k5), 1e-11));
        prop_assert!(close(&paper_law::tau_b(&qb, &qd, &w, &j, k5, k6), &reference::paper_tau_b(&qb, &qd, &w, &j, k5, k6), 1e-10));
        prop_assert!(close(&corrected_law::tau_b(&qb, &qd, &w, &j, k5, k6), &reference::corrected_tau_b(&qb, &qd, &w, &j, k5, k6), 1e-10));
    }

    /// The lag-aware law's tau_b_dot (step L2) is the time derivative of the
    /// corrected tau_b along (q_b_dot, w_dot): forward-mode AD of tau_b in
    /// the direction of the trajectory, independent of the derivation.
    #[test]
    fn lag_aware_tau_b_dot_is_the_rate_of_tau_b(qb in quat(), qd in quat(), w in prop::array::uniform3(-5.0..5.0f64), wd in prop::array::uniform3(-50.0..50.0f64), j in inertia(), k5 in 1.0..50.0f64, k6 in 0.3..20.0f64) {
        let qbd = qb_dot(&qb, &w);
        let x: [Dual64; 4] = std::array::from_fn(|k| Dual64::new(qb[k], qbd[k]));
        let v: [Dual64; 3] = std::array::from_fn(|k| Dual64::new(w[k], wd[k]));
        let t = corrected_tau_generic(x, qd, v, &j, k5, k6);
        let tau = corrected_law::tau_b(&qb, &qd, &w, &j, k5, k6);
        prop_assert!(close(&t.map(|d| d.re), &tau, 1e-10), "the generic tau_b is the generated one");
        let ad = t.map(|d| d.eps);
        let got = lag_aware_law::tau_b_dot(&qb, &qd, &w, &wd, &j, k5, k6);
        // |tau_b_dot| reaches ~1e4 (k5 J eps_ddot with |w_dot| = 50): relative 1e-12.
        let scale = 1.0 + ad.iter().map(|x| x.abs()).fold(0.0, f64::max);
        prop_assert!(close(&got, &ad, 1e-12 * scale), "{got:?} vs AD {ad:?}");
    }

    /// The corrected tau_b uses alpha1_dot = (d alpha1 / d q_b) q_b_dot: check
    /// that term by AD along q_b_dot (directional derivative), independently
    /// of the generated Jacobian.
    #[test]
    fn corrected_tau_uses_the_exact_alpha1_rate(qb in quat(), qd in quat(), w in prop::array::uniform3(-5.0..5.0f64), j in inertia(), k5 in 1.0..50.0f64, k6 in 0.3..20.0f64) {
        let qbd = qb_dot(&qb, &w);
        let x: [Dual64; 4] = std::array::from_fn(|k| Dual64::new(qb[k], qbd[k]));
        let a = corrected_alpha1_generic(x, qd, k5);
        let alpha1_dot = [a[0].eps, a[1].eps, a[2].eps];
        let eps = [-a[0].re / k5, -a[1].re / k5, -a[2].re / k5];
        let jm = quadstep::control::lyapunov::inertia_matrix(&j);
        let wv = nalgebra::Vector3::from(w);
        let expect = wv.cross(&(jm * wv)) - nalgebra::Vector3::from(eps) * (0.5 + k5 * k6) - wv * k6
            + jm * nalgebra::Vector3::from(alpha1_dot);
        let got = corrected_law::tau_b(&qb, &qd, &w, &j, k5, k6);
        prop_assert!(close(&got, expect.as_slice(), 1e-10), "{got:?} vs {expect:?}");
    }
}
