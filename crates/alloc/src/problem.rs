//! The allocation QP shared by every solver.
//!
//! Variables `u_i = Omega_i^2` (rad^2/s^2, `Omega_i` the speed of rotor `i`),
//! because the wrench is linear in them (`[f; tau] = M u`,
//! [`crate::geometry`]). Each is boxed by the speed limits,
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
//! With [`TorqueBounds::ZeroToDemand`] (the workbench's default) the QP
//! also bounds each torque axis between zero and its demand,
//! `min(0, d_k) <= (M u)_k <= max(0, d_k)`, k = roll, pitch, yaw. Without
//! it, weighted least squares buys a heavily weighted axis with any torque on
//! a lightly weighted one: at hover with a roll the rotors cannot give it
//! delivers a yaw torque nobody asked for, and it can reverse a demanded yaw
//! (reports/allocation.md). With the bounds an axis that gives way keeps the
//! sign of its demand and is never enlarged; an attainable demand still
//! lies in the feasible set, so it is met as before. The bounds always
//! admit a solution when some speeds inside the limits give zero torque (any
//! layout whose lower limits are 0, a rotor out included).
//!
//! Solvers work in the scaled variable `x in [x_lo, 1]`, with the objective
//! divided by `c`, so the Hessian `H` has unit mean diagonal: that keeps the
//! interior-point reference well conditioned and the KKT residual meaningful.

use core::fmt;

use nalgebra::{ComplexField, SMatrix};
use thiserror::Error;

use crate::geometry::{MAX_ROTORS, MixerMatrix, RotorGeometry, RotorVector, Wrench, mul_rotors};
use crate::real::Real;

/// 8 x 8 matrix over the rotor variables.
pub type RotorMatrix<T = f64> = SMatrix<T, MAX_ROTORS, MAX_ROTORS>;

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
    /// The QP has no unique optimum (more than 4 rotors and no regulariser),
    /// or, in `f32`, a regulariser too small for the working precision.
    #[error(
        "regularization = {rho} leaves the allocation of {n} rotors without a unique optimum in this precision: use a value >= {min_rho:e} and > 0 (e.g. 1e-9 in f64, 1e-4 in f32)"
    )]
    NotUnique {
        /// Rotors.
        n: usize,
        /// The regulariser given.
        rho: f64,
        /// The smallest regulariser the working type allows with more than 4 rotors.
        min_rho: f64,
    },
    /// The solver's table of reduced inverses is too small for the rotor count.
    #[error(
        "an exact solver with a table of {masks} entries handles at most log2({masks}) rotors, got {n}: use a table of at least 2^{n} entries"
    )]
    TableTooSmall {
        /// Rotors.
        n: usize,
        /// Entries in the table.
        masks: usize,
    },
    /// The reference solver did not converge.
    #[error("clarabel stopped with status {0}")]
    Solver(&'static str),
    /// A measured rotor speed is NaN, infinite or negative.
    #[error(
        "measured speed of rotor {rotor} = {value} rad/s is not allowed: a finite number >= 0 (rotors turn one way)"
    )]
    BadSpeed {
        /// The rotor (0-based, the geometry's order).
        rotor: usize,
        /// The value given.
        value: f64,
    },
    /// A rotor time constant is not finite and positive.
    #[error("rotor time constant tau_m = {0} s is not allowed: a finite number > 0")]
    BadTimeConstant(f64),
}

/// Which wrench axes could not be met. `Display` lists the ones that gave
/// way, comma separated (`"roll,yaw"`; empty when none did).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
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
    /// Whether no axis gave way.
    pub fn none(&self) -> bool {
        *self == Axes::default()
    }

    /// The axes as bits: thrust 1, roll 2, pitch 4, yaw 8.
    pub fn bits(&self) -> u8 {
        self.thrust as u8 | (self.roll as u8) << 1 | (self.pitch as u8) << 2 | (self.yaw as u8) << 3
    }
}

impl fmt::Display for Axes {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut first = true;
        for (b, n) in [(self.thrust, "thrust"), (self.roll, "roll"), (self.pitch, "pitch"), (self.yaw, "yaw")] {
            if b {
                if !first {
                    f.write_str(",")?;
                }
                f.write_str(n)?;
                first = false;
            }
        }
        Ok(())
    }
}

