//! Every certificate `quadstep roa` writes, as one type: read from its JSON
//! (told apart by its `kind`, every object checked for unknown fields),
//! compared with the problem a scenario states, and re-checked by one
//! [`AnyCertificate::check`] whose report says which problem it proved.
//!
//! Each certificate struct keeps its own `kind` field, so the file format is
//! the one the checkers have always read and each struct also reads alone.

use serde::Serialize;
use serde_json::Value;

use super::RoaError;
pub use super::bnb::LeafClaims;
use super::envelope::{ENVELOPE_KIND, ENVELOPE_SHARD_KIND, EnvelopeCertificate, SHARD_DEPTH, check_envelope_part};
use super::v2::certificate::{Certificate, FREE_KIND, check};
use super::v2::problem::RoaProblem;
use super::v2::saturated::{AllocatorModel, SAT_KIND, SatCertificate, check_sat};
use super::v3::{LAG_KIND, LAG_SAT_KIND, LagCertificate, LagProblem, LagSatCertificate, LagSatProblem};
use super::v3::{check_lag, check_lag_sat};
use crate::params::Scenario;
use crate::study::shard::Shard;
use crate::units::readable as n;

/// The objects of a certificate file, each refused with a field it does not know.
const OBJECTS: [&str; 10] = [
    "",
    "problem",
    "problem.base",
    "problem.lag",
    "problem.lag.base",
    "problem.allocator",
    "problem.allocator.rotors[]",
    "allocator",
    "allocator.rotors[]",
    "envelope",
];

/// Every kind string a certificate file of this build carries.
const KINDS: [&str; 6] = [FREE_KIND, SAT_KIND, LAG_KIND, LAG_SAT_KIND, ENVELOPE_KIND, ENVELOPE_SHARD_KIND];

/// A certificate of any kind.
#[derive(Debug, Clone, PartialEq)]
pub enum AnyCertificate {
    /// c*_free: the corrected law's torque is attainable below the level ([`FREE_KIND`]).
    Free(Certificate),
    /// c*_sat: V2 decreases with the allocator's torque below the level ([`SAT_KIND`]).
    Sat(SatCertificate),
    /// c*_lag: the lag-aware law's rotor targets are inside the limits below the level ([`LAG_KIND`]).
    Lag(LagCertificate),
    /// The lag-aware law's c*_sat: V4 decreases with the delivered rates below the level ([`LAG_SAT_KIND`]).
    LagSat(LagSatCertificate),
    /// An envelope of the corrected law every state of which converges ([`ENVELOPE_KIND`]).
    Envelope(EnvelopeCertificate),
}

/// What a successful check proved, in words.
#[derive(Debug, Clone, PartialEq)]
pub struct CheckReport {
    /// The certificate's kind string.
    pub kind: &'static str,
    /// The law (and allocator model) the claim is about.
    pub subject: String,
    /// The problem proved: gains, inertia, thrust, rotor limits, mixer and a hash of the whole problem.
    pub problem: String,
    /// The claim that holds, beginning with "holds".
    pub claim: String,
    /// The level certified.
    pub level: f64,
    /// The leaves by claim.
    pub leaves: LeafClaims,
    /// The leaves as the claim's counts read (`leaves: 3 attainable, ...`).
    pub leaves_text: String,
}

impl std::fmt::Display for CheckReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}\n{} ({})", self.subject, self.problem, self.claim, self.leaves_text)
    }
}

