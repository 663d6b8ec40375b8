//! The gain-region report: heatmaps per motor time constant and law, and
//! a Markdown summary of the stable region.

use serde::Serialize;

use crate::control::LawKind;
use crate::params::Scenario;
use crate::report::RenderError;
use crate::report::page::Page;
use crate::report::svg::{Axes, Svg, blues};
use crate::report::table::{self, Fixed, Hex, Plain};
use crate::report::{ReportFile, code_block};
use crate::study::gain_region::{
    CONVERGED_HOLD_S, CONVERGED_PHI_DEG, CONVERGED_RATE, Cell, GainRegionStudy, HOLD_POINT, Sweep, initial_conditions,
};
use crate::study::margins::Margins;
use crate::units::RAD_S_TO_RPM;

/// One heatmap panel of a sweep: cell `(i5, i6)` fills the `i5`-th of
/// `k5.len()` equal columns and the `i6`-th of `k6.len()` equal rows of `ax`
/// (the grid is log-spaced, so the log axes' ticks fall where they belong),
/// coloured by `value` on `[lo, hi]` (pink where it is `None`), with a black
/// square where the hover linearisation is unstable.
pub fn heat(svg: &mut Svg, ax: &Axes, s: &Sweep, value: &dyn Fn(&Cell) -> Option<f64>, lo: f64, hi: f64) {
    let (n5, n6) = (s.k5.len(), s.k6.len());
    let (w, h) = (ax.width / n5 as f64, ax.height / n6 as f64);
    for (idx, c) in s.cells.iter().enumerate() {
        let (i5, i6) = (idx % n5, idx / n5);
        let x = ax.left + i5 as f64 * w;
        let y = ax.top + ax.height - (i6 + 1) as f64 * h;
        let fill = match value(c) {
            Some(v) if v.is_finite() => blues((v - lo) / (hi - lo)),
            _ => "#f4d6cc".to_string(),
        };
        svg.rect(x, y, w + 0.3, h + 0.3, &fill);
        if !c.linear_stable {
            svg.rect(x + w * 0.4, y + h * 0.4, w * 0.2, h * 0.2, "#000");
        }
    }
}

fn figure(s: &Sweep, scenario: &Scenario) -> String {
    let [k5, k6] = scenario.attitude().primary(s.law.builtin());
    figure_marked(s, scenario, &format!("scenario ({k5}, {k6})"), &[])
}

/// The axis labels of a sweep of `law`: k5, k6, or a peer law's own two
/// gains with their units.
pub fn gain_axis_labels(law: &crate::control::LawName) -> [String; 2] {
    match law.builtin() {
        Some(l) if !l.backstepping() => {
            let (n, u) = (l.gain_names(), l.gain_units());
            [format!("{} ({})", n[0], u[0]), format!("{} ({})", n[1], u[1])]
        }
        _ => ["k5".into(), "k6".into()],
    }
}

