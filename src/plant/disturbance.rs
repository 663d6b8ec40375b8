//! Gauss-Markov disturbances, eqs. 12-13: `x_dot + beta x = w`, with `w`
//! white, zero mean, covariance `alpha I` (per axis, body frame).
//!
//! Discretised exactly over a step `h` (not by Euler): with `a = exp(-beta h)`,
//! `x[k+1] = a x[k] + sqrt(alpha / (2 beta) (1 - a^2)) n[k]`, `n ~ N(0, I)`.
//! The process starts in its stationary distribution, variance `alpha / (2 beta)`.

use nalgebra::Vector3;
use rand::{Rng, RngExt};
use rand_distr::StandardNormal;

/// Gauss-Markov disturbance parameters (eqs. 12-13), per axis, body frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DisturbanceParams {
    /// beta_F (s^-1).
    pub beta_f: f64,
    /// beta_tau (s^-1).
    pub beta_tau: f64,
    /// alpha_F (N^2/s^2): white-noise intensity of the force.
    pub alpha_f: f64,
    /// alpha_tau (N^2 m^2/s^2): white-noise intensity of the torque.
    pub alpha_tau: f64,
}

impl DisturbanceParams {
    /// No disturbance (zero intensity; the betas only set the correlation time).
    pub const NONE: Self = Self { beta_f: 1.0, beta_tau: 1.0, alpha_f: 0.0, alpha_tau: 0.0 };
}

/// One three-axis Gauss-Markov process.
#[derive(Debug, Clone, PartialEq)]
pub struct GaussMarkov {
    /// Current value (N or N m, body frame).
    pub value: Vector3<f64>,
    a: f64,
    step_std: f64,
    stationary_std: f64,
}

impl GaussMarkov {
    /// A process with parameters `beta` (1/s) and `alpha` (variance rate), stepped every `h` seconds.
    pub fn new(beta: f64, alpha: f64, h: f64) -> Self {
        let a = (-beta * h).exp();
        let stationary_var = alpha / (2.0 * beta);
        Self {
            value: Vector3::zeros(),
            a,
            step_std: (stationary_var * (1.0 - a * a)).sqrt(),
            stationary_std: stationary_var.sqrt(),
        }
    }

    /// Draw the initial value from the stationary distribution.
    pub fn start<R: Rng>(&mut self, rng: &mut R) {
        self.value = normal3(rng) * self.stationary_std;
    }

    /// Advance one step.
    #[inline]
    pub fn step<R: Rng>(&mut self, rng: &mut R) {
        if self.step_std == 0.0 {
            self.value *= self.a;
        } else {
            self.value = self.value * self.a + normal3(rng) * self.step_std;
        }
    }

    /// Stationary standard deviation per axis.
    pub fn stationary_std(&self) -> f64 {
        self.stationary_std
    }

    /// One-step correlation `exp(-beta h)`.
    pub fn one_step_correlation(&self) -> f64 {
        self.a
    }
}

/// Three independent standard normal draws.
#[inline]
pub fn normal3<R: Rng>(rng: &mut R) -> Vector3<f64> {
    Vector3::new(rng.sample(StandardNormal), rng.sample(StandardNormal), rng.sample(StandardNormal))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_xoshiro::Xoshiro256PlusPlus;

    /// With a fixed seed, the sample variance and one-step correlation of a
    /// long run match the exact values. 200k samples: the standard error of a
    /// variance estimate of correlated samples with correlation 0.9 is about
    /// sqrt(2 (1 + a^2)/(1 - a^2) / N) ~ 1.4 %, so 5 % is over 3 sigma.
    #[test]
    fn stationary_variance_and_correlation() {
        let (beta, alpha, h) = (2.0, 0.8, 0.05);
        let mut gm = GaussMarkov::new(beta, alpha, h);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(12);
        gm.start(&mut rng);
        let n = 200_000;
        let (mut s2, mut s11) = (0.0, 0.0);
        let mut prev = gm.value.x;
        for _ in 0..n {
            gm.step(&mut rng);
            let x = gm.value.x;
            s2 += x * x;
            s11 += x * prev;
            prev = x;
        }
        let var = s2 / n as f64;
        let expected_var = alpha / (2.0 * beta);
        assert_eq!(gm.stationary_std(), expected_var.sqrt());
        assert!((var / expected_var - 1.0).abs() < 0.05, "variance {var} vs {expected_var}");
        let corr = s11 / s2;
        let expected_corr = gm.one_step_correlation();
        assert_eq!(expected_corr, (-beta * h).exp());
        assert!((corr - expected_corr).abs() < 0.01, "correlation {corr} vs {expected_corr}");
    }
}
