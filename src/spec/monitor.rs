//! A monitor that records, during a run, only the signals its formulas read,
//! then gives each formula's robustness at the start of the run.

use super::robustness::{SignalSource, robustness_at_start};
use super::signals::{Signal, SignalContext};
use super::syntax::Formula;
use crate::sim::Sample;

/// Records the signals of a set of formulas along one run.
#[derive(Debug, Clone)]
pub struct Monitor {
    ctx: SignalContext,
    dt: f64,
    columns: Vec<(Signal, Vec<f64>)>,
    len: usize,
}

impl Monitor {
    /// A monitor for `formulas`, with the run's context and sample period `dt` (s).
    pub fn new<'a>(formulas: impl IntoIterator<Item = &'a Formula>, ctx: SignalContext, dt: f64) -> Self {
        let mut signals: Vec<Signal> = formulas.into_iter().flat_map(|f| f.signals()).collect();
        signals.sort();
        signals.dedup();
        Self { ctx, dt, columns: signals.into_iter().map(|s| (s, Vec::new())).collect(), len: 0 }
    }

    /// Reserve room for `n` more samples.
    pub fn reserve(&mut self, n: usize) {
        for (_, c) in &mut self.columns {
            c.reserve(n);
        }
    }

    /// Record one sample.
    pub fn push(&mut self, s: &Sample) {
        for (sig, c) in &mut self.columns {
            c.push(self.ctx.value(*sig, s));
        }
        self.len += 1;
    }

    /// Forget the samples, keep the signals and the room (for the next run).
    pub fn clear(&mut self, ctx: SignalContext) {
        self.ctx = ctx;
        for (_, c) in &mut self.columns {
            c.clear();
        }
        self.len = 0;
    }

    /// Robustness of `f` at the start of the run; NaN if `f` reads a signal
    /// this monitor does not record (it was not among the formulas it was made for).
    pub fn robustness(&self, f: &Formula) -> f64 {
        if f.signals().iter().any(|s| !self.columns.iter().any(|(c, _)| c == s)) {
            return f64::NAN;
        }
        robustness_at_start(f, self)
    }
}

impl SignalSource for Monitor {
    fn len(&self) -> usize {
        self.len
    }

    fn dt(&self) -> f64 {
        self.dt
    }

    /// The recorded samples of `s`; empty if no formula of this monitor reads it.
    fn column(&self, s: Signal) -> &[f64] {
        self.columns.iter().find(|(c, _)| *c == s).map_or(&[][..], |(_, v)| v.as_slice())
    }
}
