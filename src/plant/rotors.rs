//! Rotor speed dynamics, eq. 16: `Omega(s) / Omega_bar(s) = k_m / (tau_m s + 1)`.
//!
//! Over one control period the command is held (zero-order hold), so the speed
//! follows the exact solution `Omega(t) = c + (Omega_0 - c) exp(-t / tau_m)`
//! with the target `c = clamp(k_m Omega_bar, Omega_min, Omega_max)`. Every
//! intermediate speed is a convex combination of `Omega_0` and `c`, both
//! inside the limits, so the speed is never outside `[Omega_min, Omega_max]`,
//! not even transiently at an integrator stage.

use crate::allocation::geometry::RotorVector;

/// First-order rotor bank with speed limits (rad/s).
#[derive(Debug, Clone, PartialEq)]
pub struct RotorBank {
    /// Number of rotors in use.
    pub n: usize,
    /// Motor gain k_m (-).
    pub k_m: f64,
    /// Motor time constant tau_m (s); 0 means the speed follows the command at once.
    pub tau_m: f64,
    /// Lowest speed (rad/s).
    pub speed_min: f64,
    /// Highest speed (rad/s).
    pub speed_max: f64,
}

impl RotorBank {
    /// The speed each rotor settles to for the held command `omega_bar` (rad/s).
    #[inline]
    pub fn target(&self, omega_bar: &RotorVector) -> RotorVector {
        let mut c = RotorVector::zeros();
        for i in 0..self.n {
            // max/min, not clamp: no panic even on a hand-built bank with min > max.
            c[i] = (self.k_m * omega_bar[i]).max(self.speed_min).min(self.speed_max);
        }
        c
    }

    /// The decay factor `exp(-dt / tau_m)` over `dt` seconds.
    #[inline]
    pub fn decay(&self, dt: f64) -> f64 {
        if self.tau_m > 0.0 { (-dt / self.tau_m).exp() } else { 0.0 }
    }

    /// Speeds after a time whose decay factor is `decay`, starting from `omega_0`
    /// towards the target `c` (both inside the limits).
    #[inline]
    pub fn advance(&self, omega_0: &RotorVector, c: &RotorVector, decay: f64) -> RotorVector {
        c + (omega_0 - c) * decay
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn speed_stays_inside_limits_and_reaches_target() {
        let bank = RotorBank { n: 4, k_m: 1.0, tau_m: 0.02, speed_min: 0.0, speed_max: 733.0 };
        let w0 = RotorVector::from_element(700.0);
        let mut cmd = RotorVector::zeros();
        cmd[0] = 5000.0; // far above the limit
        cmd[1] = -10.0; // below the limit
        cmd[2] = 100.0;
        cmd[3] = 733.0;
        let c = bank.target(&cmd);
        assert_eq!(c[0], 733.0);
        assert_eq!(c[1], 0.0);
        for k in 0..=200 {
            let w = bank.advance(&w0, &c, bank.decay(k as f64 * 1e-3));
            for i in 0..4 {
                assert!(w[i] >= 0.0 && w[i] <= 733.0, "rotor {i} at {}", w[i]);
            }
        }
        // After one time constant, 1 - 1/e of the step is done.
        let w = bank.advance(&w0, &c, bank.decay(0.02));
        let expected = 100.0 + (700.0 - 100.0) * (-1.0_f64).exp();
        assert!((w[2] - expected).abs() < 1e-9);
    }
}
