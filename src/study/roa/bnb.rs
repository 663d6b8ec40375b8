//! The best-first branch and bound every certified level uses: a
//! `Prover` says what a box proves (a [`Claim`]) and probes its centre for
//! a counterexample; the kernel splits the open box of lowest Lyapunov bound
//! until the gap closes or the budget is spent, and writes the partition as
//! the preorder bits a certificate carries, which `walk` reads back and
//! `prove_leaves` re-proves for a checker. The problems are in
//! [`super::v2`] (c*_free and c*_sat of V2, the corrected law) and
//! [`super::v3`] (V3 and V4 of the lag-aware law).

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use super::interval::Interval;
use super::{Claim, split};

/// Leaves of a partition by the claim each proves ([`Claim`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LeafClaims {
    /// No state in the box (`|e| > 1`).
    pub outside: usize,
    /// The command is attainable in the whole box.
    pub attainable: usize,
    /// The function is at or above the level in the whole box.
    pub at_level: usize,
    /// The function decreases in the whole box with the delivered command.
    pub decreasing: usize,
}

impl LeafClaims {
    /// Count one leaf proving `c`.
    pub fn add(&mut self, c: Claim) {
        match c {
            Claim::Outside => self.outside += 1,
            Claim::Attainable => self.attainable += 1,
            Claim::Level => self.at_level += 1,
            Claim::Decreasing => self.decreasing += 1,
        }
    }

    /// All leaves.
    pub fn total(&self) -> usize {
        self.outside + self.attainable + self.at_level + self.decreasing
    }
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

/// A box not yet proved anything, waiting to be split.
pub(super) struct Open<const N: usize> {
    /// A lower bound of the Lyapunov function on it.
    pub(super) v_lo: f64,
    /// Its node in the partition tree.
    pub(super) node: u32,
    /// The box.
    pub(super) b: [Interval; N],
}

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
        o.v_lo.total_cmp(&self.v_lo).then(o.node.cmp(&self.node))
    }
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
    /// Leaves by claim.
    pub(super) claims: LeafClaims,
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

/// The level a search states in its certificate: the level it found,
/// lowered by a relative 1e-9. The found level is the lowest lower bound of
/// the boxes left open, so those leaves sit exactly at it; a checker whose
/// outward rounding differs in the last places (another build, a later
/// release) would refuse them at the found level itself.
pub(super) fn stated_level(found: f64) -> f64 {
    found * (1.0 - 1e-9)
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
    branch_and_bound_from(p, dom, dom, upper, s)
}

/// [`branch_and_bound`] of the box `root`, its boxes split relative to the
/// box `reference` ([`split`]): with `root` the domain and `reference` the
/// domain (or the domain with weighted widths) a whole search; with `root` a
/// box of such a search's partition, the subtree at `root` of that search's
/// tree (a shard's part).
pub(super) fn branch_and_bound_from<const N: usize>(
    p: &mut impl Prover<N>,
    root: &[Interval; N],
    reference: &[Interval; N],
    upper: &mut f64,
    s: &SearchSettings,
) -> Found {
    let mut nodes = vec![Node { split: false, kids: 0 }];
    let mut heap = BinaryHeap::new();
    let mut claims = LeafClaims::default();
    visit(p, 0, *root, &mut heap, upper, &mut claims);
    let mut budget_hit = false;
    if p.batch() > 1 {
        budget_hit = rounds(p, reference, upper, s, &mut nodes, &mut heap, &mut claims);
    }
    while let Some(o) = heap.pop() {
        if o.v_lo >= *upper * (1.0 - s.rel_gap) {
            heap.push(o);
            break;
        }
        if nodes.len() + 2 > s.max_boxes {
            heap.push(o);
            budget_hit = true;
            break;
        }
        let ((l, kl), (r, kr)) = split_node(&mut nodes, o, reference);
        visit(p, kl, l, &mut heap, upper, &mut claims);
        visit(p, kr, r, &mut heap, upper, &mut claims);
    }
    let level = heap.iter().map(|o| o.v_lo).fold(*upper, f64::min);
    claims.at_level += heap.len();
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
    claims: &mut LeafClaims,
) -> bool {
    loop {
        let mut kids = Vec::new();
        let mut ids = Vec::new();
        while kids.len() < 2 * p.batch() {
            let Some(o) = heap.pop() else { break };
            if o.v_lo >= *upper * (1.0 - s.rel_gap) || nodes.len() + 2 > s.max_boxes {
                let budget = o.v_lo < *upper * (1.0 - s.rel_gap);
                heap.push(o);
                if kids.is_empty() {
                    return budget;
                }
                break;
            }
            let ((l, kl), (r, kr)) = split_node(nodes, o, dom);
            kids.extend([l, r]);
            ids.extend([kl, kr]);
        }
        if kids.is_empty() {
            return false;
        }
        let found = p.classify_batch(&kids, *upper);
        for ((b, i), c) in kids.into_iter().zip(ids).zip(found) {
            match c {
                Some(c) => claims.add(c),
                None => {
                    p.probe(&b, upper);
                    heap.push(Open { v_lo: p.v_lo(&b), node: i, b });
                }
            }
        }
    }
}

