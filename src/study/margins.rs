//! Stability margins of the hover linearisation (src/study/linear.rs), per
//! body axis, with the loop broken at the actuator command `u` (the torque
//! target the rotors follow through their lag), in discrete time with the
//! zero-order hold at the control rate: the loop gain is
//! `L(z) = -F (z I - Phi)^-1 Gamma`, so the closed loop is `1 / (1 + L)`.
//!
//! - gain margin: the smallest factor `1 / |L|` at a phase crossover
//!   (angle L = -180 deg) where `|L| < 1` (infinite when there is none);
//! - phase margin: the smallest `180 deg + angle L` at a gain crossover (`|L| = 1`);
//! - delay margin: the smallest `phase margin (rad) / crossover frequency`:
//!   the transport delay in the actuator path that makes the loop marginal;
//! - disk margin (balanced, skew 0; as MATLAB's `diskmargin` and
//!   python-control's `disk_margins`): `alpha = 1 / max |S - 1/2|`,
//!   `S = 1 / (1 + L)`; every simultaneous gain in
//!   `[(1 - alpha/2)/(1 + alpha/2), (1 + alpha/2)/(1 - alpha/2)]` and phase
//!   within `+-2 atan(alpha/2)` keeps the loop stable.
//!
//! Frequencies are swept on a log grid up to Nyquist (`pi / h`) and each
//! crossing refined by bisection.

use nalgebra::{Complex, Matrix3, Vector3};

use super::linear::{HoverAxis, plant_zoh, sampled_feedback};
use crate::control::{AttitudeGains, LawKind};

/// The margins of one axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Margins {
    /// Gain margin (factor; infinite when no phase crossover has |L| < 1).
    pub gain_margin: f64,
    /// Phase margin (deg; infinite when |L| never crosses 1).
    pub phase_margin_deg: f64,
    /// The gain crossover of the phase margin (rad/s).
    pub crossover_rad_s: f64,
    /// Delay margin (s; infinite when |L| never crosses 1).
    pub delay_margin_s: f64,
    /// Balanced disk margin alpha.
    pub disk_margin: f64,
    /// The gain range the disk margin guarantees.
    pub disk_gain: (f64, f64),
    /// The phase the disk margin guarantees (+- deg).
    pub disk_phase_deg: f64,
}

/// Points of the frequency grid.
const GRID: usize = 4000;
/// Lowest frequency of the grid (rad/s).
const W_LOW: f64 = 1e-2;

fn loop_gain(phi: &Matrix3<f64>, gamma: &Vector3<f64>, f: &Vector3<f64>, w: f64, h: f64) -> Complex<f64> {
    let z = Complex::new((w * h).cos(), (w * h).sin());
    let m: Matrix3<Complex<f64>> =
        Matrix3::identity().map(|x: f64| Complex::new(x, 0.0)) * z - phi.map(|x| Complex::new(x, 0.0));
    let g = gamma.map(|x| Complex::new(x, 0.0));
    match m.lu().solve(&g) {
        Some(x) => -(f.map(|x| Complex::new(x, 0.0)).transpose() * x)[0],
        None => Complex::new(f64::INFINITY, 0.0),
    }
}

