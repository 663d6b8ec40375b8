//! `quadstep monte-carlo` and `quadstep merge`: the paper's study
//! ([`quadstep::study::paper::campaign`]) as a report or as shard files, and
//! the merge of shard files into the report.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use quadstep::control::LawKind;
use quadstep::output::{AtomicFile, ReportDir};
use quadstep::params::Override;
use quadstep::study::{RunOutcome, Shard, StudyResult, merge, paper};

use crate::args::{ConfigArg, MAX_AUDIT, StudyArgs, TrackingArgs, distinct_laws};
use crate::console::{Bars, command_line, read_capped, start_threads};

/// The options of `quadstep monte-carlo`.
#[derive(clap::Args)]
pub struct MonteCarloArgs {
    #[command(flatten)]
    pub config: ConfigArg,
    /// Runs per speed (overrides monte_carlo.runs).
    #[arg(long)]
    pub runs: Option<usize>,
    /// Attitude laws, comma separated.
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = LawKind::BACKSTEPPING)]
    pub laws: Vec<LawKind>,
    /// The study's reference and feed-forward (the min-snap section flies its own).
    #[command(flatten)]
    pub tracking: TrackingArgs,
    /// Output directory of the report [default: reports/monte-carlo], or of
    /// the shard files with --shard [default: shards].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Run only shard i of N (1-based, i/N) and write its result as JSON for `quadstep merge`.
    #[arg(long, value_parser = Shard::parse)]
    pub shard: Option<Shard>,
    #[command(flatten)]
    pub study: StudyArgs,
}

/// The options of `quadstep merge`.
#[derive(clap::Args)]
pub struct MergeArgs {
    /// Shard JSON files (all shards of one study, any law).
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    #[command(flatten)]
    pub config: ConfigArg,
    /// Output directory of the report.
    #[arg(long, default_value = "reports/monte-carlo")]
    pub out: PathBuf,
    /// Runs per shard, picked at random, flown again and compared with their records (0 to 1000).
    #[arg(long, default_value_t = 4)]
    pub audit: usize,
}