/// Outcome of one allocation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
#[cfg_attr(feature = "serde", serde(tag = "status", rename_all = "lowercase"))]
pub enum AllocStatus {
    /// The demanded wrench is met (to [`Real::AXIS_TOLERANCE`] of each axis' full scale).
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
pub struct Allocation<T: Real = f64> {
    /// Commanded rotor speeds (rad/s), inside each rotor's limits.
    pub speeds: RotorVector<T>,
    /// The QP variable u = Omega^2, squared rotor speeds (rad^2/s^2).
    pub u: RotorVector<T>,
    /// The demanded wrench `[f, tau_x, tau_y, tau_z]` (N, N m).
    pub demanded: Wrench<T>,
    /// The wrench these speeds produce with the nominal geometry.
    pub wrench: Wrench<T>,
    /// Exact, or saturated with the axes that gave way.
    pub status: AllocStatus,
    /// Rotors at a speed limit (bit i = rotor i + 1): `rotors_at_min | rotors_at_max`.
    pub rotors_at_limit: u8,
    /// Rotors at their lowest speed (a failed rotor is at both).
    pub rotors_at_min: u8,
    /// Rotors at their highest speed.
    pub rotors_at_max: u8,
}

impl<T: Real> Allocation<T> {
    /// The axes that gave way (none when exact).
    pub fn gave_way(&self) -> Axes {
        match self.status {
            AllocStatus::Exact => Axes::default(),
            AllocStatus::Saturated { axes } => axes,
        }
    }
}

/// Whether the delivered torque is bounded axis by axis (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum TorqueBounds {
    /// The plain weighted least-squares QP: an axis that gives way may take
    /// any value, of either sign, and may exceed its demand when that lowers
    /// the weighted error of another axis (the workbench's `exact-wls`).
    #[default]
    Unbounded,
    /// Each torque axis delivered between zero and its demand,
    /// `min(0, d_k) <= (M u)_k <= max(0, d_k)` for `k` = roll, pitch, yaw,
    /// to the tolerance at which an axis counts as met
    /// ([`QpData::axis_bounds`]): never reversed, never enlarged; thrust
    /// unbounded (the workbench's default, `exact`).
    ZeroToDemand,
}

/// Validated data of the scaled QP (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct QpData<T: Real = f64> {
    /// Number of rotors.
    pub n: usize,
    /// Whether each torque axis is bounded between zero and its demand.
    pub torque_bounds: TorqueBounds,
    /// Nominal mixing matrix M.
    pub mixer: MixerMatrix<T>,
    /// Wrench weights W.
    pub weights: [T; 4],
    /// Scale of each variable: u_i = scale_i x_i (= Omega_max^2).
    pub scale: RotorVector<T>,
    /// Lower bound of x (Omega_min^2 / Omega_max^2); entries past n are 0.
    pub lower: RotorVector<T>,
    /// Upper bound of x (1); entries past n are 0.
    pub upper: RotorVector<T>,
    /// Scaled Hessian H (unused rows/cols are identity).
    pub h: RotorMatrix<T>,
    /// Linear map from the demand: gradient term g = B d.
    pub b: SMatrix<T, MAX_ROTORS, 4>,
    /// Objective scale c (the true objective is c times the scaled one).
    pub c: T,
    /// Relative regulariser rho.
    pub rho: T,
    /// Full scale of each wrench axis (sum of |M_k i| Omega_max^2).
    pub axis_scale: Wrench<T>,
    /// Speed limits of each rotor (rad/s).
    pub limits: RotorLimits<T>,
    /// The largest demand magnitude per axis ([`DEMAND_LIMIT`] times its full scale).
    pub demand_limit: Wrench<T>,
}

/// Speed limits of each rotor (rad/s): `[min_i, max_i]`; a failed rotor is
/// `[0, 0]`. Entries past the rotor count are unused.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RotorLimits<T: Real = f64> {
    /// Number of rotors.
    pub n: usize,
    /// Lowest speed of each rotor.
    pub min: RotorVector<T>,
    /// Highest speed of each rotor.
    pub max: RotorVector<T>,
}

