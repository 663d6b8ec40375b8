//! Rotor allocation as a library: build the solver once, allocate each
//! control step. Run: `cargo run --release --example allocate`.

use quadstep::allocation::{AllocStatus, ExactSolver, Rotor, RotorGeometry, Spin, Wrench};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let rpm = std::f64::consts::PI / 30.0;
    // The paper's + quadrotor: arm 0.277 m, k_f = 1.57e-5 N s^2, k_tau = 7.6e-6 N m s^2.
    let quad = RotorGeometry::plus(0.277, 1.57e-5, 7.6e-6)?;
    // Weights [thrust, roll, pitch, yaw]: roll and pitch first, yaw last.
    let mut alloc = ExactSolver::new(&quad, [10.0, 100.0, 100.0, 1.0], 1e-9, 0.0, 7000.0 * rpm)?;
    for demand in [Wrench::new(11.772, 0.2, -0.1, 0.05), Wrench::new(30.0, 1.5, 0.0, 3.0)] {
        let a = alloc.allocate(&demand)?;
        let speeds: Vec<String> = (0..quad.len()).map(|i| format!("{:.0}", a.speeds[i] / rpm)).collect();
        println!("demand {:?}", demand.as_slice());
        println!("  rotor speeds (rpm) {}", speeds.join(", "));
        println!("  achieved           {:?}", a.wrench.as_slice());
        match a.status {
            AllocStatus::Exact => println!("  met exactly"),
            AllocStatus::Saturated { axes } => println!("  saturated; gave way on {}", axes),
        }
    }
    // Any layout of 4 to 8 rotors: a hexarotor with alternating spins.
    let hex: Vec<Rotor> = (0..6)
        .map(|i| {
            let a = std::f64::consts::PI / 3.0 * i as f64;
            Rotor {
                position: nalgebra::Vector3::new(0.3 * a.cos(), 0.3 * a.sin(), 0.0),
                spin: if i % 2 == 0 { Spin::Cw } else { Spin::Ccw },
                k_f: 1.57e-5,
                k_tau: 7.6e-6,
            }
        })
        .collect::<Vec<_>>();
    let hex = RotorGeometry::new(&hex)?;
    let mut alloc = ExactSolver::new(&hex, [10.0, 100.0, 100.0, 1.0], 1e-6, 0.0, 7000.0 * rpm)?;
    let a = alloc.allocate(&Wrench::new(20.0, 0.5, 0.5, 0.2))?;
    println!("hexarotor: {:?}", a.status);
    Ok(())
}
