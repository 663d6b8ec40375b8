//! Using the pieces directly: your own attitude law against the plant.
//! Here a plain quaternion PD law, tau = -Kp eps - Kd w, flown from a
//! 60 degree tilt with the library's plant, rotors and allocator.
//! Run: `cargo run --release --example custom_controller`.

use nalgebra::Vector3;
use quadstep::allocation::{Allocator, Wrench};
use quadstep::params::Scenario;
use quadstep::plant::{Plant, PlantState};
use quadstep::quat;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let sc = Scenario::paper();
    let v = &sc.vehicle;
    let plant = Plant::nominal(v);
    let a = &sc.allocation;
    let mut alloc = Allocator::new(a.allocator, &v.geometry, a.weights, a.regularization, v.speed_min, v.speed_max)?;
    let mut s = PlantState::at_rest(Vector3::new(0.0, 0.0, 10.0), v.hover_speed(), v.geometry.len());
    s.q = quat::from_axis_angle(&Vector3::x(), 60f64.to_radians());
    let q_d = quat::identity();
    let (kp, kd, dt) = (2.0, 0.4, 1e-3);
    for k in 0..2000 {
        let eps = quat::s_matrix(&s.q).transpose() * q_d; // body-frame attitude error
        let tau = -eps * kp - s.w * kd;
        let cmd = alloc.allocate(&Wrench::new(v.mass * v.gravity, tau.x, tau.y, tau.z))?;
        let target = plant.rotors.target(&(cmd.speeds / v.k_m));
        plant.step(&mut s, &target, dt, &Vector3::zeros(), &Vector3::zeros());
        if k % 250 == 0 {
            println!("t = {:.2} s  Phi = {:6.2} deg", k as f64 * dt, quat::phi_quat(&s.q, &q_d).to_degrees());
        }
    }
    Ok(())
}
