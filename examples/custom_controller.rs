//! Bring your own controller: a plain quaternion PD attitude law flown in one
//! simulation, in the Monte Carlo study and in the gain-region sweep, through
//! the library API, beside the built-in corrected law.
//!
//! The law is the hover linearisation of the corrected backstepping law:
//! `tau = -(1/2 + k5 k6) eps - (k6 I + k5 J / 2) w`, with
//! `eps = S(q_b)^T q_d` the body-frame attitude error. It drops the
//! gyroscopic and `eps_dot` terms the backstepping law carries.
//!
//! Run: `cargo run --release --example custom_controller`.

use nalgebra::{Matrix3, Vector3};
use quadstep::control::{AttitudeController, AttitudeDesign, AttitudeGains, AttitudeInput, LawKind};
use quadstep::params::{Override, Scenario};
use quadstep::plant::Vehicle;
use quadstep::quat;
use quadstep::study::{Shard, gain_region, monte_carlo_with};

/// The controller: one instance per run.
struct QuaternionPd {
    kp: f64,
    kd: Matrix3<f64>,
}

impl AttitudeController for QuaternionPd {
    fn torque(&mut self, i: &AttitudeInput) -> Vector3<f64> {
        let eps = quat::s_matrix(&i.q_b).transpose() * i.q_d;
        -eps * self.kp - self.kd * i.w
    }
}

/// How a study makes it from a vehicle and a pair of gains.
struct PdDesign;

impl AttitudeDesign for PdDesign {
    type Controller = QuaternionPd;

    fn name(&self) -> String {
        "quaternion-pd".into()
    }

    fn controller(&self, g: &AttitudeGains, vehicle: &Vehicle) -> QuaternionPd {
        QuaternionPd { kp: 0.5 + g.k5 * g.k6, kd: Matrix3::identity() * g.k6 + vehicle.inertia * (0.5 * g.k5) }
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let scenario = Scenario::paper();

    // 1. One simulation of the mission at 1 m/s.
    let law = PdDesign.controller(&scenario.attitude().gains(), scenario.vehicle());
    let mut sim = scenario.run_builder(1.0)?.attitude(law).seed(7).build()?;
    let mut peak_phi: f64 = 0.0;
    sim.run(|s| peak_phi = peak_phi.max(s.phi))?;
    println!(
        "one run at 1 m/s: peak Phi {:.2} deg, ends {:.4} m from P5",
        peak_phi.to_degrees(),
        sim.distance_to_end()
    );

    // 2. The Monte Carlo study, 10 runs per speed, beside the corrected law on the same seeds.
    let small = scenario.with(&[Override::Runs(10)])?;
    for result in [
        monte_carlo_with(&small, &PdDesign, Shard::ALL, &|| {})?,
        monte_carlo_with(&small, &LawKind::Corrected, Shard::ALL, &|| {})?,
    ] {
        let peaks: Vec<String> = (0..result.speeds.len())
            .map(|i| format!("{:.2}", quadstep::study::summary::summarise(&result, i).peak_phi.0))
            .collect();
        println!("{:>13}: mean peak Phi per speed {} deg", result.law, peaks.join(", "));
    }

    // 3. The gain-region sweep on a 3 x 3 grid around the paper's gains, tau_m = 20 ms.
    let grid = scenario.edit("a 3 x 3 gain grid", |f| {
        if let Some(g) = f.gain_region.as_mut() {
            (g.k5_range, g.k6_range, g.k5_points, g.k6_points) = ([6.0, 24.0], [2.0, 8.0], 3, 3);
        }
    })?;
    for sweep in [
        gain_region::sweep(&grid, &PdDesign, 0.02, &|| {})?,
        gain_region::sweep(&grid, &LawKind::Corrected, 0.02, &|| {})?,
    ] {
        let all = sweep.cells.iter().filter(|c| c.converged == c.total).count();
        println!("{:>13}: every initial condition converged in {all} of {} cells", sweep.law, sweep.cells.len());
    }
    Ok(())
}
