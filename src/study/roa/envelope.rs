//! A certified envelope of the corrected law: every state with an attitude
//! error of at most `theta` (rotation angle, about any axis) and body rates
//! of at most `omega` on each body axis converges to the desired attitude,
//! with the rotors saturated where they must be.
//!
//! **Theorem.** Take the corrected law at the problem's gains, `q_d`
//! constant with `e4 >= 0`, no motor lag, no noise, the exact model and the
//! thrust of the problem, with the torque the allocator's QP delivers: its
//! exact minimiser, to [`DELIVERY_TOLERANCE`] of each torque axis' full
//! scale (the float solver's minimiser is a few ulps from it), and exactly
//! the law's torque where that is attainable. If at every state of
//! `{V2 < c}` but the equilibrium either the law's torque is attainable
//! (then `V2_dot = -k5/2 |e|^2 - k6 |z|^2`) or `V2_dot < 0` with the
//! delivered torque, the set is forward invariant and every trajectory that
//! starts in it converges to the equilibrium (LaSalle: `V2` is continuous
//! and decreases off the equilibrium). If moreover `V2 < c` on the whole
//! envelope `E = {|e| <= sin(theta / 2), |w_i| <= omega}`, every state of
//! `E` converges.
//!
//! **Certificate.** Two partitions: the level set's, over boxes of `(e, z)`
//! whose leaves are outside the unit ball, attainable, decreasing (proved
//! through a verified active set of the allocator's QP,
//! [`super::v2::active_set`], or, through any number of switches inside
//! the box, from the centre's proved torque error and the hull of every
//! active set's derivative, [`ActiveSets::v2_dot_hi_pieces`]) or at
//! `V2 >= c`; and the envelope's, over
//! boxes of `e` (the rates taken whole), whose leaves lie outside
//! `|e| <= sin(theta / 2)` or have `V2 < c` at every state of `E` in them.
//! The level set's partition halves each `z_i` `z_lead` more times than each
//! `e_i` (the certificate states it; [`Z_LEAD`] in those this build writes).
//! [`check_envelope`] rebuilds and proves both.
//!
//! **Shards.** At a fixed level the level set's partition is independent
//! box by box: the domain is split [`SHARD_DEPTH`] times, and shard `i` of
//! `N` proves the subtrees `j` with `j mod N = i`. [`merge_envelope`] checks
//! that the shards state one problem and cover every subtree once, joins
//! their trees into the one an unsharded search writes, and re-checks it.

use serde::{Deserialize, Serialize};

use crate::allocation::{TorqueBounds, Wrench};
use crate::study::roa::bnb::{
    LeafClaims, Prover, SearchSettings, branch_and_bound_from, pack_bits, prove_leaves_with, tree_bits, walk,
};
use crate::study::roa::interval::Interval;
use crate::study::roa::v2::active_set::ActiveSets;
pub use crate::study::roa::v2::active_set::{DELIVERY_TOLERANCE, MAX_SWITCHES, SEARCH_SWITCHES};
use crate::study::roa::v2::saturated::{AllocatorModel, Saturated};
use crate::study::roa::{Claim, MAX_LEVEL, Prepared, RoaError, RoaProblem, StateBox, domain, split};
use crate::study::shard::Shard;
use crate::units::Readable as R;

/// The kind string of an envelope certificate.
pub const ENVELOPE_KIND: &str = "quadstep roa envelope v2";
/// The kind string of one shard of an envelope certificate.
pub const ENVELOPE_SHARD_KIND: &str = "quadstep roa envelope shard v2";
/// Splits of the level set's domain before the shards' subtrees: `2^6 = 64` subtrees.
pub const SHARD_DEPTH: u32 = 6;
/// The envelope's attitude bound: below a half turn (deg).
pub const MAX_ATTITUDE_DEG: f64 = 179.0;
/// The envelope's rate bound (rad/s).
pub const MAX_RATE: f64 = 100.0;
/// How many more times the level set's partition halves each `z_i` than
/// each `e_i` ([`split_reference`]) in the certificates this build writes.
/// The bound of `V2_dot` over a box is far more sensitive to the widths of
/// `z` (the law's torque moves by about `k6` per rad/s of `z`, by about 1 N m
/// per unit of `e`): certifying {4 deg, 0.12 rad/s} over all 64 subtrees took
/// 370k boxes (19.5 s) at 3, 576k at 2, 1.10M at 1, 443k at 4 and 991k at 5.
pub const Z_LEAD: u32 = 3;
use super::check_lead;
pub use super::{MAX_Z_LEAD, split_reference};

/// A box of attitude errors and body rates.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Envelope {
    /// The largest attitude error: rotation angle of the error quaternion, about any axis (deg).
    pub attitude_deg: f64,
    /// The largest body rate on each body axis (rad/s).
    pub rate: f64,
}

