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
//! Solvers work in the scaled variable `x in [x_lo, 1]`, with the objective
//! divided by `c`, so the Hessian `H` has unit mean diagonal: that keeps the
//! interior-point reference well conditioned and the KKT residual meaningful.

use nalgebra::SMatrix;
use thiserror::Error;

use super::geometry::{MAX_ROTORS, MixerMatrix, RotorGeometry, RotorVector, Wrench};

/// 8 x 8 matrix over the rotor variables.
pub type RotorMatrix = SMatrix<f64, MAX_ROTORS, MAX_ROTORS>;

/// Why an allocation request was refused.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum AllocationError {
    /// A demanded component is NaN or infinite.
    #[error("demand {axis} = {value} is not allowed: a finite number")]
    NonFiniteDemand {
        /// "thrust", "tau_x", "tau_y" or "tau_z".
        axis: &'static str,
        /// The value given.
        value: f64,
    },
    /// A demanded component is beyond any vehicle's reach.
    #[error(
        "demand {axis} = {value:e} is not allowed: at most {limit:e} in magnitude ({}x what all rotors at full speed give on that axis)",
        DEMAND_LIMIT
    )]
    DemandTooLarge {
        /// "thrust", "tau_x", "tau_y" or "tau_z".
        axis: &'static str,
        /// The value given.
        value: f64,
        /// The largest magnitude allowed.
        limit: f64,
    },
    /// Negative total thrust.
    #[error("demand thrust = {0} N is not allowed: thrust must be >= 0 (rotors only push)")]
    NegativeThrust(f64),
    /// A weight is not finite and positive.
    #[error("weight_{axis} = {value} is not allowed: a finite number > 0")]
    BadWeight {
        /// Axis name.
        axis: &'static str,
        /// The value given.
        value: f64,
    },
    /// The regulariser is out of range.
    #[error("regularization = {0} is not allowed: a finite number in [0, 1e-2]")]
    BadRegularization(f64),
    /// Speed limits are unusable.
    #[error(
        "speed limits [{min}, {max}] rad/s are not allowed: need 0 <= min < max, finite (per rotor: 0 <= min <= max, a failed rotor [0, 0], one limit per rotor, some rotor able to turn)"
    )]
    BadLimits {
        /// Lowest speed.
        min: f64,
        /// Highest speed.
        max: f64,
    },
    /// The QP has no unique optimum (more than 4 rotors and no regulariser).
    #[error(
        "regularization = {rho} leaves the allocation of {n} rotors without a unique optimum: use a value > 0 (e.g. 1e-9)"
    )]
    NotUnique {
        /// Rotors.
        n: usize,
        /// The regulariser given.
        rho: f64,
    },
    /// The reference solver did not converge.
    #[error("clarabel stopped with status {0}")]
    Solver(String),
}

/// Which wrench axes could not be met.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct Axes {
    /// Total thrust.
    pub thrust: bool,
    /// Roll torque tau_x.
    pub roll: bool,
    /// Pitch torque tau_y.
    pub pitch: bool,
    /// Yaw torque tau_z.
    pub yaw: bool,
}

impl Axes {
    /// Names of the axes that gave way, comma separated.
    pub fn names(&self) -> String {
        let mut v = Vec::new();
        for (b, n) in [(self.thrust, "thrust"), (self.roll, "roll"), (self.pitch, "pitch"), (self.yaw, "yaw")] {
            if b {
                v.push(n);
            }
        }
        v.join(",")
    }
}

/// Outcome of one allocation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(tag = "status", rename_all = "lowercase")]
pub enum AllocStatus {
    /// The demanded wrench is met (to 1e-6 of each axis' full scale).
    Exact,
    /// Some rotors sit at a limit and these axes gave way.
    Saturated {
        /// The axes that gave way.
        axes: Axes,
    },
}

