//! Invariants of the paper's quaternion algebra (eqs. 1-5, 7, 10, 28) and
//! of closed-loop integration, as properties over random unit quaternions.
//! Tolerances: every identity is exact in real arithmetic; 1e-12 allows a
//! few dozen roundings of O(1) quantities.

use nalgebra::Matrix3;
use proptest::prelude::*;
use quadstep::quat;

// Strategies from the property-testing kit (quadstep::testing, feature `proptest`).
use quadstep::testing::strategy::{unit_quat, vector as vec3};

proptest! {
    #[test]
    fn product_and_conjugate_keep_unit_norm(q in unit_quat(), p in unit_quat()) {
        prop_assert!((quat::product(&q, &p).norm() - 1.0).abs() < 1e-12);
        prop_assert!((quat::conjugate(&q).norm() - 1.0).abs() < 1e-15);
    }

    #[test]
    fn q_times_its_conjugate_is_identity(q in unit_quat()) {
        prop_assert!((quat::product(&q, &quat::conjugate(&q)) - quat::identity()).norm() < 1e-12);
        prop_assert!((quat::product(&quat::conjugate(&q), &q) - quat::identity()).norm() < 1e-12);
    }

    #[test]
    fn q_matrix_is_orthogonal(p in unit_quat()) {
        let m = quat::q_matrix(&p);
        prop_assert!((m.transpose() * m - nalgebra::Matrix4::identity()).norm() < 1e-12);
    }

    #[test]
    fn s_matrix_properties(q in unit_quat()) {
        let s = quat::s_matrix(&q);
        prop_assert!((s.transpose() * s - Matrix3::identity()).norm() < 1e-12);
        prop_assert!((s.transpose() * q).norm() < 1e-12);
        let p = quat::p_matrix(&q);
        prop_assert!((p.transpose() * p - Matrix3::identity()).norm() < 1e-12);
    }

    #[test]
    fn dcm_is_a_rotation(q in unit_quat()) {
        let d = quat::dcm(&q);
        prop_assert!((d.transpose() * d - Matrix3::identity()).norm() < 1e-12);
        prop_assert!((d.determinant() - 1.0).abs() < 1e-12);
        prop_assert!((quat::dcm(&-q) - d).norm() < 1e-15);
    }

    #[test]
    fn composition_order(q in unit_quat(), p in unit_quat()) {
        // D(q (x) p) = D(p) D(q): q's rotation first, then p's (eq. 3).
        let lhs = quat::dcm(&quat::product(&q, &p));
        prop_assert!((lhs - quat::dcm(&p) * quat::dcm(&q)).norm() < 1e-12);
    }

    #[test]
    fn dcm_round_trip(q in unit_quat()) {
        let back = quat::from_dcm(&quat::dcm(&q));
        // Same rotation, sign fixed by q4 >= 0: compare up to the double cover.
        prop_assert!((back - q).norm().min((back + q).norm()) < 1e-10);
        prop_assert!(back[3] >= 0.0);
    }

    #[test]
    fn dcm_round_trip_near_180_degrees(axis in vec3(1.0), eps in -1e-6..1e-6f64) {
        prop_assume!(axis.norm() > 1e-2);
        let q = quat::from_axis_angle(&axis, std::f64::consts::PI + eps);
        let back = quat::from_dcm(&quat::dcm(&q));
        prop_assert!((quat::dcm(&back) - quat::dcm(&q)).norm() < 1e-12);
    }

    #[test]
    fn euler_round_trip(yaw in -3.1..3.1f64, pitch in -1.55..1.55f64, roll in -3.1..3.1f64) {
        let q = quat::from_euler_zyx(yaw, pitch, roll);
        let (y, p, r) = quat::to_euler_zyx(&q);
        prop_assert!((y - yaw).abs() < 1e-9 && (p - pitch).abs() < 1e-9 && (r - roll).abs() < 1e-9);
        // And through the DCM.
        let q2 = quat::from_dcm(&quat::dcm(&q));
        prop_assert!((quat::dcm(&q2) - quat::dcm(&q)).norm() < 1e-12);
    }

    #[test]
    fn kinematics_match_dcm_rate(q in unit_quat(), w in vec3(5.0)) {
        // q_dot = -1/2 S(q) w  <=>  D_dot = -[w x] D, by central differences:
        // h = 1e-6 gives truncation O(h^2 |w|^3) ~ 1e-10 and rounding ~ 1e-10.
        let h = 1e-6;
        let qd = quat::kinematics(&q, &w);
        let d_dot = (quat::dcm(&(q + qd * h)) - quat::dcm(&(q - qd * h))) / (2.0 * h);
        let expect = -quat::skew(&w) * quat::dcm(&q);
        prop_assert!((d_dot - expect).norm() < 1e-7, "{}", (d_dot - expect).norm());
    }

    #[test]
    fn phi_is_the_error_angle(q in unit_quat(), p in unit_quat()) {
        let (dq, dp) = (quat::dcm(&q), quat::dcm(&p));
        let phi = quat::phi(&dp, &dq);
        prop_assert!((0.0..=std::f64::consts::PI).contains(&phi));
        prop_assert!(quat::phi(&dq, &dq).abs() < 1e-7);
        // Rotation angle of D_d^T D from its axis-angle form.
        let r = dp.transpose() * dq;
        let angle = quat::to_axis_angle(&quat::from_dcm(&r)).1;
        let angle = if angle > std::f64::consts::PI { 2.0 * std::f64::consts::PI - angle } else { angle };
        prop_assert!((phi - angle).abs() < 1e-7, "{phi} vs {angle}");
        prop_assert!((quat::phi_quat(&q, &p) - phi).abs() < 1e-7);
        // Double cover: q_d and -q_d describe the same D_d.
        prop_assert!((quat::phi_quat(&q, &-p) - phi).abs() < 1e-12);
    }

    #[test]
    fn nalgebra_mapping(q in unit_quat(), p in unit_quat(), v in vec3(3.0)) {
        let (nq, np) = (quat::to_nalgebra(&q), quat::to_nalgebra(&p));
        let prod = quat::from_nalgebra(&(nq * np));
        let ours = quat::product(&q, &p);
        prop_assert!((prod - ours).norm().min((prod + ours).norm()) < 1e-12);
        // nalgebra rotates body -> reference: D^T v.
        prop_assert!((nq * v - quat::dcm(&q).transpose() * v).norm() < 1e-12);
        prop_assert!((quat::from_nalgebra(&nq) - q).norm().min((quat::from_nalgebra(&nq) + q).norm()) < 1e-12);
    }
}

/// Along closed-loop integration of the full plant with either law, q_b stays
/// unit to rounding (the integrator renormalises each step; without that, RK4
/// drift at 1 ms would be O(1e-13) per step).
#[test]
fn unit_norm_holds_along_closed_loop_integration() {
    use quadstep::control::LawKind;
    use quadstep::params::{Override, Scenario};
    for law in [LawKind::Paper, LawKind::Corrected] {
        let sc = Scenario::paper().with(&[Override::Law(law)]).unwrap();
        let mut sim = sc.run_builder(2.0).unwrap().seed(3).steps(5000).build().unwrap();
        let mut worst: f64 = 0.0;
        sim.run(|s| worst = worst.max((s.q.norm() - 1.0).abs())).unwrap();
        assert!(worst < 1e-14, "{law:?}: |q| drift {worst}");
    }
}