impl Envelope {
    /// Refuse an envelope outside `(0, 179] deg` by `(0, 100] rad/s`, naming what is allowed.
    pub fn validate(&self) -> Result<(), RoaError> {
        let ok = |x: f64, hi: f64| x.is_finite() && x > 0.0 && x <= hi;
        if !(ok(self.attitude_deg, MAX_ATTITUDE_DEG) && ok(self.rate, MAX_RATE)) {
            return Err(RoaError::Unsupported(format!(
                "envelope {} deg, {} rad/s is not allowed: the attitude error in (0, {MAX_ATTITUDE_DEG}] deg and the rate in (0, {MAX_RATE}] rad/s",
                self.attitude_deg, self.rate
            )));
        }
        Ok(())
    }

    /// `sin(theta / 2)`, rounded up: the envelope's bound on `|e|`.
    fn e_radius(&self) -> f64 {
        // sin is within an ulp or two of the exact value; 4 ulps up is an upper bound.
        let s = (self.attitude_deg.to_radians() * 0.5).sin();
        (s * (1.0 + 8.0 * f64::EPSILON)).next_up().min(1.0)
    }

    /// The same envelope scaled by `s` in both bounds.
    pub fn scaled(&self, s: f64) -> Self {
        Self { attitude_deg: self.attitude_deg * s, rate: self.rate * s }
    }
}

/// An envelope certificate (module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvelopeCertificate {
    /// [`ENVELOPE_KIND`].
    pub kind: String,
    /// The law, vehicle and thrust.
    pub problem: RoaProblem,
    /// The allocator (its QP).
    pub allocator: AllocatorModel,
    /// The envelope every state of which converges.
    pub envelope: Envelope,
    /// The level `c` of V2 whose set is certified to be invariant and attracting.
    pub level: f64,
    /// The envelope's partition over `e in [-sin(theta/2), sin(theta/2)]^3` (preorder bits, hex).
    pub containment: String,
    /// Half-width of the level set's domain in each `e_i`.
    pub e_bound: f64,
    /// Half-width of the level set's domain in each `z_i` (rad/s).
    pub z_bound: f64,
    /// How many more times the partition halves each `z_i` than each `e_i`
    /// ([`split_reference`]; 0 in certificates that predate it).
    #[serde(default)]
    pub z_lead: u32,
    /// The level set's partition (preorder bits, hex).
    pub tree: String,
}

impl EnvelopeCertificate {
    /// The level set's partition's boxes (the nodes of its tree; 0 where the tree is not hexadecimal).
    pub fn boxes(&self) -> usize {
        tree_bits(&self.tree).map_or(0, |b| b.len())
    }
}

impl EnvelopeShard {
    /// Its subtrees' boxes (0 for a subtree whose tree is not hexadecimal).
    pub fn boxes(&self) -> usize {
        self.subtrees.iter().map(|t| tree_bits(&t.tree).map_or(0, |b| b.len())).sum()
    }
}

/// One shard of an envelope certificate: the subtrees it proved.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvelopeShard {
    /// [`ENVELOPE_SHARD_KIND`].
    pub kind: String,
    /// The law, vehicle and thrust.
    pub problem: RoaProblem,
    /// The allocator.
    pub allocator: AllocatorModel,
    /// The envelope.
    pub envelope: Envelope,
    /// The level.
    pub level: f64,
    /// The domain's half-widths.
    pub e_bound: f64,
    /// The domain's half-widths (rad/s).
    pub z_bound: f64,
    /// The split rule's lead of `z` over `e` ([`split_reference`]).
    #[serde(default)]
    pub z_lead: u32,
    /// Splits before the subtrees ([`SHARD_DEPTH`]).
    pub depth: u32,
    /// Which shard.
    pub shard: Shard,
    /// Its subtrees: index (left to right) and tree.
    pub subtrees: Vec<Subtree>,
}

/// One subtree of a shard.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Subtree {
    /// Its place among the `2^depth` boxes of the split domain, left to right.
    pub index: usize,
    /// Its partition (preorder bits, hex).
    pub tree: String,
}

/// The problem prepared for proving: the saturated problem and the QP's active sets.
#[derive(Clone)]
pub struct EnvelopeProblem {
    sat: Saturated,
    sets: std::sync::Arc<ActiveSets>,
    /// The most constraints the switching lemma lets switch inside a box:
    /// [`MAX_SWITCHES`] to check, [`SEARCH_SWITCHES`] to search.
    switches: usize,
}

