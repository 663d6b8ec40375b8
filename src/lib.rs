//! quadstep: a workbench for quadrotor attitude control built on Costa & dos
//! Santos' quaternion backstepping controller.
//!
//! Modules follow the data flow of `design.md`. The model, which knows
//! nothing of any file format: [`quat`], [`plant`] (vehicle, rigid body,
//! rotors, disturbances, sensors), [`control`] (position control and the
//! attitude laws, behind the [`control::AttitudeController`] and
//! [`control::PositionControl`] traits), [`allocation`] (rotor speeds under
//! their limits) and [`sim`] (a run assembled from parts by
//! [`sim::RunBuilder`]). Above it, [`params`] reads and validates a scenario
//! file and builds the model's parts; [`study`] turns many runs into results;
//! [`report`] renders results as Markdown, CSV and SVG; [`export`] writes a law
//! with its gains as source for firmware; [`output`] writes
//! them (atomic files, report directories, traces) without ever
//! overwriting an input.
//!
//! Conventions (the paper's): quaternions are `[q1 q2 q3 q4]`, scalar last;
//! `q (x) p = Q(p) q` (eq. 3); `q_dot = -1/2 S(q) w` (eq. 4); `D(q)` maps
//! reference-frame components to body-frame components. Inertial z is up;
//! body x points at rotor 1. SI units inside; rpm and degrees at the edges.
// No unsafe code: the C ABI, the one place that needs it, is its own crate
// (bindings/c).
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod allocation;
pub mod control;
pub mod export;
pub mod output;
pub mod params;
pub mod plant;
pub mod quat;
pub mod report;
pub mod sim;
pub mod spec;
pub mod strict;
pub mod study;
#[cfg(feature = "proptest")]
pub mod testing;
pub mod units;
