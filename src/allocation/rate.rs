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

use super::{AllocationError, Allocator, RotorVector, Wrench};

/// Below this fraction of the top speed a rotor is treated as turning at it
/// in the box and the conversion (at rest, `y = 2 Omega Omega_dot` cannot
/// spin a rotor up).
pub const SPEED_FLOOR: f64 = 1e-3;

/// A wrench rate allocated to rotor targets.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RateAllocation {
    /// Rotor speed targets `k_m u` (rad/s), inside each rotor's limits.
    pub targets: RotorVector,
    /// The rate `M y` these targets give at the current speeds (N/s, N m/s; nominal mixer).
    pub rate: Wrench,
    /// The rate asked for.
    pub demanded: Wrench,
    /// Whether some target sits at a limit the unconstrained solution passes (the rate is not met).
    pub saturated: bool,
}

impl Allocator {
    /// Allocate the wrench rate `[f_dot, tau_dot]` (N/s, N m/s) at rotor
    /// speeds `speeds` (rad/s) for rotors of time constant `tau_m` (s, > 0).
    pub fn allocate_rate(
        &mut self,
        rate: &Wrench,
        speeds: &RotorVector,
        tau_m: f64,
    ) -> Result<RateAllocation, AllocationError> {
        for (k, axis) in ["thrust rate", "tau_x rate", "tau_y rate", "tau_z rate"].into_iter().enumerate() {
            if !rate[k].is_finite() {
                return Err(AllocationError::NonFiniteDemand { axis, value: rate[k] });
            }
        }
        if !(tau_m.is_finite() && tau_m > 0.0) {
            return Err(AllocationError::Solver("a wrench rate needs a motor time constant tau_m > 0"));
        }
        let qp = self.qp();
        let (n, scale, mixer) = (qp.n, qp.scale, qp.mixer);
        let (lmin, lmax) = (qp.limits.min, qp.limits.max);
        let floor = SPEED_FLOOR * lmax.max();
        // Box on y, scaled like the QP variable (x = y / scale).
        let (mut lo, mut hi) = (RotorVector::zeros(), RotorVector::zeros());
        let mut om = RotorVector::zeros();
        for i in 0..n {
            om[i] = speeds[i].max(floor);
            let s = scale[i];
            lo[i] = (2.0 * om[i] * (lmin[i] - speeds[i]) / tau_m / s).min(0.0);
            hi[i] = (2.0 * om[i] * (lmax[i] - speeds[i]) / tau_m / s).max(0.0);
            if lmin[i] == lmax[i] {
                (lo[i], hi[i]) = (0.0, 0.0);
            }
        }
        let (x, free) = match self {
            Allocator::Exact(s) => (s.solve_scaled_within(rate, &lo, &hi), s.unconstrained_scaled(rate)),
            _ => {
                // The minimum-norm right inverse M^T (M M^T)^-1 of the nominal mixer.
                let inv = mixer.transpose()
                    * (mixer * mixer.transpose()).try_inverse().unwrap_or_else(nalgebra::Matrix4::zeros);
                let free: RotorVector = (inv * rate).component_div(&scale);
                let mut x = free;
                for i in 0..n {
                    x[i] = x[i].clamp(lo[i], hi[i]);
                }
                (x, free)
            }
        };
        let mut targets = RotorVector::zeros();
        let mut y = RotorVector::zeros();
        let mut saturated = false;
        for i in 0..n {
            y[i] = x[i] * scale[i];
            targets[i] = (speeds[i] + tau_m * y[i] / (2.0 * om[i])).clamp(lmin[i], lmax[i]);
            saturated |= (x[i] - free[i]).abs() > 1e-9 * (1.0 + free[i].abs());
        }
        Ok(RateAllocation { targets, rate: mixer * y, demanded: *rate, saturated })
    }
}