/// Result of one allocation, with its saturation status: per wrench axis
/// the demanded and the achieved value and whether it gave way, and which
/// rotors sit at which limit (what a rate controller needs to stop
/// integrating on the axes that gave way).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Allocation {
    /// Commanded rotor speeds (rad/s), inside each rotor's limits.
    pub speeds: RotorVector,
    /// The QP variable u = Omega^2, squared rotor speeds (rad^2/s^2).
    pub u: RotorVector,
    /// The demanded wrench `[f, tau_x, tau_y, tau_z]` (N, N m).
    pub demanded: Wrench,
    /// The wrench these speeds produce with the nominal geometry.
    pub wrench: Wrench,
    /// Exact, or saturated with the axes that gave way.
    pub status: AllocStatus,
    /// Rotors at a speed limit (bit i = rotor i + 1): `rotors_at_min | rotors_at_max`.
    pub rotors_at_limit: u8,
    /// Rotors at their lowest speed (a failed rotor is at both).
    pub rotors_at_min: u8,
    /// Rotors at their highest speed.
    pub rotors_at_max: u8,
}

impl Allocation {
    /// The axes that gave way (none when exact).
    pub fn gave_way(&self) -> Axes {
        match self.status {
            AllocStatus::Exact => Axes::default(),
            AllocStatus::Saturated { axes } => axes,
        }
    }
}

/// Validated data of the scaled QP (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct QpData {
    /// Number of rotors.
    pub n: usize,
    /// Nominal mixing matrix M.
    pub mixer: MixerMatrix,
    /// Wrench weights W.
    pub weights: [f64; 4],
    /// Scale of each variable: u_i = scale_i x_i (= Omega_max^2).
    pub scale: RotorVector,
    /// Lower bound of x (Omega_min^2 / Omega_max^2); entries past n are 0.
    pub lower: RotorVector,
    /// Upper bound of x (1); entries past n are 0.
    pub upper: RotorVector,
    /// Scaled Hessian H (unused rows/cols are identity).
    pub h: RotorMatrix,
    /// Linear map from the demand: gradient term g = B d.
    pub b: SMatrix<f64, MAX_ROTORS, 4>,
    /// Objective scale c (the true objective is c times the scaled one).
    pub c: f64,
    /// Relative regulariser rho.
    pub rho: f64,
    /// Full scale of each wrench axis (sum of |M_k i| Omega_max^2).
    pub axis_scale: Wrench,
    /// Speed limits of each rotor (rad/s).
    pub limits: RotorLimits,
    /// The largest demand magnitude per axis ([`DEMAND_LIMIT`] times its full scale).
    pub demand_limit: Wrench,
}

/// Speed limits of each rotor (rad/s): `[min_i, max_i]`; a failed rotor is
/// `[0, 0]`. Entries past the rotor count are unused.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RotorLimits {
    /// Number of rotors.
    pub n: usize,
    /// Lowest speed of each rotor.
    pub min: RotorVector,
    /// Highest speed of each rotor.
    pub max: RotorVector,
}

impl RotorLimits {
    /// The same `[min, max]` for all `n` rotors.
    pub fn uniform(n: usize, min: f64, max: f64) -> Self {
        let (mut lo, mut hi) = (RotorVector::zeros(), RotorVector::zeros());
        for i in 0..n.min(MAX_ROTORS) {
            (lo[i], hi[i]) = (min, max);
        }
        Self { n, min: lo, max: hi }
    }

    /// These limits with rotor `i` (0-based) failed: held at `[0, 0]`.
    pub fn with_failed(mut self, i: usize) -> Self {
        if i < MAX_ROTORS {
            (self.min[i], self.max[i]) = (0.0, 0.0);
        }
        self
    }

    /// These limits with rotor `i` (0-based) limited to `[min, max]`.
    pub fn with_rotor(mut self, i: usize, min: f64, max: f64) -> Self {
        if i < MAX_ROTORS {
            (self.min[i], self.max[i]) = (min, max);
        }
        self
    }

    /// The highest speed of any rotor.
    pub fn highest(&self) -> f64 {
        (0..self.n.min(MAX_ROTORS)).map(|i| self.max[i]).fold(0.0, f64::max)
    }

