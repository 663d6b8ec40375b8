//! `quadstep report comparison`: every law with the gains its tune chose
//! (and the backstepping laws with the hand gains), judged on the same work.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use quadstep::control::LawKind;
use quadstep::output::ReportDir;
use quadstep::params::{Override, Scenario};
use quadstep::spec::SpecSet;
use quadstep::study::comparison::{Entry, GainSource, Settings, compare};

use super::{ConfigArg, SpecArg, StudyArgs, progress_bar, start_threads};
use crate::args::TrackingArgs;

/// The cross-validation page included when `--rotorpy` is not given (if it exists).
const ROTORPY_PAGE: &str = "reports/rotorpy.md";

/// The options of `quadstep report comparison`.
#[derive(clap::Args)]
pub struct ReportArgs {
    /// The scenario of the hand-gain rows (default: the built-in paper scenario).
    #[command(flatten)]
    pub config: ConfigArg,
    #[command(flatten)]
    pub spec: SpecArg,
    /// Every row (tuned and hand) flies this reference, with feed-forward if asked.
    #[command(flatten)]
    pub tracking: TrackingArgs,
    /// Laws compared with their tuned gains, comma separated: each reads
    /// `<tuned>/<law>-<tau_m in ms>ms.toml` for every lag.
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = [LawKind::Corrected, LawKind::LagAware, LawKind::Se3, LawKind::Px4, LawKind::Indi])]
    pub laws: Vec<LawKind>,
    /// Laws also flown with the scenario's own (hand) gains, comma separated.
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = [LawKind::Corrected, LawKind::LagAware])]
    pub hand: Vec<LawKind>,
    /// Motor time constants (s), comma separated: one row per law at each.
    #[arg(long, value_delimiter = ',', default_values_t = [0.02, 0.05])]
    pub tau_m: Vec<f64>,
    /// Directory of the tuned scenario files (`quadstep report tuning` writes them).
    #[arg(long, default_value = "reports/tuning")]
    pub tuned: PathBuf,
    /// Falsification trials per method and row.
    #[arg(long, default_value_t = Settings::default().trials)]
    pub trials: usize,
    /// Simulations per trial.
    #[arg(long, default_value_t = Settings::default().budget)]
    pub budget: usize,
    /// Independent random samples per row for the Clopper-Pearson bound.
    #[arg(long, default_value_t = Settings::default().samples)]
    pub samples: usize,
    /// Seed of the trials and samples.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Confidence of the bound, in (0, 1).
    #[arg(long, default_value_t = 0.99)]
    pub confidence: f64,
    /// Motor lags of the peak-Phi sweep (s), comma separated, increasing.
    #[arg(long, value_delimiter = ',', default_values_t = Settings::default().sweep_taus)]
    pub sweep_tau_m: Vec<f64>,
    /// Runs per swept lag.
    #[arg(long, default_value_t = Settings::default().sweep_runs)]
    pub sweep_runs: usize,
    /// Monte Carlo runs per speed (default: each scenario's monte_carlo.runs).
    #[arg(long)]
    pub runs: Option<usize>,
    /// Control steps per timed repeat.
    #[arg(long, default_value_t = Settings::default().timing_steps)]
    pub timing_steps: usize,
    /// Box budgets of the certified levels: c*_free, c*_sat, c*_lag.
    #[arg(long, value_name = "FREE,SAT,LAG", value_delimiter = ',', default_values_t = [30_000usize, 300_000, 100_000])]
    pub boxes: Vec<usize>,
    /// The RotorPy cross-validation page to include (default reports/rotorpy.md, left out if absent).
    #[arg(long)]
    pub rotorpy: Option<PathBuf>,
    /// Output directory.
    #[arg(long, default_value = "reports/comparison")]
    pub out: PathBuf,
    #[command(flatten)]
    pub study: StudyArgs,
}

/// `<law>-<ms>ms.toml`, the name `quadstep report tuning` gives a tuned file.
fn tuned_name(law: LawKind, tau_m: f64) -> String {
    let ms = tau_m * 1e3;
    let ms = if (ms - ms.round()).abs() < 1e-9 { format!("{}", ms.round()) } else { format!("{ms:.3}") };
    format!("{}-{ms}ms.toml", law.name())
}

/// Read a tuned file and check it is the law's at the lag.
fn tuned_entry(dir: &Path, law: LawKind, tau_m: f64) -> Result<(Entry, PathBuf)> {
    let path = dir.join(tuned_name(law, tau_m));
    let hint = || {
        format!(
            "the tuned gains of the {} law at tau_m = {tau_m} s: write them with `quadstep report tuning --laws {} \
             --tau-m {tau_m}` (or give --tuned DIR)",
            law.name(),
            law.name()
        )
    };
    if !path.is_file() {
        bail!("{}: no such file: it should hold {}", path.display(), hint());
    }
    let scenario = Scenario::from_file(&path).with_context(|| format!("{}: {}", path.display(), hint()))?;
    let (l, t) = (scenario.attitude().law, scenario.vehicle().tau_m);
    if l != law || (t - tau_m).abs() > 1e-12 {
        bail!(
            "{}: it is the {} law at tau_m = {t} s, not the {} law at {tau_m} s: it should hold {}",
            path.display(),
            l.name(),
            law.name(),
            hint()
        );
    }
    let gains = GainSource::Tuned(path.display().to_string());
    Ok((Entry { law, gains, tau_m, scenario }, path))
}

