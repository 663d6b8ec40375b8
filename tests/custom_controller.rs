//! A user's own attitude law is one trait implementation and flies in a
//! single simulation, the Monte Carlo study and the gain-region sweep through
//! the library API, deterministically, with the inputs the trait promises.

use nalgebra::Vector3;
use quadstep::control::{AttitudeController, AttitudeDesign, AttitudeGains, AttitudeInput, LawKind};
use quadstep::params::{Override, Scenario};
use quadstep::plant::Vehicle;
use quadstep::quat;
use quadstep::study::{Shard, gain_region, monte_carlo_with};

/// tau = -kp eps - kd w, and it checks what it is given on every call.
struct Pd {
    kp: f64,
    kd: f64,
    n_rotors: usize,
    speed_max: f64,
    last_t: f64,
}

impl AttitudeController for Pd {
    fn torque(&mut self, i: &AttitudeInput) -> Vector3<f64> {
        assert!(i.t >= self.last_t, "time runs forward");
        self.last_t = i.t;
        assert!(i.q_d.dot(&i.q_b) >= 0.0, "the sign of q_d is chosen against q_b");
        assert!(i.thrust > 0.0, "the thrust of this step is given");
        let speeds = &i.rotor_speeds;
        assert!((0..self.n_rotors).all(|k| (0.0..=self.speed_max).contains(&speeds[k])), "rotor speeds are given");
        if i.t == 0.0 {
            assert!((0..self.n_rotors).all(|k| speeds[k] > 0.0), "a run starts at hover speed");
        }
        let eps = quat::s_matrix(&i.q_b).transpose() * i.q_d;
        -eps * self.kp - i.w * self.kd
    }
}

struct PdDesign;

impl AttitudeDesign for PdDesign {
    type Controller = Pd;
    fn name(&self) -> String {
        "pd".into()
    }
    fn controller(&self, g: &AttitudeGains, v: &Vehicle) -> Pd {
        Pd {
            kp: 0.5 + g.k5 * g.k6,
            kd: g.k6 + 0.5 * g.k5 * v.inertia[(0, 0)],
            n_rotors: v.geometry.len(),
            speed_max: v.speed_max,
            last_t: -1.0,
        }
    }
}

#[test]
fn a_user_law_flies_one_run() {
    let sc = Scenario::paper();
    let law = PdDesign.controller(&sc.attitude().gains(), sc.vehicle());
    let mut sim = sc.run_builder(1.0).unwrap().attitude(law).seed(7).build().unwrap();
    let mut v2 = Vec::new();
    let end = sim.run(|s| v2.push(s.v2)).unwrap();
    // The mission ends at P5; a law without a Lyapunov function records NaN.
    assert!((end.r - sc.mission().waypoints[4]).norm() < 0.05);
    assert!(v2.iter().all(|v| v.is_nan()));
}

#[test]
fn a_user_law_flies_the_monte_carlo_study_deterministically_and_shards() {
    let sc = Scenario::paper().with(&[Override::Runs(2)]).unwrap();
    let whole = monte_carlo_with(&sc, &PdDesign, Shard::ALL, &|| {}).unwrap();
    assert_eq!(whole.law, quadstep::control::LawName::Design("pd".into()));
    assert_eq!(whole.runs.len(), 6);
    let again = monte_carlo_with(&sc, &PdDesign, Shard::ALL, &|| {}).unwrap();
    assert!(whole.same_statistics(&again));
    let parts = (1..=3)
        .map(|i| monte_carlo_with(&sc, &PdDesign, Shard::parse(&format!("{i}/3")).unwrap(), &|| {}).unwrap())
        .collect();
    assert!(quadstep::study::StudyResult::merge(parts).unwrap().same_statistics(&whole));
    // Same seeds as the built-in law: the difference is the law's.
    let corrected = monte_carlo_with(&sc, &LawKind::Corrected, Shard::ALL, &|| {}).unwrap();
    assert_eq!(
        whole.runs.iter().map(|r| r.seed).collect::<Vec<_>>(),
        corrected.runs.iter().map(|r| r.seed).collect::<Vec<_>>()
    );
    assert!(whole.runs.iter().zip(&corrected.runs).any(|(a, b)| a.peak_phi_deg != b.peak_phi_deg));
}

#[test]
fn a_user_law_flies_the_gain_region_sweep() {
    let sc = Scenario::paper()
        .edit("a 2 x 2 grid", |f| {
            let g = f.gain_region.as_mut().unwrap();
            (g.k5_range, g.k6_range, g.k5_points, g.k6_points) = ([6.0, 12.0], [2.0, 4.0], 2, 2);
        })
        .unwrap();
    let s = gain_region::sweep(&sc, &PdDesign, 0.0, &|| {}).unwrap();
    assert_eq!(s.law.as_str(), "pd");
    assert_eq!(s.cells.len(), 4);
    // At the paper's gains the PD law recovers from the 30 degree roll (initial condition 0).
    let paper = s.cells.iter().find(|c| (c.k5 - 12.0).abs() < 1e-9 && (c.k6 - 4.0).abs() < 1e-9).unwrap();
    assert_eq!(paper.converged_mask & 1, 1, "{paper:?}");
    // No Lyapunov function: no rises counted.
    assert!(s.cells.iter().all(|c| c.v2_rise_fraction == 0.0));
}
