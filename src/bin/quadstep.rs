//! The quadstep command line. Exit status: 0 success, 1 any error (printed
//! once with its chain of causes), 2 bad command-line syntax (from clap).
#![forbid(unsafe_code)]

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};
use quadstep::allocation::{AllocStatus, Allocator, AllocatorKind, Wrench};
use quadstep::params::{LawKind, RPM_TO_RAD_S, Scenario};
use quadstep::sim::{Simulator, trace};
use quadstep::study::{Shard, StudyResult, monte_carlo};

/// `println!` that ignores a closed stdout (e.g. piped into `head`) instead of panicking.
macro_rules! say {
    ($($arg:tt)*) => {{
        let _ = writeln!(std::io::stdout(), $($arg)*);
    }};
}

#[derive(Parser)]
#[command(name = "quadstep", version, about = "Quadrotor quaternion-backstepping workbench")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// Choices shared by the commands that fly the vehicle.
#[derive(clap::Args, Clone)]
struct FlightArgs {
    /// Scenario file.
    #[arg(long, default_value = "configs/paper.toml")]
    config: PathBuf,
    /// Attitude law: paper (eq. 33 verbatim) or corrected.
    #[arg(long, value_parser = parse_law)]
    law: Option<LawKind>,
    /// Heading psi in degrees (overrides the config).
    #[arg(long, allow_hyphen_values = true)]
    psi: Option<f64>,
    /// Allocator: exact, clarabel, clip or px4.
    #[arg(long, value_parser = parse_allocator)]
    allocator: Option<AllocatorKind>,
}

