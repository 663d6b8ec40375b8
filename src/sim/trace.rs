//! Per-step samples of a run (written as CSV by `report::trace`).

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

impl Sample {
    /// Every field zero (a buffer for [`super::Simulator::step_into`]).
    pub fn zero() -> Self {
        let z3 = Vector3::zeros();
        Self {
            t: 0.0,
            r: z3,
            v: z3,
            q: Quat::zeros(),
            w: z3,
            rotor: RotorVector::zeros(),
            rotor_cmd: RotorVector::zeros(),
            r_d: z3,
            q_d: Quat::zeros(),
            phi: 0.0,
            f: 0.0,
            tau: z3,
            v2: 0.0,
            saturated: false,
        }
    }
}

/// All samples of a run, in time order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Trace {
    /// One sample per control step.
    pub samples: Vec<Sample>,
}
