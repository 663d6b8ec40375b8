//! Rotor geometry and the mixing matrix it implies (eqs. 14, 15 and a correct eq. 17).
//!
//! # Frames and numbering
//!
//! Body axes: `x_b` towards rotor 1, `z_b` along the thrust (up at hover),
//! `y_b = z_b x x_b`. Rotor `i` sits at `position` (body axes, m), pushes
//! `f_i = k_f w_i^2` along `+z_b` (eq. 14) and exerts the reaction torque
//! `s_i k_tau w_i^2` about `z_b` (eq. 15), with `s_i = +1` for a propeller
//! that turns clockwise seen from above ([`Spin::Cw`]) and `-1` otherwise.
//!
//! The paper's `+` layout, seen from above (x_b up the page, y_b to the left):
//!
//! ```text
//!                 1 (+l, 0)  CW
//!                     |
//!    4 (0, +l) CCW ---+--- 2 (0, -l) CCW
//!                     |
//!                 3 (-l, 0)  CW
//! ```
//!
//! This numbering and these spins are what rows 1 and 2 of the paper's eq. 17
//! imply (`f1` carries `-tau_y/(2l) + tau_z/(4k)`, `f2` carries
//! `-tau_x/(2l) - tau_z/(4k)`). Eq. 17 as printed repeats rows 1 and 2 as rows
//! 3 and 4, so its matrix is singular (rank 2). The inverse of the mixing
//! matrix derived here is
//!
//! ```text
//! f1 = f/4 - tau_y/(2l) + tau_z/(4k)      f3 = f/4 + tau_y/(2l) + tau_z/(4k)
//! f2 = f/4 - tau_x/(2l) - tau_z/(4k)      f4 = f/4 + tau_x/(2l) - tau_z/(4k)
//! ```
//!
//! with `k = k_tau / k_f`: rows 3 and 4 differ from the printed ones in the
//! sign of their torque term.
//!
//! # The wrench map
//!
//! With `u_i = Omega_i^2` (rad^2/s^2, `Omega_i` the speed of rotor `i`) the
//! body wrench `[f, tau_x, tau_y, tau_z]` (N, N m, body axes) is linear:
//! `[f; tau] = M u`, column `i` of `M` being
//! `[k_f, k_f y_i, -k_f x_i, s_i k_tau]`.

use nalgebra::{ComplexField, Matrix4, SMatrix, SVector, Vector3, Vector4};
use thiserror::Error;

use crate::real::Real;

/// The largest number of rotors a geometry may have.
pub const MAX_ROTORS: usize = 8;

/// A body wrench `[f, tau_x, tau_y, tau_z]`: total thrust (N) along `z_b` and
/// torque (N m) in body axes.
pub type Wrench<T = f64> = Vector4<T>;

/// Rotor-space vector (one entry per rotor, unused entries zero).
pub type RotorVector<T = f64> = SVector<T, MAX_ROTORS>;

/// The mixing matrix type: wrench = M u.
pub type MixerMatrix<T = f64> = SMatrix<T, 4, MAX_ROTORS>;

/// `m v` over the first `n` columns of `m`, the rotors in use: a rotor-space
/// vector is zero past `n`, so the columns there would only add signed
/// zeros. nalgebra forms `m v` column by column in this same order, so the
/// result is the same to the bit (up to the sign of an exact zero); for a
/// quadrotor it is half the work of the full product.
#[inline(always)]
pub(crate) fn mul_rotors<T: Real, const R: usize>(
    m: &SMatrix<T, R, MAX_ROTORS>,
    v: &RotorVector<T>,
    n: usize,
) -> SVector<T, R> {
    let mut acc = m.column(0) * v[0];
    for j in 1..n.min(MAX_ROTORS) {
        acc += m.column(j) * v[j];
    }
    acc
}

/// Direction a propeller turns, seen from above (from `+z_b`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "lowercase"))]
pub enum Spin {
    /// Clockwise seen from above: reaction torque `+k_tau Omega^2` about `z_b`.
    Cw,
    /// Counter-clockwise seen from above: reaction torque `-k_tau Omega^2` about `z_b`.
    Ccw,
}

impl Spin {
    /// The sign `s_i` of the reaction torque about `z_b`.
    pub fn reaction_sign(self) -> f64 {
        match self {
            Spin::Cw => 1.0,
            Spin::Ccw => -1.0,
        }
    }
}