impl EnvelopeProblem {
    /// Build from the problem and the allocator (4 rotors).
    pub fn new(problem: &RoaProblem, alloc: &AllocatorModel) -> Result<Self, RoaError> {
        let sat = Saturated::new(problem, alloc)?;
        let sets = ActiveSets::new(sat.qp())
            .ok_or_else(|| RoaError::Unsupported("the envelope needs a 4-rotor allocation QP".into()))?;
        Ok(Self { sat, sets: std::sync::Arc::new(sets), switches: MAX_SWITCHES })
    }

    /// The problem as a search proves it: a box whose active set would
    /// switch in more than [`SEARCH_SWITCHES`] constraints is split rather
    /// than proved. A check still accepts up to [`MAX_SWITCHES`], so every
    /// leaf a search proves, a check proves.
    pub fn searching(mut self) -> Self {
        self.switches = SEARCH_SWITCHES;
        self
    }

    /// The free problem (V2, the law's torque).
    pub fn free(&self) -> &Prepared {
        self.sat.free()
    }

    /// `V2_dot` at the state `(e, w)` with the real allocator's torque (float).
    pub fn v2_dot_at(&mut self, x: &[f64; 6]) -> f64 {
        self.sat.v2_dot_at(x)
    }

    /// The largest change of the delivered yaw torque per change of the roll
    /// or pitch demand over every piece of the allocator's minimiser (from
    /// the hull [`ActiveSets::pieces_hull`]; `None` where it is not bounded).
    pub fn yaw_coupling(&self) -> Option<f64> {
        self.sets.pieces_hull().map(|h| h[2][0].mag().max(h[2][1].mag()))
    }

    /// An upper bound of `V2_dot` over the box with the delivered torque
    /// (`None`: neither the active set at the centre is proved over the
    /// box nor the centre's torque error with the pieces' derivative hull
    /// bounds it, [`ActiveSets::v2_dot_hi_pieces`]).
    pub fn v2_dot_hi(&mut self, b: &StateBox) -> Option<f64> {
        let free = self.sat.free();
        if Prepared::e_sq(b).hi >= 1.0 {
            return None;
        }
        let c = b.map(|x| Interval::point(x.mid()));
        let tb = free.tau_b(&c).map(|t| t.mid());
        let th = free.problem().thrust;
        let d = Wrench::new(0.5 * (th[0] + th[1]), tb[0], tb[1], tb[2]);
        let x = self.sat.minimiser(&d);
        // The pieces' bound first: it proves the active set at the centre
        // only (in plain intervals), far cheaper than proving one over the
        // whole box with the switching lemma. Either route proves the box;
        // the order changes only the time (measured on part 3/16 of the
        // shipped E1 certificate: the pieces prove 32 % of its decreasing
        // leaves, and its check takes 6.0 s instead of 14.2 s).
        let pieces = self.sets.v2_dot_hi_pieces(self.sat.free(), b, &x, &d);
        if pieces.is_some_and(|v| v < 0.0) {
            return pieces;
        }
        match (self.sets.v2_dot_hi(self.sat.free(), b, &x, &d, self.switches), pieces) {
            (Some(a), Some(p)) => Some(a.min(p)),
            (a, p) => a.or(p),
        }
    }

    /// What box `b` proves at `level`.
    pub fn classify(&mut self, b: &StateBox, level: f64) -> Option<Claim> {
        if let Some(c) = self.free().classify(b, f64::INFINITY) {
            return Some(c);
        }
        if self.free().v2(b).lo >= level {
            return Some(Claim::Level);
        }
        if self.sets.v2_dot_hi_scaled(self.sat.free(), b) < 0.0 {
            return Some(Claim::Decreasing);
        }
        self.v2_dot_hi(b).is_some_and(|v| v < 0.0).then_some(Claim::Decreasing)
    }

    /// The largest `V2` over the envelope's states in the `e`-box `eb`
    /// (rates whole), and whether the box lies outside the envelope.
    fn v2_over(&self, eb: &[Interval; 3], env: &Envelope, r: f64) -> (bool, f64) {
        if Prepared::e_sq(eb).lo > r * r {
            return (true, 0.0);
        }
        let k5 = self.free().problem().k5;
        let w = Interval::new(-env.rate, env.rate);
        let b = [eb[0], eb[1], eb[2], w + eb[0].scale(k5), w + eb[1].scale(k5), w + eb[2].scale(k5)];
        (false, self.free().v2(&b).hi)
    }

    /// The envelope's partition at `level`: boxes of `e` split until each
    /// lies outside the envelope or has `V2 < level` at all its states;
    /// `None` where that takes more than [`MAX_CONTAINMENT_NODES`] nodes.
    pub fn contains(&self, env: &Envelope, level: f64) -> Option<String> {
        let r = env.e_radius();
        let dom = [Interval::new(-r, r); 3];
        let mut bits = Vec::new();
        let mut stack = vec![dom];
        while let Some(b) = stack.pop() {
            if bits.len() >= MAX_CONTAINMENT_NODES {
                return None;
            }
            let (outside, hi) = self.v2_over(&b, env, r);
            if outside || hi < level {
                bits.push(false);
            } else {
                bits.push(true);
                let (l, rr) = split(&b, &dom);
                stack.push(rr);
                stack.push(l);
            }
        }
        Some(pack_bits(&bits))
    }

