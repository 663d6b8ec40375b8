//! `quadstep tune`: choose a law's gains against a specification set under
//! margin constraints, judge them on held-out scenarios beside the input
//! gains, and write the tuned scenario file.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use quadstep::control::LawKind;
use quadstep::output::AtomicFile;
use quadstep::params::{Override, PAPER_TOML, Scenario};
use quadstep::spec::SpecSet;
use quadstep::study::tune::{
    self, Constraints, Evaluation, Gain, GainRange, HeldOut, TuneOptions, TuneSpace, Tuned, held_out_seed,
};
use quadstep::study::verify::clopper_pearson_upper;

use super::{ConfigArg, StudyArgs, open_output, progress_bar, start_threads};
use crate::args::TrackingArgs;

/// The most held-out simulations per search.
pub const MAX_HELD_OUT: usize = 10_000_000;

/// How much a tune does: shared by `quadstep tune` and `quadstep report tuning`.
#[derive(clap::Args)]
pub struct Effort {
    /// Tuning scenarios drawn from the space (besides the nominal mission).
    #[arg(long, default_value_t = 31)]
    pub scenarios: usize,
    /// Gain vectors evaluated (per tune).
    #[arg(long, default_value_t = 150)]
    pub budget: usize,
    /// Seed of the tuning scenarios and the optimiser (the held-out scenarios use another stream).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Held-out random samples per gain vector (input and tuned).
    #[arg(long, default_value_t = 1000)]
    pub held_out: usize,
    /// Held-out CMA-ES falsification budget per gain vector.
    #[arg(long, default_value_t = 200)]
    pub held_out_cmaes: usize,
}

impl Effort {
    /// Refuse held-out budgets beyond the limit (the tune checks its own options).
    fn check(&self) -> Result<()> {
        if self.held_out > MAX_HELD_OUT || self.held_out_cmaes > MAX_HELD_OUT {
            bail!(
                "--held-out {} / --held-out-cmaes {} is not allowed: 0 to {MAX_HELD_OUT} each",
                self.held_out,
                self.held_out_cmaes
            );
        }
        Ok(())
    }

    /// The tune's options with `ranges` and `constraints`.
    fn options(&self, ranges: Vec<GainRange>, constraints: Constraints) -> TuneOptions {
        TuneOptions { ranges, constraints, scenarios: self.scenarios, budget: self.budget, seed: self.seed }
    }
}

/// The options of `quadstep tune`.
#[derive(clap::Args)]
pub struct TuneArgs {
    #[command(flatten)]
    pub config: ConfigArg,
    /// Attitude law tuned.
    #[arg(long, value_enum, default_value = "corrected")]
    pub law: LawKind,
    #[command(flatten)]
    pub tracking: TrackingArgs,
    /// Specification file with a [space] table (it must not vary k5 or k6;
    /// default: the built-in specs/paper.toml).
    #[arg(long)]
    pub spec: Option<PathBuf>,
    /// Motor time constant tuned for (s; default the scenario's rotors.tau_m).
    #[arg(long, value_name = "SECONDS", allow_hyphen_values = true)]
    pub tau_m: Option<f64>,
    /// Its uncertainty (s; default 20 % of it): the scenarios vary the lag over tau_m +- this,
    /// and the delay margin must cover it.
    #[arg(long, value_name = "SECONDS", allow_hyphen_values = true)]
    pub tau_m_uncertainty: Option<f64>,
    /// Gains tuned, comma-separated (default every gain of the law: k1..k6, and k7, gamma for lag-aware).
    #[arg(long, value_delimiter = ',')]
    pub gains: Option<Vec<String>>,
    /// A gain's range, NAME=LO:HI (repeatable; default k1..k4 within a factor 4 of the scenario's,
    /// k5 and k6 over the gain-region ranges, k7 10:1000, gamma 0.1:10).
    #[arg(long = "range", value_name = "NAME=LO:HI")]
    pub ranges: Vec<String>,
    /// Least phase margin on every axis (deg).
    #[arg(long, default_value_t = 45.0, allow_hyphen_values = true)]
    pub min_phase_margin: f64,
    /// Least gain margin on every axis (factor; 2 = 6 dB).
    #[arg(long, default_value_t = 2.0, allow_hyphen_values = true)]
    pub min_gain_margin: f64,
    /// The delay margin must be at least this many control periods plus the tau_m uncertainty.
    #[arg(long, default_value_t = 2.0, allow_hyphen_values = true)]
    pub delay_periods: f64,
    /// Longest time a rotor may be commanded at a speed limit in the nominal mission (s).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub max_pinned: f64,
    #[command(flatten)]
    pub effort: Effort,
    /// Fly only the first SECONDS of each run (default: the whole mission and the settle time).
    #[arg(long, value_name = "SECONDS", allow_hyphen_values = true)]
    pub horizon: Option<f64>,
    /// Where the tuned scenario file is written.
    #[arg(long, default_value = "tuned.toml")]
    pub out: PathBuf,
    #[command(flatten)]
    pub study: StudyArgs,
}

