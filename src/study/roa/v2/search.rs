//! The c*_free search: the largest level of V2 below which the corrected
//! law's torque is attainable, by the branch and bound of [`crate::study::roa::bnb`].

use super::certificate::{Certificate, FREE_KIND, MAX_LEVEL};
use super::problem::{Prepared, RoaProblem};
use crate::study::roa::bnb::{LeafClaims, Prover, branch_and_bound_from};
pub use crate::study::roa::bnb::{SIZING_BOXES, SearchSettings};
use crate::study::roa::{Claim, RoaError, StateBox, check_lead, domain, split_reference};

/// What the search found.
#[derive(Debug, Clone, PartialEq)]
pub struct FreeLevel {
    /// The certificate (its `level` is c*_free).
    pub certificate: Certificate,
    /// The lowest V2 found at a state whose torque is unattainable: the
    /// true largest level is at most this (float evaluation, not certified).
    pub upper: f64,
    /// The state where it was found.
    pub upper_state: [f64; 6],
    /// Boxes evaluated.
    pub boxes: usize,
    /// Leaves by claim (none decreasing: attainability is the claim).
    pub claims: LeafClaims,
    /// Whether the search stopped on its box budget before the gap closed.
    pub budget_hit: bool,
}

/// Search for c*_free: the largest level below which every state commands
/// an attainable torque, certified; its boxes split at lead 0
/// ([`certify_free_with_lead`]).
pub fn certify_free(problem: &RoaProblem, settings: &SearchSettings) -> Result<FreeLevel, RoaError> {
    certify_free_with_lead(problem, settings, 0)
}

/// [`certify_free`] with a partition that halves each `z_i` `z_lead` more
/// times than each `e_i` (0 to [`crate::study::roa::MAX_Z_LEAD`]; the
/// certificate states it). Measured at the paper's gains (gap 0.05): 2.82M
/// boxes at lead 0, 546k at 1, 173k at 2, 85k at 3, 102k at 4, 280k at 5;
/// the best lead moves with the gains (the tuned k6 = 0.3 takes 0).
pub fn certify_free_with_lead(
    problem: &RoaProblem,
    settings: &SearchSettings,
    z_lead: u32,
) -> Result<FreeLevel, RoaError> {
    check_lead(z_lead)?;
    let pr = problem.prepare()?;
    // An upper bound to start: the lowest V2 among unattainable states at
    // rest along rays of e, and at zero error along rays of w.
    let mut upper = f64::INFINITY;
    let mut upper_state = [0.0; 6];
    let consider = |x: [f64; 6], upper: &mut f64, at: &mut [f64; 6]| {
        if x[0] * x[0] + x[1] * x[1] + x[2] * x[2] <= 1.0 && !pr.attainable_at(&x) {
            let v = pr.v2_at(&x);
            if v < *upper {
                *upper = v;
                *at = x;
            }
        }
    };
    for d in 0..6 {
        for s in [-1.0, 1.0] {
            for k in 1..=400 {
                let mut x = [0.0; 6];
                x[d] = s * k as f64 * if d < 3 { 1.0 / 400.0 } else { 0.25 };
                consider(x, &mut upper, &mut upper_state);
            }
        }
    }
    if !upper.is_finite() {
        return Err(RoaError::Unsupported(
            "no unattainable state found along the axes up to 100 rad/s: the rotors never saturate here".into(),
        ));
    }
    let mut upper = upper.min(MAX_LEVEL);
    let (eb, zb) = pr.bounds(upper);
    let dom = domain(eb, zb);
    let mut prover = FreeProver { pr: &pr, at: upper_state };
    let reference = split_reference(eb, zb, z_lead);
    let found = branch_and_bound_from(&mut prover, &dom, &reference, &mut upper, settings);
    // The domain was sized for the first `upper`, and the level is below it, so it holds {V2 < level}.
    let certificate = Certificate {
        kind: FREE_KIND.into(),
        problem: problem.clone(),
        level: crate::study::roa::bnb::stated_level(found.level),
        e_bound: eb,
        z_bound: zb,
        z_lead,
        tree: found.tree,
    };
    Ok(FreeLevel {
        certificate,
        upper,
        upper_state: prover.at,
        boxes: found.boxes,
        claims: found.claims,
        budget_hit: found.budget_hit,
    })
}

/// The free search's prover: attainability; a counterexample is a state
/// whose torque is not attainable.
struct FreeProver<'a> {
    pr: &'a Prepared,
    /// The counterexample of lowest V2 so far, `(e, w)`.
    at: [f64; 6],
}

impl Prover<6> for FreeProver<'_> {
    fn classify(&mut self, b: &StateBox, level: f64) -> Option<Claim> {
        self.pr.classify(b, level)
    }

    fn probe(&mut self, b: &StateBox, upper: &mut f64) {
        let x = self.pr.state_at_centre(b);
        if x[0] * x[0] + x[1] * x[1] + x[2] * x[2] <= 1.0 && !self.pr.attainable_at(&x) {
            let v = self.pr.v2_at(&x);
            if v < *upper {
                *upper = v;
                self.at = x;
            }
        }
    }

    fn v_lo(&self, b: &StateBox) -> f64 {
        self.pr.v2(b).lo
    }
}
