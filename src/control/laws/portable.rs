//! The peer laws (SE(3), PX4, INDI) and their filter, generic over the
//! scalar type (quadstep-alloc's [`Real`]: `f64` in the workbench, `f32` or
//! `f64` in firmware) and `no_std`. The workbench flies this code at `T = f64`
//! (se3.rs, px4.rs, indi.rs and filter.rs add what only the simulator needs:
//! its input type, the Lyapunov functions, the hover models), and `quadstep
//! export --lang rust` vendors this file verbatim as the exported crate's
//! `peers` module, so the exported law is the flown one, not a re-typing.
//!
//! So that the file stands alone in both crates it names only `core`,
//! nalgebra and quadstep_alloc, and carries the few quaternion operations it
//! needs (the paper's, scalar last, as src/quat.rs writes them, operation for
//! operation: `D(q)`, `q (x) p`). Literals are `f64` rounded once to `T`
//! ([`Real::of`]). Frames and units: quaternions `[q1, q2, q3, q4]`, `q_b`
//! taking reference-frame components to body-frame ones; rates in rad/s,
//! torques in N m, body axes; periods in s, cutoffs in Hz.

use nalgebra::{Matrix3, Vector3, Vector4};
use quadstep_alloc::real::clip;
use quadstep_alloc::{MixerMatrix, Real, RotorVector};

/// A quaternion, scalar last (the paper's eq. 1).
pub type Quat<T> = Vector4<T>;

#[inline]
fn of<T: Real>(x: f64) -> T {
    T::of(x)
}

/// `x` is NaN.
#[inline]
fn is_nan<T: Real>(x: T) -> bool {
    x.partial_cmp(&x).is_none()
}

/// The vector part `[q1 q2 q3]`.
#[inline]
pub fn vector_part<T: Real>(q: &Quat<T>) -> Vector3<T> {
    Vector3::new(q[0], q[1], q[2])
}

/// Conjugate (inverse for a unit `q`), eq. 2.
#[inline]
pub fn conjugate<T: Real>(q: &Quat<T>) -> Quat<T> {
    Vector4::new(-q[0], -q[1], -q[2], q[3])
}

/// The product `q (x) p = Q(p) q`, eq. 3 (src/quat.rs, `product`).
#[inline]
pub fn product<T: Real>(q: &Quat<T>, p: &Quat<T>) -> Quat<T> {
    let (q1, q2, q3, q4) = (q[0], q[1], q[2], q[3]);
    let (p1, p2, p3, p4) = (p[0], p[1], p[2], p[3]);
    Vector4::new(
        p4 * q1 + p3 * q2 - p2 * q3 + p1 * q4,
        -p3 * q1 + p4 * q2 + p1 * q3 + p2 * q4,
        p2 * q1 - p1 * q2 + p4 * q3 + p3 * q4,
        -p1 * q1 - p2 * q2 - p3 * q3 + p4 * q4,
    )
}

/// The cross-product matrix `[v x]`.
#[inline]
fn skew<T: Real>(v: &Vector3<T>) -> Matrix3<T> {
    let z = T::zero();
    Matrix3::new(z, -v[2], v[1], v[2], z, -v[0], -v[1], v[0], z)
}

/// The attitude matrix D(q) (reference -> body components):
/// `D = (q4^2 - |q_v|^2) I + 2 q_v q_v^T - 2 q4 [q_v x]` (src/quat.rs, `dcm`).
#[inline]
pub fn dcm<T: Real>(q: &Quat<T>) -> Matrix3<T> {
    let v = vector_part(q);
    let q4 = q[3];
    let two = of::<T>(2.0);
    Matrix3::identity() * (q4 * q4 - v.norm_squared()) + v * two * v.transpose() - skew(&v) * (two * q4)
}

/// `q / |q|`.
#[inline]
pub fn normalize<T: Real>(q: &Quat<T>) -> Quat<T> {
    q / q.norm()
}

/// The sign of `q` with a non-negative scalar part (PX4's `canonical`).
#[inline]
fn canonical<T: Real>(q: &Quat<T>) -> Quat<T> {
    if q[3] < T::zero() { -q } else { *q }
}

