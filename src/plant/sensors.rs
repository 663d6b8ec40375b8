//! Sensors (Table 2): a rate gyro with constant bias and white noise, and an
//! attitude sensor that reports ZYX Euler angles with constant bias and white
//! noise. Position and velocity are exact unless a noise level is configured.
//!
//! Noise is drawn once per control period (the rate at which the controller
//! samples; an assumption recorded in `configs/paper.toml`). The bias is drawn
//! once per run: magnitude from the configuration, sign per axis by
//! [`BiasSign`].

use nalgebra::Vector3;
use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};

use crate::plant::disturbance::normal3;
use crate::quat::{self, Quat};

/// How the sign of each sensor bias is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BiasSign {
    /// Each axis independently +1 or -1 with equal probability, per run.
    Random,
    /// All +1.
    Positive,
}

/// Sensor error parameters, SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorParams {
    /// Gyro bias magnitude per axis (rad/s).
    pub gyro_bias: f64,
    /// Gyro white-noise variance per sample (rad^2/s^2).
    pub gyro_noise_variance: f64,
    /// Euler-angle bias magnitude per angle (rad).
    pub euler_bias: f64,
    /// Euler-angle white-noise variance per sample (rad^2).
    pub euler_noise_variance: f64,
    /// How bias signs are drawn.
    pub bias_sign: BiasSign,
    /// Position noise std (m).
    pub position_noise_std: f64,
    /// Velocity noise std (m/s).
    pub velocity_noise_std: f64,
}

impl SensorParams {
    /// Perfect sensors.
    pub fn ideal() -> Self {
        Self {
            gyro_bias: 0.0,
            gyro_noise_variance: 0.0,
            euler_bias: 0.0,
            euler_noise_variance: 0.0,
            bias_sign: BiasSign::Positive,
            position_noise_std: 0.0,
            velocity_noise_std: 0.0,
        }
    }
}

impl Default for SensorParams {
    /// Perfect sensors.
    fn default() -> Self {
        Self::ideal()
    }
}

/// What the controller sees at one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    /// Position (inertial, m).
    pub r: Vector3<f64>,
    /// Velocity (inertial, m/s).
    pub v: Vector3<f64>,
    /// Attitude estimate rebuilt from the measured Euler angles.
    pub q: Quat,
    /// Measured body rate (body, rad/s).
    pub w: Vector3<f64>,
}

/// One run's sensor set, with its biases fixed.
#[derive(Debug, Clone, PartialEq)]
pub struct Sensors {
    gyro_bias: Vector3<f64>,
    gyro_std: f64,
    euler_bias: Vector3<f64>,
    euler_std: f64,
    position_std: f64,
    velocity_std: f64,
}

fn bias<R: Rng>(magnitude: f64, sign: BiasSign, rng: &mut R) -> Vector3<f64> {
    let mut b = Vector3::from_element(magnitude);
    if sign == BiasSign::Random {
        for i in 0..3 {
            if rng.random::<bool>() {
                b[i] = -b[i];
            }
        }
    }
    b
}

impl Sensors {
    /// Draw this run's biases.
    pub fn new<R: Rng>(p: &SensorParams, rng: &mut R) -> Self {
        Self {
            gyro_bias: bias(p.gyro_bias, p.bias_sign, rng),
            gyro_std: p.gyro_noise_variance.sqrt(),
            euler_bias: bias(p.euler_bias, p.bias_sign, rng),
            euler_std: p.euler_noise_variance.sqrt(),
            position_std: p.position_noise_std,
            velocity_std: p.velocity_noise_std,
        }
    }

    /// Perfect sensors.
    pub fn ideal() -> Self {
        Self {
            gyro_bias: Vector3::zeros(),
            gyro_std: 0.0,
            euler_bias: Vector3::zeros(),
            euler_std: 0.0,
            position_std: 0.0,
            velocity_std: 0.0,
        }
    }

    /// The gyro bias of this run (rad/s).
    pub fn gyro_bias(&self) -> Vector3<f64> {
        self.gyro_bias
    }

    /// Sample the sensors at the true state.
    #[inline]
    pub fn measure<R: Rng>(
        &self,
        r: &Vector3<f64>,
        v: &Vector3<f64>,
        q: &Quat,
        w: &Vector3<f64>,
        rng: &mut R,
    ) -> Measurement {
        let mut m = Measurement { r: *r, v: *v, q: *q, w: *w + self.gyro_bias };
        if self.gyro_std > 0.0 {
            m.w += normal3(rng) * self.gyro_std;
        }
        if self.euler_std > 0.0 || self.euler_bias != Vector3::zeros() {
            let (yaw, pitch, roll) = quat::to_euler_zyx(q);
            let mut e = Vector3::new(yaw, pitch, roll) + self.euler_bias;
            if self.euler_std > 0.0 {
                e += normal3(rng) * self.euler_std;
            }
            m.q = quat::from_euler_zyx(e[0], e[1], e[2]);
        }
        if self.position_std > 0.0 {
            m.r += normal3(rng) * self.position_std;
        }
        if self.velocity_std > 0.0 {
            m.v += normal3(rng) * self.velocity_std;
        }
        m
    }
}
