//! reports/comparison/: the laws side by side ([`crate::study::comparison`]):
//! one table to decide from, the peak Phi against the motor lag, where
//! backstepping wins and where it loses (computed from the table), the
//! Monte Carlo figures per speed, and the RotorPy cross-validation.

use serde::Serialize;

use super::page::Page;
use super::svg::{Axes, Svg};
use super::table::{Fixed, Sci};
use super::{RenderError, ReportFile};
use crate::control::LawKind;
use crate::spec::SpecSet;
use crate::study::comparison::{Certified, Comparison, GainSource, LagSeries, Row};
use crate::study::lag::LagPoint;
use crate::study::verify::{Method, clopper_pearson_upper};

/// Colours of the laws in the figure (paper, corrected, lag-aware, se3, px4, indi).
const COLOURS: [&str; 6] = ["#7f7f7f", "#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e"];

fn colour(law: LawKind) -> &'static str {
    let i = LawKind::ALL.iter().position(|&l| l == law).unwrap_or(0);
    COLOURS[i % COLOURS.len()]
}

fn ms(s: f64) -> String {
    let ms = s * 1e3;
    if (ms - ms.round()).abs() < 1e-9 { format!("{}", ms.round()) } else { format!("{ms:.3}") }
}

/// A measure shown in scientific notation (`{:.3e}`) rather than with fixed digits.
const SCI: usize = usize::MAX;

/// The mean peak Phi is shown up to this (deg); above, at the top edge.
const PHI_CAP: f64 = 90.0;

/// Whether every run of a swept lag diverged or missed P5 (its mean is not a tracking figure).
fn lost(p: &LagPoint) -> bool {
    p.reached == 0 || p.diverged == p.runs
}

fn lag_figure(series: &[LagSeries], speed: f64) -> String {
    let (pw, ph) = (600.0, 330.0);
    let legend_top = ph + 100.0;
    let mut svg = Svg::new(pw + 150.0, legend_top + 18.0 * (series.len() + 3) as f64);
    let taus: Vec<f64> = series.iter().flat_map(|s| s.points.iter().map(|p| p.tau_m * 1e3)).collect();
    let x_hi = taus.iter().copied().fold(1.0, f64::max);
    let top = series
        .iter()
        .flat_map(|s| s.points.iter().filter(|p| !lost(p)).map(|p| p.peak_phi.0))
        .filter(|v| v.is_finite())
        .fold(10.0, f64::max);
    let y_hi = (1.15 * top).min(PHI_CAP);
    let ax = Axes {
        left: 80.0,
        top: 40.0,
        width: pw,
        height: ph,
        x: (0.0, x_hi),
        y: (0.0, y_hi),
        log_x: false,
        log_y: false,
    };
    svg.axes(
        &ax,
        &format!("Mean peak Phi against the motor lag, {speed} m/s"),
        "motor time constant tau_m (ms)",
        "mean peak attitude error Phi (deg)",
    );
    for (i, s) in series.iter().enumerate() {
        let c = colour(s.law);
        let dash = if s.hand { Some("6 4") } else { None };
        // One line per run of lags that flew; a lag where every run was lost breaks it.
        let mut part: Vec<(f64, f64)> = Vec::new();
        for p in &s.points {
            if lost(p) {
                svg.line(&ax, &part, c, 2.0, dash);
                part.clear();
                // Lost: a marker in a row along the top edge (above every mean
                // drawn), the series side by side so none hides another.
                let dx = (i as f64 - 0.5 * (series.len() as f64 - 1.0)) * 11.0 / pw * x_hi;
                svg.marker(&ax, p.tau_m * 1e3 + dx, 0.95 * y_hi, c, "");
                continue;
            }
            let y = p.peak_phi.0.clamp(0.0, y_hi);
            part.push((p.tau_m * 1e3, y));
            if p.diverged > 0 || p.reached < p.runs {
                svg.marker(&ax, p.tau_m * 1e3, y, c, "");
            }
        }
        svg.line(&ax, &part, c, 2.0, dash);
        let label = if s.hand {
            format!("{} law, hand gains", s.law.name())
        } else {
            format!("{} law, gains tuned for {} ms", s.law.name(), ms(s.tuned_for))
        };
        svg.legend_dashed(90.0, legend_top + 18.0 * i as f64, c, dash, &label);
    }
    let note = legend_top + 18.0 * series.len() as f64 + 4.0;
    svg.text(90.0, note, 11.0, "start", "open circle on a line: some runs diverged or missed P5 at that lag;");
    svg.text(
        90.0,
        note + 15.0,
        11.0,
        "start",
        "open circles in a row along the top edge, the line broken: every run diverged or missed P5 there (no mean)",
    );
    svg.finish()
}

