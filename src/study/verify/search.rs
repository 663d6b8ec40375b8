//! Falsification: search the space for the point of lowest robustness.
//!
//! Three methods at the same simulation budget, every one seeded:
//! - `random`: points uniform over the box, point `i` from its own stream
//!   (seed, `i`), so a search is the same on any number of threads, a point
//!   is reproducible alone, and the points are independent samples (the
//!   statistical bound of [`super::bound`] needs that);
//! - `sobol`: Owen-scrambled Sobol points (sobol_burley, f32 coordinates),
//!   a different scrambling per seed, so repeated trials differ;
//! - `cmaes`: CMA-ES (the cmaes crate) on the unit cube with IPOP restarts
//!   (each restart from a fresh uniform mean with twice the population), on
//!   the normalised objective of [`super::objective`]. A candidate outside
//!   the cube is flown at its projection onto the cube and pays the squared
//!   distance as a penalty, so the search is pulled back inside; only flown
//!   points count.
//!
//! A search keeps, exactly and mergeably: the best point (lowest objective),
//! the worst point per requirement, how many points violate the set, when
//! the first did, the best-so-far objective at every improvement, and a
//! histogram of each requirement's robustness. Random and Sobol points are
//! flown in parallel chunks and folded in index order, so the result does
//! not depend on the thread count; CMA-ES is sequential within a search
//! ([`trials`] runs searches in parallel).

use std::cell::RefCell;

use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::{Judged, Problem, objective};
use crate::study::StudyError;
use crate::study::shard::Shard;

/// A search method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Uniform random points.
    Random,
    /// Owen-scrambled Sobol points.
    Sobol,
    /// CMA-ES with IPOP restarts.
    Cmaes,
}

impl Method {
    /// Every method.
    pub const ALL: [Method; 3] = [Method::Random, Method::Sobol, Method::Cmaes];

    /// Its name on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            Method::Random => "random",
            Method::Sobol => "sobol",
            Method::Cmaes => "cmaes",
        }
    }
}

/// When a search stops before its budget.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stop {
    /// At the first counterexample (the falsification competition's rule).
    AtFirst,
    /// Never: fly the whole budget, for the lowest robustness and the statistics.
    Never,
}

/// Bins of the robustness histograms: a symmetric logarithmic scale, 10 bins
/// per decade from 1e-3 to 1e4 on each side of zero, one bin for |r| < 1e-3
/// on each side, one tail beyond 1e4 on each side (-inf falls in the lower
/// tail). Fixed, so histograms of shards add exactly.
pub const HISTOGRAM_BINS: usize = 2 * (HISTOGRAM_DECADES * HISTOGRAM_PER_DECADE + 2);
const HISTOGRAM_DECADES: usize = 7;
const HISTOGRAM_PER_DECADE: usize = 10;
const HISTOGRAM_SMALLEST: f64 = 1e-3;

/// The histogram bin of robustness `r` (NaN counts as -inf).
pub fn histogram_bin(r: f64) -> usize {
    let half = HISTOGRAM_BINS / 2;
    let a = r.abs();
    let k = if a.is_nan() || a.is_infinite() {
        half - 1
    } else if a < HISTOGRAM_SMALLEST {
        0
    } else {
        let k = ((a / HISTOGRAM_SMALLEST).log10() * HISTOGRAM_PER_DECADE as f64).floor() as usize + 1;
        k.min(half - 1)
    };
    if r > 0.0 || (r == 0.0 && r.is_sign_positive()) { half + k } else { half - 1 - k }
}

/// The lower and upper edges of histogram bin `b` (infinite for the tails).
pub fn histogram_edges(b: usize) -> (f64, f64) {
    let half = HISTOGRAM_BINS / 2;
    let edge = |k: usize| -> f64 {
        // Upper edge of magnitude bin k.
        if k + 1 >= half {
            f64::INFINITY
        } else {
            HISTOGRAM_SMALLEST * 10f64.powf(k as f64 / HISTOGRAM_PER_DECADE as f64)
        }
    };
    let lower = |k: usize| if k == 0 { 0.0 } else { edge(k - 1) };
    if b >= half {
        let k = b - half;
        (lower(k), edge(k))
    } else {
        let k = half - 1 - b;
        (-edge(k), -lower(k))
    }
}