/// Parse `NAME=LO:HI`.
fn parse_range(s: &str) -> Result<GainRange> {
    let names = Gain::ALL.iter().map(|g| g.name()).collect::<Vec<_>>().join(", ");
    let (name, span) =
        s.split_once('=').with_context(|| format!("--range {s:?}: expected NAME=LO:HI, e.g. k5=2:50"))?;
    let gain = Gain::from_name(name.trim())
        .with_context(|| format!("--range {s:?}: unknown gain {name:?}: expected one of {names}"))?;
    let (lo, hi) = span.split_once(':').with_context(|| format!("--range {s:?}: expected LO:HI after '='"))?;
    let num = |t: &str| t.trim().parse::<f64>().with_context(|| format!("--range {s:?}: {t:?} is not a number"));
    Ok(GainRange { gain, lo: num(lo)?, hi: num(hi)? })
}

/// The ranges the options give, over the defaults.
pub fn ranges(sc: &Scenario, law: LawKind, gains: Option<&[String]>, given: &[String]) -> Result<Vec<GainRange>> {
    let defaults = tune::default_ranges(sc, law);
    let mut out: Vec<GainRange> = match gains {
        None => defaults.clone(),
        Some(list) => {
            let mut v = Vec::new();
            for name in list {
                let g = Gain::from_name(name.trim()).with_context(|| {
                    format!(
                        "--gains: unknown gain {name:?}: the {} law has {}",
                        law.name(),
                        Gain::of_law(law).iter().map(|g| g.name()).collect::<Vec<_>>().join(", ")
                    )
                })?;
                let d = defaults.iter().find(|r| r.gain == g).copied().with_context(|| {
                    format!(
                        "--gains: {name} is not a gain of the {} law: it has {}",
                        law.name(),
                        Gain::of_law(law).iter().map(|g| g.name()).collect::<Vec<_>>().join(", ")
                    )
                })?;
                v.push(d);
            }
            v
        }
    };
    let mut seen: Vec<Gain> = Vec::new();
    for s in given {
        let r = parse_range(s)?;
        if seen.contains(&r.gain) {
            bail!("--range {s:?}: {} is given a range twice: give each gain's range once", r.gain.name());
        }
        seen.push(r.gain);
        match out.iter_mut().find(|q| q.gain == r.gain) {
            Some(q) => *q = r,
            None => bail!("--range {s:?}: {} is not among the gains tuned (see --gains)", r.gain.name()),
        }
    }
    Ok(out)
}

fn scenario_text(config: &ConfigArg) -> Result<(String, String)> {
    match &config.config {
        None => Ok((PAPER_TOML.to_string(), "configs/paper.toml (built in)".into())),
        Some(p) => Ok((
            std::fs::read_to_string(p).with_context(|| format!("cannot read {}", p.display()))?,
            p.display().to_string(),
        )),
    }
}