/// `"3/5"`.
fn rate(row: &Row, m: Method) -> String {
    let (hit, n, _) = row.falsification(m);
    format!("{hit}/{n}")
}

fn mean_sims(row: &Row, m: Method) -> String {
    let (_, _, mean) = row.falsification(m);
    if mean.is_nan() { "-".into() } else { format!("{mean:.1}") }
}

fn certified_text(c: &Certified) -> String {
    match c {
        Certified::V2 { sat, deg, rad_s, .. } => {
            format!("c*_sat = {sat:.3e} of V2 ({deg:.2} deg / {rad_s:.3} rad/s), without lag")
        }
        Certified::V3 { level, deg, rad_s, .. } => {
            format!("c*_lag = {level:.3e} of V3 ({deg:.2} deg / {rad_s:.3} rad/s)")
        }
        Certified::None(_) => "none certified (below)".into(),
        Certified::NotSupported(_) => "not supported (below)".into(),
    }
}

fn gains_text(row: &Row) -> String {
    match &row.entry.gains {
        GainSource::Hand => "hand".into(),
        GainSource::Tuned(p) => format!("tuned ([{}]({}))", file_name(p), file_link(p)),
    }
}

fn file_name(p: &str) -> &str {
    p.rsplit('/').next().unwrap_or(p)
}

/// A tuned file's path from inside reports/comparison/ when it lies under reports/.
fn file_link(p: &str) -> String {
    match p.strip_prefix("reports/") {
        Some(rest) => format!("../{rest}"),
        None => p.to_string(),
    }
}

/// The row of comparison.csv.
#[derive(Serialize)]
struct CsvRow<'a> {
    law: &'a str,
    gains: &'a str,
    tau_m_ms: Fixed<1>,
    speed: Fixed<2>,
    runs: usize,
    diverged: usize,
    reached_p5: usize,
    peak_phi_mean_deg: Fixed<3>,
    peak_phi_max_deg: Fixed<3>,
    rms_path_deviation_m: Fixed<5>,
    time_saturated_s: Fixed<4>,
    samples: usize,
    sampled_violations: usize,
    violation_upper_bound: Sci<4>,
    phase_margin_deg: Fixed<2>,
    gain_margin: Fixed<3>,
    delay_margin_ms: Fixed<3>,
    control_step_ns: Fixed<1>,
}

/// What one measure says about the best tuned backstepping row and the best tuned peer at one lag.
struct Duel {
    what: &'static str,
    backstepping: (String, f64),
    peer: (String, f64),
    /// Whether backstepping is strictly better, strictly worse, or level.
    outcome: std::cmp::Ordering,
    unit: &'static str,
    digits: usize,
}

/// The best value of `f` over `rows` (lower better unless `higher`).
fn best<'a>(rows: &[&'a Row], f: &dyn Fn(&Row) -> f64, higher: bool) -> Option<(&'a Row, f64)> {
    rows.iter().map(|r| (*r, f(r))).filter(|(_, v)| !v.is_nan()).reduce(|a, b| {
        let better = if higher { b.1 > a.1 } else { b.1 < a.1 };
        if better { b } else { a }
    })
}