impl<T: Real> RotorLimits<T> {
    /// The same `[min, max]` for all `n` rotors.
    pub fn uniform(n: usize, min: T, max: T) -> Self {
        let (mut lo, mut hi) = (RotorVector::zeros(), RotorVector::zeros());
        for i in 0..n.min(MAX_ROTORS) {
            (lo[i], hi[i]) = (min, max);
        }
        Self { n, min: lo, max: hi }
    }

    /// These limits with rotor `i` (0-based) failed: held at `[0, 0]`.
    pub fn with_failed(mut self, i: usize) -> Self {
        if i < MAX_ROTORS {
            (self.min[i], self.max[i]) = (T::zero(), T::zero());
        }
        self
    }

    /// These limits with rotor `i` (0-based) limited to `[min, max]`.
    pub fn with_rotor(mut self, i: usize, min: T, max: T) -> Self {
        if i < MAX_ROTORS {
            (self.min[i], self.max[i]) = (min, max);
        }
        self
    }

    /// The highest speed of any rotor.
    pub fn highest(&self) -> T {
        (0..self.n.min(MAX_ROTORS)).map(|i| self.max[i]).fold(T::zero(), |a, b| a.max(b))
    }

    /// Rotor `i` cannot turn (`max_i = 0`).
    pub fn is_failed(&self, i: usize) -> bool {
        i < MAX_ROTORS && self.max[i] == T::zero()
    }
}

/// A demand may be at most this many times the full scale of its axis (the
/// most all rotors at full speed can give on it).
pub const DEMAND_LIMIT: f64 = 1e6;

const AXES: [&str; 4] = ["thrust", "tau_x", "tau_y", "tau_z"];

impl<T: Real> QpData<T> {
    /// Build and validate the QP of a geometry, weights `[thrust, roll, pitch, yaw]`,
    /// relative regulariser `rho` and speed limits (rad/s).
    pub fn new(
        geometry: &RotorGeometry<T>,
        weights: [T; 4],
        rho: T,
        speed_min: T,
        speed_max: T,
    ) -> Result<Self, AllocationError> {
        let (lo, hi) = (speed_min.to_f64(), speed_max.to_f64());
        if !(lo.is_finite() && hi.is_finite() && lo >= 0.0 && lo < hi) {
            return Err(AllocationError::BadLimits { min: lo, max: hi });
        }
        Self::with_limits(geometry, weights, rho, &RotorLimits::uniform(geometry.len(), speed_min, speed_max))
    }

    /// As [`QpData::new`] with limits of each rotor (a failed rotor at `[0, 0]`).
    pub fn with_limits(
        geometry: &RotorGeometry<T>,
        weights: [T; 4],
        rho: T,
        limits: &RotorLimits<T>,
    ) -> Result<Self, AllocationError> {
        let qp = QpData::<f64>::build(
            geometry.len(),
            geometry.mixer_f64(),
            weights.map(T::to_f64),
            rho.to_f64(),
            &limits.to_f64(),
            // The bound as the working type spells it (1e-4 rounds down in f32).
            T::of(T::MIN_RHO_REDUNDANT).to_f64(),
        )?;
        Ok(qp.cast())
    }

    /// This QP with the torque axes bounded (or not) between zero and the demand.
    pub fn with_torque_bounds(mut self, bounds: TorqueBounds) -> Self {
        self.torque_bounds = bounds;
        self
    }

    /// The bounds `[lo_k, hi_k]` of each wrench axis for demand `d`: thrust
    /// unbounded (infinite); with [`TorqueBounds::ZeroToDemand`] each torque
    /// axis `[min(0, d_k) - t_k, max(0, d_k) + t_k]`, `t_k` half the
    /// tolerance at which an axis counts as met (half of
    /// [`Real::AXIS_TOLERANCE`] of its full scale), else unbounded too. The
    /// slack keeps the bounds an interval with an interior when `d_k = 0`,
    /// and an attainable demand strictly inside them, so neither solver meets
    /// a degenerate bound; being half the tolerance, an axis held at its
    /// bound on the demand's side still counts as met.
    #[inline]
    pub fn axis_bounds(&self, d: &Wrench<T>) -> (Wrench<T>, Wrench<T>) {
        let inf = T::of(f64::INFINITY);
        let (mut lo, mut hi) = (Wrench::repeat(-inf), Wrench::repeat(inf));
        if self.torque_bounds == TorqueBounds::ZeroToDemand {
            let tol = T::of(0.5 * T::AXIS_TOLERANCE);
            for k in 1..4 {
                let t = tol * self.axis_scale[k];
                (lo[k], hi[k]) = (d[k].min(T::zero()) - t, d[k].max(T::zero()) + t);
            }
        }
        (lo, hi)
    }

