//! The rate allocation refuses what no rotor can measure before any work:
//! a speed that is NaN, infinite or negative (rotors turn one way), a rate
//! that is not finite, or a time constant that is not finite and > 0; each
//! error names the value and what is allowed. A speed of zero (a stopped or
//! failed rotor) and -0 are speeds.

use nalgebra::Vector3;
use quadstep_alloc::{AllocationError, ArraySolver, QpData, Rotor, RotorGeometry, RotorVector, Spin, Wrench};

fn solver() -> ArraySolver<f64, 16> {
    let a = 0.17 * std::f64::consts::FRAC_1_SQRT_2;
    let rotor = |x: f64, y: f64, spin| Rotor { position: Vector3::new(x, y, 0.0), spin, k_f: 8.5e-6, k_tau: 1.4e-7 };
    let rotors = [rotor(a, -a, Spin::Ccw), rotor(-a, -a, Spin::Cw), rotor(-a, a, Spin::Ccw), rotor(a, a, Spin::Cw)];
    let g = RotorGeometry::<f64>::new(&rotors).unwrap();
    ArraySolver::from_qp(QpData::<f64>::new(&g, [1.0, 1.0, 1.0, 1.0], 1e-9, 0.0, 1000.0).unwrap()).unwrap()
}

fn speeds(s: [f64; 4]) -> RotorVector<f64> {
    let mut v = RotorVector::zeros();
    for (o, x) in v.iter_mut().zip(s) {
        *o = x;
    }
    v
}

#[test]
fn bad_speeds_rates_and_time_constants_are_refused_with_what_is_allowed() {
    let mut s = solver();
    let rate = Wrench::new(0.5, 0.01, -0.02, 0.003);
    let hover = [500.0; 4];
    assert!(s.allocate_rate(&rate, &speeds(hover), 0.02).is_ok());
    // A stopped rotor and -0 are speeds.
    assert!(s.allocate_rate(&rate, &speeds([0.0, -0.0, 500.0, 500.0]), 0.02).is_ok());
    for (k, bad) in [(1, -1.0), (3, f64::NAN), (0, f64::INFINITY), (2, -1e-300)] {
        let mut v = hover;
        v[k] = bad;
        let e = s.allocate_rate(&rate, &speeds(v), 0.02).unwrap_err();
        match e {
            AllocationError::BadSpeed { rotor, value } => {
                assert_eq!(rotor, k);
                assert!(value.to_bits() == bad.to_bits() || (value.is_nan() && bad.is_nan()));
            }
            other => panic!("speed {bad} of rotor {k}: {other:?}"),
        }
        let text = e.to_string();
        assert!(text.contains(&format!("rotor {k}")) && text.contains(">= 0"), "{text}");
    }
    for tau in [0.0, -0.02, f64::NAN, f64::INFINITY] {
        let e = s.allocate_rate(&rate, &speeds(hover), tau).unwrap_err();
        assert!(matches!(e, AllocationError::BadTimeConstant(_)), "tau_m = {tau}: {e:?}");
        assert!(e.to_string().contains("tau_m") && e.to_string().contains("> 0"), "{e}");
    }
    let e = s.allocate_rate(&Wrench::new(0.5, f64::NAN, 0.0, 0.0), &speeds(hover), 0.02).unwrap_err();
    assert!(matches!(e, AllocationError::NonFiniteDemand { axis: "tau_x rate", .. }), "{e:?}");
}