pub fn monte_carlo(a: &MonteCarloArgs) -> Result<()> {
    start_threads(a.study.threads)?;
    let laws = distinct_laws(&a.laws)?;
    let mut base = a.config.load()?;
    if let Some(r) = a.runs {
        base = base.with(&[Override::Runs(r)])?;
    }
    if !a.tracking.is_default() {
        if a.shard.is_some() {
            bail!(
                "--shard with --reference or --feed-forward: `quadstep merge` reads the scenario from --config, so \
                 write mission.reference and attitude_control.feed_forward into that file and give it to both"
            );
        }
        // The feed-forward needs a law that has it: the first asked for is written first.
        let first = [Override::Law(laws[0])];
        base = base
            .with(&[&first[..], &a.tracking.overrides()].concat())
            .with_context(|| format!("--reference / --feed-forward with the {} law", laws[0].name()))?;
    }
    let default_out = Path::new(if a.shard.is_some() { "shards" } else { "reports/monte-carlo" });
    let out = a.out.as_deref().unwrap_or(default_out);
    let inputs = a.config.inputs();
    let jobs = base.mission().speeds.len() * base.monte_carlo().runs;
    if let Some(shard) = a.shard
        && shard.count > jobs
    {
        bail!(
            "--shard {}/{} is not allowed: this study has {jobs} runs, so at most {jobs} shards",
            shard.index + 1,
            shard.count
        );
    }
    // The destination is checked (and locked, or its files opened) before the first run.
    enum Destination {
        Report(ReportDir),
        Shards(Shard, Vec<AtomicFile>),
    }
    let destination = match a.shard {
        Some(shard) => {
            if std::fs::symlink_metadata(out).is_ok_and(|m| m.file_type().is_symlink()) {
                bail!("{} is a symbolic link: refusing to write through it (give the real path)", out.display());
            }
            std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
            let files = laws
                .iter()
                .map(|l| AtomicFile::create(&out.join(shard.file_name(l.name())), &inputs))
                .collect::<Result<Vec<_>, _>>()?;
            Destination::Shards(shard, files)
        }
        None => Destination::Report(ReportDir::prepare(out, &inputs)?),
    };
    let bars = Bars::new(a.study.quiet, "{prefix:>10} [{bar:40}] {pos}/{len} runs {elapsed_precise} eta {eta}");
    let campaign = paper::campaign(&base, &laws, a.shard, &bars)?;
    bars.finish();
    let mut log = Vec::new();
    for r in &campaign.results {
        log.push(format!(
            "{:>9} law: {} runs, {} diverged, {} control steps in {:.2} s wall ({:.2} M steps/s, {} threads)",
            r.law,
            r.runs.len(),
            r.runs.iter().filter(|r| r.outcome != RunOutcome::Completed).count(),
            r.steps,
            r.wall_seconds,
            r.steps as f64 / r.wall_seconds / 1e6,
            r.threads
        ));
        for (si, speed) in r.speeds.iter().enumerate() {
            let s = quadstep::study::summary::summarise(r, si);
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
    }
    if let Some(l) = &campaign.lag {
        log.push(format!(
            "lag study: the corrected law at {} m/s degrades at tau_m = {}; {} laws flown there",
            l.speed,
            l.degraded_at.map_or("- (not in 20-200 ms)".to_string(), |t| format!("{:.0} ms", t * 1000.0)),
            l.results.len()
        ));
    }
    // Outputs first, then the summary: a failing stdout cannot cost the results.
    let mut written = Vec::new();
    match destination {
        Destination::Shards(shard, files) => {
            for (r, mut file) in campaign.results.iter().zip(files) {
                serde_json::to_writer(&mut file, r).context("writing the shard result")?;
                file.commit()?;
                written.push(format!("shard result: {}", out.join(shard.file_name(r.law.as_str())).display()));
            }
        }
        Destination::Report(dir) => {
            let files = quadstep::report::monte_carlo::render_campaign(
                &base,
                &campaign.results,
                campaign.lag.as_ref(),
                campaign.tracking.as_ref(),
                &command_line(),
            )?;
            dir.commit(&files).with_context(|| format!("writing the report into {}", out.display()))?;
            written.push(format!("report: {}", out.join("README.md").display()));
        }
    }
    for line in log.iter().chain(&written) {
        say!("{line}");
    }
    Ok(())
}

pub fn merge(a: &MergeArgs) -> Result<()> {
    if a.audit > MAX_AUDIT {
        bail!("--audit {} is not allowed: 0 to {} runs per shard", a.audit, MAX_AUDIT);
    }
    let base = a.config.load()?;
    let mut inputs = a.config.inputs();
    inputs.extend(a.files.iter().map(PathBuf::as_path));
    let dir = ReportDir::prepare(&a.out, &inputs)?;
    // Every shard is checked against the study it names, then runs picked at
    // random in it are flown again: a record is believed only as far as a flight confirms.
    let mut parts = Vec::new();
    let mut audited = 0;
    for f in &a.files {
        let text = read_capped(f, "a shard result")?;
        let r: StudyResult = serde_json::from_str(&text)
            .with_context(|| format!("{} is not a monte-carlo shard result", f.display()))?;
        let sc = merge::admit(&r, &base).with_context(|| format!("{}", f.display()))?;
        parts.push((f, sc, r));
    }
    for (f, sc, r) in &parts {
        audited += merge::audit(sc, r, a.audit).with_context(|| format!("{}: refused", f.display()))?;
    }
    let merged = merge::merge_laws(parts.into_iter().map(|(_, _, r)| r).collect())?;
    for r in &merged {
        say!("{} law: merged {} shards, {} runs", r.law, r.shard_count, r.runs.len());
    }
    let runs = merged.first().map(|r| r.runs_per_speed).context("no shard files given")?;
    let sc = base.with(&[Override::Runs(runs)])?;
    dir.commit(&quadstep::report::monte_carlo::render(&sc, &merged, &command_line())?)
        .with_context(|| format!("writing the report into {}", a.out.display()))?;
    say!("{audited} runs picked at random flown again and matched their records to the bit");
    say!("report: {}", a.out.join("README.md").display());
    Ok(())
}