/// What a search found.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Search {
    /// Method.
    pub method: Method,
    /// Seed of the search.
    pub seed: u64,
    /// Simulation budget.
    pub budget: usize,
    /// The slice of the budget this search flew (random only; the whole budget otherwise).
    pub shard: Shard,
    /// Points flown.
    pub simulations: usize,
    /// Simulations up to and including the first counterexample (in search order), if any.
    pub first_falsified: Option<usize>,
    /// Points that violate the set.
    pub violations: usize,
    /// The point of lowest objective.
    pub best: Option<Judged>,
    /// Its objective.
    pub best_objective: f64,
    /// `(simulations, best objective so far)` at every improvement.
    pub improvements: Vec<(usize, f64)>,
    /// Per requirement: the point of lowest robustness.
    pub worst: Vec<Judged>,
    /// Per requirement: counts of its robustness in the bins of [`histogram_bin`].
    pub histograms: Vec<Vec<u64>>,
    /// Control steps flown.
    pub steps: u64,
    /// Wall time (s); not part of the result's identity.
    pub wall_seconds: f64,
    /// Every flown sample, in search order: the histogram bin of each
    /// requirement's robustness and a verdict byte (1: violates the set),
    /// `requirements + 1` bytes per sample, as hex. The counts above are
    /// re-derived from it when a shard is merged, and a merge flies samples
    /// picked at random again to compare with it ([`Search::check_shard`]).
    #[serde(with = "hex_bytes")]
    pub samples: Vec<u8>,
}

/// Serde for byte records: a lowercase hex string.
mod hex_bytes {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(v: &[u8], s: S) -> Result<S::Ok, S::Error> {
        let mut t = String::with_capacity(2 * v.len());
        for b in v {
            t.push_str(&format!("{b:02x}"));
        }
        s.serialize_str(&t)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<u8>, D::Error> {
        let t = String::deserialize(d)?;
        if t.len() % 2 != 0 || !t.bytes().all(|c| c.is_ascii_digit() || (b'a'..=b'f').contains(&c)) {
            return Err(serde::de::Error::custom("samples: expected lowercase hex digits, two per byte"));
        }
        Ok(t.as_bytes().chunks(2).map(|p| (hex(p[0]) << 4) | hex(p[1])).collect())
    }

    fn hex(c: u8) -> u8 {
        if c.is_ascii_digit() { c - b'0' } else { c - b'a' + 10 }
    }
}

impl Search {
    fn new(method: Method, seed: u64, budget: usize, shard: Shard, requirements: usize) -> Self {
        Self {
            method,
            seed,
            budget,
            shard,
            simulations: 0,
            first_falsified: None,
            violations: 0,
            best: None,
            best_objective: f64::INFINITY,
            improvements: Vec::new(),
            worst: Vec::new(),
            histograms: vec![vec![0; HISTOGRAM_BINS]; requirements],
            steps: 0,
            wall_seconds: 0.0,
            samples: Vec::new(),
        }
    }

    /// Fold one flown point in (in search order).
    fn add(&mut self, j: Judged, o: f64) {
        self.simulations += 1;
        let at = j.index + 1;
        self.steps += j.steps;
        if j.violates() {
            self.violations += 1;
            self.first_falsified = Some(self.first_falsified.map_or(at, |f| f.min(at)));
        }
        for (h, &r) in self.histograms.iter_mut().zip(&j.robustness) {
            h[histogram_bin(r)] += 1;
        }
        self.samples.extend(sample_record(&j));
        if self.worst.is_empty() {
            self.worst = vec![j.clone(); j.robustness.len()];
        } else {
            for (r, w) in self.worst.iter_mut().enumerate() {
                if j.robustness[r] < w.robustness[r] {
                    *w = j.clone();
                }
            }
        }
        if o < self.best_objective {
            self.best_objective = o;
            self.improvements.push((at, o));
            self.best = Some(j);
        }
    }

