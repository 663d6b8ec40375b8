//! `quadstep verify` and `quadstep verify-merge`: search a specification's
//! uncertainty space, print what was found, write the counterexample as a
//! replayable scenario file, or a shard result for an exact merge.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use quadstep::allocation::AllocatorKind;
use quadstep::control::LawKind;
use quadstep::params::Scenario;
use quadstep::report::output::AtomicFile;
use quadstep::spec::SpecSet;
use quadstep::study::Shard;
use quadstep::study::verify::{self, Method, Problem, Search, Stop};
use serde::{Deserialize, Serialize};

use super::{AllocatorArg, ConfigArg, LawArg, MAX_SHARD_BYTES, progress_bar, say_line, start_threads};

/// The most simulations one verify call may fly.
pub const MAX_BUDGET: usize = 10_000_000;
/// The most trials one verify call may run.
pub const MAX_TRIALS: usize = 10_000;

/// Search methods, as the CLI spells them.
#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum MethodArg {
    /// Uniform random points: independent samples, so no counterexample gives a bound.
    Random,
    /// Owen-scrambled Sobol points (low discrepancy).
    Sobol,
    /// CMA-ES with IPOP restarts on the normalised robustness.
    Cmaes,
}

impl From<MethodArg> for Method {
    fn from(m: MethodArg) -> Self {
        match m {
            MethodArg::Random => Method::Random,
            MethodArg::Sobol => Method::Sobol,
            MethodArg::Cmaes => Method::Cmaes,
        }
    }
}

