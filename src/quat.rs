//! The paper's quaternion algebra (section 2, eqs. 1-5, 7 and 28).
//!
//! # Storage and conventions
//!
//! A quaternion is stored exactly as the paper writes it, **scalar last**:
//! `q = [q1 q2 q3 q4]` with `q4 = cos(Phi/2)` (eq. 1), as a plain
//! [`Vector4<f64>`] aliased to [`Quat`].
//!
//! * Product (eq. 3): `q (x) p = Q(p) q`. Written out, this is the Hamilton
//!   product `q * p`: vector part `q4 p_v + p4 q_v + q_v x p_v`, scalar part
//!   `q4 p4 - q_v . p_v`.
//! * `q_b` describes the rotation **from the body frame to the reference
//!   frame** (section 3). Its attitude matrix [`dcm`]`(q) = D(q)` maps
//!   reference-frame components to body-frame components, `v_b = D v_r`, so
//!   eq. 9 reads `m v_dot = f D^T k + ...` (body thrust rotated into the
//!   reference frame). With this product, `D(q (x) p) = D(p) D(q)`: the
//!   rotation of `q` is executed first, then that of `p` (the "consecutive
//!   execution" of eq. 3).
//! * Kinematics (eqs. 4 and 10): `q_dot = -1/2 S(q) w` with `w` the body
//!   angular velocity in body components; equivalently
//!   `D_dot = -[w x] D`.
//! * Error function (eq. 7): `Phi(D_d, D)` is the rotation angle of
//!   `D_d^T D`, the angle of the error quaternion `e = q_b (x) conj(q_d)`
//!   (eq. 5).
//!
//! # The one mapping to `nalgebra`
//!
//! [`to_nalgebra`] maps `[q1 q2 q3 q4]` to `UnitQuaternion` with
//! `(w, i, j, k) = (q4, q1, q2, q3)`. Under it the paper's product is
//! nalgebra's `*` and nalgebra's rotation matrix is `D(q)^T` (body to
//! reference). Conversions happen only at the edges of the library.
//!
//! ```
//! use quadstep::quat::{self, Quat};
//! use nalgebra::Vector3;
//! let q = quat::from_axis_angle(&Vector3::z(), 0.3);
//! let p = quat::from_axis_angle(&Vector3::x(), -1.1);
//! let nq = quat::to_nalgebra(&q) * quat::to_nalgebra(&p);
//! let qp = quat::product(&q, &p);
//! assert!((quat::from_nalgebra(&nq) - qp).norm() < 1e-15);
//! // nalgebra's rotation matrix is D^T (body -> reference).
//! let d = quat::dcm(&qp);
//! assert!((nq.to_rotation_matrix().into_inner() - d.transpose()).norm() < 1e-14);
//! ```

use nalgebra::{Matrix3, Matrix4, Matrix4x3, Quaternion, UnitQuaternion, Vector3, Vector4};

/// A quaternion in the paper's storage order `[q1 q2 q3 q4]`, scalar last (eq. 1).
pub type Quat = Vector4<f64>;

/// The identity quaternion `[0 0 0 1]`.
pub fn identity() -> Quat {
    Vector4::new(0.0, 0.0, 0.0, 1.0)
}

/// The vector part `[q1 q2 q3]`.
#[inline]
pub fn vector_part(q: &Quat) -> Vector3<f64> {
    Vector3::new(q[0], q[1], q[2])
}

/// Conjugate (inverse for unit `q`), eq. 2.
#[inline]
pub fn conjugate(q: &Quat) -> Quat {
    Vector4::new(-q[0], -q[1], -q[2], q[3])
}

/// Q(p), eq. 3: the matrix with `q (x) p = Q(p) q`.
#[inline]
pub fn q_matrix(p: &Quat) -> Matrix4<f64> {
    let (p1, p2, p3, p4) = (p[0], p[1], p[2], p[3]);
    Matrix4::new(
        p4, p3, -p2, p1, //
        -p3, p4, p1, p2, //
        p2, -p1, p4, p3, //
        -p1, -p2, -p3, p4,
    )
}