/// The problem a certificate proves, in words: the law's gains, the
/// inertia, the thrust range, the rotor limits and an identity hash of
/// `whole` (the whole problem, vehicle and mixer included).
pub fn describe(p: &RoaProblem, whole: &impl Serialize) -> String {
    let rpm = |u: f64| u.max(0.0).sqrt() * crate::units::RAD_S_TO_RPM;
    let h = crate::params::fnv1a_hex(serde_json::to_string(whole).unwrap_or_default().as_bytes());
    let mixer = p
        .mixer
        .iter()
        .map(|row| format!("[{}]", row.iter().map(|&x| n(x)).collect::<Vec<_>>().join(", ")))
        .collect::<Vec<_>>()
        .join(", ");
    format!(
        "k5 = {}, k6 = {}, J = diag [{}, {}, {}] kg m^2 (products {}, {}, {}), thrust [{}, {}] N, rotor speeds {:.1}-{:.1} rpm, mixer [f; tau] = M u with M = [{mixer}] (N, N m per rad^2/s^2), problem hash {h}",
        n(p.k5),
        n(p.k6),
        n(p.j[0]),
        n(p.j[1]),
        n(p.j[2]),
        n(p.j[3]),
        n(p.j[4]),
        n(p.j[5]),
        n(p.thrust[0]),
        n(p.thrust[1]),
        rpm(p.u_min),
        rpm(p.u_max)
    )
}

/// The fields (JSON paths) in which `found` differs from `expected`.
fn differences(found: &Value, expected: &Value, at: &str, out: &mut Vec<String>) {
    match (found, expected) {
        (Value::Object(a), Value::Object(b)) => {
            for (k, v) in b {
                let path = if at.is_empty() { k.clone() } else { format!("{at}.{k}") };
                match a.get(k) {
                    Some(x) => differences(x, v, &path, out),
                    None => out.push(path),
                }
            }
        }
        (a, b) if a != b => out.push(format!("{at} ({a} in the certificate, {b} in the scenario)")),
        _ => {}
    }
}

fn differ(found: &impl Serialize, expected: &impl Serialize) -> Vec<String> {
    let (Ok(a), Ok(b)) = (serde_json::to_value(found), serde_json::to_value(expected)) else {
        return vec!["problem (not representable as JSON)".into()];
    };
    let mut out = Vec::new();
    differences(&a, &b, "problem", &mut out);
    out
}

fn parse<T: serde::de::DeserializeOwned>(text: &str, what: &str) -> Result<T, RoaError> {
    serde_json::from_str(text).map_err(|e| RoaError::NotACertificate(format!("not a {what} certificate: {e}")))
}

impl AnyCertificate {
    /// Read a certificate from its JSON text: refused if it is not JSON,
    /// names an unknown field, or is of no kind this build checks.
    pub fn from_json(text: &str) -> Result<Self, RoaError> {
        let v: Value = serde_json::from_str(text)
            .map_err(|e| RoaError::NotACertificate(format!("not a JSON certificate: {e}")))?;
        crate::strict::objects_at(&v, &OBJECTS).map_err(RoaError::NotACertificate)?;
        let kind = v.get("kind").and_then(Value::as_str).map(str::to_string);
        match kind.as_deref() {
            Some(FREE_KIND) => Ok(Self::Free(parse(text, "c*_free")?)),
            Some(SAT_KIND) => Ok(Self::Sat(parse(text, "c*_sat")?)),
            Some(LAG_KIND) => Ok(Self::Lag(parse(text, "c*_lag")?)),
            Some(LAG_SAT_KIND) => Ok(Self::LagSat(parse(text, "lag-aware c*_sat")?)),
            Some(ENVELOPE_KIND) => Ok(Self::Envelope(parse(text, "envelope")?)),
            Some(ENVELOPE_SHARD_KIND) => Err(RoaError::NotACertificate(
                "this is one shard of an envelope certification, not a certificate: join the shards with quadstep roa --merge SHARD... and check the result".into(),
            )),
            Some(other) if let Some(k) = KINDS.iter().find(|k| super::earlier_format(other, k)) => {
                Err(RoaError::NotACertificate(super::wrong_kind(other, k)))
            }
            other => Err(RoaError::NotACertificate(format!(
                "kind {:?} is not a certificate: expected {FREE_KIND:?}, {SAT_KIND:?}, {LAG_KIND:?}, {LAG_SAT_KIND:?} or {ENVELOPE_KIND:?}",
                other.unwrap_or("(none)")
            ))),
        }
    }

