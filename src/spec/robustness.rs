//! Quantitative (space) robustness of a formula over a sampled trace
//! (Donze and Maler, FORMATS 2010): positive means satisfied with that
//! margin, negative violated by that much, in the units of the signals the
//! deciding comparison reads.
//!
//! Semantics at sample k (time k dt):
//!
//! ```text
//! rho(x < c) = rho(x <= c) = c - x(k)        rho(x > c) = rho(x >= c) = x(k) - c
//! rho(not a) = -rho(a)     rho(a and b) = min     rho(a or b) = max     rho(a -> b) = max(-rho(a), rho(b))
//! rho(always[lo,hi] a, k)     = min over k' in W(k) of rho(a, k')
//! rho(eventually[lo,hi] a, k) = max over k' in W(k) of rho(a, k')
//! rho(a until[lo,hi] b, k)    = max over k' in W(k) of min(rho(b, k'), min over [k, k'] of rho(a))
//! ```
//!
//! with `W(k)` the samples whose times lie in `[t_k + lo, t_k + hi]`, cut at
//! the end of the trace (a finite run: "always" asks only of the samples
//! there are). An empty window gives `+inf` for always and `-inf` for
//! eventually and until; `true` is `+inf`, `false` is `-inf`. A comparison
//! at a sample where the signal is not a number (V2 of a law that has none)
//! is `-inf`: a requirement on a missing value fails.
//!
//! Every operator is evaluated over the whole trace in time linear in its
//! length, whatever the window: always and eventually by a sliding-window
//! minimum/maximum (van Herk / Gil-Werman), until by the decomposition
//! `a U[lo,hi] b = min(G[0,lo] a, F[lo,hi] b, (a U[0,inf] b) shifted by lo)`
//! (exact for the robust semantics: see `until` below) and the backward
//! recursion `U(k) = min(a(k), max(b(k), U(k+1)))` of the unbounded until.

use super::syntax::{Cmp, Formula, Interval};

/// A sampled trace of named signals at a fixed period.
pub trait SignalSource {
    /// Number of samples.
    fn len(&self) -> usize;
    /// Whether there are no samples.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Sample period (s).
    fn dt(&self) -> f64;
    /// The samples of one signal (length `len()`).
    fn column(&self, s: super::Signal) -> &[f64];
}

/// The window of sample offsets `[lo, hi]` an interval covers at period `dt`
/// (`hi = usize::MAX` for an infinite end): the samples whose times lie in
/// the interval, with a relative tolerance of 1e-9 for the rounding of times.
pub fn window(i: Interval, dt: f64) -> (usize, usize) {
    let lo = (i.lo / dt - 1e-9).ceil().max(0.0);
    let hi = if i.hi.is_infinite() { f64::INFINITY } else { (i.hi / dt + 1e-9).floor() };
    let cast = |x: f64| if x >= usize::MAX as f64 { usize::MAX } else { x as usize };
    (cast(lo), cast(hi))
}

/// The robustness signal of `f` at every sample of `trace`.
pub fn robustness(f: &Formula, trace: &dyn SignalSource) -> Vec<f64> {
    Evaluator::default().eval(f, trace)
}

/// The robustness of `f` at the start of the trace (`-inf` for an empty trace
/// unless `f` is vacuous there).
pub fn robustness_at_start(f: &Formula, trace: &dyn SignalSource) -> f64 {
    robustness(f, trace).first().copied().unwrap_or(f64::NEG_INFINITY)
}

/// The evaluator, with its buffers: evaluating many formulas (or many runs)
/// with one evaluator allocates only while the largest trace grows.
#[derive(Debug, Default)]
pub struct Evaluator {
    pool: Vec<Vec<f64>>,
}

impl Evaluator {
    /// The robustness signal of `f` at every sample of `trace`.
    pub fn eval(&mut self, f: &Formula, trace: &dyn SignalSource) -> Vec<f64> {
        let n = trace.len();
        match f {
            Formula::Const(b) => {
                let mut out = self.take(n);
                out.fill(if *b { f64::INFINITY } else { f64::NEG_INFINITY });
                out
            }
            Formula::Cmp { signal, op, value } => {
                let x = trace.column(*signal);
                let mut out = self.take(n);
                // A sample that is not a number (V2 of a law without one) fails the comparison.
                let nan = |r: f64, x: &f64| if x.is_nan() { f64::NEG_INFINITY } else { r };
                match op {
                    Cmp::Lt | Cmp::Le => out.iter_mut().zip(x).for_each(|(o, x)| *o = nan(value - x, x)),
                    Cmp::Gt | Cmp::Ge => out.iter_mut().zip(x).for_each(|(o, x)| *o = nan(x - value, x)),
                }
                out
            }
            Formula::Not(a) => {
                let mut r = self.eval(a, trace);
                r.iter_mut().for_each(|x| *x = -*x);
                r
            }
            Formula::And(a, b) => self.binary(a, b, trace, f64::min),
            Formula::Or(a, b) => self.binary(a, b, trace, f64::max),
            Formula::Implies(a, b) => self.binary(a, b, trace, |a, b| (-a).max(b)),
            Formula::Always(i, a) => {
                let x = self.eval(a, trace);
                let out = self.sliding::<true>(&x, window(*i, trace.dt()));
                self.give(x);
                out
            }
            Formula::Eventually(i, a) => {
                let x = self.eval(a, trace);
                let out = self.sliding::<false>(&x, window(*i, trace.dt()));
                self.give(x);
                out
            }
            Formula::Until(i, a, b) => {
                let (x, y) = (self.eval(a, trace), self.eval(b, trace));
                let out = self.until(&x, &y, window(*i, trace.dt()));
                self.give(x);
                self.give(y);
                out
            }
        }
    }

