//! A certified region of attraction of the corrected law under rotor
//! saturation (`quadstep roa`).
//!
//! **Theorem** (reports/derivation.md, step C5). With `q_d` constant (by
//! symmetry the reference attitude `[0 0 0 1]`), the sign of `q_d` chosen so
//! that `e4 >= 0`, no motor lag, no noise and the exact model, the corrected
//! law's torque `tau_b` gives `V2_dot = -k5/2 |eps|^2 - k6 |z2|^2` wherever
//! the rotors can deliver it. If every state with `V2 < c` commands an
//! attainable torque, the set `{V2 < c}` is forward invariant (V2 cannot rise
//! inside it) and every trajectory that starts in it converges to the
//! equilibrium. `c*_free` is a certified lower bound of the largest such `c`.
//!
//! **State.** `x = (e, w)`: `e` the vector part of the attitude error
//! quaternion (`e4 = +sqrt(1 - |e|^2)`), `w` the body rate (rad/s). Then
//! `eps = e`, `V1 = 1 - e4`, `z2 = w + k5 e`, `V2 = V1 + 1/2 z2^T J z2`,
//! `e_dot = 1/2 (e4 w + e x w)` and
//! `tau_b = w x Jw - (1/2 + k5 k6) e - k6 w - k5 J e_dot` (eq. 33, corrected).
//!
//! **Attainable.** With 4 rotors the mixer `M` is square and invertible, so
//! the squared speeds that give thrust `f` and torque `tau` are
//! `u = M^-1 [f; tau]`; the torque is attainable exactly when every
//! `u_i` is in `[Omega_min^2, Omega_max^2]`. The thrust is the hover thrust
//! (or every thrust of a stated range).
//!
//! **Method.** Branch and bound over boxes of `x` in interval arithmetic with
//! outward rounding ([`interval`]): a box is a leaf when it lies outside the
//! unit ball of `e`, when every state in it is proved to command an
//! attainable torque, or when `V2 >= c` is proved on it. The search keeps the
//! lowest `V2` at a box centre whose torque is unattainable (an upper bound
//! of the true level) and splits the boxes of lowest `V2` bound first. The
//! partition is written as a [`Certificate`] that [`check`] re-verifies box
//! by box without trusting the search.
//!
//! c*_sat (the allocator's saturated torque) is in [`v2::saturated`]; the
//! lag-aware law's level of V3 over `(e, w, z3)`, c*_lag, and of V4 in
//! [`v3`]. The branch and bound they share is [`bnb`]; [`any`] reads and
//! checks a certificate of any kind; [`campaign`] is `quadstep report roa`'s study.

pub mod any;
pub mod bnb;
pub mod campaign;
pub mod dual;
pub mod envelope;
pub mod interval;
pub mod sampled;
pub mod v2;
pub mod v3;
pub mod zonotope;

pub use any::{AnyCertificate, CheckReport, LeafClaims};
pub use bnb::SearchSettings;
pub use v2::certificate::{Certificate, Checked, FREE_KIND, MAX_LEVEL, check};
pub use v2::problem::{Prepared, RoaProblem};
pub use v2::search::{FreeLevel, certify_free, certify_free_with_lead};

use interval::Interval;

/// A box of states in the coordinates `(e1, e2, e3, z1, z2, z3)`, with
/// `z = z2 = w + k5 e` (rad/s): V2 separates in them, so its bounds are tight
/// and the level set is nearly a box.
pub type StateBox = [Interval; 6];

/// Why a region cannot be certified for a scenario, or a certificate is refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RoaError {
    /// The vehicle or the law is outside what the method covers.
    #[error("{0}")]
    Unsupported(String),
    /// A certificate does not hold.
    #[error("certificate refused: {0}")]
    Refused(String),
    /// A file is not a certificate this build reads (not JSON, an unknown field or kind).
    #[error("{0}")]
    NotACertificate(String),
}

/// The refusal of a certificate whose kind is `found` where `expected` is
/// checked: an earlier format of the same kind is named as such, since this
/// build would rebuild another partition from that file's tree.
pub(super) fn wrong_kind(found: &str, expected: &str) -> String {
    if earlier_format(found, expected) {
        format!(
            "kind {found:?} was written by an earlier build of quadstep, whose split rule and outward rounding \
             differ from this build's (it would rebuild another partition from the file's tree): re-run the \
             search that wrote it with this build, which writes {expected:?}"
        )
    } else {
        format!("kind {found:?}: expected {expected:?}")
    }
}

/// Whether `found` is the kind string an earlier build wrote for `expected`'s kind.
pub(super) fn earlier_format(found: &str, expected: &str) -> bool {
    expected.strip_suffix(" v2").and_then(|stem| found.strip_prefix(stem)) == Some(" v1")
}

