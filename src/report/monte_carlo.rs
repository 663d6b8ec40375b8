//! The Monte Carlo report: `README.md` with a table per speed, Figure 5
//! (Phi mean with a +-3 sigma band) and Figure 6 (desired and flown paths),
//! and CSVs of the statistics.

use serde::Serialize;

use crate::allocation::AllocatorKind;
use crate::control::LawKind;
use crate::params::Scenario;
use crate::report::RenderError;
use crate::report::page::Page;
use crate::report::svg::{Axes, Svg};
use crate::report::table::{self, Fixed, Plain};
use crate::report::{ReportFile, code_block};
use crate::study::lag::{LagPoint, LagStudy};
use crate::study::monte_carlo::{RunOutcome, StudyResult};
use crate::study::summary::{CORNER_WINDOW_S, SpeedSummary, claims, summarise};
use crate::study::tracking::{TrackingStudy, Variant};
use crate::units::RAD_S_TO_RPM;

const COLORS: [&str; 3] = ["#1f5fbf", "#d2462d", "#2a9d3a"];

/// One result as the tables and figures show it.
struct Curve<'a> {
    /// Its name in a table ("corrected", "corrected + ff").
    name: String,
    /// Its name in a legend ("corrected law").
    legend: String,
    result: &'a StudyResult,
    color: &'static str,
    /// Dash pattern of its lines (`None`: solid).
    dash: Option<&'static str>,
}

/// The curves of one result per law, in the report's colours.
fn curves(results: &[StudyResult]) -> Vec<Curve<'_>> {
    results
        .iter()
        .enumerate()
        .map(|(i, r)| Curve {
            name: r.law.to_string(),
            legend: format!("{} law", r.law),
            result: r,
            color: COLORS[i % COLORS.len()],
            dash: None,
        })
        .collect()
}

/// Legend entries per row, and the row pitch (px).
const LEGEND_PER_ROW: usize = 4;
const LEGEND_ROW: f64 = 20.0;

fn legend_rows(n: usize) -> f64 {
    n.div_ceil(LEGEND_PER_ROW).max(1) as f64
}

fn figure5(curves: &[Curve]) -> String {
    let speeds = &curves[0].result.speeds;
    let (pw, ph) = (360.0, 260.0);
    // 70 px between panels: the next panel's y label and tick numbers sit in the gap, clear of this one.
    let gap = 70.0;
    let rows = legend_rows(curves.len());
    let mut svg = Svg::new(
        70.0 + pw * speeds.len() as f64 + gap * (speeds.len() - 1) as f64 + 20.0,
        ph + 110.0 + LEGEND_ROW * (rows - 1.0),
    );
    // Many bands on one panel: fainter, so that the lines stay readable.
    let opacity = if curves.len() > COLORS.len() { 0.08 } else { 0.2 };
    for (si, speed) in speeds.iter().enumerate() {
        let mut ymax: f64 = 1.0;
        let mut tmax: f64 = 1.0;
        for c in curves {
            let r = c.result;
            for (b, st) in r.bins[si].iter().enumerate() {
                if st.phi_deg.n > 0 {
                    ymax = ymax.max(st.phi_deg.mean() + 3.0 * st.phi_deg.std());
                    tmax = tmax.max((b + 1) as f64 * r.bin_width);
                }
            }
        }
        let ax = Axes {
            left: 70.0 + si as f64 * (pw + gap),
            top: 40.0,
            width: pw,
            height: ph,
            x: (0.0, tmax),
            y: (0.0, ymax * 1.05),
            log_x: false,
            log_y: false,
        };
        svg.axes(&ax, &format!("v = {speed} m/s"), "t (s)", "Phi (deg)");
        for c in curves {
            let r = c.result;
            let (mut t, mut lo, mut hi, mut m) = (vec![], vec![], vec![], vec![]);
            for (b, st) in r.bins[si].iter().enumerate() {
                if st.phi_deg.n == 0 {
                    continue;
                }
                let (mu, sd) = (st.phi_deg.mean(), st.phi_deg.std());
                t.push((b as f64 + 0.5) * r.bin_width);
                m.push(mu);
                lo.push((mu - 3.0 * sd).max(0.0));
                hi.push(mu + 3.0 * sd);
            }
            svg.band(&ax, &t, &lo, &hi, c.color, opacity);
            let pts: Vec<(f64, f64)> = t.iter().copied().zip(m.iter().copied()).collect();
            svg.line(&ax, &pts, c.color, 1.2, c.dash);
        }
    }
    for (li, c) in curves.iter().enumerate() {
        svg.legend_dashed(
            80.0 + (li % LEGEND_PER_ROW) as f64 * 300.0,
            ph + 95.0 + (li / LEGEND_PER_ROW) as f64 * LEGEND_ROW,
            c.color,
            c.dash,
            &format!("{}: mean Phi, band +-3 sigma", c.legend),
        );
    }
    svg.finish()
}

