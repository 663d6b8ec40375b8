//! Typed overrides of a scenario file: what the CLI's flags and the studies
//! vary. Each names one field of the file in the file's own units, and the
//! overridden file is validated like any other ([`super::Scenario::with`]).

use super::file::ScenarioFile;
use crate::allocation::AllocatorKind;
use crate::control::LawKind;

/// One changed field of a scenario file (file units: degrees, seconds).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Override {
    /// `attitude_control.law`.
    Law(LawKind),
    /// `attitude_control.k5`.
    K5(f64),
    /// `attitude_control.k6`.
    K6(f64),
    /// One of a peer law's two gains, `attitude_control.<law>.<name>`
    /// (index 0 plays the part of k5, 1 of k6: [`Override::primary`]).
    PeerGain(LawKind, usize, f64),
    /// `attitude_control.k7`.
    K7(f64),
    /// `attitude_control.gamma`.
    Gamma(f64),
    /// `position_control.k1` (s^-2).
    K1(f64),
    /// `position_control.k2` (s^-1).
    K2(f64),
    /// `position_control.k3` (s^-2).
    K3(f64),
    /// `position_control.k4` (s^-1).
    K4(f64),
    /// `position_control.psi_deg` (deg).
    PsiDeg(f64),
    /// `rotors.tau_m` (s).
    TauM(f64),
    /// `model_error.relative` (-).
    ModelError(f64),
    /// `model_error.mass` (-).
    MassError(f64),
    /// `simulation.actuator_delay` (s).
    ActuatorDelay(f64),
    /// `allocation.allocator`.
    Allocator(AllocatorKind),
    /// `monte_carlo.runs`.
    Runs(usize),
    /// `monte_carlo.seed`.
    MonteCarloSeed(u64),
    /// `mission.reference`.
    Reference(crate::sim::ReferenceKind),
    /// `attitude_control.feed_forward`.
    FeedForward(bool),
}

impl Override {
    /// The override of gain `i` (0: the one in k5's place, 1: k6's) of
    /// `law`: `k5`/`k6` for the backstepping laws and a user's design
    /// (`None`), the law's own table for a peer law.
    pub fn primary(law: Option<LawKind>, i: usize, value: f64) -> Override {
        match law {
            Some(l) if !l.backstepping() => Override::PeerGain(l, i, value),
            _ if i == 0 => Override::K5(value),
            _ => Override::K6(value),
        }
    }

    /// Write this value into `file`.
    pub fn apply(&self, file: &mut ScenarioFile) {
        match *self {
            Override::Law(l) => file.attitude_control.law = l,
            Override::K5(k) => file.attitude_control.k5 = k,
            Override::K6(k) => file.attitude_control.k6 = k,
            Override::PeerGain(law, i, k) => {
                let ac = &mut file.attitude_control;
                let first = i == 0;
                match law {
                    LawKind::Se3 => {
                        let g = ac.se3.get_or_insert_with(Default::default);
                        *(if first { &mut g.k_r } else { &mut g.k_w }) = Some(k);
                    }
                    LawKind::Px4 => {
                        let g = ac.px4.get_or_insert_with(Default::default);
                        *(if first { &mut g.roll_p } else { &mut g.rollrate_p }) = Some(k);
                    }
                    LawKind::Indi => {
                        let g = ac.indi.get_or_insert_with(Default::default);
                        *(if first { &mut g.k_att } else { &mut g.k_rate }) = Some(k);
                    }
                    // Override::primary never makes one for another law.
                    _ => {}
                }
            }
            Override::K7(k) => file.attitude_control.k7 = Some(k),
            Override::Gamma(g) => file.attitude_control.gamma = Some(g),
            Override::K1(k) => file.position_control.k1 = k,
            Override::K2(k) => file.position_control.k2 = k,
            Override::K3(k) => file.position_control.k3 = k,
            Override::K4(k) => file.position_control.k4 = k,
            Override::PsiDeg(p) => file.position_control.psi_deg = p,
            Override::TauM(t) => file.rotors.tau_m = t,
            Override::ModelError(m) => file.model_error.relative = m,
            Override::MassError(m) => file.model_error.mass = m,
            Override::ActuatorDelay(d) => file.simulation.actuator_delay = Some(d),
            Override::Allocator(a) => file.allocation.allocator = a,
            Override::Runs(n) => file.monte_carlo.runs = n,
            Override::MonteCarloSeed(s) => file.monte_carlo.seed = s,
            // The defaults are written as absent, so that a scenario's hash
            // does not depend on whether its default was spelt out.
            Override::Reference(r) => file.mission.reference = (r != crate::sim::ReferenceKind::Linear).then_some(r),
            Override::FeedForward(b) => file.attitude_control.feed_forward = b.then_some(true),
        }
    }
}

impl std::fmt::Display for Override {
    /// As the line would read in the file.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Override::Law(l) => write!(f, "attitude_control.law = {:?}", l.name()),
            Override::K5(k) => write!(f, "attitude_control.k5 = {k}"),
            Override::K6(k) => write!(f, "attitude_control.k6 = {k}"),
            Override::PeerGain(law, i, k) => {
                write!(f, "attitude_control.{}.{} = {k}", law.name(), law.gain_names()[(*i).min(1)])
            }
            Override::K7(k) => write!(f, "attitude_control.k7 = {k}"),
            Override::Gamma(g) => write!(f, "attitude_control.gamma = {g}"),
            Override::K1(k) => write!(f, "position_control.k1 = {k}"),
            Override::K2(k) => write!(f, "position_control.k2 = {k}"),
            Override::K3(k) => write!(f, "position_control.k3 = {k}"),
            Override::K4(k) => write!(f, "position_control.k4 = {k}"),
            Override::PsiDeg(p) => write!(f, "position_control.psi_deg = {p}"),
            Override::TauM(t) => write!(f, "rotors.tau_m = {t}"),
            Override::ModelError(m) => write!(f, "model_error.relative = {m}"),
            Override::MassError(m) => write!(f, "model_error.mass = {m}"),
            Override::ActuatorDelay(d) => write!(f, "simulation.actuator_delay = {d}"),
            Override::Allocator(a) => write!(f, "allocation.allocator = {:?}", a.name()),
            Override::Runs(n) => write!(f, "monte_carlo.runs = {n}"),
            Override::MonteCarloSeed(s) => write!(f, "monte_carlo.seed = {s}"),
            Override::Reference(r) => write!(f, "mission.reference = {:?}", r.name()),
            Override::FeedForward(b) => write!(f, "attitude_control.feed_forward = {b}"),
        }
    }
}
