//! `quadstep verify` and `quadstep verify-merge`: search a specification's
//! uncertainty space, print what was found, write the counterexample as a
//! replayable scenario file, or a shard result for an exact merge.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use quadstep::allocation::AllocatorKind;
use quadstep::control::LawKind;
use quadstep::output::AtomicFile;
use quadstep::params::Scenario;
use quadstep::spec::SpecSet;
use quadstep::study::Shard;
use quadstep::study::verify::{self, Method, Problem, Search, Stop, VerifyShard};

use super::{ConfigArg, SpecArg, StudyArgs, open_output, progress_bar, start_threads};
use crate::args::MAX_AUDIT;
use crate::console::read_capped;

pub use verify::MAX_BUDGET;
/// The most trials one verify call may run.
pub const MAX_TRIALS: usize = 10_000;
/// The most simulations one verify call may fly in all (budget times
/// trials): 10^7 runs is more than a day of flying on a workstation.
pub const MAX_SIMULATIONS: usize = 10_000_000;

/// The options of `quadstep verify`.
#[derive(clap::Args)]
pub struct VerifyArgs {
    #[command(flatten)]
    pub config: ConfigArg,
    /// Attitude law.
    #[arg(long, value_enum, default_value = "corrected")]
    pub law: LawKind,
    #[command(flatten)]
    pub spec: SpecArg,
    /// Search method.
    #[arg(long, value_enum, default_value = "random")]
    pub method: Method,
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
    /// Where the shrunk counterexample's scenario file is written, if one is
    /// found (`-`: standard output, `/dev/null`: discard).
    #[arg(long, default_value = "cex.toml")]
    pub cex: PathBuf,
    /// Bisection steps per coordinate when shrinking (0: do not shrink).
    #[arg(long, default_value_t = 8)]
    pub shrink_steps: usize,
    /// Fly only shard i of N of a random search (1-based, i/N) and write its result as JSON for `verify-merge`.
    #[arg(long, value_parser = Shard::parse, conflicts_with_all = ["cex", "confidence", "shrink_steps"])]
    pub shard: Option<Shard>,
    /// Directory of the shard result files.
    #[arg(long, default_value = "shards")]
    pub out: PathBuf,
    #[command(flatten)]
    pub study: StudyArgs,
}

fn load(config: &ConfigArg, spec: &SpecArg) -> Result<(Scenario, SpecSet)> {
    let specs = spec.load()?;
    if specs.space.is_empty() {
        bail!(
            "{}: no [space] table: verify searches the uncertainty space it declares (see README, \"Requirements\")",
            specs.origin
        );
    }
    Ok((config.load()?, specs))
}

/// The files a verify command reads: no output may name one of them.
fn inputs<'a>(config: &'a ConfigArg, spec: &'a SpecArg, more: &'a [PathBuf]) -> Vec<&'a Path> {
    let mut v = config.inputs();
    v.extend(spec.inputs());
    v.extend(more.iter().map(PathBuf::as_path));
    v
}

