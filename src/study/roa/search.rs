//! The best-first branch and bound shared by both levels, and the c*_free search.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use super::certificate::{Certificate, FREE_KIND, MAX_LEVEL};
use super::interval::Interval;
use super::problem::{Prepared, RoaProblem};
use super::{Claim, RoaError, StateBox, domain, split};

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
    /// Leaves by claim: outside, attainable, level.
    pub claims: [usize; 3],
    /// Whether the search stopped on its box budget before the gap closed.
    pub budget_hit: bool,
}

/// Settings of the search.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SearchSettings {
    /// Stop when the certified level is within this fraction of the upper bound.
    pub rel_gap: f64,
    /// The most boxes evaluated.
    pub max_boxes: usize,
}

impl Default for SearchSettings {
    fn default() -> Self {
        Self { rel_gap: 0.01, max_boxes: 4_000_000 }
    }
}

/// A node of the partition tree: split (into `kids`, `kids + 1`) or a leaf.
#[derive(Clone, Copy)]
pub(super) struct Node {
    /// Split into `kids`, `kids + 1`.
    pub(super) split: bool,
    /// The first child.
    pub(super) kids: u32,
}

/// An open box: its lower bound of the Lyapunov function, its node, the box.
pub(super) struct Open<const N: usize>(pub(super) f64, pub(super) u32, pub(super) [Interval; N]);

impl<const N: usize> PartialEq for Open<N> {
    fn eq(&self, o: &Self) -> bool {
        self.cmp(o) == Ordering::Equal
    }
}

