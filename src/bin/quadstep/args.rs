//! The arguments several commands share: the scenario and specification
//! files, the study settings, the choices of a single flight.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use quadstep::allocation::AllocatorKind;
use quadstep::control::LawKind;
use quadstep::params::{Override, Scenario};
use quadstep::sim::{ReferenceKind, Uncertainty};
use quadstep::spec::SpecSet;

/// The scenario every command reads.
#[derive(clap::Args, Clone)]
pub struct ConfigArg {
    /// Scenario file (default: the built-in paper scenario; `quadstep config` prints it).
    #[arg(long)]
    pub config: Option<PathBuf>,
}

impl ConfigArg {
    pub fn load(&self) -> Result<Scenario> {
        Ok(Scenario::configuration_or_paper(self.config.as_deref())?)
    }

    /// The input file, if any (an output must not overwrite it).
    pub fn inputs(&self) -> Vec<&Path> {
        self.config.as_deref().into_iter().collect()
    }
}

/// The specification file a command reads.
#[derive(clap::Args, Clone)]
pub struct SpecArg {
    /// Specification file ([[requirement]] tables and a [space]; default: the
    /// built-in specs/paper.toml, which `quadstep spec` prints).
    #[arg(long)]
    pub spec: Option<PathBuf>,
}

impl SpecArg {
    pub fn load(&self) -> Result<SpecSet> {
        Ok(SpecSet::from_file_or_paper(self.spec.as_deref())?)
    }

    /// The input file, if any (an output must not overwrite it).
    pub fn inputs(&self) -> Vec<&Path> {
        self.spec.as_deref().into_iter().collect()
    }
}

/// Settings shared by the commands that run many simulations.
#[derive(clap::Args, Clone)]
pub struct StudyArgs {
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// The reference the runs fly and whether the law gets its feed-forward:
/// every command that flies the mission takes them.
#[derive(clap::Args, Clone, Default)]
pub struct TrackingArgs {
    /// Reference through the waypoints (overrides mission.reference): the
    /// paper's linear one or a min-snap trajectory.
    #[arg(long, value_enum)]
    pub reference: Option<ReferenceKind>,
    /// Feed the law the desired attitude's rate and its derivatives (sets
    /// attitude_control.feed_forward; the corrected, lag-aware and se3 laws).
    #[arg(long)]
    pub feed_forward: bool,
}

impl TrackingArgs {
    /// The overrides these options make (none when neither is given).
    pub fn overrides(&self) -> Vec<Override> {
        let mut o: Vec<Override> = self.reference.map(Override::Reference).into_iter().collect();
        if self.feed_forward {
            o.push(Override::FeedForward(true));
        }
        o
    }

    /// Whether neither option is given.
    pub fn is_default(&self) -> bool {
        self.reference.is_none() && !self.feed_forward
    }
}

/// Choices of the commands that fly the vehicle once.
#[derive(clap::Args, Clone)]
pub struct FlightArgs {
    /// Attitude law (overrides attitude_control.law).
    #[arg(long, value_enum)]
    pub law: Option<LawKind>,
    /// Heading psi in degrees (overrides position_control.psi_deg).
    #[arg(long, allow_hyphen_values = true)]
    pub psi: Option<f64>,
    /// Allocator (overrides allocation.allocator).
    #[arg(long, value_enum)]
    pub allocator: Option<AllocatorKind>,
    #[command(flatten)]
    pub tracking: TrackingArgs,
}

impl FlightArgs {
    pub fn overrides(&self) -> Vec<Override> {
        let mut o = Vec::new();
        if let Some(l) = self.law {
            o.push(Override::Law(l));
        }
        if let Some(p) = self.psi {
            o.push(Override::PsiDeg(p));
        }
        if let Some(a) = self.allocator {
            o.push(Override::Allocator(a));
        }
        o.extend(self.tracking.overrides());
        o
    }
}

/// One flight of the mission: its speed, seed and uncertainty switch.
#[derive(clap::Args)]
pub struct RunArgs {
    /// Reference speed along the path (m/s).
    #[arg(long, default_value_t = 1.0, allow_hyphen_values = true)]
    pub speed: f64,
    /// Seed of the run (model error, sensor bias and noise, disturbances).
    #[arg(long, default_value_t = 7)]
    pub seed: u64,
    /// Turn off model error, sensor errors and disturbances.
    #[arg(long)]
    pub ideal: bool,
    /// Fly the complete scenario of this file instead: its [flight] table
    /// gives speed, seed and initial state (a counterexample written by
    /// `quadstep verify` is one; its [replay] robustness is checked).
    #[arg(long, conflicts_with_all = ["config", "speed", "seed", "ideal", "law", "psi", "allocator", "reference", "feed_forward"])]
    pub scenario: Option<PathBuf>,
}

impl RunArgs {
    /// The scenario with the flight overrides, and its simulator for this flight.
    pub fn build(&self, config: &ConfigArg, flight: &FlightArgs) -> Result<(Scenario, quadstep::sim::Simulator)> {
        if let Some(p) = &self.scenario {
            let sc = Scenario::from_file(p)?;
            let sim = match sc.flight_simulator() {
                Some(sim) => sim?,
                None => bail!(
                    "{}: no [flight] table: --scenario flies a complete scenario (speed, seed, initial state); \
                     use --config for a scenario file without one",
                    p.display()
                ),
            };
            return Ok((sc, sim));
        }
        let sc = config.load()?.with(&flight.overrides())?;
        let unc = if self.ideal { Uncertainty::NONE } else { Uncertainty::ALL };
        let sim = sc.run_builder(self.speed).context("--speed")?.uncertainty(unc).seed(self.seed).build()?;
        Ok((sc, sim))
    }

    /// `law .. | allocator .. | speed .. m/s | seed ..[ | ideal]`.
    pub fn describe(&self, sc: &Scenario) -> String {
        let (speed, seed, ideal) = match sc.flight().filter(|_| self.scenario.is_some()) {
            Some(f) => (f.speed, f.seed, f.uncertainty == Uncertainty::NONE),
            None => (self.speed, self.seed, self.ideal),
        };
        format!(
            "{}law {}{} | allocator {} | reference {} | speed {} m/s | seed {}{}",
            self.scenario.as_ref().map(|p| format!("scenario {} | ", p.display())).unwrap_or_default(),
            sc.attitude().law.name(),
            if sc.attitude().feed_forward { " with feed-forward" } else { "" },
            sc.allocation().allocator.name(),
            sc.mission().reference.name(),
            speed,
            seed,
            if ideal { " | ideal" } else { "" }
        )
    }
}

pub fn parse_torque(s: &str) -> Result<[f64; 3], String> {
    let parts: Vec<&str> = s.split(',').collect();
    if parts.len() != 3 {
        return Err(format!("expected three comma-separated numbers tau_x,tau_y,tau_z (N m), got {s:?}"));
    }
    let mut t = [0.0; 3];
    for (i, p) in parts.iter().enumerate() {
        t[i] = p.trim().parse::<f64>().map_err(|e| format!("torque component {} = {p:?}: {e}", i + 1))?;
    }
    Ok(t)
}

/// The most samples (verify-merge) or runs (merge) per shard an audit flies again.
pub const MAX_AUDIT: usize = 1000;

/// The laws asked for, each once, in the order given.
pub fn distinct_laws(laws: &[LawKind]) -> Result<Vec<LawKind>> {
    let out = quadstep::study::paper::distinct(laws);
    if out.is_empty() {
        bail!("--laws is empty: give paper, corrected, lag-aware or several");
    }
    Ok(out)
}