fn duels(rows: &[&Row], fastest: usize, confidence: f64) -> Vec<Duel> {
    let tuned: Vec<&Row> = rows.iter().copied().filter(|r| r.entry.gains != GainSource::Hand).collect();
    let bs: Vec<&Row> = tuned.iter().copied().filter(|r| LawKind::BACKSTEPPING.contains(&r.entry.law)).collect();
    let peers: Vec<&Row> = tuned.iter().copied().filter(|r| !LawKind::BACKSTEPPING.contains(&r.entry.law)).collect();
    // (what, value, higher is better, unit, digits shown, relative difference counted as level)
    type Measure = (&'static str, Box<dyn Fn(&Row) -> f64>, bool, &'static str, usize, f64);
    let measures: Vec<Measure> = vec![
        (
            "mean peak Phi at the fastest speed",
            Box::new(move |r: &Row| r.at_speed(fastest).peak_phi.0),
            false,
            " deg",
            2,
            0.0,
        ),
        (
            "runs of the Monte Carlo study that diverged or missed P5",
            Box::new(|r: &Row| {
                (0..r.mc.speeds.len()).map(|i| r.at_speed(i)).map(|s| s.runs - s.reached.min(s.runs)).sum::<usize>()
                    as f64
            }),
            false,
            "",
            0,
            0.0,
        ),
        (
            "RMS path deviation at the fastest speed",
            Box::new(move |r: &Row| r.at_speed(fastest).rms_dev),
            false,
            " m",
            4,
            0.0,
        ),
        ("sampled violations of the requirements", Box::new(|r: &Row| r.sampling.violations as f64), false, "", 0, 0.0),
        (
            "upper bound of P(violation)",
            Box::new(move |r: &Row| {
                clopper_pearson_upper(r.sampling.violations, r.sampling.simulations.max(1), confidence)
            }),
            false,
            "",
            SCI,
            0.0,
        ),
        ("phase margin (worst axis)", Box::new(|r: &Row| r.margins.phase_margin_deg), true, " deg", 1, 0.0),
        ("delay margin (worst axis)", Box::new(|r: &Row| r.margins.delay_margin_s * 1e3), true, " ms", 2, 0.0),
        // Timings on a shared machine differ by a few per cent from run to run.
        ("cost of a control step (level within 5 %)", Box::new(|r: &Row| r.control_step_ns), false, " ns", 0, 0.05),
    ];
    let mut out = Vec::new();
    for (what, f, higher, unit, digits, tolerance) in measures {
        let (Some((b, bv)), Some((p, pv))) = (best(&bs, &*f, higher), best(&peers, &*f, higher)) else {
            continue;
        };
        let mut outcome = bv.total_cmp(&pv);
        if !higher {
            outcome = outcome.reverse();
        }
        // Level within the figure's shown precision.
        let shown = |v: f64| if digits == SCI { format!("{v:.3e}") } else { format!("{v:.digits$}") };
        if shown(bv) == shown(pv) || (bv - pv).abs() <= tolerance * bv.abs().max(pv.abs()) {
            outcome = std::cmp::Ordering::Equal;
        }
        out.push(Duel {
            what,
            backstepping: (b.entry.law.name().to_string(), bv),
            peer: (p.entry.law.name().to_string(), pv),
            outcome,
            unit,
            digits,
        });
    }
    out
}

fn duel_text(d: &Duel) -> String {
    let v = |x: f64| if d.digits == SCI { format!("{x:.3e}") } else { format!("{x:.*}{}", d.digits, d.unit) };
    format!("{}: {} {} against {} {}", d.what, d.backstepping.0, v(d.backstepping.1), d.peer.0, v(d.peer.1))
}

/// What every row flies: the position loop, the reference and which rows
/// have attitude feed-forward, read from the rows' scenarios.
fn flown_line(study: &Comparison) -> String {
    let mut refs: Vec<&str> = Vec::new();
    let mut ff: Vec<String> = Vec::new();
    for r in &study.rows {
        let sc = &r.entry.scenario;
        let name = sc.mission().reference.name();
        if !refs.contains(&name) {
            refs.push(name);
        }
        let row =
            format!("{} ({})", r.entry.law.name(), if r.entry.gains == GainSource::Hand { "hand" } else { "tuned" });
        if sc.attitude().feed_forward && !ff.contains(&row) {
            ff.push(row);
        }
    }
    format!(
        "- Every law flies the same paper position loop, with the position gains its tune chose, on the {} \
         reference (`mission.reference`); {}.",
        refs.join(" and "),
        if ff.is_empty() {
            "none has attitude feed-forward (`--feed-forward`: README, \"Tracking a moving attitude\")".to_string()
        } else {
            format!("with attitude feed-forward: {}", ff.join(", "))
        }
    )
}

