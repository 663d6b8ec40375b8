//! The exact box-QP solver: the `f64` face of [`quadstep_alloc::exact`]
//! (primal-dual active set over precomputed reduced inverses, with an
//! exhaustive fallback that makes it exact), with a table for up to 8 rotors.

/// Exact solver of the allocation QP in `f64`, for up to 8 rotors.
pub type ExactSolver = quadstep_alloc::ExactSolver<f64>;