/// Oblique projection of (x, y, z) for Figure 6.
fn project(p: [f64; 3]) -> (f64, f64) {
    let (c, s) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
    (p[0] - p[1] * c * 0.6, p[2] + p[1] * s * 0.6)
}

/// A map from (x, y, z) to page-plane coordinates.
type Projection = fn([f64; 3]) -> (f64, f64);

/// Figure 6: the desired path (`desired`, per speed index, with its legend
/// text) and each curve's flown path of run 0, in an oblique and a top view.
fn figure6(scenario: &Scenario, curves: &[Curve], desired: &[Vec<[f64; 3]>], desired_legend: &str) -> String {
    let speeds = &curves[0].result.speeds;
    let (pw, ph) = (340.0, 280.0);
    // 70 px between panels, as in Figure 5: a panel's y label sits in the gap, clear of its neighbour.
    let gap = 70.0;
    let rows = legend_rows(curves.len() + 1);
    let mut svg =
        Svg::new(70.0 + (pw + gap) * speeds.len() as f64, 2.0 * (ph + 70.0) + 60.0 + LEGEND_ROW * (rows - 1.0));
    // Row 1: oblique view of (x, y, z); row 2: top view (x, y).
    let views: [(&str, &str, &str, Projection); 2] = [
        ("oblique view", "x - 0.52 y (m)", "z + 0.3 y (m)", project),
        ("top view", "x (m)", "y (m)", |p| (p[0], p[1])),
    ];
    for (row, (view, xl, yl, proj)) in views.iter().enumerate() {
        let waypoints: Vec<(f64, f64)> = scenario.mission().waypoints.iter().map(|w| proj([w.x, w.y, w.z])).collect();
        let mut lo = (f64::INFINITY, f64::INFINITY);
        let mut hi = (f64::NEG_INFINITY, f64::NEG_INFINITY);
        let mut grow = |p: (f64, f64)| {
            lo = (lo.0.min(p.0), lo.1.min(p.1));
            hi = (hi.0.max(p.0), hi.1.max(p.1));
        };
        waypoints.iter().for_each(|p| grow(*p));
        desired.iter().flatten().for_each(|p| grow(proj(*p)));
        for c in curves {
            for fp in &c.result.paths {
                fp.points.iter().for_each(|p| grow(proj(*p)));
            }
        }
        let pad = 0.05 * (hi.0 - lo.0).max(hi.1 - lo.1).max(1e-3);
        for (si, speed) in speeds.iter().enumerate() {
            let ax = Axes {
                left: 70.0 + si as f64 * (pw + gap),
                top: 40.0 + row as f64 * (ph + 70.0),
                width: pw,
                height: ph,
                x: (lo.0 - pad, hi.0 + pad),
                y: (lo.1 - pad, hi.1 + pad),
                log_x: false,
                log_y: false,
            };
            svg.axes(&ax, &format!("v = {speed} m/s, run 0, {view}"), xl, yl);
            let reference: Vec<(f64, f64)> =
                desired.get(si).map_or(&[][..], |d| &d[..]).iter().map(|p| proj(*p)).collect();
            svg.line(&ax, &reference, "#222", 1.5, Some("5,3"));
            // Waypoints that project onto the same point share one label ("P1, P2").
            let mut labels: Vec<((f64, f64), String)> = Vec::new();
            for (k, p) in waypoints.iter().enumerate() {
                match labels.iter_mut().find(|(q, _)| (q.0 - p.0).abs() < 1e-9 && (q.1 - p.1).abs() < 1e-9) {
                    Some((_, l)) => l.push_str(&format!(", P{}", k + 1)),
                    None => labels.push((*p, format!("P{}", k + 1))),
                }
            }
            for ((x, y), l) in &labels {
                svg.marker(&ax, *x, *y, "#222", l);
            }
            for c in curves {
                if let Some(fp) = c.result.paths.iter().find(|p| p.speed_index == si) {
                    let pts: Vec<(f64, f64)> = fp.points.iter().map(|p| proj(*p)).collect();
                    svg.line(&ax, &pts, c.color, 1.3, c.dash);
                }
            }
        }
    }
    let y = 2.0 * (ph + 70.0) + 40.0;
    let at = |i: usize| (80.0 + (i % LEGEND_PER_ROW) as f64 * 280.0, y + (i / LEGEND_PER_ROW) as f64 * LEGEND_ROW);
    let (x0, y0) = at(0);
    svg.legend_dashed(x0, y0, "#222", Some("5,3"), desired_legend);
    for (li, c) in curves.iter().enumerate() {
        let (x, y) = at(li + 1);
        svg.legend_dashed(x, y, c.color, c.dash, &format!("flown, {}", c.legend));
    }
    svg.finish()
}