/// One rotor: where it is, which way it turns, and its coefficients (eqs. 14-15).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rotor<T: Real = f64> {
    /// Position of the rotor hub in body axes (m).
    pub position: Vector3<T>,
    /// Spin direction seen from above.
    pub spin: Spin,
    /// Thrust coefficient k_f (N s^2), eq. 14.
    pub k_f: T,
    /// Reaction-torque coefficient k_tau (N m s^2), eq. 15.
    pub k_tau: T,
}

impl<T: Real> Rotor<T> {
    /// A placeholder for the unused slots of a geometry.
    fn unused() -> Self {
        Self { position: Vector3::zeros(), spin: Spin::Cw, k_f: T::zero(), k_tau: T::zero() }
    }
}

/// Why a rotor geometry was refused.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum GeometryError {
    /// Fewer than 4 or more than [`MAX_ROTORS`] rotors.
    #[error("a rotor geometry needs 4 to {MAX_ROTORS} rotors, got {0}")]
    RotorCount(usize),
    /// A coordinate or coefficient is NaN or infinite.
    #[error("rotor {rotor}: {field} = {value} is not finite")]
    NonFinite {
        /// Rotor index, from 1.
        rotor: usize,
        /// Which field.
        field: &'static str,
        /// The value given.
        value: f64,
    },
    /// A coefficient is zero or negative.
    #[error("rotor {rotor}: {field} = {value} must be > 0")]
    NonPositive {
        /// Rotor index, from 1.
        rotor: usize,
        /// Which field.
        field: &'static str,
        /// The value given.
        value: f64,
    },
    /// The wrench map has rank below 4: some wrench axis cannot be produced.
    #[error(
        "degenerate rotor geometry: the wrench map has rank < 4 (smallest singular value {sigma_min:.3e}); \
         the rotors cannot produce independent thrust, roll, pitch and yaw"
    )]
    Degenerate {
        /// Smallest singular value of the (scaled) mixing matrix.
        sigma_min: f64,
    },
}

/// A validated rotor layout with its mixing matrix `M` (wrench = M u, u = Omega^2).
#[derive(Debug, Clone, PartialEq)]
pub struct RotorGeometry<T: Real = f64> {
    rotors: [Rotor<T>; MAX_ROTORS],
    n: usize,
    mixer: MixerMatrix<T>,
    /// The mixing matrix before rounding to `T`, so solvers built from this
    /// geometry compute their tables in `f64`.
    mixer64: MixerMatrix<f64>,
}

impl<T: Real> RotorGeometry<T> {
    /// A geometry from any list of 4 to 8 rotors, checked for finite values,
    /// positive coefficients and full rank of the wrench map.
    pub fn new(rotors: &[Rotor<T>]) -> Result<Self, GeometryError> {
        let n = rotors.len();
        if !(4..=MAX_ROTORS).contains(&n) {
            return Err(GeometryError::RotorCount(n));
        }
        let mut mixer = MixerMatrix::<f64>::zeros();
        let mut slots = [Rotor::unused(); MAX_ROTORS];
        for (i, r) in rotors.iter().enumerate() {
            let idx = i + 1;
            let (x, y, z) = (r.position.x.to_f64(), r.position.y.to_f64(), r.position.z.to_f64());
            let (k_f, k_tau) = (r.k_f.to_f64(), r.k_tau.to_f64());
            for (field, value) in
                [("position.x", x), ("position.y", y), ("position.z", z), ("k_f", k_f), ("k_tau", k_tau)]
            {
                if !value.is_finite() {
                    return Err(GeometryError::NonFinite { rotor: idx, field, value });
                }
            }
            for (field, value) in [("k_f", k_f), ("k_tau", k_tau)] {
                if value <= 0.0 {
                    return Err(GeometryError::NonPositive { rotor: idx, field, value });
                }
            }
            mixer[(0, i)] = k_f;
            mixer[(1, i)] = k_f * y;
            mixer[(2, i)] = -k_f * x;
            mixer[(3, i)] = r.spin.reaction_sign() * k_tau;
            slots[i] = *r;
        }
        // Rank check on the row-scaled matrix, so units (N vs N m) do not matter.
        let mut scaled = mixer;
        for row in 0..4 {
            let norm = scaled.row(row).norm();
            if norm > 0.0 {
                scaled.row_mut(row).scale_mut(1.0 / norm);
            }
        }
        let gram: Matrix4<f64> = scaled * scaled.transpose();
        let eig = gram.symmetric_eigenvalues();
        let sigma_min = libm_sqrt(eig.min().max(0.0));
        if sigma_min.is_nan() || sigma_min <= 1e-6 {
            return Err(GeometryError::Degenerate { sigma_min });
        }
        Ok(Self { rotors: slots, n, mixer: mixer.map(T::of), mixer64: mixer })
    }

