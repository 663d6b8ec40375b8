//! The quadstep command line. Exit status: 0 success, 1 any error (printed
//! once with its chain of causes), 2 bad command-line syntax (from clap).
//!
//! Every command runs the built-in paper scenario unless `--config` names a
//! file; `quadstep config` prints the built-in one to start from.
#![forbid(unsafe_code)]

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};
use quadstep::allocation::{AllocStatus, Allocator, AllocatorKind, Wrench};
use quadstep::control::LawKind;
use quadstep::params::{Override, PAPER_TOML, Scenario};
use quadstep::report::output::{AtomicFile, ReportDir, write_file};
use quadstep::report::trace::TraceWriter;
use quadstep::sim::Uncertainty;
use quadstep::spec::{Monitor, SignalContext, SignalSource, SpecSet};
use quadstep::study::{RunOutcome, Shard, StudyResult, monte_carlo};
use quadstep::units::RAD_S_TO_RPM;

/// Print one line. A closed pipe (`| head`) ends the output quietly; any
/// other failure (a full disk behind `> out.json`) is an error, so the
/// command exits 1 instead of reporting success with its output lost.
fn say_line(args: std::fmt::Arguments) -> Result<()> {
    let line = short_numbers(&args.to_string());
    let written = if MESSAGES_TO_STDERR.load(std::sync::atomic::Ordering::Relaxed) {
        let mut out = std::io::stderr().lock();
        out.write_all(line.as_bytes()).and_then(|()| out.write_all(b"\n"))
    } else {
        let mut out = std::io::stdout().lock();
        out.write_all(line.as_bytes()).and_then(|()| out.write_all(b"\n"))
    };
    match written {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(e).context("writing to standard output"),
        _ => Ok(()),
    }
}

/// A robustness as the tables print it: six decimals, in exponent form
/// outside 1e-4..1e9 (so `always tilt < 1e308` does not print 309 digits).
fn robustness_text(r: f64) -> String {
    let a = r.abs();
    if r == 0.0 || !r.is_finite() || (1e-4..1e9).contains(&a) { format!("{r:.6}") } else { format!("{r:.6e}") }
}

/// `text` with every decimal number longer than 24 characters (a float
/// printed without an exponent: `1e300` as 301 digits, `5e-324` as 326)
/// written as [`quadstep::units::readable`] writes it. The safety net under
/// every message: a value a user gives, however extreme, reads short.
fn short_numbers(text: &str) -> String {
    let b = text.as_bytes();
    let mut out = String::with_capacity(text.len());
    let mut i = 0;
    while i < b.len() {
        let starts = b[i].is_ascii_digit() && (i == 0 || !(b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'.'));
        if starts {
            let mut j = i;
            while j < b.len() && (b[j].is_ascii_digit() || b[j] == b'.') {
                j += 1;
            }
            let num = &text[i..j];
            if j - i > 24
                && let Ok(x) = num.parse::<f64>()
            {
                out.push_str(&quadstep::units::readable(x));
            } else {
                out.push_str(num);
            }
            i = j;
        } else {
            let c = text[i..].chars().next().unwrap_or(' ');
            out.push(c);
            i += c.len_utf8();
        }
    }
    out
}

/// Set when an output goes to standard output (`--out -`): the messages go
/// to standard error instead, so the output stays clean.
static MESSAGES_TO_STDERR: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Check an output file against the command's inputs and start it
/// ([`AtomicFile::create`]); `-` is standard output (the messages then go
/// to standard error), `/dev/null` discards.
fn open_output(path: &Path, inputs: &[&Path]) -> Result<AtomicFile> {
    let f = AtomicFile::create(path, inputs)?;
    if f.is_stdout() {
        MESSAGES_TO_STDERR.store(true, std::sync::atomic::Ordering::Relaxed);
    }
    Ok(f)
}

/// `println!` through [`say_line`]; returns from the enclosing function on error.
macro_rules! say {
    ($($arg:tt)*) => {
        say_line(format_args!($($arg)*))?
    };
}

mod roa_cmd;
mod tune_cmd;
mod verify_cmd;

/// The most worker threads a study may ask for: far more than any machine
/// this runs on has cores, few enough that thread stacks cannot exhaust memory.
const MAX_THREADS: usize = 256;

/// The largest shard result file read (bytes): a shard of the largest study
/// allowed (10^7 runs) is well below this.
const MAX_SHARD_BYTES: u64 = 4 << 30;

#[derive(Parser)]
#[command(name = "quadstep", version, about = "Quadrotor quaternion-backstepping workbench")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// The scenario every command reads.
#[derive(clap::Args, Clone)]
struct ConfigArg {
    /// Scenario file (default: the built-in paper scenario; `quadstep config` prints it).
    #[arg(long)]
    config: Option<PathBuf>,
}

impl ConfigArg {
    fn load(&self) -> Result<Scenario> {
        Ok(Scenario::configuration_or_paper(self.config.as_deref())?)
    }

    /// The input file, if any (an output must not overwrite it).
    fn inputs(&self) -> Vec<&Path> {
        self.config.as_deref().into_iter().collect()
    }
}

/// The specification file a command reads.
#[derive(clap::Args, Clone)]
struct SpecArg {
    /// Specification file ([[requirement]] tables and a [space]; default: the
    /// built-in specs/paper.toml, which `quadstep spec` prints).
    #[arg(long)]
    spec: Option<PathBuf>,
}