/// The waypoint polyline, the same at every speed: Figure 6's desired path of the linear reference.
fn waypoint_paths(scenario: &Scenario, speeds: usize) -> Vec<Vec<[f64; 3]>> {
    let w: Vec<[f64; 3]> = scenario.mission().waypoints.iter().map(|w| [w.x, w.y, w.z]).collect();
    vec![w; speeds]
}

/// One row of `stats_<law>.csv`: one time bin at one speed.
#[derive(Serialize)]
struct StatsRow {
    speed_m_s: Plain<f64>,
    t_start_s: Fixed<3>,
    samples: u64,
    phi_mean_deg: Fixed<6>,
    phi_std_deg: Fixed<6>,
    position_error_mean_m: Fixed<6>,
    position_error_std_m: Fixed<6>,
    saturated_fraction: Fixed<6>,
}

fn stats_csv(r: &StudyResult) -> Result<String, csv::Error> {
    let rows = r.speeds.iter().enumerate().flat_map(|(si, &speed)| {
        r.bins[si].iter().enumerate().filter(|(_, st)| st.phi_deg.n > 0).map(move |(b, st)| StatsRow {
            speed_m_s: Plain(speed),
            t_start_s: Fixed(b as f64 * r.bin_width),
            samples: st.phi_deg.n,
            phi_mean_deg: Fixed(st.phi_deg.mean()),
            phi_std_deg: Fixed(st.phi_deg.std()),
            position_error_mean_m: Fixed(st.position_error.mean()),
            position_error_std_m: Fixed(st.position_error.std()),
            saturated_fraction: Fixed(st.saturated.mean()),
        })
    });
    table::to_string(rows)
}

/// One row of `runs_<law>.csv`: one run's figures and its seed.
#[derive(Serialize)]
struct RunRow {
    speed_m_s: Plain<f64>,
    run: usize,
    seed: u64,
    outcome: String,
    peak_phi_deg: Fixed<4>,
    rms_path_dev_m: Fixed<5>,
    max_path_dev_m: Fixed<5>,
    time_to_p5_s: Option<Fixed<3>>,
    time_saturated_s: Fixed<3>,
    final_distance_m: Fixed<5>,
    rotor_rpm_min: Fixed<1>,
    rotor_rpm_max: Fixed<1>,
    thrust_min_n: Fixed<4>,
    thrust_max_n: Fixed<4>,
}

fn runs_csv(r: &StudyResult) -> Result<String, csv::Error> {
    table::to_string(r.runs.iter().map(|x| RunRow {
        speed_m_s: Plain(r.speeds[x.speed_index]),
        run: x.run,
        seed: x.seed,
        outcome: match &x.outcome {
            RunOutcome::Completed => "completed".to_string(),
            RunOutcome::Diverged { time, .. } => format!("diverged@{time:.3}s"),
        },
        peak_phi_deg: Fixed(x.peak_phi_deg),
        rms_path_dev_m: Fixed(x.rms_path_deviation),
        max_path_dev_m: Fixed(x.max_path_deviation),
        time_to_p5_s: x.time_to_p5.map(Fixed),
        time_saturated_s: Fixed(x.time_saturated),
        final_distance_m: Fixed(x.final_distance),
        rotor_rpm_min: Fixed(x.rotor_rpm_range[0]),
        rotor_rpm_max: Fixed(x.rotor_rpm_range[1]),
        thrust_min_n: Fixed(x.thrust_range[0]),
        thrust_max_n: Fixed(x.thrust_range[1]),
    }))
}

/// The report's files for one result per law (README.md, figures, CSVs);
/// `command` is the command line that produced it.
pub fn render(scenario: &Scenario, results: &[StudyResult], command: &str) -> Result<Vec<ReportFile>, RenderError> {
    render_campaign(scenario, results, None, None, command)
}

