//! The quadstep command line. Exit status: 0 success (help and version
//! included), 1 any error, bad command-line syntax too (printed once with
//! its chain of causes).
//!
//! Every command runs the built-in paper scenario unless `--config` names a
//! file; `quadstep config` prints the built-in one to start from. Each
//! command is a module here that parses its arguments, runs a campaign of
//! [`quadstep::study`], renders it with [`quadstep::report`] and writes the
//! files; the arguments several share are in `args`, the terminal in `console`.
#![forbid(unsafe_code)]

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use quadstep::allocation::AllocatorKind;
use quadstep::control::LawKind;
use quadstep::output::write_file;
use quadstep::params::PAPER_TOML;

#[macro_use]
mod console;
mod allocate_cmd;
mod args;
mod comparison_cmd;
mod flight_cmd;
mod gain_region_cmd;
mod monte_carlo_cmd;
mod roa_cmd;
mod tune_cmd;
mod verify_cmd;

use args::{ConfigArg, FlightArgs, RunArgs, SpecArg, StudyArgs, parse_torque};
use console::{command_line, open_output, print_or_create, progress_bar, short_numbers, start_threads};

#[derive(Parser)]
#[command(name = "quadstep", version, about = "Quadrotor quaternion-backstepping workbench")]
struct Cli {
    #[command(subcommand)]
    command: Command,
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
    MonteCarlo(monte_carlo_cmd::MonteCarloArgs),
    /// Merge shard results of `monte-carlo --shard` into one study and write its report.
    Merge(monte_carlo_cmd::MergeArgs),
    /// Sweep (k5, k6) for each motor time constant and law; heatmaps and summary.
    GainRegion(gain_region_cmd::GainRegionArgs),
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
    /// Write one law with the scenario's gains as source for firmware, with
    /// the position loop and the vehicle's allocator: C99 (one header and
    /// one source file, float or double by QS_REAL; every built-in law) or
    /// a no_std Rust crate over f32/f64 (every built-in law). README,
    /// "Deploying a law".
    Export {
        #[command(flatten)]
        config: ConfigArg,
        /// The law (default: the scenario's attitude_control.law).
        #[arg(long, value_enum)]
        law: Option<LawKind>,
        /// The language.
        #[arg(long, value_enum)]
        lang: quadstep::export::Language,
        /// A new directory to write into (an existing one is refused).
        #[arg(long)]
        out: PathBuf,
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
    /// reports/comparison/: every law with its tuned gains (and the
    /// backstepping laws with the hand gains) on the same work: the Monte
    /// Carlo study, falsification and the statistical bound, margins, the
    /// control step's cost, the certified level, peak Phi against the lag.
    Comparison(comparison_cmd::ReportArgs),
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::MonteCarlo(a) => monte_carlo_cmd::monte_carlo(&a),
        Command::Merge(a) => monte_carlo_cmd::merge(&a),
        Command::GainRegion(a) => gain_region_cmd::gain_region(&a),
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
        Command::Simulate { config, flight, run, out } => flight_cmd::simulate(&config, &flight, &run, out.as_deref()),
        Command::Verify(a) => verify_cmd::verify(&a),
        Command::Tune(a) => tune_cmd::tune(&a),
        Command::Roa(a) => roa_cmd::roa(&a),
        Command::Report(ReportCommand::Roa(a)) => roa_cmd::report_roa(&a),
        Command::Report(ReportCommand::Comparison(a)) => comparison_cmd::report_comparison(&a),
        Command::VerifyMerge { files, config, spec, confidence, cex, shrink_steps, audit } => {
            verify_cmd::verify_merge(&files, &config, &spec, confidence, &cex, shrink_steps, audit)
        }
        Command::Monitor { config, flight, spec, run } => flight_cmd::monitor(&config, &flight, &spec, &run),
        Command::Allocate { config, thrust, torque, allocator, json } => {
            allocate_cmd::allocate(&config, thrust, torque, allocator, json)
        }
        Command::Export { config, law, lang, out } => {
            let sc = config.load()?;
            let law = law.unwrap_or(sc.attitude().law);
            // Everything is checked before anything is written.
            // The command recorded in the files names what they depend on
            // (the law and the scenario), not where they were written.
            let config_arg = config.config.as_ref().map(|c| format!(" --config {}", c.display())).unwrap_or_default();
            let command = format!("quadstep export --law {}{config_arg} --lang {}", law.name(), lang.name());
            let files = quadstep::export::export(&sc, law, lang, &command)?;
            let dir = quadstep::output::NewDir::prepare(&out, &config.inputs())?;
            let path = dir.path().to_path_buf();
            dir.commit(&files)?;
            for f in &files {
                say!("wrote {}", path.join(&f.name).display());
            }
            Ok(())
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