pub fn verify(a: &VerifyArgs) -> Result<()> {
    if !(1..=MAX_BUDGET).contains(&a.budget) {
        bail!("--budget {} is not allowed: 1 to {MAX_BUDGET} simulations", a.budget);
    }
    if !(1..=MAX_TRIALS).contains(&a.trials) {
        bail!("--trials {} is not allowed: 1 to {MAX_TRIALS}", a.trials);
    }
    if a.budget.saturating_mul(a.trials) > MAX_SIMULATIONS {
        bail!(
            "--budget {} with --trials {} is {} simulations: at most {MAX_SIMULATIONS} in one call (more than a day of flying on a workstation); split the work with --seed",
            a.budget,
            a.trials,
            a.budget.saturating_mul(a.trials)
        );
    }
    if a.trials > 1 && a.shard.is_some() {
        bail!("--shard with --trials {}: a shard is a slice of one random search; give --trials 1", a.trials);
    }
    if let Some(s) = a.shard {
        if a.method != Method::Random {
            bail!(
                "--shard with --method {}: only random searches shard (their points are independent)",
                a.method.name()
            );
        }
        if s.count > a.budget {
            bail!(
                "--shard {}/{} is not allowed: a search of --budget {} has at most {} shards (one sample each)",
                s.index + 1,
                s.count,
                a.budget,
                a.budget
            );
        }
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
    let law: LawKind = a.law;
    let method: Method = a.method;
    let problem = Problem::new(&sc, &specs, law).with_horizon(a.horizon);
    let inputs = inputs(&a.config, &a.spec, &[]);
    // Every destination is checked before the first simulation.
    let (out_file, cex_file) = match a.shard {
        Some(s) => (Some(open_output(&a.out.join(s.verify_file_name(law.name())), &inputs)?), None),
        None if a.trials == 1 => (None, Some(open_output(&a.cex, &inputs)?)),
        None => (None, None),
    };
    problem.check_space()?;
    start_threads(a.study.threads)?;
    // One nominal run gives each requirement's scale (it is not counted in the budget).
    let scales = problem.scales()?;
    let total = (a.budget * a.trials) as u64;
    let bar = progress_bar(a.study.quiet, total, "{bar:40} {pos}/{len} simulations, eta {eta}");
    if a.trials > 1 {
        let t = verify::trials(&problem, &scales, method, a.budget, a.trials, a.seed, &|| bar.inc(1))?;
        bar.finish_and_clear();
        return print_trials(&problem, method, a, &t);
    }
    let shard = a.shard.unwrap_or(Shard::ALL);
    let search = verify::falsify(&problem, &scales, method, a.budget, a.seed, Stop::Never, shard, &|| bar.inc(1))?;
    bar.finish_and_clear();
    if let (Some(mut f), Some(s)) = (out_file, a.shard) {
        let file = VerifyShard::new(&problem, search);
        serde_json::to_writer(&mut f, &file).context("writing the shard result")?;
        f.commit()?;
        say!(
            "shard {}/{}: {} simulations, {} violate the set, {:.2} s; merge all shards with `quadstep verify-merge {}/verify-shard-*.json`",
            s.index + 1,
            s.count,
            file.search.simulations,
            file.search.violations,
            file.search.wall_seconds,
            a.out.display()
        );
        return Ok(());
    }
    let cex = cex_file.context("internal: the counterexample destination was not opened")?;
    report(&problem, &search, a.confidence, (cex, &a.cex), a.shrink_steps)
}

/// Print what one search found; shrink and write its best counterexample.
fn report(
    problem: &Problem,
    s: &Search,
    confidence: f64,
    (cex_file, cex): (AtomicFile, &Path),
    shrink_steps: usize,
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
        let rob = w.robustness.get(r).copied().unwrap_or(f64::NAN);
        say!(
            "{:<18} worst robustness {:>12} at simulation {}: {}",
            q.name,
            crate::console::robustness_text(rob),
            w.index + 1,
            w.point
        );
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
                "shrunk toward nominal ({} simulations): {} | set robustness {}, breaks {}",
                shrunk.simulations,
                shrunk.judged.point,
                crate::console::robustness_text(shrunk.judged.worst()),
                shrunk.judged.broken(specs).join(", ")
            );
            // Written to standard output, the file has no name yet: the replay names a placeholder.
            let file = if quadstep::output::is_stdout(cex) { "FILE".to_string() } else { cex.display().to_string() };
            let header = format!(
                "Counterexample found by `{}`.\nPoint: {}\nBreaks: {}\nReplay: quadstep simulate --scenario {file}",
                super::command_line(),
                shrunk.judged.point,
                shrunk.judged.broken(specs).join(", "),
            );
            let text = verify::counterexample_toml(problem, &shrunk.judged, &header)?;
            let mut f = cex_file;
            std::io::Write::write_all(&mut f, text.as_bytes()).context("writing the counterexample")?;
            f.commit()?;
            say!("counterexample: {} (replay: quadstep simulate --scenario {file})", cex.display());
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
/// print its result as `verify` would have. A shard file is believed only as
/// far as it can be checked: its study (kind, law, spec, space, config,
/// horizon), every count against its own share of the budget, every
/// recorded point against the point its index and seed generate
/// ([`Search::check_shard`]); the merged best and worst points are flown
/// again and must give the recorded robustness to the bit.
pub fn verify_merge(
    files: &[PathBuf],
    config: &ConfigArg,
    spec: &SpecArg,
    confidence: f64,
    cex: &Path,
    shrink_steps: usize,
    audit: usize,
) -> Result<()> {
    if !(confidence > 0.0 && confidence < 1.0) {
        bail!("--confidence {confidence} is not allowed: a number in (0, 1), e.g. 0.99");
    }
    if audit > MAX_AUDIT {
        bail!("--audit {audit} is not allowed: 0 to {MAX_AUDIT} samples per shard");
    }
    let (sc, specs) = load(config, spec)?;
    let cex_file = open_output(cex, &inputs(config, spec, files))?;
    let mut shards = Vec::new();
    for f in files {
        let text = read_capped(f, "a verify shard result")?;
        let s = VerifyShard::read(&text)
            .map_err(|e| anyhow::anyhow!("{} is not a verify shard result: {e}", f.display()))?;
        shards.push((f.display().to_string(), s));
    }
    let m = verify::merge::merge_shards(&sc, &specs, &shards, audit)?;
    let problem = Problem::new(&sc, &specs, m.law).with_horizon(m.horizon);
    say!(
        "merged {} shards; {} recorded points, {} improvements and {} samples picked at random flown again and matched to the bit",
        m.shards,
        m.flown,
        m.search.improvements.len(),
        m.audited
    );
    let merged = m.search;
    report(&problem, &merged, confidence, (cex_file, cex), shrink_steps)
}

/// The options of `quadstep report verification`.
#[derive(clap::Args)]
pub struct ReportArgs {
    #[command(flatten)]
    pub config: ConfigArg,
    #[command(flatten)]
    pub spec: SpecArg,
    /// Attitude laws, comma separated.
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = LawKind::BACKSTEPPING)]
    pub laws: Vec<LawKind>,
    /// Allocators, comma separated: each law is verified with each, on the same samples.
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = [AllocatorKind::Exact, AllocatorKind::ExactWls, AllocatorKind::Clip, AllocatorKind::Px4])]
    pub allocators: Vec<AllocatorKind>,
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
    #[command(flatten)]
    pub study: StudyArgs,
}