/// [`render`] with the section "Where the motor lag bites" (its sweep, and
/// the study at the lag where the corrected law's flight degrades, with its
/// own Figure 5 overlay `fig5_lag_phi.svg`) and the min-snap section
/// (its tables, `fig5_minsnap_phi.svg`, `fig6_minsnap_paths.svg`, the
/// feed-forward's lag sweep and `runs_minsnap_<law>[-ff].csv`).
pub fn render_campaign(
    scenario: &Scenario,
    results: &[StudyResult],
    lag: Option<&LagStudy>,
    tracking: Option<&TrackingStudy>,
    command: &str,
) -> Result<Vec<ReportFile>, RenderError> {
    if results.is_empty() {
        return Err(RenderError::Empty);
    }
    let n = results[0].speeds.len();
    let mut files = vec![
        ReportFile::text("fig5_phi.svg", figure5(&curves(results))),
        ReportFile::text(
            "fig6_paths.svg",
            figure6(scenario, &curves(results), &waypoint_paths(scenario, n), "desired path P1-P5"),
        ),
    ];
    for r in results {
        files.push(ReportFile::text(format!("stats_{}.csv", r.law), stats_csv(r)?));
        files.push(ReportFile::text(format!("runs_{}.csv", r.law), runs_csv(r)?));
    }
    let mut md = markdown(scenario, results, command);
    if let Some(l) = lag {
        md.push_str(&lag_section(l));
        if !l.results.is_empty() {
            files.push(ReportFile::text("fig5_lag_phi.svg", figure5(&curves(&l.results))));
        }
    }
    if let Some(t) = tracking.filter(|t| !t.results.is_empty()) {
        md.push_str(&tracking_section(scenario, t));
        let c = tracking_curves(t);
        let desired = t.results[0]
            .1
            .speeds
            .iter()
            .map(|&v| {
                let sc = t.results[0].0.scenario(scenario, t.reference).ok()?;
                match sc.reference(v).ok()? {
                    crate::sim::MissionPath::MinSnap(m) => {
                        Some(m.sampled(0.05).iter().map(|p| [p.x, p.y, p.z]).collect())
                    }
                    crate::sim::MissionPath::Linear(_) => None,
                }
            })
            .collect::<Option<Vec<Vec<[f64; 3]>>>>()
            .unwrap_or_default();
        files.push(ReportFile::text("fig5_minsnap_phi.svg", figure5(&c)));
        files.push(ReportFile::text(
            "fig6_minsnap_paths.svg",
            figure6(scenario, &c, &desired, "desired min-snap trajectory"),
        ));
        for (v, r) in &t.results {
            files.push(ReportFile::text(format!("runs_minsnap_{}.csv", v.slug()), runs_csv(r)?));
        }
    }
    files.push(ReportFile::text("README.md", md));
    Ok(files)
}

/// The table of every curve's figures at speed index `si`.
fn speed_table(md: &mut Page, curves: &[Curve], si: usize) {
    md.line(format_args!("| law | runs | diverged | peak Phi mean +- std (deg) | peak Phi max (deg) | RMS path dev (m) | max path dev (m) | reached P5 | time to P5 (s) | time saturated (s) | max final dist (m) | rotor rpm range | thrust range (N) |"));
    md.line(format_args!("|---|---|---|---|---|---|---|---|---|---|---|---|---|"));
    for c in curves {
        let s = summarise(c.result, si);
        md.line(format_args!("| {} | {} | {} | {:.3} +- {:.3} | {:.3} | {:.4} | {:.4} | {}/{} | {:.2} | {:.3} | {:.4} | {:.0}-{:.0} | {:.2}-{:.2} |",
            c.name,
            s.runs,
            s.diverged,
            s.peak_phi.0,
            s.peak_phi.1,
            s.peak_phi_max,
            s.rms_dev,
            s.max_dev,
            s.reached,
            s.runs,
            s.time_to_p5,
            s.time_saturated,
            s.final_distance_max,
            s.rotor_rpm.0,
            s.rotor_rpm.1,
            s.thrust.0,
            s.thrust.1));
    }
}

/// A sweep's cells of a table row: the mean peak Phi (deg) at each lag, with
/// the runs that diverged or missed P5 in brackets, then where it degrades.
fn sweep_cells(points: &[LagPoint], degraded_at: Option<f64>) -> String {
    let mut cells: Vec<String> = points
        .iter()
        .map(|p| {
            let bad = p.diverged.max(p.runs - p.reached);
            if bad > 0 { format!("{:.1} ({bad})", p.peak_phi.0) } else { format!("{:.1}", p.peak_phi.0) }
        })
        .collect();
    cells.push(degraded_at.map_or("not in the range".to_string(), |t| format!("{:.0} ms", t * 1000.0)));
    cells.join(" | ")
}

