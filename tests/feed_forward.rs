//! Attitude feed-forward for a moving `q_d` (issue 32, items 2 and 3):
//! the rates the position loop's derivative gives are the derivatives of the
//! `q_d` it commands, the laws with feed-forward keep their Lyapunov claims
//! while `q_d` moves, they reduce bit for bit to the constant-`q_d` laws
//! when the rates are zero, and scenario files switch it on and refuse it
//! for the laws without feed-forward terms.

use nalgebra::{Vector3, Vector4};
use proptest::prelude::*;
use quadstep::control::{
    AttitudeCommand, AttitudeController, AttitudeDesign, AttitudeInput, BackstepLaw, CorrectedLaw, DesiredRates,
    LawKind, Se3Law,
};
use quadstep::params::Scenario;
use quadstep::quat::{self, Quat};
use quadstep::sim::{Reference, ReferenceKind, Uncertainty};

use quadstep::testing::{check, strategy};

fn minsnap() -> Scenario {
    Scenario::paper()
        .edit("mission.reference = \"minsnap\"", |f| f.mission.reference = Some(ReferenceKind::MinSnap))
        .unwrap()
}

/// `-2 S(q)^T q_dot` for a central difference of a quaternion series.
fn rate_of(q: &Quat, before: &Quat, after: &Quat, h: f64) -> Vector3<f64> {
    let after = if after.dot(q) < 0.0 { -after } else { *after };
    let before = if before.dot(q) < 0.0 { -before } else { *before };
    -2.0 * quat::s_matrix(q).transpose() * ((after - before) / (2.0 * h))
}

/// The corrected law with feed-forward, recording what it is given.
#[derive(Clone)]
struct Recording {
    law: CorrectedLaw,
    seen: std::rc::Rc<std::cell::RefCell<Vec<(f64, Quat, DesiredRates)>>>,
}

impl AttitudeController for Recording {
    fn torque(&mut self, input: &AttitudeInput) -> Vector3<f64> {
        self.seen.borrow_mut().push((input.t, input.q_d, input.rates.expect("the run feeds the rates forward")));
        self.law.torque(input)
    }
}

/// Per order, the RMS of |rate - finite difference| over a flown run and
/// the RMS of the rate: w_d against central differences of q_d, w_d_dot of
/// w_d, and w_d_ddot against the backward difference of w_d_dot (it holds
/// the measured w_dot, which is the previous period's: the torque is held
/// over a period, so w_dot jumps at each step and only the difference over
/// the period it held is comparable). RMS, not the largest: where a limit
/// switches (the tilt limit, a saturating rotor) the derivative jumps and a
/// difference across the jump is not a derivative.
fn flown_rates(sc: &Scenario, speed: f64) -> ([f64; 3], [f64; 3], f64) {
    let v = sc.vehicle();
    let seen = std::rc::Rc::new(std::cell::RefCell::new(Vec::new()));
    let rec = Recording { law: CorrectedLaw::new(sc.attitude().k5, sc.attitude().k6, &v.inertia), seen: seen.clone() };
    let mut sim =
        sc.run_builder(speed).unwrap().attitude(rec).feed_forward(true).uncertainty(Uncertainty::NONE).build().unwrap();
    let (dt, end) = (sim.dt(), sim.reference().end());
    let mut phi: f64 = 0.0;
    let mut last = Vector3::zeros();
    sim.run(|s| {
        phi = phi.max(s.phi.to_degrees());
        last = s.r;
    })
    .unwrap();
    assert!((last - end).norm() < sc.mission().arrival_radius, "{speed} m/s: did not reach P5");
    let seen = seen.borrow();
    let (mut err, mut size) = ([0.0f64; 3], [0.0f64; 3]);
    for k in 1..seen.len() - 1 {
        let ((_, q0, r0), (_, q, r), (_, q1, r1)) = (seen[k - 1], seen[k], seen[k + 1]);
        let fd = [rate_of(&q, &q0, &q1, dt), (r1.w_d - r0.w_d) / (2.0 * dt), (r.w_d_dot - r0.w_d_dot) / dt];
        let got = [r.w_d, r.w_d_dot, r.w_d_ddot];
        for o in 0..3 {
            err[o] += (got[o] - fd[o]).norm_squared();
            size[o] += got[o].norm_squared();
        }
    }
    let n = (seen.len() - 2) as f64;
    (err.map(|e| (e / n).sqrt()), size.map(|e| (e / n).sqrt()), phi)
}

