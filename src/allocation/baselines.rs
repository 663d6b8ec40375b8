//! Baselines the QP is compared with: the unconstrained inverse clipped to
//! the limits, and PX4's sequential desaturation (airmode off, PX4's
//! default), ported from PX4-Autopilot's
//! `ControlAllocationSequentialDesaturation.cpp`.

use super::geometry::{MAX_ROTORS, RotorGeometry, RotorVector, Wrench};
use super::problem::{Allocation, AllocationError, QpData, RotorLimits};
use nalgebra::SMatrix;

/// The baselines use the QP data only for the bounds and the status; a tiny
/// regulariser keeps it valid for more than 4 rotors (with none, QpData
/// refuses 6 or 8 rotors as having no unique optimum).
const BASELINE_RHO: f64 = 1e-9;

/// `M^+ d`, then each u_i clipped to its box: what eq. 17 (corrected) does
/// when the demand is outside the attainable set.
#[derive(Debug, Clone)]
pub struct ClipAllocator {
    qp: QpData,
    inverse: SMatrix<f64, MAX_ROTORS, 4>,
}

impl ClipAllocator {
    /// The problem data.
    pub fn qp(&self) -> &QpData {
        &self.qp
    }

    /// A clip allocator (weights only matter for the reported QP data).
    pub fn new(geometry: &RotorGeometry, speed_min: f64, speed_max: f64) -> Result<Self, AllocationError> {
        Self::with_limits(geometry, &RotorLimits::uniform(geometry.len(), speed_min, speed_max))
    }

    /// A clip allocator with limits of each rotor.
    pub fn with_limits(geometry: &RotorGeometry, limits: &RotorLimits) -> Result<Self, AllocationError> {
        let qp = QpData::with_limits(geometry, [1.0; 4], BASELINE_RHO, limits)?;
        Ok(Self { inverse: scaled_inverse(geometry, &qp), qp })
    }

    /// Allocate.
    #[inline]
    pub fn allocate(&mut self, d: &Wrench) -> Result<Allocation, AllocationError> {
        self.qp.check_demand(d)?;
        let x = self.inverse * d;
        Ok(self.qp.finish(&x, d))
    }
}

/// The pseudo-inverse in scaled variables: x = (M S)^+ d.
fn scaled_inverse(geometry: &RotorGeometry, qp: &QpData) -> SMatrix<f64, MAX_ROTORS, 4> {
    let mut inv = geometry.inverse();
    for i in 0..qp.n {
        for k in 0..4 {
            inv[(i, k)] /= qp.scale[i];
        }
    }
    inv
}

/// PX4's `computeDesaturationGain` skips an actuator whose entry in the
/// desaturation vector is below this ("weak effectiveness"), on PX4's
/// normalised mix (`ControlAllocationSequentialDesaturation.cpp`, PX4
/// `37fe2557`, src/lib/control_allocation/control_allocation/).
const PX4_WEAK_EFFECTIVENESS: f64 = 0.2;

/// PX4's `MINIMUM_YAW_MARGIN` (`ControlAllocationSequentialDesaturation.hpp`;
/// the literal `0.15f` in `mixYaw()` of older versions): the yaw pass may push
/// actuators this fraction of their range above the maximum, and the
/// reduce-only thrust pass after it takes the excess out of thrust.
const PX4_MINIMUM_YAW_MARGIN: f64 = 0.15;

/// PX4 zeroes normalised mix entries below this
/// (`ControlAllocationPseudoInverse::normalizeControlAllocationMatrix`) and
/// counts entries above it as non-zero (`updateControlAllocationMatrixScale`,
/// there in PX4's units, here relative to the column's largest entry).
const PX4_MIX_ZERO: f64 = 1e-3;