    /// Its kind string.
    pub fn kind(&self) -> &'static str {
        match self {
            Self::Free(_) => FREE_KIND,
            Self::Sat(_) => SAT_KIND,
            Self::Lag(_) => LAG_KIND,
            Self::LagSat(_) => LAG_SAT_KIND,
            Self::Envelope(_) => ENVELOPE_KIND,
        }
    }

    /// The fields in which its problem differs from the one `scenario`
    /// states at `thrust` (the hover thrust if `None`) and, for the
    /// lag-aware c*_sat, `beta`: empty when it proves the scenario's problem.
    pub fn differences_from(
        &self,
        scenario: &Scenario,
        thrust: Option<[f64; 2]>,
        beta: f64,
    ) -> Result<Vec<String>, RoaError> {
        Ok(match self {
            Self::Free(c) => differ(&c.problem, &RoaProblem::of(scenario, thrust)?),
            Self::Sat(c) => {
                differ(&(&c.problem, &c.allocator), &(RoaProblem::of(scenario, thrust)?, AllocatorModel::of(scenario)))
            }
            Self::Lag(c) => differ(&c.problem, &LagProblem::of(scenario, thrust)?),
            Self::LagSat(c) => differ(&c.problem, &LagSatProblem::of(scenario, thrust, beta)?),
            Self::Envelope(c) => {
                differ(&(&c.problem, &c.allocator), &(RoaProblem::of(scenario, thrust)?, AllocatorModel::of(scenario)))
            }
        })
    }

    /// Re-verify it box by box without trusting the search that wrote it.
    pub fn check(&self) -> Result<CheckReport, RoaError> {
        self.check_part(Shard::ALL)
    }

    /// [`Self::check`], or with `part` other than [`Shard::ALL`] an envelope
    /// certificate's check with the level set's leaves proved in that
    /// shard's subtrees only ([`check_envelope_part`]): one task of a job
    /// array, and the certificate is checked once every shard of the same
    /// count is. The report's claim then says so and begins with "part".
    /// Other kinds, and more shards than the level set's subtrees, are refused
    /// before any work.
    pub fn check_part(&self, part: Shard) -> Result<CheckReport, RoaError> {
        if part != Shard::ALL {
            if !matches!(self, Self::Envelope(_)) {
                return Err(RoaError::Refused(format!(
                    "a check of shard {}/{} is not allowed for a {} certificate: only an envelope certificate's check shards (check it whole)",
                    part.index + 1,
                    part.count,
                    self.kind()
                )));
            }
            if part.count > 1 << SHARD_DEPTH {
                return Err(RoaError::Refused(format!(
                    "a check of shard {}/{}: the level set has {} subtrees, so at most {} shards",
                    part.index + 1,
                    part.count,
                    1usize << SHARD_DEPTH,
                    1usize << SHARD_DEPTH
                )));
            }
        }
        Ok(match self {
            Self::Free(c) => {
                let r = check(c)?;
                let leaves =
                    LeafClaims { outside: r.outside, attainable: r.attainable, at_level: r.at_level, decreasing: 0 };
                CheckReport {
                    kind: FREE_KIND,
                    subject: "corrected law".into(),
                    problem: describe(&c.problem, &c.problem),
                    claim: format!("holds: every state with V2 < {:.6e} commands an attainable torque", r.level),
                    level: r.level,
                    leaves_text: format!(
                        "{} leaves: {} attainable, {} at level, {} outside",
                        r.leaves, r.attainable, r.at_level, r.outside
                    ),
                    leaves,
                }
            }
            Self::Sat(c) => {
                let r = check_sat(c)?;
                let leaves = r.claims;
                CheckReport {
                    kind: SAT_KIND,
                    subject: format!(
                        "corrected law with the allocator's QP ({} rotors, torque bounds {:?}, weights {:?}, regularization {})",
                        c.allocator.rotors.len(),
                        c.allocator.torque_bounds,
                        c.allocator.weights,
                        n(c.allocator.regularization)
                    ),
                    problem: describe(&c.problem, &(&c.problem, &c.allocator)),
                    claim: format!(
                        "holds: V2_dot < 0 with the allocated torque at every state with V2 < {:.6e} but the equilibrium",
                        r.level
                    ),
                    level: r.level,
                    leaves_text: format!(
                        "leaves: {} attainable, {} decreasing, {} at level",
                        leaves.attainable, leaves.decreasing, leaves.at_level
                    ),
                    leaves,
                }
            }
            Self::Lag(c) => {
                let r = check_lag(c)?;
                let leaves = r.claims;
                let p = &c.problem;
                CheckReport {
                    kind: LAG_KIND,
                    subject: "lag-aware law".into(),
                    problem: describe(&p.base, p),
                    claim: format!(
                        "holds for the lag-aware law at k5 = {}, k6 = {}, k7 = {}, gamma = {}, tau_m = {} s, speeds {}-{} rad/s: every state with V3 < {:.6e} (rotor speeds inside their limits) commands rotor targets inside the limits",
                        p.base.k5, p.base.k6, p.k7, p.gamma, p.tau_m, p.speed_min, p.speed_max, r.level
                    ),
                    level: r.level,
                    leaves_text: format!(
                        "leaves: {} attainable, {} at level, {} outside",
                        leaves.attainable, leaves.at_level, leaves.outside
                    ),
                    leaves,
                }
            }
            Self::LagSat(c) => {
                let r = check_lag_sat(c)?;
                let leaves = r.claims;
                let p = &c.problem.lag;
                CheckReport {
                    kind: LAG_SAT_KIND,
                    subject: "lag-aware law".into(),
                    problem: describe(&p.base, &c.problem),
                    claim: format!(
                        "holds for the lag-aware law at k5 = {}, k6 = {}, k7 = {}, gamma = {}, tau_m = {} s, speeds {}-{} rad/s, beta = {}: at every state with V4 = V3 + beta/2 d^2 < {:.6e} (rotor speeds inside their limits) but the equilibrium, the rotor targets lie inside the limits or V4_dot < 0 with the delivered rates",
                        p.base.k5, p.base.k6, p.k7, p.gamma, p.tau_m, p.speed_min, p.speed_max, c.problem.beta, r.level
                    ),
                    level: r.level,
                    leaves_text: format!(
                        "leaves: {} attainable, {} decreasing, {} at level, {} outside",
                        leaves.attainable, leaves.decreasing, leaves.at_level, leaves.outside
                    ),
                    leaves,
                }
            }
            Self::Envelope(c) => {
                let r = check_envelope_part(c, part)?;
                let leaves = r.claims;
                let whole = format!(
                    "every state with an attitude error of at most {} deg (about any axis) and body rates of at most {} rad/s on each axis converges to the desired attitude; it lies in V2 < {:.6e}, where V2_dot < 0 with the delivered torque but at the equilibrium",
                    n(c.envelope.attitude_deg),
                    n(c.envelope.rate),
                    r.level
                );
                CheckReport {
                    kind: ENVELOPE_KIND,
                    subject: format!(
                        "corrected law with the allocator's QP ({}, weights {:?}, regularization {}; its exact minimiser to {} of each axis' full scale)",
                        c.allocator.name(),
                        c.allocator.weights,
                        n(c.allocator.regularization),
                        n(super::envelope::DELIVERY_TOLERANCE)
                    ),
                    problem: describe(&c.problem, &(&c.problem, &c.allocator)),
                    claim: if part == Shard::ALL {
                        format!("holds: {whole}")
                    } else {
                        format!(
                            "part {}/{} proved (the level set's leaves of its subtrees; the leaves spanning several subtrees, the envelope's partition and every other check in full): the claim, {whole}, holds once all {} parts of this file are checked",
                            part.index + 1,
                            part.count,
                            part.count
                        )
                    },
                    level: r.level,
                    leaves_text: format!(
                        "level set leaves: {} attainable, {} decreasing, {} at level, {} outside; envelope leaves: {} inside, {} outside",
                        leaves.attainable,
                        leaves.decreasing,
                        leaves.at_level,
                        leaves.outside,
                        r.containment_leaves[0],
                        r.containment_leaves[1]
                    ),
                    leaves,
                }
            }
        })
    }
}
