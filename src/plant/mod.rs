//! The 6-DOF plant of section 3: rigid body (eqs. 8-11), rotors (eqs. 14-16),
//! Gauss-Markov disturbances (eqs. 12-13), sensors (Table 2) and the per-run
//! model error.
//!
//! Frames: `r`, `v` in the inertial frame (z up, m and m/s); `q` is `q_b`
//! (body -> reference, [`crate::quat`]); `w` is the body rate in body
//! components (rad/s); disturbance force and torque are in the body frame.
//!
//! ```text
//! r_dot = v                                     (8)
//! m v_dot = f D^T k - m g k + D^T F_p           (9)
//! q_dot = -1/2 S(q) w                          (10)
//! J w_dot = tau_b + tau_p - w x J w            (11)
//! ```

pub mod disturbance;
pub mod rotors;
pub mod sensors;
pub mod vehicle;

use nalgebra::{Matrix3, Vector3};
use rand::{Rng, RngExt};
use thiserror::Error;

use crate::allocation::geometry::{GeometryError, MixerMatrix, RotorGeometry, RotorVector, Wrench};
use crate::quat::{self, Quat};
pub use disturbance::DisturbanceParams;
pub use rotors::RotorBank;
pub use sensors::{BiasSign, SensorParams};
pub use vehicle::Vehicle;

/// The full plant state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantState {
    /// Position of the centre of mass (inertial, m).
    pub r: Vector3<f64>,
    /// Velocity (inertial, m/s).
    pub v: Vector3<f64>,
    /// Attitude q_b (unit, scalar last).
    pub q: Quat,
    /// Body rate (body, rad/s).
    pub w: Vector3<f64>,
    /// Rotor speeds (rad/s); entries past the rotor count are zero.
    pub rotor: RotorVector,
}

impl PlantState {
    /// At rest at `r`, level, rotors at `rotor_speed`.
    pub fn at_rest(r: Vector3<f64>, rotor_speed: f64, n: usize) -> Self {
        let mut rotor = RotorVector::zeros();
        for i in 0..n {
            rotor[i] = rotor_speed;
        }
        Self { r, v: Vector3::zeros(), q: quat::identity(), w: Vector3::zeros(), rotor }
    }
}

/// Why a plant could not be built.
#[derive(Debug, Error)]
pub enum PlantError {
    /// The (possibly perturbed) inertia is not symmetric positive definite.
    #[error("the inertia is not positive definite (or the model error made it so)")]
    InertiaNotPositiveDefinite,
    /// A value of a hand-built vehicle is out of range.
    #[error("vehicle.{field} = {value} is not allowed: {allowed}")]
    Invalid {
        /// The field of [`Vehicle`].
        field: &'static str,
        /// The value.
        value: f64,
        /// What is allowed.
        allowed: &'static str,
    },
    /// The perturbed rotor layout is unusable.
    #[error(transparent)]
    Geometry(#[from] GeometryError),
}

/// The true vehicle of one run (possibly perturbed from the nominal one).
#[derive(Debug, Clone, PartialEq)]
pub struct Plant {
    /// Mass (kg).
    pub mass: f64,
    /// Gravity (m/s^2).
    pub gravity: f64,
    /// Inertia J (body, kg m^2).
    pub inertia: Matrix3<f64>,
    inertia_inv: Matrix3<f64>,
    /// True rotor layout.
    pub geometry: RotorGeometry,
    mixer: MixerMatrix,
    /// Rotor dynamics.
    pub rotors: RotorBank,
}

/// Derivative of the rigid-body part of the state.
#[derive(Clone, Copy)]
struct Rate {
    r: Vector3<f64>,
    v: Vector3<f64>,
    q: Quat,
    w: Vector3<f64>,
}

/// `D(q)^T k`, the body z axis in reference components (the third row of `D`).
#[inline]
pub fn body_z(q: &Quat) -> Vector3<f64> {
    let (q1, q2, q3, q4) = (q[0], q[1], q[2], q[3]);
    Vector3::new(2.0 * (q1 * q3 + q2 * q4), 2.0 * (q2 * q3 - q1 * q4), q4 * q4 + q3 * q3 - q1 * q1 - q2 * q2)
}

/// `D(q)^T v`: body components to reference components, without forming D:
/// `(q4^2 - |q_v|^2) v + 2 q_v (q_v . v) + 2 q4 (q_v x v)`.
#[inline]
pub fn to_reference(q: &Quat, v: &Vector3<f64>) -> Vector3<f64> {
    let qv = Vector3::new(q[0], q[1], q[2]);
    v * (q[3] * q[3] - qv.norm_squared()) + qv * (2.0 * qv.dot(v)) + qv.cross(v) * (2.0 * q[3])
}

impl Plant {
    /// The nominal vehicle, unperturbed (an error if its inertia is not
    /// symmetric positive definite).
    pub fn nominal(v: &Vehicle) -> Result<Self, PlantError> {
        Self::build(v, v.inertia, v.geometry.clone())
    }

