//! `reports/verification/`: the verification campaign of
//! [`crate::study::verify::campaign`] as a Markdown page, robustness-against-
//! budget curves and robustness histograms (SVG), per-trial results (CSV)
//! and each law's counterexample as a replayable scenario file.

use serde::Serialize;

use super::RenderError;
use super::svg::{Axes, Svg};
use super::{ReportFile, code_block};
use crate::params::Scenario;
use crate::report::page::Page;
use crate::spec::SpecSet;
use crate::study::verify::campaign::{LawCampaign, Settings, VerificationStudy};
use crate::study::verify::search::{HISTOGRAM_BINS, Method, histogram_edges};
use crate::study::verify::{Search, clopper_pearson_upper};

const METHOD_COLORS: [&str; 3] = ["#1f77b4", "#2ca02c", "#d62728"];

/// The name of the counterexample file of a law, allocator and requirement in the report directory.
pub fn counterexample_name(law: &str, allocator: &str, requirement: &str) -> String {
    format!("cex-{law}-{allocator}-{requirement}.toml")
}

/// Every file of the report.
pub fn render(
    scenario: &Scenario,
    specs: &SpecSet,
    settings: &Settings,
    study: &VerificationStudy,
    out_dir: &str,
    command: &str,
) -> Result<Vec<ReportFile>, RenderError> {
    let (results, wall_seconds) = (&study.results[..], study.wall_seconds);
    if results.is_empty() {
        return Err(RenderError::Empty);
    }
    let first: Vec<LawCampaign> = results.iter().filter(|r| r.allocator == results[0].allocator).cloned().collect();
    let mut files = vec![ReportFile::text("budget.svg", budget_figure(&first, settings.budget))];
    for r in results {
        files.push(ReportFile::text(format!("robustness_{}.svg", r.stem()), histogram_figure(specs, r)));
        for c in r.requirements.iter().filter_map(|q| q.counterexample.as_ref()) {
            files.push(ReportFile::text(c.file_name.clone(), c.toml.clone()));
        }
    }
    files.push(ReportFile::text("trials.csv", trials_csv(results)?));
    files.push(ReportFile::text(
        "README.md",
        markdown(scenario, specs, settings, results, (wall_seconds, study.threads), out_dir, command),
    ));
    Ok(files)
}

#[derive(Serialize)]
struct TrialRow<'a> {
    law: &'a str,
    allocator: &'a str,
    method: &'a str,
    trial: usize,
    seed: u64,
    simulations: usize,
    first_falsified: Option<usize>,
    best_normalised_robustness: f64,
}

fn trials_csv(results: &[LawCampaign]) -> Result<String, csv::Error> {
    let mut rows = Vec::new();
    for r in results {
        for (m, ts) in &r.trials {
            for (i, t) in ts.iter().enumerate() {
                rows.push(TrialRow {
                    law: r.law.name(),
                    allocator: r.allocator.name(),
                    method: m.name(),
                    trial: i + 1,
                    seed: t.seed,
                    simulations: t.simulations,
                    first_falsified: t.first_falsified,
                    best_normalised_robustness: t.best_objective,
                });
            }
        }
    }
    super::table::to_string(rows)
}

/// Falsification rate, mean and median simulations to falsify of a set of trials.
fn metrics(ts: &[Search]) -> (usize, Option<f64>, Option<f64>) {
    let mut found: Vec<usize> = ts.iter().filter_map(|t| t.first_falsified).collect();
    found.sort_unstable();
    let mean = (!found.is_empty()).then(|| found.iter().sum::<usize>() as f64 / found.len() as f64);
    let median = (!found.is_empty()).then(|| {
        let n = found.len();
        if n % 2 == 1 { found[n / 2] as f64 } else { 0.5 * (found[n / 2 - 1] + found[n / 2]) as f64 }
    });
    (found.len(), mean, median)
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    let pos = q * (sorted.len() - 1) as f64;
    let (i, f) = (pos.floor() as usize, pos - pos.floor());
    if i + 1 < sorted.len() { sorted[i] * (1.0 - f) + sorted[i + 1] * f } else { sorted[i] }
}

/// The lowest y drawn in the budget figure: lower values are drawn there.
const CURVE_FLOOR: f64 = -1.0;
/// The highest.
const CURVE_CEIL: f64 = 1.5;

