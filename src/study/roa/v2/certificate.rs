//! The c*_free certificate and its checker, which trusts nothing from the search.

use crate::units::Readable as R;
use serde::{Deserialize, Serialize};

use super::problem::RoaProblem;
use crate::study::roa::bnb::walk_split;
use crate::study::roa::{Claim, MAX_Z_LEAD, RoaError, domain, split_reference};

/// A partition of the state domain and what each leaf proves: anyone can
/// re-check it with [`check`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Certificate {
    /// What it certifies.
    pub kind: String,
    /// The problem.
    pub problem: RoaProblem,
    /// The certified level: every state with `V2 < level` commands an attainable torque.
    pub level: f64,
    /// Half-width of the domain in each `e_i`; outside it `V2 > level`.
    pub e_bound: f64,
    /// Half-width of the domain in each `z_i = w_i + k5 e_i` (rad/s); outside it `V2 > level`.
    pub z_bound: f64,
    /// How many more times the partition halves each `z_i` than each `e_i`
    /// (0 to [`crate::study::roa::MAX_Z_LEAD`]; left out of the file at 0):
    /// its boxes split relative to [`crate::study::roa::split_reference`].
    #[serde(default, skip_serializing_if = "crate::study::roa::is_zero")]
    pub z_lead: u32,
    /// The partition tree in preorder, one bit per node (1 = split, 0 =
    /// leaf), packed most significant bit first, as hex. Every leaf must be
    /// proved outside the unit ball of `e`, attainable, or at `V2 >= level`.
    pub tree: String,
}

/// The highest level certified: `V2 < 1` implies `1 - e4 < 1`, so `e4 > 0`
/// and the sign choice of `q_d` (`e4 >= 0`) is never crossed.
pub const MAX_LEVEL: f64 = 1.0;

/// The kind string of a free-level certificate.
pub const FREE_KIND: &str = "quadstep roa c_free v2";

/// What a successful check verified.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Checked {
    /// The level certified.
    pub level: f64,
    /// Leaves verified.
    pub leaves: usize,
    /// Of which: attainable, level, outside.
    pub attainable: usize,
    /// See `attainable`.
    pub at_level: usize,
    /// See `attainable`.
    pub outside: usize,
}

/// Re-verify a certificate without trusting the search: rebuild every box
/// of the partition from the domain and the tree, and prove each leaf's
/// claim again in interval arithmetic; check that the rate box bounds the
/// level set. Any failure refuses the certificate.
pub fn check(c: &Certificate) -> Result<Checked, RoaError> {
    let refuse = |m: String| Err(RoaError::Refused(m));
    if c.kind != FREE_KIND {
        return refuse(crate::study::roa::wrong_kind(&c.kind, FREE_KIND));
    }
    if c.z_lead > MAX_Z_LEAD {
        return refuse(format!("z_lead {} is not allowed: 0 to {MAX_Z_LEAD}", c.z_lead));
    }
    let pr = c.problem.prepare()?;
    if !(c.level.is_finite() && c.level > 0.0 && c.level <= MAX_LEVEL) {
        return refuse(format!(
            "level {} is not allowed: in (0, {MAX_LEVEL}] (V2 < 1 keeps e4 > 0, where the sign choice of q_d holds)",
            R(c.level)
        ));
    }
    let (eb, zb) = pr.bounds(c.level);
    if !(c.e_bound >= eb && c.z_bound >= zb && c.e_bound.is_finite() && c.z_bound.is_finite()) {
        return refuse(format!(
            "domain |e_i| <= {}, |z_i| <= {} is smaller than the level set needs ({}, {}): states outside it could lie below the level",
            R(c.e_bound),
            R(c.z_bound),
            R(eb),
            R(zb)
        ));
    }
    let dom = domain(c.e_bound, c.z_bound);
    let mut out = Checked { level: c.level, leaves: 0, attainable: 0, at_level: 0, outside: 0 };
    walk_split(&c.tree, &dom, &split_reference(c.e_bound, c.z_bound, c.z_lead), |b| {
        out.leaves += 1;
        match pr.classify(b, c.level) {
            Some(Claim::Outside) => out.outside += 1,
            Some(Claim::Attainable) => out.attainable += 1,
            Some(Claim::Level) => out.at_level += 1,
            _ => {
                return Err(format!(
                    "leaf {} (box {:?}) is neither outside, attainable nor at V2 >= {}",
                    out.leaves,
                    b.map(|x| [x.lo, x.hi]),
                    c.level
                ));
            }
        }
        Ok(())
    })
    .map_err(RoaError::Refused)?;
    Ok(out)
}