/// PX4's normalised mix in the project's scaled variables and signs.
///
/// Columns thrust, roll, pitch, yaw of `inverse` (x per N, per N m) divided by
/// PX4's `_control_allocation_scale`, entries below [`PX4_MIX_ZERO`] zeroed
/// (`ControlAllocationPseudoInverse::updateControlAllocationMatrixScale` and
/// `normalizeControlAllocationMatrix`, PX4 `0de33965`): roll and pitch share
/// `max_k sqrt(|col_k|^2 / (nnz_k / 2))`, yaw is the largest entry of PX4's
/// yaw column, thrust the mean |entry| over the rotors that have one. PX4's
/// body frame is FRD (y right, z down): its pitch, yaw and thrust_z columns
/// are the negatives of ours, which leaves every scale unchanged except yaw,
/// whose "largest entry" is minus our smallest. Returns the columns and the
/// scales; PX4's control setpoint is `c_k = scale_k d_k`, so
/// `sum_k mix_k c_k = inverse d` (up to the zeroed entries).
fn px4_mix(inverse: &SMatrix<f64, MAX_ROTORS, 4>, n: usize) -> ([RotorVector; 4], Wrench) {
    let col = |k: usize| -> RotorVector { inverse.column(k).into_owned() };
    let nonzero = |v: &RotorVector| {
        let big = v.amax();
        (0..n).filter(|&i| v[i].abs() > PX4_MIX_ZERO * big).count()
    };
    let rp_scale = |v: &RotorVector| match nonzero(v) {
        0 => 1.0,
        m => (v.norm_squared() / (m as f64 / 2.0)).sqrt(),
    };
    let (t, r, p, y) = (col(0), col(1), col(2), col(3));
    let s_rp = rp_scale(&r).max(rp_scale(&p));
    let s_yaw = -(0..n).map(|i| y[i]).fold(f64::INFINITY, f64::min);
    let s_thrust = (0..n).map(|i| t[i].abs()).sum::<f64>() / nonzero(&t).max(1) as f64;
    let mut scale = Wrench::new(s_thrust, s_rp, s_rp, s_yaw);
    let mut mix = [t, r, p, y];
    for (k, m) in mix.iter_mut().enumerate() {
        // PX4 divides only when the scale is > FLT_EPSILON; otherwise the
        // column (and so the setpoint) stays in physical units.
        if scale[k].is_nan() || scale[k] <= f64::EPSILON {
            scale[k] = 1.0;
        }
        *m /= scale[k];
        for i in 0..n {
            if m[i].abs() < PX4_MIX_ZERO {
                m[i] = 0.0;
            }
        }
    }
    (mix, scale)
}

/// PX4's sequential desaturation with `MC_AIRMODE` = 0, PX4's default
/// (`ControlAllocationSequentialDesaturation::mixAirmodeDisabled()` and
/// `mixYaw()`, PX4 `37fe2557`), followed by the clip of
/// `ControlAllocator::Run()` (`clipActuatorSetpoint()`):
///
/// 1. mix thrust, roll and pitch;
/// 2. shift along thrust to get back inside the limits, but only downwards
///    (thrust is never raised to unsaturate a rotor);
/// 3. shift along roll, then along pitch, by whatever gain PX4's
///    `computeDesaturationGain` gives (unbounded: an axis can be cut, cut
///    past zero, enlarged, or moved when it was not demanded);
/// 4. add yaw, shift along yaw against upper limits raised by 15 % of each
///    rotor's range, then shift along thrust, downwards only, to take the
///    excess out of thrust;
/// 5. clip each rotor to its box.
///
/// Variables are the project's scaled `x = Omega^2 / Omega_max^2` in
/// `[lower, upper]` (PX4's actuator setpoint in `[min, max]`); rotors have
/// zero trim in PX4, so the trim terms of the C++ vanish.
#[derive(Debug, Clone)]
pub struct Px4Allocator {
    qp: QpData,
    /// PX4's normalised `_mix` columns: thrust (entries > 0, thrust up), roll, pitch, yaw.
    mix: [RotorVector; 4],
    /// PX4's `_control_allocation_scale` per axis (thrust, roll, pitch, yaw).
    scale: Wrench,
    /// Upper limits raised by [`PX4_MINIMUM_YAW_MARGIN`] of each rotor's range (`mixYaw()`).
    upper_yaw: RotorVector,
}

impl Px4Allocator {
    /// The problem data.
    pub fn qp(&self) -> &QpData {
        &self.qp
    }

    /// A PX4 allocator.
    pub fn new(geometry: &RotorGeometry, speed_min: f64, speed_max: f64) -> Result<Self, AllocationError> {
        Self::with_limits(geometry, &RotorLimits::uniform(geometry.len(), speed_min, speed_max))
    }

    /// A PX4 allocator with limits of each rotor. A failed rotor keeps its
    /// place in the pseudo-inverse (PX4's default `CA_FAILURE_MODE` = 0).
    pub fn with_limits(geometry: &RotorGeometry, limits: &RotorLimits) -> Result<Self, AllocationError> {
        let qp = QpData::with_limits(geometry, [1.0; 4], BASELINE_RHO, limits)?;
        let (mix, scale) = px4_mix(&scaled_inverse(geometry, &qp), qp.n);
        let mut upper_yaw = qp.upper;
        for i in 0..qp.n {
            upper_yaw[i] += (qp.upper[i] - qp.lower[i]) * PX4_MINIMUM_YAW_MARGIN;
        }
        Ok(Self { qp, mix, scale, upper_yaw })
    }