#[derive(Subcommand)]
enum Command {
    /// Fly the paper's mission once and write a CSV trace.
    Simulate {
        #[command(flatten)]
        flight: FlightArgs,
        /// Reference speed along the path (m/s).
        #[arg(long, default_value_t = 1.0, allow_hyphen_values = true)]
        speed: f64,
        /// Seed of the run (model error, sensor bias and noise, disturbances).
        #[arg(long, default_value_t = 7)]
        seed: u64,
        /// Turn off model error, sensor errors and disturbances.
        #[arg(long)]
        ideal: bool,
        /// CSV output (one row per control step).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// The paper's Monte Carlo study (the main job): runs per speed, both laws
    /// on the same seeds, report with Figures 5 and 6.
    MonteCarlo {
        /// Scenario file.
        #[arg(long, default_value = "configs/paper.toml")]
        config: PathBuf,
        /// Runs per speed (overrides monte_carlo.runs).
        #[arg(long)]
        runs: Option<usize>,
        /// Attitude laws, comma separated: paper, corrected.
        #[arg(long, value_delimiter = ',', value_parser = parse_law, default_value = "paper,corrected")]
        laws: Vec<LawKind>,
        /// Output directory of the report (or of the shard files with --shard).
        #[arg(long, default_value = "reports/monte-carlo")]
        out: PathBuf,
        /// Run only shard i of N (1-based, i/N) and write its result as JSON for `quadstep merge`.
        #[arg(long, value_parser = Shard::parse)]
        shard: Option<Shard>,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
    },
    /// Merge shard results of `monte-carlo --shard` into one study and write its report.
    Merge {
        /// Shard JSON files (all shards of one study, any law).
        #[arg(required = true)]
        files: Vec<PathBuf>,
        /// Scenario file the shards were run with (checked by hash).
        #[arg(long, default_value = "configs/paper.toml")]
        config: PathBuf,
        /// Output directory of the report.
        #[arg(long, default_value = "reports/monte-carlo")]
        out: PathBuf,
    },
    /// Sweep (k5, k6) for each motor time constant and law; heatmaps and summary.
    GainRegion {
        /// Scenario file (its [gain_region] table sets the grid).
        #[arg(long, default_value = "configs/paper.toml")]
        config: PathBuf,
        /// Attitude laws, comma separated.
        #[arg(long, value_delimiter = ',', value_parser = parse_law, default_value = "paper,corrected")]
        laws: Vec<LawKind>,
        /// Output directory.
        #[arg(long, default_value = "reports/gain-region")]
        out: PathBuf,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
    },
    /// Regenerate a report that needs no simulation.
    Report {
        /// Which report: allocation.
        #[arg(value_parser = ["allocation"])]
        which: String,
        /// Scenario file.
        #[arg(long, default_value = "configs/paper.toml")]
        config: PathBuf,
        /// Output directory.
        #[arg(long, default_value = "reports")]
        out: PathBuf,
    },
    /// Allocate one demand to rotor speeds.
    Allocate {
        /// Scenario file (geometry, limits, weights).
        #[arg(long, default_value = "configs/paper.toml")]
        config: PathBuf,
        /// Total thrust (N).
        #[arg(long, allow_hyphen_values = true)]
        thrust: f64,
        /// Body torque tau_x,tau_y,tau_z (N m).
        #[arg(long, allow_hyphen_values = true, value_parser = parse_torque)]
        torque: [f64; 3],
        /// Allocator: exact, clarabel, clip or px4.
        #[arg(long, value_parser = parse_allocator, default_value = "exact")]
        allocator: AllocatorKind,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
}

fn parse_law(s: &str) -> Result<LawKind, String> {
    s.parse()
}

fn parse_allocator(s: &str) -> Result<AllocatorKind, String> {
    s.parse()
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

fn load(flight: &FlightArgs) -> Result<Scenario> {
    let mut file = quadstep::params::ScenarioFile::read(&flight.config)?;
    if let Some(law) = flight.law {
        file.attitude_control.law = law;
    }
    if let Some(psi) = flight.psi {
        file.position_control.psi_deg = psi;
    }
    if let Some(a) = flight.allocator {
        file.allocation.allocator = a;
    }
    Ok(Scenario::from_parsed(file)?)
}

fn simulate(flight: &FlightArgs, speed: f64, seed: u64, ideal: bool, out: Option<&PathBuf>) -> Result<()> {
    let sc = load(flight)?;
    if !(speed.is_finite() && speed > 0.0 && speed <= 50.0) {
        bail!("--speed = {speed} is not allowed: a reference speed in (0, 50] m/s");
    }
    let unc = if ideal { quadstep::sim::Uncertainty::NONE } else { quadstep::sim::Uncertainty::ALL };
    let mut sim = Simulator::with_uncertainty(&sc, speed, seed, unc)?;
    let n = sim.n_rotors();
    let mut writer = match out {
        Some(p) => {
            let mut w = BufWriter::new(File::create(p).with_context(|| format!("cannot create {}", p.display()))?);
            writeln!(w, "{}", trace::csv_header(n))?;
            Some(w)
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
        if let Some(w) = writer.as_mut()
            && let Err(e) = trace::write_csv_row(w, s, n)
            && io_err.is_none()
        {
            io_err = Some(e);
        }
    });
    let wall = start.elapsed();
    if let Some(e) = io_err {
        return Err(e).context("writing the trace");
    }
    if let Some(mut w) = writer {
        w.flush()?;
    }
    result?;
    say!(
        "law {} | allocator {} | speed {speed} m/s | seed {seed}{}",
        sc.attitude.law.name(),
        sc.allocation.allocator.name(),
        if ideal { " | ideal" } else { "" }
    );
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
    Ok(())
}

fn allocate(config: &Path, thrust: f64, torque: [f64; 3], kind: AllocatorKind, json: bool) -> Result<()> {
    let sc = Scenario::from_file(config)?;
    let v = &sc.vehicle;
    let a = &sc.allocation;
    let mut alloc = Allocator::new(kind, &v.geometry, a.weights, a.regularization, v.speed_min, v.speed_max)?;
    let d = Wrench::new(thrust, torque[0], torque[1], torque[2]);
    let r = alloc.allocate(&d)?;
    let n = v.geometry.len();
    let rpm: Vec<f64> = (0..n).map(|i| r.speeds[i] / RPM_TO_RAD_S).collect();
    let thrusts: Vec<f64> = (0..n).map(|i| v.geometry.rotors()[i].k_f * r.u[i]).collect();
    if json {
        let obj = serde_json::json!({
            "allocator": kind.name(),
            "demand": {"thrust": d[0], "torque": [d[1], d[2], d[3]]},
            "rotor_speed_rpm": rpm,
            "rotor_thrust_n": thrusts,
            "achieved": {"thrust": r.wrench[0], "torque": [r.wrench[1], r.wrench[2], r.wrench[3]]},
            "status": r.status,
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
        say!("{name:<12} {:>11.6}  {:>11.6}", d[k], r.wrench[k]);
    }
    match r.status {
        AllocStatus::Exact => say!("status    exact"),
        AllocStatus::Saturated { axes } => say!("status    saturated (gave way: {})", axes.names()),
    }
    Ok(())
}

fn command_line() -> String {
    let args: Vec<String> = std::env::args().skip(1).collect();
    format!("quadstep {}", args.join(" "))
}

#[allow(clippy::too_many_arguments)]
fn monte_carlo_cmd(
    config: &Path,
    runs: Option<usize>,
    laws: &[LawKind],
    out: &Path,
    shard: Option<Shard>,
    threads: Option<usize>,
    quiet: bool,
) -> Result<()> {
    start_study(threads, laws)?;
    let mut file = quadstep::params::ScenarioFile::read(config)?;
    if let Some(r) = runs {
        file.monte_carlo.runs = r;
    }
    let shard = shard.unwrap_or(Shard::ALL);
    let mut results = Vec::new();
    for &law in laws {
        file.attitude_control.law = law;
        let sc = Scenario::from_parsed(file.clone())?;
        let total = (0..sc.mission.speeds.len() * sc.monte_carlo.runs).filter(|j| shard.owns(*j)).count();
        let bar = if quiet { indicatif::ProgressBar::hidden() } else { indicatif::ProgressBar::new(total as u64) };
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{prefix:>10} [{bar:40}] {pos}/{len} runs {elapsed_precise} eta {eta}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
            .progress_chars("=> "),
        );
        bar.set_prefix(law.name());
        let result = monte_carlo(&sc, shard, &|| bar.inc(1));
        bar.finish_and_clear();
        say!(
            "{:>9} law: {} runs, {} diverged, {} control steps in {:.2} s wall ({:.2} M steps/s, {} threads)",
            law.name(),
            result.runs.len(),
            result.runs.iter().filter(|r| r.outcome != quadstep::study::RunOutcome::Completed).count(),
            result.steps,
            result.wall_seconds,
            result.steps as f64 / result.wall_seconds / 1e6,
            rayon::current_num_threads()
        );
        for (si, speed) in sc.mission.speeds.iter().enumerate() {
            let s = quadstep::report::monte_carlo::summarise(&result, si);
            say!(
                "           v = {speed} m/s: peak Phi {:.2} +- {:.2} deg (max {:.2}), RMS path dev {:.4} m, max dev {:.4} m, reached P5 {}/{}",
                s.peak_phi.0,
                s.peak_phi.1,
                s.peak_phi_max,
                s.rms_dev,
                s.max_dev,
                s.reached,
                s.runs
            );
        }
        results.push((sc, result));
    }
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    if shard != Shard::ALL {
        for (_, r) in &results {
            let path = out.join(format!("shard-{}-of-{}-{}.json", shard.index + 1, shard.count, r.law.name()));
            std::fs::write(&path, serde_json::to_string(r)?).with_context(|| format!("writing {}", path.display()))?;
            say!("shard result: {}", path.display());
        }
        return Ok(());
    }
    let sc = &results[0].0;
    let rs: Vec<StudyResult> = results.iter().map(|(_, r)| r.clone()).collect();
    quadstep::report::monte_carlo::write(out, sc, &rs, &command_line())
        .with_context(|| format!("writing the report into {}", out.display()))?;
    say!("report: {}", out.join("README.md").display());
    Ok(())
}

/// Checks and setup shared by the study commands: the thread pool and the law list.
fn start_study(threads: Option<usize>, laws: &[LawKind]) -> Result<()> {
    if let Some(t) = threads {
        if t == 0 {
            bail!("--threads = 0 is not allowed: at least 1");
        }
        rayon::ThreadPoolBuilder::new().num_threads(t).build_global().context("starting the thread pool")?;
    }
    if laws.is_empty() {
        bail!("--laws is empty: give paper, corrected or both");
    }
    Ok(())
}

fn gain_region_cmd(config: &Path, laws: &[LawKind], out: &Path, threads: Option<usize>, quiet: bool) -> Result<()> {
    start_study(threads, laws)?;
    let sc = Scenario::from_file(config)?;
    let g = &sc.gain_region;
    let cells = g.k5_points * g.k6_points;
    let total = (cells * g.tau_m.len() * laws.len()) as u64;
    let bar = if quiet { indicatif::ProgressBar::hidden() } else { indicatif::ProgressBar::new(total) };
    bar.set_style(
        indicatif::ProgressStyle::with_template("gain region [{bar:40}] {pos}/{len} cells {elapsed_precise} eta {eta}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    let start = Instant::now();
    let mut sweeps = Vec::new();
    for &tau in &g.tau_m {
        for &law in laws {
            sweeps.push(quadstep::study::gain_region::sweep(&sc, law, tau, &|| bar.inc(1)));
        }
    }
    bar.finish_and_clear();
    let wall = start.elapsed().as_secs_f64();
    for s in &sweeps {
        let all = s.cells.iter().filter(|c| c.converged == c.total).count();
        let lin = s.cells.iter().filter(|c| c.linear_stable).count();
        say!(
            "{:>9} law, tau_m = {:>4.0} ms: every IC converged in {all}/{} cells; linearly stable {lin}/{}",
            s.law.name(),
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
    quadstep::report::gain_region::write(out, &sc, &sweeps, wall, &command_line())
        .with_context(|| format!("writing the report into {}", out.display()))?;
    say!("report: {}", out.join("README.md").display());
    Ok(())
}

fn merge_cmd(files: &[PathBuf], config: &Path, out: &Path) -> Result<()> {
    let mut by_law: Vec<(LawKind, Vec<StudyResult>)> = Vec::new();
    for f in files {
        let text = std::fs::read_to_string(f).with_context(|| format!("cannot read {}", f.display()))?;
        let r: StudyResult = serde_json::from_str(&text)
            .with_context(|| format!("{} is not a monte-carlo shard result", f.display()))?;
        match by_law.iter_mut().find(|(l, _)| *l == r.law) {
            Some((_, v)) => v.push(r),
            None => by_law.push((r.law, vec![r])),
        }
    }
    let mut file = quadstep::params::ScenarioFile::read(config)?;
    let mut merged = Vec::new();
    let mut scenario = None;
    for (law, parts) in by_law {
        let r = StudyResult::merge(parts)?;
        if !r.is_complete() {
            let missing: Vec<String> =
                (0..r.shard_count).filter(|i| !r.shards.contains(i)).map(|i| format!("{}", i + 1)).collect();
            bail!("{} law: shards {} of {} are missing", law.name(), missing.join(","), r.shard_count);
        }
        file.attitude_control.law = law;
        file.monte_carlo.runs = r.runs_per_speed;
        let sc = Scenario::from_parsed(file.clone())?;
        if sc.config_hash() != r.config_hash {
            bail!(
                "{} law: the shards were run with configuration {} but {} hashes to {}",
                law.name(),
                r.config_hash,
                config.display(),
                sc.config_hash()
            );
        }
        say!("{} law: merged {} shards, {} runs", law.name(), r.shard_count, r.runs.len());
        scenario.get_or_insert(sc);
        merged.push(r);
    }
    let sc = scenario.context("no shard files given")?;
    quadstep::report::monte_carlo::write(out, &sc, &merged, &command_line())
        .with_context(|| format!("writing the report into {}", out.display()))?;
    say!("report: {}", out.join("README.md").display());
    Ok(())
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::MonteCarlo { config, runs, laws, out, shard, threads, quiet } => {
            monte_carlo_cmd(&config, runs, &laws, &out, shard, threads, quiet)
        }
        Command::Merge { files, config, out } => merge_cmd(&files, &config, &out),
        Command::GainRegion { config, laws, out, threads, quiet } => {
            gain_region_cmd(&config, &laws, &out, threads, quiet)
        }
        Command::Report { which: _, config, out } => {
            let sc = Scenario::from_file(&config)?;
            quadstep::report::allocation::write(&out, &sc, &command_line())
                .with_context(|| format!("writing {}", out.join("allocation.md").display()))?;
            say!("report: {}", out.join("allocation.md").display());
            Ok(())
        }
        Command::Simulate { flight, speed, seed, ideal, out } => simulate(&flight, speed, seed, ideal, out.as_ref()),
        Command::Allocate { config, thrust, torque, allocator, json } => {
            allocate(&config, thrust, torque, allocator, json)
        }
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