/// The heatmaps of one sweep with the scenario's (k5, k6) marked (labelled
/// `label`) and the extra `(k5, k6, colour, label)` points too.
pub fn figure_marked(s: &Sweep, scenario: &Scenario, label: &str, extra: &[(f64, f64, &str, String)]) -> String {
    let (pw, ph) = (360.0, 320.0);
    let mut svg = Svg::new(2.0 * pw + 290.0, ph + 120.0);
    let mk = |left: f64| Axes {
        left,
        top: 40.0,
        width: pw,
        height: ph,
        x: (s.k5[0], *s.k5.last().unwrap_or(&1.0)),
        y: (s.k6[0], *s.k6.last().unwrap_or(&1.0)),
        log_x: true,
        log_y: true,
    };
    let a1 = mk(70.0);
    let a2 = mk(70.0 + pw + 145.0);
    let total = s.cells.first().map_or(1, |c| c.total) as f64;
    heat(&mut svg, &a1, s, &|c| Some(c.converged as f64 / total), 0.0, 1.0);
    let tmax = s.cells.iter().map(|c| c.settling_time_max).filter(|x| x.is_finite()).fold(0.1, f64::max);
    heat(
        &mut svg,
        &a2,
        s,
        &|c| if c.converged == c.total { Some(1.0 - c.settling_time / tmax) } else { None },
        0.0,
        1.0,
    );
    svg.colour_scale(a1.left + pw + 8.0, a1.top, ph, (0.0, 1.0), "fraction converged", &blues);
    svg.colour_scale(a2.left + pw + 8.0, a2.top, ph, (0.0, tmax), "mean settling time (s)", &|t| blues(1.0 - t / tmax));
    let title = format!("{} law, tau_m = {} ms", s.law, s.tau_m * 1000.0);
    let [xl, yl] = gain_axis_labels(&s.law);
    svg.axes(&a1, &format!("{title}: fraction of initial conditions converged"), &xl, &yl);
    svg.axes(&a2, &format!("mean settling time (darker = faster, max {tmax:.2} s)"), &xl, &yl);
    let [k5p, k6p] = scenario.attitude().primary(s.law.builtin());
    for ax in [&a1, &a2] {
        if k5p >= ax.x.0 && k5p <= ax.x.1 && k6p >= ax.y.0 && k6p <= ax.y.1 {
            svg.marker(ax, k5p, k6p, "#e08000", label);
        }
        for (k5, k6, colour, label) in extra {
            if *k5 >= ax.x.0 && *k5 <= ax.x.1 && *k6 >= ax.y.0 && *k6 <= ax.y.1 {
                svg.marker(ax, *k5, *k6, colour, label);
            }
        }
    }
    svg.text(
        70.0,
        ph + 100.0,
        11.0,
        "start",
        &format!(
            "black square: hover linearisation (with motor lag and {} Hz sampling) unstable; pink: not every initial condition converged",
            scenario.sim().control_rate_hz
        ),
    );
    svg.finish()
}

/// Bit mask of the initial conditions flown at heading 0.
fn heading_zero_mask(scenario: &Scenario) -> u64 {
    let g = scenario.gain_region();
    initial_conditions(g.initial_conditions, g.seed)
        .iter()
        .enumerate()
        .filter(|(i, ic)| *i < 64 && ic.psi_deg == 0.0)
        .fold(0u64, |m, (i, _)| m | (1 << i))
}

fn count_region(s: &Sweep) -> (usize, usize, usize, usize) {
    let sampled = s.cells.iter().filter(|c| c.converged == c.total).count();
    let lin = s.cells.iter().filter(|c| c.linear_stable).count();
    let lin_only = s.cells.iter().filter(|c| c.linear_stable && c.converged < c.total).count();
    let sampled_only = s.cells.iter().filter(|c| !c.linear_stable && c.converged == c.total).count();
    (sampled, lin, lin_only, sampled_only)
}

/// One row of `cells.csv`: one grid cell of one sweep.
#[derive(Serialize)]
struct CellRow<'a> {
    law: &'a str,
    tau_m_s: Plain<f64>,
    k5: Fixed<4>,
    k6: Fixed<4>,
    converged: usize,
    total: usize,
    converged_mask: Hex,
    settling_mean_s: Fixed<4>,
    settling_max_s: Fixed<4>,
    peak_phi_deg: Fixed<3>,
    peak_saturation: Fixed<3>,
    saturated_time_s: Fixed<4>,
    effort: Fixed<5>,
    v2_rise_fraction: Fixed<5>,
    linear_stable: bool,
    linear_decay_per_s: Fixed<3>,
}