/// The input scenario and its text with `--reference` and `--feed-forward`
/// written in (and the law tuned, which the feed-forward needs), so that the
/// tuned file says what its gains were tuned on.
fn tracked(input: Scenario, text: String, origin: &str, law: LawKind, t: &TrackingArgs) -> Result<(Scenario, String)> {
    let mut edits: Vec<(Override, String)> = Vec::new();
    if t.feed_forward && input.attitude().law != law {
        edits.push((Override::Law(law), "[tuned] the law these gains were tuned for".into()));
    }
    let changes = |o: &Override| match o {
        Override::Reference(r) => *r != input.mission().reference,
        Override::FeedForward(b) => *b != input.attitude().feed_forward,
        _ => true,
    };
    edits.extend(
        t.overrides()
            .into_iter()
            .filter(changes)
            .map(|o| (o, "the reference the gains were tuned on (--reference, --feed-forward)".into())),
    );
    if edits.is_empty() {
        return Ok((input, text));
    }
    let text = quadstep::params::annotate::annotated(&text, origin, &edits)
        .with_context(|| format!("--reference / --feed-forward with the {} law", law.name()))?;
    let input = Scenario::from_toml_str(&text, origin)?;
    Ok((input, text))
}

fn gains_line(e: &Evaluation) -> String {
    e.gains.iter().map(|(g, v)| format!("{} = {:.4}", g.name(), v)).collect::<Vec<_>>().join(", ")
}

fn margins_line(e: &Evaluation) -> String {
    let m = &e.margins;
    format!(
        "{} | phase {:.1} deg, gain {:.2}, delay {:.2} ms, disk {:.3}",
        if m.stable { "stable" } else { "UNSTABLE" },
        m.phase_margin_deg,
        m.gain_margin,
        m.delay_margin_s * 1e3,
        m.disk_margin
    )
}

/// The specification file, which must declare the space the scenarios are drawn from.
fn load_specs(path: Option<&Path>) -> Result<SpecSet> {
    let specs = SpecSet::from_file_or_paper(path)?;
    if specs.space.is_empty() {
        bail!("{}: no [space] table: tune draws its scenarios from the space it declares", specs.origin);
    }
    Ok(specs)
}

pub fn tune(a: &TuneArgs) -> Result<()> {
    a.effort.check()?;
    if let Some(h) = a.horizon
        && !(h.is_finite() && h > 0.0)
    {
        bail!("--horizon {h} is not allowed: a run length in seconds, finite and > 0");
    }
    if let Some(t) = a.tau_m
        && !(t.is_finite() && t >= 0.0)
    {
        bail!("--tau-m {t} is not allowed: a motor time constant in seconds, finite and >= 0");
    }
    let specs = load_specs(a.spec.as_deref())?;
    let (text, origin) = scenario_text(&a.config)?;
    let law: LawKind = a.law;
    let (input, text) = tracked(a.config.load()?, text, &origin, law, &a.tracking)?;
    let space = TuneSpace::new(&input, &specs, law, a.tau_m, a.tau_m_uncertainty, a.horizon)?;
    let options = a.effort.options(
        ranges(&space.scenario, law, a.gains.as_deref(), &a.ranges)?,
        Constraints {
            min_phase_margin_deg: a.min_phase_margin,
            min_gain_margin: a.min_gain_margin,
            delay_periods: a.delay_periods,
            max_pinned_s: a.max_pinned,
        },
    );
    let e = &a.effort;
    // The tuned file is the input's own text edited: refuse text that cannot be edited before any work.
    let probe: Vec<_> =
        options.ranges.iter().map(|r| (r.gain.set(r.gain.value(&space.scenario), space.law), String::new())).collect();
    quadstep::params::annotate::annotated(&text, &origin, &probe)?;
    let mut inputs = a.config.inputs();
    inputs.extend(a.spec.as_deref());
    // Refuse to overwrite an input before any work is done.
    let out = open_output(&a.out, &inputs)?;
    start_threads(a.study.threads)?;
    let start = std::time::Instant::now();
    let total = (e.budget + 2 * (e.held_out + e.held_out_cmaes)) as u64;
    let bar =
        progress_bar(a.study.quiet, total, "{bar:40} {pos}/{len} gain evaluations and held-out simulations, eta {eta}");
    let t = tune::tune(&space, &options, &|| bar.inc(1))?;
    let tuned_sc = space.scenario.with(&t.overrides())?;
    let seed = held_out_seed(e.seed);
    let inc = || bar.inc(1);
    let before = tune::held_out(&space, &space.scenario, &t.scales, e.held_out, e.held_out_cmaes, seed, &inc)?;
    let after = tune::held_out(&space, &tuned_sc, &t.scales, e.held_out, e.held_out_cmaes, seed, &inc)?;
    bar.finish_and_clear();
    print(&space, &specs, &t, &before, &after)?;
    // The note gives the whole command line, which reproduces the file.
    let body = t.scenario_file_by(&text, &origin, &input, &t.note_by(&super::command_line()))?;
    write(out, &a.out, &body)?;
    say!("total {:.1} s wall (tune and held-out judgement)", start.elapsed().as_secs_f64());
    Ok(())
}