impl SpecArg {
    fn load(&self) -> Result<SpecSet> {
        Ok(SpecSet::from_file_or_paper(self.spec.as_deref())?)
    }

    /// The input file, if any (an output must not overwrite it).
    fn inputs(&self) -> Vec<&Path> {
        self.spec.as_deref().into_iter().collect()
    }
}

/// Settings shared by the commands that run many simulations.
#[derive(clap::Args, Clone)]
pub(crate) struct StudyArgs {
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// Choices of the commands that fly the vehicle once.
#[derive(clap::Args, Clone)]
struct FlightArgs {
    /// Attitude law (overrides attitude_control.law).
    #[arg(long, value_enum)]
    law: Option<LawKind>,
    /// Heading psi in degrees (overrides position_control.psi_deg).
    #[arg(long, allow_hyphen_values = true)]
    psi: Option<f64>,
    /// Allocator (overrides allocation.allocator).
    #[arg(long, value_enum)]
    allocator: Option<AllocatorKind>,
}

impl FlightArgs {
    fn overrides(&self) -> Vec<Override> {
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
        o
    }
}

/// One flight of the mission: its speed, seed and uncertainty switch.
#[derive(clap::Args)]
struct RunArgs {
    /// Reference speed along the path (m/s).
    #[arg(long, default_value_t = 1.0, allow_hyphen_values = true)]
    speed: f64,
    /// Seed of the run (model error, sensor bias and noise, disturbances).
    #[arg(long, default_value_t = 7)]
    seed: u64,
    /// Turn off model error, sensor errors and disturbances.
    #[arg(long)]
    ideal: bool,
    /// Fly the complete scenario of this file instead: its [flight] table
    /// gives speed, seed and initial state (a counterexample written by
    /// `quadstep verify` is one; its [replay] robustness is checked).
    #[arg(long, conflicts_with_all = ["config", "speed", "seed", "ideal", "law", "psi", "allocator"])]
    scenario: Option<PathBuf>,
}

impl RunArgs {
    /// The scenario with the flight overrides, and its simulator for this flight.
    fn build(&self, config: &ConfigArg, flight: &FlightArgs) -> Result<(Scenario, quadstep::sim::Simulator)> {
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
    fn describe(&self, sc: &Scenario) -> String {
        let (speed, seed, ideal) = match sc.flight().filter(|_| self.scenario.is_some()) {
            Some(f) => (f.speed, f.seed, f.uncertainty == Uncertainty::NONE),
            None => (self.speed, self.seed, self.ideal),
        };
        format!(
            "{}law {} | allocator {} | speed {} m/s | seed {}{}",
            self.scenario.as_ref().map(|p| format!("scenario {} | ", p.display())).unwrap_or_default(),
            sc.attitude().law.name(),
            sc.allocation().allocator.name(),
            speed,
            seed,
            if ideal { " | ideal" } else { "" }
        )
    }
}

#[derive(Subcommand)]
enum Command {
    /// Fly the mission once and write a CSV trace.
    Simulate {
        #[command(flatten)]
        config: ConfigArg,
        #[command(flatten)]
        flight: FlightArgs,
        #[command(flatten)]
        run: RunArgs,
        /// CSV output (one row per control step).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Fly the mission once and evaluate each requirement of a specification
    /// file on the run: robustness (> 0 met by that margin, < 0 violated) and verdict.
    Monitor {
        #[command(flatten)]
        config: ConfigArg,
        #[command(flatten)]
        flight: FlightArgs,
        #[command(flatten)]
        spec: SpecArg,
        #[command(flatten)]
        run: RunArgs,
    },
    /// Search the specification file's uncertainty space ([space]) for a
    /// counterexample (random, sobol or cmaes), shrink it and write it as a
    /// replayable scenario file; without one, bound the violation
    /// probability (random samples).
    Verify(verify_cmd::VerifyArgs),
    /// Choose a law's gains (k1..k6, and k7, gamma for lag-aware) that meet the
    /// specification set with the most margin over scenarios drawn from its
    /// space, under phase, gain and delay margin constraints; judge them on
    /// held-out scenarios beside the input gains; write the tuned scenario file.
    Tune(tune_cmd::TuneArgs),
    /// Certify the corrected law's region of attraction under rotor saturation
    /// at the scenario's gains (c*_free and c*_sat, with certificates), or
    /// re-check a certificate file (--check).
    Roa(roa_cmd::RoaArgs),
    /// Merge the shard files of `verify --shard` into one search and print its result.
    VerifyMerge {
        /// Shard JSON files (all shards of one search).
        #[arg(required = true)]
        files: Vec<PathBuf>,
        #[command(flatten)]
        config: ConfigArg,
        #[command(flatten)]
        spec: SpecArg,
        /// Confidence of the bound on the violation probability, in (0, 1).
        #[arg(long, default_value_t = 0.99)]
        confidence: f64,
        /// Where the shrunk counterexample's scenario file is written, if one is found.
        #[arg(long, default_value = "cex.toml")]
        cex: PathBuf,
        /// Bisection steps per coordinate when shrinking (0: do not shrink).
        #[arg(long, default_value_t = 8)]
        shrink_steps: usize,
        /// Samples per shard, picked at random, flown again and compared with
        /// the shard's per-sample record (0 to 1000).
        #[arg(long, default_value_t = 4)]
        audit: usize,
    },
    /// The paper's Monte Carlo study (the main job): runs per speed, each law
    /// on the same seeds, report with Figures 5 and 6.
    MonteCarlo {
        #[command(flatten)]
        config: ConfigArg,
        /// Runs per speed (overrides monte_carlo.runs).
        #[arg(long)]
        runs: Option<usize>,
        /// Attitude laws, comma separated.
        #[arg(long, value_enum, value_delimiter = ',', default_values_t = [LawKind::Paper, LawKind::Corrected, LawKind::LagAware])]
        laws: Vec<LawKind>,
        /// Output directory of the report [default: reports/monte-carlo], or of
        /// the shard files with --shard [default: shards].
        #[arg(long)]
        out: Option<PathBuf>,
        /// Run only shard i of N (1-based, i/N) and write its result as JSON for `quadstep merge`.
        #[arg(long, value_parser = Shard::parse)]
        shard: Option<Shard>,
        #[command(flatten)]
        study: StudyArgs,
    },
    /// Merge shard results of `monte-carlo --shard` into one study and write its report.
    Merge {
        /// Shard JSON files (all shards of one study, any law).
        #[arg(required = true)]
        files: Vec<PathBuf>,
        #[command(flatten)]
        config: ConfigArg,
        /// Output directory of the report.
        #[arg(long, default_value = "reports/monte-carlo")]
        out: PathBuf,
        /// Runs per shard, picked at random, flown again and compared with their records (0 to 1000).
        #[arg(long, default_value_t = 4)]
        audit: usize,
    },
    /// Sweep (k5, k6) for each motor time constant and law; heatmaps and summary.
    GainRegion {
        #[command(flatten)]
        config: ConfigArg,
        /// Attitude laws, comma separated.
        #[arg(long, value_enum, value_delimiter = ',', default_values_t = [LawKind::Paper, LawKind::Corrected, LawKind::LagAware])]
        laws: Vec<LawKind>,
        /// Output directory.
        #[arg(long, default_value = "reports/gain-region")]
        out: PathBuf,
        #[command(flatten)]
        study: StudyArgs,
    },
    /// Regenerate a report: allocation (no simulation) or verification (a campaign).
    #[command(subcommand)]
    Report(ReportCommand),
    /// Allocate one demand to rotor speeds.
    Allocate {
        #[command(flatten)]
        config: ConfigArg,
        /// Total thrust (N).
        #[arg(long, allow_hyphen_values = true)]
        thrust: f64,
        /// Body torque tau_x,tau_y,tau_z (N m).
        #[arg(long, allow_hyphen_values = true, value_parser = parse_torque)]
        torque: [f64; 3],
        /// Allocator.
        #[arg(long, value_enum, default_value_t = AllocatorKind::Exact)]
        allocator: AllocatorKind,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Print the built-in paper scenario (configs/paper.toml), or write it to a file to start from.
    Config {
        /// Write it here instead of printing it (an existing file is not overwritten).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Print the built-in specification set (specs/paper.toml: the requirements
    /// and the [space] that monitor, verify and tune use by default), or write
    /// it to a file to start from.
    Spec {
        /// Write it here instead of printing it (an existing file is not overwritten).
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

#[derive(Subcommand)]
enum ReportCommand {
    /// reports/allocation.md: every allocator on the standard saturating demands.
    Allocation {
        #[command(flatten)]
        config: ConfigArg,
        /// Output directory.
        #[arg(long, default_value = "reports")]
        out: PathBuf,
    },
    /// reports/verification/: falsification trials of every method, the lowest
    /// robustness, shrunk counterexamples and the statistical bound, per law.
    Verification(verify_cmd::ReportArgs),
    /// reports/tuning/: tune each law for each motor lag, and judge the tuned
    /// gains beside the input's on held-out scenarios, margins, the Monte
    /// Carlo study and the gain-region heatmap.
    Tuning(tune_cmd::ReportArgs),
    /// reports/roa/: the certified levels with their certificates, the sampled
    /// estimate, slices and the levels across the gains.
    Roa(roa_cmd::ReportArgs),
}

fn parse_torque(s: &str) -> Result<[f64; 3], String> {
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

/// The laws asked for, each once, in the order given.
fn distinct_laws(laws: &[LawKind]) -> Result<Vec<LawKind>> {
    let mut out: Vec<LawKind> = Vec::new();
    for &l in laws {
        if !out.contains(&l) {
            out.push(l);
        }
    }
    if out.is_empty() {
        bail!("--laws is empty: give paper, corrected, lag-aware or several");
    }
    Ok(out)
}

fn simulate(config: &ConfigArg, flight: &FlightArgs, run: &RunArgs, out: Option<&Path>) -> Result<()> {
    let (sc, mut sim) = run.build(config, flight)?;
    // A replayable scenario's requirements are judged on this same run.
    let replay = match (&run.scenario, &sc.source().replay) {
        (Some(_), Some(r)) => Some(SpecSet::from_requirements(
            &format!("{} [replay]", sc.origin()),
            r.requirement.iter().map(|q| (q.name.clone(), q.formula.clone(), String::new())),
        )?),
        _ => None,
    };
    let mut mon = replay.as_ref().map(|specs| Monitor::new(specs.formulas(), SignalContext::of(&sim), sim.dt()));
    let n = sim.n_rotors();
    let mut writer = match out {
        Some(p) => {
            let mut inputs = config.inputs();
            inputs.extend(run.scenario.as_deref());
            Some(TraceWriter::new(open_output(p, &inputs)?, n))
        }
        None => None,
    };
    let (mut peak_phi, mut peak_t, mut saturated, mut steps) = (0.0_f64, 0.0, 0u64, 0u64);
    let mut io_err = None;
    let start = Instant::now();
    let result = sim.run(|s| {
        if s.phi > peak_phi {
            peak_phi = s.phi;
            peak_t = s.t;
        }
        saturated += u64::from(s.saturated);
        steps += 1;
        if let Some(m) = mon.as_mut() {
            m.push(s);
        }
        if let Some(w) = writer.as_mut()
            && io_err.is_none()
            && let Err(e) = w.write(s)
        {
            io_err = Some(e);
        }
    });
    let wall = start.elapsed();
    if let Some(e) = io_err {
        return Err(e).context("writing the trace");
    }
    // The trace is kept even when the run diverged: it is what a replay is for.
    if let Some(w) = writer {
        w.into_inner().context("writing the trace")?.commit()?;
    }
    let diverged = matches!(result, Err(quadstep::sim::SimError::Diverged { .. }));
    if let (Err(e), Some(p)) = (&result, out)
        && !(diverged && mon.is_some())
    {
        bail!("{e}; the trace up to there is in {}", p.display());
    }
    // A counterexample may be a divergence: its replay is judged on the samples up to there.
    match &result {
        Err(e) if diverged && mon.is_some() => say!("{} | run stopped: {e}", run.describe(&sc)),
        _ => {
            result?;
            say!("{}", run.describe(&sc));
        }
    }
    say!("peak Phi              {:.3} deg at t = {:.3} s", peak_phi.to_degrees(), peak_t);
    say!("final distance to P5  {:.4} m", sim.distance_to_end());
    say!("steps saturated       {saturated} of {steps}");
    say!(
        "wall time             {:.3} s ({:.1} simulated s, {:.0} ns per control step)",
        wall.as_secs_f64(),
        steps as f64 * sim.dt(),
        wall.as_nanos() as f64 / steps.max(1) as f64
    );
    if let Some(p) = out {
        say!("trace                 {} ({steps} rows)", p.display());
    }
    if let (Some(specs), Some(m), Some(r)) = (&replay, &mon, &sc.source().replay) {
        let mut differ = 0;
        say!("{:<18}  {:>22}  {:>22}  replay", "requirement", "recorded robustness", "replayed robustness");
        for ((q, rec), f) in specs.requirements.iter().zip(&r.requirement).zip(specs.formulas()) {
            let rho = m.robustness(f);
            let same = rho.to_bits() == rec.robustness.to_bits() || (rho.is_nan() && rec.robustness.is_nan());
            differ += usize::from(!same);
            say!(
                "{:<18}  {:>22.15e}  {:>22.15e}  {}",
                q.name,
                rec.robustness,
                rho,
                if same { "identical" } else { "DIFFERS" }
            );
        }
        if differ > 0 {
            bail!("{differ} of {} requirements replayed to a different robustness", specs.requirements.len());
        }
        say!("replayed bit for bit: every robustness identical to the recorded one");
    }
    Ok(())
}

fn monitor(config: &ConfigArg, flight: &FlightArgs, spec: &SpecArg, run: &RunArgs) -> Result<()> {
    let specs = spec.load()?;
    let (sc, mut sim) = run.build(config, flight)?;
    specs.check_rotors(sim.n_rotors())?;
    // A replayable scenario's own [replay] is checked first, as simulate checks it: its record must replay.
    if run.scenario.is_some() && sc.source().replay.is_some() {
        let replayed = quadstep::study::verify::replay(&sc)?;
        let bad: Vec<String> = replayed
            .iter()
            .filter(|r| !r.identical())
            .map(|r| format!("{} (recorded {}, replayed {})", r.name, r.recorded, r.replayed))
            .collect();
        if !bad.is_empty() {
            bail!(
                "{}: {} of {} requirements replayed to a different robustness: {} (the file was edited, or made by another build)",
                sc.origin(),
                bad.len(),
                replayed.len(),
                bad.join(", ")
            );
        }
    }
    let mut m = Monitor::new(specs.formulas(), SignalContext::of(&sim), sim.dt());
    m.reserve(usize::try_from(sim.steps_total()).unwrap_or(0).min(1 << 24));
    let start = Instant::now();
    let result = sim.run(|s| m.push(s));
    let run_wall = start.elapsed();
    say!(
        "{} | {} samples over {:.3} s{}",
        run.describe(&sc),
        m.len(),
        m.len() as f64 * sim.dt(),
        match &result {
            Ok(_) => String::new(),
            Err(e) => format!(" | run stopped: {e} (requirements judged on the samples up to there)"),
        }
    );
    let width = specs.requirements.iter().map(|r| r.name.len()).max().unwrap_or(4).max(11);
    say!("{:<width$}  {:>12}  verdict    formula", "requirement", "robustness");
    let start = Instant::now();
    let mut violated = 0;
    for r in &specs.requirements {
        let rho = m.robustness(&r.formula);
        let verdict = if rho > 0.0 {
            "met"
        } else if rho < 0.0 {
            violated += 1;
            "VIOLATED"
        } else {
            "boundary"
        };
        say!("{:<width$}  {:>12}  {verdict:<9}  {}", r.name, robustness_text(rho), r.text);
    }
    say!(
        "{violated} of {} requirements violated ({}); run {:.3} s, robustness {:.3} ms",
        specs.requirements.len(),
        specs.origin,
        run_wall.as_secs_f64(),
        start.elapsed().as_secs_f64() * 1e3
    );
    Ok(())
}

fn allocate(config: &ConfigArg, thrust: f64, torque: [f64; 3], kind: AllocatorKind, json: bool) -> Result<()> {
    let sc = config.load()?;
    let v = sc.vehicle();
    let a = sc.allocation();
    let mut alloc = Allocator::new(kind, &v.geometry, a.weights, a.regularization, v.speed_min, v.speed_max)?;
    let d = Wrench::new(thrust, torque[0], torque[1], torque[2]);
    let r = alloc.allocate(&d)?;
    let n = v.geometry.len();
    // Rotor numbers (1-based) set in a bit mask.
    let rotors = |mask: u8| -> Vec<usize> { (0..n).filter(|i| mask & (1 << i) != 0).map(|i| i + 1).collect() };
    // `+ 0.0` turns -0.0 into 0.0: a rotor at rest prints as 0, not -0.
    let rpm: Vec<f64> = (0..n).map(|i| r.speeds[i] * RAD_S_TO_RPM + 0.0).collect();
    let thrusts: Vec<f64> = (0..n).map(|i| v.geometry.rotors()[i].k_f * r.u[i] + 0.0).collect();
    if json {
        let obj = serde_json::json!({
            "allocator": kind.name(),
            "demand": {"thrust": d[0], "torque": [d[1], d[2], d[3]]},
            "rotor_speed_rpm": rpm,
            "rotor_thrust_n": thrusts,
            "achieved": {"thrust": r.wrench[0], "torque": [r.wrench[1], r.wrench[2], r.wrench[3]]},
            "status": r.status,
            "rotors_at_min": rotors(r.rotors_at_min),
            "rotors_at_max": rotors(r.rotors_at_max),
        });
        say!("{}", serde_json::to_string_pretty(&obj)?);
        return Ok(());
    }
    say!("allocator {}", kind.name());
    say!("rotor  speed (rpm)  thrust (N)");
    for i in 0..n {
        say!("{:>5}  {:>11.1}  {:>10.4}", i + 1, rpm[i], thrusts[i]);
    }
    say!("axis      demanded      achieved");
    for (k, name) in ["f (N)", "tau_x (N m)", "tau_y (N m)", "tau_z (N m)"].iter().enumerate() {
        say!("{name:<12} {:>11.6}  {:>11.6}", d[k] + 0.0, r.wrench[k] + 0.0);
    }
    match r.status {
        AllocStatus::Exact => say!("status    exact"),
        AllocStatus::Saturated { axes } => say!("status    saturated (gave way: {})", axes),
    }
    let list = |m: u8| rotors(m).iter().map(|i| i.to_string()).collect::<Vec<_>>().join(",");
    if r.rotors_at_limit != 0 {
        say!("rotors    at min: [{}], at max: [{}]", list(r.rotors_at_min), list(r.rotors_at_max));
    }
    Ok(())
}

/// The command line this process was run with, each argument quoted for a
/// POSIX shell where it needs it, so it can be pasted to run again.
fn command_line() -> String {
    let quote = |a: String| {
        let plain = !a.is_empty() && a.chars().all(|c| c.is_ascii_alphanumeric() || "_./:=,+-@%".contains(c));
        if plain { a } else { format!("'{}'", a.replace('\'', "'\\''")) }
    };
    let args: Vec<String> = std::env::args().skip(1).map(quote).collect();
    format!("quadstep {}", args.join(" "))
}

fn progress_bar(quiet: bool, total: u64, template: &str) -> indicatif::ProgressBar {
    let bar = if quiet { indicatif::ProgressBar::hidden() } else { indicatif::ProgressBar::new(total) };
    bar.set_style(
        indicatif::ProgressStyle::with_template(template)
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar
}

/// The thread pool of a study command.
fn start_threads(threads: Option<usize>) -> Result<()> {
    if let Some(t) = threads {
        if !(1..=MAX_THREADS).contains(&t) {
            bail!("--threads = {t} is not allowed: 1 to {MAX_THREADS} (more threads than cores only adds stacks)");
        }
        rayon::ThreadPoolBuilder::new().num_threads(t).build_global().context("starting the thread pool")?;
    }
    Ok(())
}

struct MonteCarloArgs<'a> {
    config: &'a ConfigArg,
    runs: Option<usize>,
    laws: &'a [LawKind],
    out: Option<&'a Path>,
    shard: Option<Shard>,
    study: &'a StudyArgs,
}

fn monte_carlo_cmd(a: MonteCarloArgs) -> Result<()> {
    start_threads(a.study.threads)?;
    let laws = distinct_laws(a.laws)?;
    let mut base = a.config.load()?;
    if let Some(r) = a.runs {
        base = base.with(&[Override::Runs(r)])?;
    }
    let shard = a.shard.unwrap_or(Shard::ALL);
    let default_out = Path::new(if a.shard.is_some() { "shards" } else { "reports/monte-carlo" });
    let out = a.out.unwrap_or(default_out);
    let inputs = a.config.inputs();
    let jobs = base.mission().speeds.len() * base.monte_carlo().runs;
    if shard.count > jobs {
        bail!(
            "--shard {}/{} is not allowed: this study has {jobs} runs, so at most {jobs} shards",
            shard.index + 1,
            shard.count
        );
    }
    let mut log = Vec::new();
    // The destination is checked (and locked, or its files opened) before the first run.
    enum Destination {
        Report(ReportDir),
        Shards(Vec<AtomicFile>),
    }
    let destination = if a.shard.is_some() {
        if std::fs::symlink_metadata(out).is_ok_and(|m| m.file_type().is_symlink()) {
            bail!("{} is a symbolic link: refusing to write through it (give the real path)", out.display());
        }
        std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
        let files = laws
            .iter()
            .map(|l| AtomicFile::create(&out.join(shard.file_name(l.name())), &inputs))
            .collect::<Result<Vec<_>, _>>()?;
        Destination::Shards(files)
    } else {
        Destination::Report(ReportDir::prepare(out, &inputs)?)
    };
    let mut results = Vec::new();
    for &law in &laws {
        let sc = base.with(&[Override::Law(law)])?;
        let total = (0..sc.mission().speeds.len() * sc.monte_carlo().runs).filter(|j| shard.owns(*j)).count();
        let bar = progress_bar(
            a.study.quiet,
            total as u64,
            "{prefix:>10} [{bar:40}] {pos}/{len} runs {elapsed_precise} eta {eta}",
        );
        bar.set_prefix(law.name());
        let result = monte_carlo(&sc, shard, &|| bar.inc(1))?;
        bar.finish_and_clear();
        log.push(format!(
            "{:>9} law: {} runs, {} diverged, {} control steps in {:.2} s wall ({:.2} M steps/s, {} threads)",
            law.name(),
            result.runs.len(),
            result.runs.iter().filter(|r| r.outcome != RunOutcome::Completed).count(),
            result.steps,
            result.wall_seconds,
            result.steps as f64 / result.wall_seconds / 1e6,
            rayon::current_num_threads()
        ));
        for (si, speed) in sc.mission().speeds.iter().enumerate() {
            let s = quadstep::study::summary::summarise(&result, si);
            if s.runs == 0 {
                log.push(format!("           v = {speed} m/s: no runs in this shard"));
                continue;
            }
            log.push(format!(
                "           v = {speed} m/s: peak Phi {:.2} +- {:.2} deg (max {:.2}), RMS path dev {:.4} m, max dev {:.4} m, reached P5 {}/{}",
                s.peak_phi.0,
                s.peak_phi.1,
                s.peak_phi_max,
                s.rms_dev,
                s.max_dev,
                s.reached,
                s.runs
            ));
        }
        results.push((sc, result));
    }
    // Outputs first, then the summary: a failing stdout cannot cost the results.
    let mut written = Vec::new();
    match destination {
        Destination::Shards(files) => {
            for ((_, r), mut file) in results.iter().zip(files) {
                serde_json::to_writer(&mut file, r).context("writing the shard result")?;
                file.commit()?;
                written.push(format!("shard result: {}", out.join(shard.file_name(&r.law)).display()));
            }
        }
        Destination::Report(dir) => {
            let rs: Vec<StudyResult> = results.into_iter().map(|(_, r)| r).collect();
            // With the corrected law among the laws: where the motor lag bites.
            let lag = if laws.contains(&LawKind::Corrected) {
                let bar = progress_bar(a.study.quiet, 0, "{prefix:>10} {pos} runs {elapsed_precise}");
                bar.set_prefix("lag study");
                let l = quadstep::study::lag::lag_study(&base, &laws, &|| bar.inc(1))?;
                bar.finish_and_clear();
                log.push(format!(
                    "lag study: the corrected law at {} m/s degrades at tau_m = {}; {} laws flown there",
                    l.speed,
                    l.degraded_at.map_or("- (not in 20-200 ms)".to_string(), |t| format!("{:.0} ms", t * 1000.0)),
                    l.results.len()
                ));
                Some(l)
            } else {
                None
            };
            dir.commit(&quadstep::report::monte_carlo::render_with_lag(&base, &rs, lag.as_ref(), &command_line())?)
                .with_context(|| format!("writing the report into {}", out.display()))?;
            written.push(format!("report: {}", out.join("README.md").display()));
        }
    }
    for line in log.iter().chain(&written) {
        say!("{line}");
    }
    Ok(())
}

/// Motor time constants (s) the lag-aware law is made for in the gain-region
/// report's sensitivity table, and the true/assumed ratios flown.
const MISMATCH_ASSUMED: [f64; 2] = [0.02, 0.05];
/// See [`MISMATCH_ASSUMED`].
const MISMATCH_RATIOS: [f64; 5] = [0.5, 0.75, 1.0, 1.5, 2.0];

fn gain_region_cmd(config: &ConfigArg, laws: &[LawKind], out: &Path, study: &StudyArgs) -> Result<()> {
    start_threads(study.threads)?;
    let laws = distinct_laws(laws)?;
    let sc = config.load()?;
    let dir = ReportDir::prepare(out, &config.inputs())?;
    let g = sc.gain_region();
    let cells = g.k5_points * g.k6_points;
    // With the lag-aware law: its sensitivity to a wrong tau_m, the law made
    // for each assumed value while the plant's is 0.5x to 2x it.
    let mismatched: Vec<(f64, f64)> = if laws.contains(&LawKind::LagAware) {
        MISMATCH_ASSUMED.iter().flat_map(|&a| MISMATCH_RATIOS.iter().map(move |&r| (a, a * r))).collect()
    } else {
        Vec::new()
    };
    let total = (cells * (g.tau_m.len() * laws.len() + 2 * mismatched.len())) as u64;
    let bar = progress_bar(study.quiet, total, "gain region [{bar:40}] {pos}/{len} cells {elapsed_precise} eta {eta}");
    let start = Instant::now();
    let mut sweeps = Vec::new();
    for &tau in &g.tau_m {
        for law in &laws {
            sweeps.push(quadstep::study::gain_region::sweep(&sc, law, tau, &|| bar.inc(1))?);
        }
    }
    // A sensitivity sweep whose law, plant lag and assumed lag equal a sweep
    // already flown is the same computation (same inputs, deterministic):
    // reuse it (6 of the 20 at the defaults) instead of flying it again.
    let mut mismatch: Vec<quadstep::study::gain_region::Sweep> = Vec::new();
    let mut reused = 0usize;
    for &(assumed, truth) in &mismatched {
        use quadstep::study::gain_region::{Sweep, sweep_mismatched};
        for (law, assumed) in [(LawKind::LagAware, assumed), (LawKind::Corrected, truth)] {
            let same = |s: &&Sweep| s.law == law.name() && s.tau_m == truth && s.assumed_tau_m == assumed;
            let done = sweeps.iter().chain(mismatch.iter()).find(same).cloned();
            let s = match done {
                Some(s) => {
                    reused += 1;
                    bar.inc(cells as u64);
                    s
                }
                None => sweep_mismatched(&sc, &law, assumed, truth, &|| bar.inc(1))?,
            };
            mismatch.push(s);
        }
    }
    bar.finish_and_clear();
    let wall = start.elapsed().as_secs_f64();
    let mut margins = Vec::new();
    for law in &laws {
        for &tau in &g.tau_m {
            margins.push((law.name().to_string(), tau, quadstep::study::gain_region::scenario_margins(&sc, *law, tau)));
        }
    }
    dir.commit(&quadstep::report::gain_region::render(&sc, &sweeps, &mismatch, &margins, wall, &command_line())?)
        .with_context(|| format!("writing the report into {}", out.display()))?;
    for s in &sweeps {
        let all = s.cells.iter().filter(|c| c.converged == c.total).count();
        let lin = s.cells.iter().filter(|c| c.linear_stable).count();
        say!(
            "{:>9} law, tau_m = {:>4.0} ms: every IC converged in {all}/{} cells; linearly stable {lin}/{}",
            s.law,
            s.tau_m * 1000.0,
            s.cells.len(),
            s.cells.len()
        );
    }
    say!(
        "{} cells x {} initial conditions in {wall:.1} s wall ({} threads)",
        total,
        g.initial_conditions,
        rayon::current_num_threads()
    );
    if reused > 0 {
        say!("{reused} sensitivity sweeps repeat a sweep already flown: reused, not flown again");
    }
    say!("report: {}", out.join("README.md").display());
    Ok(())
}

/// Read one shard result file (size-capped) and check it against the study it names.
fn read_shard(f: &Path, base: &Scenario) -> Result<StudyResult> {
    use std::io::Read as _;
    let file = File::open(f).with_context(|| format!("cannot read {}", f.display()))?;
    let mut text = String::new();
    file.take(MAX_SHARD_BYTES + 1).read_to_string(&mut text).with_context(|| format!("cannot read {}", f.display()))?;
    if text.len() as u64 > MAX_SHARD_BYTES {
        bail!("{} is larger than {MAX_SHARD_BYTES} bytes: not a shard result", f.display());
    }
    let r: StudyResult =
        serde_json::from_str(&text).with_context(|| format!("{} is not a monte-carlo shard result", f.display()))?;
    let law: LawKind = r.law.parse().map_err(|e: String| {
        anyhow::anyhow!("{}: {e}: shards of a user's own law are merged with the library", f.display())
    })?;
    let sc = base
        .with(&[Override::Law(law), Override::Runs(r.runs_per_speed)])
        .with_context(|| format!("{}: runs_per_speed", f.display()))?;
    if sc.config_hash() != r.config_hash {
        bail!(
            "{}: {} law shards were run with configuration {} but {} hashes to {}",
            f.display(),
            r.law,
            r.config_hash,
            base.origin(),
            sc.config_hash()
        );
    }
    r.check_shard(&sc).with_context(|| format!("{} is damaged or does not belong to this study", f.display()))?;
    Ok(r)
}

fn merge_cmd(files: &[PathBuf], config: &ConfigArg, out: &Path, audit: usize) -> Result<()> {
    if audit > verify_cmd::MAX_AUDIT {
        bail!("--audit {audit} is not allowed: 0 to {} runs per shard", verify_cmd::MAX_AUDIT);
    }
    let base = config.load()?;
    let mut inputs = config.inputs();
    inputs.extend(files.iter().map(PathBuf::as_path));
    let dir = ReportDir::prepare(out, &inputs)?;
    let parts = files.iter().map(|f| read_shard(f, &base)).collect::<Result<Vec<_>>>()?;
    // Runs picked at random in each shard are flown again: a record is believed only as far as a flight confirms.
    let mut audited = 0;
    for (f, r) in files.iter().zip(&parts) {
        let law: LawKind = r.law.parse().map_err(|e: String| anyhow::anyhow!("{}: {e}", f.display()))?;
        let sc = base.with(&[Override::Law(law), Override::Runs(r.runs_per_speed)])?;
        if audit > 0 && audit >= r.runs.len() {
            // The audit covers the whole shard: fly it again and compare everything, bins and paths included.
            let shard = Shard { index: r.shards.first().copied().unwrap_or(0), count: r.shard_count };
            let again = monte_carlo(&sc, shard, &|| {})?;
            if !again.same_statistics(r) {
                bail!(
                    "{}: refused: the shard does not replay: flown again, its runs, bins (Figure 5) or paths (Figure 6) differ from the file's",
                    f.display()
                );
            }
            audited += r.runs.len();
            continue;
        }
        for k in verify_cmd::pick_at_random(audit, r.runs.len()) {
            let rec = &r.runs[k];
            let path = r.paths.iter().find(|p| p.speed_index == rec.speed_index && p.run == rec.run);
            quadstep::study::monte_carlo::audit_run(&sc, rec, path)
                .with_context(|| format!("{}: refused", f.display()))?;
            audited += 1;
        }
    }
    let merged = StudyResult::merge_studies(parts)?;
    if let Some(r) = merged.iter().find(|r| r.runs_per_speed != merged[0].runs_per_speed) {
        bail!(
            "the {} law's shards have {} runs per speed and the {} law's {}: one report compares laws on the same runs",
            merged[0].law,
            merged[0].runs_per_speed,
            r.law,
            r.runs_per_speed
        );
    }
    let mut scenario = None;
    for r in &merged {
        say!("{} law: merged {} shards, {} runs", r.law, r.shard_count, r.runs.len());
        if scenario.is_none() {
            scenario = Some(base.with(&[Override::Runs(r.runs_per_speed)])?);
        }
    }
    let sc = scenario.context("no shard files given")?;
    dir.commit(&quadstep::report::monte_carlo::render(&sc, &merged, &command_line())?)
        .with_context(|| format!("writing the report into {}", out.display()))?;
    say!("{audited} runs picked at random flown again and matched their records to the bit");
    say!("report: {}", out.join("README.md").display());
    Ok(())
}

/// Print `text` (`what`, a built-in file), or write it to a new file at
/// `out` (`-` prints; an existing file is not overwritten).
fn print_or_create(text: &str, what: &str, out: Option<&Path>) -> Result<()> {
    match out {
        None => match std::io::stdout().write_all(text.as_bytes()) {
            Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => {
                return Err(e).context("writing to standard output");
            }
            _ => {}
        },
        Some(p) if quadstep::report::output::is_stdout(p) => return print_or_create(text, what, None),
        Some(p) if quadstep::report::output::is_null_device(p) => {}
        Some(p) => {
            if let Some(dir) = p.parent().filter(|d| !d.as_os_str().is_empty()) {
                std::fs::create_dir_all(dir)
                    .with_context(|| format!("cannot create the directory {}", dir.display()))?;
            }
            let mut f = std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(p)
                .with_context(|| format!("cannot create {} (an existing file is not overwritten)", p.display()))?;
            f.write_all(text.as_bytes()).with_context(|| format!("writing {}", p.display()))?;
            say!("wrote {what} to {}", p.display());
        }
    }
    Ok(())
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::MonteCarlo { config, runs, laws, out, shard, study } => monte_carlo_cmd(MonteCarloArgs {
            config: &config,
            runs,
            laws: &laws,
            out: out.as_deref(),
            shard,
            study: &study,
        }),
        Command::Merge { files, config, out, audit } => merge_cmd(&files, &config, &out, audit),
        Command::GainRegion { config, laws, out, study } => gain_region_cmd(&config, &laws, &out, &study),
        Command::Report(ReportCommand::Allocation { config, out }) => {
            let sc = config.load()?;
            // reports/ holds other reports too: each file is replaced atomically on its own.
            let st = quadstep::study::allocation::study(&sc)?;
            for file in quadstep::report::allocation::render(&sc, &st, &command_line())? {
                write_file(&out, &file, &config.inputs())?;
            }
            say!("report: {}", out.join("allocation.md").display());
            Ok(())
        }
        Command::Report(ReportCommand::Verification(a)) => verify_cmd::report_verification(&a),
        Command::Report(ReportCommand::Tuning(a)) => tune_cmd::report_tuning(&a),
        Command::Simulate { config, flight, run, out } => simulate(&config, &flight, &run, out.as_deref()),
        Command::Verify(a) => verify_cmd::verify(&a),
        Command::Tune(a) => tune_cmd::tune(&a),
        Command::Roa(a) => roa_cmd::roa(&a),
        Command::Report(ReportCommand::Roa(a)) => roa_cmd::report_roa(&a),
        Command::VerifyMerge { files, config, spec, confidence, cex, shrink_steps, audit } => {
            verify_cmd::verify_merge(&files, &config, &spec, confidence, &cex, shrink_steps, audit)
        }
        Command::Monitor { config, flight, spec, run } => monitor(&config, &flight, &spec, &run),
        Command::Allocate { config, thrust, torque, allocator, json } => {
            allocate(&config, thrust, torque, allocator, json)
        }
        Command::Config { out } => print_or_create(PAPER_TOML, "the paper scenario", out.as_deref()),
        Command::Spec { out } => {
            print_or_create(quadstep::spec::PAPER_SPEC, "the paper specification set", out.as_deref())
        }
    }
}

fn main() -> ExitCode {
    // A bad command line is a bad input like any other: exit 1 (clap's own is 2), help and version 0.
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            return if e.use_stderr() { ExitCode::FAILURE } else { ExitCode::SUCCESS };
        }
    };
    let result = run(cli).and_then(|()| match std::io::stdout().flush() {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(e).context("writing to standard output"),
        _ => Ok(()),
    });
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", short_numbers(&format!("{e:#}")));
            ExitCode::FAILURE
        }
    }
}
