//! The tuning report (`quadstep report tuning`): per (law, motor lag), the
//! input and the tuned gains side by side (robustness per requirement on the
//! nominal mission, the tuning scenarios and the held-out scenarios; margins;
//! the Monte Carlo study's peak Phi and time saturated per speed), the
//! optimiser's convergence, the tuned point on the gain-region heatmap, and
//! the tuned scenario files.

use serde::Serialize;

use super::RenderError;
use super::ReportFile;
use super::svg::{Axes, Svg};
use crate::params::Scenario;
use crate::report::page::Page;
use crate::spec::SpecSet;
use crate::study::gain_region::Sweep;
use crate::study::summary::summarise;
use crate::study::tune::case::HeldOutBudget;
use crate::study::tune::case::TuningStudy;
use crate::study::tune::case::{Verdict, normalised, violations};
use crate::study::tune::{Evaluation, HeldOut, TuningCase};
use crate::study::verify::clopper_pearson_upper;

/// Colours of the cases in the convergence figure.
// Ten, so that the ten cases of the default report (five laws, two lags) never share a colour.
const COLOURS: [&str; 10] =
    ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf"];

/// The file stem of a case: `<law>-<tau_m in ms>ms`.
pub fn case_name(c: &TuningCase) -> String {
    format!("{}-{}ms", c.tuned.law, fmt_ms(c.tuned.tau_m))
}

fn fmt_ms(s: f64) -> String {
    let ms = s * 1e3;
    if (ms - ms.round()).abs() < 1e-9 { format!("{}", ms.round()) } else { format!("{ms:.3}") }
}

fn verdict_text(c: &TuningCase) -> &'static str {
    match (c.verdict(), c.tuned.input.feasible()) {
        (Verdict::TunedBetter, _) => "tuned better",
        (Verdict::InputBetter, true) => "input better",
        (Verdict::InputBetter, false) => "input better, but the input is short of the constraints",
        (Verdict::Mixed, _) => "mixed",
    }
}

fn convergence_figure(cases: &[TuningCase]) -> String {
    let (pw, ph) = (620.0, 320.0);
    let mut svg = Svg::new(pw + 140.0, ph + 115.0 + 18.0 * cases.len() as f64);
    let budget = cases.iter().map(|c| c.tuned.history.len()).max().unwrap_or(1).max(2) as f64;
    let finite = |v: f64| v.is_finite().then_some(v);
    let values: Vec<f64> = cases
        .iter()
        .flat_map(|c| c.tuned.history.iter().filter_map(|h| finite(h.best)).chain(finite(c.tuned.input.objective)))
        .collect();
    let lo = values.iter().copied().fold(0.0, f64::min).max(-2.0);
    let hi = values.iter().copied().fold(0.1, f64::max);
    let pad = 0.05 * (hi - lo);
    let ax = Axes {
        left: 80.0,
        top: 40.0,
        width: pw,
        height: ph,
        x: (1.0, budget),
        y: (lo - pad, hi + pad),
        log_x: false,
        log_y: false,
    };
    svg.axes(
        &ax,
        "Convergence: best feasible objective so far (solid) and the input gains' (dashed)",
        "gain vectors evaluated",
        "lowest normalised robustness (-)",
    );
    svg.line(&ax, &[(1.0, 0.0), (budget, 0.0)], "#555", 1.0, Some("2 3"));
    for (i, c) in cases.iter().enumerate() {
        let colour = COLOURS[i % COLOURS.len()];
        // The best so far is a step function of the evaluations.
        let mut pts: Vec<(f64, f64)> = Vec::new();
        for h in c.tuned.history.iter().filter(|h| h.best.is_finite()) {
            let y = h.best.clamp(lo - pad, hi + pad);
            if let Some(&(_, last)) = pts.last() {
                pts.push((h.evaluation as f64, last));
            }
            pts.push((h.evaluation as f64, y));
        }
        svg.line(&ax, &pts, colour, 1.8, None);
        if c.tuned.input.objective.is_finite() {
            let y = c.tuned.input.objective.clamp(lo - pad, hi + pad);
            svg.line(&ax, &[(1.0, y), (budget, y)], colour, 1.0, Some("6 4"));
        }
        let first = c.tuned.history.iter().find(|h| h.best.is_finite()).map_or(0, |h| h.evaluation);
        svg.legend(
            90.0,
            ph + 112.0 + 18.0 * i as f64,
            colour,
            &format!(
                "{} law, tau_m = {} ms: first feasible at evaluation {first}, final {:.3} (input {:.3}{})",
                c.tuned.law,
                fmt_ms(c.tuned.tau_m),
                c.tuned.best.objective,
                c.tuned.input.objective,
                if c.tuned.input.feasible() { "" } else { ", infeasible" }
            ),
        );
    }
    svg.text(
        80.0,
        ph + 88.0,
        11.0,
        "start",
        &format!(
            "1 = as safe as the input gains on the nominal mission, <= 0 = a requirement violated; values below {:.2} drawn at {:.2}",
            lo - pad,
            lo - pad
        ),
    );
    svg.finish()
}

