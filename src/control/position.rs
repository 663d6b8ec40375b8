//! Position control, section 4.1 (eqs. 18-25): a P-D law on position with
//! limits on total thrust (`f_min..f_max`) and tilt (`phi_max`), producing the
//! total thrust `f` and the desired attitude `q_d` (with `D_d = D_3(psi) D_a(phi)`).
//!
//! # The circularity of eqs. 19-22, resolved
//!
//! Eq. 20 divides by `n_z`, which eq. 21 computes from `gamma_xy`, which
//! eq. 22 computes by dividing by `f`, which eq. 19 takes from eq. 20. Write
//! `a_z = g - k1 (r_z - r_dz) - k2 v_z` and `h = -k3 (r_xy - r_dxy) - k4 v_xy`
//! (demanded accelerations). Then eqs. 20 and 22 say `f n = m [h; a_z]`
//! whenever no limit acts, whose unique solution is `f = m |[h; a_z]|`,
//! `n = [h; a_z] / |[h; a_z]|`. This module computes that fixed point in
//! closed form, then applies the limits in the paper's order:
//!
//! 1. tilt (eq. 21): if `|n_xy| > sin phi_max`, `n_xy` is scaled to
//!    `sin phi_max` along `h` and `n_z = cos phi_max`, and eq. 20 gives
//!    `f = m a_z / cos phi_max`;
//! 2. thrust (eq. 19): `f` is clamped to `[f_min, f_max]`; when it is, eq. 22
//!    is re-evaluated with the clamped `f` (`n_xy = m h / f`, tilt-limited
//!    again) and `n_z = sqrt(1 - |n_xy|^2)`.
//!
//! If `a_z <= 0` (a demanded fall faster than gravity), `f = f_min` and `n`
//! follows step 2. The result always satisfies `f in [f_min, f_max]`,
//! `|n| = 1`, `n_z >= cos phi_max`; no iteration, no division by zero.
//!
//! # Desired attitude and the sign of `q_d`
//!
//! `D_a(phi)` rotates by `phi = arccos n_z` (eq. 24) about `a = k x n`
//! (eq. 23): its quaternion is `q_a = [a / (2 c); c]` with
//! `c = cos(phi / 2) = sqrt((1 + n_z) / 2)`, which is finite and smooth for
//! `n` vertical (`a = 0`, `q_a = identity`). `D_d = D_3(psi) D_a(phi)` is
//! `q_d = q_a (x) q_psi` (eq. 3: `D(q (x) p) = D(p) D(q)`). Both `q_d` and
//! `-q_d` describe `D_d`; the caller picks the sign with
//! [`choose_sign`] so that `q_d . q_b >= 0` (the error `e` then has
//! `e4 >= 0`, the shorter way round).

use nalgebra::Vector3;

use super::jet::Real;
use crate::quat::{self, Quat};

/// Position controller parameters (section 4.1), SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionParams {
    /// Altitude P gain k1 (s^-2).
    pub k1: f64,
    /// Altitude D gain k2 (s^-1).
    pub k2: f64,
    /// Horizontal P gain k3 (s^-2).
    pub k3: f64,
    /// Horizontal D gain k4 (s^-1).
    pub k4: f64,
    /// Lowest thrust f_min (N).
    pub f_min: f64,
    /// Highest thrust f_max (N).
    pub f_max: f64,
    /// Tilt limit phi_max (rad), in (0, pi/2).
    pub phi_max: f64,
    /// Heading psi (rad).
    pub psi: f64,
}

/// What a position controller sees at one control step (inertial frame, z up).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionInput {
    /// Time since the start of the run (s).
    pub t: f64,
    /// Measured position (m).
    pub r: Vector3<f64>,
    /// Measured velocity (m/s).
    pub v: Vector3<f64>,
    /// Reference position r_d(t) (m).
    pub r_d: Vector3<f64>,
    /// Reference velocity dr_d/dt (m/s).
    pub v_d: Vector3<f64>,
    /// Reference acceleration (m/s^2).
    pub a_d: Vector3<f64>,
    /// Reference jerk (m/s^3).
    pub j_d: Vector3<f64>,
    /// Reference snap (m/s^4).
    pub s_d: Vector3<f64>,
}