    /// Whether it found a counterexample.
    pub fn falsified(&self) -> bool {
        self.first_falsified.is_some()
    }

    /// The best objective after `n` simulations (infinity before the first).
    pub fn best_after(&self, n: usize) -> f64 {
        self.improvements.iter().take_while(|(at, _)| *at <= n).last().map_or(f64::INFINITY, |(_, o)| *o)
    }

    /// Merge the shards of one random search into the search the whole
    /// budget would have given (wall time summed). Exact: every statistic
    /// is a count, a minimum with ties broken by the lower index, or a
    /// running minimum over the union of improvements.
    pub fn merge(shards: &[Search]) -> Result<Search, crate::study::MergeError> {
        use crate::study::MergeError;
        let first = shards.first().ok_or(MergeError::Empty)?;
        let count = first.shard.count;
        if first.budget > MAX_BUDGET {
            return Err(MergeError::Invalid {
                field: "search.budget".into(),
                found: first.budget.to_string(),
                expected: format!("1 to {MAX_BUDGET} simulations"),
            });
        }
        if count == 0 || count > first.budget {
            return Err(MergeError::Invalid {
                field: "shard.count".into(),
                found: count.to_string(),
                expected: format!("1 to budget = {}", first.budget),
            });
        }
        let mut seen = vec![false; count];
        for s in shards {
            if (s.method, s.seed, s.budget, s.shard.count, s.histograms.len())
                != (first.method, first.seed, first.budget, count, first.histograms.len())
            {
                return Err(MergeError::Mismatch("method, seed, budget, shard count or requirements"));
            }
            if s.shard.index >= count {
                return Err(MergeError::Invalid {
                    field: "shard.index".into(),
                    found: s.shard.index.to_string(),
                    expected: format!("below shard.count = {count}"),
                });
            }
            if std::mem::replace(&mut seen[s.shard.index], true) {
                return Err(MergeError::Duplicate(s.shard.index + 1));
            }
        }
        let missing: Vec<usize> = (0..count).filter(|&i| !seen[i]).collect();
        if !missing.is_empty() {
            let mut listed: Vec<String> = missing.iter().take(20).map(|i| (i + 1).to_string()).collect();
            if missing.len() > 20 {
                listed.push(format!("and {} more", missing.len() - 20));
            }
            return Err(MergeError::Missing { missing: listed.join(", "), count });
        }
        let mut m = Search::new(first.method, first.seed, first.budget, Shard::ALL, first.histograms.len());
        let better = |a: &Judged, ra: f64, b: &Judged, rb: f64| ra < rb || (ra == rb && a.index < b.index);
        let mut improvements: Vec<(usize, f64)> = Vec::new();
        let overflow = |field: &str| MergeError::Invalid {
            field: field.into(),
            found: "a sum beyond 2^64".into(),
            expected: "counts a search of at most 10^7 samples can reach".into(),
        };
        for s in shards {
            m.simulations = m.simulations.checked_add(s.simulations).ok_or_else(|| overflow("search.simulations"))?;
            m.violations = m.violations.checked_add(s.violations).ok_or_else(|| overflow("search.violations"))?;
            m.steps = m.steps.checked_add(s.steps).ok_or_else(|| overflow("search.steps"))?;
            m.wall_seconds += s.wall_seconds;
            m.first_falsified = match (m.first_falsified, s.first_falsified) {
                (Some(a), Some(b)) => Some(a.min(b)),
                (a, b) => a.or(b),
            };
            for (h, sh) in m.histograms.iter_mut().zip(&s.histograms) {
                for (c, sc) in h.iter_mut().zip(sh) {
                    *c += sc;
                }
            }
            if m.worst.is_empty() {
                m.worst = s.worst.clone();
            } else {
                for (r, (w, sw)) in m.worst.iter_mut().zip(&s.worst).enumerate() {
                    let (Some(&rs), Some(&rw)) = (sw.robustness.get(r), w.robustness.get(r)) else {
                        return Err(MergeError::Invalid {
                            field: format!("search.worst[{r}].robustness"),
                            found: "too few values".into(),
                            expected: "one per requirement".into(),
                        });
                    };
                    if better(sw, rs, w, rw) {
                        *w = sw.clone();
                    }
                }
            }
            if let Some(b) = &s.best {
                let replace = match &m.best {
                    None => true,
                    Some(mb) => better(b, s.best_objective, mb, m.best_objective),
                };
                if replace {
                    m.best = Some(b.clone());
                    m.best_objective = s.best_objective;
                }
            }
            improvements.extend(&s.improvements);
        }
        // The samples in index order: sample i is shard (i mod count)'s sample i div count.
        let width = first.histograms.len() + 1;
        let mut by_index: Vec<&Search> = shards.iter().collect();
        by_index.sort_by_key(|s| s.shard.index);
        let mut samples = Vec::with_capacity(shards.iter().map(|s| s.samples.len()).sum());
        for i in 0..first.budget {
            let s = by_index[i % count];
            let at = (i / count) * width;
            match s.samples.get(at..at + width) {
                Some(rec) => samples.extend_from_slice(rec),
                None if at >= s.samples.len() => {}
                None => {
                    return Err(MergeError::Invalid {
                        field: "search.samples".into(),
                        found: format!("{} bytes", s.samples.len()),
                        expected: format!("{width} per sample"),
                    });
                }
            }
        }
        m.samples = samples;
        improvements.sort_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)));
        let mut low = f64::INFINITY;
        for (at, o) in improvements {
            if o < low {
                low = o;
                m.improvements.push((at, o));
            }
        }
        Ok(m)
    }
}

