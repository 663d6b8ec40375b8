//! The lag-aware law's certified levels (src/study/roa/v3/): sampled
//! states inside c*_lag get the rate they ask for from the real allocator
//! and the generated law (floats, not the intervals), and inside its c*_sat
//! V4 falls with the rate the real allocator delivers; the checkers accept
//! the shipped certificates and refuse edited ones, and a coarse search
//! never certifies more than a fine one.

use nalgebra::{Matrix4, Vector3, Vector4};
use proptest::prelude::*;
use quadstep::allocation::rate::RateAllocation;
use quadstep::allocation::{Allocator, RotorVector, Wrench};
use quadstep::control::generated::corrected_law;
use quadstep::control::{AttitudeCommand, AttitudeController, AttitudeDesign, AttitudeInput, LawKind};
use quadstep::params::Scenario;
use quadstep::study::roa::SearchSettings;
use quadstep::study::roa::v3::{
    LagCertificate, LagProblem, LagSatCertificate, LagSatProblem, certify_lag, certify_lag_sat, check_lag,
    check_lag_sat,
};

fn problem() -> LagProblem {
    LagProblem::of(&Scenario::paper(), None).unwrap()
}

fn shipped() -> LagCertificate {
    let path = format!("{}/reports/roa/certificate-lag.json", env!("CARGO_MANIFEST_DIR"));
    serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap()
}

fn shipped_sat() -> LagSatCertificate {
    let path = format!("{}/reports/roa/certificate-lag-sat.json", env!("CARGO_MANIFEST_DIR"));
    serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap()
}

fn sat_problem() -> LagSatProblem {
    LagSatProblem::of(&Scenario::paper(), None, quadstep::study::roa::v3::DEFAULT_BETA).unwrap()
}

/// V3 at `(e, w, z3)` from the law's definitions.
fn v3(x: &[f64; 9]) -> f64 {
    let sc = Scenario::paper();
    let (k5, gamma, j) = (sc.attitude().k5, sc.attitude().gamma, sc.vehicle().inertia);
    let e = Vector3::new(x[0], x[1], x[2]);
    let z = Vector3::new(x[3], x[4], x[5]) + e * k5;
    let s = Vector3::new(x[6], x[7], x[8]);
    1.0 - (1.0 - e.norm_squared()).max(0.0).sqrt() + 0.5 * z.dot(&(j * z)) + 0.5 * gamma * s.norm_squared()
}

/// The state at `level` along direction `d` in `(e, w, z3)` (bisection on the scale).
fn at_level(d: [f64; 9], level: f64) -> [f64; 9] {
    let inside = |s: f64| {
        let x = d.map(|v| v * s);
        x[0] * x[0] + x[1] * x[1] + x[2] * x[2] < 1.0 && v3(&x) < level
    };
    let (mut lo, mut hi) = (0.0, 1.0);
    while inside(hi) && hi < 1e6 {
        hi *= 2.0;
    }
    for _ in 0..60 {
        let m = 0.5 * (lo + hi);
        if inside(m) { lo = m } else { hi = m }
    }
    d.map(|v| v * lo)
}

/// The squared rotor speeds that give the corrected law's torque plus `z3`,
/// with the rotors' thrust `d` (N) above hover.
fn squared_speeds_at(x: &[f64; 9], d: f64) -> Vector4<f64> {
    let sc = Scenario::paper();
    let v = sc.vehicle();
    let jm = v.inertia;
    let j = [jm[(0, 0)], jm[(1, 1)], jm[(2, 2)], jm[(0, 1)], jm[(0, 2)], jm[(1, 2)]];
    let e4 = (1.0 - (x[0] * x[0] + x[1] * x[1] + x[2] * x[2])).max(0.0).sqrt();
    let (k5, k6) = (sc.attitude().k5, sc.attitude().k6);
    let t = corrected_law::tau_b(&[x[0], x[1], x[2], e4], &[0.0, 0.0, 0.0, 1.0], &[x[3], x[4], x[5]], &j, k5, k6);
    let m: Matrix4<f64> = v.geometry.mixer_f64().fixed_view::<4, 4>(0, 0).into_owned();
    m.try_inverse().unwrap() * Vector4::new(v.mass * v.gravity + d, t[0] + x[6], t[1] + x[7], t[2] + x[8])
}

fn direction() -> impl Strategy<Value = [f64; 9]> {
    // e scaled by 1/k5 and z3 by sqrt(J / gamma) ~ 0.15, so every part matters at every level.
    proptest::array::uniform9(-1.0f64..1.0)
        .prop_map(|d| [d[0] / 12.0, d[1] / 12.0, d[2] / 12.0, d[3], d[4], d[5], d[6] * 0.15, d[7] * 0.15, d[8] * 0.15])
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    /// Inside c*_lag the law's torque rate is delivered: the exact allocator's
    /// rate allocation in the moving box meets it (the continuous law, tau_m
    /// itself as the time constant, thrust rate zero at hover).
    #[test]
    fn no_state_inside_c_lag_commands_a_target_outside_the_limits(d in direction(), f in 0.0f64..0.999) {
        let level = shipped().level;
        let x = at_level(d, f * level);
        // A state whose speeds lie outside the limits is not a state of the plant.
        let Some(r) = delivered(&x, 0.0) else { return Ok(()) };
        let miss = (r.rate - r.demanded).norm() / (1.0 + r.demanded.norm());
        prop_assert!(miss < 1e-6, "state {:?} at V3 = {} < {}: rate {:?} for {:?}", x, v3(&x), level, r.rate, r.demanded);
        // The box on the rate is not active: the solver's solution is its unconstrained one.
        prop_assert!(!r.saturated, "state {:?} at V3 = {} < {}: the rate allocation saturates", x, v3(&x), level);
    }
}