/// The body-frame rotation vector to the setpoint, `eq = 2 Im(canonical(q_b^-1 (x) q_d))`.
#[inline]
fn rotation_error<T: Real>(q_b: &Quat<T>, q_d: &Quat<T>) -> Vector3<T> {
    let q_e = canonical(&product(&conjugate(q_b), q_d));
    vector_part(&q_e) * of::<T>(2.0)
}

// ---------------------------------------------------------------------------
// The filter

/// A second-order Butterworth low-pass filter on each axis of a 3-vector,
/// ported from PX4-Autopilot `src/lib/mathlib/math/filter/LowPassFilter2p.hpp`
/// (`set_cutoff_frequency`, `apply`, `reset`): a biquad from the bilinear
/// transform with the cutoff pre-warped, in direct form II. Its sample rate
/// is the control rate, set by [`Butterworth2::set_dt`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Butterworth2<T: Real = f64> {
    /// Cutoff frequency (Hz); 0 passes the signal through.
    pub cutoff_hz: T,
    dt: T,
    b: [T; 3],
    a: [T; 2],
    d1: Vector3<T>,
    d2: Vector3<T>,
    started: bool,
}

impl<T: Real> Butterworth2<T> {
    /// A filter with cutoff `cutoff_hz` (Hz, >= 0; 0 or a cutoff at or past
    /// the Nyquist frequency passes the signal through).
    pub fn new(cutoff_hz: T) -> Self {
        let z = T::zero();
        Self {
            cutoff_hz,
            dt: z,
            b: [T::one(), z, z],
            a: [z, z],
            d1: Vector3::zeros(),
            d2: Vector3::zeros(),
            started: false,
        }
    }

    /// A filter whose signal starts at zero rather than at its first sample:
    /// for a difference of measurements (an angular acceleration from the
    /// gyro), whose first sample is mostly noise, while the vehicle starts at rest.
    pub fn at_rest(cutoff_hz: T) -> Self {
        let mut f = Self::new(cutoff_hz);
        f.started = true;
        f
    }

    /// Set the sample period `dt` (s, > 0), making the coefficients again if
    /// it changed (`LowPassFilter2p::set_cutoff_frequency`); any other `dt` is ignored.
    pub fn set_dt(&mut self, dt: T) {
        let z = T::zero();
        if dt == self.dt || is_nan(dt) || dt <= z {
            return;
        }
        self.dt = dt;
        let fs = T::one() / dt;
        if is_nan(self.cutoff_hz) || self.cutoff_hz <= z || self.cutoff_hz >= of::<T>(0.5) * fs {
            (self.b, self.a) = ([T::one(), z, z], [z, z]);
            return;
        }
        // 2 cos(pi/4): the f64 expression `2.0 * FRAC_PI_4.cos()` evaluates to SQRT_2 exactly.
        let two_cos = of::<T>(core::f64::consts::SQRT_2);
        let (one, two) = (T::one(), of::<T>(2.0));
        let ohm = (of::<T>(core::f64::consts::PI) * self.cutoff_hz / fs).tan();
        let c = one + two_cos * ohm + ohm * ohm;
        let b0 = ohm * ohm / c;
        self.b = [b0, two * b0, b0];
        self.a = [two * (ohm * ohm - one) / c, (one - two_cos * ohm + ohm * ohm) / c];
    }

    /// Filter one sample (`LowPassFilter2p::apply`); the first sample resets
    /// the filter to it (`reset`) unless the filter starts at rest.
    #[inline]
    pub fn apply(&mut self, x: &Vector3<T>) -> Vector3<T> {
        let [b0, b1, b2] = self.b;
        let [a1, a2] = self.a;
        if !self.started {
            self.started = true;
            let s = b0 + b1 + b2;
            self.d1 = x / s;
            self.d2 = self.d1;
        }
        let d0 = x - self.d1 * a1 - self.d2 * a2;
        let y = d0 * b0 + self.d1 * b1 + self.d2 * b2;
        self.d2 = self.d1;
        self.d1 = d0;
        y
    }
}

// ---------------------------------------------------------------------------
// SE(3)

