//! The search for c*_lag: the shared branch and bound with the lag-aware
//! prover, which classifies each round of boxes in parallel.

use super::certificate::LagCertificate;
use super::{LAG_KIND, LagBox, LagPrepared, LagProblem, lag_domain};
use crate::study::roa::bnb::{LeafClaims, Prover, SearchSettings, branch_and_bound, size_domain};
use crate::study::roa::v2::certificate::MAX_LEVEL;
use crate::study::roa::{Claim, RoaError};

/// What the search found.
#[derive(Debug, Clone, PartialEq)]
pub struct LagLevel {
    /// The certificate (its `level` is c*_lag).
    pub certificate: LagCertificate,
    /// The lowest V3 found at a counterexample (float, not certified).
    pub upper: f64,
    /// Where, `(e, w, z3)`.
    pub upper_state: [f64; 9],
    /// Boxes evaluated, the short searches that sized the domain included.
    pub boxes: usize,
    /// Of those, the short searches' ([`crate::study::roa::bnb::SIZING_BOXES`] each).
    pub sizing_boxes: usize,
    /// Leaves by claim: outside, attainable, level.
    pub claims: LeafClaims,
    /// Whether the search stopped on its box budget before the gap closed.
    pub budget_hit: bool,
}

struct LagProver<'a> {
    pr: &'a LagPrepared,
    at: [f64; 9],
}

impl Prover<9> for LagProver<'_> {
    fn classify(&mut self, b: &LagBox, level: f64) -> Option<Claim> {
        self.pr.classify(b, level)
    }

    fn probe(&mut self, b: &LagBox, upper: &mut f64) {
        let x = self.pr.state_at_centre(b);
        if self.pr.unattainable_at(&x) {
            let v = self.pr.v3_at(&x);
            if v < *upper {
                *upper = v;
                self.at = x;
            }
        }
    }

    fn v_lo(&self, b: &LagBox) -> f64 {
        self.pr.v3(b).lo
    }

    fn counterexample(&self) -> Option<[f64; 9]> {
        Some(self.at)
    }

    fn set_counterexample(&mut self, x: Option<[f64; 9]>) {
        if let Some(x) = x {
            self.at = x;
        }
    }

    fn batch(&self) -> usize {
        256
    }

    fn classify_batch(&mut self, boxes: &[LagBox], level: f64) -> Vec<Option<Claim>> {
        use rayon::prelude::*;
        let pr = self.pr;
        boxes.par_iter().map(|b| pr.classify(b, level)).collect()
    }
}

/// Search for c*_lag: the largest level below which every state commands
/// rotor targets inside the limits, certified.
pub fn certify_lag(problem: &LagProblem, settings: &SearchSettings) -> Result<LagLevel, RoaError> {
    let pr = problem.prepare()?;
    let mut prover = LagProver { pr: &pr, at: [0.0; 9] };
    // A first upper bound: counterexamples along the axes of e, w and z3.
    let mut upper = f64::INFINITY;
    for d in 0..9 {
        let step = match d {
            0..=2 => 1.0 / 400.0,
            3..=5 => 0.25,
            _ => 0.005,
        };
        for sign in [-1.0, 1.0] {
            for k in 1..=400 {
                let mut x = [0.0; 9];
                x[d] = sign * k as f64 * step;
                if pr.unattainable_at(&x) {
                    let v = pr.v3_at(&x);
                    if v < upper {
                        upper = v;
                        prover.at = x;
                    }
                }
            }
        }
    }
    if !upper.is_finite() {
        return Err(RoaError::Unsupported(
            "no state with a target outside the limits found along the axes: the rotors never saturate here".into(),
        ));
    }
    let mut upper = upper.min(MAX_LEVEL);
    // Where the axes' first bound is far above the true one (small gains), size the domain by short searches.
    let (sized, best, first_boxes) = size_domain(&mut prover, upper, settings, |l| {
        let (e, z, s) = pr.bounds(l);
        lag_domain(e, z, s)
    });
    if sized < upper {
        upper = sized;
    }
    let (eb, zb, sb) = pr.bounds(upper);
    let dom = lag_domain(eb, zb, sb);
    let found = branch_and_bound(&mut prover, &dom, &mut upper, settings);
    // A lower counterexample from the sizing passes than the final search's.
    if let Some((u, x)) = best
        && u < upper
    {
        upper = u;
        prover.set_counterexample(Some(x));
    }
    if found.level <= 0.0 {
        return Err(RoaError::Unsupported(format!(
            "{} boxes certified no level above 0 (the boxes around the equilibrium are still too wide): give a larger budget",
            found.boxes
        )));
    }
    let certificate = LagCertificate {
        kind: LAG_KIND.into(),
        problem: problem.clone(),
        level: crate::study::roa::bnb::stated_level(found.level),
        e_bound: eb,
        z_bound: zb,
        s_bound: sb,
        tree: found.tree,
    };
    Ok(LagLevel {
        certificate,
        upper,
        upper_state: prover.at,
        boxes: first_boxes + found.boxes,
        sizing_boxes: first_boxes,
        claims: found.claims,
        budget_hit: found.budget_hit,
    })
}