impl PositionInput {
    /// The input at time `t` for measured `r`, `v` and a reference at rest at `r_d`.
    pub fn at_rest(t: f64, r: Vector3<f64>, v: Vector3<f64>, r_d: Vector3<f64>) -> Self {
        let z = Vector3::zeros();
        Self { t, r, v, r_d, v_d: z, a_d: z, j_d: z, s_d: z }
    }
}

/// A position controller: measured position and velocity and the reference
/// in, total thrust `f` (N) and desired attitude `q_d` out. The paper's P-D
/// law ([`PositionController`]) implements it; so can a user's own.
pub trait PositionControl {
    /// The command for one control step.
    fn command(&mut self, input: &PositionInput) -> PositionCommand;

    /// The rate of the `q_d` it commands for `input` and its first two
    /// derivatives while the vehicle turns as `body`, for the attitude
    /// feed-forward ([`crate::control::feedforward`]); `None` (the default)
    /// when the controller cannot give them, and the attitude law then gets none.
    fn desired_rates(
        &self,
        _input: &PositionInput,
        _body: &super::desired::BodyMotion,
    ) -> Option<super::desired::DesiredRates> {
        None
    }
}

/// Output of the position controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionCommand {
    /// Total thrust f (N), within `[f_min, f_max]`.
    pub f: f64,
    /// Desired rotor-plane normal n (inertial, unit), eq. 18.
    pub n: Vector3<f64>,
    /// Desired attitude q_d (sign not yet chosen; see [`choose_sign`]).
    pub q_d: Quat,
    /// The thrust limit acted (eq. 19).
    pub thrust_limited: bool,
    /// The tilt limit acted (eq. 21).
    pub tilt_limited: bool,
}

/// The position controller with its constants precomputed (the hot-path form
/// of [`position_control`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionController {
    p: PositionParams,
    mass: f64,
    g: f64,
    s_max: f64,
    c_max: f64,
    q_psi: Quat,
}

impl PositionController {
    /// Gains and limits `p`, nominal mass (kg) and gravity (m/s^2).
    pub fn new(p: &PositionParams, mass: f64, g: f64) -> Self {
        let (s_max, c_max) = p.phi_max.sin_cos();
        let (s, c) = (0.5 * p.psi).sin_cos();
        Self { p: *p, mass, g, s_max, c_max, q_psi: Quat::new(0.0, 0.0, s, c) }
    }

    /// The gains and limits.
    pub fn params(&self) -> &PositionParams {
        &self.p
    }

    /// Eqs. 19-25 for position `r`, velocity `v` and reference `r_d` (inertial, m, m/s).
    #[inline]
    pub fn evaluate(&self, r: &Vector3<f64>, v: &Vector3<f64>, r_d: &Vector3<f64>) -> PositionCommand {
        let (f, n, thrust_limited, tilt_limited) = self.law([r.x, r.y, r.z], [v.x, v.y, v.z], [r_d.x, r_d.y, r_d.z]);
        let n = Vector3::new(n[0], n[1], n[2]);
        let [a1, a2, a3, c] = tilt_quaternion(&[n.x, n.y, n.z]);
        let q_a = Quat::new(a1, a2, a3, c);
        PositionCommand { f, n, q_d: quat::product(&q_a, &self.q_psi), thrust_limited, tilt_limited }
    }

    /// The heading quaternion `q_psi` (eq. 25).
    pub(crate) fn q_psi(&self) -> &Quat {
        &self.q_psi
    }

    /// The nominal mass (kg) and gravity (m/s^2) it was made with.
    pub(crate) fn mass_and_gravity(&self) -> (f64, f64) {
        (self.mass, self.g)
    }

