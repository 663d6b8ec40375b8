//! The constraints a tuned gain vector meets, and the margins they are
//! judged on (the hover linearisation, src/study/margins.rs).

use serde::{Deserialize, Serialize};

use crate::control::LawKind;
use crate::params::Scenario;

/// The constraints every tuned gain vector meets.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Constraints {
    /// Least phase margin on every axis (deg).
    pub min_phase_margin_deg: f64,
    /// Least gain margin on every axis (factor; 2 = 6 dB).
    pub min_gain_margin: f64,
    /// The delay margin on every axis is at least this many control periods
    /// plus the motor-lag uncertainty.
    pub delay_periods: f64,
    /// Longest time any rotor may be commanded at a speed limit in the
    /// nominal mission (s).
    pub max_pinned_s: f64,
}

impl Default for Constraints {
    /// Phase margin 45 deg, gain margin 6 dB, delay margin 2 control periods
    /// plus the lag uncertainty, no rotor at a limit in the nominal mission.
    fn default() -> Self {
        Self { min_phase_margin_deg: 45.0, min_gain_margin: 2.0, delay_periods: 2.0, max_pinned_s: 0.0 }
    }
}

/// The worst margins over the three axes of the hover linearisation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MarginSummary {
    /// Every axis's closed loop has spectral radius below 1.
    pub stable: bool,
    /// Phase margin (deg).
    pub phase_margin_deg: f64,
    /// Gain margin (factor).
    pub gain_margin: f64,
    /// Delay margin (s).
    pub delay_margin_s: f64,
    /// Balanced disk margin alpha.
    pub disk_margin: f64,
}

/// The worst margins of `law` at `scenario`'s gains and motor lag.
pub fn margin_summary(scenario: &Scenario, law: LawKind) -> MarginSummary {
    let tau = scenario.vehicle().tau_m;
    let h = scenario.sim().control_dt();
    let gains = scenario.attitude().gains_for(Some(law));
    let stable =
        crate::study::linear::analyse_law(law, crate::study::linear::hover_axes(scenario.vehicle()), &gains, tau, h)
            .stable();
    let m = crate::study::gain_region::scenario_margins(scenario, law, tau);
    let low = |f: &dyn Fn(&crate::study::margins::Margins) -> f64| m.iter().map(f).fold(f64::INFINITY, f64::min);
    MarginSummary {
        stable,
        phase_margin_deg: low(&|m| m.phase_margin_deg),
        gain_margin: low(&|m| m.gain_margin),
        delay_margin_s: low(&|m| m.delay_margin_s),
        disk_margin: low(&|m| m.disk_margin),
    }
}