    /// PX4's `computeDesaturationGain()`: over the rotors outside
    /// `[lower, upper]` whose entry in `dir` is at least
    /// [`PX4_WEAK_EFFECTIVENESS`], the gain that brings each back to its
    /// bound; returns the most negative plus the most positive of them (both
    /// starting at 0). No bounds on the result.
    fn gain(&self, dir: &RotorVector, x: &RotorVector, upper: &RotorVector) -> f64 {
        let (mut k_min, mut k_max) = (0.0_f64, 0.0_f64);
        for i in 0..self.qp.n {
            if dir[i].abs() < PX4_WEAK_EFFECTIVENESS {
                continue;
            }
            if x[i] < self.qp.lower[i] {
                let k = (self.qp.lower[i] - x[i]) / dir[i];
                k_min = k_min.min(k);
                k_max = k_max.max(k);
            }
            if x[i] > upper[i] {
                let k = (upper[i] - x[i]) / dir[i];
                k_min = k_min.min(k);
                k_max = k_max.max(k);
            }
        }
        k_min + k_max
    }

    /// PX4's `desaturateActuators()`: shift `x` along `dir` by [`Self::gain`],
    /// then by half the gain recomputed at the new point.
    ///
    /// `thrust_reduce_only` is PX4's `increase_only = true` on its thrust_z
    /// column. PX4's thrust axis points down (NED), so its column is minus
    /// ours and "only increase the NED setpoint" means "only reduce thrust":
    /// the whole step, both halves, is skipped when the gain along our
    /// (upward) thrust column is positive. The half-step is not restricted,
    /// as in PX4.
    fn desaturate(&self, x: &mut RotorVector, dir: &RotorVector, upper: &RotorVector, thrust_reduce_only: bool) {
        let k = self.gain(dir, x, upper);
        if thrust_reduce_only && k > 0.0 {
            return;
        }
        *x += dir * k;
        let k = 0.5 * self.gain(dir, x, upper);
        *x += dir * k;
    }

    /// Allocate: `mixAirmodeDisabled()`, `mixYaw()`, then the clip.
    pub fn allocate(&mut self, d: &Wrench) -> Result<Allocation, AllocationError> {
        self.qp.check_demand(d)?;
        // PX4's control setpoint in its normalised units.
        let c = d.component_mul(&self.scale);
        let [t, r, p, y] = &self.mix;
        let upper = &self.qp.upper;
        // mixAirmodeDisabled(): mix without yaw ...
        let mut x = t * c[0] + r * c[1] + p * c[2];
        // ... "only reduce thrust" ...
        self.desaturate(&mut x, t, upper, true);
        // ... "reduce roll/pitch acceleration if needed to unsaturate".
        self.desaturate(&mut x, r, upper, false);
        self.desaturate(&mut x, p, upper, false);
        // mixYaw(): add yaw; desaturate along yaw against the raised upper
        // limits; then reduce thrust only.
        x += y * c[3];
        self.desaturate(&mut x, y, &self.upper_yaw, false);
        self.desaturate(&mut x, t, upper, true);
        // ControlAllocator::Run() -> clipActuatorSetpoint(): finish clamps to [lower, upper].
        Ok(self.qp.finish(&x, d))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::allocation::{Rotor, Spin};
    use nalgebra::Vector3;

    /// PX4's own unit tests of airmode-disabled desaturation
    /// (`ControlAllocationSequentialDesaturationTest.cpp`), with PX4's test
    /// quadrotor written in this crate's convention: FRD to body axes with y
    /// left and z up, PX4's `KM > 0` (torque along +z down) is `Ccw`, speed
    /// limits [0, 1] so that x = u; PX4's setpoint (roll, pitch, yaw, thrust
    /// z) maps to `[f, tau] = [-T_z, roll, -pitch, -yaw]`.
    #[test]
    fn px4_gtests_airmode_disabled() {
        let r = |x: f64, y: f64, spin| Rotor { position: Vector3::new(x, y, 0.0), spin, k_f: 1.0, k_tau: 0.05 };
        let g = RotorGeometry::new(&[
            r(1.0, -1.0, Spin::Ccw),
            r(-1.0, 1.0, Spin::Ccw),
            r(1.0, 1.0, Spin::Cw),
            r(-1.0, -1.0, Spin::Cw),
        ])
        .unwrap();
        let mut a = Px4Allocator::new(&g, 0.0, 1.0).unwrap();
        let cases: [([f64; 4], [f64; 4]); 4] = [
            // AirmodeDisabledReducedThrustAndYaw: yaw 1 at thrust 0.8 per motor.
            ([3.2, 0.0, 0.0, -1.0], [1.0, 1.0, 0.3, 0.3]),
            ([3.0, 0.0, -2.0, 0.0], [1.0, 0.0, 1.0, 0.0]),
            ([0.75, 0.0, -0.1, 0.0], [0.2125, 0.1625, 0.2125, 0.1625]),
            ([0.75, 0.0, 0.0, -0.25], [0.375, 0.375, 0.0, 0.0]),
        ];
        for (d, want) in cases {
            let out = a.allocate(&Wrench::from(d)).unwrap();
            for (i, e) in want.iter().enumerate() {
                assert!((out.u[i] - e).abs() < 1e-9, "demand {d:?}: u = {:?}, PX4 gives {want:?}", out.u);
            }
        }
    }
}