    /// Rotor `i` cannot turn (`max_i = 0`).
    pub fn is_failed(&self, i: usize) -> bool {
        i < MAX_ROTORS && self.max[i] == 0.0
    }
}

/// A demand may be at most this many times the full scale of its axis (the
/// most all rotors at full speed can give on it).
pub const DEMAND_LIMIT: f64 = 1e6;

/// Allowed wrench mismatch, relative to the axis full scale, before an axis counts as given way.
pub const AXIS_TOLERANCE: f64 = 1e-6;

impl QpData {
    /// Build and validate the QP of a geometry, weights `[thrust, roll, pitch, yaw]`,
    /// relative regulariser `rho` and speed limits (rad/s).
    pub fn new(
        geometry: &RotorGeometry,
        weights: [f64; 4],
        rho: f64,
        speed_min: f64,
        speed_max: f64,
    ) -> Result<Self, AllocationError> {
        if !(speed_min.is_finite() && speed_max.is_finite() && speed_min >= 0.0 && speed_min < speed_max) {
            return Err(AllocationError::BadLimits { min: speed_min, max: speed_max });
        }
        Self::with_limits(geometry, weights, rho, &RotorLimits::uniform(geometry.len(), speed_min, speed_max))
    }

    /// As [`QpData::new`] with limits of each rotor (a failed rotor at `[0, 0]`).
    pub fn with_limits(
        geometry: &RotorGeometry,
        weights: [f64; 4],
        rho: f64,
        limits: &RotorLimits,
    ) -> Result<Self, AllocationError> {
        for (weight, axis) in weights.iter().zip(["thrust", "roll", "pitch", "yaw"]) {
            if !(weight.is_finite() && *weight > 0.0) {
                return Err(AllocationError::BadWeight { axis, value: *weight });
            }
        }
        if !(rho.is_finite() && (0.0..=1e-2).contains(&rho)) {
            return Err(AllocationError::BadRegularization(rho));
        }
        let n = geometry.len();
        if limits.n != n {
            return Err(AllocationError::BadLimits { min: limits.n as f64, max: n as f64 });
        }
        for i in 0..n {
            let (lo, hi) = (limits.min[i], limits.max[i]);
            if !(lo.is_finite() && hi.is_finite() && lo >= 0.0 && lo <= hi) {
                return Err(AllocationError::BadLimits { min: lo, max: hi });
            }
        }
        let speed_max = limits.highest();
        if speed_max <= 0.0 {
            return Err(AllocationError::BadLimits { min: 0.0, max: speed_max });
        }
        let mixer = *geometry.mixer();
        // One scale for all variables (the highest speed squared), so a
        // rotor's box is [min_i^2, max_i^2] / Omega_max^2 inside [0, 1].
        let umax = speed_max * speed_max;
        let mut scale = RotorVector::zeros();
        let mut lower = RotorVector::zeros();
        let mut upper = RotorVector::zeros();
        for i in 0..n {
            scale[i] = umax;
            lower[i] = (limits.min[i] * limits.min[i]) / umax;
            upper[i] = if limits.max[i] == speed_max { 1.0 } else { (limits.max[i] * limits.max[i]) / umax };
        }
        let ms = mixer * RotorMatrix::from_diagonal(&scale);
        let wm = SMatrix::<f64, 4, 4>::from_diagonal(&Wrench::from(weights));
        let mut h0 = ms.transpose() * wm * ms;
        let c = (0..n).map(|i| h0[(i, i)]).sum::<f64>() / n as f64;
        h0 /= c;
        for i in 0..n {
            h0[(i, i)] += rho;
        }
        for i in n..MAX_ROTORS {
            h0[(i, i)] = 1.0;
        }
        // With more than 4 rotors the wrench fixes only 4 directions of u:
        // without a regulariser the Hessian is singular.
        if h0.cholesky().is_none() {
            return Err(AllocationError::NotUnique { n, rho });
        }
        let b = ms.transpose() * wm / c;
        let mut axis_scale = Wrench::zeros();
        for k in 0..4 {
            axis_scale[k] = (0..n).map(|i| mixer[(k, i)].abs() * umax).sum();
        }
        let demand_limit = axis_scale * DEMAND_LIMIT;
        Ok(Self { n, mixer, weights, scale, lower, upper, h: h0, b, c, rho, axis_scale, limits: *limits, demand_limit })
    }

