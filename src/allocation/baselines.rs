//! Baselines the QP is compared with: the unconstrained inverse clipped to
//! the limits, and a PX4-style sequential desaturation.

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

/// PX4-style sequential desaturation (after PX4's
/// `ControlAllocationSequentialDesaturation`, airmode off): mix roll, pitch
/// and thrust; shift along the thrust direction to get back inside the
/// limits, then along roll and pitch; add yaw and shift along the yaw
/// direction; finally clip. Roll and pitch are kept at the expense of
/// thrust, yaw is given up first.
#[derive(Debug, Clone)]
pub struct Px4Allocator {
    qp: QpData,
    inverse: SMatrix<f64, MAX_ROTORS, 4>,
}

impl Px4Allocator {
    /// The problem data.
    pub fn qp(&self) -> &QpData {
        &self.qp
    }

    /// A PX4-style allocator.
    pub fn new(geometry: &RotorGeometry, speed_min: f64, speed_max: f64) -> Result<Self, AllocationError> {
        Self::with_limits(geometry, &RotorLimits::uniform(geometry.len(), speed_min, speed_max))
    }

    /// A PX4-style allocator with limits of each rotor.
    pub fn with_limits(geometry: &RotorGeometry, limits: &RotorLimits) -> Result<Self, AllocationError> {
        let qp = QpData::with_limits(geometry, [1.0; 4], BASELINE_RHO, limits)?;
        Ok(Self { inverse: scaled_inverse(geometry, &qp), qp })
    }

    /// The gain along `dir` that brings `x` back inside the box (PX4's computeDesaturationGain).
    fn gain(&self, dir: &RotorVector, x: &RotorVector) -> f64 {
        let (mut k_min, mut k_max) = (0.0_f64, 0.0_f64);
        for i in 0..self.qp.n {
            if dir[i].abs() < 1e-12 {
                continue;
            }
            if x[i] < self.qp.lower[i] {
                let k = (self.qp.lower[i] - x[i]) / dir[i];
                k_min = k_min.min(k);
                k_max = k_max.max(k);
            }
            if x[i] > self.qp.upper[i] {
                let k = (self.qp.upper[i] - x[i]) / dir[i];
                k_min = k_min.min(k);
                k_max = k_max.max(k);
            }
        }
        k_min + k_max
    }

    /// Shift along `dir` (PX4's desaturateActuators), gain limited to `[lo, hi]`.
    /// A non-finite gain (only from arithmetic beyond any demand
    /// [`QpData::check_demand`] lets through) shifts nothing.
    fn desaturate(&self, x: &mut RotorVector, dir: &RotorVector, lo: f64, hi: f64) {
        let bounded = |k: f64, lo: f64, hi: f64| if k.is_finite() { k.max(lo).min(hi) } else { 0.0 };
        let k = bounded(self.gain(dir, x), lo, hi);
        *x += dir * k;
        let k2 = bounded(self.gain(dir, x), lo - k, hi - k);
        *x += dir * (0.5 * k2);
    }

    /// Allocate.
    pub fn allocate(&mut self, d: &Wrench) -> Result<Allocation, AllocationError> {
        self.qp.check_demand(d)?;
        let col = |k: usize| -> RotorVector { self.inverse.column(k).into_owned() };
        let (thrust, roll, pitch, yaw) = (col(0), col(1), col(2), col(3));
        let mut x = thrust * d[0] + roll * d[1] + pitch * d[2];
        // Thrust may move anywhere; roll and pitch only towards zero.
        self.desaturate(&mut x, &thrust, f64::NEG_INFINITY, f64::INFINITY);
        self.desaturate(&mut x, &(roll * d[1]), -1.0, 0.0);
        self.desaturate(&mut x, &(pitch * d[2]), -1.0, 0.0);
        self.desaturate(&mut x, &thrust, f64::NEG_INFINITY, f64::INFINITY);
        // Yaw last, only reduced.
        let yaw_part = yaw * d[3];
        x += yaw_part;
        self.desaturate(&mut x, &yaw_part, -1.0, 0.0);
        Ok(self.qp.finish(&x, d))
    }
}