/// Split the open box `o` (node `o.node`) into two new leaf nodes: returns
/// the halves with their node indices.
fn split_node<const N: usize>(
    nodes: &mut Vec<Node>,
    o: Open<N>,
    dom: &[Interval; N],
) -> (([Interval; N], u32), ([Interval; N], u32)) {
    let (l, r) = split(&o.b, dom);
    let k = nodes.len() as u32;
    nodes[o.node as usize] = Node { split: true, kids: k };
    nodes.push(Node { split: false, kids: 0 });
    nodes.push(Node { split: false, kids: 0 });
    ((l, k), (r, k + 1))
}

/// Classify a new box: a leaf with its claim, or open (probed, and queued by its V2 bound).
fn visit<const N: usize, P: Prover<N>>(
    p: &mut P,
    i: u32,
    b: [Interval; N],
    heap: &mut BinaryHeap<Open<N>>,
    upper: &mut f64,
    claims: &mut LeafClaims,
) {
    match p.classify(&b, *upper) {
        Some(c) => claims.add(c),
        None => {
            p.probe(&b, upper);
            heap.push(Open { v_lo: p.v_lo(&b), node: i, b });
        }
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

/// The most nodes a certificate's tree may have: twice the largest box
/// budget a search may take (5 * 10^7) plus one, so every certificate a
/// search can write is accepted, and a check's work is bounded before it starts.
pub const MAX_TREE_NODES: usize = 100_000_001;

/// The deepest a tree may split a box: 64 halvings per dimension, past the
/// resolution of a double (a box of the search's domain halved 53 times in
/// a dimension has no midpoint left). Bounds the checker's stack.
pub const MAX_SPLITS_PER_DIMENSION: usize = 64;

/// The preorder bits of a tree (hex, 1 = split), read only as far as the
/// partition closes: refused where it ends early or has bits left over
/// (as [`walk`] refuses them), or is larger than [`MAX_TREE_NODES`].
pub(super) fn tree_bits(tree: &str) -> Result<Vec<bool>, String> {
    if tree.len() > MAX_TREE_NODES.div_ceil(4) {
        return Err(format!(
            "the tree has {} hex digits: at most {} are allowed",
            tree.len(),
            MAX_TREE_NODES.div_ceil(4)
        ));
    }
    let mut all = Vec::with_capacity(tree.len() * 4);
    for (i, h) in tree.char_indices() {
        let v = h.to_digit(16).ok_or_else(|| format!("the tree is not hexadecimal: {h:?} at position {}", i + 1))?;
        all.extend((0..4).map(|k| v & (8 >> k) != 0));
    }
    let mut pending = 1usize;
    let mut read = 0usize;
    while pending > 0 {
        let Some(&b) = all.get(read) else { return Err("the tree ends before the partition closes".into()) };
        read += 1;
        pending = pending - 1 + 2 * usize::from(b);
    }
    if all[read..].iter().any(|&b| b) || all.len() - read >= 4 {
        return Err("bits left after the partition closes".into());
    }
    all.truncate(read);
    Ok(all)
}

/// Pack preorder bits as hex digits, most significant bit first (as the search writes them).
pub(super) fn pack_bits(bits: &[bool]) -> String {
    bits.chunks(4)
        .map(|c| {
            let v = c.iter().enumerate().fold(0u32, |v, (k, &b)| v | (u32::from(b) << (3 - k)));
            char::from_digit(v, 16).unwrap_or('0')
        })
        .collect()
}

/// Rebuild every leaf box of a preorder tree (hex bits, 1 = split) from the
/// domain, splitting as the search does, and hand each to `leaf`. Refuses a
/// tree that is not hexadecimal, ends early, has bits left over, has more
/// than [`MAX_TREE_NODES`] nodes or splits deeper than
/// [`MAX_SPLITS_PER_DIMENSION`] times the dimension: the last two before any
/// work, with the limit named.
pub(super) fn walk<const N: usize>(
    tree: &str,
    dom: &[Interval; N],
    leaf: impl FnMut(&[Interval; N]) -> Result<(), String>,
) -> Result<(), String> {
    walk_split(tree, dom, dom, leaf)
}

/// [`walk`] of a partition of `dom` whose boxes split relative to the box
/// `reference` rather than to `dom` (see [`split`]).
pub(super) fn walk_split<const N: usize>(
    tree: &str,
    dom: &[Interval; N],
    reference: &[Interval; N],
    mut leaf: impl FnMut(&[Interval; N]) -> Result<(), String>,
) -> Result<(), String> {
    if tree.len() > MAX_TREE_NODES.div_ceil(4) {
        return Err(format!(
            "the tree has {} hex digits ({} nodes): at most {} digits ({MAX_TREE_NODES} nodes, twice the largest box budget) are allowed",
            tree.len(),
            tree.len().saturating_mul(4),
            MAX_TREE_NODES.div_ceil(4)
        ));
    }
    if let Some((i, c)) = tree.char_indices().find(|(_, c)| !c.is_ascii_hexdigit()) {
        return Err(format!("the tree is not hexadecimal: {c:?} at position {}", i + 1));
    }
    let max_depth = MAX_SPLITS_PER_DIMENSION * N;
    let mut read = 0usize;
    let mut bits = tree.chars().flat_map(|h| {
        let v = h.to_digit(16).map_or(0, |v| v as u8);
        (0..4).map(move |k| v & (8 >> k) != 0)
    });
    let mut stack = vec![(*dom, 0usize)];
    while let Some((b, depth)) = stack.pop() {
        let Some(split_here) = bits.next() else { return Err("the tree ends before the partition closes".into()) };
        read += 1;
        if split_here {
            if depth == max_depth {
                return Err(format!(
                    "the tree splits a box more than {max_depth} times ({MAX_SPLITS_PER_DIMENSION} per dimension, past a double's resolution): not allowed"
                ));
            }
            let (l, r) = split(&b, reference);
            stack.push((r, depth + 1));
            stack.push((l, depth + 1));
        } else {
            leaf(&b)?;
        }
    }
    // Only the last hex digit may pad, and its padding bits must be zero.
    if bits.any(|b| b) || tree.len() * 4 - read >= 4 {
        return Err("bits left after the partition closes".into());
    }
    Ok(())
}

/// Prove every leaf of `tree` over `dom` with `classify`, in parallel a
/// chunk at a time in the tree's order: the leaves by claim (outside,
/// attainable, at level, decreasing), or which leaf failed. A decreasing
/// claim counts only where `decreasing` allows it; `v` names the Lyapunov
/// function in the message.
pub(super) fn prove_leaves<const N: usize>(
    tree: &str,
    dom: &[Interval; N],
    classify: impl Fn(&[Interval; N]) -> Option<Claim> + Sync,
    v: &str,
    level: f64,
    decreasing: bool,
) -> Result<LeafClaims, String> {
    prove_leaves_with(tree, dom, dom, &|_| true, || (), |_, b| classify(b), v, level, decreasing)
}

/// [`prove_leaves`] with a per-thread state made by `init` (a solver the
/// classification needs mutably), over a partition of `dom` that splits
/// relative to `reference` ([`walk_split`]), proving only the leaves `keep`
/// accepts (the others are read, not proved, and not counted).
#[allow(clippy::too_many_arguments)]
pub(super) fn prove_leaves_with<const N: usize, S>(
    tree: &str,
    dom: &[Interval; N],
    reference: &[Interval; N],
    keep: &(dyn Fn(&[Interval; N]) -> bool + Sync),
    init: impl Fn() -> S + Sync,
    classify: impl Fn(&mut S, &[Interval; N]) -> Option<Claim> + Sync,
    v: &str,
    level: f64,
    decreasing: bool,
) -> Result<LeafClaims, String> {
    let mut claims = LeafClaims::default();
    let mut chunk: Vec<[Interval; N]> = Vec::with_capacity(CHECK_CHUNK);
    let mut done = 0usize;
    let mut prove = |chunk: &mut Vec<[Interval; N]>, done: &mut usize| -> Result<(), String> {
        use rayon::prelude::*;
        let found: Vec<Option<Claim>> = chunk.par_iter().map_init(&init, |s, b| classify(s, b)).collect();
        for (k, (b, claim)) in chunk.iter().zip(found).enumerate() {
            match claim {
                Some(c @ (Claim::Outside | Claim::Attainable | Claim::Level)) => claims.add(c),
                Some(Claim::Decreasing) if decreasing => claims.add(Claim::Decreasing),
                _ => {
                    return Err(format!(
                        "leaf {} (box {:?}) is neither outside, attainable{} nor at {v} >= {level}",
                        *done + k + 1,
                        b.map(|x| [x.lo, x.hi]),
                        if decreasing { ", decreasing" } else { "" },
                    ));
                }
            }
        }
        *done += chunk.len();
        chunk.clear();
        Ok(())
    };
    walk_split(tree, dom, reference, |b| {
        if !keep(b) {
            return Ok(());
        }
        chunk.push(*b);
        if chunk.len() == CHECK_CHUNK { prove(&mut chunk, &mut done) } else { Ok(()) }
    })
    .and_then(|()| prove(&mut chunk, &mut done))?;
    Ok(claims)
}

/// Leaves the checker proves in parallel at a time.
const CHECK_CHUNK: usize = 4096;
