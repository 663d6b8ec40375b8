//! The working scalar type: `f32` (firmware) or `f64` (the workbench).

use nalgebra::RealField;

/// A floating-point type the allocator can run in, with the tolerances that
/// suit its precision.
pub trait Real: RealField + Copy {
    /// Wrench mismatch, relative to the axis full scale, before an axis
    /// counts as given way: `1e-6` for `f64`, `1e-5` for `f32` (the `f32`
    /// wrench differs from the `f64` one by at most 2.6e-6 of full scale in
    /// the agreement test, `tests/f32_agrees.rs`).
    const AXIS_TOLERANCE: f64;
    /// Distance (in the scaled variable, which lies in `[0, 1]`) within which
    /// a rotor counts as at a limit: `1e-12` for `f64`, `1e-6` for `f32`.
    const AT_BOUND: f64;
    /// The smallest relative regulariser allowed with more than 4 rotors,
    /// where it alone makes the optimum unique: any value `> 0` for `f64`;
    /// `1e-4` for `f32`. The regulariser alone decides how the redundant
    /// rotors share a wrench, and `f32` rounding moves that share by about
    /// `1e-6 / rho` of full speed (measured: 0.46 at `rho = 1e-6`, 0.11 at
    /// `1e-5`, 0.011 at `1e-4`), while the wrench itself stays within 1e-5.
    const MIN_RHO_REDUNDANT: f64;
    /// The type's machine epsilon, as `f64` (a constant, for tolerances
    /// formed at compile time).
    const EPSILON: f64;
    /// `x` rounded to this type.
    fn of(x: f64) -> Self;
    /// This value as `f64` (exact).
    fn to_f64(self) -> f64;
}

impl Real for f64 {
    const AXIS_TOLERANCE: f64 = 1e-6;
    const AT_BOUND: f64 = 1e-12;
    const MIN_RHO_REDUNDANT: f64 = 0.0;
    const EPSILON: f64 = f64::EPSILON;
    #[inline]
    fn of(x: f64) -> Self {
        x
    }
    #[inline]
    fn to_f64(self) -> f64 {
        self
    }
}

impl Real for f32 {
    const AXIS_TOLERANCE: f64 = 1e-5;
    const AT_BOUND: f64 = 1e-6;
    const MIN_RHO_REDUNDANT: f64 = 1e-4;
    const EPSILON: f64 = f32::EPSILON as f64;
    #[inline]
    fn of(x: f64) -> Self {
        x as f32
    }
    #[inline]
    fn to_f64(self) -> f64 {
        self as f64
    }
}

/// `x` clipped to `[lo, hi]`: `f64::clamp` for numbers and ordered bounds,
/// without its panic on unordered ones (it then returns `lo` or `hi`).
#[inline]
pub fn clip<T: Real>(x: T, lo: T, hi: T) -> T {
    if x < lo {
        lo
    } else if x > hi {
        hi
    } else {
        x
    }
}