/// The rates the simulator feeds the law against the differences of the
/// `q_d` the position loop commands along the flight, on the min-snap
/// mission at every speed, noiseless, with the paper's 20 ms rotor lag and
/// without it. `w_d` is the rate of the commanded `q_d` (RMS error within
/// 1e-4 of the RMS rate with the lag, 3e-3 without: then the thrust reaches
/// its command within a period, which the model takes as at once). The
/// higher orders are not: the thrust's rate is modelled as first order,
/// `(f_c - f) / tau_m`, while each rotor lags on its speed, so the
/// differential commands of the torque add `sum k_f (Omega_t - Omega)^2 /
/// tau_m` that the model does not see (measured at 2 m/s: w_d_dot 6 % off
/// without lag and 9 % with; w_d_ddot 67 % and 113 %). The bounds below are
/// those measured figures with a margin, so that a regression shows.
#[test]
fn the_rates_are_the_derivatives_of_the_commanded_q_d() {
    let lagged = minsnap();
    let no_lag = minsnap().edit("no rotor lag", |f| f.rotors.tau_m = 0.0).unwrap();
    for (sc, name, bounds) in [(&no_lag, "no lag", [5e-3, 0.1, 1.0]), (&lagged, "tau_m 20 ms", [1e-3, 0.15, 1.5])] {
        for &speed in &sc.mission().speeds {
            let (err, size, phi) = flown_rates(sc, speed);
            println!("{speed} m/s, {name}: RMS |rate - difference| {err:?}, RMS rate {size:?}, peak Phi {phi:.4} deg");
            for o in 0..3 {
                assert!(
                    err[o] < bounds[o] * size[o],
                    "order {o} at {speed} m/s, {name}: RMS error {} against an RMS rate {}",
                    err[o],
                    size[o]
                );
            }
        }
    }
}