    fn build(v: &Vehicle, inertia: Matrix3<f64>, geometry: RotorGeometry) -> Result<Self, PlantError> {
        let bad = |field, value, allowed| Err(PlantError::Invalid { field, value, allowed });
        if !(v.mass.is_finite() && v.mass > 0.0) {
            return bad("mass", v.mass, "finite and > 0");
        }
        if !(v.gravity.is_finite() && v.gravity >= 0.0) {
            return bad("gravity", v.gravity, "finite and >= 0");
        }
        if !(v.speed_min.is_finite() && v.speed_min >= 0.0) {
            return bad("speed_min", v.speed_min, "finite and >= 0");
        }
        if !(v.speed_max.is_finite() && v.speed_max > v.speed_min) {
            return bad("speed_max", v.speed_max, "finite and > speed_min");
        }
        if !(v.k_m.is_finite() && v.k_m > 0.0) {
            return bad("k_m", v.k_m, "finite and > 0");
        }
        if !(v.tau_m.is_finite() && v.tau_m >= 0.0) {
            return bad("tau_m", v.tau_m, "finite and >= 0");
        }
        let chol = inertia.cholesky().ok_or(PlantError::InertiaNotPositiveDefinite)?;
        let mixer = *geometry.mixer();
        Ok(Self {
            mass: v.mass,
            gravity: v.gravity,
            inertia,
            inertia_inv: chol.inverse(),
            rotors: RotorBank {
                n: geometry.len(),
                k_m: v.k_m,
                tau_m: v.tau_m,
                speed_min: v.speed_min,
                speed_max: v.speed_max,
            },
            geometry,
            mixer,
        })
    }

    /// A vehicle whose six inertia entries and each rotor's `k_f`, `k_tau`
    /// are scaled by independent factors uniform in `[1 - rel, 1 + rel]`
    /// (the paper's +-1 % model error). Mass is kept (the paper perturbs
    /// only J and the rotor constants).
    pub fn perturbed<R: Rng>(v: &Vehicle, rel: f64, rng: &mut R) -> Result<Self, PlantError> {
        let mut draw = || if rel > 0.0 { 1.0 + rng.random_range(-rel..=rel) } else { 1.0 };
        let j = v.inertia;
        let (sxx, syy, szz, sxy, sxz, syz) = (draw(), draw(), draw(), draw(), draw(), draw());
        let inertia = Matrix3::new(
            j[(0, 0)] * sxx,
            j[(0, 1)] * sxy,
            j[(0, 2)] * sxz,
            j[(1, 0)] * sxy,
            j[(1, 1)] * syy,
            j[(1, 2)] * syz,
            j[(2, 0)] * sxz,
            j[(2, 1)] * syz,
            j[(2, 2)] * szz,
        );
        let n = v.geometry.len();
        let kf: Vec<f64> = (0..n).map(|_| draw()).collect();
        let kt: Vec<f64> = (0..n).map(|_| draw()).collect();
        let geometry = v.geometry.with_scaled_coefficients(&kf, &kt)?;
        Self::build(v, inertia, geometry)
    }

    /// Wrench `[f, tau_x, tau_y, tau_z]` (body) of the rotor speeds (rad/s), eqs. 14-15.
    #[inline]
    pub fn wrench(&self, speeds: &RotorVector) -> Wrench {
        // M (Omega o Omega) over the rotors in use: the columns past `n` are
        // zero, and they would only add +0.0 (nalgebra sums column by column
        // in this same order, so the result is the same to the bit).
        let n = self.rotors.n;
        let mut w = self.mixer.column(0) * (speeds[0] * speeds[0]);
        for i in 1..n {
            w += self.mixer.column(i) * (speeds[i] * speeds[i]);
        }
        w
    }

    // Always inlined: called four times per plant step, it was a separate
    // function and a seventh of a control step (perf).
    #[inline(always)]
    fn rate(
        &self,
        v: &Vector3<f64>,
        q: &Quat,
        w: &Vector3<f64>,
        wrench: &Wrench,
        f_p: &Vector3<f64>,
        tau_p: &Vector3<f64>,
    ) -> Rate {
        let z_b = body_z(q);
        let mut acc = z_b * (wrench[0] / self.mass);
        acc.z -= self.gravity;
        if *f_p != Vector3::zeros() {
            acc += to_reference(q, f_p) / self.mass;
        }
        let tau = Vector3::new(wrench[1], wrench[2], wrench[3]) + tau_p;
        let jw = self.inertia * w;
        Rate { r: *v, v: acc, q: quat::kinematics(q, w), w: self.inertia_inv * (tau - w.cross(&jw)) }
    }