/// What a leaf of the partition proves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum Claim {
    /// No state in the box: every point has `|e| > 1`.
    Outside,
    /// Every state in the box commands an attainable torque.
    Attainable,
    /// `V2 >= level` everywhere in the box.
    Level,
    /// `V2_dot < 0` everywhere in the box with the allocated torque (c*_sat only).
    Decreasing,
}

/// The domain box of a certificate: `|e_i| <= e`, `|z_i| <= z`.
pub(super) fn domain(e: f64, z: f64) -> StateBox {
    let ei = Interval::new(-e, e);
    let zi = Interval::new(-z, z);
    [ei, ei, ei, zi, zi, zi]
}

/// The largest lead of the rates over the attitude a certificate may state ([`split_reference`]).
pub const MAX_Z_LEAD: u32 = 16;

/// The box a partition splits relative to ([`split`]): the domain with each
/// `e_i` half-width scaled by `2^z_lead`, so that each `z_i` is halved
/// `z_lead` more times than each `e_i` (the ratios stay exact); the domain
/// itself at lead 0.
pub fn split_reference(e_bound: f64, z_bound: f64, z_lead: u32) -> StateBox {
    domain(e_bound * f64::from(1u32 << z_lead.min(MAX_Z_LEAD)), z_bound)
}

/// A lead a search may take or a certificate state: 0 to [`MAX_Z_LEAD`].
pub(super) fn check_lead(z_lead: u32) -> Result<(), RoaError> {
    if z_lead > MAX_Z_LEAD {
        return Err(RoaError::Unsupported(format!(
            "a lead of {z_lead} halvings of the rates over the attitude is not allowed: 0 to {MAX_Z_LEAD}"
        )));
    }
    Ok(())
}

/// Whether a lead is 0 (a certificate then leaves the field out).
pub(super) fn is_zero(z_lead: &u32) -> bool {
    *z_lead == 0
}

/// The split of a box: the dimension widest relative to the box
/// `reference` (the domain, or the domain with some widths scaled by powers
/// of two), at its midpoint, ties to the lowest index. Shared by the search
/// and the checker.
///
/// In exact arithmetic the relative widths are powers of two and compare
/// exactly; in floats the midpoints round, so two widths that halved
/// equally often differ in the last places. A ratio counts as wider only
/// when it exceeds the best by a relative 1e-6 (genuine ratios differ by a
/// factor of two), so that the choice follows the halvings and not the
/// rounding: otherwise the last-place noise picks the dimension, and a
/// domain one ulp wider builds another tree (measured: 0.68 to 3.3 million
/// boxes for the same c*_free).
pub(super) fn split<const N: usize>(b: &[Interval; N], reference: &[Interval; N]) -> ([Interval; N], [Interval; N]) {
    let mut d = 0;
    let mut best = -1.0;
    for (i, (x, y)) in b.iter().zip(reference).enumerate() {
        let rel = (x.hi - x.lo) / (y.hi - y.lo);
        if rel > best * (1.0 + 1e-6) {
            best = rel;
            d = i;
        }
    }
    let m = b[d].mid();
    let (mut l, mut r) = (*b, *b);
    l[d].hi = m;
    r[d].lo = m;
    (l, r)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Repeated splits take the dimensions in turn, as they would in exact
    /// arithmetic, over domains whose half-widths are not short binary
    /// fractions (c*_free's at the paper's gains, and the same one ulp
    /// narrower): the midpoints' rounding does not choose the dimension.
    #[test]
    fn the_split_takes_the_dimensions_in_turn_whatever_the_rounding() {
        for (e, z) in
            [(0.0716394273130564, 0.4820510310374127), (0.07163942731305564, 0.48205103103740754), (1.0, 10.0)]
        {
            let dom = domain(e, z);
            let mut b = dom;
            let mut dims = Vec::new();
            for k in 0..120 {
                let (l, r) = split(&b, &dom);
                let d = (0..6).find(|&i| l[i] != b[i]).expect("the split narrows one dimension");
                assert_eq!((l[d].lo, l[d].hi, r[d].lo, r[d].hi), (b[d].lo, r[d].lo, l[d].hi, b[d].hi));
                dims.push(d);
                b = if k % 3 == 0 { r } else { l };
            }
            let expected: Vec<usize> = (0..120).map(|k| k % 6).collect();
            assert_eq!(dims, expected, "domain ({e:e}, {z:e})");
        }
    }

    #[test]
    fn the_split_covers_its_box() {
        let dom = domain(1.0, 10.0);
        let (l, r) = split(&dom, &dom);
        assert_eq!(l[0].lo, -1.0);
        assert_eq!(l[0].hi, r[0].lo);
        assert_eq!(r[0].hi, 1.0);
    }
}
