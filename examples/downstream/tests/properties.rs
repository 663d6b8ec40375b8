//! The downstream law's claims, checked with quadstep's property-testing
//! kit (`quadstep::testing`, feature `proptest`): its Lyapunov function never
//! rises (from every state below V = 1.9 k_p, which keeps the flight off the
//! law's switch at 180 deg) and the attitude stays a unit quaternion, from any
//! attitude, any desired attitude, body rates up to 3 rad/s and any inertia
//! of the paper's scale. A failure shrinks to a case printed in degrees and rad/s.

use downstream_law::QuaternionPd;
use proptest::prelude::*;
use quadstep::testing::{check, strategy};

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn its_lyapunov_function_never_rises(
        case in strategy::attitude_case(3.0),
        j in strategy::inertia(0.01, 0.05),
        k_p in 0.5..5.0f64,
        k_d in 0.05..0.5f64,
    ) {
        let mut law = QuaternionPd { k_p, k_d, j };
        let v = law.clone();
        // The claim holds wherever e4 != 0: at e4 = 0 (180 deg) the law's torque flips sign, and
        // an integrator step across that switch is not the law's flow (found by CI: a case at
        // 179.92 deg). Below V = 2 k_p, V's value at the switch at rest, a flight whose V does not
        // rise never reaches it (2 k_p (1 - |e4|) <= V), so the claim is checked from there.
        prop_assume!(v.lyapunov(&case.q_b, &case.w, &case.q_d) < 1.9 * k_p);
        check::lyapunov_decreases(&mut law, &j, &case, |q, w, q_d| v.lyapunov(q, w, q_d), &check::Flight::default())?;
    }

    #[test]
    fn the_attitude_stays_a_unit_quaternion(case in strategy::attitude_case(3.0), j in strategy::inertia(0.01, 0.05)) {
        let mut law = QuaternionPd { k_p: 2.0, k_d: 0.2, j };
        check::quaternion_stays_unit(&mut law, &j, &case, &check::Flight::default())?;
    }
}

/// The kit finds a wrong law: with the attitude term's sign flipped, the
/// same check fails and shrinks to a readable counterexample.
#[test]
fn the_kit_catches_a_sign_error() {
    use proptest::test_runner::{Config, TestRunner};
    use quadstep::control::{AttitudeController, AttitudeInput};

    struct Flipped(QuaternionPd);
    impl AttitudeController for Flipped {
        fn torque(&mut self, input: &AttitudeInput) -> nalgebra::Vector3<f64> {
            let (e, _) = QuaternionPd::attitude_error(&input.q_b, &input.q_d);
            let (pd, w) = (&self.0, input.w);
            pd.k_p * e - pd.k_d * w + w.cross(&(pd.j * w))
        }
    }
    let mut runner = TestRunner::new(Config { cases: 64, failure_persistence: None, ..Config::default() });
    let result = runner.run(&(strategy::attitude_case(0.5), strategy::inertia(0.01, 0.05)), |(case, j)| {
        let pd = QuaternionPd { k_p: 2.0, k_d: 0.2, j };
        let mut law = Flipped(pd.clone());
        check::lyapunov_decreases(&mut law, &j, &case, |q, w, q_d| pd.lyapunov(q, w, q_d), &check::Flight::default())
    });
    let err = result.expect_err("a reversed attitude term must make V rise");
    let text = err.to_string();
    assert!(text.contains("V rose from") && text.contains("deg"), "{text}");
    eprintln!("the shrunk counterexample: {text}");
}