impl Search {
    /// Check a shard read from a file against everything its own search
    /// implies, before [`Search::merge`] believes any of it: the shard owns
    /// exactly its share of the budget, each index once, so `simulations` is
    /// that share; its per-sample records ([`Search::samples`]) give the
    /// histograms, the violations and the first counterexample, which must be
    /// the file's; every recorded point (best, worst per requirement,
    /// improvements) is one of its indices, equals the point that index and
    /// the seed generate and agrees with its sample's record; two records of
    /// one sample are identical; the worst points sit in the lowest occupied
    /// bins, the best objective is the recorded best point's objective (with
    /// `scales`) and no worst point beats it; steps and wall time are bounded.
    /// What a file cannot prove (the robustness of a recorded point, the
    /// record of a sample) is flown again by [`super::check_record`] and
    /// [`super::audit_sample`].
    pub fn check_shard(&self, problem: &Problem, scales: &[f64]) -> Result<(), crate::study::MergeError> {
        use crate::study::MergeError;
        let bad = |field: &str, found: String, expected: String| {
            Err(MergeError::Invalid { field: field.into(), found, expected })
        };
        let n_req = problem.specs.requirements.len();
        let dims = problem.specs.space.len();
        if self.method != Method::Random {
            return bad("search.method", self.method.name().into(), "random (only random searches shard)".into());
        }
        if !(1..=MAX_BUDGET).contains(&self.budget) {
            return bad("search.budget", self.budget.to_string(), format!("1 to {MAX_BUDGET} simulations"));
        }
        let Shard { index, count } = self.shard;
        if count == 0 || count > self.budget || index >= count {
            return bad(
                "search.shard",
                format!("{}/{count}", index + 1),
                format!("i/N with 1 <= i <= N <= budget = {}", self.budget),
            );
        }
        let share = self.shard.jobs(self.budget);
        if self.simulations != share {
            return bad(
                "search.simulations",
                self.simulations.to_string(),
                format!(
                    "{share}: shard {}/{count} of a {}-sample search flies exactly its share",
                    index + 1,
                    self.budget
                ),
            );
        }
        if self.violations > self.simulations {
            return bad("search.violations", self.violations.to_string(), format!("at most simulations = {share}"));
        }
        if !(self.wall_seconds.is_finite() && (0.0..=MAX_WALL_SECONDS).contains(&self.wall_seconds)) {
            return bad(
                "search.wall_seconds",
                crate::units::readable(self.wall_seconds),
                format!("a time from 0 to {MAX_WALL_SECONDS:e} s"),
            );
        }
        // The steps of the recorded runs are flown again; the total is bounded by them and by the run limit.
        let most_steps = (share as u64).saturating_mul(crate::params::MAX_RUN_STEPS);
        let least_steps = self.best.iter().chain(&self.worst).map(|j| j.steps).max().unwrap_or(0);
        if self.steps < least_steps || self.steps > most_steps {
            return bad(
                "search.steps",
                self.steps.to_string(),
                format!(
                    "{least_steps} (the longest recorded run) to {most_steps} ({} control steps per run at most)",
                    crate::params::MAX_RUN_STEPS
                ),
            );
        }
        // Every recorded point: an index this shard owns, the point it generates, one robustness per requirement.
        let owned = |i: usize| i < self.budget && self.shard.owns(i);
        let check = |field: &str, j: &Judged| -> Result<(), MergeError> {
            if !owned(j.index) {
                return bad(
                    &format!("{field}.index"),
                    j.index.to_string(),
                    format!("an index below {} that shard {}/{count} owns", self.budget, index + 1),
                );
            }
            let expected = problem.specs.space.point(&random_point(self.seed, j.index, dims));
            let same = expected.values.len() == j.point.values.len()
                && expected
                    .values
                    .iter()
                    .zip(&j.point.values)
                    .all(|(a, b)| a.0 == b.0 && a.1.to_bits() == b.1.to_bits());
            if !same {
                return bad(
                    &format!("{field}.point"),
                    j.point.to_string(),
                    format!("{expected}, the point of index {} and seed {}", j.index, self.seed),
                );
            }
            if j.robustness.len() != n_req {
                return bad(
                    &format!("{field}.robustness"),
                    format!("{} values", j.robustness.len()),
                    format!("{n_req}, one per requirement"),
                );
            }
            Ok(())
        };
        if self.histograms.len() != n_req {
            return bad(
                "search.histograms",
                format!("{} histograms", self.histograms.len()),
                format!("{n_req}, one per requirement"),
            );
        }
        let half = HISTOGRAM_BINS / 2;
        // The per-sample records: the histograms, violations and first counterexample are re-derived from them.
        let width = n_req + 1;
        if self.samples.len() != share * width {
            return bad(
                "search.samples",
                format!("{} bytes", self.samples.len()),
                format!("{} bytes: {width} per sample ({n_req} bins and a verdict) for {share} samples", share * width),
            );
        }
        let index_of = |p: usize| index + p * count;
        let mut hist = vec![vec![0u64; HISTOGRAM_BINS]; n_req];
        let (mut viol, mut first) = (0usize, None);
        for (p, rec) in self.samples.chunks(width).enumerate() {
            let (bins, verdict) = rec.split_at(n_req);
            let violates = verdict[0] == 1;
            let consistent = verdict[0] <= 1
                && bins.iter().all(|&b| usize::from(b) < HISTOGRAM_BINS)
                // Below `half` a robustness is < 0 (a violation); at `half` it may be 0.
                && (violates || bins.iter().all(|&b| usize::from(b) >= half))
                && (!violates || bins.iter().any(|&b| usize::from(b) <= half));
            if !consistent {
                return bad(
                    &format!("search.samples (sample {})", index_of(p)),
                    format!("{rec:?}"),
                    format!("{n_req} histogram bins below {HISTOGRAM_BINS} and a verdict 0 or 1 that the bins allow"),
                );
            }
            for (h, &b) in hist.iter_mut().zip(bins) {
                h[usize::from(b)] += 1;
            }
            if violates {
                viol += 1;
                first = first.or(Some(index_of(p) + 1));
            }
        }
        if let Some(r) = (0..n_req).find(|&r| hist[r] != self.histograms[r]) {
            let h = &self.histograms[r];
            return bad(
                &format!("search.histograms[{r}]"),
                format!("{} bins counting {}", h.len(), h.iter().fold(0u64, |a, &c| a.saturating_add(c))),
                format!("{HISTOGRAM_BINS} bins counting the {share} samples of search.samples"),
            );
        }
        if viol != self.violations {
            return bad("search.violations", self.violations.to_string(), format!("{viol}, as search.samples count"));
        }
        if first != self.first_falsified {
            return bad(
                "search.first_falsified",
                format!("{:?}", self.first_falsified),
                format!("{first:?}, the first violating sample of search.samples"),
            );
        }
        // A recorded point is one of the samples: its bins and verdict are that sample's record.
        let matches_sample = |field: &str, j: &Judged| -> Result<(), MergeError> {
            let p = (j.index - index) / count;
            let rec: Vec<u8> = sample_record(j).collect();
            if self.samples.get(p * width..(p + 1) * width) != Some(&rec[..]) {
                return bad(field, format!("sample {}", j.index), "a record that agrees with search.samples".into());
            }
            Ok(())
        };
        if share == 0 {
            if self.best.is_some()
                || !self.worst.is_empty()
                || !self.improvements.is_empty()
                || self.first_falsified.is_some()
            {
                return bad("search", "recorded points".into(), "none: the shard owns no sample".into());
            }
            return Ok(());
        }
        if self.worst.len() != n_req {
            return bad(
                "search.worst",
                format!("{} points", self.worst.len()),
                format!("{n_req}, one per requirement"),
            );
        }
        for (r, w) in self.worst.iter().enumerate() {
            check(&format!("search.worst[{r}]"), w)?;
            matches_sample(&format!("search.worst[{r}]"), w)?;
            let lowest = self.histograms[r].iter().position(|&c| c > 0).unwrap_or(0);
            if histogram_bin(w.robustness[r]) != lowest {
                return bad(
                    &format!("search.worst[{r}].robustness[{r}]"),
                    crate::units::readable(w.robustness[r]),
                    format!("a value in the lowest occupied bin of its histogram, {:?}", histogram_edges(lowest)),
                );
            }
        }
        match &self.best {
            Some(b) => {
                check("search.best", b)?;
                matches_sample("search.best", b)?;
                let o = super::objective(b, scales);
                if o.to_bits() != self.best_objective.to_bits() {
                    return bad(
                        "search.best_objective",
                        crate::units::readable(self.best_objective),
                        format!("{}, the objective of the best point's robustness", crate::units::readable(o)),
                    );
                }
                if b.violates() != (self.violations > 0) {
                    return bad(
                        "search.best",
                        format!("a point that {} the set", if b.violates() { "violates" } else { "meets" }),
                        format!("the lowest point of a shard where {} samples violate", self.violations),
                    );
                }
                for (r, w) in self.worst.iter().enumerate() {
                    if super::objective(w, scales) < o {
                        return bad(
                            &format!("search.worst[{r}]"),
                            "a point below the best objective".into(),
                            "none lower than the best".into(),
                        );
                    }
                }
            }
            None => {
                if self.best_objective != f64::INFINITY
                    || self.worst.iter().any(|w| super::objective(w, scales) < f64::INFINITY)
                {
                    return bad("search.best", "none".into(), "the point of lowest objective".into());
                }
            }
        }
        // Two records of one sample are one record: all of it the same (one of them is flown again).
        let records: Vec<(String, &Judged)> = self
            .best
            .iter()
            .map(|b| ("search.best".to_string(), b))
            .chain(self.worst.iter().enumerate().map(|(r, w)| (format!("search.worst[{r}]"), w)))
            .collect();
        for (k, (fa, a)) in records.iter().enumerate() {
            for (fb, b) in &records[k + 1..] {
                let same = a.robustness.iter().map(|x| x.to_bits()).eq(b.robustness.iter().map(|x| x.to_bits()))
                    && a.stopped == b.stopped
                    && a.steps == b.steps;
                if a.index == b.index && !same {
                    return bad(
                        fb,
                        format!("sample {} recorded differently", b.index),
                        format!("the same record as {fa}"),
                    );
                }
            }
        }
        // Improvements: strictly later and strictly lower, each at a sample this shard owns, ending at the best.
        let mut last: Option<(usize, f64)> = None;
        for (k, &(at, o)) in self.improvements.iter().enumerate() {
            let ordered = last.is_none_or(|(la, lo)| at > la && o < lo);
            if at == 0 || !owned(at - 1) || !ordered || o.is_nan() {
                return bad(
                    &format!("search.improvements[{k}]"),
                    format!("({at}, {})", crate::units::readable(o)),
                    "a sample this shard owns, later and lower than the improvement before".into(),
                );
            }
            last = Some((at, o));
        }
        let end = self.best.as_ref().map(|b| (b.index + 1, self.best_objective));
        if last.map(|(a, o)| (a, o.to_bits())) != end.map(|(a, o)| (a, o.to_bits())) {
            return bad(
                "search.improvements",
                format!("{} improvements ending at {last:?}", self.improvements.len()),
                format!("the last at the best point, {end:?}"),
            );
        }
        Ok(())
    }
}