/// The report's files (README.md, one heatmap per sweep, cells.csv).
pub fn render(scenario: &Scenario, study: &GainRegionStudy, command: &str) -> Result<Vec<ReportFile>, RenderError> {
    let GainRegionStudy { sweeps, mismatch, margins, wall_seconds, threads, .. } = study;
    if sweeps.is_empty() {
        return Err(RenderError::Empty);
    }
    let mut files = Vec::new();
    let g = scenario.gain_region();
    let mut md = Page::new();
    md.line(format_args!(
        "# Gain region: where (k5, k6) stabilise the vehicle\n\nGenerated by:\n\n{}\n",
        code_block("sh", command)
    ));
    let cells = sweeps.first().map_or(0, |s| s.cells.len());
    md.line(format_args!("Configuration hash `{}` ({}); each cell overrides attitude_control.k5, attitude_control.k6 and rotors.tau_m, \
         and each initial condition position_control.psi_deg, every override validated like the file. Grid: k5 in \
         [{}, {}] ({} log-spaced points) x k6 in [{}, {}] ({} points) = {cells} cells, for tau_m in {:?} s and each law. \
         Each cell flies the full plant (position control holding the point {:?} m, attitude law, {} allocation, rotor \
         lag, rotor limits {:.0}-{:.0} rpm; sensor noise {}) from the {} initial conditions below, for up to {} s. \
         Converged: Phi < {} deg and |w| < {} rad/s for {} s. The linearised boundary is the hover linearisation with \
         motor lag and zero-order-hold sampling at the control rate of {} Hz (src/study/linear.rs). Wall time of the \
         whole sweep: {wall_seconds:.1} s on {} threads.\n",
        scenario.config_hash(),
        scenario.origin(),
        g.k5_range[0],
        g.k5_range[1],
        g.k5_points,
        g.k6_range[0],
        g.k6_range[1],
        g.k6_points,
        g.tau_m,
        HOLD_POINT,
        scenario.allocation().allocator.name(),
        scenario.vehicle().speed_min * RAD_S_TO_RPM,
        scenario.vehicle().speed_max * RAD_S_TO_RPM,
        if g.noise { "on" } else { "off" },
        g.initial_conditions,
        g.horizon,
        CONVERGED_PHI_DEG,
        CONVERGED_RATE,
        CONVERGED_HOLD_S,
        scenario.sim().control_rate_hz,
        threads));
    md.line(format_args!("Initial conditions (error of q_b from the hover q_d, initial rate, heading):\n"));
    for ic in initial_conditions(g.initial_conditions, g.seed) {
        md.line(format_args!(
            "- {}: {:.0} deg about [{:.2}, {:.2}, {:.2}], w0 = [{}, {}, {}] rad/s, psi = {} deg",
            ic.label, ic.angle_deg, ic.axis[0], ic.axis[1], ic.axis[2], ic.rate[0], ic.rate[1], ic.rate[2], ic.psi_deg
        ));
    }
    md.blank().section("Region size");
    md.line(format_args!("| law | tau_m (ms) | cells where every IC converged | cells where every IC at psi = 0 converged | linearly stable cells | linear stable but not all converged | all converged but linear unstable | scenario gains ({}, {}): converged |\n|---|---|---|---|---|---|---|---|",
        scenario.attitude().k5,
        scenario.attitude().k6));
    let zero = heading_zero_mask(scenario);
    for s in sweeps {
        let (a, b, c, d) = count_region(s);
        let z = s.cells.iter().filter(|c| c.converged_mask & zero == zero).count();
        let [k5s, k6s] = scenario.attitude().primary(s.law.builtin());
        let paper = s
            .cells
            .iter()
            .min_by(|x, y| {
                let dx = (x.k5 / k5s).ln().powi(2) + (x.k6 / k6s).ln().powi(2);
                let dy = (y.k5 / k5s).ln().powi(2) + (y.k6 / k6s).ln().powi(2);
                dx.total_cmp(&dy)
            })
            .map(|c| format!("{}/{} (nearest cell {:.1}, {:.2})", c.converged, c.total, c.k5, c.k6))
            .unwrap_or_default();
        md.line(format_args!("| {} | {} | {a} | {z} | {b} | {c} | {d} | {paper} |", s.law, s.tau_m * 1000.0));
    }
    md.blank().section("Fastest-settling gains");
    md.line(format_args!("Among cells where every initial condition converged and the hover linearisation is stable: the fastest mean \
         settling time with no rotor ever at a limit, and the fastest overall.\n\n| law | tau_m (ms) | within rotor limits: k5, k6, settling (s) | overall: k5, k6, settling (s), saturated time (s) |\n|---|---|---|---|"));
    for s in sweeps {
        // Only cells the linearisation also calls stable: the others pass the
        // convergence test in a saturated limit cycle (see below).
        let ok: Vec<&Cell> = s.cells.iter().filter(|c| c.converged == c.total && c.linear_stable).collect();
        let within =
            ok.iter().filter(|c| c.saturated_time == 0.0).min_by(|a, b| a.settling_time.total_cmp(&b.settling_time));
        let overall = ok.iter().min_by(|a, b| a.settling_time.total_cmp(&b.settling_time));
        let f1 = within.map(|c| format!("{:.2}, {:.2}, {:.3}", c.k5, c.k6, c.settling_time)).unwrap_or("none".into());
        let f2 = overall
            .map(|c| format!("{:.2}, {:.2}, {:.3}, {:.3}", c.k5, c.k6, c.settling_time, c.saturated_time))
            .unwrap_or("none".into());
        md.line(format_args!("| {} | {} | {f1} | {f2} |", s.law, s.tau_m * 1000.0));
    }
    md.blank().section("Where the laws differ");
    let taus: Vec<f64> = {
        let mut t: Vec<f64> = sweeps.iter().map(|s| s.tau_m).collect();
        t.dedup();
        t
    };
    for tau in taus {
        let at: Vec<&Sweep> = sweeps.iter().filter(|s| s.tau_m == tau).collect();
        for pair in at.windows(2) {
            let (a, b) = (pair[0], pair[1]);
            let differ = a.cells.iter().zip(&b.cells).filter(|(x, y)| x.converged != y.converged).count();
            let more = a.cells.iter().zip(&b.cells).filter(|(x, y)| y.converged > x.converged).count();
            let fewer = a.cells.iter().zip(&b.cells).filter(|(x, y)| y.converged < x.converged).count();
            md.line(format_args!("- tau_m = {} ms, {} against {} law: {differ} of {} cells differ in how many initial conditions converge; \
                 in {more} the {} law converges from more, in {fewer} from fewer.",
                tau * 1000.0,
                b.law,
                a.law,
                a.cells.len(),
                b.law));
        }
    }
    md.line(format_args!("\nReading the figures: the linear analysis is about hover with q_d at the reference attitude, where the paper's \
         and the corrected law have the same linearisation, so its boundary (black squares) is the same for both; the \
         lag-aware law's is its own (its torque-rate command through the lag, src/study/linear.rs), and at tau_m = 0 it \
         is the corrected law. Cells it calls stable but \
         where some initial condition did not converge are the nonlinear part of the story: large tilts and spins that \
         saturate the rotors, small gains too slow to settle within the horizon, and, for the paper law, the two initial \
         conditions at heading 180 degrees, where its alpha1 has the wrong sign along the axis of q_d \
         (reports/derivation.md, F1), for every gain. As tau_m grows the linear boundary moves in from large k6 \
         (stability needs tau_m < K_d / K_p with K_p = (1/2 + k5 k6)/2, K_d = k6 + k5 J/2). The opposite disagreement, \
         cells the linearisation calls unstable where every run passed the convergence test, sits at large k6 with \
         small tau_m: there the sampled-data derivative gain exceeds 2 j / h, the fast mode grows from rounding error \
         until the rotors saturate, and the loop settles into a small limit cycle (rotors chattering between limits) \
         that the 1 deg / 0.1 rad/s test does not reject. The linear verdict is the one to trust \
         there; the saturated-time column of cells.csv shows the chatter.\n"));
    if !margins.is_empty() {
        let a = scenario.attitude();
        md.section("Stability margins at the scenario's gains");
        md.line(format_args!("The hover linearisation (k5 = {}, k6 = {}; lag-aware k7 = {}, gamma = {}) per principal axis, loop broken \
             at the actuator command, discrete time with the zero-order hold at {} Hz (src/study/margins.rs; the \
             delay margin is checked there against the delayed loop's spectral radius). Each entry is the worst of \
             the three axes; the disk margin is the balanced one (skew 0), with the simultaneous gain and phase \
             change it guarantees.\n\n| law | tau_m (ms) | gain margin | phase margin (deg) | crossover (rad/s) | \
             delay margin (ms) | disk margin alpha | disk gain range | disk phase (+- deg) |\n|---|---|---|---|---|---|---|---|---|",
            a.k5,
            a.k6,
            a.k7,
            a.gamma,
            scenario.sim().control_rate_hz));
        for (law, tau, m) in margins {
            let worst = |f: &dyn Fn(&Margins) -> f64| m.iter().map(f).fold(f64::INFINITY, f64::min);
            let gm = worst(&|x| x.gain_margin);
            let pm = worst(&|x| x.phase_margin_deg);
            let dm = worst(&|x| x.delay_margin_s);
            let k =
                m.iter().enumerate().min_by(|a, b| a.1.disk_margin.total_cmp(&b.1.disk_margin)).map_or(0, |(i, _)| i);
            let wc = m
                .iter()
                .min_by(|a, b| a.phase_margin_deg.total_cmp(&b.phase_margin_deg))
                .map_or(f64::NAN, |x| x.crossover_rad_s);
            let shown = |x: f64, d: usize| if x.is_finite() { format!("{x:.d$}") } else { "inf".to_string() };
            md.line(format_args!(
                "| {} | {} | {} | {} | {} | {} | {} | [{}, {}] | {} |",
                law.name(),
                tau * 1000.0,
                if gm.is_finite() { format!("{gm:.2} ({:.1} dB)", 20.0 * gm.log10()) } else { "inf".into() },
                shown(pm, 1),
                shown(wc, 0),
                shown(dm * 1000.0, 1),
                shown(m[k].disk_margin, 3),
                shown(m[k].disk_gain.0, 3),
                shown(m[k].disk_gain.1, 3),
                shown(m[k].disk_phase_deg, 1)
            ));
        }
        md.blank();
    }
    if !mismatch.is_empty() {
        md.section("Sensitivity to a wrong motor time constant");
        md.line(format_args!("The lag-aware law uses tau_m: here it is made for the assumed value while the plant's true tau_m is 0.5x to \
             2x it (same grid, initial conditions and convergence test), beside the corrected law, which does not use \
             tau_m, flying the same true plant.\n\n| assumed tau_m (ms) | true tau_m (ms) | true / assumed | law | cells where \
             every IC converged | linearly stable cells |\n|---|---|---|---|---|---|"));
        for m in mismatch {
            let all = m.cells.iter().filter(|c| c.converged == c.total).count();
            let lin = m.cells.iter().filter(|c| c.linear_stable).count();
            // Only a law that uses the motor lag is made for an assumed one.
            let uses_lag = m.law.builtin().is_some_and(LawKind::commands_rates);
            let assumed = if uses_lag { format!("{}", m.assumed_tau_m * 1000.0) } else { "-".to_string() };
            let ratio = if uses_lag { format!("{:.2}", m.tau_m / m.assumed_tau_m) } else { "-".to_string() };
            md.line(format_args!("| {assumed} | {:.1} | {ratio} | {} | {all} | {lin} |", m.tau_m * 1000.0, m.law));
        }
        md.blank();
    }

    for s in sweeps {
        let name = format!("heatmap_{}_tau{}ms.svg", s.law, (s.tau_m * 1000.0).round());
        files.push(ReportFile::text(name.clone(), figure(s, scenario)));
        md.line(format_args!("![{} law, tau_m = {} ms]({name})\n", s.law, s.tau_m * 1000.0));
    }
    let rows = sweeps.iter().flat_map(|s| {
        s.cells.iter().map(move |c| CellRow {
            law: s.law.as_str(),
            tau_m_s: Plain(s.tau_m),
            k5: Fixed(c.k5),
            k6: Fixed(c.k6),
            converged: c.converged,
            total: c.total,
            converged_mask: Hex(c.converged_mask),
            settling_mean_s: Fixed(c.settling_time),
            settling_max_s: Fixed(c.settling_time_max),
            peak_phi_deg: Fixed(c.peak_phi_deg),
            peak_saturation: Fixed(c.peak_saturation),
            saturated_time_s: Fixed(c.saturated_time),
            effort: Fixed(c.effort),
            v2_rise_fraction: Fixed(c.v2_rise_fraction),
            linear_stable: c.linear_stable,
            linear_decay_per_s: Fixed(c.linear_decay),
        })
    });
    files.push(ReportFile::text("cells.csv", table::to_string(rows)?));
    files.push(ReportFile::text("README.md", md));
    Ok(files)
}