/// A desired attitude turning with a smooth rate (desired-frame axes).
fn motion(a: Vector3<f64>, b: Vector3<f64>, omega: f64) -> impl Fn(f64) -> DesiredRates {
    move |t: f64| {
        let (s, c) = (omega * t).sin_cos();
        DesiredRates { w_d: a + b * s, w_d_dot: b * (omega * c), w_d_ddot: -b * (omega * omega * s) }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    /// Derivation T5 in flight: with q_d moving and the rates fed forward,
    /// V2 with z2 = w - w_r + k5 eps never rises (nominal rotational model,
    /// exact torque).
    #[test]
    fn the_corrected_law_with_feed_forward_decreases_v2_while_q_d_moves(
        case in strategy::attitude_case(3.0),
        j in strategy::inertia(0.01, 0.05),
        a in strategy::vector(2.0),
        b in strategy::vector(2.0),
        omega in 0.5..6.0f64,
    ) {
        let mut law = CorrectedLaw::new(12.0, 4.0, &j);
        let v = law;
        check::lyapunov_decreases_moving(
            &mut law,
            &j,
            &case,
            motion(a, b, omega),
            |q, w, q_d, r| v.v2_moving(q, w, q_d, &r.w_d),
            &check::Flight::default(),
        )?;
    }

    /// Without the feed-forward the same motion makes V2 rise somewhere: the
    /// property above is not one every law has.
    #[test]
    fn without_feed_forward_a_moving_q_d_raises_v2(j in strategy::inertia(0.01, 0.05), axis in strategy::vector(1.0)) {
        prop_assume!(axis.norm() > 0.2);
        let mut law = CorrectedLaw::new(12.0, 4.0, &j);
        let v = law;
        let case = quadstep::testing::AttitudeCase { q_b: quat::identity(), q_d: quat::identity(), w: Vector3::zeros() };
        let spin = axis.normalize() * 3.0;
        // The law is told nothing (rates zero) while q_d turns at 3 rad/s.
        let mut blind = |input: &AttitudeInput| {
            let mut i = *input;
            i.rates = None;
            law.torque(&i)
        };
        struct Blind<'a>(&'a mut dyn FnMut(&AttitudeInput) -> Vector3<f64>);
        impl AttitudeController for Blind<'_> {
            fn torque(&mut self, input: &AttitudeInput) -> Vector3<f64> {
                (self.0)(input)
            }
        }
        let r = check::lyapunov_decreases_moving(
            &mut Blind(&mut blind),
            &j,
            &case,
            move |_| DesiredRates { w_d: spin, w_d_dot: Vector3::zeros(), w_d_ddot: Vector3::zeros() },
            |q, w, q_d, r| v.v2_moving(q, w, q_d, &r.w_d),
            &check::Flight { steps: 2000, ..check::Flight::default() },
        );
        prop_assert!(r.is_err(), "V2 should rise when q_d moves and the law does not know it");
    }

    /// Lee's law with its feed-forward: V = 1/2 |e_w|^2 + k_R Psi with
    /// e_w = w - w_r never rises while q_d moves.
    #[test]
    fn se3_with_feed_forward_decreases_its_v_while_q_d_moves(
        case in strategy::attitude_case(3.0),
        j in strategy::inertia(0.01, 0.05),
        a in strategy::vector(2.0),
        b in strategy::vector(2.0),
        omega in 0.5..6.0f64,
    ) {
        let mut law = Se3Law::new(310.0, 57.0, &j);
        let k_r = law.k_r;
        prop_assume!(Se3Law::psi(&case.q_b, &case.q_d) < 1.5);
        check::lyapunov_decreases_moving(
            &mut law,
            &j,
            &case,
            motion(a, b, omega),
            |q, w, q_d, r| {
                let e_w = w - quadstep::control::laws::desired_rate(q, q_d, &r.w_d);
                0.5 * e_w.norm_squared() + k_r * Se3Law::psi(q, q_d)
            },
            &check::Flight::default(),
        )?;
    }

    /// Derivation T9 in flight: the lag-aware law with feed-forward, the
    /// rotors' torque a state moving at the commanded rate nu, q_d moving:
    /// V3 = V2 + gamma/2 |tau_r - tau_des|^2 never rises.
    #[test]
    fn the_lag_aware_law_with_feed_forward_decreases_v3_while_q_d_moves(
        q_b in strategy::unit_quat(),
        error in strategy::vector(0.05),
        w in strategy::vector(0.2),
        a in strategy::vector(0.2),
        b in strategy::vector(0.2),
        omega in 0.5..4.0f64,
    ) {
        // Near the desired attitude, so that the rotors can give the torques without saturating.
        let q_d = quat::product(&q_b, &quat::from_axis_angle(&error, error.norm()));
        let case = quadstep::testing::AttitudeCase { q_b, q_d: if q_d.dot(&q_b) < 0.0 { -q_d } else { q_d }, w };
        let sc = Scenario::paper();
        let v = sc.vehicle();
        let mut law = LawKind::LagAware.controller(&sc.attitude().gains(), v);
        let quadstep::control::AttitudeLaw::LagAware(lag) = law else { panic!("lag-aware expected") };
        let j = v.inertia;
        let j_inv = j.try_inverse().unwrap();
        let m_inv = lag.mixer.fixed_view::<4, 4>(0, 0).into_owned().try_inverse().unwrap();
        // A thrust well above hover keeps every rotor's squared speed positive under the torques
        // (the thrust is not part of the attitude proof).
        let thrust = 20.0 * v.mass * v.gravity;
        let desired = motion(a, b, omega);
        // The rotors' speeds that give torque tau at the hover thrust.
        let speeds = |tau: &Vector3<f64>| {
            let u = m_inv * Vector4::new(thrust, tau.x, tau.y, tau.z);
            quadstep::allocation::RotorVector::from_fn(|i, _| if i < 4 { u[i].max(0.0).sqrt() } else { 0.0 })
        };
        let corrected = lag.corrected;
        let v3 = |q: &Quat, w: &Vector3<f64>, q_d: &Quat, tau_r: &Vector3<f64>, t: f64| {
            let rates = desired(t);
            let input = AttitudeInput { t, q_b: *q, w: *w, q_d: *q_d, thrust, rotor_speeds: speeds(tau_r), rates: Some(rates) };
            let tau_des = corrected.clone().torque(&input);
            corrected.v2_moving(q, w, q_d, &rates.w_d) + 0.5 * lag.gamma * (tau_r - tau_des).norm_squared()
        };
        let (mut q, mut w, mut q_d) = (case.q_b, case.w, case.q_d);
        // Start with the rotors' torque at tau_des plus an offset.
        let start = AttitudeInput { t: 0.0, q_b: q, w, q_d, thrust, rotor_speeds: speeds(&Vector3::zeros()), rates: Some(desired(0.0)) };
        let mut tau_r = corrected.clone().torque(&start) + Vector3::new(0.002, -0.001, 0.0005);
        prop_assume!(tau_r.norm() < 2.0 && (m_inv * Vector4::new(thrust, tau_r.x, tau_r.y, tau_r.z)).min() > 0.0);
        let mut value = v3(&q, &w, &q_d, &tau_r, 0.0);
        let h = 1e-4;
        for k in 0..1500 {
            let t = k as f64 * h;
            let mut rate = |dt: f64, q: &Quat, w: &Vector3<f64>, q_d: &Quat, tau_r: &Vector3<f64>| {
                let rates = desired(t + dt);
                let input = AttitudeInput { t: t + dt, q_b: *q, w: *w, q_d: *q_d, thrust, rotor_speeds: speeds(tau_r), rates: Some(rates) };
                let AttitudeCommand::WrenchRate { torque_rate, .. } = law.command(&input) else { panic!("a rate law") };
                (quat::kinematics(q, w), j_inv * (tau_r - w.cross(&(j * w))), quat::kinematics(q_d, &rates.w_d), torque_rate)
            };
            let (a1, b1, c1, d1) = rate(0.0, &q, &w, &q_d, &tau_r);
            let (a2, b2, c2, d2) = rate(h / 2.0, &(q + a1 * (h / 2.0)), &(w + b1 * (h / 2.0)), &(q_d + c1 * (h / 2.0)), &(tau_r + d1 * (h / 2.0)));
            let (a3, b3, c3, d3) = rate(h / 2.0, &(q + a2 * (h / 2.0)), &(w + b2 * (h / 2.0)), &(q_d + c2 * (h / 2.0)), &(tau_r + d2 * (h / 2.0)));
            let (a4, b4, c4, d4) = rate(h, &(q + a3 * h), &(w + b3 * h), &(q_d + c3 * h), &(tau_r + d3 * h));
            q = quat::normalize(&(q + (a1 + (a2 + a3) * 2.0 + a4) * (h / 6.0)));
            w += (b1 + (b2 + b3) * 2.0 + b4) * (h / 6.0);
            q_d = quat::normalize(&(q_d + (c1 + (c2 + c3) * 2.0 + c4) * (h / 6.0)));
            tau_r += (d1 + (d2 + d3) * 2.0 + d4) * (h / 6.0);
            prop_assume!((m_inv * Vector4::new(thrust, tau_r.x, tau_r.y, tau_r.z)).min() > 0.0);
            let next = v3(&q, &w, &q_d, &tau_r, t + h);
            prop_assert!(next - value <= 1e-5 * value + 1e-12, "V3 rose from {value:.9e} to {next:.9e} at step {} from {case}", k + 1);
            value = next;
        }
    }

    /// Without rates the laws with feed-forward are the constant-q_d laws bit
    /// for bit; with rates, the corrected law's emitted feed-forward
    /// terms equal the matrix form k6 w_r + J (w_r_dot - k5 S(q_b)^T q_d_dot).
    #[test]
    fn no_rates_change_nothing_and_the_emitted_terms_match_the_matrix_form(
        case in strategy::attitude_case(4.0),
        j in strategy::inertia(0.01, 0.05),
        w_d in strategy::vector(3.0),
        w_d_dot in strategy::vector(10.0),
    ) {
        let mut law = CorrectedLaw::new(12.0, 4.0, &j);
        let mut input = AttitudeInput {
            t: 0.0, q_b: case.q_b, w: case.w, q_d: case.q_d, thrust: 0.0,
            rotor_speeds: Default::default(), rates: None,
        };
        prop_assert_eq!(law.torque(&input), law.tau_b(&case.q_b, &case.w, &case.q_d));
        let mut se3 = Se3Law::new(310.0, 57.0, &j);
        prop_assert_eq!(se3.torque(&input), se3.tau(&case.q_b, &case.w, &case.q_d));
        input.rates = Some(DesiredRates { w_d, w_d_dot, w_d_ddot: Vector3::zeros() });
        let r = quat::dcm(&case.q_b) * quat::dcm(&case.q_d).transpose();
        let w_r = r * w_d;
        let w_r_dot = -case.w.cross(&w_r) + r * w_d_dot;
        let qd_dot = quat::kinematics(&case.q_d, &w_d);
        let expect = law.k6 * w_r + j * (w_r_dot - law.k5 * (quat::s_matrix(&case.q_b).transpose() * qd_dot));
        let got = law.torque(&input) - law.tau_b(&case.q_b, &case.w, &case.q_d);
        prop_assert!((got - expect).norm() <= 1e-9 * (1.0 + expect.norm()), "{got:?} against {expect:?}");
    }
}

