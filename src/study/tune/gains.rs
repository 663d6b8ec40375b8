//! The tunable gains, their ranges and the log-scaled unit cube the
//! optimiser searches.

use serde::{Deserialize, Serialize};

use crate::control::LawKind;
use crate::params::{Override, Scenario};

/// A tunable gain.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Gain {
    /// Altitude P gain (s^-2).
    K1,
    /// Altitude D gain (s^-1).
    K2,
    /// Horizontal P gain (s^-2).
    K3,
    /// Horizontal D gain (s^-1).
    K4,
    /// Attitude: scales the virtual control alpha1 (-).
    K5,
    /// Attitude: damps z2 (-).
    K6,
    /// Lag-aware law: decay rate of z3 (1/s).
    K7,
    /// Lag-aware law: weight of z3 in V3 (1/(N m)^2).
    Gamma,
}

impl Gain {
    /// Every gain.
    pub const ALL: [Gain; 8] = [Gain::K1, Gain::K2, Gain::K3, Gain::K4, Gain::K5, Gain::K6, Gain::K7, Gain::Gamma];

    /// Its name in files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Gain::K1 => "k1",
            Gain::K2 => "k2",
            Gain::K3 => "k3",
            Gain::K4 => "k4",
            Gain::K5 => "k5",
            Gain::K6 => "k6",
            Gain::K7 => "k7",
            Gain::Gamma => "gamma",
        }
    }

    /// Its name for `law`: a peer law's own name for the gains in k5's and k6's places.
    pub fn label(self, law: LawKind) -> &'static str {
        match self {
            Gain::K5 if !law.backstepping() => law.gain_names()[0],
            Gain::K6 if !law.backstepping() => law.gain_names()[1],
            g => g.name(),
        }
    }

    /// The gain called `name`.
    pub fn from_name(name: &str) -> Option<Gain> {
        Gain::ALL.into_iter().find(|g| g.name() == name)
    }

    /// The gains `law` uses: k1..k6, and the law's own beyond them
    /// ([`LawKind::extra_gains`]: k7 and gamma for the lag-aware law).
    pub fn of_law(law: LawKind) -> Vec<Gain> {
        let mut gains = Gain::ALL[..6].to_vec();
        gains.extend(law.extra_gains().iter().filter_map(|n| Gain::from_name(n)));
        gains
    }

    /// Its value in `scenario`.
    pub fn value(self, scenario: &Scenario) -> f64 {
        let (p, a) = (scenario.position(), scenario.attitude().gains());
        match self {
            Gain::K1 => p.k1,
            Gain::K2 => p.k2,
            Gain::K3 => p.k3,
            Gain::K4 => p.k4,
            Gain::K5 => a.k5,
            Gain::K6 => a.k6,
            Gain::K7 => a.k7,
            Gain::Gamma => a.gamma,
        }
    }

    /// The override that sets it to `v` in a scenario of `law` (k5 and k6
    /// are a peer law's own two gains: [`Override::primary`]).
    pub fn set(self, v: f64, law: LawKind) -> Override {
        match self {
            Gain::K1 => Override::K1(v),
            Gain::K2 => Override::K2(v),
            Gain::K3 => Override::K3(v),
            Gain::K4 => Override::K4(v),
            Gain::K5 => Override::primary(Some(law), 0, v),
            Gain::K6 => Override::primary(Some(law), 1, v),
            Gain::K7 => Override::K7(v),
            Gain::Gamma => Override::Gamma(v),
        }
    }
}

/// The range a gain is searched in (log scale; `0 < lo <= hi`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GainRange {
    /// The gain.
    pub gain: Gain,
    /// Lowest value.
    pub lo: f64,
    /// Highest value.
    pub hi: f64,
}

/// The default ranges for `law` on `scenario`: k1..k4 within a factor 4 of
/// the scenario's, k5 and k6 over the gain-region sweep's ranges (so the
/// result sits on its heatmaps), k7 in [10, 1000] 1/s, gamma in [0.1, 10].
pub fn default_ranges(scenario: &Scenario, law: LawKind) -> Vec<GainRange> {
    let g = scenario.gain_region();
    Gain::of_law(law)
        .into_iter()
        .map(|gain| {
            let (lo, hi) = match gain {
                Gain::K5 => crate::study::gain_region::law_ranges(g, Some(law)).0.into(),
                Gain::K6 => crate::study::gain_region::law_ranges(g, Some(law)).1.into(),
                Gain::K7 => (10.0, 1000.0),
                Gain::Gamma => (0.1, 10.0),
                _ => {
                    let v = gain.value(scenario);
                    (v / 4.0, v * 4.0)
                }
            };
            GainRange { gain, lo, hi }
        })
        .collect()
}

/// The unit-cube coordinate of `v` in `r` (log scale; may lie outside [0, 1]).
pub(super) fn to_unit(r: &GainRange, v: f64) -> f64 {
    if r.hi == r.lo { 0.5 } else { (v / r.lo).ln() / (r.hi / r.lo).ln() }
}

/// The gain at unit-cube coordinate `u` of `r`.
pub(super) fn from_unit(r: &GainRange, u: f64) -> f64 {
    (r.lo * (r.hi / r.lo).powf(u)).clamp(r.lo, r.hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unit_coordinates_round_trip_on_a_log_scale() {
        let r = GainRange { gain: Gain::K5, lo: 1.0, hi: 100.0 };
        assert!((from_unit(&r, 0.5) - 10.0).abs() < 1e-12);
        assert!((to_unit(&r, 10.0) - 0.5).abs() < 1e-12);
        assert_eq!(from_unit(&r, 2.0), 100.0);
        for g in Gain::ALL {
            assert_eq!(Gain::from_name(g.name()), Some(g));
        }
    }
}