/// The record of one flown sample in [`Search::samples`]: the histogram bin
/// of each requirement's robustness, then 1 if it violates the set, else 0.
pub fn sample_record(j: &Judged) -> impl Iterator<Item = u8> + '_ {
    j.robustness.iter().map(|&r| histogram_bin(r) as u8).chain(std::iter::once(u8::from(j.violates())))
}

/// The most wall time a shard may claim (s): more than 30 years.
pub const MAX_WALL_SECONDS: f64 = 1e9;

/// The unit-cube coordinates of point `i` of a random search seeded `seed`.
pub fn random_point(seed: u64, i: usize, dims: usize) -> Vec<f64> {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(crate::sim::seed::run_seed(seed, 0, i));
    (0..dims).map(|_| rng.random::<f64>()).collect()
}

/// The unit-cube coordinates of point `i` of a Sobol search seeded `seed`.
pub fn sobol_point(seed: u64, i: usize, dims: usize) -> Vec<f64> {
    let scramble = crate::sim::seed::run_seed(seed, 1, 0) as u32;
    (0..dims).map(|d| f64::from(sobol_burley::sample(i as u32, d as u32, scramble))).collect()
}

/// The most simulations one search may take: 10^7 runs is more than a day
/// of flying on a workstation, and it bounds what a shard file may claim.
pub const MAX_BUDGET: usize = 10_000_000;

