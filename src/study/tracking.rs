//! Tracking a moving attitude: the paper's Monte Carlo study flown on the
//! min-snap trajectory through the mission's waypoints, every law of the
//! campaign without and (where it has one) with its attitude feed-forward,
//! beside the SE(3) law, the field's tracking controller; and the motor-lag
//! sweep of [`super::lag`] for the laws with feed-forward, with it and
//! without, because the feed-forward closes a second loop around the rotors
//! (the Monte Carlo report's min-snap section).

use super::StudyError;
use super::lag::{LAG_SWEEP, LAG_SWEEP_RUNS, LagPoint, degraded_at, sweep};
use super::monte_carlo::{StudyResult, monte_carlo};
use super::shard::Shard;
use crate::control::LawKind;
use crate::params::{Override, Scenario};
use crate::sim::{ReferenceKind, SimError, Uncertainty};

/// One law flown on the reference, with or without its feed-forward.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Variant {
    /// The law.
    pub law: LawKind,
    /// Whether it is given the desired rates (`attitude_control.feed_forward`).
    pub feed_forward: bool,
}

impl Variant {
    /// `corrected`, `corrected + ff`.
    pub fn label(&self) -> String {
        format!("{}{}", self.law.name(), if self.feed_forward { " + ff" } else { "" })
    }

    /// `corrected`, `corrected-ff`: for file names.
    pub fn slug(&self) -> String {
        format!("{}{}", self.law.name(), if self.feed_forward { "-ff" } else { "" })
    }

    /// `base` flying `reference` with this law and feed-forward.
    pub fn scenario(&self, base: &Scenario, reference: ReferenceKind) -> Result<Scenario, StudyError> {
        Ok(base.with(&[
            Override::Law(self.law),
            Override::FeedForward(self.feed_forward),
            Override::Reference(reference),
        ])?)
    }
}

/// The laws' variants flown: each law of `laws` without feed-forward and,
/// where it has one, with it; then the SE(3) law both ways (the yardstick),
/// unless `laws` has it already. Each once, in that order.
pub fn variants(laws: &[LawKind]) -> Vec<Variant> {
    let mut out: Vec<Variant> = Vec::new();
    for &law in laws.iter().chain(&[LawKind::Se3]) {
        let both = [Variant { law, feed_forward: false }, Variant { law, feed_forward: true }];
        for v in both.into_iter().take(if law.feed_forward() { 2 } else { 1 }) {
            if !out.contains(&v) {
                out.push(v);
            }
        }
    }
    out
}

/// One variant's lag sweep at the fastest speed.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackingSweep {
    /// The law and its feed-forward.
    pub variant: Variant,
    /// The sweep, shortest lag first ([`LAG_SWEEP`], [`LAG_SWEEP_RUNS`] runs each).
    pub points: Vec<LagPoint>,
    /// The first swept lag where the flight degraded ([`degraded_at`]).
    pub degraded_at: Option<f64>,
}

/// What the tracking study flew.
#[derive(Debug, Clone)]
pub struct TrackingStudy {
    /// The reference flown ([`ReferenceKind::MinSnap`]).
    pub reference: ReferenceKind,
    /// One result per variant, in the order of [`variants`].
    pub results: Vec<(Variant, StudyResult)>,
    /// Per variant (the same order) and speed, the peak Phi (deg) of one run
    /// with no model error, sensor error or disturbance: the part of the
    /// study's peak Phi that is the reference's (`None`: the run diverged).
    pub noiseless: Vec<Vec<Option<f64>>>,
    /// The speed of the lag sweeps (the mission's fastest, m/s).
    pub speed: f64,
    /// The lag sweeps of the variants whose law has a feed-forward (both ways).
    pub sweeps: Vec<TrackingSweep>,
}

impl TrackingStudy {
    /// The result of `law` with or without feed-forward, if it was flown.
    pub fn result(&self, law: LawKind, feed_forward: bool) -> Option<&StudyResult> {
        self.results.iter().find(|(v, _)| v.law == law && v.feed_forward == feed_forward).map(|(_, r)| r)
    }
}

