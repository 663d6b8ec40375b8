//! The hover linearisation of the attitude loop, with motor lag and the
//! sampling at the control rate.
//!
//! About hover with `q_d` = reference attitude both laws reduce, per body axis
//! with inertia `j`, to `tau = -K_p theta - K_d w` with
//! `K_p = (1/2 + k5 k6) / 2` and `K_d = k6 + k5 j / 2` (reports/derivation.md,
//! F1 and C2: `eps ~ theta / 2`). The rotor lag of eq. 16, linearised about the
//! hover speed, is a first-order lag `tau_m` on the torque. The plant
//! `theta_dot = w`, `j w_dot = tau_a`, `tau_m tau_a_dot = u - tau_a` is
//! discretised exactly with a zero-order hold over the control period `h`
//! (matrix exponential of the augmented system) and closed with
//! `u[k] = -K_p theta[k] - K_d w[k]`. The lag-aware law commands the torque
//! rate `nu = tau_des_dot - z2 / gamma - k7 z3` through the lag, i.e. the
//! torque target `u = tau_a + tau_m nu`; linearised (`tau_des = -K_p theta -
//! K_d w`, `z2 = w + k5 theta / 2`, `z3 = tau_a - tau_des`, `w_dot = tau_a / j`)
//! that is `u = F [theta, w, tau_a]` with
//! `F = [tau_m a_theta, tau_m a_w, 1 + tau_m a_tau]`,
//! `a_theta = -k5 / (2 gamma) - k7 K_p`, `a_w = -K_p - 1 / gamma - k7 K_d`,
//! `a_tau = -K_d / j - k7` ([`analyse_law`]), with `tau_m` replaced by the
//! simulator's sampled-data `tau_eff = h / (1 - e^(-h/tau_m))`. A cell is stable when the spectral
//! radius of the closed-loop matrix is below 1 on all three axes; its decay
//! rate is `-ln(rho) / h` on the slowest axis.

use nalgebra::{Matrix3, Matrix4, Vector3};

use crate::control::{AttitudeGains, LawKind};

/// Linear analysis of one (k5, k6, tau_m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearCell {
    /// Largest spectral radius over the three axes.
    pub spectral_radius: f64,
    /// Decay rate of the slowest mode (1/s); negative when unstable.
    pub decay_rate: f64,
}

impl LinearCell {
    /// Spectral radius below 1.
    pub fn stable(&self) -> bool {
        self.spectral_radius < 1.0
    }
}

/// One principal axis of the vehicle about hover, as a law's linearisation
/// sees it ([`crate::control::LawProperties::hover_feedback`]).
pub use crate::control::laws::HoverAxis;

/// The three principal axes of `vehicle` ([`HoverAxis`]): the principal
/// inertias, each with the body axis its principal direction lies closest
/// to and that axis's unit of normalised torque ([`crate::control::laws::px4::torque_unit`]).
pub fn hover_axes(vehicle: &crate::plant::Vehicle) -> [HoverAxis; 3] {
    let e = vehicle.inertia.symmetric_eigen();
    let unit = crate::control::laws::px4::torque_unit(vehicle.geometry.mixer(), vehicle.speed_max);
    // In the order of `symmetric_eigenvalues`, which the studies used before.
    [0usize, 1, 2].map(|i| {
        let v = e.eigenvectors.column(i);
        let body = (0..3).max_by(|&a, &b| v[a].abs().total_cmp(&v[b].abs())).unwrap_or(0);
        HoverAxis { j: e.eigenvalues[i], body, torque_unit: unit[body] }
    })
}

/// The linear feedback `u = F [theta, w, tau_a]` of one axis: the law's
/// own ([`LawKind::hover_feedback`]).
pub(crate) fn feedback(law: LawKind, axis: HoverAxis, g: &AttitudeGains, tau_m: f64) -> Vector3<f64> {
    law.hover_feedback(&axis, g, tau_m)
}

/// The exact zero-order-hold discretisation `x[k+1] = Phi x[k] + Gamma u[k]`
/// of one axis, `x = [theta, w, tau_a]` (inertia `j`, motor lag `tau_m`,
/// period `h`). Without lag `tau_a` is the input itself (its row is zero).
pub(crate) fn plant_zoh(j: f64, tau_m: f64, h: f64) -> (Matrix3<f64>, Vector3<f64>) {
    if tau_m <= 0.0 {
        // theta, w with torque applied directly: exact ZOH of the double integrator.
        let phi = Matrix3::new(1.0, h, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0);
        let gamma = Vector3::new(h * h / (2.0 * j), h / j, 0.0);
        return (phi, gamma);
    }
    // Augmented [A B; 0 0] for x = [theta, w, tau_a], input u.
    let e = (continuous(j, tau_m) * h).exp();
    (e.fixed_view::<3, 3>(0, 0).into_owned(), e.fixed_view::<3, 1>(0, 3).into_owned())
}

/// `[A B; 0 0]` of one axis with motor lag (`tau_m > 0`).
pub(crate) fn continuous(j: f64, tau_m: f64) -> Matrix4<f64> {
    let mut m = Matrix4::zeros();
    m[(0, 1)] = 1.0;
    m[(1, 2)] = 1.0 / j;
    m[(2, 2)] = -1.0 / tau_m;
    m[(2, 3)] = 1.0 / tau_m;
    m
}

/// The time constant the simulator converts the lag-aware law's rate with:
/// `h / (1 - e^(-h/tau_m))` (the sampled-data form of derivation step L4).
pub fn effective_tau(tau_m: f64, h: f64) -> f64 {
    if tau_m > 0.0 { h / -(-h / tau_m).exp_m1() } else { 0.0 }
}