    /// Check a demand `[f, tau_x, tau_y, tau_z]` (N, N m): finite, thrust
    /// non-negative, and each axis within [`DEMAND_LIMIT`] times what the
    /// rotors can give on it (beyond that no allocator's arithmetic means anything).
    #[inline]
    pub fn check_demand(&self, d: &Wrench) -> Result<(), AllocationError> {
        for (k, axis) in ["thrust", "tau_x", "tau_y", "tau_z"].iter().enumerate() {
            if !d[k].is_finite() {
                return Err(AllocationError::NonFiniteDemand { axis, value: d[k] });
            }
            if d[k].abs() > self.demand_limit[k] {
                return Err(AllocationError::DemandTooLarge { axis, value: d[k], limit: self.demand_limit[k] });
            }
        }
        if d[0] < 0.0 {
            return Err(AllocationError::NegativeThrust(d[0]));
        }
        Ok(())
    }

    /// Gradient offset g = B d (the scaled objective is 1/2 x^T H x - g^T x + const).
    #[inline]
    pub fn g(&self, d: &Wrench) -> RotorVector {
        self.b * d
    }

    /// The true objective value at scaled x for demand d (wrench error + regulariser).
    pub fn objective(&self, x: &RotorVector, d: &Wrench) -> f64 {
        let e = self.mixer * x.component_mul(&self.scale) - d;
        let mut j = 0.0;
        for k in 0..4 {
            j += 0.5 * self.weights[k] * e[k] * e[k];
        }
        j + 0.5 * self.rho * self.c * x.rows(0, self.n).norm_squared()
    }

    /// The natural KKT residual of the box QP at x: `|x - clamp(x - grad, lo, hi)|_inf`,
    /// zero exactly at the optimum (scaled units).
    pub fn kkt_residual(&self, x: &RotorVector, d: &Wrench) -> f64 {
        let grad = self.h * x - self.g(d);
        let mut r: f64 = 0.0;
        for i in 0..self.n {
            let p = (x[i] - grad[i]).clamp(self.lower[i], self.upper[i]);
            r = r.max((x[i] - p).abs());
        }
        r
    }

    /// Turn a scaled solution into an [`Allocation`] (speeds, wrench, status).
    #[inline]
    pub fn finish(&self, x: &RotorVector, d: &Wrench) -> Allocation {
        let mut u = RotorVector::zeros();
        let mut speeds = RotorVector::zeros();
        let (mut at_min, mut at_max) = (0u8, 0u8);
        for i in 0..self.n {
            let xi = x[i].max(self.lower[i]).min(self.upper[i]);
            u[i] = xi * self.scale[i];
            speeds[i] = u[i].sqrt().max(self.limits.min[i]).min(self.limits.max[i]);
            if xi <= self.lower[i] + 1e-12 {
                at_min |= 1 << i;
            }
            if xi >= self.upper[i] - 1e-12 {
                at_max |= 1 << i;
            }
        }
        let wrench = self.mixer * u;
        let e = wrench - d;
        let gave = |k: usize| e[k].abs() > AXIS_TOLERANCE * self.axis_scale[k];
        let axes = Axes { thrust: gave(0), roll: gave(1), pitch: gave(2), yaw: gave(3) };
        let status = if axes == Axes::default() { AllocStatus::Exact } else { AllocStatus::Saturated { axes } };
        Allocation {
            speeds,
            u,
            demanded: *d,
            wrench,
            status,
            rotors_at_limit: at_min | at_max,
            rotors_at_min: at_min,
            rotors_at_max: at_max,
        }
    }
}