/// Build every variant's scenario and plan its min-snap reference at every
/// speed: what [`tracking_study`] would refuse is refused before any run of
/// the campaign (a waypoint list the planner cannot fly, a law whose
/// feed-forward the file refuses).
pub fn check(base: &Scenario, laws: &[LawKind]) -> Result<(), StudyError> {
    let refuse = |v: &Variant, e: &dyn std::fmt::Display| {
        StudyError::Search(format!(
            "the report's min-snap section flies every law on a min-snap trajectory through the waypoints, and \
             cannot fly the {} law there: {e} (nothing was flown)",
            v.label()
        ))
    };
    for v in variants(laws) {
        let sc = v.scenario(base, ReferenceKind::MinSnap).map_err(|e| refuse(&v, &e))?;
        for &speed in &sc.mission().speeds {
            sc.run_builder(speed).map_err(|e| refuse(&v, &e))?;
        }
    }
    Ok(())
}

/// Fly the study of `base` on the min-snap reference for every variant of
/// `laws` ([`variants`]), whole (every run at every speed, the study's
/// seeds), and sweep the motor lag for the laws with feed-forward.
/// `progress` gets one stage per variant and one per sweep.
pub fn tracking_study(
    base: &Scenario,
    laws: &[LawKind],
    progress: &dyn super::Progress,
) -> Result<TrackingStudy, StudyError> {
    let reference = ReferenceKind::MinSnap;
    let variants = variants(laws);
    // Every scenario is built before the first run: a refusal costs nothing.
    let scenarios = variants.iter().map(|v| v.scenario(base, reference)).collect::<Result<Vec<_>, _>>()?;
    let mut results = Vec::new();
    for (v, sc) in variants.iter().zip(&scenarios) {
        let total = sc.mission().speeds.len() * sc.monte_carlo().runs;
        progress.stage(&format!("minsnap {}", v.label()), total as u64);
        results.push((*v, monte_carlo(sc, Shard::ALL, &|| progress.step())?));
    }
    let noiseless = scenarios
        .iter()
        .map(|sc| sc.mission().speeds.iter().map(|&v| noiseless_peak_phi(sc, v)).collect())
        .collect::<Result<Vec<_>, _>>()?;
    let speed = base.mission().speeds.iter().copied().fold(f64::NAN, f64::max);
    let mut sweeps = Vec::new();
    for (v, sc) in variants.iter().zip(&scenarios).filter(|(v, _)| v.law.feed_forward() && v.law.backstepping()) {
        progress.stage(&format!("lag {}", v.label()), (LAG_SWEEP.len() * LAG_SWEEP_RUNS) as u64);
        let points = sweep(sc, v.law, speed, &LAG_SWEEP, LAG_SWEEP_RUNS, &|| progress.step())?;
        let degraded_at = degraded_at(&points);
        sweeps.push(TrackingSweep { variant: *v, points, degraded_at });
    }
    Ok(TrackingStudy { reference, results, noiseless, speed, sweeps })
}

/// The peak Phi (deg) of `scenario` at `speed` flown with no uncertainty
/// (`None` if it diverged).
pub fn noiseless_peak_phi(scenario: &Scenario, speed: f64) -> Result<Option<f64>, StudyError> {
    let speed_index = scenario.mission().speeds.iter().position(|&v| v == speed).unwrap_or(0);
    let fail = |source| StudyError::Run { speed_index, run: 0, seed: 0, source };
    let mut sim = scenario.run_builder(speed)?.uncertainty(Uncertainty::NONE).build().map_err(fail)?;
    let mut peak: f64 = 0.0;
    match sim.run(|s| peak = peak.max(s.phi)) {
        Ok(_) => Ok(Some(peak.to_degrees())),
        Err(SimError::Diverged { .. }) => Ok(None),
        Err(e) => Err(fail(e)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_law_once_each_way_it_has_and_se3_as_the_yardstick() {
        let names = |laws: &[LawKind]| variants(laws).iter().map(Variant::label).collect::<Vec<_>>();
        assert_eq!(
            names(&[LawKind::Paper, LawKind::Corrected, LawKind::Corrected, LawKind::LagAware]),
            ["paper", "corrected", "corrected + ff", "lag-aware", "lag-aware + ff", "se3", "se3 + ff"]
        );
        assert_eq!(names(&[LawKind::Se3, LawKind::Px4]), ["se3", "se3 + ff", "px4"]);
        assert_eq!(Variant { law: LawKind::LagAware, feed_forward: true }.slug(), "lag-aware-ff");
    }
}