pub fn report_comparison(a: &ReportArgs) -> Result<()> {
    let laws = crate::args::distinct_laws(&a.laws)?;
    let hand = quadstep::study::paper::distinct(&a.hand);
    if a.tau_m.is_empty() || a.tau_m.len() > 16 {
        bail!("--tau-m: give 1 to 16 motor time constants, got {}", a.tau_m.len());
    }
    for &t in &a.tau_m {
        if !(t.is_finite() && (0.0..=1.0).contains(&t)) {
            bail!("--tau-m {t} is not allowed: motor time constants in [0, 1] s");
        }
    }
    let [free, sat, lag] = a.boxes[..] else {
        bail!("--boxes {:?}: give three box budgets, FREE,SAT,LAG (e.g. 30000,300000,100000)", a.boxes);
    };
    let settings = Settings {
        trials: a.trials,
        budget: a.budget,
        samples: a.samples,
        seed: a.seed,
        confidence: a.confidence,
        sweep_taus: a.sweep_tau_m.clone(),
        sweep_runs: a.sweep_runs,
        timing_steps: a.timing_steps,
        boxes: (free, sat, lag),
    };
    settings.check().context("the comparison's sizes")?;
    let specs: SpecSet = a.spec.load()?;
    if specs.space.is_empty() {
        bail!("{}: no [space] table: the comparison verifies over the space it declares", specs.origin);
    }
    let input = a.config.load()?;
    let origin = match &a.config.config {
        Some(p) => format!("`{}`", p.display()),
        None => "configs/paper.toml (built in)".to_string(),
    };
    // Every input is read and checked before any work.
    let mut runs: Vec<Override> = a.runs.map(Override::Runs).into_iter().collect();
    runs.extend(a.tracking.overrides());
    let mut entries = Vec::new();
    let mut files = Vec::new();
    for &t in &a.tau_m {
        for &law in &laws {
            let (mut e, p) = tuned_entry(&a.tuned, law, t)?;
            e.scenario = e
                .scenario
                .with(&runs)
                .with_context(|| format!("--runs / --reference / --feed-forward with the {} law", law.name()))?;
            entries.push(e);
            files.push(p);
        }
        for &law in &hand {
            let scenario = input
                .with(&[&[Override::Law(law), Override::TauM(t)], &runs[..]].concat())
                .with_context(|| format!("the {} law's hand gains at tau_m = {t} s", law.name()))?;
            entries.push(Entry { law, gains: GainSource::Hand, tau_m: t, scenario });
        }
    }
    // One table compares the rows at the same speeds.
    if let Some(e) = entries.iter().find(|e| e.scenario.mission().speeds != input.mission().speeds) {
        bail!(
            "{}: mission.speeds = {:?}, but the input scenario flies {:?}: every row of the comparison flies the same \
             speeds (write the tuned files from the same scenario)",
            match &e.gains {
                GainSource::Tuned(p) => p.clone(),
                GainSource::Hand => "the input scenario".into(),
            },
            e.scenario.mission().speeds,
            input.mission().speeds
        );
    }
    let rotorpy_path = match &a.rotorpy {
        Some(p) => Some(p.clone()),
        None => Some(PathBuf::from(ROTORPY_PAGE)).filter(|p| p.is_file()),
    };
    let rotorpy_text = match &rotorpy_path {
        Some(p) => Some(
            crate::console::read_capped(p, "cross-validation page")
                .with_context(|| format!("--rotorpy {}: the cross-validation page to include", p.display()))?,
        ),
        None => None,
    };
    let mut inputs: Vec<&Path> = a.config.inputs();
    inputs.extend(a.spec.inputs());
    inputs.extend(files.iter().map(PathBuf::as_path));
    inputs.extend(rotorpy_path.as_deref());
    let dir = ReportDir::prepare(&a.out, &inputs)?;
    start_threads(a.study.threads)?;
    let per_row = 3 * settings.trials * settings.budget
        + settings.samples
        + 2
        + a.runs.unwrap_or(input.monte_carlo().runs) * input.mission().speeds.len();
    let per_sweep = settings.sweep_taus.len() * settings.sweep_runs;
    let total = per_row * entries.len() + per_sweep * entries.iter().filter(|e| e.tau_m == a.tau_m[0]).count();
    let bar = progress_bar(a.study.quiet, total as u64, "{bar:40} {pos}/{len} simulations at most, eta {eta}");
    let study = compare(&entries, &specs, &settings, &|| bar.inc(1))?;
    bar.finish_and_clear();
    let rotorpy =
        rotorpy_path.as_ref().zip(rotorpy_text.as_deref()).map(|(p, t)| (p.to_str().unwrap_or("rotorpy.md"), t));
    let files = quadstep::report::comparison::render(&study, &specs, &origin, rotorpy, &super::command_line())?;
    dir.commit(&files).with_context(|| format!("writing the report into {}", a.out.display()))?;
    say!("report: {} ({:.1} s on {} threads)", a.out.join("README.md").display(), study.wall_seconds, study.threads);
    Ok(())
}
