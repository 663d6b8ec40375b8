//! Rotor allocation for flight firmware and for the quadstep workbench:
//! `no_std`, no heap, no panics, fixed-size types, over `f32` or `f64`.
//!
//! From a demanded body wrench `[f, tau_x, tau_y, tau_z]` (N, N m, body axes)
//! to rotor speeds (rad/s) inside each rotor's limits, by the box-constrained
//! weighted least-squares QP of [`problem`] solved exactly by [`ExactSolver`].
//! Every solve reports its saturation status: per axis the demanded and the
//! achieved value and whether it gave way, and which rotors sit at which limit.
//!
//! Precision: construction (the mixing matrix, the QP, the solver's tables)
//! is always computed in `f64` and rounded once to the working type, so an
//! `f32` solver differs from the `f64` one only by the rounding of the
//! per-solve arithmetic. The per-solve path runs entirely in the working type.
//! See [`Real`] for the tolerances each type uses.
//!
//! ```
//! use quadstep_alloc::{ArraySolver, RotorGeometry, RotorLimits, Wrench, AllocStatus};
//! // The paper's + quadrotor in f32, with a table for 4 rotors (2^4 entries, 8.3 KiB in all, no heap).
//! let g = RotorGeometry::<f32>::plus(0.277, 1.57e-5, 7.6e-6)?;
//! let limits = RotorLimits::uniform(4, 0.0, 733.0);
//! let mut s = ArraySolver::<f32, 16>::with_limits(&g, [10.0, 100.0, 100.0, 1.0], 0.0, &limits)?;
//! let a = s.allocate(&Wrench::new(11.772, 0.1, 0.0, 0.0))?;
//! assert_eq!(a.status, AllocStatus::Exact);
//! # Ok::<(), quadstep_alloc::Error>(())
//! ```
#![cfg_attr(not(test), no_std)]
#![forbid(unsafe_code)]
#![warn(missing_docs)]

#[cfg(feature = "alloc")]
extern crate alloc;

pub mod exact;
pub mod geometry;
pub mod problem;
pub mod rate;
pub mod real;

#[cfg(feature = "alloc")]
pub use exact::VecSolver;
pub use exact::{ArraySolver, DUAL_CONSTRAINTS, DualTables, Entry, ExactSolver, Tables};
pub use geometry::{GeometryError, MAX_ROTORS, MixerMatrix, Rotor, RotorGeometry, RotorVector, Spin, Wrench};
pub use problem::{
    AllocStatus, Allocation, AllocationError, Axes, DEMAND_LIMIT, QpData, RotorLimits, RotorMatrix, TorqueBounds,
};
pub use rate::RateAllocation;
pub use real::Real;

/// Either error of this crate, for code that builds a geometry and a solver in one go.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// The rotor geometry was refused.
    #[error(transparent)]
    Geometry(#[from] GeometryError),
    /// The allocation settings or a demand were refused.
    #[error(transparent)]
    Allocation(#[from] AllocationError),
}