fn budget_figure(results: &[LawCampaign], budget: usize) -> String {
    let (pw, ph) = (420.0, 280.0);
    let n = results.len() as f64;
    let mut svg = Svg::new(80.0 + n * pw + (n - 1.0) * 60.0 + 20.0, ph + 120.0);
    let xs: Vec<f64> = {
        let mut v: Vec<f64> = (0..=60).map(|k| (budget as f64).powf(k as f64 / 60.0)).collect();
        v.dedup_by(|a, b| a.round() == b.round());
        v.into_iter().map(f64::round).collect()
    };
    for (li, r) in results.iter().enumerate() {
        let ax = Axes {
            left: 80.0 + li as f64 * (pw + 60.0),
            top: 40.0,
            width: pw,
            height: ph,
            x: (1.0, (budget as f64).max(2.0)),
            y: (CURVE_FLOOR, CURVE_CEIL),
            log_x: true,
            log_y: false,
        };
        svg.axes(
            &ax,
            &format!("{}: {} trials per method", r.label(), r.trials.first().map_or(0, |t| t.1.len())),
            "simulations",
            "best normalised robustness so far",
        );
        svg.line(&ax, &[(1.0, 0.0), (ax.x.1, 0.0)], "#555", 1.0, Some("4 3"));
        for (mi, (_, ts)) in r.trials.iter().enumerate() {
            let c = METHOD_COLORS[mi % METHOD_COLORS.len()];
            let (mut lo, mut mid, mut hi) = (vec![], vec![], vec![]);
            for &x in &xs {
                let mut v: Vec<f64> =
                    ts.iter().map(|t| t.best_after(x as usize).clamp(CURVE_FLOOR, CURVE_CEIL)).collect();
                v.sort_by(f64::total_cmp);
                lo.push(quantile(&v, 0.25));
                mid.push(quantile(&v, 0.5));
                hi.push(quantile(&v, 0.75));
            }
            svg.band(&ax, &xs, &lo, &hi, c, 0.15);
            let pts: Vec<(f64, f64)> = xs.iter().copied().zip(mid).collect();
            svg.line(&ax, &pts, c, 1.8, None);
        }
    }
    for (mi, m) in Method::ALL.iter().enumerate() {
        svg.legend(
            90.0 + mi as f64 * 250.0,
            ph + 90.0,
            METHOD_COLORS[mi],
            &format!("{}: median, band 25-75 %", m.name()),
        );
    }
    svg.text(
        90.0,
        ph + 112.0,
        11.0,
        "start",
        &format!(
            "Robustness of each requirement over its nominal value, lowest over the set (1 = as nominal, <= 0 = counterexample; \
             drawn at {CURVE_FLOOR} below, at {CURVE_CEIL} above)."
        ),
    );
    svg.finish()
}

/// Symmetric-log tick labels of the histogram's bins.
fn histogram_ticks() -> Vec<(f64, String)> {
    let half = (HISTOGRAM_BINS / 2) as f64;
    let mut t = vec![(half, "0".to_string())];
    for e in [-2i32, 0, 2, 4] {
        // Bin whose lower edge is 10^e on the positive side: 1 + 10 (e + 3).
        let k = 1.0 + 10.0 * f64::from(e + 3);
        let label = if e == 0 { "1".to_string() } else { format!("1e{e}") };
        t.push((half + k, label.clone()));
        t.push((half - k, format!("-{label}")));
    }
    t.sort_by(|a, b| a.0.total_cmp(&b.0));
    t
}