pub fn report_verification(a: &ReportArgs) -> Result<()> {
    use quadstep::output::ReportDir;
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
    let laws = crate::args::distinct_laws(&a.laws)?;
    let mut allocators: Vec<AllocatorKind> = Vec::new();
    for &k in &a.allocators {
        if allocators.contains(&k) {
            bail!("--allocators names {} twice: give each allocator once", k.name());
        }
        allocators.push(k);
    }
    if allocators.is_empty() {
        bail!("--allocators is empty: give exact, exact-wls, clarabel, clarabel-wls, clip or px4");
    }
    let (sc, specs) = load(&a.config, &a.spec)?;
    let dir = ReportDir::prepare(&a.out, &inputs(&a.config, &a.spec, &[]))?;
    for &law in &laws {
        Problem::new(&sc, &specs, law).check_space()?;
    }
    start_threads(a.study.threads)?;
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
    let bar = progress_bar(a.study.quiet, total, "{bar:40} {pos}/{len} simulations at most, eta {eta}");
    let out_dir = a.out.display().to_string();
    let study = campaign(
        &sc,
        &specs,
        &allocators,
        &laws,
        &settings,
        &|l, al, q| counterexample_name(l.name(), al.name(), q),
        &|| bar.inc(1),
    )?;
    bar.finish_and_clear();
    let files = render(&sc, &specs, &settings, &study, &out_dir, &super::command_line())?;
    dir.commit(&files).with_context(|| format!("writing the report into {}", a.out.display()))?;
    for r in &study.results {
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
    say!("report: {} ({:.1} s on {} threads)", a.out.join("README.md").display(), study.wall_seconds, study.threads);
    Ok(())
}
