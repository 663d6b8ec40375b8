//! Physics of the plant on the paper's vehicle: hover is an equilibrium, and
//! torque-free rotation conserves angular momentum (reference frame) and
//! kinetic energy to RK4 accuracy.

use nalgebra::Vector3;
use quadstep::allocation::RotorVector;
use quadstep::params::Scenario;
use quadstep::plant::{Plant, PlantState};
use quadstep::quat;

#[test]
fn hover_is_an_equilibrium() {
    let sc = Scenario::paper();
    let plant = Plant::nominal(sc.vehicle()).unwrap();
    let n = plant.geometry.len();
    let mut s = PlantState::at_rest(Vector3::new(0.0, 0.0, 1.0), sc.vehicle().hover_speed(), n);
    let target = s.rotor;
    for _ in 0..1000 {
        plant.step(&mut s, &target, 1e-3, &Vector3::zeros(), &Vector3::zeros());
    }
    assert!((s.r - Vector3::new(0.0, 0.0, 1.0)).norm() < 1e-9);
    assert!(s.w.norm() < 1e-12);
}

/// Torque-free rotation: angular momentum in the reference frame
/// (D^T J w) and kinetic energy are conserved to RK4 accuracy.
#[test]
fn torque_free_rotation_conserves_momentum_and_energy() {
    let sc = Scenario::paper();
    let mut plant = Plant::nominal(sc.vehicle()).unwrap();
    plant.mass = 1.0;
    let n = plant.geometry.len();
    let mut s = PlantState::at_rest(Vector3::zeros(), 0.0, n);
    s.w = Vector3::new(3.0, -1.0, 6.0);
    let h0 = quat::dcm(&s.q).transpose() * plant.inertia * s.w;
    let e0 = 0.5 * s.w.dot(&(plant.inertia * s.w));
    let target = RotorVector::zeros();
    for _ in 0..2000 {
        plant.step(&mut s, &target, 1e-3, &Vector3::zeros(), &Vector3::zeros());
    }
    let h1 = quat::dcm(&s.q).transpose() * plant.inertia * s.w;
    let e1 = 0.5 * s.w.dot(&(plant.inertia * s.w));
    // RK4 global error ~ C h^4 T; with h = 1 ms, |w| ~ 7 rad/s this is ~1e-9.
    assert!((h1 - h0).norm() / h0.norm() < 1e-8, "momentum drift {}", (h1 - h0).norm());
    assert!((e1 - e0).abs() / e0 < 1e-8);
    assert!((s.q.norm() - 1.0).abs() < 1e-15);
}