/// The cell of `s` nearest (on the log grid) to `(k5, k6)`: its converged count and total.
fn nearest_cell(s: &Sweep, k5: f64, k6: f64) -> Option<(f64, f64, usize, usize)> {
    let near = |grid: &[f64], v: f64| {
        grid.iter()
            .enumerate()
            .min_by(|a, b| (a.1.ln() - v.ln()).abs().total_cmp(&(b.1.ln() - v.ln()).abs()))
            .map(|p| p.0)
    };
    let (i5, i6) = (near(&s.k5, k5)?, near(&s.k6, k6)?);
    let c = s.cells.get(i6 * s.k5.len() + i5)?;
    Some((c.k5, c.k6, c.converged, c.total))
}

fn f(v: f64, digits: usize) -> String {
    if v.is_nan() {
        "-".into()
    } else if v.is_infinite() {
        if v > 0.0 { "inf".into() } else { "-inf".into() }
    } else {
        format!("{v:.digits$}")
    }
}

fn margin_rows(md: &mut Page, c: &TuningCase) {
    let (i, t) = (&c.tuned.input, &c.tuned.best);
    let con = &c.tuned.options.constraints;
    md.line(format_args!("| constraint | input | tuned | required |"));
    md.line(format_args!("|---|---|---|---|"));
    let yes = |b: bool| if b { "yes" } else { "NO" };
    md.line(format_args!(
        "| hover linearisation stable | {} | {} | yes |",
        yes(i.margins.stable),
        yes(t.margins.stable)
    ));
    md.line(format_args!(
        "| phase margin (deg, worst axis) | {} | {} | >= {} |",
        f(i.margins.phase_margin_deg, 1),
        f(t.margins.phase_margin_deg, 1),
        con.min_phase_margin_deg
    ));
    md.line(format_args!(
        "| gain margin (factor) | {} | {} | >= {} |",
        f(i.margins.gain_margin, 2),
        f(t.margins.gain_margin, 2),
        con.min_gain_margin
    ));
    md.line(format_args!(
        "| delay margin (ms) | {} | {} | >= {} ({} control periods + tau_m uncertainty {} ms) |",
        f(i.margins.delay_margin_s * 1e3, 2),
        f(t.margins.delay_margin_s * 1e3, 2),
        f(c.tuned.min_delay_margin_s * 1e3, 2),
        con.delay_periods,
        fmt_ms(c.tuned.tau_m_uncertainty)
    ));
    md.line(format_args!(
        "| disk margin alpha (not constrained) | {} | {} | - |",
        f(i.margins.disk_margin, 3),
        f(t.margins.disk_margin, 3)
    ));
    let pinned = |e: &Evaluation| e.pinned_s.map_or("not flown".to_string(), |p| format!("{p:.3}"));
    md.line(format_args!(
        "| rotor commanded at a limit in the nominal mission (s) | {} | {} | <= {} |",
        pinned(i),
        pinned(t),
        con.max_pinned_s
    ));
    md.line(format_args!("| feasible | {} | {} | |", yes(i.feasible()), yes(t.feasible())));
}