    /// The robustness of `f` at the start of the trace.
    pub fn eval_at_start(&mut self, f: &Formula, trace: &dyn SignalSource) -> f64 {
        let r = self.eval(f, trace);
        let first = r.first().copied().unwrap_or(f64::NEG_INFINITY);
        self.give(r);
        first
    }

    fn take(&mut self, n: usize) -> Vec<f64> {
        let mut v = self.pool.pop().unwrap_or_default();
        v.clear();
        v.resize(n, 0.0);
        v
    }

    fn give(&mut self, v: Vec<f64>) {
        self.pool.push(v);
    }

    fn binary(&mut self, a: &Formula, b: &Formula, trace: &dyn SignalSource, op: impl Fn(f64, f64) -> f64) -> Vec<f64> {
        let mut x = self.eval(a, trace);
        let y = self.eval(b, trace);
        for (x, y) in x.iter_mut().zip(&y) {
            *x = op(*x, *y);
        }
        self.give(y);
        x
    }

    /// `out[k]` = min (`MIN`) or max of `x` over `[k + lo, k + hi]` cut at
    /// the end; `+inf` (`-inf`) when that is empty. Linear time whatever the
    /// window, without branches on the data: a window reaching the end is a
    /// suffix extremum (one backward pass); otherwise the van Herk /
    /// Gil-Werman scheme (blocks of the window's width w: every window is the
    /// extremum of a suffix of one block and a prefix of the next), fused so
    /// that only one block's suffixes are held.
    fn sliding<const MIN: bool>(&mut self, x: &[f64], (lo, hi): (usize, usize)) -> Vec<f64> {
        let n = x.len();
        let empty = if MIN { f64::INFINITY } else { f64::NEG_INFINITY };
        // Values are never NaN (a comparison maps NaN to -inf), so this is the
        // exact minimum (maximum), one instruction.
        let ext = |a: f64, b: f64| if MIN == (a < b) { a } else { b };
        let mut out = self.take(n);
        out.fill(empty);
        if lo >= n || hi < lo {
            return out; // every window is empty
        }
        let w = (hi - lo).saturating_add(1);
        if w >= n - lo {
            // Every window runs to the end of the trace.
            let mut acc = empty;
            for j in (lo..n).rev() {
                acc = ext(acc, x[j]);
                out[j - lo] = acc;
            }
            return out;
        }
        if w == 1 {
            out[..n - lo].copy_from_slice(&x[lo..]);
            return out;
        }
        // Blocks of w samples from lo. The window of j = start + d is the
        // suffix of its block from d plus the next block's first d samples:
        // one backward scan of the block into `hb`, then one forward pass
        // that extends the next block's prefix while it writes the outputs.
        const LANES: usize = 4;
        let mut hb = self.take(LANES * w);
        let mut start = lo;
        // Four whole blocks (and the block after them) inside the trace: their
        // scans in lockstep, four independent dependency chains per pass.
        while start + (LANES + 1) * w <= n {
            let mut q = [empty; LANES];
            for d in (0..w).rev() {
                for (l, q) in q.iter_mut().enumerate() {
                    *q = ext(*q, x[start + l * w + d]);
                    hb[l * w + d] = *q;
                }
            }
            let mut p = [empty; LANES];
            for d in 0..w {
                for (l, p) in p.iter_mut().enumerate() {
                    let j = start + l * w + d;
                    out[j - lo] = ext(hb[l * w + d], *p);
                    *p = ext(*p, x[j + w]);
                }
            }
            start += LANES * w;
        }
        while start < n {
            let len = w.min(n - start);
            let mut q = empty;
            for d in (0..len).rev() {
                q = ext(q, x[start + d]);
                hb[d] = q;
            }
            let next = start + w;
            let mut p = empty;
            for d in 0..len {
                out[start + d - lo] = ext(hb[d], p);
                if next + d < n {
                    p = ext(p, x[next + d]);
                }
            }
            start = next;
        }
        self.give(hb);
        out
    }

    /// `a U[lo,hi] b` at every sample.
    ///
    /// For k' >= k + lo, `min over [k, k'] of a = min(A, min over [k + lo, k'] of a)`
    /// with `A = min over [k, k + lo] of a` (G[0,lo] a), so the value is
    /// `min(A, B(k + lo))` with `B` the until over `[0, w]`, `w = hi - lo`. And
    /// `B(m) = min(F[0,w] b (m), U(m))`, `U` the unbounded until: B is at most
    /// either (its window is a subset of U's, its terms at most b); if both
    /// exceeded B, U's best k' would lie past m + w with the running minimum of
    /// a above B there, hence above B at F's best k' <= m + w too, and that
    /// term would exceed B, a contradiction.
    fn until(&mut self, a: &[f64], b: &[f64], (lo, hi): (usize, usize)) -> Vec<f64> {
        let n = a.len();
        // Unbounded until from each sample, by the backward recursion.
        let mut u = self.take(n);
        let mut next = f64::NEG_INFINITY;
        for k in (0..n).rev() {
            // min(a, max(b, next)); values are never NaN.
            let m = if b[k] > next { b[k] } else { next };
            next = if a[k] < m { a[k] } else { m };
            u[k] = next;
        }
        let mut g = self.sliding::<true>(a, (0, lo));
        let f = self.sliding::<false>(b, (lo, hi));
        for (k, o) in g.iter_mut().enumerate() {
            let m = k.saturating_add(lo);
            *o = if m >= n { f64::NEG_INFINITY } else { o.min(f[k]).min(u[m]) };
        }
        self.give(u);
        self.give(f);
        g
    }
}