/// The feedback of one axis as the simulator applies it (the lag-aware
/// law's rate converted with [`effective_tau`]).
pub(crate) fn sampled_feedback(law: LawKind, axis: HoverAxis, g: &AttitudeGains, assumed: f64, h: f64) -> Vector3<f64> {
    if law.commands_rates() && assumed > 0.0 {
        let f = feedback(law, axis, g, assumed);
        // feedback() is tau_m * a (+ e_tau); the simulator uses tau_eff.
        let k = effective_tau(assumed, h) / assumed;
        Vector3::new(f.x * k, f.y * k, 1.0 + (f.z - 1.0) * k)
    } else {
        feedback(law, axis, g, assumed)
    }
}

/// Closed-loop matrix of one axis: the law made for lag `assumed`, the plant's lag `tau_m`.
fn closed_loop(law: LawKind, axis: HoverAxis, g: &AttitudeGains, assumed: f64, tau_m: f64, h: f64) -> Matrix3<f64> {
    let f = sampled_feedback(law, axis, g, assumed, h);
    let (phi, gamma) = plant_zoh(axis.j, tau_m, h);
    phi + gamma * f.transpose()
}

/// Analyse gains `k5`, `k6` of the paper's or the corrected law (the same
/// about hover) with motor lag `tau_m` (s), control period `h` (s) and
/// principal inertias `j` (kg m^2).
pub fn analyse(j: [f64; 3], k5: f64, k6: f64, tau_m: f64, h: f64) -> LinearCell {
    analyse_law(LawKind::Corrected, j.map(HoverAxis::from), &AttitudeGains::new(k5, k6), tau_m, h)
}

/// Analyse `law` with `gains` (the lag-aware law's k7 and gamma included).
pub fn analyse_law(law: LawKind, axes: [HoverAxis; 3], gains: &AttitudeGains, tau_m: f64, h: f64) -> LinearCell {
    analyse_mismatched(law, axes, gains, tau_m, tau_m, h)
}

/// [`analyse_law`] with the law made for motor lag `assumed` (s) and the plant's `tau_m`.
pub fn analyse_mismatched(
    law: LawKind,
    axes: [HoverAxis; 3],
    gains: &AttitudeGains,
    assumed: f64,
    tau_m: f64,
    h: f64,
) -> LinearCell {
    let mut rho: f64 = 0.0;
    for axis in axes {
        let a = closed_loop(law, axis, gains, assumed, tau_m, h);
        let r = a.complex_eigenvalues().iter().map(|z| z.norm()).fold(0.0, f64::max);
        rho = rho.max(r);
    }
    LinearCell { spectral_radius: rho, decay_rate: -rho.max(1e-300).ln() / h }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The axes carry the very inertias the studies took before, and PX4's units.
    #[test]
    fn hover_axes_are_the_principal_axes() {
        let v = crate::params::Scenario::paper().vehicle().clone();
        let (axes, j) = (hover_axes(&v), v.inertia.symmetric_eigenvalues());
        for i in 0..3 {
            assert_eq!(axes[i].j.to_bits(), j[i].to_bits());
        }
        let mut body: Vec<usize> = axes.iter().map(|a| a.body).collect();
        body.sort();
        assert_eq!(body, [0, 1, 2]);
        let yaw = axes.iter().find(|a| a.body == 2).unwrap();
        assert!((yaw.torque_unit - 7.6e-6 * (7000f64 * std::f64::consts::PI / 30.0).powi(2)).abs() < 1e-9);
    }

    /// Without lag and at a fast sampling rate the discrete poles approach
    /// the continuous ones, roots of j s^2 + K_d s + K_p.
    #[test]
    fn matches_the_continuous_poles_at_fast_sampling() {
        let (j, k5, k6): (f64, f64, f64) = (0.0226, 12.0, 4.0);
        let kp = 0.5 * (0.5 + k5 * k6);
        let kd = k6 + 0.5 * k5 * j;
        let disc = (kd * kd - 4.0 * j * kp).sqrt();
        let slow = (-kd + disc) / (2.0 * j); // real, negative
        let cell = analyse([j, j, j], k5, k6, 0.0, 1e-5);
        assert!((cell.decay_rate + slow).abs() / slow.abs() < 1e-3, "{} vs {}", cell.decay_rate, -slow);
        assert!(cell.stable());
    }

    /// The paper's gains are stable with a 20 ms lag (K_d / K_p ~ 0.17 s bound)
    /// and unstable with a lag well past it.
    #[test]
    fn lag_bound() {
        let j = [0.0226, 0.0222, 0.0376];
        assert!(analyse(j, 12.0, 4.0, 0.02, 1e-3).stable());
        assert!(!analyse(j, 12.0, 4.0, 0.5, 1e-3).stable());
    }

    /// The lag-aware law's linearisation: at tau_m -> 0 it is the corrected
    /// law's, and with the paper's gains it stays stable at lags where the
    /// corrected law's does not.
    #[test]
    fn lag_aware_linearisation() {
        let j = [0.0226, 0.0222, 0.0376];
        let g = AttitudeGains::new(12.0, 4.0);
        let a = analyse_law(LawKind::LagAware, j.map(HoverAxis::from), &g, 0.0, 1e-3);
        assert_eq!(a, analyse(j, 12.0, 4.0, 0.0, 1e-3));
        assert!(!analyse(j, 12.0, 4.0, 0.5, 1e-3).stable());
        assert!(analyse_law(LawKind::LagAware, j.map(HoverAxis::from), &g, 0.5, 1e-3).stable());
    }
}
