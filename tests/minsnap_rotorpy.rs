//! quadstep's min-snap reference (src/sim/minsnap.rs) against RotorPy 3.0.0's
//! `MinSnap` on the paper's waypoints at every mission speed: the fixture
//! tests/data/minsnap_rotorpy.csv is RotorPy's own output, written by
//! benches/peers/minsnap.py (RotorPy is not needed to run this test).

use nalgebra::Vector3;
use quadstep::params::Scenario;
use quadstep::sim::minsnap::{DEFAULT_V_MAX, MinSnap};

#[test]
fn the_port_matches_rotorpys_min_snap_sample_by_sample() {
    let text = include_str!("data/minsnap_rotorpy.csv");
    let sc = Scenario::paper();
    let points = &sc.mission().waypoints;
    let mut worst = [0.0f64; 5];
    let mut rows = 0;
    let mut planned: Vec<(f64, MinSnap)> = Vec::new();
    for line in text.lines().skip(1) {
        let v: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
        let (speed, t) = (v[0], v[1]);
        if !planned.iter().any(|(s, _)| *s == speed) {
            planned.push((speed, MinSnap::new(points, speed, DEFAULT_V_MAX).unwrap()));
        }
        let ms = &planned.iter().find(|(s, _)| *s == speed).unwrap().1;
        let f = ms.flat(t);
        for (n, w) in worst.iter_mut().enumerate() {
            let theirs = Vector3::new(v[2 + 3 * n], v[3 + 3 * n], v[4 + 3 * n]);
            *w = w.max((f.derivative(n) - theirs).norm());
        }
        rows += 1;
    }
    assert_eq!(rows, 451);
    assert_eq!(planned.len(), 3);
    println!(
        "largest differences: position {:.2e} m, velocity {:.2e} m/s, acceleration {:.2e} m/s^2, jerk {:.2e} m/s^3, snap {:.2e} m/s^4",
        worst[0], worst[1], worst[2], worst[3], worst[4]
    );
    let bound = [1e-6, 1e-6, 1e-6, 1e-6, 1e-6];
    for n in 0..5 {
        assert!(worst[n] < bound[n], "derivative {n}: {:.3e} >= {:.1e}", worst[n], bound[n]);
    }
}