    /// The paper's `+` layout (see the module docs): arm length `l` (m).
    pub fn plus(l: T, k_f: T, k_tau: T) -> Result<Self, GeometryError> {
        Self::from_azimuths(l, [0.0, -90.0, 180.0, 90.0], k_f, k_tau)
    }

    /// The `X` layout: the `+` layout turned by +45 degrees about `z_b`, so
    /// rotor 1 is front-left at azimuth 45 degrees and numbering runs clockwise
    /// seen from above; spins as in `+` (1 and 3 clockwise).
    pub fn x(l: T, k_f: T, k_tau: T) -> Result<Self, GeometryError> {
        Self::from_azimuths(l, [45.0, -45.0, -135.0, 135.0], k_f, k_tau)
    }

    fn from_azimuths(l: T, az_deg: [f64; 4], k_f: T, k_tau: T) -> Result<Self, GeometryError> {
        // A negative arm would mirror the layout (rotors 1 and 3 swap places) without saying so.
        let arm = l.to_f64();
        if !arm.is_finite() {
            return Err(GeometryError::NonFinite { rotor: 1, field: "arm_length", value: arm });
        }
        if arm <= 0.0 {
            return Err(GeometryError::NonPositive { rotor: 1, field: "arm_length", value: arm });
        }
        let mut rotors = [Rotor::unused(); 4];
        for (i, a) in az_deg.iter().enumerate() {
            let (s, c) = (<f64 as ComplexField>::sin(a.to_radians()), <f64 as ComplexField>::cos(a.to_radians()));
            let l = l.to_f64();
            rotors[i] = Rotor {
                // Snap the tiny residues of sin/cos at multiples of 90 degrees.
                position: Vector3::new(T::of(l * snap(c)), T::of(l * snap(s)), T::zero()),
                spin: if i % 2 == 0 { Spin::Cw } else { Spin::Ccw },
                k_f,
                k_tau,
            };
        }
        Self::new(&rotors)
    }

    /// Number of rotors.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Always false: a geometry has at least 4 rotors.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// The rotors, in numbering order.
    pub fn rotors(&self) -> &[Rotor<T>] {
        &self.rotors[..self.n]
    }

    /// The mixing matrix `M` (4 x MAX_ROTORS, columns beyond `len()` zero).
    pub fn mixer(&self) -> &MixerMatrix<T> {
        &self.mixer
    }

    /// The mixing matrix computed in `f64` (what solvers build their tables from).
    pub fn mixer_f64(&self) -> &MixerMatrix<f64> {
        &self.mixer64
    }

    /// The body wrench produced by squared speeds `u` (`u_i = Omega_i^2`).
    #[inline]
    pub fn wrench(&self, u: &RotorVector<T>) -> Wrench<T> {
        self.mixer * u
    }

    /// The body wrench produced by rotor speeds (rad/s).
    #[inline]
    pub fn wrench_of_speeds(&self, speeds: &RotorVector<T>) -> Wrench<T> {
        self.mixer * speeds.component_mul(speeds)
    }

    /// The minimum-norm right inverse `M^+ = M^T (M M^T)^-1` (the exact
    /// inverse for 4 rotors): `u = M^+ d` reproduces the wrench `d` exactly when `u` is
    /// left unclipped. Computed in `f64`.
    pub fn inverse(&self) -> SMatrix<T, MAX_ROTORS, 4> {
        let m = self.mixer64;
        let mmt: Matrix4<f64> = m * m.transpose();
        // Full rank was checked in `new`, so the inverse exists.
        let inv = mmt.try_inverse().unwrap_or_else(Matrix4::zeros);
        (m.transpose() * inv).map(T::of)
    }

    /// The same geometry with each rotor's `k_f` and `k_tau` scaled, used to
    /// draw model error (the controllers keep the nominal geometry). A rotor
    /// without a scale in the slices keeps its coefficients.
    pub fn with_scaled_coefficients(&self, k_f_scale: &[T], k_tau_scale: &[T]) -> Result<Self, GeometryError> {
        let mut rotors = self.rotors;
        for (i, r) in rotors.iter_mut().enumerate().take(self.n) {
            r.k_f *= k_f_scale.get(i).copied().unwrap_or(T::one());
            r.k_tau *= k_tau_scale.get(i).copied().unwrap_or(T::one());
        }
        Self::new(&rotors[..self.n])
    }
}