fn robustness_rows(md: &mut Page, specs: &SpecSet, c: &TuningCase) {
    md.line(format_args!("| requirement | nominal mission: input | tuned | worst of the {} tuning scenarios: input | tuned | worst held out: input | tuned |",
        c.tuned.tuning_points.len()));
    md.line(format_args!("|---|---|---|---|---|---|---|"));
    let (wi, wt) = (c.held_input.worst(), c.held_tuned.worst());
    for (r, q) in specs.requirements.iter().enumerate() {
        let get = |v: &[f64]| v.get(r).copied().unwrap_or(f64::NAN);
        md.line(format_args!(
            "| `{}` | {} | {} | {} | {} | {} | {} |",
            q.name,
            f(get(&c.held_input.nominal.robustness), 4),
            f(get(&c.held_tuned.nominal.robustness), 4),
            f(get(&c.tuned.input.robustness), 4),
            f(get(&c.tuned.best.robustness), 4),
            f(get(&wi), 4),
            f(get(&wt), 4)
        ));
    }
    let s = &c.tuned.scales;
    md.line(format_args!(
        "| **lowest normalised** | {} | {} | {} | {} | {} | {} |",
        f(normalised(&c.held_input.nominal.robustness, s), 3),
        f(normalised(&c.held_tuned.nominal.robustness, s), 3),
        f(c.tuned.input.objective, 3),
        f(c.tuned.best.objective, 3),
        f(normalised(&wi, s), 3),
        f(normalised(&wt, s), 3)
    ));
}

fn held_out_rows(md: &mut Page, c: &TuningCase, confidence: f64) {
    md.line(format_args!("| held-out search | input | tuned |\n|---|---|---|"));
    let rnd = |h: &HeldOut| {
        let n = h.random.simulations;
        format!(
            "{} of {n} violate; P(violation) <= {:.2e} ({:.0} %)",
            h.random.violations,
            clopper_pearson_upper(h.random.violations, n.max(1), confidence),
            confidence * 100.0
        )
    };
    let cm = |h: &HeldOut| match h.cmaes.first_falsified {
        Some(k) => format!("falsified after {k} simulations (lowest normalised {:.3})", h.cmaes.best_objective),
        None => {
            format!("no counterexample in {} (lowest normalised {:.3})", h.cmaes.simulations, h.cmaes.best_objective)
        }
    };
    md.line(format_args!("| random samples | {} | {} |", rnd(&c.held_input), rnd(&c.held_tuned)));
    md.line(format_args!("| CMA-ES falsification | {} | {} |", cm(&c.held_input), cm(&c.held_tuned)));
}

fn monte_carlo_rows(md: &mut Page, c: &TuningCase) {
    md.line(format_args!("| speed (m/s) | diverged: input / tuned | peak Phi mean +- std (deg): input | tuned | peak Phi max (deg): input | tuned | time saturated (s, mean): input | tuned | RMS path deviation (m): input | tuned |"));
    md.line(format_args!("|---|---|---|---|---|---|---|---|---|---|"));
    for (si, v) in c.mc_input.speeds.iter().enumerate() {
        let (a, b) = (summarise(&c.mc_input, si), summarise(&c.mc_tuned, si));
        md.line(format_args!(
            "| {v} | {} / {} | {:.2} +- {:.2} | {:.2} +- {:.2} | {:.2} | {:.2} | {:.3} | {:.3} | {:.4} | {:.4} |",
            a.diverged,
            b.diverged,
            a.peak_phi.0,
            a.peak_phi.1,
            b.peak_phi.0,
            b.peak_phi.1,
            a.peak_phi_max,
            b.peak_phi_max,
            a.time_saturated,
            b.time_saturated,
            a.rms_dev,
            b.rms_dev
        ));
    }
}

#[derive(Serialize)]
struct HistoryRow {
    case: String,
    evaluation: usize,
    simulations: usize,
    objective: f64,
    best_feasible: f64,
}

/// The report's settings, as run.
#[derive(Debug, Clone, Copy)]
pub struct Settings {
    /// Held-out budgets.
    pub held_out: HeldOutBudget,
    /// Confidence of the held-out bound.
    pub confidence: f64,
}

/// The report's files: README.md, convergence.svg, one heatmap and one
/// tuned scenario file per case, history.csv. `input_text` is the text of
/// the input scenario file (`input_origin` names it).
pub fn render(
    input: &Scenario,
    input_text: &str,
    input_origin: &str,
    specs: &SpecSet,
    study: &TuningStudy,
    settings: &Settings,
    command: &str,
) -> Result<Vec<ReportFile>, RenderError> {
    let (cases, wall_seconds) = (&study.cases[..], study.wall_seconds);
    let first = cases.first().ok_or(RenderError::Empty)?;
    let mut files = vec![ReportFile::text("convergence.svg", convergence_figure(cases))];
    let mut rows = Vec::new();
    for c in cases {
        let name = case_name(c);
        files.push(ReportFile::text(format!("{name}.toml"), c.tuned.scenario_file(input_text, input_origin, input)?));
        let [k5i, k6i] = input.attitude().primary(Some(c.tuned.law));
        files.push(ReportFile::text(
            format!("heatmap-{name}.svg"),
            super::gain_region::figure_marked(
                &c.sweep,
                &c.tuned_scenario,
                "tuned",
                &[(k5i, k6i, "#d62728", "input".to_string())],
            ),
        ));
        for h in &c.tuned.history {
            rows.push(HistoryRow {
                case: name.clone(),
                evaluation: h.evaluation,
                simulations: h.simulations,
                objective: h.objective,
                best_feasible: h.best,
            });
        }
    }
    files.push(ReportFile::text("history.csv", super::table::to_string(rows)?));
    files.push(ReportFile::text(
        "README.md",
        markdown(input, specs, cases, first, settings, (wall_seconds, study.threads), command),
    ));
    Ok(files)
}