/// The most points a Sobol search may take (its index is 32-bit) and the
/// most dimensions (sobol_burley's table).
pub const SOBOL_MAX_POINTS: usize = u32::MAX as usize;
/// See [`SOBOL_MAX_POINTS`].
pub const SOBOL_MAX_DIMS: usize = sobol_burley::NUM_DIMENSIONS as usize;

/// Points flown per parallel chunk of a random or Sobol search.
const CHUNK: usize = 64;

/// Search the space of `problem` with `method` for at most `budget`
/// simulations (of which this call flies the indices `shard` owns: random
/// only), with objective scales `scales` ([`Problem::scales`]).
/// `progress` is called once per point flown.
#[allow(clippy::too_many_arguments)]
pub fn falsify(
    problem: &Problem,
    scales: &[f64],
    method: Method,
    budget: usize,
    seed: u64,
    stop: Stop,
    shard: Shard,
    progress: &(dyn Fn() + Sync),
) -> Result<Search, StudyError> {
    let start = std::time::Instant::now();
    let dims = problem.specs.space.len();
    let n_req = problem.specs.requirements.len();
    if shard != Shard::ALL && method != Method::Random {
        return Err(StudyError::Search(format!(
            "--shard with method {}: only random searches shard (their points are independent)",
            method.name()
        )));
    }
    if method == Method::Sobol && (budget > SOBOL_MAX_POINTS || dims > SOBOL_MAX_DIMS) {
        return Err(StudyError::Search(format!(
            "a Sobol search takes at most {SOBOL_MAX_POINTS} points in at most {SOBOL_MAX_DIMS} dimensions"
        )));
    }
    let mut search = Search::new(method, seed, budget, shard, n_req);
    match method {
        Method::Random | Method::Sobol => {
            let owned: Vec<usize> = (0..budget).filter(|&i| shard.owns(i)).collect();
            for chunk in owned.chunks(CHUNK) {
                let judged: Vec<Judged> = chunk
                    .par_iter()
                    .map(|&i| {
                        let u = if method == Method::Random {
                            random_point(seed, i, dims)
                        } else {
                            sobol_point(seed, i, dims)
                        };
                        let j = problem.judge(i, problem.specs.space.point(&u));
                        progress();
                        j
                    })
                    .collect::<Result<_, _>>()?;
                for j in judged {
                    let o = objective(&j, scales);
                    search.add(j, o);
                    if stop == Stop::AtFirst && search.falsified() {
                        break;
                    }
                }
                if stop == Stop::AtFirst && search.falsified() {
                    break;
                }
            }
        }
        Method::Cmaes => cmaes_search(problem, scales, budget, seed, stop, &mut search, progress)?,
    }
    search.wall_seconds = start.elapsed().as_secs_f64();
    Ok(search)
}