    /// The same QP in `f64` (exact: every `T` converts to `f64` without loss).
    pub fn to_f64(&self) -> QpData<f64> {
        QpData {
            n: self.n,
            torque_bounds: self.torque_bounds,
            mixer: self.mixer.map(T::to_f64),
            weights: self.weights.map(T::to_f64),
            scale: self.scale.map(T::to_f64),
            lower: self.lower.map(T::to_f64),
            upper: self.upper.map(T::to_f64),
            h: self.h.map(T::to_f64),
            b: self.b.map(T::to_f64),
            c: self.c.to_f64(),
            rho: self.rho.to_f64(),
            axis_scale: self.axis_scale.map(T::to_f64),
            limits: self.limits.to_f64(),
            demand_limit: self.demand_limit.map(T::to_f64),
        }
    }

    /// Check a demand `[f, tau_x, tau_y, tau_z]` (N, N m): finite, thrust
    /// non-negative, and each axis within [`DEMAND_LIMIT`] times what the
    /// rotors can give on it (beyond that no allocator's arithmetic means anything).
    #[inline]
    pub fn check_demand(&self, d: &Wrench<T>) -> Result<(), AllocationError> {
        for (k, axis) in AXES.iter().enumerate() {
            if !d[k].is_finite() {
                return Err(AllocationError::NonFiniteDemand { axis, value: d[k].to_f64() });
            }
            if d[k].abs() > self.demand_limit[k] {
                return Err(AllocationError::DemandTooLarge {
                    axis,
                    value: d[k].to_f64(),
                    limit: self.demand_limit[k].to_f64(),
                });
            }
        }
        if d[0] < T::zero() {
            return Err(AllocationError::NegativeThrust(d[0].to_f64()));
        }
        Ok(())
    }

    /// Gradient offset g = B d (the scaled objective is 1/2 x^T H x - g^T x + const).
    #[inline]
    pub fn g(&self, d: &Wrench<T>) -> RotorVector<T> {
        self.b * d
    }

    /// The true objective value at scaled x for demand d (wrench error + regulariser).
    pub fn objective(&self, x: &RotorVector<T>, d: &Wrench<T>) -> T {
        let e = self.mixer * x.component_mul(&self.scale) - d;
        let half = T::of(0.5);
        let mut j = T::zero();
        for k in 0..4 {
            j += half * self.weights[k] * e[k] * e[k];
        }
        j + half * self.rho * self.c * x.rows(0, self.n).norm_squared()
    }

    /// The natural KKT residual of the box QP at x: `|x - clamp(x - grad, lo, hi)|_inf`,
    /// zero exactly at the optimum (scaled units).
    pub fn kkt_residual(&self, x: &RotorVector<T>, d: &Wrench<T>) -> T {
        let grad = self.h * x - self.g(d);
        let mut r = T::zero();
        for i in 0..self.n {
            let p = (x[i] - grad[i]).max(self.lower[i]).min(self.upper[i]);
            r = r.max((x[i] - p).abs());
        }
        r
    }