/// The rate the exact allocator delivers for the lag-aware law's command at
/// `(e, w, z3)` with the rotors' thrust `d` (N) above hover: the continuous
/// law (tau_m itself as the time constant), the thrust channel commanded at
/// `-d / tau_m`; `None` where the rotor speeds lie outside the limits.
fn delivered(x: &[f64; 9], d: f64) -> Option<RateAllocation> {
    let sc = Scenario::paper();
    let v = sc.vehicle();
    let u = squared_speeds_at(x, d);
    if !u.iter().all(|&ui| ui >= v.speed_min * v.speed_min && ui <= v.speed_max * v.speed_max) {
        return None;
    }
    let mut om = RotorVector::zeros();
    for i in 0..4 {
        om[i] = u[i].sqrt();
    }
    let mut law = LawKind::LagAware.controller(&sc.attitude().gains(), v);
    let e4 = (1.0 - (x[0] * x[0] + x[1] * x[1] + x[2] * x[2])).max(0.0).sqrt();
    let input = AttitudeInput {
        t: 0.0,
        q_b: quadstep::quat::Quat::new(x[0], x[1], x[2], e4),
        w: Vector3::new(x[3], x[4], x[5]),
        q_d: quadstep::quat::identity(),
        thrust: v.mass * v.gravity,
        rotor_speeds: om,
        rates: None,
    };
    let AttitudeCommand::WrenchRate { torque_rate: nu, tau_m, .. } = law.command(&input) else {
        panic!("the lag-aware law commands a rate")
    };
    let demand = Wrench::new(-d / tau_m, nu.x, nu.y, nu.z);
    let mut alloc = Allocator::from_params(sc.allocation(), &v.geometry, v.speed_min, v.speed_max).unwrap();
    Some(alloc.allocate_rate(&demand, &om, tau_m).unwrap())
}

/// `V4_dot` at `(e, w, z3)` with thrust error `d`, the lag-aware law's torque
/// rate and the rate the real allocator delivers (continuous law: tau_m
/// itself, the thrust channel commanded at `-d / tau_m`), from the law's
/// definitions; `None` where the speeds lie outside the limits.
fn v4_dot(x: &[f64; 9], d: f64, beta: f64) -> Option<f64> {
    let sc = Scenario::paper();
    let r = delivered(x, d)?;
    let (demand, tau_m) = (r.demanded, sc.vehicle().tau_m);
    let res = r.rate - demand;
    let at = sc.attitude();
    let e = Vector3::new(x[0], x[1], x[2]);
    let z = Vector3::new(x[3], x[4], x[5]) + e * at.k5;
    let s = Vector3::new(x[6], x[7], x[8]);
    Some(
        -0.5 * at.k5 * e.norm_squared()
            - at.k6 * z.norm_squared()
            - at.gamma * at.k7 * s.norm_squared()
            - beta / tau_m * d * d
            + at.gamma * s.dot(&Vector3::new(res[1], res[2], res[3]))
            + beta * d * res[0],
    )
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    /// Inside the lag-aware law's c*_sat, V4 falls with the rate the exact
    /// allocator delivers (states drawn in the top half of the level, the
    /// level split between V3 and the thrust error). At the paper's gains no
    /// state there has an active rate box (the report counts them), so this
    /// checks the certificate against the real law and allocator, not the
    /// residual bound; at 4 times the level it fails.
    #[test]
    fn no_state_inside_the_lag_aware_c_sat_has_v4_rising(
        d in direction(), t in -1.0f64..1.0, f in 0.5f64..0.999,
    ) {
        let c = shipped_sat();
        let (level, beta) = (c.level, c.problem.beta);
        // Split the level between V3 and the thrust error.
        let share = 0.5 * (1.0 + t) * 0.9;
        let x = at_level(d, (1.0 - share) * f * level);
        let thrust = t.signum() * (2.0 * share * f * level / beta).sqrt();
        prop_assume!(v3(&x) + 0.5 * beta * thrust * thrust < level);
        let Some(rate) = v4_dot(&x, thrust, beta) else { return Ok(()) };
        prop_assert!(rate < 0.0, "state {:?}, d = {} at V4 < {}: V4_dot = {}", x, thrust, level, rate);
    }
}

