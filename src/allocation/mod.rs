//! Rotor-speed allocation: from a demanded total thrust `f` (N) and body
//! torque `tau_b` (N m) to rotor speeds inside their limits.
//!
//! The problem ([`problem`]) is a box-constrained weighted least-squares QP in
//! `u = Omega^2` (squared rotor speeds), by default with each torque axis
//! bounded between zero and its demand ([`TorqueBounds::ZeroToDemand`]: an
//! axis that gives way is never reversed or enlarged; `exact`), or without
//! those bounds (`exact-wls`). Each has two solvers that return the same
//! optimum: the exact active-set solver ([`ExactSolver`], for flight code)
//! and clarabel ([`ClarabelSolver`], the reference). Two baselines show what
//! the QP buys: [`ClipAllocator`] and [`Px4Allocator`].
//!
//! ```
//! use quadstep::allocation::{Allocator, AllocatorKind, RotorGeometry, Wrench, AllocStatus};
//! // The paper's + layout: l = 0.277 m, k_f = 1.57e-5 N s^2, k_tau = 7.6e-6 N m s^2.
//! let geometry = RotorGeometry::plus(0.277, 1.57e-5, 7.6e-6)?;
//! let rpm = std::f64::consts::PI / 30.0;
//! let mut alloc = Allocator::new(AllocatorKind::Exact, &geometry, [10.0, 100.0, 100.0, 1.0], 1e-9, 0.0, 7000.0 * rpm)?;
//! // Hover thrust with a small roll torque: attainable, so met exactly.
//! let a = alloc.allocate(&Wrench::new(11.772, 0.1, 0.0, 0.0))?;
//! assert_eq!(a.status, AllocStatus::Exact);
//! assert!((a.wrench[1] - 0.1).abs() < 1e-6);
//! // Far beyond the rotors: saturated, and every speed stays inside 0..7000 rpm.
//! let a = alloc.allocate(&Wrench::new(40.0, 0.0, 0.0, 1.0))?;
//! assert!(matches!(a.status, AllocStatus::Saturated { .. }));
//! assert!(a.speeds.iter().all(|&w| (0.0..=7000.0 * rpm).contains(&w)));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod attainable;
pub mod baselines;
pub mod exact;
pub mod geometry;
pub mod problem;
pub mod qp;
pub mod rate;

use serde::{Deserialize, Serialize};

pub use attainable::{AttainableRanges, ranges};
pub use baselines::{ClipAllocator, Px4Allocator};
pub use exact::ExactSolver;
pub use geometry::{MAX_ROTORS, Rotor, RotorGeometry, RotorVector, Spin, Wrench};
pub use problem::{AXIS_TOLERANCE, AllocStatus, Allocation, AllocationError, Axes, QpData, RotorLimits, TorqueBounds};
pub use qp::ClarabelSolver;
pub use rate::RateAllocation;

/// The standard demand set of `reports/allocation.md` and the allocation
/// benchmark, for the paper's vehicle (hover thrust 11.77 N, all rotors at
/// 7000 rpm give 33.8 N; roll or pitch torque saturates near 2.3 N m): six
/// sweeps from hover towards and beyond the limits, eight points each.
pub fn standard_demands() -> Vec<Wrench> {
    let hover = 11.772;
    let sweeps: [(Wrench, Wrench); 6] = [
        (Wrench::new(hover, 0.0, 0.0, 0.0), Wrench::new(0.0, 4.0, 0.0, 0.0)),
        (Wrench::new(hover, 0.0, 0.0, 0.0), Wrench::new(0.0, 0.0, 0.0, 12.0)),
        (Wrench::new(hover, 0.0, 0.0, 0.0), Wrench::new(30.0, 0.0, 0.0, 0.0)),
        (Wrench::new(hover, 0.0, 0.0, 0.0), Wrench::new(0.0, 2.5, 2.5, 0.0)),
        (Wrench::new(hover, 0.0, 0.0, 0.0), Wrench::new(20.0, 2.0, 0.0, 4.0)),
        (Wrench::new(3.0, 0.0, 0.0, 0.0), Wrench::new(0.0, 1.5, -1.5, 3.0)),
    ];
    let mut out = Vec::new();
    for (base, dir) in sweeps {
        for k in 0..8 {
            out.push(base + dir * (k as f64 / 7.0));
        }
    }
    out
}

