//! Requirements as Signal Temporal Logic over named trace signals: the text
//! syntax ([`syntax`], parsed with pest), the signals ([`signals`]), their
//! quantitative robustness over a trace ([`robustness`], linear in the trace
//! length), a monitor that records a run's signals ([`monitor`]),
//! specification files ([`file`]) and the uncertainty space they declare
//! ([`space`]).
//!
//! ```
//! use quadstep::spec::{parse, Monitor, SignalContext};
//! use quadstep::params::Scenario;
//! let f = parse("always tilt < 30 and eventually always dist_end < 0.1")?;
//! let sc = Scenario::paper();
//! let mut sim = sc.run_builder(2.0)?.seed(1).build()?;
//! let mut m = Monitor::new([&f], SignalContext::of(&sim), sim.dt());
//! sim.run(|s| m.push(s))?;
//! let rho = m.robustness(&f); // > 0: met with that margin (deg or m, whichever decides)
//! assert!(rho.is_finite());
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod file;
pub mod monitor;
pub mod robustness;
pub mod signals;
pub mod space;
pub mod syntax;

pub use file::{PAPER_SPEC, PAPER_SPEC_ORIGIN, Requirement, SpecError, SpecSet};
pub use monitor::Monitor;
pub use robustness::{SignalSource, robustness, robustness_at_start, window};
pub use signals::{Signal, SignalContext};
pub use space::{Dim, Point, Range, Space};
pub use syntax::{Cmp, Formula, Interval, SyntaxError, parse};