    /// Turn a scaled solution into an [`Allocation`] (speeds, wrench, status).
    #[inline]
    pub fn finish(&self, x: &RotorVector<T>, d: &Wrench<T>) -> Allocation<T> {
        let mut u = RotorVector::zeros();
        let mut speeds = RotorVector::zeros();
        let (mut at_min, mut at_max) = (0u8, 0u8);
        let at_bound = T::of(T::AT_BOUND);
        for i in 0..self.n {
            let xi = x[i].max(self.lower[i]).min(self.upper[i]);
            u[i] = xi * self.scale[i];
            speeds[i] = u[i].sqrt().max(self.limits.min[i]).min(self.limits.max[i]);
            if xi <= self.lower[i] + at_bound {
                at_min |= 1 << i;
            }
            if xi >= self.upper[i] - at_bound {
                at_max |= 1 << i;
            }
        }
        let wrench = mul_rotors(&self.mixer, &u, self.n);
        let e = wrench - d;
        let tol = T::of(T::AXIS_TOLERANCE);
        let gave = |k: usize| e[k].abs() > tol * self.axis_scale[k];
        let axes = Axes { thrust: gave(0), roll: gave(1), pitch: gave(2), yaw: gave(3) };
        let status = if axes.none() { AllocStatus::Exact } else { AllocStatus::Saturated { axes } };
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

impl<T: Real> RotorLimits<T> {
    /// The same limits in `f64`.
    pub fn to_f64(&self) -> RotorLimits<f64> {
        RotorLimits { n: self.n, min: self.min.map(T::to_f64), max: self.max.map(T::to_f64) }
    }
}

impl QpData<f64> {
    /// The validated QP, computed in `f64` (see the module docs);
    /// `min_rho` is the working type's [`Real::MIN_RHO_REDUNDANT`].
    fn build(
        n: usize,
        mixer: &MixerMatrix<f64>,
        weights: [f64; 4],
        rho: f64,
        limits: &RotorLimits<f64>,
        min_rho: f64,
    ) -> Result<Self, AllocationError> {
        for (weight, axis) in weights.iter().zip(["thrust", "roll", "pitch", "yaw"]) {
            if !(weight.is_finite() && *weight > 0.0) {
                return Err(AllocationError::BadWeight { axis, value: *weight });
            }
        }
        if !(rho.is_finite() && (0.0..=1e-2).contains(&rho)) {
            return Err(AllocationError::BadRegularization(rho));
        }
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
        if n > 4 && rho < min_rho {
            return Err(AllocationError::NotUnique { n, rho, min_rho });
        }
        // One scale for all variables (the highest speed squared), so a
        // rotor's box is [min_i^2, max_i^2] / Omega_max^2 inside [0, 1].
        let umax = speed_max * speed_max;
        let mut scale = RotorVector::<f64>::zeros();
        let mut lower = RotorVector::<f64>::zeros();
        let mut upper = RotorVector::<f64>::zeros();
        for i in 0..n {
            scale[i] = umax;
            lower[i] = (limits.min[i] * limits.min[i]) / umax;
            upper[i] = if limits.max[i] == speed_max { 1.0 } else { (limits.max[i] * limits.max[i]) / umax };
        }
        let ms = mixer * RotorMatrix::<f64>::from_diagonal(&scale);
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
            return Err(AllocationError::NotUnique { n, rho, min_rho });
        }
        let b = ms.transpose() * wm / c;
        let mut axis_scale = Wrench::<f64>::zeros();
        for k in 0..4 {
            axis_scale[k] = (0..n).map(|i| <f64 as ComplexField>::abs(mixer[(k, i)]) * umax).sum();
        }
        let demand_limit = axis_scale * DEMAND_LIMIT;
        Ok(Self {
            n,
            torque_bounds: TorqueBounds::Unbounded,
            mixer: *mixer,
            weights,
            scale,
            lower,
            upper,
            h: h0,
            b,
            c,
            rho,
            axis_scale,
            limits: *limits,
            demand_limit,
        })
    }

    /// This QP rounded to `T`.
    pub fn cast<T: Real>(&self) -> QpData<T> {
        QpData {
            n: self.n,
            torque_bounds: self.torque_bounds,
            mixer: self.mixer.map(T::of),
            weights: self.weights.map(T::of),
            scale: self.scale.map(T::of),
            lower: self.lower.map(T::of),
            upper: self.upper.map(T::of),
            h: self.h.map(T::of),
            b: self.b.map(T::of),
            c: T::of(self.c),
            rho: T::of(self.rho),
            axis_scale: self.axis_scale.map(T::of),
            limits: RotorLimits { n: self.limits.n, min: self.limits.min.map(T::of), max: self.limits.max.map(T::of) },
            demand_limit: self.demand_limit.map(T::of),
        }
    }
}