/// Initial step size of CMA-ES in the unit cube.
const CMAES_SIGMA: f64 = 0.3;

fn cmaes_search(
    problem: &Problem,
    scales: &[f64],
    budget: usize,
    seed: u64,
    stop: Stop,
    search: &mut Search,
    progress: &(dyn Fn() + Sync),
) -> Result<(), StudyError> {
    let dims = problem.specs.space.len();
    let state = RefCell::new((std::mem::replace(search, Search::new(Method::Cmaes, 0, 0, Shard::ALL, 0)), None));
    let done = |s: &(Search, Option<StudyError>)| {
        s.1.is_some() || s.0.simulations >= budget || (stop == Stop::AtFirst && s.0.falsified())
    };
    let ipop =
        crate::study::ipop::Ipop { dims, sigma: CMAES_SIGMA, seed, mean_stream: 2, cmaes_stream: 3, first_mean: None };
    let value = |inside: &[f64]| -> Option<f64> {
        let mut s = state.borrow_mut();
        let index = s.0.simulations;
        match problem.judge(index, problem.specs.space.point(inside)) {
            Ok(j) => {
                let o = objective(&j, scales);
                s.0.add(j, o);
                progress();
                // The optimiser needs finite values; -inf (a diverged run) is the best there is.
                Some(o.max(-1e9))
            }
            Err(e) => {
                s.1 = Some(e);
                None
            }
        }
    };
    ipop.minimise(&|| done(&state.borrow()), &value)?;
    let (s, err) = state.into_inner();
    *search = s;
    match err {
        Some(e) => Err(e),
        None => Ok(()),
    }
}

