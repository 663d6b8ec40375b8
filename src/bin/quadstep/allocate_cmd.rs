//! `quadstep allocate`: one demand allocated to rotor speeds.

use anyhow::Result;
use quadstep::allocation::{AllocStatus, Allocator, AllocatorKind, Wrench};
use quadstep::units::RAD_S_TO_RPM;

use crate::args::ConfigArg;

pub fn allocate(config: &ConfigArg, thrust: f64, torque: [f64; 3], kind: AllocatorKind, json: bool) -> Result<()> {
    let sc = config.load()?;
    let v = sc.vehicle();
    let a = sc.allocation();
    let mut alloc = Allocator::new(kind, &v.geometry, a.weights, a.regularization, v.speed_min, v.speed_max)?;
    let d = Wrench::new(thrust, torque[0], torque[1], torque[2]);
    let r = alloc.allocate(&d)?;
    let n = v.geometry.len();
    // Rotor numbers (1-based) set in a bit mask.
    let rotors = |mask: u8| -> Vec<usize> { (0..n).filter(|i| mask & (1 << i) != 0).map(|i| i + 1).collect() };
    // `+ 0.0` turns -0.0 into 0.0: a rotor at rest prints as 0, not -0.
    let rpm: Vec<f64> = (0..n).map(|i| r.speeds[i] * RAD_S_TO_RPM + 0.0).collect();
    let thrusts: Vec<f64> = (0..n).map(|i| v.geometry.rotors()[i].k_f * r.u[i] + 0.0).collect();
    if json {
        let obj = serde_json::json!({
            "allocator": kind.name(),
            "demand": {"thrust": d[0], "torque": [d[1], d[2], d[3]]},
            "rotor_speed_rpm": rpm,
            "rotor_thrust_n": thrusts,
            "achieved": {"thrust": r.wrench[0], "torque": [r.wrench[1], r.wrench[2], r.wrench[3]]},
            "status": r.status,
            "rotors_at_min": rotors(r.rotors_at_min),
            "rotors_at_max": rotors(r.rotors_at_max),
        });
        say!("{}", serde_json::to_string_pretty(&obj)?);
        return Ok(());
    }
    say!("allocator {}", kind.name());
    say!("rotor  speed (rpm)  thrust (N)");
    for i in 0..n {
        say!("{:>5}  {:>11.1}  {:>10.4}", i + 1, rpm[i], thrusts[i]);
    }
    say!("axis      demanded      achieved");
    for (k, name) in ["f (N)", "tau_x (N m)", "tau_y (N m)", "tau_z (N m)"].iter().enumerate() {
        say!("{name:<12} {:>11.6}  {:>11.6}", d[k] + 0.0, r.wrench[k] + 0.0);
    }
    match r.status {
        AllocStatus::Exact => say!("status    exact"),
        AllocStatus::Saturated { axes } => say!("status    saturated (gave way: {})", axes),
    }
    let list = |m: u8| rotors(m).iter().map(|i| i.to_string()).collect::<Vec<_>>().join(",");
    if r.rotors_at_limit != 0 {
        say!("rotors    at min: [{}], at max: [{}]", list(r.rotors_at_min), list(r.rotors_at_max));
    }
    Ok(())
}