    /// Advance `h` seconds with the rotor command `target` held (already
    /// clamped, see [`RotorBank::target`]) and the disturbances held:
    /// classical RK4 on `(r, v, q, w)`, with the rotor speeds taken from their
    /// exact solution at each stage time; the quaternion is renormalised after
    /// the step (RK4 drift is O(h^5) per step, the renormalisation removes it).
    #[inline]
    pub fn step(&self, s: &mut PlantState, target: &RotorVector, h: f64, f_p: &Vector3<f64>, tau_p: &Vector3<f64>) {
        let decay = (self.rotors.decay(0.5 * h), self.rotors.decay(h));
        self.step_with_decay(s, target, h, decay, f_p, tau_p);
    }

    /// [`Plant::step`] with the rotor decay factors `(exp(-h / (2 tau_m)),
    /// exp(-h / tau_m))` precomputed by the caller (the simulator's fixed step).
    #[inline]
    pub fn step_with_decay(
        &self,
        s: &mut PlantState,
        target: &RotorVector,
        h: f64,
        (d_half, d_full): (f64, f64),
        f_p: &Vector3<f64>,
        tau_p: &Vector3<f64>,
    ) {
        self.step_from(s, &self.wrench(&s.rotor), target, h, (d_half, d_full), f_p, tau_p);
    }

    /// [`Plant::step_with_decay`] with the wrench of the rotors' speeds at
    /// the start, `wrench_start = self.wrench(&s.rotor)`, given by the
    /// caller (the end wrench of the previous step); returns the wrench of
    /// the speeds at the end, for the next step.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub fn step_from(
        &self,
        s: &mut PlantState,
        wrench_start: &Wrench,
        target: &RotorVector,
        h: f64,
        (d_half, d_full): (f64, f64),
        f_p: &Vector3<f64>,
        tau_p: &Vector3<f64>,
    ) -> Wrench {
        let rotor_half = self.rotors.advance(&s.rotor, target, d_half);
        let rotor_end = self.rotors.advance(&s.rotor, target, d_full);
        let wrench_half = self.wrench(&rotor_half);
        let wrench_end = self.wrench(&rotor_end);
        let k1 = self.rate(&s.v, &s.q, &s.w, wrench_start, f_p, tau_p);
        let hh = 0.5 * h;
        let k2 = self.rate(&(s.v + k1.v * hh), &(s.q + k1.q * hh), &(s.w + k1.w * hh), &wrench_half, f_p, tau_p);
        let k3 = self.rate(&(s.v + k2.v * hh), &(s.q + k2.q * hh), &(s.w + k2.w * hh), &wrench_half, f_p, tau_p);
        let k4 = self.rate(&(s.v + k3.v * h), &(s.q + k3.q * h), &(s.w + k3.w * h), &wrench_end, f_p, tau_p);
        let h6 = h / 6.0;
        s.r += (k1.r + (k2.r + k3.r) * 2.0 + k4.r) * h6;
        s.v += (k1.v + (k2.v + k3.v) * 2.0 + k4.v) * h6;
        s.q = quat::normalize(&(s.q + (k1.q + (k2.q + k3.q) * 2.0 + k4.q) * h6));
        s.w += (k1.w + (k2.w + k3.w) * 2.0 + k4.w) * h6;
        s.rotor = rotor_end;
        wrench_end
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn body_z_is_the_third_row_of_d() {
        for k in 0..50 {
            let a = k as f64 * 0.37;
            let q = quat::normalize(&Quat::new(a.sin(), (2.0 * a).cos(), 0.3 - a.cos(), 0.5 + (0.7 * a).sin()));
            let expect = quat::dcm(&q).transpose() * Vector3::z();
            assert!((body_z(&q) - expect).norm() < 1e-14);
        }
    }

    #[test]
    fn to_reference_is_d_transpose() {
        for k in 0..50 {
            let a = k as f64 * 0.61;
            let q = quat::normalize(&Quat::new(a.cos(), 0.2 - a.sin(), (1.3 * a).cos(), 0.1 + a.sin()));
            let v = Vector3::new(1.0 - a, a.sin(), 0.5);
            assert!((to_reference(&q, &v) - quat::dcm(&q).transpose() * v).norm() < 1e-14);
        }
    }
}
