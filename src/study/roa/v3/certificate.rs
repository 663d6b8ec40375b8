//! The c*_lag certificate and its checker, which trusts nothing from the search.

use serde::{Deserialize, Serialize};

use super::{LAG_KIND, LagProblem, lag_domain};
use crate::study::roa::bnb::prove_leaves;
use crate::study::roa::v2::certificate::MAX_LEVEL;
use crate::study::roa::{RoaError, bnb::LeafClaims};

/// A partition of the lag-aware law's state domain and what each leaf
/// proves: anyone can re-check it with [`check_lag`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LagCertificate {
    /// What it certifies ([`LAG_KIND`]).
    pub kind: String,
    /// The problem.
    pub problem: LagProblem,
    /// The certified level: every state with `V3 < level` (speeds inside
    /// the limits) commands rotor targets inside the limits.
    pub level: f64,
    /// Half-width of the domain in each `e_i`.
    pub e_bound: f64,
    /// Half-width in each `z_i = w_i + k5 e_i` (rad/s).
    pub z_bound: f64,
    /// Half-width in each `z3_i` (N m).
    pub s_bound: f64,
    /// The partition tree (preorder bits, 1 = split, hex), as for c*_free.
    pub tree: String,
}

/// What a successful check verified: the level and the leaves by claim
/// (outside, attainable, level).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LagChecked {
    /// The level certified.
    pub level: f64,
    /// Leaves by claim (none decreasing).
    pub claims: LeafClaims,
}

/// Re-verify a lag-aware certificate without trusting the search.
pub fn check_lag(c: &LagCertificate) -> Result<LagChecked, RoaError> {
    let refuse = |m: String| Err(RoaError::Refused(m));
    if c.kind != LAG_KIND {
        return refuse(crate::study::roa::wrong_kind(&c.kind, LAG_KIND));
    }
    let pr = c.problem.prepare()?;
    if !(c.level.is_finite() && c.level > 0.0 && c.level <= MAX_LEVEL) {
        return refuse(format!(
            "level {} is not allowed: in (0, {MAX_LEVEL}] (V3 < 1 keeps e4 > 0, where the sign choice of q_d holds)",
            c.level
        ));
    }
    let (eb, zb, sb) = pr.bounds(c.level);
    let bounds = [c.e_bound, c.z_bound, c.s_bound];
    if !(bounds.iter().all(|x| x.is_finite()) && c.e_bound >= eb && c.z_bound >= zb && c.s_bound >= sb) {
        return refuse(format!(
            "domain |e_i| <= {}, |z_i| <= {}, |z3_i| <= {} is smaller than the level set needs ({eb}, {zb}, {sb})",
            c.e_bound, c.z_bound, c.s_bound
        ));
    }
    let dom = lag_domain(c.e_bound, c.z_bound, c.s_bound);
    let claims =
        prove_leaves(&c.tree, &dom, |b| pr.classify(b, c.level), "V3", c.level, false).map_err(RoaError::Refused)?;
    Ok(LagChecked { level: c.level, claims })
}