/// The SO(3) attitude law of Lee, Leok and McClamroch (CDC 2010) in
/// RotorPy's form (`SE3Control.update`): gains as angular accelerations.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Se3Law<T: Real = f64> {
    /// k_R (1/s^2): angular acceleration per unit of `e_R`.
    pub k_r: T,
    /// k_w (1/s): angular acceleration per rad/s of `e_w`.
    pub k_w: T,
    /// The nominal inertia J (kg m^2, body).
    pub j: Matrix3<T>,
}

/// The vee map of a skew-symmetric matrix: `S = [v x]` gives `v`.
#[inline]
pub fn vee<T: Real>(s: &Matrix3<T>) -> Vector3<T> {
    Vector3::new(s[(2, 1)], s[(0, 2)], s[(1, 0)])
}

impl<T: Real> Se3Law<T> {
    /// The law with `k_R = k5` (1/s^2), `k_w = k6` (1/s) and nominal inertia `j` (kg m^2, body).
    pub fn new(k5: T, k6: T, j: &Matrix3<T>) -> Self {
        Self { k_r: k5, k_w: k6, j: *j }
    }

    /// `e_R = 1/2 (R_d^T R - R^T R_d)^vee` (Lee eq. 10), body frame; `R = D(q_b)^T`, `R_d = D(q_d)^T`.
    #[inline]
    pub fn e_r(q_b: &Quat<T>, q_d: &Quat<T>) -> Vector3<T> {
        let (r, r_d) = (dcm(q_b).transpose(), dcm(q_d).transpose());
        let m = r_d.transpose() * r;
        vee(&(m - m.transpose())) * of::<T>(0.5)
    }

    /// `Psi = 1/2 tr(I - R_d^T R)` (Lee eq. 8), in [0, 2].
    #[inline]
    pub fn psi(q_b: &Quat<T>, q_d: &Quat<T>) -> T {
        let (r, r_d) = (dcm(q_b).transpose(), dcm(q_d).transpose());
        of::<T>(0.5) * (of::<T>(3.0) - (r_d.transpose() * r).trace())
    }

    /// The torque `tau = J (-k_R e_R - k_w w) + w x J w` (N m, body) for a constant `q_d`.
    #[inline]
    pub fn tau(&self, q_b: &Quat<T>, w: &Vector3<T>, q_d: &Quat<T>) -> Vector3<T> {
        let e_r = Self::e_r(q_b, q_d);
        self.j * (e_r * -self.k_r - w * self.k_w) + w.cross(&(self.j * w))
    }

    /// The feed-forward for a moving `q_d` (Lee eq. 16): `J (k_w w_r + w_r_dot)`
    /// for the desired rate `w_r` (rad/s) and its derivative `w_r_dot` (rad/s^2), body axes.
    #[inline]
    pub fn feed_forward(&self, w_r: &Vector3<T>, w_r_dot: &Vector3<T>) -> Vector3<T> {
        self.j * (w_r * self.k_w + w_r_dot)
    }
}

// ---------------------------------------------------------------------------
// PX4

/// PX4's default `MC_ROLL_P` (1/s).
pub const PX4_ROLL_P: f64 = 6.5;
/// PX4's default `MC_YAW_P` (1/s).
pub const PX4_YAW_P: f64 = 2.8;
/// PX4's default `MC_YAW_WEIGHT` (-).
pub const PX4_YAW_WEIGHT: f64 = 0.4;
/// PX4's default `MC_ROLLRATE_P` (normalised torque per rad/s).
pub const PX4_ROLLRATE_P: f64 = 0.15;
/// PX4's default `MC_ROLLRATE_I`.
pub const PX4_ROLLRATE_I: f64 = 0.2;
/// PX4's default `MC_ROLLRATE_D`.
pub const PX4_ROLLRATE_D: f64 = 0.003;
/// PX4's default `MC_YAWRATE_P`.
pub const PX4_YAWRATE_P: f64 = 0.2;
/// PX4's default `MC_YAWRATE_I`.
pub const PX4_YAWRATE_I: f64 = 0.1;
/// PX4's default `MC_RR_INT_LIM`, `MC_PR_INT_LIM` and `MC_YR_INT_LIM` (normalised torque).
pub const PX4_INT_LIM: f64 = 0.3;
/// PX4's default `MC_ROLLRATE_MAX`, `MC_PITCHRATE_MAX`, `MC_YAWRATE_MAX` (rad/s).
pub const PX4_RATE_MAX: [f64; 3] = [
    220.0 * core::f64::consts::PI / 180.0,
    220.0 * core::f64::consts::PI / 180.0,
    200.0 * core::f64::consts::PI / 180.0,
];
/// PX4's default `IMU_GYRO_CUTOFF` (Hz).
pub const PX4_GYRO_CUTOFF_HZ: f64 = 40.0;
/// PX4's default `IMU_DGYRO_CUTOFF` (Hz).
pub const PX4_DGYRO_CUTOFF_HZ: f64 = 30.0;

