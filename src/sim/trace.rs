//! Per-step samples of a run, and a CSV writer for them.

use std::io::Write;

use nalgebra::Vector3;

use crate::allocation::RotorVector;
use crate::quat::Quat;

/// One control step's sample (at the start of the step, after control).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Time (s).
    pub t: f64,
    /// Position (inertial, m).
    pub r: Vector3<f64>,
    /// Velocity (inertial, m/s).
    pub v: Vector3<f64>,
    /// True attitude q_b.
    pub q: Quat,
    /// True body rate (rad/s).
    pub w: Vector3<f64>,
    /// True rotor speeds (rad/s).
    pub rotor: RotorVector,
    /// Commanded rotor speeds (rad/s).
    pub rotor_cmd: RotorVector,
    /// Reference position r_d (m).
    pub r_d: Vector3<f64>,
    /// Desired attitude q_d (sign chosen).
    pub q_d: Quat,
    /// Phi between desired and true attitude (rad), eq. 7.
    pub phi: f64,
    /// Commanded total thrust (N).
    pub f: f64,
    /// Commanded body torque (N m).
    pub tau: Vector3<f64>,
    /// V2 of the active law at the true state (eq. 31).
    pub v2: f64,
    /// The allocator could not meet the demand.
    pub saturated: bool,
}

/// All samples of a run, in time order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Trace {
    /// One sample per control step.
    pub samples: Vec<Sample>,
}

/// Header of the CSV written by [`write_csv_row`].
pub fn csv_header(n_rotors: usize) -> String {
    let mut h = String::from(
        "t,rx,ry,rz,vx,vy,vz,q1,q2,q3,q4,wx,wy,wz,rdx,rdy,rdz,qd1,qd2,qd3,qd4,phi_deg,f,taux,tauy,tauz,v2,saturated",
    );
    for i in 1..=n_rotors {
        h.push_str(&format!(",rotor{i}_rpm"));
    }
    for i in 1..=n_rotors {
        h.push_str(&format!(",rotor{i}_cmd_rpm"));
    }
    h
}

/// One CSV row (SI except Phi in degrees and rotor speeds in rpm).
pub fn write_csv_row<W: Write>(out: &mut W, s: &Sample, n_rotors: usize) -> std::io::Result<()> {
    write!(
        out,
        "{:.4},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.8},{:.8},{:.8},{:.8},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.8},{:.8},{:.8},{:.8},{:.6},{:.6},{:.6e},{:.6e},{:.6e},{:.6e},{}",
        s.t,
        s.r.x,
        s.r.y,
        s.r.z,
        s.v.x,
        s.v.y,
        s.v.z,
        s.q[0],
        s.q[1],
        s.q[2],
        s.q[3],
        s.w.x,
        s.w.y,
        s.w.z,
        s.r_d.x,
        s.r_d.y,
        s.r_d.z,
        s.q_d[0],
        s.q_d[1],
        s.q_d[2],
        s.q_d[3],
        s.phi.to_degrees(),
        s.f,
        s.tau.x,
        s.tau.y,
        s.tau.z,
        s.v2,
        u8::from(s.saturated)
    )?;
    let rpm = 30.0 / std::f64::consts::PI;
    for i in 0..n_rotors {
        write!(out, ",{:.2}", s.rotor[i] * rpm)?;
    }
    for i in 0..n_rotors {
        write!(out, ",{:.2}", s.rotor_cmd[i] * rpm)?;
    }
    writeln!(out)
}