#[test]
fn scenario_files_switch_feed_forward_on_and_refuse_it_for_laws_without_it() {
    let paper = Scenario::paper();
    assert!(!paper.attitude().feed_forward, "the paper's setting has none");
    let text = quadstep::params::PAPER_TOML;
    let at = text.find("[attitude_control]").unwrap();
    let with = |law: &str, ff: &str| {
        let head = &text[..at];
        let tail = text[at..].replacen("[attitude_control]", &format!("[attitude_control]\nfeed_forward = {ff}"), 1);
        let tail = tail.replacen("law = \"paper\"", &format!("law = \"{law}\""), 1);
        Scenario::from_toml_str(&format!("{head}{tail}"), "test")
    };
    for law in ["corrected", "lag-aware", "se3"] {
        assert!(with(law, "true").unwrap().attitude().feed_forward, "{law}");
    }
    for law in ["paper", "px4", "indi"] {
        let e = with(law, "true").unwrap_err().to_string();
        assert!(e.contains("attitude_control.feed_forward") && e.contains("corrected, lag-aware, se3"), "{law}: {e}");
        assert!(!with(law, "false").unwrap().attitude().feed_forward);
    }
    let e = with("corrected", "\"yes\"").unwrap_err().to_string();
    assert!(e.contains("feed_forward"), "{e}");
}