/// `n` independent searches (trial `t` seeded `run_seed(seed, 4, t)`), each
/// stopping at its first counterexample, run in parallel: the falsification
/// rate is the fraction that found one, and the simulations to falsify are
/// averaged over those.
pub fn trials(
    problem: &Problem,
    scales: &[f64],
    method: Method,
    budget: usize,
    n: usize,
    seed: u64,
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<Search>, StudyError> {
    (0..n)
        .into_par_iter()
        .map(|t| {
            let s = crate::sim::seed::run_seed(seed, 4, t);
            // Inside a trial, points are flown one after another: trials are the parallel unit.
            rayon::ThreadPoolBuilder::new()
                .num_threads(1)
                .build()
                .map_err(|e| StudyError::Search(format!("thread pool: {e}")))?
                .install(|| falsify(problem, scales, method, budget, s, Stop::AtFirst, Shard::ALL, progress))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn histogram_bins_cover_the_line_in_order() {
        let mut last = 0;
        for r in [f64::NEG_INFINITY, -1e9, -1e4, -5.0, -1e-3, -1e-9, -0.0, 0.0, 1e-9, 1e-3, 0.5, 7.0, 1e4, 1e9] {
            let b = histogram_bin(r);
            assert!(b < HISTOGRAM_BINS && b >= last, "{r}: bin {b} after {last}");
            let (lo, hi) = histogram_edges(b);
            assert!(lo <= r && r <= hi || r.is_infinite(), "{r} not in [{lo}, {hi}] (bin {b})");
            last = b;
        }
        assert_eq!(histogram_bin(f64::NAN), 0);
        assert!(histogram_bin(-1e-4) < histogram_bin(1e-4));
    }
}