/// sqrt without std (libm through nalgebra's real-field trait).
fn libm_sqrt(x: f64) -> f64 {
    <f64 as ComplexField>::sqrt(x)
}

fn snap(x: f64) -> f64 {
    if x.abs() < 1e-12 { 0.0 } else { x }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    const L: f64 = 0.277;
    const KF: f64 = 1.57e-5;
    const KT: f64 = 7.60e-6;

    #[test]
    fn plus_inverse_is_the_corrected_eq17() {
        let g = RotorGeometry::<f64>::plus(L, KF, KT).unwrap();
        let inv = g.inverse();
        let k = KT / KF;
        // Rows of the corrected eq. 17 (per-rotor thrust f_i = k_f u_i).
        let expect = [
            [0.25, 0.0, -0.5 / L, 0.25 / k],
            [0.25, -0.5 / L, 0.0, -0.25 / k],
            [0.25, 0.0, 0.5 / L, 0.25 / k],
            [0.25, 0.5 / L, 0.0, -0.25 / k],
        ];
        for (i, row) in expect.iter().enumerate() {
            for (j, v) in row.iter().enumerate() {
                assert_relative_eq!(KF * inv[(i, j)], *v, epsilon = 1e-9, max_relative = 1e-12);
            }
        }
    }

    #[test]
    fn printed_eq17_is_singular() {
        let k = KT / KF;
        let printed = Matrix4::new(
            0.25,
            0.0,
            -0.5 / L,
            0.25 / k, //
            0.25,
            -0.5 / L,
            0.0,
            -0.25 / k, //
            0.25,
            0.0,
            -0.5 / L,
            0.25 / k, //
            0.25,
            -0.5 / L,
            0.0,
            -0.25 / k,
        );
        assert_eq!(printed.rank(1e-12), 2);
    }

    #[test]
    fn wrench_and_inverse_are_exact_inverses() {
        for g in [RotorGeometry::<f64>::plus(L, KF, KT).unwrap(), RotorGeometry::x(L, KF, KT).unwrap()] {
            let d = Wrench::new(11.0, 0.3, -0.2, 0.05);
            let u = g.inverse() * d;
            assert_relative_eq!(g.wrench(&u), d, epsilon = 1e-12);
            let m4 = g.mixer().fixed_columns::<4>(0).into_owned();
            let inv4 = g.inverse().fixed_rows::<4>(0).into_owned();
            assert_relative_eq!(m4 * inv4, Matrix4::identity(), epsilon = 1e-12);
            assert_relative_eq!(inv4 * m4, Matrix4::identity(), epsilon = 1e-12);
        }
    }

    #[test]
    fn degenerate_and_bad_geometries_are_refused() {
        let r = |x: f64, y: f64, spin| Rotor { position: Vector3::new(x, y, 0.0), spin, k_f: KF, k_tau: KT };
        // All rotors on the x axis: no roll authority.
        let line = vec![r(1.0, 0.0, Spin::Cw), r(0.5, 0.0, Spin::Ccw), r(-0.5, 0.0, Spin::Cw), r(-1.0, 0.0, Spin::Ccw)];
        assert!(matches!(RotorGeometry::new(&line), Err(GeometryError::Degenerate { .. })));
        // All the same spin: no yaw authority independent of thrust.
        let same = vec![r(1.0, 0.0, Spin::Cw), r(0.0, -1.0, Spin::Cw), r(-1.0, 0.0, Spin::Cw), r(0.0, 1.0, Spin::Cw)];
        assert!(matches!(RotorGeometry::new(&same), Err(GeometryError::Degenerate { .. })));
        assert_eq!(RotorGeometry::<f64>::new(&[]).unwrap_err(), GeometryError::RotorCount(0));
        let mut bad = RotorGeometry::<f64>::plus(L, KF, KT).unwrap().rotors().to_vec();
        bad[2].k_f = -1.0;
        assert!(matches!(RotorGeometry::new(&bad), Err(GeometryError::NonPositive { rotor: 3, field: "k_f", .. })));
        bad[2].k_f = f64::NAN;
        assert!(matches!(RotorGeometry::new(&bad), Err(GeometryError::NonFinite { rotor: 3, .. })));
    }
}