/// PX4's attitude P and rate PID with their filters and state: see
/// src/control/laws/px4.rs for the port's sources and what is left out.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Px4Law<T: Real = f64> {
    /// Attitude P gains (1/s), roll, pitch, yaw (yaw before the yaw weight's compensation).
    pub att_p: Vector3<T>,
    /// Yaw weight (-, in [0, 1]).
    pub yaw_weight: T,
    /// Rate P gains (normalised torque per rad/s).
    pub rate_p: Vector3<T>,
    /// Rate I gains (normalised torque per rad).
    pub rate_i: Vector3<T>,
    /// Rate D gains (normalised torque per rad/s^2).
    pub rate_d: Vector3<T>,
    /// Integrator limits (normalised torque).
    pub int_lim: Vector3<T>,
    /// Rate limits (rad/s).
    pub rate_max: Vector3<T>,
    /// A normalised torque of 1 per axis (N m): [`torque_unit`].
    pub torque_unit: Vector3<T>,
    /// The rate integrator (normalised torque).
    pub rate_int: Vector3<T>,
    gyro: Butterworth2<T>,
    dgyro: Butterworth2<T>,
    /// The last step's rate (rad/s); `None` before the first step.
    last_w: Option<Vector3<T>>,
    /// The last step's time (s), for [`Px4Law::torque_at`].
    last_t: T,
}

/// `Quatf(src, dst)` of PX4's matrix library: the shortest-arc rotation
/// taking `src` to `dst`, with its 180-degree case.
fn shortest_arc<T: Real>(src: &Vector3<T>, dst: &Vector3<T>) -> Quat<T> {
    let mut cr = src.cross(dst);
    let dt = src.dot(dst);
    let q4 = if cr.norm() < of::<T>(1e-5) && dt < T::zero() {
        let a = src.abs();
        let axis = if a[0] < a[1] {
            if a[0] < a[2] { Vector3::x() } else { Vector3::z() }
        } else if a[1] < a[2] {
            Vector3::y()
        } else {
            Vector3::z()
        };
        cr = src.cross(&axis);
        T::zero()
    } else {
        dt + (src.norm_squared() * dst.norm_squared()).sqrt()
    };
    normalize(&Quat::new(cr[0], cr[1], cr[2], q4))
}

/// The body z axis in the reference frame (PX4's `dcm_z`).
#[inline]
fn z_axis<T: Real>(q: &Quat<T>) -> Vector3<T> {
    dcm(q).transpose().column(2).into_owned()
}

/// A normalised torque of 1 per axis (N m): the largest torque one rotor at
/// `speed_max` (rad/s) makes about that axis through `mixer`.
pub fn torque_unit<T: Real>(mixer: &MixerMatrix<T>, speed_max: T) -> Vector3<T> {
    let s2 = speed_max * speed_max;
    Vector3::from_fn(|i, _| (0..mixer.ncols()).map(|j| mixer[(i + 1, j)].abs()).fold(T::zero(), |m, x| m.max(x)) * s2)
}

