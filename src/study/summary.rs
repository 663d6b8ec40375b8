//! What a Monte Carlo study's runs say: per-speed summaries (the report's
//! tables) and the checks of the paper's section 5 claims. Reports render
//! these; they compute nothing themselves.

use crate::params::Scenario;
use crate::study::monte_carlo::{RunOutcome, StudyResult};
use crate::units::RAD_S_TO_RPM;

fn mean(xs: impl Iterator<Item = f64>) -> f64 {
    let (mut s, mut n) = (0.0, 0usize);
    for x in xs {
        s += x;
        n += 1;
    }
    if n == 0 { f64::NAN } else { s / n as f64 }
}

fn std(xs: &[f64]) -> f64 {
    if xs.len() < 2 {
        return 0.0;
    }
    let m = mean(xs.iter().copied());
    (xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (xs.len() - 1) as f64).sqrt()
}

fn max(xs: impl Iterator<Item = f64>) -> f64 {
    xs.fold(f64::NEG_INFINITY, f64::max)
}

/// A peak of mean Phi counts as following a change of direction when it
/// lies within this time (s) after the reference passes an interior waypoint.
pub const CORNER_WINDOW_S: f64 = 2.0;

/// Figures of one law at one speed, as the table shows them.
#[derive(Debug, Clone, PartialEq)]
pub struct SpeedSummary {
    /// Runs.
    pub runs: usize,
    /// Diverged runs.
    pub diverged: usize,
    /// Mean and std of the per-run peak Phi (deg).
    pub peak_phi: (f64, f64),
    /// Largest peak Phi (deg).
    pub peak_phi_max: f64,
    /// Mean RMS path deviation (m).
    pub rms_dev: f64,
    /// Largest path deviation (m).
    pub max_dev: f64,
    /// Mean time to P5 (s) of the runs that reached it.
    pub time_to_p5: f64,
    /// Runs that reached P5.
    pub reached: usize,
    /// Mean time saturated (s).
    pub time_saturated: f64,
    /// Largest final distance to P5 (m).
    pub final_distance_max: f64,
    /// Rotor speed range over all runs (rpm).
    pub rotor_rpm: (f64, f64),
    /// Thrust range over all runs (N).
    pub thrust: (f64, f64),
}

/// Summarise speed index `s` of a result.
pub fn summarise(r: &StudyResult, s: usize) -> SpeedSummary {
    let runs: Vec<_> = r.runs_at(s).collect();
    let peaks: Vec<f64> = runs.iter().map(|x| x.peak_phi_deg).collect();
    SpeedSummary {
        runs: runs.len(),
        diverged: runs.iter().filter(|x| x.outcome != RunOutcome::Completed).count(),
        peak_phi: (mean(peaks.iter().copied()), std(&peaks)),
        peak_phi_max: max(peaks.iter().copied()),
        rms_dev: mean(runs.iter().map(|x| x.rms_path_deviation)),
        max_dev: max(runs.iter().map(|x| x.max_path_deviation)),
        time_to_p5: mean(runs.iter().filter_map(|x| x.time_to_p5)),
        reached: runs.iter().filter(|x| x.time_to_p5.is_some()).count(),
        time_saturated: mean(runs.iter().map(|x| x.time_saturated)),
        final_distance_max: max(runs.iter().map(|x| x.final_distance)),
        rotor_rpm: (
            runs.iter().map(|x| x.rotor_rpm_range[0]).fold(f64::INFINITY, f64::min),
            max(runs.iter().map(|x| x.rotor_rpm_range[1])),
        ),
        thrust: (
            runs.iter().map(|x| x.thrust_range[0]).fold(f64::INFINITY, f64::min),
            max(runs.iter().map(|x| x.thrust_range[1])),
        ),
    }
}

/// At how many speeds the largest mean-Phi bin lies within 2 s after an
/// interior waypoint (a change of direction).
pub fn corner_peaks(scenario: &Scenario, r: &StudyResult) -> usize {
    let w = &scenario.mission().waypoints;
    let mut count = 0;
    for (si, speed) in r.speeds.iter().enumerate() {
        let mut s = 0.0;
        let mut corners = Vec::new();
        for k in 1..w.len().saturating_sub(1) {
            s += (w[k] - w[k - 1]).norm();
            corners.push(s / speed);
        }
        let peak = r.bins[si]
            .iter()
            .enumerate()
            .filter(|(_, b)| b.phi_deg.n > 0)
            .max_by(|a, b| a.1.phi_deg.mean().total_cmp(&b.1.phi_deg.mean()))
            .map(|(i, _)| (i as f64 + 0.5) * r.bin_width);
        if let Some(t) = peak
            && corners.iter().any(|c| t >= *c && t <= c + CORNER_WINDOW_S)
        {
            count += 1;
        }
    }
    count
}

/// Section 5's claims, checked on one law's runs.
#[derive(Debug, Clone, PartialEq)]
pub struct Claims {
    /// Per-speed summaries, in the study's speed order.
    pub speeds: Vec<SpeedSummary>,
    /// Mean peak Phi grows with speed.
    pub peak_phi_grows: bool,
    /// Mean RMS path deviation grows with speed.
    pub path_deviation_grows: bool,
    /// Speeds at which the largest mean Phi follows a change of direction.
    pub corner_peaks: usize,
    /// Thrust stayed in [f_min, f_max] and rotor speeds in their limits in every run.
    pub within_limits: bool,
}

/// Check the claims of the paper's section 5 on `r`.
pub fn claims(scenario: &Scenario, r: &StudyResult) -> Claims {
    let speeds: Vec<SpeedSummary> = (0..r.speeds.len()).map(|i| summarise(r, i)).collect();
    let grows = |f: &dyn Fn(&SpeedSummary) -> f64| speeds.windows(2).all(|w| f(&w[1]) > f(&w[0]));
    let (f_min, f_max) = (scenario.position().f_min, scenario.position().f_max);
    let (w_min, w_max) = (scenario.vehicle().speed_min * RAD_S_TO_RPM, scenario.vehicle().speed_max * RAD_S_TO_RPM);
    Claims {
        peak_phi_grows: grows(&|s| s.peak_phi.0),
        path_deviation_grows: grows(&|s| s.rms_dev),
        corner_peaks: corner_peaks(scenario, r),
        within_limits: r.runs.iter().all(|x| {
            x.thrust_range[0] >= f_min
                && x.thrust_range[1] <= f_max
                && x.rotor_rpm_range[0] >= w_min - 1e-9
                && x.rotor_rpm_range[1] <= w_max + 1e-9
        }),
        speeds,
    }
}
