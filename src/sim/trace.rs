//! Per-step samples of a run (written as CSV by `output::trace`).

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
    /// V2 of the active law at the true state (eq. 31); NaN if the law has none.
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