impl<T: Real> Px4Law<T> {
    /// The law with `MC_ROLL_P = MC_PITCH_P = k5` (1/s), `MC_ROLLRATE_P =
    /// MC_PITCHRATE_P = k6`, PX4's ratios for every other gain, its default
    /// filters and no torque unit yet (NaN, so that it commands NaN until
    /// [`Px4Law::with_mixer`]); the inertia is not read (PX4's gains are normalised).
    pub fn new(k5: T, k6: T, _j: &Matrix3<T>) -> Self {
        let s = k6 / of(PX4_ROLLRATE_P);
        Self {
            att_p: Vector3::new(k5, k5, k5 * of(PX4_YAW_P) / of(PX4_ROLL_P)),
            yaw_weight: of(PX4_YAW_WEIGHT),
            rate_p: Vector3::new(k6, k6, of::<T>(PX4_YAWRATE_P) * s),
            rate_i: Vector3::new(of::<T>(PX4_ROLLRATE_I) * s, of::<T>(PX4_ROLLRATE_I) * s, of::<T>(PX4_YAWRATE_I) * s),
            rate_d: Vector3::new(of::<T>(PX4_ROLLRATE_D) * s, of::<T>(PX4_ROLLRATE_D) * s, T::zero()),
            int_lim: Vector3::repeat(of(PX4_INT_LIM)),
            rate_max: Vector3::new(of(PX4_RATE_MAX[0]), of(PX4_RATE_MAX[1]), of(PX4_RATE_MAX[2])),
            torque_unit: Vector3::repeat(of(f64::NAN)),
            rate_int: Vector3::zeros(),
            gyro: Butterworth2::new(of(PX4_GYRO_CUTOFF_HZ)),
            dgyro: Butterworth2::at_rest(of(PX4_DGYRO_CUTOFF_HZ)),
            last_w: None,
            last_t: T::zero(),
        }
    }

    /// The torque unit from the nominal mixer and the top rotor speed `speed_max` (rad/s).
    pub fn with_mixer(mut self, mixer: &MixerMatrix<T>, speed_max: T) -> Self {
        self.torque_unit = torque_unit(mixer, speed_max);
        self
    }

    /// The gyro's filter at `gyro_hz` and the angular acceleration's at `dgyro_hz` (Hz; 0: none), at rest.
    pub fn with_filters(mut self, gyro_hz: T, dgyro_hz: T) -> Self {
        self.gyro = Butterworth2::new(gyro_hz);
        self.dgyro = Butterworth2::at_rest(dgyro_hz);
        self.last_w = None;
        self
    }

    /// A step has been taken since the law was made or its filters set.
    pub fn started(&self) -> bool {
        self.last_w.is_some()
    }

    /// The cutoffs (Hz) of the gyro's filter and of the angular acceleration's.
    pub fn filter_cutoffs_hz(&self) -> (T, T) {
        (self.gyro.cutoff_hz, self.dgyro.cutoff_hz)
    }

    /// The rate setpoint of `AttitudeControl::update` (rad/s, body) for attitude `q` and setpoint `qd`.
    pub fn rate_setpoint(&self, q: &Quat<T>, qd: &Quat<T>) -> Vector3<T> {
        let one = T::one();
        let (e_z, e_z_d) = (z_axis(q), z_axis(qd));
        let mut qd_red = shortest_arc(&e_z, &e_z_d);
        let near_one = one - of::<T>(1e-5);
        if qd_red[0].abs() > near_one || qd_red[1].abs() > near_one {
            // Thrust axes opposite: full attitude control (PX4's corner case).
            qd_red = *qd;
        } else {
            qd_red = product(&qd_red, q);
        }
        let mut dyaw = canonical(&product(&conjugate(&qd_red), qd));
        dyaw[3] = clip(dyaw[3], -one, one);
        dyaw[2] = clip(dyaw[2], -one, one);
        let w = self.yaw_weight;
        let scaled = Quat::new(T::zero(), T::zero(), (w * dyaw[2].asin()).sin(), (w * dyaw[3].acos()).cos());
        let qd_w = product(&qd_red, &scaled);
        let qe = canonical(&product(&conjugate(q), &qd_w));
        let eq = vector_part(&qe) * of::<T>(2.0);
        let mut gain = self.att_p;
        if w > of::<T>(1e-4) {
            gain[2] /= w;
        }
        let sp = eq.component_mul(&gain);
        Vector3::from_fn(|i, _| clip(sp[i], -self.rate_max[i], self.rate_max[i]))
    }