/// Margins of one axis (inertia `j`) of `law` with `gains`, made for motor
/// lag `assumed` (s) on a plant with lag `tau_m` (s), control period `h` (s).
pub fn axis_margins(
    law: LawKind,
    axis: impl Into<HoverAxis>,
    gains: &AttitudeGains,
    assumed: f64,
    tau_m: f64,
    h: f64,
) -> Margins {
    let axis = axis.into();
    let f = sampled_feedback(law, axis, gains, assumed, h);
    let (phi, gamma) = plant_zoh(axis.j, tau_m, h);
    let l = |w: f64| loop_gain(&phi, &gamma, &f, w, h);
    let w_high = std::f64::consts::PI / h * (1.0 - 1e-9);
    let grid: Vec<f64> = (0..GRID).map(|k| W_LOW * (w_high / W_LOW).powf(k as f64 / (GRID - 1) as f64)).collect();
    // Unwrapped phase along the grid.
    let mut phase = Vec::with_capacity(GRID);
    let mut last = 0.0;
    for (k, &w) in grid.iter().enumerate() {
        let p = l(w).arg();
        let p = if k == 0 {
            p
        } else {
            let mut p = p;
            while p - last > std::f64::consts::PI {
                p -= 2.0 * std::f64::consts::PI;
            }
            while p - last < -std::f64::consts::PI {
                p += 2.0 * std::f64::consts::PI;
            }
            p
        };
        phase.push(p);
        last = p;
    }
    let bisect = |mut a: f64, mut b: f64, g: &dyn Fn(f64) -> f64| {
        let ga = g(a);
        for _ in 0..60 {
            let m = (a * b).sqrt();
            if (g(m) > 0.0) == (ga > 0.0) {
                a = m;
            } else {
                b = m;
            }
        }
        (a * b).sqrt()
    };
    let (mut gm, mut pm, mut wc, mut dm) = (f64::INFINITY, f64::INFINITY, f64::NAN, f64::INFINITY);
    let mut worst_s: f64 = 0.0;
    for k in 0..GRID {
        let lk = l(grid[k]);
        worst_s = worst_s.max((Complex::new(1.0, 0.0) / (Complex::new(1.0, 0.0) + lk) - Complex::new(0.5, 0.0)).norm());
        if k + 1 == GRID {
            break;
        }
        let (w0, w1) = (grid[k], grid[k + 1]);
        // Gain crossover: |L| - 1 changes sign.
        let mag = |w: f64| l(w).norm() - 1.0;
        if (mag(w0) > 0.0) != (mag(w1) > 0.0) {
            let wx = bisect(w0, w1, &mag);
            let mut p = l(wx).arg().to_degrees() + 180.0;
            while p > 180.0 {
                p -= 360.0;
            }
            while p <= -180.0 {
                p += 360.0;
            }
            if p < pm {
                (pm, wc) = (p, wx);
            }
            if p > 0.0 {
                dm = dm.min(p.to_radians() / wx);
            } else {
                dm = 0.0;
            }
        }
        // Phase crossover: the unwrapped phase crosses an odd multiple of -180 deg.
        let pi = std::f64::consts::PI;
        let turn = |p: f64| ((p + pi) / (2.0 * pi)).floor();
        if turn(phase[k]) != turn(phase[k + 1]) {
            let target = (turn(phase[k]).max(turn(phase[k + 1]))) * 2.0 * pi - pi;
            let wx = bisect(w0, w1, &|w: f64| {
                // Phase near `target` on this short interval: unwrap against phase[k].
                let mut p = l(w).arg();
                while p - phase[k] > pi {
                    p -= 2.0 * pi;
                }
                while p - phase[k] < -pi {
                    p += 2.0 * pi;
                }
                p - target
            });
            let m = l(wx).norm();
            if m < 1.0 {
                gm = gm.min(1.0 / m);
            }
        }
    }
    let alpha = if worst_s > 0.0 { 1.0 / worst_s } else { f64::INFINITY };
    let disk_gain = if alpha < 2.0 {
        ((1.0 - alpha / 2.0) / (1.0 + alpha / 2.0), (1.0 + alpha / 2.0) / (1.0 - alpha / 2.0))
    } else {
        (0.0, f64::INFINITY)
    };
    Margins {
        gain_margin: gm,
        phase_margin_deg: pm,
        crossover_rad_s: wc,
        delay_margin_s: dm,
        disk_margin: alpha,
        disk_gain,
        disk_phase_deg: (2.0 * (alpha / 2.0).atan()).to_degrees(),
    }
}

/// Margins of the three principal axes ([`crate::study::linear::hover_axes`]).
pub fn margins(
    law: LawKind,
    axes: [HoverAxis; 3],
    gains: &AttitudeGains,
    assumed: f64,
    tau_m: f64,
    h: f64,
) -> [Margins; 3] {
    axes.map(|a| axis_margins(law, a, gains, assumed, tau_m, h))
}