/// The per-allocator sweep table: mean peak Phi per (law, allocator) and lag.
fn allocator_table(md: &mut Page, l: &LagStudy) {
    let Some(first) = l.by_allocator.first() else { return };
    let taus: Vec<String> = first.points.iter().map(|p| format!("{:.0}", p.tau_m * 1000.0)).collect();
    md.line(format_args!(
        "\n### The lag's share and the allocator's\n\n\
         The same sweep with each allocator ({} runs per cell, the same seeds): mean peak Phi (deg), with the \
         runs that diverged or missed P5 in brackets, and the first lag where the flight degrades. Along a row only \
         the lag changes; down a column of one law only the allocator. `exact` is the default (each torque axis \
         between zero and its demand), `exact-wls` the unbounded QP that was the default before; the lag-aware law \
         allocates a wrench rate, for which the two QPs are one problem, so it is flown with `exact` and `clip` \
         only.\n",
        crate::study::lag::LAG_SWEEP_RUNS
    ));
    md.line(format_args!("| law | allocator | {} ms | degrades at |", taus.join(" ms | ")));
    md.line(format_args!("|---|---|{}---|", "---|".repeat(taus.len())));
    for s in &l.by_allocator {
        md.line(format_args!(
            "| {} | {} | {} |",
            s.law.name(),
            s.allocator.name(),
            sweep_cells(&s.points, s.degraded_at)
        ));
    }
    let find = |law: LawKind, a: AllocatorKind| l.by_allocator.iter().find(|s| s.law == law && s.allocator == a);
    let at = |s: Option<&crate::study::lag::AllocatorSweep>| {
        s.map_or("-".to_string(), |s| {
            s.degraded_at.map_or("nowhere in the swept range".into(), |t| format!("at {:.0} ms", t * 1000.0))
        })
    };
    md.line(format_args!(
        "\nThe corrected law degrades {} with `exact-wls`, {} with `exact`, {} with `clip` and {} with `px4`; the \
         lag-aware law {} with `exact` and {} with `clip`. Where the corrected law's rows part at one \
         lag, the difference is the allocator's; what the rows share is the lag's.\n",
        at(find(LawKind::Corrected, AllocatorKind::ExactWls)),
        at(find(LawKind::Corrected, AllocatorKind::Exact)),
        at(find(LawKind::Corrected, AllocatorKind::Clip)),
        at(find(LawKind::Corrected, AllocatorKind::Px4)),
        at(find(LawKind::LagAware, AllocatorKind::Exact)),
        at(find(LawKind::LagAware, AllocatorKind::Clip))
    ));
}

fn lag_section(l: &LagStudy) -> String {
    let mut md = Page::new();
    md.blank().section("Where the motor lag bites");
    md.line(format_args!(
        "The {} law flies the mission at {} m/s with the scenario's allocator `{}`, {} runs per motor time constant \
         (the study's seeds, every uncertainty on). Its flight counts as degraded at the first lag where the mean peak \
         Phi is more than {} times its value at {} ms, or a run diverges or misses P5.\n\n| tau_m (ms) | peak Phi mean \
         +- std (deg) | max (deg) | diverged | reached P5 | mean time saturated (s) |\n|---|---|---|---|---|---|",
        l.law.name(),
        l.speed,
        l.allocator.name(),
        crate::study::lag::LAG_SWEEP_RUNS,
        crate::study::lag::DEGRADED_FACTOR,
        l.sweep.first().map_or(f64::NAN, |p| p.tau_m * 1000.0)
    ));
    for p in &l.sweep {
        md.line(format_args!(
            "| {:.0} | {:.2} +- {:.2} | {:.2} | {} | {}/{} | {:.3} |",
            p.tau_m * 1000.0,
            p.peak_phi.0,
            p.peak_phi.1,
            p.peak_phi_max,
            p.diverged,
            p.reached,
            p.runs,
            p.time_saturated
        ));
    }
    allocator_table(&mut md, l);
    match l.degraded_at {
        None => {
            md.line(format_args!("\nWith `{}` it does not degrade in the swept range.\n", l.allocator.name()));
        }
        Some(tau) => {
            md.line(format_args!(
                "\nWith `{}` it degrades at tau_m = {:.0} ms. The paper's study there, every law on the same seeds and \
                 the same allocator:\n",
                l.allocator.name(),
                tau * 1000.0
            ));
            if let Some(r0) = l.results.first() {
                for (si, speed) in r0.speeds.iter().enumerate() {
                    md.line(format_args!("### v = {speed} m/s at tau_m = {:.0} ms\n", tau * 1000.0));
                    speed_table(&mut md, &curves(&l.results), si);
                    md.blank();
                }
            }
            md.line(format_args!(
                "\nTime saturated: the allocator could not meet the demand; for the lag-aware law, the wrench rate it \
                 commands (where its proof does not hold).\n"
            ));
            md.line(format_args!("\n![Figure 5 at tau_m = {:.0} ms: Phi mean and +-3 sigma band per speed, every law](fig5_lag_phi.svg)\n",
                tau * 1000.0));
        }
    }
    md.finish()
}

