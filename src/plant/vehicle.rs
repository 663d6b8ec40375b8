//! The nominal airframe and rotors of a vehicle, SI: what the plant is built
//! from and what the controllers and the allocator assume.

use nalgebra::Matrix3;

use crate::allocation::geometry::RotorGeometry;

/// Airframe and rotors, SI.
#[derive(Debug, Clone, PartialEq)]
pub struct Vehicle {
    /// Mass m (kg).
    pub mass: f64,
    /// Gravitational acceleration g (m/s^2), along `-z` inertial.
    pub gravity: f64,
    /// Inertia tensor J (kg m^2, body axes), symmetric positive definite.
    pub inertia: Matrix3<f64>,
    /// Rotor layout and coefficients (the mixer).
    pub geometry: RotorGeometry,
    /// Arm length l (m).
    pub arm_length: f64,
    /// Lowest rotor speed (rad/s).
    pub speed_min: f64,
    /// Highest rotor speed (rad/s).
    pub speed_max: f64,
    /// Motor DC gain k_m (-), eq. 16.
    pub k_m: f64,
    /// Motor time constant tau_m (s), eq. 16; 0 for an instantaneous motor.
    pub tau_m: f64,
}

impl Vehicle {
    /// Hover rotor speed (rad/s) if all rotors share the load equally.
    pub fn hover_speed(&self) -> f64 {
        let kf_sum: f64 = self.geometry.rotors().iter().map(|r| r.k_f).sum();
        (self.mass * self.gravity / kf_sum).sqrt()
    }

    /// Total thrust of all rotors at `speed` (N).
    pub fn thrust_at(&self, speed: f64) -> f64 {
        self.geometry.rotors().iter().map(|r| r.k_f * speed * speed).sum()
    }
}