/// The options of `quadstep verify`.
#[derive(clap::Args)]
pub struct VerifyArgs {
    #[command(flatten)]
    pub config: ConfigArg,
    /// Attitude law.
    #[arg(long, value_enum, default_value = "corrected")]
    pub law: LawArg,
    /// Specification file with a [space] table.
    #[arg(long, default_value = "specs/paper.toml")]
    pub spec: PathBuf,
    /// Search method.
    #[arg(long, value_enum, default_value = "random")]
    pub method: MethodArg,
    /// Simulations per search.
    #[arg(long, default_value_t = 1000)]
    pub budget: usize,
    /// Independent searches, each stopping at its first counterexample:
    /// prints the falsification rate and the mean simulations to falsify.
    #[arg(long, default_value_t = 1)]
    pub trials: usize,
    /// Seed of the search.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Fly only the first SECONDS of each run (default: the whole mission and the settle time).
    #[arg(long, value_name = "SECONDS", allow_hyphen_values = true)]
    pub horizon: Option<f64>,
    /// Confidence of the bound on the violation probability, in (0, 1).
    #[arg(long, default_value_t = 0.99)]
    pub confidence: f64,
    /// Where the shrunk counterexample's scenario file is written, if one is found.
    #[arg(long, default_value = "cex.toml")]
    pub cex: PathBuf,
    /// Bisection steps per coordinate when shrinking (0: do not shrink).
    #[arg(long, default_value_t = 8)]
    pub shrink_steps: usize,
    /// Fly only shard i of N of a random search (1-based, i/N) and write its result as JSON for `verify-merge`.
    #[arg(long, value_parser = Shard::parse)]
    pub shard: Option<Shard>,
    /// Directory of the shard result files.
    #[arg(long, default_value = "shards")]
    pub out: PathBuf,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// A shard of a random search, as written to JSON.
#[derive(Serialize, Deserialize)]
struct ShardFile {
    kind: String,
    law: String,
    spec_origin: String,
    /// `name: formula` per requirement: shards of different specs do not merge.
    requirements: Vec<String>,
    /// The space's ranges, as text.
    space: String,
    config_hash: String,
    horizon: Option<f64>,
    search: Search,
}

const SHARD_KIND: &str = "quadstep verify shard";

fn requirement_lines(specs: &SpecSet) -> Vec<String> {
    specs.requirements.iter().map(|r| format!("{}: {}", r.name, r.text)).collect()
}

fn space_text(specs: &SpecSet) -> String {
    specs.space.ranges.iter().map(|r| format!("{} = [{}, {}]", r.dim.name(), r.lo, r.hi)).collect::<Vec<_>>().join(", ")
}

fn load(config: &ConfigArg, spec: &Path) -> Result<(Scenario, SpecSet)> {
    let specs = SpecSet::from_file(spec)?;
    if specs.space.is_empty() {
        bail!(
            "{}: no [space] table: verify searches the uncertainty space it declares (see README, \"Requirements\")",
            specs.origin
        );
    }
    Ok((config.load()?, specs))
}

pub fn verify(a: &VerifyArgs) -> Result<()> {
    if !(1..=MAX_BUDGET).contains(&a.budget) {
        bail!("--budget {} is not allowed: 1 to {MAX_BUDGET} simulations", a.budget);
    }
    if !(1..=MAX_TRIALS).contains(&a.trials) {
        bail!("--trials {} is not allowed: 1 to {MAX_TRIALS}", a.trials);
    }
    if a.trials > 1 && a.shard.is_some() {
        bail!("--shard with --trials {}: a shard is a slice of one random search; give --trials 1", a.trials);
    }
    if !(a.confidence > 0.0 && a.confidence < 1.0) {
        bail!("--confidence {} is not allowed: a number in (0, 1), e.g. 0.99", a.confidence);
    }
    if let Some(h) = a.horizon
        && !(h.is_finite() && h > 0.0)
    {
        bail!("--horizon {h} is not allowed: a run length in seconds, finite and > 0");
    }
    let (sc, specs) = load(&a.config, &a.spec)?;
    let law: LawKind = a.law.into();
    let method: Method = a.method.into();
    let problem = Problem::new(&sc, &specs, law).with_horizon(a.horizon);
    start_threads(a.threads)?;
    // One nominal run gives each requirement's scale (it is not counted in the budget).
    let scales = problem.scales()?;
    let total = (a.budget * a.trials) as u64;
    let bar = progress_bar(a.quiet, total, "{bar:40} {pos}/{len} simulations, eta {eta}");
    if a.trials > 1 {
        let t = verify::trials(&problem, &scales, method, a.budget, a.trials, a.seed, &|| bar.inc(1))?;
        bar.finish_and_clear();
        return print_trials(&problem, method, a, &t);
    }
    let shard = a.shard.unwrap_or(Shard::ALL);
    let out_file = match a.shard {
        Some(s) => Some(AtomicFile::create(&a.out.join(s.file_name(law.name())), &a.config.inputs())?),
        None => None,
    };
    let search = verify::falsify(&problem, &scales, method, a.budget, a.seed, Stop::Never, shard, &|| bar.inc(1))?;
    bar.finish_and_clear();
    if let (Some(mut f), Some(s)) = (out_file, a.shard) {
        let file = ShardFile {
            kind: SHARD_KIND.into(),
            law: law.name().into(),
            spec_origin: specs.origin.clone(),
            requirements: requirement_lines(&specs),
            space: space_text(&specs),
            config_hash: sc.config_hash(),
            horizon: a.horizon,
            search,
        };
        serde_json::to_writer(&mut f, &file).context("writing the shard result")?;
        f.commit()?;
        say!(
            "shard {}/{}: {} simulations, {} violate the set, {:.2} s; merge all shards with `quadstep verify-merge {}/*.json`",
            s.index + 1,
            s.count,
            file.search.simulations,
            file.search.violations,
            file.search.wall_seconds,
            a.out.display()
        );
        return Ok(());
    }
    report(&problem, &search, a.confidence, &a.cex, a.shrink_steps, &a.config)
}

/// Print what one search found; shrink and write its best counterexample.
fn report(
    problem: &Problem,
    s: &Search,
    confidence: f64,
    cex: &Path,
    shrink_steps: usize,
    config: &ConfigArg,
) -> Result<()> {
    let specs = problem.specs;
    say!(
        "law {} | {} | {} {} simulations over {} | seed {}{} | {:.2} s wall, {:.2} M steps/s",
        problem.law.name(),
        specs.origin,
        s.simulations,
        s.method.name(),
        specs.space.ranges.iter().map(|r| r.dim.name()).collect::<Vec<_>>().join(", "),
        s.seed,
        problem.horizon.map(|h| format!(" | horizon {h} s")).unwrap_or_default(),
        s.wall_seconds,
        s.steps as f64 / s.wall_seconds.max(1e-9) / 1e6
    );
    for (r, (q, w)) in specs.requirements.iter().zip(&s.worst).enumerate() {
        say!("{:<18} worst robustness {:>12.6} at simulation {}: {}", q.name, w.robustness[r], w.index + 1, w.point);
    }
    match (&s.best, s.first_falsified) {
        (Some(best), Some(first)) => {
            say!(
                "FALSIFIED: {} of {} simulations violate the set; the first after {first} simulations",
                s.violations,
                s.simulations
            );
            if s.method == Method::Random {
                say!(
                    "P(violation) <= {:.3e} at {:.1} % confidence (Clopper-Pearson, {} of {} samples violate; estimate {:.3e})",
                    verify::clopper_pearson_upper(s.violations, s.simulations, confidence),
                    confidence * 100.0,
                    s.violations,
                    s.simulations,
                    s.violations as f64 / s.simulations as f64
                );
            }
            let shrunk = verify::shrink(problem, best, shrink_steps)?;
            say!(
                "shrunk toward nominal ({} simulations): {} | set robustness {:.6}, breaks {}",
                shrunk.simulations,
                shrunk.judged.point,
                shrunk.judged.worst(),
                shrunk.judged.broken(specs).join(", ")
            );
            let header = format!(
                "Counterexample found by `{}`.\nPoint: {}\nBreaks: {}\nReplay: quadstep simulate --scenario {}",
                super::command_line(),
                shrunk.judged.point,
                shrunk.judged.broken(specs).join(", "),
                cex.display()
            );
            let text = verify::counterexample_toml(problem, &shrunk.judged, &header)?;
            let mut f = AtomicFile::create(cex, &config.inputs())?;
            std::io::Write::write_all(&mut f, text.as_bytes()).context("writing the counterexample")?;
            f.commit()?;
            say!("counterexample: {} (replay: quadstep simulate --scenario {})", cex.display(), cex.display());
        }
        _ => {
            if s.method == Method::Random {
                say!(
                    "no counterexample in {} samples: P(violation) <= {:.3e} at {:.1} % confidence (Clopper-Pearson, zero failures)",
                    s.simulations,
                    verify::zero_failure_bound(s.simulations, confidence),
                    confidence * 100.0
                );
            } else {
                say!(
                    "no counterexample in {} {} simulations (lowest normalised robustness {:.4}; only random samples bound the violation probability)",
                    s.simulations,
                    s.method.name(),
                    s.best_objective
                );
            }
        }
    }
    Ok(())
}

fn print_trials(problem: &Problem, method: Method, a: &VerifyArgs, t: &[Search]) -> Result<()> {
    let found: Vec<usize> = t.iter().filter_map(|s| s.first_falsified).collect();
    let sims: usize = t.iter().map(|s| s.simulations).sum();
    let wall = t.iter().map(|s| s.wall_seconds).fold(0.0, f64::max);
    say!(
        "law {} | {} | {} trials of {} {} simulations | seed {}",
        problem.law.name(),
        problem.specs.origin,
        t.len(),
        a.budget,
        method.name(),
        a.seed
    );
    say!(
        "falsification rate {}/{} ({:.0} %), mean simulations to falsify {}, {} simulations in all, slowest trial {:.2} s",
        found.len(),
        t.len(),
        100.0 * found.len() as f64 / t.len() as f64,
        if found.is_empty() {
            "-".to_string()
        } else {
            format!("{:.1}", found.iter().sum::<usize>() as f64 / found.len() as f64)
        },
        sims,
        wall
    );
    Ok(())
}

/// `quadstep verify-merge`: merge the shard files of one random search and
/// print its result as `verify` would have.
pub fn verify_merge(
    files: &[PathBuf],
    config: &ConfigArg,
    spec: &Path,
    confidence: f64,
    cex: &Path,
    shrink_steps: usize,
) -> Result<()> {
    if !(confidence > 0.0 && confidence < 1.0) {
        bail!("--confidence {confidence} is not allowed: a number in (0, 1), e.g. 0.99");
    }
    let (sc, specs) = load(config, spec)?;
    let mut law = None;
    let mut horizon = None;
    let mut parts = Vec::new();
    for f in files {
        use std::io::Read as _;
        let file = std::fs::File::open(f).with_context(|| format!("cannot read {}", f.display()))?;
        let mut text = String::new();
        file.take(MAX_SHARD_BYTES + 1)
            .read_to_string(&mut text)
            .with_context(|| format!("cannot read {}", f.display()))?;
        if text.len() as u64 > MAX_SHARD_BYTES {
            bail!("{} is larger than {MAX_SHARD_BYTES} bytes: not a verify shard result", f.display());
        }
        let s: ShardFile =
            serde_json::from_str(&text).with_context(|| format!("{} is not a verify shard result", f.display()))?;
        if s.kind != SHARD_KIND {
            bail!("{}: kind {:?}, expected {SHARD_KIND:?}", f.display(), s.kind);
        }
        if s.requirements != requirement_lines(&specs) || s.space != space_text(&specs) {
            bail!(
                "{}: the shard was run on other requirements or another space than {} (it names {})",
                f.display(),
                specs.origin,
                s.spec_origin
            );
        }
        if s.config_hash != sc.config_hash() {
            bail!(
                "{}: the shard was run with configuration {} but {} hashes to {}",
                f.display(),
                s.config_hash,
                sc.origin(),
                sc.config_hash()
            );
        }
        let l: LawKind = s.law.parse().map_err(|e: String| anyhow::anyhow!("{}: {e}", f.display()))?;
        if law.is_some_and(|x| x != l) || (law.is_some() && horizon != s.horizon) {
            bail!("{}: shards of different laws or horizons do not merge", f.display());
        }
        law = Some(l);
        horizon = s.horizon;
        parts.push(s.search);
    }
    let law = law.context("no shard files given")?;
    let merged = Search::merge(&parts)?;
    say!("merged {} shards", parts.len());
    let problem = Problem::new(&sc, &specs, law).with_horizon(horizon);
    report(&problem, &merged, confidence, cex, shrink_steps, config)
}

/// The options of `quadstep report verification`.
#[derive(clap::Args)]
pub struct ReportArgs {
    #[command(flatten)]
    pub config: ConfigArg,
    /// Specification file with a [space] table.
    #[arg(long, default_value = "specs/paper.toml")]
    pub spec: PathBuf,
    /// Attitude laws, comma separated.
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = [LawArg::Paper, LawArg::Corrected, LawArg::LagAware])]
    pub laws: Vec<LawArg>,
    /// Allocators, comma separated: each law is verified with each, on the same samples.
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = [AllocatorArg::Exact, AllocatorArg::ExactWls, AllocatorArg::Clip, AllocatorArg::Px4])]
    pub allocators: Vec<AllocatorArg>,
    /// Falsification trials per method and law.
    #[arg(long, default_value_t = 20)]
    pub trials: usize,
    /// Simulations per trial (and of the CMA-ES search for the lowest robustness).
    #[arg(long, default_value_t = 200)]
    pub budget: usize,
    /// Independent random samples per law for the statistical bound.
    #[arg(long, default_value_t = 10_000)]
    pub samples: usize,
    /// Campaign seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Confidence of the bound, in (0, 1).
    #[arg(long, default_value_t = 0.99)]
    pub confidence: f64,
    /// Output directory.
    #[arg(long, default_value = "reports/verification")]
    pub out: PathBuf,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