fn histogram_figure(specs: &SpecSet, r: &LawCampaign) -> String {
    let cols = 4usize;
    let rows = specs.requirements.len().div_ceil(cols);
    let (pw, ph) = (300.0, 170.0);
    let gap = 75.0;
    let mut svg = Svg::new(70.0 + cols as f64 * (pw + gap), 40.0 + rows as f64 * (ph + 80.0) + 40.0);
    let ticks = histogram_ticks();
    // Bins that hold anything, over all requirements: the x range shown.
    let used: Vec<usize> = (0..HISTOGRAM_BINS).filter(|&b| r.sampling.histograms.iter().any(|h| h[b] > 0)).collect();
    let (b0, b1) = (
        used.first().copied().unwrap_or(0).min(HISTOGRAM_BINS / 2 - 1),
        used.last().copied().unwrap_or(HISTOGRAM_BINS - 1).max(HISTOGRAM_BINS / 2),
    );
    let (x0, x1) = (b0 as f64, (b1 + 1) as f64);
    for (i, (q, h)) in specs.requirements.iter().zip(&r.sampling.histograms).enumerate() {
        let (row, col) = (i / cols, i % cols);
        let ymax = h.iter().copied().max().unwrap_or(1).max(1) as f64;
        let ax = Axes {
            left: 70.0 + col as f64 * (pw + gap),
            top: 40.0 + row as f64 * (ph + 80.0),
            width: pw,
            height: ph,
            x: (x0, x1),
            y: (0.0, ymax * 1.1),
            log_x: false,
            log_y: false,
        };
        let shown: Vec<(f64, String)> = ticks.iter().filter(|(x, _)| *x >= x0 && *x <= x1).cloned().collect();
        let below = h[..HISTOGRAM_BINS / 2].iter().sum::<u64>();
        svg.axes_with_x_ticks(
            &ax,
            &format!("{} ({} of {} below 0)", q.name, below, r.sampling.simulations),
            "robustness (requirement's units, symmetric log)",
            "samples",
            &shown,
        );
        for (b, &c) in h.iter().enumerate().take(b1 + 1).skip(b0) {
            if c == 0 {
                continue;
            }
            let (px0, py) = ax.map(b as f64, c as f64);
            let (px1, pbase) = ax.map((b + 1) as f64, 0.0);
            let colour = if histogram_edges(b).1 <= 0.0 { "#d62728" } else { "#1f77b4" };
            svg.rect(px0, py, (px1 - px0).max(0.5), pbase - py, colour);
        }
    }
    let y = 40.0 + rows as f64 * (ph + 80.0) + 10.0;
    svg.legend(80.0, y, "#1f77b4", "robustness > 0: met");
    svg.legend(280.0, y, "#d62728", "robustness < 0: violated (the tail bin holds -inf: a diverged run)");
    svg.finish()
}

/// Sampled violations per law and allocator side by side: the allocator's
/// share of each law's failures.
fn allocator_share(md: &mut Page, results: &[LawCampaign]) {
    let mut allocs: Vec<crate::allocation::AllocatorKind> = Vec::new();
    let mut laws: Vec<crate::control::LawKind> = Vec::new();
    for r in results {
        if !allocs.contains(&r.allocator) {
            allocs.push(r.allocator);
        }
        if !laws.contains(&r.law) {
            laws.push(r.law);
        }
    }
    if allocs.len() < 2 {
        return;
    }
    md.line(format_args!(
        "\n### The allocator's share\n\nSampled violations of the set per law (rows) and allocator (columns), \
         every allocator on the same samples of the space: along a row only the allocator changes.\n"
    ));
    let names: Vec<&str> = allocs.iter().map(|a| a.name()).collect();
    md.line(format_args!("| law | {} |", names.join(" | ")));
    md.line(format_args!("|---|{}", "---|".repeat(allocs.len())));
    for law in laws {
        let cells: Vec<String> = allocs
            .iter()
            .map(|a| {
                results
                    .iter()
                    .find(|r| r.law == law && r.allocator == *a)
                    .map_or("-".into(), |r| format!("{} of {}", r.sampling.violations, r.sampling.simulations))
            })
            .collect();
        md.line(format_args!("| {} | {} |", law.name(), cells.join(" | ")));
    }
}

/// The lowest normalised robustness any search of the law reached.
pub fn lowest(r: &LawCampaign) -> f64 {
    r.trials
        .iter()
        .flat_map(|(_, t)| t.iter())
        .chain([&r.search, &r.sampling])
        .map(|t| t.best_objective)
        .fold(f64::INFINITY, f64::min)
}

fn fmt_rho(x: f64) -> String {
    if x.is_finite() { format!("{x:.4}") } else { format!("{x}") }
}

