//! Position control (section 4.1) on the paper's gains and limits: hover
//! gives the weight and a level attitude, the thrust and tilt limits hold for
//! any state, the desired body z axis is the commanded normal, and the
//! unconstrained point satisfies eqs. 20 and 22.

use nalgebra::Vector3;
use quadstep::control::{PositionParams, position_control};
use quadstep::params::Scenario;
use quadstep::quat;

fn params() -> (PositionParams, f64, f64) {
    let sc = Scenario::paper();
    (*sc.position(), sc.vehicle().mass, sc.vehicle().gravity)
}

#[test]
fn hover_gives_weight_and_level_attitude() {
    let (p, m, g) = params();
    let r = Vector3::new(1.0, 2.0, 3.0);
    let c = position_control(&p, m, g, &r, &Vector3::zeros(), &r);
    assert!((c.f - m * g).abs() < 1e-12);
    assert!((c.n - Vector3::z()).norm() < 1e-15);
    assert!((c.q_d - quat::identity()).norm() < 1e-15);
    assert!(!c.thrust_limited && !c.tilt_limited);
}

#[test]
fn limits_hold_and_body_z_follows_n() {
    let (mut p, m, g) = params();
    let mut state: u64 = 99;
    let mut next = || {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    for _ in 0..20_000 {
        let r = Vector3::new(next(), next(), next()) * 50.0;
        let v = Vector3::new(next(), next(), next()) * 20.0;
        p.psi = next() * 4.0;
        let c = position_control(&p, m, g, &r, &v, &Vector3::zeros());
        assert!(c.f >= p.f_min && c.f <= p.f_max, "f = {}", c.f);
        assert!((c.n.norm() - 1.0).abs() < 1e-12);
        assert!(c.n.z >= p.phi_max.cos() - 1e-12, "tilt {}", c.n.z.acos().to_degrees());
        // Body z of D_d in reference components is D_d^T k = n.
        let z_d = quat::dcm(&c.q_d).transpose() * Vector3::z();
        assert!((z_d - c.n).norm() < 1e-12, "{z_d} vs {}", c.n);
        assert!((c.q_d.norm() - 1.0).abs() < 1e-12);
        // Heading: body x of D_d projected on the horizontal plane points along psi.
        let x_d = quat::dcm(&c.q_d).transpose() * Vector3::x();
        let heading = x_d.y.atan2(x_d.x);
        let dpsi =
            (heading - p.psi + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI;
        // D_3(psi) D_a(phi): the yaw of the tilted frame differs from psi by at most O(phi^2).
        assert!(dpsi.abs() < 0.1, "heading {heading} vs psi {}", p.psi);
    }
}

#[test]
fn unconstrained_point_satisfies_eqs_20_and_22() {
    let (p, m, g) = params();
    let r = Vector3::new(0.1, -0.05, 0.0);
    let v = Vector3::new(0.0, 0.1, 0.05);
    let c = position_control(&p, m, g, &r, &v, &Vector3::zeros());
    assert!(!c.thrust_limited && !c.tilt_limited);
    let gamma_z = m / c.n.z * (g - p.k1 * r.z - p.k2 * v.z);
    assert!((gamma_z - c.f).abs() < 1e-12);
    let gamma_x = m / c.f * (-p.k3 * r.x - p.k4 * v.x);
    assert!((gamma_x - c.n.x).abs() < 1e-14);
}