/// Allocator choice.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum AllocatorKind {
    /// The default: the weighted least-squares QP with each torque axis
    /// bounded between zero and its demand (never reversed, never
    /// enlarged: `TorqueBounds::ZeroToDemand`), exact active-set solver.
    Exact,
    /// The same bounded QP solved by clarabel (the reference of `exact`).
    Clarabel,
    /// The box-constrained weighted least-squares QP without the torque
    /// bounds (the default before 0.2), exact active-set solver: an axis
    /// that gives way may be reversed or enlarged to buy another.
    ExactWls,
    /// The unbounded QP solved by clarabel (the reference of `exact-wls`).
    ClarabelWls,
    /// The exact inverse clipped to the speed limits.
    Clip,
    /// PX4-style sequential desaturation.
    Px4,
}

impl AllocatorKind {
    /// Every allocator.
    pub const ALL: [AllocatorKind; 6] = [
        AllocatorKind::Exact,
        AllocatorKind::Clarabel,
        AllocatorKind::ExactWls,
        AllocatorKind::ClarabelWls,
        AllocatorKind::Clip,
        AllocatorKind::Px4,
    ];

    /// The name used in configs, on the CLI and in reports.
    pub fn name(self) -> &'static str {
        match self {
            AllocatorKind::Exact => "exact",
            AllocatorKind::Clarabel => "clarabel",
            AllocatorKind::ExactWls => "exact-wls",
            AllocatorKind::ClarabelWls => "clarabel-wls",
            AllocatorKind::Clip => "clip",
            AllocatorKind::Px4 => "px4",
        }
    }

    /// The torque bounds of the QP allocators (unbounded for the others,
    /// whose QP data only carry limits and status).
    pub fn torque_bounds(self) -> TorqueBounds {
        match self {
            AllocatorKind::Exact | AllocatorKind::Clarabel => TorqueBounds::ZeroToDemand,
            _ => TorqueBounds::Unbounded,
        }
    }

    /// Whether this allocator claims never to reverse or enlarge a torque
    /// axis that gives way (`tests/allocation_sign.rs` checks the claim).
    pub fn preserves_torque_signs(self) -> bool {
        self.torque_bounds() == TorqueBounds::ZeroToDemand
    }
}

impl std::str::FromStr for AllocatorKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        AllocatorKind::ALL.into_iter().find(|a| a.name() == s).ok_or_else(|| {
            format!("unknown allocator {s:?}; allowed: exact, clarabel, exact-wls, clarabel-wls, clip, px4")
        })
    }
}

/// Allocation settings: which allocator and the QP's weights.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AllocationParams {
    /// Which allocator the simulator uses.
    pub allocator: AllocatorKind,
    /// Priority weights `[thrust, roll, pitch, yaw]` of the wrench error, all > 0.
    pub weights: [f64; 4],
    /// Relative Tikhonov regulariser rho (>= 0).
    pub regularization: f64,
}

impl Default for AllocationParams {
    /// The exact solver with roll and pitch over thrust over yaw
    /// (`[10, 100, 100, 1]`) and rho = 1e-9, the paper scenario's choice.
    fn default() -> Self {
        Self { allocator: AllocatorKind::Exact, weights: [10.0, 100.0, 100.0, 1.0], regularization: 1e-9 }
    }
}

/// What the simulator asks of an allocator: [`Allocator`] (every Rust
/// allocator), or one flown in the loop from outside, such as an exported
/// controller's C allocator (`tests/export.rs`). Static dispatch: the
/// simulator is generic over it.
pub trait Allocate {
    /// The problem data: the nominal mixer the simulator computes the
    /// rotors' produced wrench with, and the limits.
    fn qp(&self) -> &QpData;
    /// Allocate the demand `[f, tau_x, tau_y, tau_z]` (N, N m, body).
    fn allocate(&mut self, d: &Wrench) -> Result<Allocation, AllocationError>;
    /// Allocate the wrench rate `[f_dot, tau_dot]` (N/s, N m/s) at rotor
    /// speeds `speeds` (rad/s, finite and >= 0) for rotors of time constant
    /// `tau_m` (s, > 0), refusing a non-finite rate, a bad speed or `tau_m`.
    fn allocate_rate(
        &mut self,
        rate: &Wrench,
        speeds: &RotorVector,
        tau_m: f64,
    ) -> Result<RateAllocation, AllocationError>;
}

