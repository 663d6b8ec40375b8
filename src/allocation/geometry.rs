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

use nalgebra::{Matrix4, SMatrix, SVector, Vector3, Vector4};
use thiserror::Error;

/// The largest number of rotors a geometry may have.
pub const MAX_ROTORS: usize = 8;

/// A body wrench `[f, tau_x, tau_y, tau_z]`: total thrust (N) along `z_b` and
/// torque (N m) in body axes.
pub type Wrench = Vector4<f64>;

/// Rotor-space vector (one entry per rotor, unused entries zero).
pub type RotorVector = SVector<f64, MAX_ROTORS>;

/// The mixing matrix type: wrench = M u.
pub type MixerMatrix = SMatrix<f64, 4, MAX_ROTORS>;

/// Direction a propeller turns, seen from above (from `+z_b`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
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
pub struct Rotor {
    /// Position of the rotor hub in body axes (m).
    pub position: Vector3<f64>,
    /// Spin direction seen from above.
    pub spin: Spin,
    /// Thrust coefficient k_f (N s^2), eq. 14.
    pub k_f: f64,
    /// Reaction-torque coefficient k_tau (N m s^2), eq. 15.
    pub k_tau: f64,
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
pub struct RotorGeometry {
    rotors: Vec<Rotor>,
    mixer: MixerMatrix,
}

impl RotorGeometry {
    /// A geometry from any list of 4 to 8 rotors, checked for finite values,
    /// positive coefficients and full rank of the wrench map.
    pub fn new(rotors: Vec<Rotor>) -> Result<Self, GeometryError> {
        let n = rotors.len();
        if !(4..=MAX_ROTORS).contains(&n) {
            return Err(GeometryError::RotorCount(n));
        }
        let mut mixer = MixerMatrix::zeros();
        for (i, r) in rotors.iter().enumerate() {
            let idx = i + 1;
            for (field, value) in [
                ("position.x", r.position.x),
                ("position.y", r.position.y),
                ("position.z", r.position.z),
                ("k_f", r.k_f),
                ("k_tau", r.k_tau),
            ] {
                if !value.is_finite() {
                    return Err(GeometryError::NonFinite { rotor: idx, field, value });
                }
            }
            for (field, value) in [("k_f", r.k_f), ("k_tau", r.k_tau)] {
                if value <= 0.0 {
                    return Err(GeometryError::NonPositive { rotor: idx, field, value });
                }
            }
            mixer[(0, i)] = r.k_f;
            mixer[(1, i)] = r.k_f * r.position.y;
            mixer[(2, i)] = -r.k_f * r.position.x;
            mixer[(3, i)] = r.spin.reaction_sign() * r.k_tau;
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
        let sigma_min = eig.min().max(0.0).sqrt();
        if sigma_min.is_nan() || sigma_min <= 1e-6 {
            return Err(GeometryError::Degenerate { sigma_min });
        }
        Ok(Self { rotors, mixer })
    }

    /// The paper's `+` layout (see the module docs): arm length `l` (m).
    pub fn plus(l: f64, k_f: f64, k_tau: f64) -> Result<Self, GeometryError> {
        let az = [0.0_f64, -90.0, 180.0, 90.0];
        Self::from_azimuths(l, &az, k_f, k_tau)
    }

    /// The `X` layout: the `+` layout turned by +45 degrees about `z_b`, so
    /// rotor 1 is front-left at azimuth 45 degrees and numbering runs clockwise
    /// seen from above; spins as in `+` (1 and 3 clockwise).
    pub fn x(l: f64, k_f: f64, k_tau: f64) -> Result<Self, GeometryError> {
        let az = [45.0_f64, -45.0, -135.0, 135.0];
        Self::from_azimuths(l, &az, k_f, k_tau)
    }

    fn from_azimuths(l: f64, az_deg: &[f64], k_f: f64, k_tau: f64) -> Result<Self, GeometryError> {
        let rotors = az_deg
            .iter()
            .enumerate()
            .map(|(i, a)| {
                let (s, c) = a.to_radians().sin_cos();
                Rotor {
                    // Snap the tiny residues of sin/cos at multiples of 90 degrees.
                    position: Vector3::new(l * snap(c), l * snap(s), 0.0),
                    spin: if i % 2 == 0 { Spin::Cw } else { Spin::Ccw },
                    k_f,
                    k_tau,
                }
            })
            .collect();
        Self::new(rotors)
    }

    /// Number of rotors.
    pub fn len(&self) -> usize {
        self.rotors.len()
    }

    /// Always false: a geometry has at least 4 rotors.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// The rotors, in numbering order.
    pub fn rotors(&self) -> &[Rotor] {
        &self.rotors
    }

    /// The mixing matrix `M` (4 x MAX_ROTORS, columns beyond `len()` zero).
    pub fn mixer(&self) -> &MixerMatrix {
        &self.mixer
    }

    /// The body wrench produced by squared speeds `u` (`u_i = Omega_i^2`).
    #[inline]
    pub fn wrench(&self, u: &RotorVector) -> Wrench {
        self.mixer * u
    }

    /// The body wrench produced by rotor speeds (rad/s).
    #[inline]
    pub fn wrench_of_speeds(&self, speeds: &RotorVector) -> Wrench {
        self.mixer * speeds.component_mul(speeds)
    }

    /// The minimum-norm right inverse `M^+ = M^T (M M^T)^-1` (the exact
    /// inverse for 4 rotors): `u = M^+ d` reproduces the wrench `d` exactly when `u` is
    /// left unclipped.
    pub fn inverse(&self) -> SMatrix<f64, MAX_ROTORS, 4> {
        let mmt: Matrix4<f64> = self.mixer * self.mixer.transpose();
        // Full rank was checked in `new`, so the inverse exists.
        let inv = mmt.try_inverse().unwrap_or_else(Matrix4::zeros);
        self.mixer.transpose() * inv
    }

    /// The same geometry with each rotor's `k_f` and `k_tau` scaled, used to
    /// draw model error (the controllers keep the nominal geometry).
    pub fn with_scaled_coefficients(&self, k_f_scale: &[f64], k_tau_scale: &[f64]) -> Result<Self, GeometryError> {
        let rotors = self
            .rotors
            .iter()
            .enumerate()
            .map(|(i, r)| Rotor {
                k_f: r.k_f * k_f_scale.get(i).copied().unwrap_or(1.0),
                k_tau: r.k_tau * k_tau_scale.get(i).copied().unwrap_or(1.0),
                ..*r
            })
            .collect();
        Self::new(rotors)
    }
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
        let g = RotorGeometry::plus(L, KF, KT).unwrap();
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
        for g in [RotorGeometry::plus(L, KF, KT).unwrap(), RotorGeometry::x(L, KF, KT).unwrap()] {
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
        assert!(matches!(RotorGeometry::new(line), Err(GeometryError::Degenerate { .. })));
        // All the same spin: no yaw authority independent of thrust.
        let same = vec![r(1.0, 0.0, Spin::Cw), r(0.0, -1.0, Spin::Cw), r(-1.0, 0.0, Spin::Cw), r(0.0, 1.0, Spin::Cw)];
        assert!(matches!(RotorGeometry::new(same), Err(GeometryError::Degenerate { .. })));
        assert_eq!(RotorGeometry::new(vec![]).unwrap_err(), GeometryError::RotorCount(0));
        let mut bad = RotorGeometry::plus(L, KF, KT).unwrap().rotors().to_vec();
        bad[2].k_f = -1.0;
        assert!(matches!(
            RotorGeometry::new(bad.clone()),
            Err(GeometryError::NonPositive { rotor: 3, field: "k_f", .. })
        ));
        bad[2].k_f = f64::NAN;
        assert!(matches!(RotorGeometry::new(bad), Err(GeometryError::NonFinite { rotor: 3, .. })));
    }
}