/// The product `q (x) p = Q(p) q`, eq. 3, written out term by term.
#[inline]
pub fn product(q: &Quat, p: &Quat) -> Quat {
    let (q1, q2, q3, q4) = (q[0], q[1], q[2], q[3]);
    let (p1, p2, p3, p4) = (p[0], p[1], p[2], p[3]);
    Vector4::new(
        p4 * q1 + p3 * q2 - p2 * q3 + p1 * q4,
        -p3 * q1 + p4 * q2 + p1 * q3 + p2 * q4,
        p2 * q1 - p1 * q2 + p4 * q3 + p3 * q4,
        -p1 * q1 - p2 * q2 - p3 * q3 + p4 * q4,
    )
}

/// S(q), eq. 4: `q_dot = -1/2 S(q) w`.
#[inline]
pub fn s_matrix(q: &Quat) -> Matrix4x3<f64> {
    let (q1, q2, q3, q4) = (q[0], q[1], q[2], q[3]);
    Matrix4x3::new(
        -q4, q3, -q2, //
        -q3, -q4, q1, //
        q2, -q1, -q4, //
        q1, q2, q3,
    )
}

/// P(q), eq. 28: S(q) with its last row negated, `P = diag(1,1,1,-1) S`.
#[inline]
pub fn p_matrix(q: &Quat) -> Matrix4x3<f64> {
    let (q1, q2, q3, q4) = (q[0], q[1], q[2], q[3]);
    Matrix4x3::new(
        -q4, q3, -q2, //
        -q3, -q4, q1, //
        q2, -q1, -q4, //
        -q1, -q2, -q3,
    )
}

/// Quaternion kinematics, eqs. 4 and 10: `q_dot = -1/2 S(q) w` (w in body axes, rad/s).
#[inline]
pub fn kinematics(q: &Quat, w: &Vector3<f64>) -> Quat {
    let (q1, q2, q3, q4) = (q[0], q[1], q[2], q[3]);
    let (w1, w2, w3) = (w[0], w[1], w[2]);
    0.5 * Vector4::new(
        q4 * w1 - q3 * w2 + q2 * w3,
        q3 * w1 + q4 * w2 - q1 * w3,
        -q2 * w1 + q1 * w2 + q4 * w3,
        -q1 * w1 - q2 * w2 - q3 * w3,
    )
}

/// The skew-symmetric cross-product matrix `[v x]`, so `[v x] u = v x u`.
#[inline]
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v[2], v[1], v[2], 0.0, -v[0], -v[1], v[0], 0.0)
}

/// The attitude matrix D(q): maps reference-frame components to body-frame
/// components (`v_b = D v_r`). `D = (q4^2 - |q_v|^2) I + 2 q_v q_v^T - 2 q4 [q_v x]`.
#[inline]
pub fn dcm(q: &Quat) -> Matrix3<f64> {
    let v = vector_part(q);
    let q4 = q[3];
    Matrix3::identity() * (q4 * q4 - v.norm_squared()) + 2.0 * v * v.transpose() - 2.0 * q4 * skew(&v)
}