    /// The largest `V2` over the envelope, estimated (not certified) from
    /// its extreme points: `V2` is convex in `(e, w)` and the envelope is
    /// the ball `|e| <= sin(theta/2)` times the box of rates, so the
    /// largest value is at `|e| = sin(theta/2)` and a vertex of the box;
    /// 20,000 directions of `e` (a Fibonacci sphere) by the 8 vertices.
    pub fn v2_max_estimate(&self, env: &Envelope) -> f64 {
        let r = (env.attitude_deg.to_radians() * 0.5).sin();
        let n = 20_000;
        let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
        let mut worst: f64 = 0.0;
        for i in 0..n {
            let y = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
            let rad = (1.0 - y * y).sqrt();
            let th = golden * i as f64;
            let e = [r * rad * th.cos(), r * y, r * rad * th.sin()];
            for v in 0..8 {
                let w = [0, 1, 2].map(|k| if v & (1 << k) != 0 { env.rate } else { -env.rate });
                worst = worst.max(self.free().v2_at(&[e[0], e[1], e[2], w[0], w[1], w[2]]));
            }
        }
        worst
    }

    /// A level that holds the envelope, with the envelope's partition at
    /// it: the estimated largest `V2` over it raised by 0.2 % (more, in
    /// steps, until the partition closes).
    pub fn envelope_level(&self, env: &Envelope) -> (f64, String) {
        let m = self.v2_max_estimate(env);
        let mut margin = 2e-3;
        loop {
            let level = m * (1.0 + margin);
            if let Some(t) = self.contains(env, level) {
                return (level, t);
            }
            margin *= 2.0;
        }
    }

    /// The largest scale `s` (to 0.1 %) of `env` whose envelope `V2 < level` is proved on.
    pub fn largest_scale(&self, env: &Envelope, level: f64) -> f64 {
        let ok = |s: f64| s * env.attitude_deg <= MAX_ATTITUDE_DEG && s * env.rate <= MAX_RATE;
        let fits = |s: f64| ok(s) && self.v2_max_estimate(&env.scaled(s)) * (1.0 + 2e-3) < level;
        let (mut lo, mut hi) = (0.0, 1.0);
        while fits(hi) && hi < 1e3 {
            (lo, hi) = (hi, 2.0 * hi);
        }
        while hi - lo > 1e-3 * hi {
            let m = 0.5 * (lo + hi);
            if fits(m) { lo = m } else { hi = m }
        }
        // Round down to three digits, then down again until the partition closes.
        let mut s = (lo * 1e3).floor() / 1e3;
        while s > 0.0 && self.contains(&env.scaled(s), level).is_none() {
            s = ((s - 1e-3) * 1e3).round() / 1e3;
        }
        s.max(0.0)
    }
}

/// The most nodes of an envelope's partition (a 3-dimensional tree).
pub const MAX_CONTAINMENT_NODES: usize = 2_000_000;

/// The branch and bound's prover: leaves as [`EnvelopeProblem::classify`];
/// a counterexample is an unattainable state where `V2` rises with the real allocator's torque.
struct EnvProver {
    p: EnvelopeProblem,
    at: Option<[f64; 6]>,
}

impl EnvProver {
    fn consider(&mut self, x: [f64; 6], upper: &mut f64) {
        if x[0] * x[0] + x[1] * x[1] + x[2] * x[2] < 1.0
            && !self.p.free().attainable_at(&x)
            && self.p.v2_dot_at(&x) >= 0.0
        {
            let v = self.p.free().v2_at(&x);
            if v < *upper {
                *upper = v;
                self.at = Some(x);
            }
        }
    }
}

impl Prover<6> for EnvProver {
    fn classify(&mut self, b: &StateBox, level: f64) -> Option<Claim> {
        self.p.classify(b, level)
    }

    fn probe(&mut self, b: &StateBox, upper: &mut f64) {
        let x = self.p.free().state_at_centre(b);
        self.consider(x, upper);
    }

    fn v_lo(&self, b: &StateBox) -> f64 {
        self.p.free().v2(b).lo
    }

    fn batch(&self) -> usize {
        256
    }

    fn classify_batch(&mut self, boxes: &[StateBox], level: f64) -> Vec<Option<Claim>> {
        use rayon::prelude::*;
        let p = &self.p;
        boxes.par_iter().map_init(|| p.clone(), |p, b| p.classify(b, level)).collect()
    }
}