#[test]
fn the_lag_aware_c_sat_certificate_is_checked_and_edits_are_refused() {
    let c = shipped_sat();
    assert_eq!(c.problem, sat_problem(), "the certificate is for the paper's vehicle, gains, motor lag and allocator");
    let r = check_lag_sat(&c).unwrap();
    assert_eq!(r.level, c.level);
    assert!(
        r.claims.attainable > 1000 && r.claims.at_level > 0 && r.claims.decreasing > 0,
        "{r:?}: some leaves are proved decreasing"
    );
    // Ten-dimensional boxes: 20,000 do not yet close the boxes around the equilibrium.
    let s = SearchSettings { rel_gap: 0.01, max_boxes: 60_000 };
    let coarse = certify_lag_sat(&sat_problem(), 1.0, &s).unwrap();
    let good = coarse.certificate.clone();
    check_lag_sat(&good).unwrap();
    let refused = |c: &LagSatCertificate| check_lag_sat(c).is_err();
    let mut c = good.clone();
    c.level *= 1.1;
    assert!(refused(&c), "a raised level");
    let mut c = good.clone();
    c.problem.lag.tau_m *= 4.0;
    assert!(refused(&c), "a slower motor");
    let mut c = good.clone();
    c.problem.beta *= 0.25;
    assert!(refused(&c), "a smaller beta (a thrust-error domain too small)");
    let mut c = good.clone();
    c.d_bound *= 0.5;
    assert!(refused(&c), "a thrust-error domain too small for the level");
    let mut c = good.clone();
    c.problem.allocator.speeds[1] *= 0.9;
    assert!(refused(&c), "an allocator with other speed limits than the problem's squared limits");
    let mut c = good.clone();
    c.problem.lag.speed_max *= 1.1;
    assert!(refused(&c), "a law whose speed limits are not the allocator's (wider rate boxes)");
    let mut c = good.clone();
    c.tree.truncate(c.tree.len() / 2);
    assert!(refused(&c), "a truncated tree");
    let mut c = good.clone();
    c.kind = "quadstep roa c_lag v2".into();
    assert!(refused(&c), "another kind");
    let tiny = SearchSettings { rel_gap: 0.05, max_boxes: 2_000 };
    assert!(certify_lag_sat(&sat_problem(), 1.0, &tiny).is_err(), "too small a budget certifies nothing, and says so");
    let fine = certify_lag_sat(&sat_problem(), 1.0, &SearchSettings { rel_gap: 0.01, max_boxes: 150_000 }).unwrap();
    // Both size their domain with the same short searches, so the fine one continues the coarse one.
    let (c, f) = (coarse.certificate.level, fine.certificate.level);
    assert!(c <= f, "a coarse search certified more than a fine one: {c} > {f}");
}

#[test]
fn the_checker_accepts_the_shipped_certificate_of_the_paper_vehicle() {
    let c = shipped();
    assert_eq!(c.problem, problem(), "the certificate is for the paper's vehicle, gains and motor lag");
    let r = check_lag(&c).unwrap();
    assert_eq!(r.level, c.level);
    assert!(r.claims.attainable > 1000 && r.claims.at_level > 0, "{r:?}");
}

#[test]
fn the_checker_refuses_edited_certificates() {
    let s = SearchSettings { rel_gap: 0.05, max_boxes: 20_000 };
    let good = certify_lag(&problem(), &s).unwrap().certificate;
    check_lag(&good).unwrap();
    let refused = |c: &LagCertificate| check_lag(c).is_err();
    let mut c = good.clone();
    c.level *= 1.1;
    assert!(refused(&c), "a raised level");
    let mut c = good.clone();
    c.problem.tau_m *= 4.0;
    assert!(refused(&c), "a slower motor (a smaller rate box)");
    let mut c = good.clone();
    c.problem.k7 *= 4.0;
    assert!(refused(&c), "another k7");
    let mut c = good.clone();
    c.s_bound *= 0.5;
    assert!(refused(&c), "a torque-error domain too small for the level");
    let mut c = good.clone();
    c.tree.truncate(c.tree.len() / 2);
    assert!(refused(&c), "a truncated tree");
    let mut c = good.clone();
    c.kind = "quadstep roa c_free v2".into();
    assert!(refused(&c), "another kind");
    let mut c = good.clone();
    c.level = 1.5;
    assert!(refused(&c), "a level above 1");
    // Too small a budget certifies nothing, and says so.
    let tiny = SearchSettings { rel_gap: 0.05, max_boxes: 500 };
    assert!(certify_lag(&problem(), &tiny).is_err());
}

#[test]
fn a_coarse_search_never_certifies_more_than_a_fine_one() {
    let coarse = SearchSettings { rel_gap: 0.01, max_boxes: 20_000 };
    let fine = SearchSettings { rel_gap: 0.01, max_boxes: 100_000 };
    let (c, f) = (certify_lag(&problem(), &coarse).unwrap(), certify_lag(&problem(), &fine).unwrap());
    assert!(c.certificate.level <= f.certificate.level, "{} > {}", c.certificate.level, f.certificate.level);
    assert!(f.certificate.level <= f.upper);
}