/// The quaternion of an attitude matrix D (reference -> body), with `q4 >= 0`.
///
/// Uses Shepperd's method: it picks the largest of `q4^2, q1^2, q2^2, q3^2`
/// (from the trace and the diagonal) as the pivot, so it stays accurate at and
/// near 180 degrees, where the trace-only formula divides by zero. The input
/// is assumed orthogonal; it is not re-orthogonalised.
pub fn from_dcm(d: &Matrix3<f64>) -> Quat {
    // Work with R = D^T (body -> reference), the usual Hamilton rotation matrix,
    // whose antisymmetric part carries +4 q4 q_k and symmetric part 4 q_i q_j.
    let r = d.transpose();
    let t = r.trace();
    let (r00, r11, r22) = (r[(0, 0)], r[(1, 1)], r[(2, 2)]);
    let q = if t >= r00 && t >= r11 && t >= r22 {
        let s = 2.0 * (1.0 + t).sqrt(); // 4 q4
        Vector4::new((r[(2, 1)] - r[(1, 2)]) / s, (r[(0, 2)] - r[(2, 0)]) / s, (r[(1, 0)] - r[(0, 1)]) / s, 0.25 * s)
    } else if r00 >= r11 && r00 >= r22 {
        let s = 2.0 * (1.0 + r00 - r11 - r22).sqrt(); // 4 q1
        Vector4::new(0.25 * s, (r[(0, 1)] + r[(1, 0)]) / s, (r[(0, 2)] + r[(2, 0)]) / s, (r[(2, 1)] - r[(1, 2)]) / s)
    } else if r11 >= r22 {
        let s = 2.0 * (1.0 - r00 + r11 - r22).sqrt(); // 4 q2
        Vector4::new((r[(0, 1)] + r[(1, 0)]) / s, 0.25 * s, (r[(1, 2)] + r[(2, 1)]) / s, (r[(0, 2)] - r[(2, 0)]) / s)
    } else {
        let s = 2.0 * (1.0 - r00 - r11 + r22).sqrt(); // 4 q3
        Vector4::new((r[(0, 2)] + r[(2, 0)]) / s, (r[(1, 2)] + r[(2, 1)]) / s, 0.25 * s, (r[(1, 0)] - r[(0, 1)]) / s)
    };
    let q = q / q.norm();
    if q[3] < 0.0 { -q } else { q }
}

/// The quaternion of a rotation by `angle` (rad) about the unit `axis`, eq. 1.
pub fn from_axis_angle(axis: &Vector3<f64>, angle: f64) -> Quat {
    let (s, c) = (0.5 * angle).sin_cos();
    let a = axis.normalize();
    Vector4::new(a[0] * s, a[1] * s, a[2] * s, c)
}

/// Axis and angle (rad, in `[0, pi]`) of a unit quaternion, eq. 1; the axis is
/// `x` for the identity, where it is undefined.
pub fn to_axis_angle(q: &Quat) -> (Vector3<f64>, f64) {
    let q = if q[3] < 0.0 { -q } else { *q };
    let v = vector_part(&q);
    let s = v.norm();
    if s < 1e-300 {
        return (Vector3::x(), 0.0);
    }
    (v / s, 2.0 * s.atan2(q[3]))
}

/// The quaternion of ZYX Euler angles (rad): the body -> reference rotation
/// `R = Rz(yaw) Ry(pitch) Rx(roll)`, so `D = R^T`.
pub fn from_euler_zyx(yaw: f64, pitch: f64, roll: f64) -> Quat {
    let (sy, cy) = (0.5 * yaw).sin_cos();
    let (sp, cp) = (0.5 * pitch).sin_cos();
    let (sr, cr) = (0.5 * roll).sin_cos();
    Vector4::new(
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    )
}

/// ZYX Euler angles `(yaw, pitch, roll)` in rad of a unit quaternion, the
/// inverse of [`from_euler_zyx`]; pitch in `[-pi/2, pi/2]`, the others in
/// `(-pi, pi]`. At pitch = +-90 degrees (gimbal lock) roll is set to zero.
pub fn to_euler_zyx(q: &Quat) -> (f64, f64, f64) {
    let (x, y, z, w) = (q[0], q[1], q[2], q[3]);
    let sp = (2.0 * (w * y - x * z)).clamp(-1.0, 1.0);
    let pitch = sp.asin();
    if sp.abs() > 1.0 - 1e-12 {
        // Gimbal lock: only yaw - sign * roll is observable; put it all in yaw.
        let yaw = -2.0 * sp.signum() * x.atan2(w);
        let yaw = (yaw + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI;
        return (yaw, pitch, 0.0);
    }
    let roll = (2.0 * (w * x + y * z)).atan2(1.0 - 2.0 * (x * x + y * y));
    let yaw = (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z));
    (yaw, pitch, roll)
}