    /// Eqs. 19-22 over any [`Real`]: thrust `f`, normal `n` and whether the
    /// thrust and tilt limits acted. With `f64` it is the command; with
    /// [`crate::control::jet::Jet`] inputs it also carries the command's time
    /// derivatives (those of the branch the limits take).
    #[inline]
    pub(crate) fn law<T: Real>(&self, r: [T; 3], v: [T; 3], r_d: [T; 3]) -> (T, [T; 3], bool, bool) {
        let (p, mass) = (&self.p, T::cst(self.mass));
        let a_z = T::cst(self.g) - T::cst(p.k1) * (r[2] - r_d[2]) - T::cst(p.k2) * v[2];
        let hx = T::cst(-p.k3) * (r[0] - r_d[0]) - T::cst(p.k4) * v[0];
        let hy = T::cst(-p.k3) * (r[1] - r_d[1]) - T::cst(p.k4) * v[1];
        let h_sq = hx * hx + hy * hy;
        let h_norm = h_sq.sqrt(); // magnitudes are far from overflow; hypot is 5x slower
        let (s_max, c_max) = (self.s_max, self.c_max);
        let mut tilt_limited = false;
        // Unconstrained fixed point of eqs. 20 and 22, then the tilt limit.
        let f_free = if a_z.value() > 0.0 {
            let total = (T::square_of_root(h_norm, h_sq) + a_z * a_z).sqrt();
            if h_norm.value() > s_max * total.value() {
                tilt_limited = true;
                mass * a_z / T::cst(c_max)
            } else {
                mass * total
            }
        } else {
            T::cst(f64::NEG_INFINITY)
        };
        // max/min, not clamp: no panic on hand-built limits
        let f = f_free.max(T::cst(p.f_min)).min(T::cst(p.f_max));
        let thrust_limited = f.value() != f_free.value();
        // Eqs. 21-22 with the final f.
        let mut nx = mass * hx / f;
        let mut ny = mass * hy / f;
        let n_xy = (nx * nx + ny * ny).sqrt();
        if n_xy.value() > s_max {
            tilt_limited = true;
            let scale = T::cst(s_max) / n_xy;
            nx = nx * scale;
            ny = ny * scale;
        }
        let nz = (T::cst(1.0) - (nx * nx + ny * ny)).max(T::cst(0.0)).sqrt();
        (f, [nx, ny, nz], thrust_limited, tilt_limited)
    }
}

/// Eqs. 19-25. `r`, `v`, `r_d` inertial (m, m/s); `mass` (kg), `g` (m/s^2).
pub fn position_control(
    p: &PositionParams,
    mass: f64,
    g: f64,
    r: &Vector3<f64>,
    v: &Vector3<f64>,
    r_d: &Vector3<f64>,
) -> PositionCommand {
    PositionController::new(p, mass, g).evaluate(r, v, r_d)
}

impl PositionControl for PositionController {
    #[inline]
    fn command(&mut self, input: &PositionInput) -> PositionCommand {
        self.evaluate(&input.r, &input.v, &input.r_d)
    }

    fn desired_rates(
        &self,
        input: &PositionInput,
        body: &super::desired::BodyMotion,
    ) -> Option<super::desired::DesiredRates> {
        Some(PositionController::desired_rates(self, input, body))
    }
}

/// `D_a(phi)` of eqs. 23-24 as a quaternion `[q1 q2 q3 q4]`: rotation by
/// `phi = arccos n_z` about `a = k x n`, over any [`Real`].
#[inline]
pub(crate) fn tilt_quaternion<T: Real>(n: &[T; 3]) -> [T; 4] {
    let c = (T::cst(0.5) * (T::cst(1.0) + n[2])).max(T::cst(0.0)).sqrt();
    // a = k x n = (-n_y, n_x, 0), eq. 23; q_a = [a / (2c); c]. For n within
    // the tilt limit (< 90 degrees) c >= cos(45 deg), so the division is safe.
    let inv = T::cst(0.5) / c.max(T::cst(1e-12));
    [-n[1] * inv, n[0] * inv, T::cst(0.0), c]
}

/// Eqs. 23-25: `q_d = q_a (x) q_psi` for the unit normal `n` (inertial) and heading `psi` (rad).
pub fn desired_attitude(n: &Vector3<f64>, psi: f64) -> Quat {
    let (s, co) = (0.5 * psi).sin_cos();
    let [a1, a2, a3, c] = tilt_quaternion(&[n.x, n.y, n.z]);
    quat::product(&Quat::new(a1, a2, a3, c), &Quat::new(0.0, 0.0, s, co))
}

/// The sign of `q_d` used by the attitude laws: the one with `q_d . q_b >= 0`.
#[inline]
pub fn choose_sign(q_d: &Quat, q_b: &Quat) -> Quat {
    if q_d.dot(q_b) < 0.0 { -q_d } else { *q_d }
}