    /// One step of `RateControl::update` and `updateIntegral`: the
    /// normalised torque for rate `rate`, setpoint `rate_sp` and angular
    /// acceleration `w_dot`, advancing the integrator by `dt` (s).
    pub fn rate_control(&mut self, rate: &Vector3<T>, rate_sp: &Vector3<T>, w_dot: &Vector3<T>, dt: T) -> Vector3<T> {
        let e = rate_sp - rate;
        let u = self.rate_p.component_mul(&e) + self.rate_int - self.rate_d.component_mul(w_dot);
        let cut = of::<T>(400f64.to_radians());
        for i in 0..3 {
            let f = e[i] / cut;
            let i_factor = (T::one() - f * f).max(T::zero());
            let next = self.rate_int[i] + i_factor * self.rate_i[i] * e[i] * dt;
            if next.is_finite() {
                self.rate_int[i] = clip(next, -self.int_lim[i], self.int_lim[i]);
            }
        }
        u
    }

    /// The torque (N m, body) for attitude `q_b`, rate `w` (rad/s) and
    /// setpoint `q_d`, `dt` (s) after the last step (not read at the first).
    pub fn torque_dt(&mut self, q_b: &Quat<T>, w: &Vector3<T>, q_d: &Quat<T>, dt: T) -> Vector3<T> {
        let dt = if self.last_w.is_some() { dt } else { T::zero() };
        let raw_dot = match self.last_w {
            Some(w0) if dt > T::zero() => (w - w0) / dt,
            _ => Vector3::zeros(),
        };
        self.last_w = Some(*w);
        self.gyro.set_dt(dt);
        self.dgyro.set_dt(dt);
        let rate = self.gyro.apply(w);
        let w_dot = self.dgyro.apply(&raw_dot);
        let sp = self.rate_setpoint(q_b, q_d);
        let u = self.rate_control(&rate, &sp, &w_dot, dt);
        u.component_mul(&self.torque_unit)
    }

    /// [`Px4Law::torque_dt`] for a step at time `t` (s): `dt` is the time since
    /// the last step, formed in `T` (the simulator's clock; firmware in `f32`
    /// should give `dt` from its own clock, as a float time of an hour rounds to 0.2 ms).
    pub fn torque_at(&mut self, t: T, q_b: &Quat<T>, w: &Vector3<T>, q_d: &Quat<T>) -> Vector3<T> {
        let dt = if self.last_w.is_some() { t - self.last_t } else { T::zero() };
        self.last_t = t;
        self.torque_dt(q_b, w, q_d, dt)
    }
}

// ---------------------------------------------------------------------------
// INDI

/// [assumption] The cutoff of INDI's filter (Hz): PX4's `IMU_DGYRO_CUTOFF`,
/// the filter a flight stack puts on the same gyro difference.
pub const INDI_CUTOFF_HZ: f64 = 30.0;

/// INDI (Smeur, Chu and de Croon, JGCD 2016, eq. 9, without adaptation) with
/// its gains, the nominal mixer and inertia, and its filter state: see
/// src/control/laws/indi.rs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IndiLaw<T: Real = f64> {
    /// k_att (1/s^2): angular acceleration per rad of attitude error.
    pub k_att: T,
    /// k_rate (1/s): angular acceleration per rad/s of rate.
    pub k_rate: T,
    /// The nominal inertia J (kg m^2, body).
    pub j: Matrix3<T>,
    /// The nominal mixer (wrench of squared rotor speeds); until
    /// [`IndiLaw::with_mixer`] gives one, the law commands NaN.
    pub mixer: MixerMatrix<T>,
    /// The virtual control `nu` of the last step (rad/s^2, body).
    pub nu: Vector3<T>,
    mixer_set: bool,
    w_dot_filter: Butterworth2<T>,
    tau_filter: Butterworth2<T>,
    /// The last step's rate (rad/s); `None` before the first step.
    last_w: Option<Vector3<T>>,
    /// The last step's time (s), for [`IndiLaw::torque_at`].
    last_t: T,
}

