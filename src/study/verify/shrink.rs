//! Shrinking a counterexample toward the nominal scenario, as proptest
//! shrinks a failing input.

use super::{Judged, Problem, nominal};
use crate::study::StudyError;

/// A counterexample moved toward the nominal scenario while it stays one.
#[derive(Debug, Clone, PartialEq)]
pub struct Shrunk {
    /// The shrunk counterexample, judged.
    pub judged: Judged,
    /// Simulations the shrinking flew.
    pub simulations: usize,
}

/// Shrink the counterexample `cex` (the set not met): each coordinate in
/// turn goes to its nominal value if the point stays a counterexample
/// there, otherwise as close to it as `steps` bisections find while it stays
/// one. The seed and the error axis have no nominal value and are kept.
/// Every accepted point was flown and judged, so the result is a
/// counterexample by construction; a point that is not one comes back as is.
pub fn shrink(problem: &Problem, cex: &Judged, steps: usize) -> Result<Shrunk, StudyError> {
    shrink_while(problem, cex, steps, &Judged::violates)
}

/// [`shrink`] for one requirement: the point moves toward nominal while
/// requirement `r` (in the spec file's order) stays violated.
pub fn shrink_requirement(problem: &Problem, cex: &Judged, r: usize, steps: usize) -> Result<Shrunk, StudyError> {
    shrink_while(problem, cex, steps, &|j: &Judged| j.robustness.get(r).is_none_or(|x| *x <= 0.0 || x.is_nan()))
}

fn shrink_while(
    problem: &Problem,
    cex: &Judged,
    steps: usize,
    fails: &dyn Fn(&Judged) -> bool,
) -> Result<Shrunk, StudyError> {
    let mut best = cex.clone();
    let mut simulations = 0;
    if !fails(&best) {
        return Ok(Shrunk { judged: best, simulations });
    }
    for k in 0..best.point.values.len() {
        let (dim, from) = best.point.values[k];
        let Some(to) = nominal(problem.scenario, dim) else { continue };
        if from == to {
            continue;
        }
        let at = |v: f64, best: &Judged| {
            let mut p = best.point.clone();
            p.values[k].1 = v;
            p
        };
        // Straight to nominal first.
        let j = problem.judge(cex.index, at(to, &best))?;
        simulations += 1;
        if fails(&j) {
            best = j;
            continue;
        }
        // A choice has nothing between its values.
        if dim.is_choice() {
            continue;
        }
        // Bisect between the failing value (nearer `from`) and the passing one (`to`).
        let (mut bad, mut good) = (from, to);
        for _ in 0..steps {
            let mid = 0.5 * (bad + good);
            let j = problem.judge(cex.index, at(mid, &best))?;
            simulations += 1;
            if fails(&j) {
                bad = mid;
                best = j;
            } else {
                good = mid;
            }
        }
    }
    Ok(Shrunk { judged: best, simulations })
}