impl Allocate for Allocator {
    #[inline]
    fn qp(&self) -> &QpData {
        Allocator::qp(self)
    }

    #[inline]
    fn allocate(&mut self, d: &Wrench) -> Result<Allocation, AllocationError> {
        Allocator::allocate(self, d)
    }

    #[inline]
    fn allocate_rate(
        &mut self,
        rate: &Wrench,
        speeds: &RotorVector,
        tau_m: f64,
    ) -> Result<RateAllocation, AllocationError> {
        Allocator::allocate_rate(self, rate, speeds, tau_m)
    }
}

/// Any of the allocators, chosen at run time. One lives in each simulator,
/// so its size (the exact solver's, a few KiB) is not worth a box and the
/// pointer it would put on the allocation path.
#[derive(Debug)]
#[allow(clippy::large_enum_variant)]
pub enum Allocator {
    /// Exact active-set QP solver.
    Exact(ExactSolver),
    /// clarabel QP solver.
    Clarabel(Box<ClarabelSolver>),
    /// Clipped inverse.
    Clip(ClipAllocator),
    /// PX4-style sequential desaturation.
    Px4(Px4Allocator),
}

impl Allocator {
    /// Build the chosen allocator for `geometry`, weights `[thrust, roll,
    /// pitch, yaw]`, relative regulariser and speed limits (rad/s).
    pub fn new(
        kind: AllocatorKind,
        geometry: &RotorGeometry,
        weights: [f64; 4],
        rho: f64,
        speed_min: f64,
        speed_max: f64,
    ) -> Result<Self, AllocationError> {
        let qp = QpData::new(geometry, weights, rho, speed_min, speed_max)?;
        Self::with_limits(kind, geometry, weights, rho, &qp.limits)
    }

    /// The chosen allocator with limits of each rotor (rad/s; a failed rotor
    /// at `[0, 0]`).
    pub fn with_limits(
        kind: AllocatorKind,
        geometry: &RotorGeometry,
        weights: [f64; 4],
        rho: f64,
        limits: &RotorLimits,
    ) -> Result<Self, AllocationError> {
        let qp = || -> Result<QpData, AllocationError> {
            Ok(QpData::with_limits(geometry, weights, rho, limits)?.with_torque_bounds(kind.torque_bounds()))
        };
        Ok(match kind {
            AllocatorKind::Exact | AllocatorKind::ExactWls => Self::Exact(ExactSolver::from_qp(qp()?)?),
            AllocatorKind::Clarabel | AllocatorKind::ClarabelWls => {
                Self::Clarabel(Box::new(ClarabelSolver::from_qp(qp()?)?))
            }
            AllocatorKind::Clip => Self::Clip(ClipAllocator::with_limits(geometry, limits)?),
            AllocatorKind::Px4 => Self::Px4(Px4Allocator::with_limits(geometry, limits)?),
        })
    }

    /// Build the allocator `p` chooses for `geometry` and speed limits (rad/s).
    pub fn from_params(
        p: &AllocationParams,
        geometry: &RotorGeometry,
        speed_min: f64,
        speed_max: f64,
    ) -> Result<Self, AllocationError> {
        Self::new(p.allocator, geometry, p.weights, p.regularization, speed_min, speed_max)
    }

    /// The problem data (mixer, weights, scales, limits).
    pub fn qp(&self) -> &QpData {
        match self {
            Self::Exact(s) => s.qp(),
            Self::Clarabel(s) => s.qp(),
            Self::Clip(s) => s.qp(),
            Self::Px4(s) => s.qp(),
        }
    }

    /// Allocate the demand `[f, tau_x, tau_y, tau_z]` (N, N m, body).
    #[inline]
    pub fn allocate(&mut self, d: &Wrench) -> Result<Allocation, AllocationError> {
        match self {
            Self::Exact(s) => s.allocate(d),
            Self::Clarabel(s) => s.allocate(d),
            Self::Clip(s) => s.allocate(d),
            Self::Px4(s) => s.allocate(d),
        }
    }
}
