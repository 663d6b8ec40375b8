//! Allocation of a wrench *rate* through the rotor lag: what the lag-aware
//! law commands (reports/derivation.md, L4).
//!
//! With first-order rotors (eq. 16, `tau_m Omega_dot = k_m u - Omega`) the
//! wrench `W = M Omega^2` changes at `W_dot = M y`, `y_i = 2 Omega_i
//! Omega_dot_i`. A rotor target `Omega_t = k_m u` inside `[min_i, max_i]` is a
//! box on `y_i`, `2 Omega_i (min_i - Omega_i) / tau_m <= y_i <= 2 Omega_i
//! (max_i - Omega_i) / tau_m`, that moves with the rotor speeds. So the rate
//! `W_dot` is allocated by the same weighted least-squares problem as a
//! wrench, in the same mixer `M`, with that box: the exact solver solves it
//! (its tables do not depend on the box); the other allocators clip the
//! pseudo-inverse to the box. Then `Omega_t = Omega + tau_m y / (2 Omega)`.
//!
//! The exact solver's allocation, the box and the conversion to targets are
//! quadstep-alloc's (`quadstep_alloc::rate`, generic and no_std, so that the
//! Rust export carries the same code); the other allocators clip the
//! pseudo-inverse to that box here.

use super::{AllocationError, Allocator, RotorVector, Wrench};
pub use quadstep_alloc::rate::{RateAllocation, SPEED_FLOOR};
use quadstep_alloc::rate::{check_rate, rate_box, rate_targets};

impl Allocator {
    /// Allocate the wrench rate `[f_dot, tau_dot]` (N/s, N m/s) at rotor
    /// speeds `speeds` (rad/s, finite and >= 0) for rotors of time constant
    /// `tau_m` (s, > 0); a non-finite rate, a bad speed or `tau_m` is
    /// refused before any work (`quadstep_alloc::rate::check_rate`).
    pub fn allocate_rate(
        &mut self,
        rate: &Wrench,
        speeds: &RotorVector,
        tau_m: f64,
    ) -> Result<RateAllocation, AllocationError> {
        if let Allocator::Exact(s) = self {
            return s.allocate_rate(rate, speeds, tau_m);
        }
        check_rate(rate, speeds, self.qp().n, tau_m)?;
        let qp = self.qp();
        let (n, scale, mixer) = (qp.n, qp.scale, qp.mixer);
        let (lo, hi, om) = rate_box(qp, speeds, tau_m);
        // The minimum-norm right inverse M^T (M M^T)^-1 of the nominal mixer.
        let inv =
            mixer.transpose() * (mixer * mixer.transpose()).try_inverse().unwrap_or_else(nalgebra::Matrix4::zeros);
        let free: RotorVector = (inv * rate).component_div(&scale);
        let mut x = free;
        for i in 0..n {
            x[i] = x[i].clamp(lo[i], hi[i]);
        }
        Ok(rate_targets(qp, rate, &x, &free, speeds, &om, tau_m))
    }
}