impl<const N: usize> Eq for Open<N> {}
impl<const N: usize> PartialOrd for Open<N> {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl<const N: usize> Ord for Open<N> {
    /// Lowest V2 bound first in a max-heap; ties to the lower node index.
    fn cmp(&self, o: &Self) -> Ordering {
        o.0.total_cmp(&self.0).then(o.1.cmp(&self.1))
    }
}

/// Search for c*_free: the largest level below which every state commands
/// an attainable torque, certified.
pub fn certify_free(problem: &RoaProblem, settings: &SearchSettings) -> Result<FreeLevel, RoaError> {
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
    let found = branch_and_bound(&mut prover, &dom, &mut upper, settings);
    // The domain was sized for the first `upper`, and the level is below it, so it holds {V2 < level}.
    let certificate = Certificate {
        kind: FREE_KIND.into(),
        problem: problem.clone(),
        level: found.level,
        e_bound: eb,
        z_bound: zb,
        tree: found.tree,
    };
    Ok(FreeLevel {
        certificate,
        upper,
        upper_state: prover.at,
        boxes: found.boxes,
        claims: [found.claims[0], found.claims[1], found.claims[2]],
        budget_hit: found.budget_hit,
    })
}

/// What one branch and bound proves of a box, and how it looks for counterexamples.
pub(super) trait Prover<const N: usize> {
    /// The claim proved on `b` at `level`, if any.
    fn classify(&mut self, b: &[Interval; N], level: f64) -> Option<Claim>;
    /// Test the state at the centre of `b`; lower `upper` to its Lyapunov
    /// value (V2, or V3 for the lag-aware law) if it is a counterexample.
    fn probe(&mut self, b: &[Interval; N], upper: &mut f64);
    /// A lower bound of the Lyapunov function on `b`.
    fn v_lo(&self, b: &[Interval; N]) -> f64;
    /// The counterexample of lowest value found so far (for [`size_domain`]).
    fn counterexample(&self) -> Option<[f64; N]> {
        None
    }
    /// Set it (for [`size_domain`]).
    fn set_counterexample(&mut self, _x: Option<[f64; N]>) {}
    /// How many open boxes one round splits (1: split one, classify and
    /// probe each child in turn; more: classify every child of the round
    /// at the round's level with [`Prover::classify_batch`], then probe them
    /// in order, so the result does not depend on the thread count).
    fn batch(&self) -> usize {
        1
    }
    /// The claims on `boxes` at `level`, in order (a prover may run them in parallel).
    fn classify_batch(&mut self, boxes: &[[Interval; N]], level: f64) -> Vec<Option<Claim>> {
        boxes.iter().map(|b| self.classify(b, level)).collect()
    }
}

/// What a branch and bound found.
pub(super) struct Found {
    /// The partition tree (hex preorder bits).
    pub(super) tree: String,
    /// The certified level: the lowest V2 bound of the boxes left open, at most `upper`.
    pub(super) level: f64,
    /// Leaves by claim (outside, attainable, level, decreasing).
    pub(super) claims: [usize; 4],
    /// Nodes of the tree.
    pub(super) boxes: usize,
    /// Whether the box budget stopped it.
    pub(super) budget_hit: bool,
}

/// Boxes of each short search that sizes a domain before the final one.
pub const SIZING_BOXES: usize = 50_000;

/// Size a search's domain: starting from `upper`, while a short search (at
/// most [`SIZING_BOXES`] boxes, or the budget if smaller; at most 4 passes)
/// over `dom(level)` finds a counterexample below half of `level`, take its
/// value as the new level. Returns the level to size the final domain for
/// (`upper` itself when no pass halved it, so that the final search starts
/// exactly as it would without the passes), the lowest counterexample the
/// passes found with its value, and the boxes they spent. A larger budget
/// runs the same passes, so its final search continues the smaller one's.
pub(super) fn size_domain<const N: usize>(
    p: &mut impl Prover<N>,
    upper: f64,
    s: &SearchSettings,
    dom: impl Fn(f64) -> [Interval; N],
) -> (f64, Option<(f64, [f64; N])>, usize) {
    let short = SearchSettings { max_boxes: SIZING_BOXES.min(s.max_boxes), ..*s };
    let (mut level, mut boxes, mut best) = (upper, 0, None::<(f64, [f64; N])>);
    for _ in 0..4 {
        let mut u = level;
        boxes += branch_and_bound(p, &dom(level), &mut u, &short).boxes;
        if u < level
            && best.is_none_or(|(b, _)| u < b)
            && let Some(x) = p.counterexample()
        {
            best = Some((u, x));
        }
        if u > 0.5 * level {
            break;
        }
        level = u;
    }
    (level, best, boxes)
}

/// Best-first branch and bound over `dom`: split the open box of lowest V2
/// bound until that bound is within `rel_gap` of `upper` (the lowest V2 of
/// a counterexample found, lowered by the prover's probes) or the box budget
/// is spent. Every box left open becomes a level leaf.
pub(super) fn branch_and_bound<const N: usize>(
    p: &mut impl Prover<N>,
    dom: &[Interval; N],
    upper: &mut f64,
    s: &SearchSettings,
) -> Found {
    let mut nodes = vec![Node { split: false, kids: 0 }];
    let mut heap = BinaryHeap::new();
    let mut claims = [0usize; 4];
    visit(p, 0, *dom, &mut heap, upper, &mut claims);
    let mut budget_hit = false;
    if p.batch() > 1 {
        budget_hit = rounds(p, dom, upper, s, &mut nodes, &mut heap, &mut claims);
    }
    while let Some(Open(lo, i, b)) = heap.pop() {
        if lo >= *upper * (1.0 - s.rel_gap) {
            heap.push(Open(lo, i, b));
            break;
        }
        if nodes.len() + 2 > s.max_boxes {
            heap.push(Open(lo, i, b));
            budget_hit = true;
            break;
        }
        let (l, r) = split(&b, dom);
        let k = nodes.len() as u32;
        nodes[i as usize] = Node { split: true, kids: k };
        nodes.push(Node { split: false, kids: 0 });
        nodes.push(Node { split: false, kids: 0 });
        visit(p, k, l, &mut heap, upper, &mut claims);
        visit(p, k + 1, r, &mut heap, upper, &mut claims);
    }
    let level = heap.iter().map(|o| o.0).fold(*upper, f64::min);
    claims[Claim::Level as usize] += heap.len();
    Found { tree: encode(&nodes), level, claims, boxes: nodes.len(), budget_hit }
}

/// The batched form of the branch and bound's loop (see [`Prover::batch`]);
/// returns whether the box budget stopped it. It leaves the heap empty or
/// stopped: the caller's loop then ends at once.
fn rounds<const N: usize>(
    p: &mut impl Prover<N>,
    dom: &[Interval; N],
    upper: &mut f64,
    s: &SearchSettings,
    nodes: &mut Vec<Node>,
    heap: &mut BinaryHeap<Open<N>>,
    claims: &mut [usize; 4],
) -> bool {
    loop {
        let mut kids = Vec::new();
        let mut ids = Vec::new();
        while kids.len() < 2 * p.batch() {
            let Some(Open(lo, i, b)) = heap.pop() else { break };
            if lo >= *upper * (1.0 - s.rel_gap) || nodes.len() + 2 > s.max_boxes {
                let budget = lo < *upper * (1.0 - s.rel_gap);
                heap.push(Open(lo, i, b));
                if kids.is_empty() {
                    return budget;
                }
                break;
            }
            let (l, r) = split(&b, dom);
            let k = nodes.len() as u32;
            nodes[i as usize] = Node { split: true, kids: k };
            nodes.push(Node { split: false, kids: 0 });
            nodes.push(Node { split: false, kids: 0 });
            kids.extend([l, r]);
            ids.extend([k, k + 1]);
        }
        if kids.is_empty() {
            return false;
        }
        let found = p.classify_batch(&kids, *upper);
        for ((b, i), c) in kids.into_iter().zip(ids).zip(found) {
            match c {
                Some(c) => claims[c as usize] += 1,
                None => {
                    p.probe(&b, upper);
                    heap.push(Open(p.v_lo(&b), i, b));
                }
            }
        }
    }
}

/// Classify a new box: a leaf with its claim, or open (probed, and queued by its V2 bound).
fn visit<const N: usize, P: Prover<N>>(
    p: &mut P,
    i: u32,
    b: [Interval; N],
    heap: &mut BinaryHeap<Open<N>>,
    upper: &mut f64,
    claims: &mut [usize; 4],
) {
    match p.classify(&b, *upper) {
        Some(c) => claims[c as usize] += 1,
        None => {
            p.probe(&b, upper);
            heap.push(Open(p.v_lo(&b), i, b));
        }
    }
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

/// The tree's preorder bits (1 = split), packed most significant bit first, as hex.
pub(super) fn encode(nodes: &[Node]) -> String {
    let mut hex = String::with_capacity(nodes.len() / 4 + 1);
    let (mut v, mut k) = (0u32, 0);
    let mut stack = vec![0u32];
    while let Some(i) = stack.pop() {
        let n = nodes[i as usize];
        if n.split {
            v |= 8 >> k;
            stack.push(n.kids + 1);
            stack.push(n.kids);
        }
        k += 1;
        if k == 4 {
            hex.push(char::from_digit(v, 16).unwrap_or('0'));
            (v, k) = (0, 0);
        }
    }
    if k > 0 {
        hex.push(char::from_digit(v, 16).unwrap_or('0'));
    }
    hex
}