/// Phi(D_d, D), eq. 7: the rotation angle (rad, in `[0, pi]`) of `D_d^T D`.
///
/// Eq. 7 as printed, `arccos((tr(D_d^T D) - 1) / 2)`, loses half the digits
/// near 0 and near pi (the arccos slope is infinite there). This evaluates the
/// same angle as `atan2(sin, cos)`, with `sin Phi` taken from the skew part of
/// `D_d^T D`, which is accurate at both ends.
pub fn phi(d_d: &Matrix3<f64>, d: &Matrix3<f64>) -> f64 {
    let r = d_d.transpose() * d;
    let c = 0.5 * (r.trace() - 1.0);
    let s = 0.5 * Vector3::new(r[(2, 1)] - r[(1, 2)], r[(0, 2)] - r[(2, 0)], r[(1, 0)] - r[(0, 1)]).norm();
    s.atan2(c)
}

/// Phi of eq. 7 computed from quaternions: `2 atan2(|e_v|, |e4|)` with
/// `e = q_b (x) conj(q_d)`. Equal to [`phi`] of the two attitude matrices.
#[inline]
pub fn phi_quat(q_b: &Quat, q_d: &Quat) -> f64 {
    let e = product(q_b, &conjugate(q_d));
    2.0 * vector_part(&e).norm().atan2(e[3].abs())
}

/// `q / |q|`.
#[inline]
pub fn normalize(q: &Quat) -> Quat {
    q / q.norm()
}

/// The paper's quaternion as nalgebra's `UnitQuaternion` (w, i, j, k) = (q4, q1, q2, q3).
pub fn to_nalgebra(q: &Quat) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(q[3], q[0], q[1], q[2]))
}

/// nalgebra's `UnitQuaternion` as the paper's `[q1 q2 q3 q4]`.
pub fn from_nalgebra(u: &UnitQuaternion<f64>) -> Quat {
    Vector4::new(u.i, u.j, u.k, u.w)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn product_matches_q_matrix() {
        let q = normalize(&Vector4::new(0.1, -0.4, 0.3, 0.8));
        let p = normalize(&Vector4::new(-0.7, 0.2, 0.1, 0.5));
        assert_relative_eq!(product(&q, &p), q_matrix(&p) * q, epsilon = 1e-15);
    }

    #[test]
    fn p_is_s_with_last_row_negated() {
        let q = normalize(&Vector4::new(0.1, -0.4, 0.3, 0.8));
        let e = Matrix4::from_diagonal(&Vector4::new(1.0, 1.0, 1.0, -1.0));
        assert_relative_eq!(p_matrix(&q), e * s_matrix(&q), epsilon = 0.0);
        assert_relative_eq!(
            kinematics(&q, &Vector3::new(1.0, 2.0, 3.0)),
            -0.5 * s_matrix(&q) * Vector3::new(1.0, 2.0, 3.0),
            epsilon = 1e-15
        );
    }

    #[test]
    fn dcm_of_yaw_is_the_passive_rotation() {
        // Body yawed by +90 degrees: the reference x axis is the body -y axis.
        let q = from_axis_angle(&Vector3::z(), std::f64::consts::FRAC_PI_2);
        let xb = dcm(&q) * Vector3::x();
        assert_relative_eq!(xb, -Vector3::y(), epsilon = 1e-15);
    }

    #[test]
    fn from_dcm_at_180_degrees() {
        for axis in [Vector3::x(), Vector3::y(), Vector3::z(), Vector3::new(1.0, -2.0, 0.5).normalize()] {
            let q = from_axis_angle(&axis, std::f64::consts::PI);
            let back = from_dcm(&dcm(&q));
            let same = (back - q).norm().min((back + q).norm());
            assert!(same < 1e-14, "axis {axis:?}: {back:?} vs {q:?}");
        }
    }

    #[test]
    fn phi_is_accurate_near_zero_and_pi() {
        let a = Vector3::new(0.3, -0.2, 0.9).normalize();
        for angle in [1e-9, 1e-4, 1.0, std::f64::consts::PI - 1e-7] {
            let d = dcm(&from_axis_angle(&a, angle));
            assert_relative_eq!(phi(&Matrix3::identity(), &d), angle, max_relative = 1e-8);
        }
    }
}
