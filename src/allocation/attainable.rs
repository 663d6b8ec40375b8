//! What a vehicle can still do, as its allocator delivers it: for a rotor
//! layout, weights and per-rotor limits (a failed rotor at `[0, 0]`), the
//! largest thrust at zero torque and, at a given thrust, the torque range on
//! each axis, plus which axes give way when hover is asked for.
//!
//! Each figure is what the allocator returns for a demand beyond reach on
//! one axis (10 times that axis' full scale) with the others held at hover:
//! the best the weighted least-squares QP can do in its priority order, not
//! the boundary of the attainable set along the axis alone. With the torque
//! bounds ([`TorqueBounds::ZeroToDemand`]) the other torque axes stay at
//! zero, so each range is that of the axis alone at zero torque on the others.

use super::exact::ExactSolver;
use super::geometry::{RotorGeometry, Wrench};
use super::problem::{AllocationError, Axes, QpData, RotorLimits, TorqueBounds};

/// Ranges of one layout under one set of limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttainableRanges {
    /// Thrust delivered for a thrust demand beyond reach with zero torque
    /// demanded (N); the torques delivered with it need not be zero.
    pub thrust_max: f64,
    /// Roll torque delivered at the hover thrust, lowest and highest (N m).
    pub roll: (f64, f64),
    /// Pitch torque, lowest and highest (N m).
    pub pitch: (f64, f64),
    /// Yaw torque, lowest and highest (N m).
    pub yaw: (f64, f64),
    /// The axes that give way when exactly hover (`thrust`, zero torque) is demanded.
    pub hover_gives_way: Axes,
}

/// The ranges for `geometry` with `weights`, regulariser `rho`, `limits` and
/// torque `bounds`, at hover thrust `thrust` (N).
pub fn ranges(
    geometry: &RotorGeometry,
    weights: [f64; 4],
    rho: f64,
    limits: &RotorLimits,
    bounds: TorqueBounds,
    thrust: f64,
) -> Result<AttainableRanges, AllocationError> {
    let mut solver =
        ExactSolver::from_qp(QpData::with_limits(geometry, weights, rho, limits)?.with_torque_bounds(bounds))?;
    let scale = solver.qp().axis_scale;
    let mut along = |axis: usize, sign: f64| -> Result<f64, AllocationError> {
        let mut d = Wrench::new(thrust, 0.0, 0.0, 0.0);
        d[axis] = if axis == 0 { 10.0 * scale[0] } else { sign * 10.0 * scale[axis] };
        Ok(solver.allocate(&d)?.wrench[axis])
    };
    let thrust_max = along(0, 1.0)?;
    let roll = (along(1, -1.0)?, along(1, 1.0)?);
    let pitch = (along(2, -1.0)?, along(2, 1.0)?);
    let yaw = (along(3, -1.0)?, along(3, 1.0)?);
    let hover = solver.allocate(&Wrench::new(thrust, 0.0, 0.0, 0.0))?;
    Ok(AttainableRanges { thrust_max, roll, pitch, yaw, hover_gives_way: hover.gave_way() })
}