fn markdown(scenario: &Scenario, results: &[StudyResult], command: &str) -> String {
    let mut md = Page::new();
    let r0 = &results[0];
    md.heading(1, "Monte Carlo study (paper section 5)");
    md.line(format_args!("Generated by:\n\n{}\n", code_block("sh", command)));
    md.line(format_args!(
        "Configuration hash {} (FNV-1a of the canonical scenario TOML that ran, attitude_control.law included; \
         base scenario: {}), study seed {}, {} runs per speed, bins of {} s. Each run draws its own model error \
         (+-{:.0} % on J, k_f, k_tau), sensor biases and noise and Gauss-Markov disturbances from its seed; every law \
         flies the same seeds, so differences are the law's. Reference: {}; attitude feed-forward: {}.\n",
        results.iter().map(|r| format!("`{}` ({} law)", r.config_hash, r.law)).collect::<Vec<_>>().join(", "),
        scenario.origin(),
        r0.seed,
        r0.runs_per_speed,
        r0.bin_width,
        scenario.model_error() * 100.0,
        match scenario.mission().reference {
            crate::sim::ReferenceKind::Linear =>
                "the paper's, linear along the polyline (`mission.reference = \"linear\"`)",
            crate::sim::ReferenceKind::MinSnap =>
                "a min-snap trajectory through the waypoints (`mission.reference = \"minsnap\"`)",
        },
        if scenario.attitude().feed_forward { "on" } else { "off (the paper's setting)" }
    ));
    md.line(format_args!(
        "![Figure 5: Phi against time](fig5_phi.svg)\n\n![Figure 6: desired and flown paths](fig6_paths.svg)\n"
    ));
    for (si, speed) in r0.speeds.iter().enumerate() {
        md.line(format_args!("## v = {speed} m/s\n"));
        speed_table(&mut md, &curves(results), si);
        md.blank();
    }
    md.section("Section 5's claims, checked on these runs");
    let interior = scenario.mission().waypoints.len().saturating_sub(1);
    let corners: Vec<String> = (2..=interior).map(|k| format!("P{k}")).collect();
    let corners = match corners.len() {
        0 => "no interior waypoint".to_string(),
        1 => corners[0].clone(),
        n => format!("{} or {}", corners[..n - 1].join(", "), corners[n - 1]),
    };
    for r in results {
        let c = claims(scenario, r);
        let yes = |b: bool| if b { "yes" } else { "no" };
        let list = |f: &dyn Fn(&SpeedSummary) -> String| c.speeds.iter().map(f).collect::<Vec<_>>().join(", ");
        md.line(format_args!(
            "- {} law: peak Phi grows with speed: **{}** ({}); path deviation grows with speed: **{}** (RMS {}); \
             the largest mean Phi follows a change of direction (within {} s after {}) at {} of {} speeds; \
             thrust stayed in [{}, {}] N and rotor speeds in {:.0}-{:.0} rpm in every run: **{}**.",
            r.law,
            yes(c.peak_phi_grows),
            list(&|s| format!("{:.2}", s.peak_phi.0)),
            yes(c.path_deviation_grows),
            list(&|s| format!("{:.4}", s.rms_dev)),
            CORNER_WINDOW_S,
            corners,
            c.corner_peaks,
            r.speeds.len(),
            scenario.position().f_min,
            scenario.position().f_max,
            scenario.vehicle().speed_min * RAD_S_TO_RPM,
            scenario.vehicle().speed_max * RAD_S_TO_RPM,
            yes(c.within_limits)
        ));
    }
    md.line(format_args!("\nThe paper's caption calls Phi \"the Euler angle function (Equation 3)\"; it is eq. 7. The paper gives no numbers \
         for Figure 5, so the comparison is qualitative; the path lag it describes comes from its position law damping the \
         absolute velocity (no velocity reference), which this implementation keeps.\n"));
    let diverged: Vec<String> = results
        .iter()
        .flat_map(|r| {
            r.runs.iter().filter_map(move |x| match &x.outcome {
                RunOutcome::Diverged { time, reason } => Some(format!(
                    "- {} law, v = {} m/s, run {} (seed {}): t = {time:.3} s, {reason}",
                    r.law, r.speeds[x.speed_index], x.run, x.seed
                )),
                RunOutcome::Completed => None,
            })
        })
        .collect();
    md.section("Diverged runs");
    if diverged.is_empty() {
        md.line(format_args!("None.\n"));
    } else {
        md.line(format_args!("{}\n", diverged.join("\n")));
    }
    md.section("Performance");
    for r in results {
        if r.shard_count > 1 {
            // Merged: the shards ran elsewhere, on machines and thread counts this report does not know.
            md.line(format_args!(
                "- {} law: {} control steps, {:.2} s of run time summed over {} shards",
                r.law, r.steps, r.wall_seconds, r.shard_count
            ));
        } else {
            md.line(format_args!(
                "- {} law: {} control steps in {:.2} s wall ({:.2} M steps/s, {} threads)",
                r.law,
                r.steps,
                r.wall_seconds,
                r.steps as f64 / r.wall_seconds / 1e6,
                if r.threads == 0 { "an unrecorded number of".to_string() } else { r.threads.to_string() }
            ));
        }
    }
    md.line(format_args!(
        "\nPer-bin statistics are in `stats_<law>.csv`, per-run figures (with each run's seed, to replay it with \
         `quadstep simulate --speed <v> --seed <seed>`) in `runs_<law>.csv`."
    ));
    md.finish()
}