/// What a search for the largest certified level found.
#[derive(Debug, Clone, PartialEq)]
pub struct LargestEnvelope {
    /// The certificate of the largest envelope `envelope.scaled(s)` inside its level.
    pub certificate: EnvelopeCertificate,
    /// The scale `s` of the envelope asked for that the level holds.
    pub scale: f64,
    /// The lowest V2 found at a state where it rises with the real allocator's torque (or the cap).
    pub upper: f64,
    /// That state `(e, w)`, if one was found.
    pub counterexample: Option<[f64; 6]>,
    /// Boxes evaluated.
    pub boxes: usize,
    /// Leaves by claim.
    pub claims: LeafClaims,
    /// Whether the box budget stopped the search.
    pub budget_hit: bool,
}

/// The largest level of V2 the active-set enclosure certifies (best first,
/// as c*_sat's search), and the largest envelope of the shape of `shape`
/// inside it.
pub fn largest_envelope(
    problem: &RoaProblem,
    alloc: &AllocatorModel,
    shape: &Envelope,
    cap: f64,
    settings: &SearchSettings,
) -> Result<LargestEnvelope, RoaError> {
    shape.validate()?;
    check_allocator(alloc)?;
    let mut prover = EnvProver { p: EnvelopeProblem::new(problem, alloc)?.searching(), at: None };
    let mut upper = cap.min(MAX_LEVEL);
    seed_rising(&mut prover, &mut upper);
    let (eb, zb) = prover.p.free().bounds(upper);
    let dom = domain(eb, zb);
    let reference = split_reference(eb, zb, Z_LEAD);
    let found = branch_and_bound_from(&mut prover, &dom, &reference, &mut upper, settings);
    // As every search states: 1e-9 below the level found, so that no leaf's claim rests on its last ulp.
    let level = crate::study::roa::bnb::stated_level(found.level);
    let scale = prover.p.largest_scale(shape, level);
    if scale <= 0.0 {
        return Err(RoaError::Unsupported(format!(
            "the certified level V2 < {} holds no envelope of the shape {} deg, {} rad/s",
            R(level),
            shape.attitude_deg,
            shape.rate
        )));
    }
    let envelope = shape.scaled(scale);
    let containment = prover.p.contains(&envelope, level).unwrap_or_default();
    Ok(LargestEnvelope {
        certificate: EnvelopeCertificate {
            kind: ENVELOPE_KIND.into(),
            problem: problem.clone(),
            allocator: alloc.clone(),
            envelope,
            level,
            containment,
            e_bound: eb,
            z_bound: zb,
            z_lead: Z_LEAD,
            tree: found.tree,
        },
        scale,
        upper,
        counterexample: prover.at,
        boxes: found.boxes,
        claims: found.claims,
        budget_hit: found.budget_hit,
    })
}

/// The lowest `V2` of a state where `V2` rises with the real allocator's
/// torque, among rays along each coordinate and random states (in `(e, w)`
/// and in `(e, z)`), below `cap`; with that state (`None`: none below `cap`).
pub fn lowest_rising(p: &EnvelopeProblem, cap: f64) -> (f64, Option<[f64; 6]>) {
    let mut prover = EnvProver { p: p.clone(), at: None };
    let mut upper = cap.min(MAX_LEVEL);
    seed_rising(&mut prover, &mut upper);
    (upper, prover.at)
}