/// The report's files: README.md, peak-phi-lag.svg and comparison.csv.
/// `origin` names the input scenario, `rotorpy` the cross-validation page
/// (its path and text) to include, `command` the command line that wrote it.
pub fn render(
    study: &Comparison,
    specs: &SpecSet,
    origin: &str,
    rotorpy: Option<(&str, &str)>,
    command: &str,
) -> Result<Vec<ReportFile>, RenderError> {
    let first = study.rows.first().ok_or(RenderError::Empty)?;
    let s = &study.settings;
    let speeds = &first.mc.speeds;
    let fastest = speeds.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).map_or(0, |(i, _)| i);
    let mut md = Page::new();
    md.heading(1, "The laws compared: backstepping beside SE(3), PX4 and INDI");
    md.line(format_args!(
        "Generated by `{command}` in {:.0} s on {} threads (input scenario {origin}, spec file `{}`). Do not edit by hand.\n",
        study.wall_seconds, study.threads, specs.origin
    ));
    md.para(
        "Every row is one law with its gains flying with one motor lag. **Tuned** rows read the scenario file that \
         `quadstep report tuning` wrote for that law and lag (reports/tuning: the same spec set, tuning scenarios, \
         budget and margin constraints for every law); **hand** rows are the paper's k5 = 12, k6 = 4 (and the \
         lag-aware law's k7 = 100, gamma = 1) on the input scenario, for the backstepping laws. Every row at one lag \
         flies the same Monte Carlo seeds, falsification trials and samples.",
    );
    md.line(format_args!(
        "- **Monte Carlo**: the paper's study with the row's scenario ({} runs per speed at {} m/s, noise, \
         disturbances and model error on); peak Phi is the run's largest attitude error, the path deviation the \
         RMS distance from the reference path, time saturated the time any rotor was at a limit.",
        first.mc.runs_per_speed,
        speeds.iter().map(|v| v.to_string()).collect::<Vec<_>>().join(", ")
    ));
    md.line(format_args!(
        "- **Verification**, on the space the tune judged over: the spec set's [space] with the lag range replaced \
         by tau_m +- 20 %. {} falsification trials per method (random, sobol, cmaes) of at most {} simulations, each \
         stopping at its first counterexample (falsification rate and mean simulations to falsify, the ARCH-COMP \
         metrics); {} independent uniform samples for the Clopper-Pearson bound on P(violation) at {} % confidence. \
         Seeds: streams 40-42 and 50 of seed {}, apart from the tune's tuning (8) and held-out (12) streams, so these \
         scenarios are held out from every tune.",
        s.trials,
        s.budget,
        s.samples,
        s.confidence * 100.0,
        s.seed
    ));
    md.line(format_args!(
        "- **Margins**: the worst axis of the law's own hover linearisation at the row's lag (src/study/margins.rs): \
         phase margin, gain margin (factor) and delay margin."
    ));
    md.line(format_args!(
        "- **Control step**: the median of 5 repeats of {} closed-loop steps (sensors, position loop, law, \
         allocation, plant) timed by this command, one row after another before anything else runs; \
         reports/performance.md has criterion's figures for the hand gains.",
        s.timing_steps
    ));
    md.line(format_args!(
        "- **Certified**: the largest level set of the law's Lyapunov function that `quadstep roa`'s prover \
         certifies at the row's gains (hover thrust, the scenario's allocator, constant q_d), with box budgets {} \
         (c*_free), {} (c*_sat) and {} (c*_lag), each certificate re-checked: a lower bound of a fine search's. The \
         corrected law's theorem has no motor lag, so its level is the same at every lag.\n",
        s.boxes.0, s.boxes.1, s.boxes.2
    ));

    md.section("The table to decide from");
    let header = [
        "law",
        "gains",
        "tau_m (ms)",
        "mean peak Phi at the fastest speed (deg)",
        "RMS path deviation there (m)",
        "time saturated there (s)",
        "reached P5 (all speeds)",
        "falsification rate random / sobol / cmaes",
        "mean simulations to falsify",
        "sampled violations",
        "P(violation) <=",
        "phase / gain / delay margin",
        "control step (ns)",
        "certified",
    ];
    let mut csv = Vec::new();
    let rows: Vec<Vec<String>> = study
        .rows
        .iter()
        .map(|r| {
            let f = r.at_speed(fastest);
            let reached: usize = (0..speeds.len()).map(|i| r.at_speed(i).reached).sum();
            let runs: usize = (0..speeds.len()).map(|i| r.at_speed(i).runs).sum();
            let n = r.sampling.simulations;
            let bound = clopper_pearson_upper(r.sampling.violations, n.max(1), s.confidence);
            let m = &r.margins;
            csv.push(CsvRow {
                law: r.entry.law.name(),
                gains: if r.entry.gains == GainSource::Hand { "hand" } else { "tuned" },
                tau_m_ms: Fixed(r.entry.tau_m * 1e3),
                speed: Fixed(speeds[fastest]),
                runs: f.runs,
                diverged: f.diverged,
                reached_p5: f.reached,
                peak_phi_mean_deg: Fixed(f.peak_phi.0),
                peak_phi_max_deg: Fixed(f.peak_phi_max),
                rms_path_deviation_m: Fixed(f.rms_dev),
                time_saturated_s: Fixed(f.time_saturated),
                samples: n,
                sampled_violations: r.sampling.violations,
                violation_upper_bound: Sci(bound),
                phase_margin_deg: Fixed(m.phase_margin_deg),
                gain_margin: Fixed(m.gain_margin),
                delay_margin_ms: Fixed(m.delay_margin_s * 1e3),
                control_step_ns: Fixed(r.control_step_ns),
            });
            vec![
                r.entry.law.name().to_string(),
                gains_text(r),
                ms(r.entry.tau_m),
                format!(
                    "{:.2} +- {:.2}{}",
                    f.peak_phi.0,
                    f.peak_phi.1,
                    if f.diverged > 0 { " (some diverged)" } else { "" }
                ),
                format!("{:.4}", f.rms_dev),
                format!("{:.3}", f.time_saturated),
                format!("{reached} of {runs}"),
                Method::ALL.iter().map(|&m| rate(r, m)).collect::<Vec<_>>().join(" / "),
                Method::ALL.iter().map(|&m| mean_sims(r, m)).collect::<Vec<_>>().join(" / "),
                format!("{} of {n}", r.sampling.violations),
                format!("{bound:.3e}"),
                format!(
                    "{}{:.1} deg / {:.2} / {:.2} ms",
                    if m.stable { "" } else { "UNSTABLE: " },
                    m.phase_margin_deg,
                    m.gain_margin,
                    m.delay_margin_s * 1e3
                ),
                format!("{:.0}", r.control_step_ns),
                certified_text(&r.certified),
            ]
        })
        .collect();
    md.table(&header, rows);
    md.para("The same figures, machine-readable: [comparison.csv](comparison.csv).");
    let mut notes: Vec<String> = Vec::new();
    for r in &study.rows {
        let why = match &r.certified {
            Certified::None(m) => format!("none certified: {m}"),
            Certified::NotSupported(m) => format!("not supported: {m}"),
            _ => continue,
        };
        let line = format!("- {}: {why}.", r.entry.law.name());
        if !notes.contains(&line) {
            notes.push(line);
        }
    }
    if !notes.is_empty() {
        md.para(&format!("Certified levels:\n\n{}", notes.join("\n")));
    }

    md.section("Where backstepping wins and where it loses");
    let mut taus: Vec<f64> = study.rows.iter().map(|r| r.entry.tau_m).collect();
    taus.dedup();
    md.para(
        "Per lag, the better of the tuned backstepping laws against the better of the tuned peers on each measure \
         (computed from the table above; equal within the digits shown counts as level). Only the backstepping laws \
         have a certified region here: the prover does not cover the peers' Lyapunov functions, so that column \
         cannot rank them.",
    );
    for &tau in &taus {
        let at: Vec<&Row> = study.rows.iter().filter(|r| r.entry.tau_m == tau).collect();
        let d = duels(&at, fastest, s.confidence);
        let list = |o: std::cmp::Ordering| {
            let v: Vec<String> = d.iter().filter(|x| x.outcome == o).map(duel_text).collect();
            if v.is_empty() { "none".to_string() } else { v.join("; ") }
        };
        md.line(format_args!("**At tau_m = {} ms.**", ms(tau)));
        md.line(format_args!("- Backstepping wins on {}.", list(std::cmp::Ordering::Greater)));
        md.line(format_args!("- Backstepping loses on {}.", list(std::cmp::Ordering::Less)));
        md.line(format_args!("- Level on {}.", list(std::cmp::Ordering::Equal)));
        md.blank();
    }

    md.section("Peak Phi against the motor lag");
    md.line(format_args!(
        "Each row at {} ms flown at {} m/s for every lag in {} ms ({} runs each, on the same seeds for every row): its gains \
         fixed, the plant's lag (and the lag-aware law's model of it) changed. Beyond its own lag a tuned law flies \
         gains chosen for another lag, as a vehicle whose motors differ from the datasheet does.\n",
        ms(first.entry.tau_m),
        study.speed,
        s.sweep_taus.iter().map(|t| ms(*t)).collect::<Vec<_>>().join(", "),
        s.sweep_runs
    ));
    md.figure("Mean peak Phi against the motor lag", "peak-phi-lag.svg");
    let mut header = vec!["law, gains".to_string()];
    header.extend(s.sweep_taus.iter().map(|t| format!("{} ms", ms(*t))));
    let h: Vec<&str> = header.iter().map(String::as_str).collect();
    md.table(
        &h,
        study.sweeps.iter().map(|sw| {
            let mut v = vec![sw.label.clone()];
            v.extend(sw.points.iter().map(|p| {
                let bad = p.runs - p.reached.min(p.runs);
                if p.diverged > 0 || bad > 0 {
                    format!("{:.2} ({} diverged, {} missed P5)", p.peak_phi.0, p.diverged, bad)
                } else {
                    format!("{:.2}", p.peak_phi.0)
                }
            }));
            v
        }),
    );

    md.section("The Monte Carlo study per speed");
    md.table(
        &[
            "law",
            "gains",
            "tau_m (ms)",
            "speed (m/s)",
            "diverged",
            "reached P5",
            "peak Phi mean +- std (deg)",
            "peak Phi max (deg)",
            "RMS path deviation (m)",
            "time saturated (s)",
        ],
        study.rows.iter().flat_map(|r| {
            (0..speeds.len()).map(move |i| {
                let f = r.at_speed(i);
                vec![
                    r.entry.law.name().to_string(),
                    if r.entry.gains == GainSource::Hand { "hand".to_string() } else { "tuned".to_string() },
                    ms(r.entry.tau_m),
                    speeds[i].to_string(),
                    format!("{} of {}", f.diverged, f.runs),
                    format!("{} of {}", f.reached, f.runs),
                    format!("{:.2} +- {:.2}", f.peak_phi.0, f.peak_phi.1),
                    format!("{:.2}", f.peak_phi_max),
                    format!("{:.4}", f.rms_dev),
                    format!("{:.3}", f.time_saturated),
                ]
            })
        }),
    );

    md.section("What this comparison leaves out");
    md.para(&format!(
        "- The PX4 port has no anti-windup from the allocator's saturation flags and no reference model: PX4 \
         freezes the rate integrator on a saturated axis, this port clips it at its limit only \
         (src/control/laws/px4.rs).\n\
         - INDI runs without the adaptation of the control effectiveness (Smeur et al. 2016): the \
         nominal mixer is its effectiveness, so the +-1 % model error is not learned.\n\
         {flown}\n\
         - The certified levels are lower bounds from coarse budgets; reports/roa has the fine ones at the paper's \
         gains.",
        flown = flown_line(study)
    ));

    md.section("Cross-validation against RotorPy");
    match rotorpy {
        Some((path, text)) => {
            md.line(format_args!(
                "The page below is [{path}]({}), included as written by `benches/peers/crossval.py` (RotorPy is \
                 not part of the test command); its headings are moved down two levels.\n",
                file_link(path)
            ));
            let mut fenced = false;
            for l in text.lines() {
                if l.trim_start().starts_with("```") {
                    fenced = !fenced;
                }
                if !fenced && l.starts_with('#') {
                    md.line(format_args!("##{l}"));
                } else {
                    md.line(format_args!("{l}"));
                }
            }
        }
        None => {
            md.para("Not included: no cross-validation page was given (`--rotorpy`).");
        }
    }
    Ok(vec![
        ReportFile::text("README.md", md.finish()),
        ReportFile::text("peak-phi-lag.svg", lag_figure(&study.sweeps, study.speed)),
        ReportFile::text("comparison.csv", super::table::to_string(csv)?),
    ])
}