fn markdown(
    input: &Scenario,
    specs: &SpecSet,
    cases: &[TuningCase],
    first: &TuningCase,
    settings: &Settings,
    (wall_seconds, threads): (f64, usize),
    command: &str,
) -> String {
    let mut md = Page::new();
    let o = &first.tuned.options;
    let con = &o.constraints;
    md.heading(1, "Gain tuning against requirements");
    md.line(format_args!(
        "Generated by `{command}` in {wall_seconds:.0} s on {} threads (scenario hash {}, spec file `{}`). Do not edit by hand.\n",
        threads,
        input.config_hash(),
        specs.origin
    ));
    md.line(format_args!(
        "Each case tunes one law for one motor lag `tau_m` with `quadstep tune` (src/study/tune): CMA-ES over the \
         logarithms of the gains ({}), started at the input gains, maximising the **lowest normalised robustness** of \
         the spec set's {} requirements over the nominal mission and {} tuning scenarios drawn from its space (each \
         requirement's robustness divided by its value at the nominal point with the input gains: 1 = as safe as the \
         input nominally, <= 0 = violated). The space's lag range is replaced by tau_m +- its uncertainty ({} % of \
         tau_m; stated per case). Budget {} gain vectors, seed {}.\n",
        o.ranges
            .iter()
            .map(|r| format!("{} in [{}, {}]", r.gain.name(), f(r.lo, 3), f(r.hi, 3)))
            .collect::<Vec<_>>()
            .join(", "),
        specs.requirements.len(),
        first.tuned.tuning_points.len() - 1,
        if first.tuned.tau_m > 0.0 {
            format!("{:.0}", 100.0 * first.tuned.tau_m_uncertainty / first.tuned.tau_m)
        } else {
            "-".into()
        },
        o.budget,
        o.seed
    ));
    md.line(format_args!("Constraints, on the hover linearisation at the nominal lag (src/study/margins.rs): stable, phase margin >= {} deg \
         and gain margin >= {} on every axis, delay margin >= {} control periods plus the lag uncertainty; no rotor \
         commanded at a speed limit for more than {} s in the nominal mission. A candidate short of a margin is not flown.\n",
        con.min_phase_margin_deg, con.min_gain_margin, con.delay_periods, con.max_pinned_s));
    md.line(format_args!("**Held out**: the input and the tuned gains are judged on the same scenarios, drawn with another seed than the \
         tuning scenarios: the nominal mission, {} random samples (independent, so a Clopper-Pearson bound) and a CMA-ES \
         falsification of {} simulations that stops at its first counterexample.\n",
        settings.held_out.random, settings.held_out.cmaes));
    md.section("Summary");
    md.line(format_args!("| law | tau_m (ms) | input feasible | tuned feasible | objective on tuning scenarios: input -> tuned | held out, lowest normalised robustness: input -> tuned | held-out violations (random + CMA-ES + nominal): input / tuned | verdict on held out |"));
    md.line(format_args!("|---|---|---|---|---|---|---|---|"));
    for c in cases {
        let s = &c.tuned.scales;
        md.line(format_args!(
            "| {} | {} | {} | {} | {} -> {} | {} -> {} | {} / {} | {} |",
            c.tuned.law,
            fmt_ms(c.tuned.tau_m),
            if c.tuned.input.feasible() { "yes" } else { "no" },
            if c.tuned.best.feasible() { "yes" } else { "no" },
            f(c.tuned.input.objective, 3),
            f(c.tuned.best.objective, 3),
            f(normalised(&c.held_input.worst(), s), 3),
            f(normalised(&c.held_tuned.worst(), s), 3),
            violations(&c.held_input),
            violations(&c.held_tuned),
            verdict_text(c)
        ));
    }
    let better = cases.iter().filter(|c| c.verdict() == Verdict::TunedBetter).count();
    let worse = cases.iter().filter(|c| c.verdict() == Verdict::InputBetter).count();
    let peers = if cases.iter().any(|c| !c.tuned.law.backstepping()) {
        " for the backstepping laws; each peer law's own, in its section"
    } else {
        ""
    };
    md.line(format_args!("\nOn the held-out scenarios the tuned gains beat the input gains (k5 = {}, k6 = {}{peers}) in {better} of {} cases and \
         lose in {worse} (verdict: higher lowest normalised robustness with no more violations, or fewer violations with no \
         lower robustness).\n",
        input.attitude().k5,
        input.attitude().k6,
        cases.len()));
    let edges: Vec<String> = cases
        .iter()
        .flat_map(|c| {
            c.at_edge()
                .into_iter()
                .map(move |g| format!("{} at {} ms: {}", c.tuned.law, fmt_ms(c.tuned.tau_m), g.label(c.tuned.law)))
        })
        .collect();
    if !edges.is_empty() {
        md.line(format_args!(
            "Tuned gains at an edge of their range (a wider `--range` may do better): {}.\n",
            edges.join("; ")
        ));
    }
    md.figure("convergence", "convergence.svg");
    for c in cases {
        let name = case_name(c);
        md.line(format_args!("## {} law, tau_m = {} ms\n", c.tuned.law, fmt_ms(c.tuned.tau_m)));
        md.line(format_args!(
            "Motor lag {} ms +- {} ms. {} evaluations, {} simulations, {:.1} s. Tuned scenario file: \
             [{name}.toml]({name}.toml) (every changed line marked `[tuned]`).\n",
            fmt_ms(c.tuned.tau_m),
            fmt_ms(c.tuned.tau_m_uncertainty),
            c.tuned.history.len(),
            c.tuned.simulations,
            c.tuned.wall_seconds
        ));
        md.line(format_args!("| gain | range | input | tuned |\n|---|---|---|---|"));
        for ((g, vi), (_, vt)) in c.tuned.input.gains.iter().zip(&c.tuned.best.gains) {
            let r = c.tuned.options.ranges.iter().find(|r| r.gain == *g);
            let at_edge = c.at_edge().contains(g);
            md.line(format_args!(
                "| {} | {} | {} | {}{} |",
                g.label(c.tuned.law),
                r.map_or("-".into(), |r| format!("[{}, {}]", f(r.lo, 3), f(r.hi, 3))),
                f(*vi, 4),
                f(*vt, 4),
                if at_edge { " (at the range's edge)" } else { "" }
            ));
        }
        md.blank();
        margin_rows(&mut md, c);
        md.line(format_args!("\nRobustness per requirement (file units: deg, m, rad/s, rotors):\n"));
        robustness_rows(&mut md, specs, c);
        md.blank();
        held_out_rows(&mut md, c, settings.confidence);
        md.line(format_args!(
            "\nThe paper's Monte Carlo study ({} runs per speed, seed {}) with each set of gains:\n",
            c.mc_input.runs_per_speed, c.mc_input.seed
        ));
        monte_carlo_rows(&mut md, c);
        let [k5i, k6i] = input.attitude().primary(Some(c.tuned.law));
        let [k5t, k6t] = c.tuned_scenario.attitude().primary(Some(c.tuned.law));
        let cell = |k5: f64, k6: f64| {
            nearest_cell(&c.sweep, k5, k6).map_or("outside the grid".to_string(), |(a, b, n, t)| {
                let [n5, n6] = c.tuned.law.gain_names();
                format!("{n} of {t} initial conditions converge in the nearest cell ({n5} = {a:.2}, {n6} = {b:.2})")
            })
        };
        md.line(format_args!(
            "\nWhere the gains sit on the gain-region heatmap (the sweep of src/study/gain_region.rs over (k5, k6) at \
             tau_m = {} ms, with the tuned scenario's other gains): tuned: {}; input: {}.\n",
            fmt_ms(c.tuned.tau_m),
            cell(k5t, k6t),
            cell(k5i, k6i)
        ));
        md.line(format_args!("![heatmap](heatmap-{name}.svg)\n"));
    }
    md.finish()
}