/// The tracking study's curves: a colour per law, dashed without feed-forward.
fn tracking_curves(t: &TrackingStudy) -> Vec<Curve<'_>> {
    t.results
        .iter()
        .map(|(v, r)| Curve {
            name: v.label(),
            legend: format!("{} law{}", v.law.name(), if v.feed_forward { " + ff" } else { "" }),
            result: r,
            color: match v.law {
                LawKind::Paper => "#7f7f7f",
                LawKind::Corrected => "#1f5fbf",
                LawKind::LagAware => "#d2462d",
                LawKind::Se3 => "#2a9d3a",
                _ => "#8e44ad",
            },
            dash: if v.feed_forward { None } else { Some("6,3") },
        })
        .collect()
}

/// `a / b` to two places, or `-` where it is not defined.
fn ratio(a: f64, b: f64) -> String {
    if b > 0.0 && a.is_finite() { format!("{:.2}", a / b) } else { "-".into() }
}

fn tracking_section(scenario: &Scenario, t: &TrackingStudy) -> String {
    let mut md = Page::new();
    let c = tracking_curves(t);
    let r0 = &t.results[0].1;
    md.blank().section("The min-snap mission: tracking a moving attitude with feed-forward");
    md.line(format_args!(
        "The same study (the same seeds and uncertainty, allocator `{}`, tau_m = {:.0} ms) flown on a minimum-snap \
         trajectory through the same waypoints (`mission.reference = \"minsnap\"`: position to snap continuous, the \
         speed its average, after RotorPy's MinSnap), each law without its attitude feed-forward (dashed) and with it \
         (solid; `attitude_control.feed_forward = true`: the desired rate w_d and its derivatives from the position \
         loop's derivative, T5-T9 in reports/derivation.md). The paper law has none. The SE(3) law (Lee et al. 2010) \
         flies at its hand gains both ways, as the field's tracking controller. Configuration hashes: {}.\n",
        scenario.allocation().allocator.name(),
        scenario.vehicle().tau_m * 1000.0,
        t.results.iter().map(|(v, r)| format!("`{}` ({})", r.config_hash, v.label())).collect::<Vec<_>>().join(", ")
    ));
    md.line(format_args!(
        "![Figure 5 on the min-snap mission: Phi against time](fig5_minsnap_phi.svg)\n\n![Figure 6 on the min-snap \
         mission: desired and flown paths](fig6_minsnap_paths.svg)\n"
    ));
    for (si, speed) in r0.speeds.iter().enumerate() {
        md.line(format_args!("### Min-snap, v = {speed} m/s\n"));
        speed_table(&mut md, &c, si);
        md.blank();
    }
    // What the feed-forward buys, from the tables above and one noiseless run per row.
    let speeds = &r0.speeds;
    let peak = |law: LawKind, ff: bool, si: usize| t.result(law, ff).map_or(f64::NAN, |r| summarise(r, si).peak_phi.0);
    let header = speeds.iter().map(|v| format!("{v} m/s")).collect::<Vec<_>>();
    md.line(format_args!("### What the feed-forward buys\n"));
    md.line(format_args!(
        "Mean peak Phi with feed-forward over the same law's without it, and the peak Phi of one run with no model \
         error, sensor error or disturbance (the reference's share; what the feed-forward cannot remove is the rest):\n"
    ));
    md.line(format_args!(
        "| law | with / without ({}) | noiseless peak Phi without (deg) | noiseless peak Phi with (deg) |",
        header.join(", ")
    ));
    md.line(format_args!("|---|---|---|---|"));
    let noiseless = |law: LawKind, ff: bool| -> String {
        t.results
            .iter()
            .position(|(v, _)| v.law == law && v.feed_forward == ff)
            .and_then(|i| t.noiseless.get(i))
            .map_or("-".into(), |row| {
                row.iter().map(|p| p.map_or("diverged".into(), |p| format!("{p:.4}"))).collect::<Vec<_>>().join(", ")
            })
    };
    let ff_laws: Vec<LawKind> = t.results.iter().filter(|(v, _)| v.feed_forward).map(|(v, _)| v.law).collect();
    for &law in &ff_laws {
        let ratios: Vec<String> =
            (0..speeds.len()).map(|si| ratio(peak(law, true, si), peak(law, false, si))).collect();
        md.line(format_args!(
            "| {} | {} | {} | {} |",
            law.name(),
            ratios.join(", "),
            noiseless(law, false),
            noiseless(law, true)
        ));
    }
    let last = speeds.len() - 1;
    let fifth: Vec<String> = ff_laws
        .iter()
        .map(|&l| {
            let q = peak(l, true, last) / peak(l, false, last);
            format!(
                "{} {}",
                l.name(),
                if q <= 0.2 { format!("{q:.2}, a fifth or less") } else { format!("{q:.2}, more than a fifth") }
            )
        })
        .collect();
    md.line(format_args!(
        "\nAt {} m/s the feed-forward leaves {} of the mean peak Phi.",
        speeds[last],
        fifth.join("; ")
    ));
    let cmp = |a: (LawKind, bool), b: (LawKind, bool)| -> Option<String> {
        t.result(a.0, a.1)?;
        t.result(b.0, b.1)?;
        let d: Vec<String> =
            (0..speeds.len()).map(|si| format!("{:+.3}", peak(a.0, a.1, si) - peak(b.0, b.1, si))).collect();
        let worse = (0..speeds.len()).filter(|&si| peak(a.0, a.1, si) > peak(b.0, b.1, si)).count();
        Some(format!(
            "{} minus {}: {} deg at {} ({})",
            Variant { law: a.0, feed_forward: a.1 }.label(),
            Variant { law: b.0, feed_forward: b.1 }.label(),
            d.join(", "),
            header.join(", "),
            match worse {
                0 => "no worse at any speed".to_string(),
                w if w == speeds.len() => "worse at every speed".to_string(),
                w => format!("worse at {w} of {} speeds", speeds.len()),
            }
        ))
    };
    let lines: Vec<String> = [
        cmp((LawKind::LagAware, true), (LawKind::Corrected, true)),
        cmp((LawKind::Corrected, true), (LawKind::Se3, true)),
        cmp((LawKind::LagAware, true), (LawKind::Se3, true)),
        cmp((LawKind::Corrected, true), (LawKind::Se3, false)),
    ]
    .into_iter()
    .flatten()
    .map(|l| format!("- {l}."))
    .collect();
    if !lines.is_empty() {
        md.line(format_args!("\nDifferences of the mean peak Phi:\n\n{}\n", lines.join("\n")));
    }
    if !t.sweeps.is_empty() {
        let taus: Vec<String> = t.sweeps[0].points.iter().map(|p| format!("{:.0}", p.tau_m * 1000.0)).collect();
        md.line(format_args!(
            "### The feed-forward under a longer motor lag\n\nThe lag sweep of the section above on the min-snap \
             mission at {} m/s ({} runs per cell, the same seeds): mean peak Phi (deg), with the runs that diverged or \
             missed P5 in brackets, and the first lag where the flight degrades (mean peak Phi more than {} times its \
             value at {} ms, or a run lost). The feed-forward is computed from the measured attitude, rate and rotor \
             speeds, so it closes a second loop around the rotors; where the lag is not known, leave it off.\n",
            t.speed,
            crate::study::lag::LAG_SWEEP_RUNS,
            crate::study::lag::DEGRADED_FACTOR,
            taus.first().map_or("-", |s| s.as_str())
        ));
        md.line(format_args!("| law | {} ms | degrades at |", taus.join(" ms | ")));
        md.line(format_args!("|---|{}---|", "---|".repeat(taus.len())));
        for s in &t.sweeps {
            md.line(format_args!("| {} | {} |", s.variant.label(), sweep_cells(&s.points, s.degraded_at)));
        }
        // "Degrades" is against the row's own value at the shortest lag; what an
        // engineer chooses between is the two rows of one law at the same lag.
        let mut better = Vec::new();
        for s in t.sweeps.iter().filter(|s| s.variant.feed_forward) {
            let Some(off) = t.sweeps.iter().find(|o| o.variant.law == s.variant.law && !o.variant.feed_forward) else {
                continue;
            };
            let kept = s
                .points
                .iter()
                .zip(&off.points)
                .take_while(|(p, q)| p.peak_phi.0 < q.peak_phi.0 && p.diverged == 0 && p.reached == p.runs)
                .last();
            better.push(match kept {
                Some((p, _)) if p.tau_m == s.points.last().map_or(f64::NAN, |l| l.tau_m) => {
                    format!("the {} law at every swept lag", s.variant.law.name())
                }
                Some((p, _)) => format!("the {} law up to {:.0} ms", s.variant.law.name(), p.tau_m * 1000.0),
                None => format!("the {} law at no swept lag", s.variant.law.name()),
            });
        }
        if !better.is_empty() {
            md.line(format_args!(
                "\nWith the feed-forward the mean peak Phi is below the same law's without it, every run kept, for {}.",
                better.join(" and ")
            ));
        }
        md.blank();
    }
    let perf: Vec<String> = t
        .results
        .iter()
        .map(|(v, r)| {
            format!(
                "- {}: {} control steps in {:.2} s wall ({:.2} M steps/s, {} threads)",
                v.label(),
                r.steps,
                r.wall_seconds,
                r.steps as f64 / r.wall_seconds.max(1e-9) / 1e6,
                r.threads
            )
        })
        .collect();
    md.line(format_args!("### Performance of the min-snap study\n\n{}\n", perf.join("\n")));
    md.line(format_args!(
        "Per-run figures of the min-snap study are in `runs_minsnap_<law>[-ff].csv`; replay a run with `quadstep \
         simulate --reference minsnap [--feed-forward] --law <law> --speed <v> --seed <seed>`.\n"
    ));
    md.finish()
}
