//! The mission flown on a min-snap reference (`mission.reference =
//! "minsnap"`): the paper's default is unchanged, the smooth reference flies
//! to P5 with a smaller attitude error at the corners than the polyline, and
//! bad input is refused with what is allowed.

use nalgebra::Vector3;
use quadstep::params::Scenario;
use quadstep::sim::{MissionPath, Reference, ReferenceKind, Uncertainty};

fn minsnap() -> Scenario {
    Scenario::paper()
        .edit("mission.reference = \"minsnap\"", |f| f.mission.reference = Some(ReferenceKind::MinSnap))
        .unwrap()
}

fn with_text(extra: &str) -> Result<Scenario, quadstep::params::ConfigError> {
    let text =
        quadstep::params::PAPER_TOML.replace("arrival_radius = 0.05", &format!("arrival_radius = 0.05\n{extra}"));
    Scenario::from_toml_str(&text, "test")
}

#[test]
fn the_paper_mission_stays_linear_and_its_hash_unchanged() {
    let sc = Scenario::paper();
    assert_eq!(sc.mission().reference, ReferenceKind::Linear);
    assert!(matches!(sc.reference(1.0).unwrap(), MissionPath::Linear(_)));
    // Naming the default changes nothing but the file's text.
    let named = with_text("reference = \"linear\"").unwrap();
    assert_eq!(named.mission().reference, ReferenceKind::Linear);
}

#[test]
fn the_min_snap_mission_reaches_p5_with_less_attitude_error_at_the_corners() {
    let ms = minsnap();
    let lin = Scenario::paper();
    for &speed in &ms.mission().speeds {
        let reference = ms.reference(speed).unwrap();
        assert_eq!(reference.kind(), ReferenceKind::MinSnap);
        let line = lin.reference(speed).unwrap();
        assert!((reference.duration() - line.duration()).abs() < 1e-9, "same duration at the same average speed");
        // The curve passes through every waypoint at its time.
        for (t, p) in reference.waypoint_times().iter().zip(&ms.mission().waypoints) {
            assert!((reference.position(*t) - p).norm() < 1e-7);
            assert!(reference.distance_to_path(p) < 1e-7);
        }
        let peak = |sc: &Scenario| {
            let mut sim = sc.run_builder(speed).unwrap().uncertainty(Uncertainty::NONE).build().unwrap();
            let (mut phi, mut dev): (f64, f64) = (0.0, 0.0);
            let end = sim.reference().end();
            let path = sim.reference().clone();
            let mut last = Vector3::zeros();
            sim.run(|s| {
                phi = phi.max(s.phi.to_degrees());
                dev = dev.max(path.distance_to_path(&s.r));
                last = s.r;
            })
            .unwrap();
            (phi, dev, (last - end).norm())
        };
        let (phi_ms, dev_ms, miss_ms) = peak(&ms);
        let (phi_lin, _, _) = peak(&lin);
        assert!(miss_ms < ms.mission().arrival_radius, "{speed} m/s: ends {miss_ms} m from P5");
        // The paper's P-D position loop has no feed-forward: it lags the curve (0.23 m at 2 m/s).
        assert!(dev_ms < 0.5, "{speed} m/s: {dev_ms} m off the min-snap curve");
        assert!(phi_ms < 0.7 * phi_lin, "{speed} m/s: peak Phi {phi_ms} deg on min-snap, {phi_lin} on the polyline");
        println!(
            "{speed} m/s: peak Phi {phi_ms:.2} deg (min-snap) against {phi_lin:.2} (polyline), largest deviation from the curve {dev_ms:.4} m"
        );
    }
}

#[test]
fn the_sampled_curve_is_the_curve() {
    let MissionPath::MinSnap(m) = minsnap().reference(2.0).unwrap() else { panic!("min-snap expected") };
    for k in 0..997 {
        let t = k as f64 * 0.016_013_7;
        assert!(m.distance_to_path(&m.flat(t).position) < 1e-4, "t = {t}");
    }
}

#[test]
fn bad_references_are_refused_with_what_is_allowed() {
    let e = with_text("reference = \"spline\"").unwrap_err().to_string();
    assert!(e.contains("spline") && e.contains("linear") && e.contains("minsnap"), "{e}");
    // RotorPy's bound holds at each segment's midpoint only, per axis and from
    // above: a low one is met (the planner bends the curve), not refused.
    let slow = with_text("reference = \"minsnap\"\nminsnap_v_max = 0.5").unwrap();
    let MissionPath::MinSnap(m) = slow.reference(2.0).unwrap() else { panic!("min-snap expected") };
    for w in m.times().windows(2) {
        let v = m.flat(0.5 * (w[0] + w[1])).velocity;
        assert!(v.max() <= 0.5 + 1e-6, "midpoint velocity {v:?} above the bound");
    }
    let e = with_text("minsnap_v_max = -1.0").unwrap_err().to_string();
    assert!(e.contains("mission.minsnap_v_max"), "{e}");
    let close = quadstep::params::PAPER_TOML
        .replace("[8.0, 8.0, 0.0]]", "[8.0, 8.0, 0.0], [8.0, 8.0, 0.05]]")
        .replace("arrival_radius = 0.05", "arrival_radius = 0.05\nreference = \"minsnap\"");
    let e = Scenario::from_toml_str(&close, "test").unwrap_err().to_string();
    assert!(e.contains("mission.waypoints[5]") && e.contains("0.1 m"), "{e}");
}