fn write(mut out: AtomicFile, path: &Path, body: &str) -> Result<()> {
    use std::io::Write as _;
    out.write_all(body.as_bytes()).with_context(|| format!("writing {}", path.display()))?;
    out.commit()?;
    say!("tuned scenario written to {} (every changed line is marked [tuned])", path.display());
    Ok(())
}

fn print(space: &TuneSpace, specs: &SpecSet, t: &Tuned, before: &HeldOut, after: &HeldOut) -> Result<()> {
    say!(
        "law {} | tau_m {} ms +- {} ms | {} tuning scenarios | {} evaluations, {} simulations, {:.1} s",
        t.law,
        t.tau_m * 1e3,
        t.tau_m_uncertainty * 1e3,
        t.tuning_points.len(),
        t.history.len(),
        t.simulations,
        t.wall_seconds
    );
    say!(
        "constraints: phase margin >= {} deg, gain margin >= {}, delay margin >= {:.2} ms, pinned <= {} s in the nominal mission",
        t.options.constraints.min_phase_margin_deg,
        t.options.constraints.min_gain_margin,
        t.min_delay_margin_s * 1e3,
        t.options.constraints.max_pinned_s
    );
    for (name, e) in [("input", &t.input), ("tuned", &t.best)] {
        say!("{name}: {}", gains_line(e));
        say!(
            "  {} | {} | objective {:.4} on the tuning scenarios",
            margins_line(e),
            if e.feasible() { "feasible".to_string() } else { format!("INFEASIBLE (violation {:.3})", e.violation) },
            e.objective
        );
    }
    if !t.best.feasible() {
        say!("no gain vector met every constraint within the budget: the least infeasible is shown");
    }
    say!("held out (seed {}): lowest robustness per requirement, input -> tuned", before.random.seed);
    let (wb, wa) = (before.worst(), after.worst());
    for (r, q) in specs.requirements.iter().enumerate() {
        say!(
            "  {:<18} {:>12} -> {:>12}",
            q.name,
            crate::console::robustness_text(wb[r]),
            crate::console::robustness_text(wa[r])
        );
    }
    for (name, h) in [("input", before), ("tuned", after)] {
        let n = h.random.simulations;
        let bound = if n > 0 { clopper_pearson_upper(h.random.violations, n, 0.99) } else { 1.0 };
        say!(
            "  {name}: {} of {n} random samples violate (P <= {bound:.3e} at 99 %); CMA-ES {}",
            h.random.violations,
            match h.cmaes.first_falsified {
                Some(k) => format!("falsified after {k} simulations"),
                None => format!("found no counterexample in {}", h.cmaes.simulations),
            }
        );
    }
    let _ = space;
    Ok(())
}

