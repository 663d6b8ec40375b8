//! The second-order Butterworth low-pass filter the PX4 and INDI laws put on
//! their measured signals, per axis of a 3-vector. Ported from PX4-Autopilot
//! `src/lib/mathlib/math/filter/LowPassFilter2p.hpp` (`set_cutoff_frequency`,
//! `apply`, `reset`): a biquad from the bilinear transform with the cutoff
//! pre-warped, in direct form II.
//!
//! The sample rate is the control rate, which a law learns from the time
//! between its steps ([`Butterworth2::set_dt`]): the coefficients are made
//! again only when that changes.

use nalgebra::Vector3;

/// A second-order Butterworth low-pass filter on each axis of a 3-vector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Butterworth2 {
    /// Cutoff frequency (Hz); 0 passes the signal through.
    pub cutoff_hz: f64,
    dt: f64,
    b: [f64; 3],
    a: [f64; 2],
    d1: Vector3<f64>,
    d2: Vector3<f64>,
    started: bool,
}

impl Butterworth2 {
    /// A filter with cutoff `cutoff_hz` (Hz, >= 0; 0 or a cutoff at or past
    /// the Nyquist frequency passes the signal through).
    pub fn new(cutoff_hz: f64) -> Self {
        Self {
            cutoff_hz,
            dt: 0.0,
            b: [1.0, 0.0, 0.0],
            a: [0.0, 0.0],
            d1: Vector3::zeros(),
            d2: Vector3::zeros(),
            started: false,
        }
    }

    /// A filter with cutoff `cutoff_hz` whose signal starts at zero rather
    /// than at its first sample: for a difference of measurements (an
    /// angular acceleration from the gyro), whose first sample is mostly
    /// noise, while the vehicle starts at rest.
    pub fn at_rest(cutoff_hz: f64) -> Self {
        Self { started: true, ..Self::new(cutoff_hz) }
    }

    /// Set the sample period `dt` (s, > 0), making the coefficients again if
    /// it changed (`LowPassFilter2p::set_cutoff_frequency`).
    pub fn set_dt(&mut self, dt: f64) {
        if dt == self.dt || dt.is_nan() || dt <= 0.0 {
            return;
        }
        self.dt = dt;
        let fs = 1.0 / dt;
        if self.cutoff_hz.is_nan() || self.cutoff_hz <= 0.0 || self.cutoff_hz >= 0.5 * fs {
            (self.b, self.a) = ([1.0, 0.0, 0.0], [0.0, 0.0]);
            return;
        }
        let ohm = (std::f64::consts::PI * self.cutoff_hz / fs).tan();
        let c = 1.0 + 2.0 * std::f64::consts::FRAC_PI_4.cos() * ohm + ohm * ohm;
        let b0 = ohm * ohm / c;
        self.b = [b0, 2.0 * b0, b0];
        self.a = [2.0 * (ohm * ohm - 1.0) / c, (1.0 - 2.0 * std::f64::consts::FRAC_PI_4.cos() * ohm + ohm * ohm) / c];
    }

    /// Filter one sample (`LowPassFilter2p::apply`); the first sample resets
    /// the filter to it (`reset`), so the output starts at the signal.
    #[inline]
    pub fn apply(&mut self, x: &Vector3<f64>) -> Vector3<f64> {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unit_dc_gain_and_attenuation_past_the_cutoff() {
        let mut f = Butterworth2::new(30.0);
        f.set_dt(1e-3);
        let mut y = Vector3::zeros();
        for _ in 0..500 {
            y = f.apply(&Vector3::new(1.0, -2.0, 0.5));
        }
        assert!((y - Vector3::new(1.0, -2.0, 0.5)).norm() < 1e-9, "{y}");
        // A 200 Hz sine is attenuated to about (30/200)^2 = 2 %.
        let mut f = Butterworth2::new(30.0);
        f.set_dt(1e-3);
        let mut peak: f64 = 0.0;
        for k in 0..2000 {
            let x = (2.0 * std::f64::consts::PI * 200.0 * k as f64 * 1e-3).sin();
            let y = f.apply(&Vector3::new(x, 0.0, 0.0))[0];
            if k > 1000 {
                peak = peak.max(y.abs());
            }
        }
        assert!(peak < 0.05, "{peak}");
        // At rest, the first sample enters the filter from zero.
        let mut f = Butterworth2::at_rest(30.0);
        f.set_dt(1e-3);
        let y = f.apply(&Vector3::new(100.0, 0.0, 0.0));
        assert!(y[0] > 0.0 && y[0] < 1.0, "{y}");
        // Cutoff 0 passes the signal through.
        let mut f = Butterworth2::new(0.0);
        f.set_dt(1e-3);
        assert_eq!(f.apply(&Vector3::new(3.0, 2.0, 1.0)), Vector3::new(3.0, 2.0, 1.0));
    }
}