fn markdown(
    scenario: &Scenario,
    specs: &SpecSet,
    s: &Settings,
    results: &[LawCampaign],
    (wall_seconds, threads): (f64, usize),
    out_dir: &str,
    command: &str,
) -> String {
    let mut md = Page::new();
    md.heading(1, "Verification against requirements");
    md.line(format_args!("Generated by:\n\n{}\n", code_block("sh", command)));
    let sims: usize = results
        .iter()
        .map(|r| {
            r.trials.iter().flat_map(|(_, t)| t).map(|t| t.simulations).sum::<usize>()
                + r.search.simulations
                + r.requirements
                    .iter()
                    .filter_map(|q| q.counterexample.as_ref())
                    .map(|c| c.shrunk.simulations)
                    .sum::<usize>()
                + r.sampling.simulations
                + 1
        })
        .sum();
    let steps: u64 = results
        .iter()
        .map(|r| r.trials.iter().flat_map(|(_, t)| t).map(|t| t.steps).sum::<u64>() + r.search.steps + r.sampling.steps)
        .sum();
    md.line(format_args!(
        "Scenario: {} (configuration hash `{}`). Specification: `{}`, {} requirements over the space {}. \
         Campaign seed {}; {} simulations in {:.1} s wall on {} threads ({:.2} M control steps/s, searches and samples).\n",
        scenario.origin(),
        scenario.config_hash(),
        specs.origin,
        specs.requirements.len(),
        specs
            .space
            .ranges
            .iter()
            .map(|r| {
                if r.dim.is_choice() {
                    let values: Vec<String> = (r.lo as usize..=r.hi as usize).map(|i| r.dim.show(i as f64)).collect();
                    format!("`{}` in {{{}}}", r.dim.name(), values.join(", "))
                } else {
                    format!("`{}` in [{}, {}]", r.dim.name(), r.lo, r.hi)
                }
            })
            .collect::<Vec<_>>()
            .join(", "),
        s.seed,
        sims,
        wall_seconds,
        threads,
        steps as f64 / wall_seconds.max(1e-9) / 1e6
    ));
    md.line(format_args!("Per law and allocator: {} falsification trials per method of at most {} simulations each, every trial stopping at its \
         first counterexample (the ARCH-COMP falsification metrics: falsification rate, mean simulations to falsify); \
         one CMA-ES search of {} simulations for the lowest robustness, its best point shrunk toward the nominal \
         scenario and written as a replayable scenario file; {} independent uniform samples for the Clopper-Pearson \
         bound at {} % confidence and the robustness histograms. The search objective is each requirement's \
         robustness divided by its nominal robustness (table below), lowest over the set: 1 = as safe as nominal, \
         <= 0 = a counterexample. Robustness in the tables is in the requirement's own units (deg, rad/s, m; the \
         pinned signal is 0/1).\n",
        s.trials,
        s.budget,
        s.budget,
        s.samples,
        s.confidence * 100.0));
    md.section("Summary");
    md.line(format_args!("| law | allocator | verdict | lowest set robustness (normalised) | falsification rate random / sobol / cmaes | mean simulations to falsify random / sobol / cmaes | sampled violations | P(violation) upper bound |"));
    md.line(format_args!("|---|---|---|---|---|---|---|---|"));
    for r in results {
        let falsified = r.search.falsified()
            || r.sampling.falsified()
            || r.trials.iter().any(|(_, t)| t.iter().any(Search::falsified));
        let rates: Vec<String> = r.trials.iter().map(|(_, t)| format!("{}/{}", metrics(t).0, t.len())).collect();
        let means: Vec<String> =
            r.trials.iter().map(|(_, t)| metrics(t).1.map_or("-".into(), |m| format!("{m:.1}"))).collect();
        md.line(format_args!(
            "| {} | {} | {} | {} | {} | {} | {} of {} | {:.3e} |",
            r.law.name(),
            r.allocator.name(),
            if falsified { "**falsified**" } else { "no counterexample found" },
            fmt_rho(lowest(r)),
            rates.join(" / "),
            means.join(" / "),
            r.sampling.violations,
            r.sampling.simulations,
            clopper_pearson_upper(r.sampling.violations, r.sampling.simulations, s.confidence)
        ));
    }
    allocator_share(&mut md, results);
    let first_alloc = results[0].allocator.name();
    md.line(format_args!("\n![Robustness against budget, allocator {first_alloc}](budget.svg)\n"));
    md.section("Requirements");
    md.line(format_args!("Nominal robustness with the allocator `{first_alloc}`.\n"));
    let first: Vec<&LawCampaign> = results.iter().filter(|r| r.allocator == results[0].allocator).collect();
    md.line(format_args!(
        "| requirement | formula | what it asks | {} |",
        first.iter().map(|r| format!("nominal robustness, {} law", r.law.name())).collect::<Vec<_>>().join(" | ")
    ));
    md.line(format_args!("|---|---|---|{}", "---|".repeat(first.len())));
    for (i, q) in specs.requirements.iter().enumerate() {
        md.line(format_args!(
            "| {} | `{}` | {} | {} |",
            q.name,
            q.text.replace('|', "\\|"),
            q.description,
            first.iter().map(|r| fmt_rho(r.scales[i])).collect::<Vec<_>>().join(" | ")
        ));
    }
    for r in results {
        let (label, stem) = (r.label(), r.stem());
        md.line(format_args!("\n## {label}\n"));
        md.heading(3, "Falsification trials");
        md.line(format_args!("| method | falsification rate | mean simulations to falsify | median | simulations flown | median lowest normalised robustness |"));
        md.line(format_args!("|---|---|---|---|---|---|"));
        for (m, ts) in &r.trials {
            let (found, mean, median) = metrics(ts);
            let mut best: Vec<f64> = ts.iter().map(|t| t.best_objective).collect();
            best.sort_by(f64::total_cmp);
            md.line(format_args!(
                "| {} | {found}/{} ({:.0} %) | {} | {} | {} | {} |",
                m.name(),
                ts.len(),
                100.0 * found as f64 / ts.len().max(1) as f64,
                mean.map_or("-".into(), |x| format!("{x:.1}")),
                median.map_or("-".into(), |x| format!("{x:.1}")),
                ts.iter().map(|t| t.simulations).sum::<usize>(),
                if best.is_empty() { "-".into() } else { fmt_rho(quantile(&best, 0.5)) }
            ));
        }
        md.blank().heading(3, "Lowest robustness per requirement");
        md.line(format_args!("Over every point this campaign's searches flew (trials, the CMA-ES search of {} simulations, the {} samples). \
             A violated requirement's lowest point is shrunk toward the nominal scenario while that requirement stays \
             violated (every coordinate moved to its nominal value, or as near as bisection finds) and written as a \
             scenario file; `quadstep simulate --scenario <file>` replays it, same run, same robustness to the bit.\n",
            r.search.simulations, r.sampling.simulations));
        md.line(format_args!(
            "| requirement | lowest robustness | verdict | found by | shrunk counterexample | scenario file |"
        ));
        md.line(format_args!("|---|---|---|---|---|---|"));
        for (i, (q, l)) in specs.requirements.iter().zip(&r.requirements).enumerate() {
            let rho = l.found.robustness[i];
            let (shrunk, file) = match &l.counterexample {
                Some(c) => (
                    format!(
                        "{} (robustness {}; {} simulations)",
                        c.shrunk.judged.point,
                        fmt_rho(c.shrunk.judged.robustness[i]),
                        c.shrunk.simulations
                    ),
                    format!("[{}]({})", c.file_name, c.file_name),
                ),
                None => (format!("- (lowest at {})", l.found.point), "-".to_string()),
            };
            md.line(format_args!(
                "| {} | {} | {} | {} | {shrunk} | {file} |",
                q.name,
                fmt_rho(rho),
                if rho > 0.0 { "met" } else { "**violated**" },
                l.method.name()
            ));
        }
        if let Some(c) = r.requirements.iter().filter_map(|l| l.counterexample.as_ref()).next() {
            md.line(format_args!(
                "\nFor example:\n\n{}\n",
                code_block("sh", &format!("quadstep simulate --scenario {out_dir}/{}", c.file_name))
            ));
        } else {
            md.line(format_args!("\nNo requirement was violated at any point flown: no counterexample.\n"));
        }
        md.heading(3, "Statistical bound");
        let k = r.sampling.violations;
        let n = r.sampling.simulations;
        md.line(format_args!(
            "{k} of {n} independent uniform samples of the space violate the set (estimate {:.3e}): \
             P(violation) <= {:.3e} at {} % confidence (exact one-sided Clopper-Pearson bound{}). A bound for a \
             smaller probability needs more samples: they shard (`quadstep verify --method random --shard i/N`, \
             `quadstep verify-merge`), and the merge is exact.\n",
            k as f64 / n.max(1) as f64,
            clopper_pearson_upper(k, n, s.confidence),
            s.confidence * 100.0,
            if k == 0 { ", zero failures: 1 - (1 - c)^(1/n)" } else { "" }
        ));
        md.line(format_args!("![Sampled robustness, {label}](robustness_{stem}.svg)\n"));
    }
    md.finish()
}