/// The options of `quadstep report tuning`.
#[derive(clap::Args)]
pub struct ReportArgs {
    #[command(flatten)]
    pub config: ConfigArg,
    /// Specification file with a [space] table (default: the built-in specs/paper.toml).
    #[arg(long)]
    pub spec: Option<PathBuf>,
    /// Attitude laws tuned, comma separated.
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = [LawKind::Corrected, LawKind::LagAware, LawKind::Se3, LawKind::Px4, LawKind::Indi])]
    pub laws: Vec<LawKind>,
    /// Motor time constants tuned for (s), comma separated.
    #[arg(long, value_delimiter = ',', default_values_t = [0.02, 0.05])]
    pub tau_m: Vec<f64>,
    #[command(flatten)]
    pub effort: Effort,
    /// Output directory.
    #[arg(long, default_value = "reports/tuning")]
    pub out: PathBuf,
    #[command(flatten)]
    pub study: StudyArgs,
}

/// The most cases one tuning report may run.
const MAX_CASES: usize = 64;

pub fn report_tuning(a: &ReportArgs) -> Result<()> {
    use quadstep::output::ReportDir;
    use quadstep::report::tuning::{Settings, render};
    use quadstep::study::tune::case::HeldOutBudget;
    let e = &a.effort;
    e.check()?;
    if e.held_out == 0 {
        bail!("--held-out 0 is not allowed in the report: 1 to {MAX_HELD_OUT} (its bound needs samples)");
    }
    let laws = crate::args::distinct_laws(&a.laws)?;
    if a.tau_m.is_empty() || laws.len() * a.tau_m.len() > MAX_CASES {
        bail!("{} laws x {} lags: give 1 to {MAX_CASES} cases", laws.len(), a.tau_m.len());
    }
    for &t in &a.tau_m {
        if !(t.is_finite() && t >= 0.0) {
            bail!("--tau-m {t} is not allowed: motor time constants in seconds, finite and >= 0");
        }
    }
    let specs = load_specs(a.spec.as_deref())?;
    let input = a.config.load()?;
    let (text, origin) = scenario_text(&a.config)?;
    let mut inputs = a.config.inputs();
    inputs.extend(a.spec.as_deref());
    let dir = ReportDir::prepare(&a.out, &inputs)?;
    start_threads(a.study.threads)?;
    let budget = HeldOutBudget { random: e.held_out, cmaes: e.held_out_cmaes };
    let g = input.gain_region();
    let per_case = e.budget
        + 2 * (e.held_out + e.held_out_cmaes + 1)
        + 2 * input.monte_carlo().runs * input.mission().speeds.len()
        + g.k5_points * g.k6_points;
    let bar = progress_bar(
        a.study.quiet,
        (per_case * laws.len() * a.tau_m.len()) as u64,
        "{bar:40} {pos}/{len} at most, eta {eta}",
    );
    let effort = e.options(Vec::new(), Constraints::default());
    let study = tune::case::campaign(&input, &specs, &laws, &a.tau_m, &effort, budget, &|| bar.inc(1))?;
    bar.finish_and_clear();
    let settings = Settings { held_out: budget, confidence: 0.99 };
    let files = render(&input, &text, &origin, &specs, &study, &settings, &super::command_line())?;
    dir.commit(&files).with_context(|| format!("writing the report into {}", a.out.display()))?;
    for c in &study.cases {
        say!(
            "{} law, tau_m = {} s: objective {:.3} -> {:.3}, held-out violations {} -> {}: {:?}",
            c.tuned.law,
            c.tuned.tau_m,
            c.tuned.input.objective,
            c.tuned.best.objective,
            c.held_input.random.violations,
            c.held_tuned.random.violations,
            c.verdict()
        );
    }
    say!("report: {} ({:.1} s on {} threads)", a.out.join("README.md").display(), study.wall_seconds, study.threads);
    Ok(())
}
