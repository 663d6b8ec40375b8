//! Allocation of a wrench *rate* through the rotor lag: what quadstep's
//! lag-aware law commands (reports/derivation.md, L4).
//!
//! With first-order rotors (`tau_m Omega_dot = k_m u - Omega`) the wrench
//! `W = M Omega^2` changes at `W_dot = M y`, `y_i = 2 Omega_i Omega_dot_i`. A
//! rotor target `Omega_t = k_m u` inside `[min_i, max_i]` is a box on `y_i`,
//! `2 Omega_i (min_i - Omega_i) / tau_m <= y_i <= 2 Omega_i (max_i -
//! Omega_i) / tau_m`, that moves with the rotor speeds. So the rate `W_dot` is
//! allocated by the same weighted least-squares problem as a wrench, in the
//! same mixer `M`, with that box: the exact solver solves it (its tables do
//! not depend on the box, [`ExactSolver::solve_scaled_within`]). Then
//! `Omega_t = Omega + tau_m y / (2 Omega)`. Rates in N/s and N m/s, speeds in
//! rad/s, time constants in s.

use crate::exact::{ExactSolver, Tables};
use crate::geometry::{RotorVector, Wrench};
use crate::problem::{AllocationError, QpData};
use crate::real::{Real, clip};

/// Below this fraction of the top speed a rotor is treated as turning at it
/// in the box and the conversion (at rest, `y = 2 Omega Omega_dot` cannot
/// spin a rotor up).
pub const SPEED_FLOOR: f64 = 1e-3;

/// A wrench rate allocated to rotor targets.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RateAllocation<T: Real = f64> {
    /// Rotor speed targets `k_m u` (rad/s), inside each rotor's limits.
    pub targets: RotorVector<T>,
    /// The rate `M y` these targets give at the current speeds (N/s, N m/s; nominal mixer).
    pub rate: Wrench<T>,
    /// The rate asked for.
    pub demanded: Wrench<T>,
    /// Whether some target sits at a limit the unconstrained solution passes (the rate is not met).
    pub saturated: bool,
}

/// The request refused before any work: a non-finite rate component, a
/// measured speed of one of the `n` rotors that is not finite and `>= 0`,
/// or `tau_m` not finite and `> 0`.
pub fn check_rate<T: Real>(
    rate: &Wrench<T>,
    speeds: &RotorVector<T>,
    n: usize,
    tau_m: T,
) -> Result<(), AllocationError> {
    for (k, axis) in ["thrust rate", "tau_x rate", "tau_y rate", "tau_z rate"].into_iter().enumerate() {
        if !rate[k].is_finite() {
            return Err(AllocationError::NonFiniteDemand { axis, value: rate[k].to_f64() });
        }
    }
    for (rotor, &s) in speeds.iter().take(n).enumerate() {
        if !(s.is_finite() && s >= T::zero()) {
            return Err(AllocationError::BadSpeed { rotor, value: s.to_f64() });
        }
    }
    if !(tau_m.is_finite() && tau_m > T::zero()) {
        return Err(AllocationError::BadTimeConstant(tau_m.to_f64()));
    }
    Ok(())
}

/// The box on the scaled rate variable `x = y / scale` at rotor speeds
/// `speeds` (rad/s) for rotors of time constant `tau_m` (s), and the speeds
/// with the floor ([`SPEED_FLOOR`]) applied: `(lo, hi, omega)`.
pub fn rate_box<T: Real>(
    qp: &QpData<T>,
    speeds: &RotorVector<T>,
    tau_m: T,
) -> (RotorVector<T>, RotorVector<T>, RotorVector<T>) {
    let (n, scale) = (qp.n, &qp.scale);
    let (lmin, lmax) = (&qp.limits.min, &qp.limits.max);
    let floor = T::of(SPEED_FLOOR) * lmax.max();
    let (two, z) = (T::of(2.0), T::zero());
    let (mut lo, mut hi, mut om) = (RotorVector::zeros(), RotorVector::zeros(), RotorVector::zeros());
    for i in 0..n {
        om[i] = speeds[i].max(floor);
        let s = scale[i];
        lo[i] = (two * om[i] * (lmin[i] - speeds[i]) / tau_m / s).min(z);
        hi[i] = (two * om[i] * (lmax[i] - speeds[i]) / tau_m / s).max(z);
        if lmin[i] == lmax[i] {
            (lo[i], hi[i]) = (z, z);
        }
    }
    (lo, hi, om)
}

/// The rotor targets of the scaled rate `x` (the unconstrained one `free`)
/// at `speeds` with the floored `omega` of [`rate_box`].
pub fn rate_targets<T: Real>(
    qp: &QpData<T>,
    rate: &Wrench<T>,
    x: &RotorVector<T>,
    free: &RotorVector<T>,
    speeds: &RotorVector<T>,
    omega: &RotorVector<T>,
    tau_m: T,
) -> RateAllocation<T> {
    let (lmin, lmax) = (&qp.limits.min, &qp.limits.max);
    let (mut targets, mut y) = (RotorVector::zeros(), RotorVector::zeros());
    let mut saturated = false;
    let tol = T::of(1e-9);
    for i in 0..qp.n {
        y[i] = x[i] * qp.scale[i];
        targets[i] = clip(speeds[i] + tau_m * y[i] / (T::of(2.0) * omega[i]), lmin[i], lmax[i]);
        saturated |= (x[i] - free[i]).abs() > tol * (T::one() + free[i].abs());
    }
    RateAllocation { targets, rate: qp.mixer * y, demanded: *rate, saturated }
}

impl<T: Real, S: Tables<T>> ExactSolver<T, S> {
    /// Allocate the wrench rate `[f_dot, tau_dot]` (N/s, N m/s) at rotor
    /// speeds `speeds` (rad/s, finite and >= 0) for rotors of time constant
    /// `tau_m` (s, > 0), each refused before any work ([`check_rate`]):
    /// this solver's least-squares problem in the box of rates the rotor
    /// limits leave ([`rate_box`]).
    pub fn allocate_rate(
        &mut self,
        rate: &Wrench<T>,
        speeds: &RotorVector<T>,
        tau_m: T,
    ) -> Result<RateAllocation<T>, AllocationError> {
        check_rate(rate, speeds, self.qp().n, tau_m)?;
        let (lo, hi, om) = rate_box(self.qp(), speeds, tau_m);
        let x = self.solve_scaled_within(rate, &lo, &hi);
        let free = self.unconstrained_scaled(rate);
        Ok(rate_targets(self.qp(), rate, &x, &free, speeds, &om, tau_m))
    }
}