pub fn report_verification(a: &ReportArgs) -> Result<()> {
    use quadstep::report::output::ReportDir;
    use quadstep::report::verification::{counterexample_name, render};
    use quadstep::study::verify::campaign::{Settings, campaign};
    if !(1..=MAX_TRIALS).contains(&a.trials) {
        bail!("--trials {} is not allowed: 1 to {MAX_TRIALS}", a.trials);
    }
    if !(1..=MAX_BUDGET).contains(&a.budget) || !(1..=MAX_BUDGET).contains(&a.samples) {
        bail!("--budget {} / --samples {}: each 1 to {MAX_BUDGET} simulations", a.budget, a.samples);
    }
    if !(a.confidence > 0.0 && a.confidence < 1.0) {
        bail!("--confidence {} is not allowed: a number in (0, 1), e.g. 0.99", a.confidence);
    }
    let laws = super::distinct_laws(&a.laws)?;
    let mut allocators: Vec<AllocatorKind> = Vec::new();
    for &x in &a.allocators {
        let k = AllocatorKind::from(x);
        if allocators.contains(&k) {
            bail!("--allocators names {} twice: give each allocator once", k.name());
        }
        allocators.push(k);
    }
    if allocators.is_empty() {
        bail!("--allocators is empty: give exact, exact-wls, clarabel, clarabel-wls, clip or px4");
    }
    let (sc, specs) = load(&a.config, &a.spec)?;
    let mut inputs = a.config.inputs();
    inputs.push(a.spec.as_path());
    let dir = ReportDir::prepare(&a.out, &inputs)?;
    start_threads(a.threads)?;
    let settings = Settings {
        trials: a.trials,
        budget: a.budget,
        samples: a.samples,
        seed: a.seed,
        confidence: a.confidence,
        ..Settings::default()
    };
    // Trials stop at their first counterexample, so this is an upper bound of the work.
    let total = (allocators.len() * laws.len() * (3 * a.trials * a.budget + a.budget + a.samples)) as u64;
    let bar = progress_bar(a.quiet, total, "{bar:40} {pos}/{len} simulations at most, eta {eta}");
    let start = std::time::Instant::now();
    let out_dir = a.out.display().to_string();
    let results = campaign(
        &sc,
        &specs,
        &allocators,
        &laws,
        &settings,
        &|l, al, q| counterexample_name(l.name(), al.name(), q),
        &|| bar.inc(1),
    )?;
    bar.finish_and_clear();
    let wall = start.elapsed().as_secs_f64();
    let files = render(&sc, &specs, &settings, &results, wall, &out_dir, &super::command_line())?;
    dir.commit(&files).with_context(|| format!("writing the report into {}", a.out.display()))?;
    for r in &results {
        let broken: Vec<&str> =
            r.requirements.iter().filter_map(|l| l.counterexample.as_ref()).map(|c| c.file_name.as_str()).collect();
        say!(
            "{}: lowest normalised robustness {:.4}, {} of {} samples violate; counterexamples in {out_dir}: {}",
            r.label(),
            quadstep::report::verification::lowest(r),
            r.sampling.violations,
            r.sampling.simulations,
            if broken.is_empty() { "none".to_string() } else { broken.join(", ") }
        );
    }
    say!("report: {} ({wall:.1} s)", a.out.join("README.md").display());
    Ok(())
}
