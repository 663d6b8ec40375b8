//! The exact box-QP solver: the `f64` face of [`quadstep_alloc::exact`]
//! (primal-dual active set over precomputed reduced inverses, with an
//! exhaustive fallback that makes it exact), its table on the heap and sized
//! for the rotor count (12 KiB for a quadrotor, 192 KiB for an octocopter).

/// Exact solver of the allocation QP in `f64`, any rotor count up to 8.
pub type ExactSolver = quadstep_alloc::VecSolver<f64>;
