//! The allocation QP shared by every solver.
//!
//! Variables `u_i = Omega_i^2` (rad^2/s^2, `Omega_i` the speed of rotor `i`),
//! because the wrench is linear in them (`[f; tau] = M u`,
//! [`super::geometry`]). Each is boxed by the speed limits,
//! `Omega_min^2 <= u_i <= Omega_max^2`. The objective is the weighted least-squares
//! wrench error with a small Tikhonov term that makes the optimum unique
//! (weighted least squares with priorities by weight, as in Härkegård,
//! "Efficient active set algorithms for solving constrained least squares
//! problems in aircraft control allocation", CDC 2002):
//!
//! ```text
//! minimise  1/2 (M u - d)^T W (M u - d) + 1/2 rho c |x|^2,   x = u / Omega_max^2
//! subject to Omega_min^2 <= u <= Omega_max^2
//! ```
//!
//! `W = diag(weights)` = `diag(W_f, W_x, W_y, W_z)` (only the weights are
//! called `W` here; `d` is the demanded wrench) with the default priority roll = pitch >
//! thrust > yaw (100, 100, 10, 1: attitude is what keeps the vehicle flying,
//! yaw authority is the cheapest to give up). `rho` is the configured
//! regularisation, relative: `c` is the mean diagonal of the scaled Hessian,
//! so `rho = 1e-9` moves the optimum by about 1e-9 of full scale.
//!
//! The default allocator (`exact`) adds the torque bounds
//! `min(0, d_k) <= (M u)_k <= max(0, d_k)` for roll, pitch and yaw
//! ([`TorqueBounds::ZeroToDemand`]; the crate `quadstep-alloc` states why).
//!
//! Solvers work in the scaled variable `x in [x_lo, 1]`, with the objective
//! divided by `c`, so the Hessian `H` has unit mean diagonal: that keeps the
//! interior-point reference well conditioned and the KKT residual meaningful.

pub use quadstep_alloc::problem::{AllocStatus, AllocationError, Axes, DEMAND_LIMIT, TorqueBounds};

/// 8 x 8 matrix over the rotor variables.
pub type RotorMatrix = quadstep_alloc::RotorMatrix<f64>;
/// Result of one allocation with its saturation status, in `f64`.
pub type Allocation = quadstep_alloc::Allocation<f64>;
/// Validated data of the scaled QP, in `f64`.
pub type QpData = quadstep_alloc::QpData<f64>;
/// Speed limits of each rotor (rad/s), in `f64`.
pub type RotorLimits = quadstep_alloc::RotorLimits<f64>;

/// Allowed wrench mismatch, relative to the axis full scale, before an axis counts as given way (f64).
pub const AXIS_TOLERANCE: f64 = <f64 as quadstep_alloc::Real>::AXIS_TOLERANCE;