impl<T: Real> IndiLaw<T> {
    /// The law with `k_att = k5` (1/s^2), `k_rate = k6` (1/s), nominal inertia
    /// `j` (kg m^2, body) and the default filter; it needs
    /// [`IndiLaw::with_mixer`] before it flies.
    pub fn new(k5: T, k6: T, j: &Matrix3<T>) -> Self {
        Self {
            k_att: k5,
            k_rate: k6,
            j: *j,
            mixer: MixerMatrix::zeros(),
            nu: Vector3::zeros(),
            mixer_set: false,
            w_dot_filter: Butterworth2::at_rest(of(INDI_CUTOFF_HZ)),
            tau_filter: Butterworth2::new(of(INDI_CUTOFF_HZ)),
            last_w: None,
            last_t: T::zero(),
        }
    }

    /// The nominal mixer that turns the measured rotor speeds into torque.
    pub fn with_mixer(mut self, mixer: &MixerMatrix<T>) -> Self {
        (self.mixer, self.mixer_set) = (*mixer, true);
        self
    }

    /// A step has been taken since the law was made or its filter set.
    pub fn started(&self) -> bool {
        self.last_w.is_some()
    }

    /// The filter's cutoff (Hz; 0: no filter), the same for both measurements.
    pub fn cutoff_hz(&self) -> T {
        self.w_dot_filter.cutoff_hz
    }

    /// The filter's cutoff (Hz; 0: no filter), at rest.
    pub fn with_cutoff(mut self, cutoff_hz: T) -> Self {
        self.w_dot_filter = Butterworth2::at_rest(cutoff_hz);
        self.tau_filter = Butterworth2::new(cutoff_hz);
        self.last_w = None;
        self
    }

    /// The torque (N m, body) for attitude `q_b`, rate `w` (rad/s), setpoint
    /// `q_d` and measured rotor speeds (rad/s, the mixer's order), `dt` (s)
    /// after the last step (not read at the first).
    pub fn torque_dt(
        &mut self,
        q_b: &Quat<T>,
        w: &Vector3<T>,
        q_d: &Quat<T>,
        rotor_speeds: &RotorVector<T>,
        dt: T,
    ) -> Vector3<T> {
        if !self.mixer_set {
            return Vector3::repeat(of(f64::NAN));
        }
        let first = self.last_w.is_none();
        let dt = if first { T::zero() } else { dt };
        let raw_dot = match self.last_w {
            Some(w0) if dt > T::zero() => (w - w0) / dt,
            _ => Vector3::zeros(),
        };
        self.last_w = Some(*w);
        let om = rotor_speeds;
        let produced = self.mixer * om.component_mul(om);
        let tau_r = Vector3::new(produced[1], produced[2], produced[3]);
        self.w_dot_filter.set_dt(dt);
        self.tau_filter.set_dt(dt);
        let eq = rotation_error(q_b, q_d);
        self.nu = eq * self.k_att - w * self.k_rate;
        if first {
            // No measured angular acceleration yet: invert the model once.
            return self.j * self.nu + w.cross(&(self.j * w));
        }
        let w_dot_f = self.w_dot_filter.apply(&raw_dot);
        let tau_f = self.tau_filter.apply(&tau_r);
        tau_f + self.j * (self.nu - w_dot_f)
    }

    /// [`IndiLaw::torque_dt`] for a step at time `t` (s): `dt` is the time since
    /// the last step, formed in `T` (see [`Px4Law::torque_at`]).
    pub fn torque_at(
        &mut self,
        t: T,
        q_b: &Quat<T>,
        w: &Vector3<T>,
        q_d: &Quat<T>,
        rotor_speeds: &RotorVector<T>,
    ) -> Vector3<T> {
        if !self.mixer_set {
            return Vector3::repeat(of(f64::NAN));
        }
        let dt = if self.last_w.is_some() { t - self.last_t } else { T::zero() };
        self.last_t = t;
        self.torque_dt(q_b, w, q_d, rotor_speeds, dt)
    }
}
