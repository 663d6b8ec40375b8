//! The second-order Butterworth low-pass filter the PX4 and INDI laws put on
//! their measured signals, per axis of a 3-vector. Ported from PX4-Autopilot
//! `src/lib/mathlib/math/filter/LowPassFilter2p.hpp` (`set_cutoff_frequency`,
//! `apply`, `reset`): a biquad from the bilinear transform with the cutoff
//! pre-warped, in direct form II.
//!
//! The sample rate is the control rate, which a law learns from the time
//! between its steps ([`Butterworth2::set_dt`]): the coefficients are made
//! again only when that changes.
//!
//! The filter itself is generic over the scalar type and lives in
//! [`super::portable`], which the Rust export vendors.

pub use super::portable::Butterworth2;

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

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