/// Rays along each coordinate and random states, as c*_sat's search seeds its bound.
fn seed_rising(prover: &mut EnvProver, upper: &mut f64) {
    for d in 0..6 {
        for sign in [-1.0, 1.0] {
            for k in 1..=400 {
                let mut x = [0.0; 6];
                x[d] = sign * k as f64 * if d < 3 { 1.0 / 400.0 } else { 0.05 };
                prover.consider(x, upper);
            }
        }
    }
    let mut seed = 0xe17e_u64;
    let mut next = || {
        seed = crate::sim::seed::splitmix64(seed);
        (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    for _ in 0..20_000 {
        let x = [0.5 * next(), 0.5 * next(), 0.5 * next(), 6.0 * next(), 6.0 * next(), 6.0 * next()];
        prover.consider(x, upper);
    }
    // And states drawn in the coordinates `(e, z)` the level sets are nearly boxes in.
    let k5 = prover.p.free().problem().k5;
    for _ in 0..20_000 {
        let e = [0.3 * next(), 0.3 * next(), 0.3 * next()];
        let z = [3.0 * next(), 3.0 * next(), 3.0 * next()];
        prover.consider([e[0], e[1], e[2], z[0] - k5 * e[0], z[1] - k5 * e[1], z[2] - k5 * e[2]], upper);
    }
}

fn check_allocator(alloc: &AllocatorModel) -> Result<(), RoaError> {
    if alloc.torque_bounds != TorqueBounds::ZeroToDemand && alloc.torque_bounds != TorqueBounds::Unbounded {
        return Err(RoaError::Unsupported("unknown torque bounds".into()));
    }
    Ok(())
}

/// The `2^depth` boxes of `dom` split `depth` times as the search splits
/// (relative to `reference`), left to right.
fn subtree_roots(dom: &StateBox, reference: &StateBox, depth: u32) -> Vec<StateBox> {
    let mut level = vec![*dom];
    for _ in 0..depth {
        level = level
            .iter()
            .flat_map(|b| {
                let (l, r) = split(b, reference);
                [l, r]
            })
            .collect();
    }
    level
}

/// Certify `envelope` at the fixed level that holds it, proving shard
/// `shard`'s subtrees (all of them for [`Shard::ALL`]) with at most
/// `max_boxes` boxes each, the rates halved `z_lead` more times than the
/// attitude ([`split_reference`]; [`Z_LEAD`] suits the paper's gains). Refused, naming the subtree, where a subtree does
/// not close within its budget or holds a state where V2 rises.
pub fn certify_envelope_shard(
    problem: &RoaProblem,
    alloc: &AllocatorModel,
    envelope: &Envelope,
    shard: Shard,
    max_boxes: usize,
    z_lead: u32,
) -> Result<(EnvelopeShard, LeafClaims), RoaError> {
    envelope.validate()?;
    check_allocator(alloc)?;
    check_lead(z_lead)?;
    let p = EnvelopeProblem::new(problem, alloc)?;
    let (level, _) = p.envelope_level(envelope);
    if !(level > 0.0 && level <= MAX_LEVEL) {
        return Err(RoaError::Unsupported(format!(
            "the envelope {} deg, {} rad/s reaches V2 = {}: above {MAX_LEVEL}, where the sign choice of q_d no longer holds",
            envelope.attitude_deg,
            envelope.rate,
            R(level)
        )));
    }
    // A relative 1e-9 over what the level set needs, so that a checker whose
    // outward rounding differs in the last places (another build, a later
    // release) still finds the domain large enough.
    let (eb, zb) = p.free().bounds(level);
    let (eb, zb) = (eb * (1.0 + 1e-9), zb * (1.0 + 1e-9));
    let dom = domain(eb, zb);
    let reference = split_reference(eb, zb, z_lead);
    let mut prover = EnvProver { p: p.searching(), at: None };
    let mut subtrees = Vec::new();
    let mut claims = LeafClaims::default();
    let s = SearchSettings { rel_gap: 0.0, max_boxes };
    for (j, root) in subtree_roots(&dom, &reference, SHARD_DEPTH).iter().enumerate() {
        if !shard.owns(j) {
            continue;
        }
        let mut upper = level;
        let found = branch_and_bound_from(&mut prover, root, &reference, &mut upper, &s);
        if found.level < level {
            let why = match (upper < level, prover.at) {
                (true, Some(x)) => format!(
                    "V2 rises with the allocator's torque at V2 = {} < {} (state e = {:?}, w = {:?} rad/s): no level set of V2 holds this envelope",
                    R(upper),
                    R(level),
                    [x[0], x[1], x[2]].map(|v| (v * 1e4).round() / 1e4),
                    [x[3], x[4], x[5]].map(|v| (v * 1e3).round() / 1e3)
                ),
                _ => format!(
                    "its boxes did not close within the budget of {max_boxes} (certified only up to V2 = {})",
                    R(found.level)
                ),
            };
            return Err(RoaError::Unsupported(format!(
                "subtree {} of {}: the envelope {} deg, {} rad/s (V2 < {}) is not certified: {why}",
                j + 1,
                1usize << SHARD_DEPTH,
                envelope.attitude_deg,
                envelope.rate,
                R(level)
            )));
        }
        for (k, n) in [
            (Claim::Outside, found.claims.outside),
            (Claim::Attainable, found.claims.attainable),
            (Claim::Level, found.claims.at_level),
            (Claim::Decreasing, found.claims.decreasing),
        ] {
            for _ in 0..n {
                claims.add(k);
            }
        }
        subtrees.push(Subtree { index: j, tree: found.tree });
    }
    Ok((
        EnvelopeShard {
            kind: ENVELOPE_SHARD_KIND.into(),
            problem: problem.clone(),
            allocator: alloc.clone(),
            envelope: *envelope,
            level,
            e_bound: eb,
            z_bound: zb,
            z_lead,
            depth: SHARD_DEPTH,
            shard,
            subtrees,
        },
        claims,
    ))
}

/// Join the shards of one envelope certification into its certificate:
/// refused unless they state one problem, envelope, level and domain, and
/// together hold every subtree exactly once (each from the shard that owns
/// it). The joined certificate is re-checked by [`check_envelope`] before it is returned.
pub fn merge_envelope(shards: &[EnvelopeShard]) -> Result<(EnvelopeCertificate, EnvelopeChecked), RoaError> {
    let refuse = |m: String| Err(RoaError::Refused(m));
    let Some(first) = shards.first() else { return refuse("no shards given".into()) };
    let n = 1usize << SHARD_DEPTH;
    let mut trees: Vec<Option<&str>> = vec![None; n];
    for (k, s) in shards.iter().enumerate() {
        if s.kind != ENVELOPE_SHARD_KIND {
            return refuse(format!(
                "shard file {}: {}",
                k + 1,
                crate::study::roa::wrong_kind(&s.kind, ENVELOPE_SHARD_KIND)
            ));
        }
        let same = s.problem == first.problem
            && s.allocator == first.allocator
            && s.envelope == first.envelope
            && s.level.to_bits() == first.level.to_bits()
            && s.e_bound.to_bits() == first.e_bound.to_bits()
            && s.z_bound.to_bits() == first.z_bound.to_bits()
            && s.z_lead == first.z_lead
            && s.shard.count == first.shard.count;
        if !same {
            return refuse(format!(
                "shard file {} ({}/{}) is of another certification than shard file 1 (problem, allocator, envelope, level, domain, split rule or shard count differ)",
                k + 1,
                s.shard.index + 1,
                s.shard.count
            ));
        }
        if s.depth != SHARD_DEPTH || s.shard.count == 0 || s.shard.index >= s.shard.count {
            return refuse(format!(
                "shard file {}: depth {} and shard {}/{}: this build splits {SHARD_DEPTH} times, 1 <= i <= N",
                k + 1,
                s.depth,
                s.shard.index + 1,
                s.shard.count
            ));
        }
        for t in &s.subtrees {
            if t.index >= n || !s.shard.owns(t.index) {
                return refuse(format!(
                    "shard file {} ({}/{}) holds subtree {}, which it does not own",
                    k + 1,
                    s.shard.index + 1,
                    s.shard.count,
                    t.index + 1
                ));
            }
            if trees[t.index].replace(&t.tree).is_some() {
                return refuse(format!("subtree {} is given twice (shard file {})", t.index + 1, k + 1));
            }
        }
    }
    // The stated values first: a forged lead or level is refused before the
    // envelope's partition is built for it.
    check_header(&first.envelope, &first.allocator, first.level, first.z_lead)?;
    if let Some(j) = trees.iter().position(Option::is_none) {
        return refuse(format!(
            "subtree {} of {n} is missing: give every shard of the {} (shard {} of them)",
            j + 1,
            first.shard.count,
            j % first.shard.count + 1
        ));
    }
    // The joined preorder: the first SHARD_DEPTH levels split, then each subtree in order.
    let mut bits = Vec::new();
    let mut next = 0usize;
    fn join(depth: u32, bits: &mut Vec<bool>, next: &mut usize, trees: &[Vec<bool>]) {
        if depth == 0 {
            bits.extend_from_slice(&trees[*next]);
            *next += 1;
        } else {
            bits.push(true);
            join(depth - 1, bits, next, trees);
            join(depth - 1, bits, next, trees);
        }
    }
    let parsed: Vec<Vec<bool>> = trees
        .iter()
        .enumerate()
        .map(|(j, t)| {
            tree_bits(t.unwrap_or_default()).map_err(|e| RoaError::Refused(format!("subtree {}: {e}", j + 1)))
        })
        .collect::<Result<_, _>>()?;
    join(SHARD_DEPTH, &mut bits, &mut next, &parsed);
    let p = EnvelopeProblem::new(&first.problem, &first.allocator)?;
    let containment = p
        .contains(&first.envelope, first.level)
        .ok_or_else(|| RoaError::Refused(format!("V2 < {} is not proved on the shards' envelope", R(first.level))))?;
    let cert = EnvelopeCertificate {
        kind: ENVELOPE_KIND.into(),
        problem: first.problem.clone(),
        allocator: first.allocator.clone(),
        envelope: first.envelope,
        level: first.level,
        containment,
        e_bound: first.e_bound,
        z_bound: first.z_bound,
        z_lead: first.z_lead,
        tree: pack_bits(&bits),
    };
    let checked = check_envelope(&cert)?;
    Ok((cert, checked))
}

/// Certify `envelope` on one machine: all subtrees, joined.
pub fn certify_envelope(
    problem: &RoaProblem,
    alloc: &AllocatorModel,
    envelope: &Envelope,
    max_boxes: usize,
    z_lead: u32,
) -> Result<(EnvelopeCertificate, EnvelopeChecked), RoaError> {
    let (shard, _) = certify_envelope_shard(problem, alloc, envelope, Shard::ALL, max_boxes, z_lead)?;
    merge_envelope(&[shard])
}

/// What a successful check of an envelope certificate verified.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnvelopeChecked {
    /// The level certified.
    pub level: f64,
    /// The level set's leaves by claim.
    pub claims: LeafClaims,
    /// The envelope's leaves: inside it (V2 < level proved) and outside.
    pub containment_leaves: [usize; 2],
}

/// The checks of an envelope certificate's (or its shards') stated values
/// that cost nothing: the envelope, the allocator, the level's range and the
/// split rule's lead. Done before any partition is read or built.
fn check_header(envelope: &Envelope, allocator: &AllocatorModel, level: f64, z_lead: u32) -> Result<(), RoaError> {
    let refuse = |m: String| Err(RoaError::Refused(m));
    envelope.validate().map_err(|e| RoaError::Refused(e.to_string()))?;
    check_allocator(allocator)?;
    if !(level.is_finite() && level > 0.0 && level <= MAX_LEVEL) {
        return refuse(format!(
            "level {} is not allowed: in (0, {MAX_LEVEL}] (V2 < 1 keeps e4 > 0, where the sign choice of q_d holds)",
            R(level)
        ));
    }
    if z_lead > MAX_Z_LEAD {
        return refuse(format!("z_lead {z_lead} is not allowed: 0 to {MAX_Z_LEAD} (this build writes {Z_LEAD})"));
    }
    Ok(())
}

/// Re-verify an envelope certificate: both partitions rebuilt and every leaf proved again.
pub fn check_envelope(c: &EnvelopeCertificate) -> Result<EnvelopeChecked, RoaError> {
    check_envelope_part(c, Shard::ALL)
}

/// [`check_envelope`] with the level set's leaves proved only in shard
/// `part`'s subtrees (leaves that span several subtrees always): every
/// other check in full, the whole tree read. Part of the proof, for a quick
/// test of a large certificate; `Shard::ALL` is the whole check, and only
/// that is a check of the certificate.
pub fn check_envelope_part(c: &EnvelopeCertificate, part: Shard) -> Result<EnvelopeChecked, RoaError> {
    let refuse = |m: String| Err(RoaError::Refused(m));
    if c.kind != ENVELOPE_KIND {
        return refuse(crate::study::roa::wrong_kind(&c.kind, ENVELOPE_KIND));
    }
    check_header(&c.envelope, &c.allocator, c.level, c.z_lead)?;
    let p = EnvelopeProblem::new(&c.problem, &c.allocator)?;
    let (eb, zb) = p.free().bounds(c.level);
    if !(c.e_bound >= eb && c.z_bound >= zb && c.e_bound.is_finite() && c.z_bound.is_finite()) {
        return refuse(format!(
            "domain |e_i| <= {}, |z_i| <= {} is smaller than the level set needs ({}, {})",
            R(c.e_bound),
            R(c.z_bound),
            R(eb),
            R(zb)
        ));
    }
    // The envelope's partition: every leaf outside it or at V2 < level.
    let r = c.envelope.e_radius();
    let edom = [Interval::new(-r, r); 3];
    let mut inside = [0usize; 2];
    walk(&c.containment, &edom, |b| {
        let (outside, hi) = p.v2_over(b, &c.envelope, r);
        if outside {
            inside[1] += 1;
            Ok(())
        } else if hi < c.level {
            inside[0] += 1;
            Ok(())
        } else {
            Err(format!(
                "envelope leaf {} (e in {:?}) reaches V2 = {} >= the level {}",
                inside[0] + inside[1] + 1,
                b.map(|x| [x.lo, x.hi]),
                R(hi),
                R(c.level)
            ))
        }
    })
    .map_err(|e| RoaError::Refused(format!("the envelope's partition: {e}")))?;
    let dom = domain(c.e_bound, c.z_bound);
    let reference = split_reference(c.e_bound, c.z_bound, c.z_lead);
    let roots = subtree_roots(&dom, &reference, SHARD_DEPTH);
    let keep = |b: &StateBox| {
        part.count == 1 || {
            let inside = |r: &StateBox| (0..6).all(|k| r[k].lo <= b[k].lo && b[k].hi <= r[k].hi);
            roots.iter().position(inside).is_none_or(|j| part.owns(j))
        }
    };
    let claims = prove_leaves_with(
        &c.tree,
        &dom,
        &reference,
        &keep,
        || p.clone(),
        |p, b| p.classify(b, c.level),
        "V2",
        c.level,
        true,
    )
    .map_err(RoaError::Refused)?;
    Ok(EnvelopeChecked { level: c.level, claims, containment_leaves: inside })
}