/// The spectral radius of one axis's closed loop with a transport delay of
/// `delay` (s) in the actuator path (`d` whole periods and a fraction `f`):
/// `x[k+1] = Phi x[k] + Gamma_1 u[k-d-1] + Gamma_2 u[k-d]`, exact for the
/// zero-order hold. A delay below the delay margin keeps it below 1.
pub fn delayed_spectral_radius(
    law: LawKind,
    axis: impl Into<HoverAxis>,
    gains: &AttitudeGains,
    tau_m: f64,
    h: f64,
    delay: f64,
) -> f64 {
    use nalgebra::DMatrix;
    let axis = axis.into();
    let j = axis.j;
    let f = sampled_feedback(law, axis, gains, tau_m, h);
    let steps = (delay / h).floor();
    let (d, frac) = (steps as usize, delay / h - steps);
    let (phi, g_full) = plant_zoh(j, tau_m, h);
    // Gamma over a part of the period: integral of e^{A s} B over [0, t].
    let gamma_over = |t: f64| -> (Matrix3<f64>, Vector3<f64>) {
        if t <= 0.0 {
            return (Matrix3::identity(), Vector3::zeros());
        }
        plant_zoh(j, tau_m, t)
    };
    // Input applied: u[k-d-1] on [0, f h), u[k-d] on [f h, h).
    let (phi_rest, g2) = gamma_over((1.0 - frac) * h);
    let (_, g_first) = gamma_over(frac * h);
    let g1 = phi_rest * g_first;
    let g2 = if frac == 0.0 { g_full } else { g2 };
    // State: x (3), then the past commands u[k-1] .. u[k-d-1] (d + 1 of them).
    let n = 3 + d + 1;
    let mut a = DMatrix::<f64>::zeros(n, n);
    for r in 0..3 {
        for c in 0..3 {
            a[(r, c)] = phi[(r, c)];
        }
    }
    // u[k] = F x[k]; the buffer holds u[k-1] at index 3, ..., u[k-d-1] at 3 + d.
    let u_now = |a: &mut DMatrix<f64>, row: usize, coef: f64| {
        for c in 0..3 {
            a[(row, c)] += coef * f[c];
        }
    };
    for r in 0..3 {
        // Gamma_2 u[k-d] + Gamma_1 u[k-d-1].
        if d == 0 {
            u_now(&mut a, r, g2[r]);
        } else {
            a[(r, 3 + d - 1)] += g2[r];
        }
        a[(r, 3 + d)] += g1[r];
    }
    // Shift: new u[k-1] = u[k] = F x; new u[k-1-i] = old u[k-i].
    u_now(&mut a, 3, 1.0);
    for i in 1..=d {
        a[(3 + i, 3 + i - 1)] = 1.0;
    }
    a.complex_eigenvalues().iter().map(|z| z.norm()).fold(0.0, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A delay at the delay margin leaves the linear loop marginal (spectral
    /// radius 1), and 20 % less keeps it stable, for both laws and several lags.
    #[test]
    fn the_delay_margin_is_where_a_delay_makes_the_loop_marginal() {
        let g = AttitudeGains::new(12.0, 4.0);
        for law in [LawKind::Corrected, LawKind::LagAware] {
            for tau_m in [0.0, 0.02, 0.05] {
                let m = axis_margins(law, 0.0226, &g, tau_m, tau_m, 1e-3);
                assert!(m.delay_margin_s.is_finite() && m.delay_margin_s > 0.0, "{law:?} {tau_m}: {m:?}");
                let at = delayed_spectral_radius(law, 0.0226, &g, tau_m, 1e-3, m.delay_margin_s);
                let below = delayed_spectral_radius(law, 0.0226, &g, tau_m, 1e-3, 0.8 * m.delay_margin_s);
                assert!((at - 1.0).abs() < 2e-3, "{law:?} tau_m {tau_m}: rho at the delay margin {at}");
                assert!(below < 1.0, "{law:?} tau_m {tau_m}: rho at 0.8 x the delay margin {below}");
            }
        }
    }

    /// Without lag and sampled fast, a PD on a double integrator has an
    /// infinite gain margin and the phase margin of its continuous loop.
    #[test]
    fn a_pd_loop_has_the_textbook_margins() {
        let g = AttitudeGains::new(12.0, 4.0);
        let j: f64 = 0.0226;
        let m = axis_margins(LawKind::Corrected, j, &g, 0.0, 0.0, 1e-5);
        let (kp, kd) = (0.5 * (0.5 + 48.0), 4.0 + 6.0 * j);
        // |L(jw)| = |kp + i kd w| / (j w^2) = 1 at the crossover.
        let wc = ((kd * kd + (kd.powi(4) + 4.0 * j * j * kp * kp).sqrt()) / (2.0 * j * j)).sqrt();
        let pm = (kd * wc / kp).atan().to_degrees();
        assert!((m.crossover_rad_s - wc).abs() / wc < 1e-3, "{} vs {wc}", m.crossover_rad_s);
        assert!((m.phase_margin_deg - pm).abs() < 0.5, "{} vs {pm}", m.phase_margin_deg);
        assert!(m.gain_margin > 10.0, "{}", m.gain_margin);
    }
}
