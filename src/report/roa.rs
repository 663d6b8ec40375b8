//! The region-of-attraction report (`quadstep report roa`): the certified
//! levels at the scenario's gains with their certificates, how conservative
//! they are against the sampled estimate, slices of both regions, and the
//! certified levels across the gains.

use std::fmt::Write as _;

use super::RenderError;
use super::ReportFile;
use super::svg::{Axes, Segment, Svg, blues};
use super::table::{Fixed, Sci};
use crate::params::Scenario;
use crate::study::gain_region::Sweep;
use crate::study::roa::campaign::{GridCell, LagGainGrid, RoaStudy, Slice, plain_terms};
use crate::study::roa::sampled::bins;

/// File names of the shipped certificates.
pub const FREE_CERTIFICATE: &str = "certificate-free.json";
/// See [`FREE_CERTIFICATE`].
pub const SAT_CERTIFICATE: &str = "certificate-sat.json";
/// The c*_sat certificate of the other QP allocator than the scenario's:
/// `certificate-sat-wls.json` for `exact-wls`, `certificate-sat-bounded.json` for `exact`.
pub fn other_sat_certificate(other: &crate::study::roa::v2::saturated::AllocatorModel) -> &'static str {
    match other.torque_bounds {
        crate::allocation::TorqueBounds::Unbounded => "certificate-sat-wls.json",
        crate::allocation::TorqueBounds::ZeroToDemand => "certificate-sat-bounded.json",
    }
}
/// See [`FREE_CERTIFICATE`] (the lag-aware law's).
pub const LAG_CERTIFICATE: &str = "certificate-lag.json";
/// See [`FREE_CERTIFICATE`] (the lag-aware law's saturated level).
pub const LAG_SAT_CERTIFICATE: &str = "certificate-lag-sat.json";

const AXIS: [&str; 3] = ["roll (x)", "pitch (y)", "yaw (z)"];

/// The rate interval `(lo, hi)` (rad/s) of `{V2 < level}` at attitude error
/// `angle` (deg) about one principal axis of inertia `j`, if any.
fn level_rates(level: f64, k5: f64, j: f64, angle: f64) -> Option<(f64, f64)> {
    let s = (0.5 * angle.to_radians()).sin();
    let rest = level - (1.0 - (0.5 * angle.to_radians()).cos());
    if rest <= 0.0 {
        return None;
    }
    let r = (2.0 * rest / j).sqrt();
    Some((-k5 * s - r, -k5 * s + r))
}

fn slice_panel(svg: &mut Svg, ax: &Axes, sl: &Slice, levels: &[(f64, &str)], k5: f64) {
    let n = sl.angles.len();
    let (w, h) = (ax.width / n as f64, ax.height / sl.rates.len() as f64);
    for (ri, _) in sl.rates.iter().enumerate() {
        for (ai, _) in sl.angles.iter().enumerate() {
            let k = ri * n + ai;
            let x = ax.left + ai as f64 * w;
            let y = ax.top + ax.height - (ri + 1) as f64 * h;
            let fill = if !sl.state[k] {
                "#d9d9d9"
            } else if sl.converged[k] {
                "#9ecae1"
            } else {
                "#f4b6a6"
            };
            svg.rect(x, y, w + 0.3, h + 0.3, fill);
            if sl.state[k] && !sl.attainable[k] {
                svg.rect(x + 0.35 * w, y + 0.35 * h, 0.3 * w, 0.3 * h, "#333");
            }
        }
    }
    for &(level, colour) in levels {
        let steps = 400;
        let (mut top, mut bottom) = (Vec::new(), Vec::new());
        for i in 0..=steps {
            let a = ax.x.0 + (ax.x.1 - ax.x.0) * i as f64 / steps as f64;
            if let Some((lo, hi)) = level_rates(level, k5, sl.inertia, a) {
                top.push((a, hi.clamp(ax.y.0, ax.y.1)));
                bottom.push((a, lo.clamp(ax.y.0, ax.y.1)));
            }
        }
        bottom.reverse();
        top.extend(bottom);
        if let Some(&first) = top.first() {
            top.push(first);
        }
        svg.line(ax, &top, colour, 2.0, None);
    }
}

fn slices_figure(study: &RoaStudy, k5: f64) -> String {
    let (pw, ph) = (330.0, 260.0);
    let mut svg = Svg::new(2.0 * pw + 210.0, 2.0 * (ph + 90.0) + 80.0);
    let levels = [(study.cell.free.certificate.level, "#e08000"), (study.cell.sat.certificate.level, "#2ca02c")];
    for (i, sl) in study.slices.iter().enumerate() {
        let (col, row) = (i % 2, i / 2);
        let ax = Axes {
            left: 80.0 + col as f64 * (pw + 110.0),
            top: 40.0 + row as f64 * (ph + 90.0),
            width: pw,
            height: ph,
            x: (
                0.0,
                sl.angles.last().copied().unwrap_or(1.0) * sl.angles.len() as f64 / (sl.angles.len() as f64 - 0.5),
            ),
            y: (sl.rates[0] - 0.5 * (sl.rates[1] - sl.rates[0]), -(sl.rates[0] - 0.5 * (sl.rates[1] - sl.rates[0]))),
            log_x: false,
            log_y: false,
        };
        slice_panel(&mut svg, &ax, sl, &levels, k5);
        let what = if col == 0 { "near the certified set" } else { "full range" };
        svg.axes(
            &ax,
            &format!("{} axis, {what}", AXIS[sl.axis]),
            &format!("attitude error about {} (deg)", AXIS[sl.axis]),
            &format!("body rate about {} (rad/s)", AXIS[sl.axis]),
        );
    }
    let y = 2.0 * (ph + 90.0) + 30.0;
    svg.legend(80.0, y, "#e08000", &format!("V2 = c*_free = {:.3e}", study.cell.free.certificate.level));
    svg.legend(330.0, y, "#2ca02c", &format!("V2 = c*_sat = {:.3e}", study.cell.sat.certificate.level));
    svg.rect(560.0, y - 6.0, 14.0, 10.0, "#9ecae1");
    svg.text(578.0, y + 4.0, 11.0, "start", "converges (no lag, no noise)");
    svg.rect(560.0, y + 12.0, 14.0, 10.0, "#f4b6a6");
    svg.text(
        578.0,
        y + 22.0,
        11.0,
        "start",
        &format!("does not converge in {} s", crate::study::roa::campaign::FLIGHT_S),
    );
    svg.rect(80.0, y + 14.0, 6.0, 6.0, "#333");
    svg.text(92.0, y + 22.0, 11.0, "start", "the law's torque is not attainable at this state");
    svg.finish()
}

/// Colours of the decade boundaries of the gain figure, lowest decade first.
const DECADE_COLOURS: [&str; 6] = ["#7f0000", "#d62728", "#ff7f0e", "#e7ba52", "#2ca02c", "#9467bd"];

/// The boundaries where `value` crosses `threshold` on a grid of `cols x
/// rows` blocks, block `(c, r)` spanning page x `xs[c]..xs[c + 1]` and page y
/// `ys[r + 1]..ys[r]` (row 0 at the bottom): the edges between a block at or
/// above the threshold and a neighbour below it.
fn boundaries(
    value: &dyn Fn(usize, usize) -> f64,
    (cols, rows): (usize, usize),
    xs: &[f64],
    ys: &[f64],
    threshold: f64,
) -> Vec<Segment> {
    let above = |c: usize, r: usize| value(c, r) >= threshold;
    let mut segs = Vec::new();
    for r in 0..rows {
        for c in 0..cols {
            if c + 1 < cols && above(c, r) != above(c + 1, r) {
                segs.push(((xs[c + 1], ys[r]), (xs[c + 1], ys[r + 1])));
            }
            if r + 1 < rows && above(c, r) != above(c, r + 1) {
                segs.push(((xs[c], ys[r + 1]), (xs[c + 1], ys[r + 1])));
            }
        }
    }
    segs
}

/// The lag-aware law's slices at `z3 = 0` (where `V3 = V2` and, at `d = 0`,
/// `V4 = V3`), with the curves of c*_lag and of its c*_sat.
fn lag_slices_figure(slices: &[Slice], levels: [f64; 2], k5: f64, tau_ms: f64) -> String {
    let (pw, ph) = (330.0, 260.0);
    let mut svg = Svg::new(2.0 * pw + 210.0, ph + 170.0);
    let curves = [(levels[0], "#e08000"), (levels[1], "#2ca02c")];
    for (i, sl) in slices.iter().enumerate() {
        let half = 0.5 * (sl.rates[1] - sl.rates[0]);
        let ax = Axes {
            left: 80.0 + i as f64 * (pw + 110.0),
            top: 40.0,
            width: pw,
            height: ph,
            x: (
                0.0,
                sl.angles.last().copied().unwrap_or(1.0) * sl.angles.len() as f64 / (sl.angles.len() as f64 - 0.5),
            ),
            y: (sl.rates[0] - half, -(sl.rates[0] - half)),
            log_x: false,
            log_y: false,
        };
        slice_panel(&mut svg, &ax, sl, &curves, k5);
        svg.axes(
            &ax,
            &format!("{} axis, lag-aware law, tau_m = {tau_ms} ms, z3 = 0", AXIS[sl.axis]),
            &format!("attitude error about {} (deg)", AXIS[sl.axis]),
            &format!("body rate about {} (rad/s)", AXIS[sl.axis]),
        );
    }
    let y = ph + 110.0;
    svg.legend(80.0, y, "#e08000", &format!("V3 = c*_lag = {:.3e}", levels[0]));
    svg.legend(330.0, y, "#2ca02c", &format!("V4 = c*_sat = {:.3e} (d = 0)", levels[1]));
    svg.rect(580.0, y - 6.0, 14.0, 10.0, "#9ecae1");
    svg.text(598.0, y + 4.0, 11.0, "start", "converges (lag, no noise)");
    svg.rect(580.0, y + 12.0, 14.0, 10.0, "#f4b6a6");
    svg.text(
        598.0,
        y + 22.0,
        11.0,
        "start",
        &format!("does not converge in {} s", crate::study::roa::campaign::FLIGHT_S),
    );
    svg.rect(580.0, y + 30.0, 14.0, 10.0, "#d9d9d9");
    svg.text(598.0, y + 40.0, 11.0, "start", "rotor speeds outside the limits");
    svg.rect(80.0, y + 14.0, 6.0, 6.0, "#333");
    svg.text(92.0, y + 22.0, 11.0, "start", "a rotor target outside the limits at this state");
    svg.finish()
}

/// The axes of one gain panel over `sw`'s grid, its left edge at `left`.
fn gain_axes(sw: &Sweep, left: f64) -> Axes {
    Axes {
        left,
        top: 55.0,
        width: 360.0,
        height: 320.0,
        x: (sw.k5[0], *sw.k5.last().unwrap_or(&1.0)),
        y: (sw.k6[0], *sw.k6.last().unwrap_or(&1.0)),
        log_x: true,
        log_y: true,
    }
}

/// The decades (log10) spanned by the positive `values`.
fn decades(values: impl Iterator<Item = f64>) -> Vec<i32> {
    let (lo, hi) = values
        .filter(|v| *v > 0.0 && v.is_finite())
        .map(f64::log10)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), l| (a.min(l), b.max(l)));
    if lo.is_finite() { (lo.ceil() as i32..=hi.floor() as i32).collect() } else { vec![] }
}

/// One gain panel: `sw`'s heatmap (fraction of initial conditions
/// converged) with the boundaries of each decade `10^d` of `value` drawn on
/// blocks of `step` x `step` cells, block `(c, r)` taking the value of cell
/// `(c step, r step)`.
fn boundary_panel(svg: &mut Svg, ax: &Axes, sw: &Sweep, value: &dyn Fn(usize, usize) -> f64, step: usize, ds: &[i32]) {
    let (n5, n6) = (sw.k5.len(), sw.k6.len());
    let total = sw.cells.first().map_or(1, |c| c.total) as f64;
    super::gain_region::heat(svg, ax, sw, &|c| Some(c.converged as f64 / total), 0.0, 1.0);
    let (b5, b6) = (n5.div_ceil(step), n6.div_ceil(step));
    let xs: Vec<f64> = (0..=b5).map(|k| ax.left + (k * step).min(n5) as f64 / n5 as f64 * ax.width).collect();
    let ys: Vec<f64> =
        (0..=b6).map(|k| ax.top + ax.height - (k * step).min(n6) as f64 / n6 as f64 * ax.height).collect();
    for (k, d) in ds.iter().enumerate() {
        let colour = DECADE_COLOURS[k.min(DECADE_COLOURS.len() - 1)];
        let segs = boundaries(&|c, r| value(c * step, r * step), (b5, b6), &xs, &ys, 10f64.powi(*d));
        svg.segments(&segs, colour, 2.0);
    }
}

/// The legend of the decade boundaries, three to a row from page position `(x, y)`.
fn decade_legend(svg: &mut Svg, x: f64, y: f64, ds: &[i32]) {
    for (k, d) in ds.iter().enumerate() {
        let colour = DECADE_COLOURS[k.min(DECADE_COLOURS.len() - 1)];
        svg.legend(x + (k % 3) as f64 * 150.0, y + (k / 3) as f64 * 16.0, colour, &format!("c* = 1e{d}"));
    }
}

/// The gain-region heatmap of the corrected law at tau_m = 0 (fraction of
/// initial conditions converged) twice, with the decade boundaries of
/// c*_free on the full grid over the left one and of c*_sat on its sub-grid
/// over the right one.
fn grid_figure(study: &RoaStudy, scenario: &Scenario) -> String {
    let g = &study.grid;
    let sw = &g.sweep;
    let n5 = sw.k5.len();
    let (pw, ph) = (360.0, 320.0);
    let mut svg = Svg::new(2.0 * pw + 250.0, ph + 165.0);
    let (left, right) = (gain_axes(sw, 70.0), gain_axes(sw, 70.0 + pw + 90.0));
    let cell = |i5: usize, i6: usize| &g.cells[i6 * n5 + i5];
    let ds = decades(g.cells.iter().map(|c| c.free).chain(g.cells.iter().filter_map(|c| c.sat)));
    boundary_panel(&mut svg, &left, sw, &|a, b| cell(a, b).free, 1, &ds);
    boundary_panel(&mut svg, &right, sw, &|a, b| cell(a, b).sat.unwrap_or(f64::NAN), g.sat_every.max(1), &ds);
    decade_legend(&mut svg, 70.0, ph + 113.0, &ds);
    svg.colour_scale(right.left + pw + 8.0, right.top, ph, (0.0, 1.0), "fraction converged", &blues);
    svg.axes(&left, "c*_free boundaries (full grid)", "k5", "k6");
    svg.axes(&right, &format!("c*_sat boundaries (every {} point)", ordinal(g.sat_every)), "k5", "k6");
    let (k5p, k6p) = (scenario.attitude().k5, scenario.attitude().k6);
    for ax in [&left, &right] {
        svg.marker(ax, k5p, k6p, "#000", &format!("scenario ({k5p}, {k6p})"));
    }
    svg.text(
        70.0,
        20.0,
        12.0,
        "start",
        "Certified levels over the gain-region heatmap of the corrected law at tau_m = 0 (colour: fraction of initial conditions converged)",
    );
    svg.text(530.0, ph + 117.0, 11.0, "start", "a line at 1eK separates cells with c* >= 1eK (small gains)");
    svg.text(530.0, ph + 133.0, 11.0, "start", "from cells below it; black square: linearly unstable");
    svg.finish()
}

/// The lag-aware law's gain-region heatmap at the scenario's motor lag with
/// the decade boundaries of c*_lag on the sub-grid.
fn lag_grid_figure(lg: &LagGainGrid, every: usize, scenario: &Scenario) -> String {
    let sw = &lg.sweep;
    let n5 = sw.k5.len();
    let (pw, ph) = (360.0, 320.0);
    let mut svg = Svg::new(pw + 300.0, ph + 165.0);
    let ax = gain_axes(sw, 70.0);
    let ds = decades(lg.levels.iter().flatten().copied());
    boundary_panel(&mut svg, &ax, sw, &|a, b| lg.levels[b * n5 + a].unwrap_or(f64::NAN), every.max(1), &ds);
    // A cross where the budget certified no positive level.
    let (step, n6) = (every.max(1), sw.k6.len());
    for (i, l) in lg.levels.iter().enumerate() {
        if *l == Some(0.0) {
            let (a, b) = (i % n5, i / n5);
            let x = ax.left + ((a as f64 + 0.5 * step as f64).min(n5 as f64)) / n5 as f64 * ax.width;
            let y = ax.top + ax.height - ((b as f64 + 0.5 * step as f64).min(n6 as f64)) / n6 as f64 * ax.height;
            svg.text_in(x, y + 4.0, 11.0, "middle", "#7f0000", "x");
        }
    }
    decade_legend(&mut svg, 70.0, ph + 113.0, &ds);
    svg.colour_scale(ax.left + pw + 8.0, ax.top, ph, (0.0, 1.0), "fraction converged", &blues);
    svg.axes(&ax, &format!("c*_lag boundaries (every {} point)", ordinal(every)), "k5", "k6");
    let (k5p, k6p) = (scenario.attitude().k5, scenario.attitude().k6);
    svg.marker(&ax, k5p, k6p, "#000", &format!("scenario ({k5p}, {k6p})"));
    svg.text(
        70.0,
        20.0,
        12.0,
        "start",
        &format!("Lag-aware law, tau_m = {} ms: c*_lag over its gain-region heatmap", sw.tau_m * 1e3),
    );
    svg.text(
        70.0,
        ph + 155.0,
        11.0,
        "start",
        "a line at 1eK separates cells with c*_lag >= 1eK from cells below; x: none certified at this budget",
    );
    svg.finish()
}

/// The report's files: README.md, slices.svg, gains.svg and the two certificates.
pub fn render(
    scenario: &Scenario,
    study: &RoaStudy,
    wall_seconds: f64,
    command: &str,
) -> Result<Vec<ReportFile>, RenderError> {
    let json = |e: serde_json::Error| RenderError::Json(e.to_string());
    let free_json = serde_json::to_string(&study.cell.free.certificate).map_err(json)?;
    let sat_json = serde_json::to_string(&study.cell.sat.certificate).map_err(json)?;
    let other_json = serde_json::to_string(&study.cell.other.0.certificate).map_err(json)?;
    let other_file = other_sat_certificate(&study.cell.other.0.certificate.allocator);
    let mut md = String::new();
    let c = &study.cell;
    let (fl, sl) = (c.free.certificate.level, c.sat.certificate.level);
    let _ = writeln!(md, "# A certified region of attraction under rotor saturation\n");
    let _ = writeln!(
        md,
        "Generated by `{command}` in {wall_seconds:.0} s (scenario hash {}). Do not edit by hand.\n",
        scenario.config_hash()
    );
    let _ = writeln!(
        md,
        "**Theorem** (reports/derivation.md, step C5). Take the corrected law at k5 = {}, k6 = {} on the scenario's \
         vehicle, with `q_d` constant (by symmetry the reference attitude), its sign chosen so that `e4 >= 0`, no \
         motor lag, no sensor noise or disturbance, the exact model, and the thrust held at hover ({:.3} N). Write the \
         state as `(e, w)`, `e` the vector part of the attitude error, `w` the body rate, and `z = w + k5 e`. If every \
         state with `V2 < c` commands a torque the rotors can deliver ({:.0}-{:.0} rpm), then `V2_dot = -k5/2 |e|^2 - k6 \
         |z|^2` holds there, `{{V2 < c}}` is forward invariant, and every trajectory that starts in it converges. If \
         instead `V2_dot < 0` holds at every state of `{{V2 < c}}` but the equilibrium, with the torque the allocator \
         delivers, saturated where it must be, the same conclusion holds. c*_free and c*_sat are certified lower \
         bounds of the largest such levels; c*_sat is certified per allocator: for `exact-wls` the delivered torque \
         is the box QP's solution, enclosed through the projection's non-expansiveness; for `exact` (the default) it \
         is any torque whose every axis lies between zero and the demand, to 3/4 of the 1e-6 full-scale tolerance \
         at which an axis counts as met (the allocator's defining property: its bounds carry half of it, and the \
         solver accepts a primal step only within another quarter), so that certificate holds for any allocator \
         with that property. One more assumption: where the law's torque is \
         attainable, the allocator is taken to deliver it exactly (its 1e-9 regulariser moves it by about 1e-9 of \
         full scale; the paper's symmetric vehicle hovers with no torque from it, but a vehicle whose regulariser \
         shifts the hover torque would move the equilibrium by that much, and the attainable leaves of the c*_sat \
         certificate do not bound it). Levels are certified up to V2 = 1: below it `e4 > 0`, so the sign choice \
         of `q_d` is never crossed.\n",
        c.free.certificate.problem.k5,
        c.free.certificate.problem.k6,
        c.free.certificate.problem.thrust[0],
        scenario.vehicle().speed_min * crate::units::RAD_S_TO_RPM,
        scenario.vehicle().speed_max * crate::units::RAD_S_TO_RPM,
    );
    let (a_free, w_free) = plain_terms(scenario, fl);
    let (a_sat, w_sat) = plain_terms(scenario, sl);
    let (o, o_check, o_seconds) = &c.other;
    let ol = o.certificate.level;
    let (a_o, w_o) = plain_terms(scenario, ol);
    let _ = writeln!(md, "## At the scenario's gains\n");
    let _ = writeln!(
        md,
        "| level | certified (lower bound) | lowest V2 of a state found outside it (upper bound) | largest attitude error from rest inside | largest rate at zero error inside | boxes | leaves: attainable / decreasing / at level | search (s) | check (s) | certificate |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|---|");
    let _ = writeln!(
        md,
        "| c*_free | {fl:.4e} | {:.4e} | {a_free:.2} deg | {w_free:.3} rad/s | {} | {} / - / {} | {:.1} | {:.1} | [{FREE_CERTIFICATE}]({FREE_CERTIFICATE}) ({} kB) |",
        c.free.upper,
        c.free.boxes,
        c.free_check.attainable,
        c.free_check.at_level,
        c.free_seconds.0,
        c.free_seconds.1,
        free_json.len() / 1000
    );
    let _ = writeln!(
        md,
        "| c*_sat, `{}` (the scenario's) | {sl:.4e} | {} | {a_sat:.2} deg | {w_sat:.3} rad/s | {} | {} / {} / {} | {:.1} | {:.1} | [{SAT_CERTIFICATE}]({SAT_CERTIFICATE}) ({} kB) |",
        c.sat.certificate.allocator.name(),
        c.sat.counterexample.map_or(format!("none found below {}", c.sat.upper), |_| format!("{:.4e}", c.sat.upper)),
        c.sat.boxes,
        c.sat_check.claims.attainable,
        c.sat_check.claims.decreasing,
        c.sat_check.claims.at_level,
        c.sat_seconds.0,
        c.sat_seconds.1,
        sat_json.len() / 1000
    );
    let _ = writeln!(
        md,
        "| c*_sat, `{}` | {ol:.4e} | {} | {a_o:.2} deg | {w_o:.3} rad/s | {} | {} / {} / {} | {:.1} | {:.1} | [{other_file}]({other_file}) ({} kB) |",
        o.certificate.allocator.name(),
        o.counterexample.map_or(format!("none found below {}", o.upper), |_| format!("{:.4e}", o.upper)),
        o.boxes,
        o_check.claims.attainable,
        o_check.claims.decreasing,
        o_check.claims.at_level,
        o_seconds.0,
        o_seconds.1,
        other_json.len() / 1000
    );
    let _ = writeln!(
        md,
        "\nThe column \"lowest V2 of a state found outside it\" is, for c*_sat, the lowest V2 found (by sampling rays \
         and random states, then at the centres of the search's boxes) at an unattainable state where V2 rises with \
         that allocator's delivered torque: {} for `{}` and {} for `{}`.{}",
        c.sat.counterexample.map_or("none".to_string(), |_| format!("{:.4e}", c.sat.upper)),
        c.sat.certificate.allocator.name(),
        o.counterexample.map_or("none".to_string(), |_| format!("{:.4e}", o.upper)),
        o.certificate.allocator.name(),
        if o.from_free || c.sat.from_free {
            " A search that ended below c*_free keeps the c*_free certificate as its c*_sat (its attainable leaves decrease by the theorem)."
        } else {
            ""
        }
    );
    let _ = writeln!(
        md,
        "\nBoth levels at this cell took {:.1} s to certify and {:.1} s to re-check. The free search {}; the saturated \
         search {} (its level is what its box budget reached: certifying `V2_dot < 0` needs finer boxes as the level \
         grows, while the unattainable set starts at c*_free).\n",
        c.free_seconds.0 + c.sat_seconds.0,
        c.free_seconds.1 + c.sat_seconds.1,
        if c.free.budget_hit { "stopped on its box budget".to_string() } else { gap(study.settings.cell.free.rel_gap) },
        if c.sat.from_free {
            "ended below c*_free, so the c*_free certificate stands for c*_sat (its attainable leaves decrease by the theorem)"
                .to_string()
        } else if c.sat.budget_hit {
            "stopped on its box budget".to_string()
        } else {
            gap(study.settings.cell.sat.rel_gap)
        }
    );
    {
        let x = c.free.upper_state;
        let _ = writeln!(
            md,
            "Why the free level is small: at the paper's gains the law asks for `-k6 w` and more, and at hover the rotors \
             give about {:.2} N m of roll or pitch torque, so a body rate of a few tenths of a rad/s already saturates \
             them. The state found just outside: e = ({:.4}, {:.4}, {:.4}), w = ({:.3}, {:.3}, {:.3}) rad/s.\n",
            crate::study::roa::campaign::roll_authority(scenario),
            x[0],
            x[1],
            x[2],
            x[3],
            x[4],
            x[5]
        );
    }
    if let Some(x) = c.sat.counterexample {
        let _ = writeln!(
            md,
            "A state where `V2` rises with the allocated torque (so no level above {:.4e} can be certified this way): \
             e = ({:.3}, {:.3}, {:.3}), w = ({:.2}, {:.2}, {:.2}) rad/s.\n",
            c.sat.upper, x[0], x[1], x[2], x[3], x[4], x[5]
        );
    }
    let _ = writeln!(md, "## How conservative: the sampled estimate\n");
    let _ = writeln!(
        md,
        "{} initial states per column, drawn at V2 levels log-uniform in [{}, {}], each flown {} s on the full attitude \
         plant (rigid body, rotor limits, exact allocation) with `q_d` held at the reference attitude and the hover \
         thrust; converged = Phi < 1 deg and |w| < 0.1 rad/s held for 0.25 s. Without lag or noise (the theorem's \
         assumptions), and with the scenario's motor lag ({} ms), sensor noise and disturbances:\n",
        study.samples.samples,
        study.samples.levels.0,
        study.samples.levels.1,
        study.samples.horizon,
        scenario.vehicle().tau_m * 1e3
    );
    let _ = writeln!(md, "| V2 level | states | converged, no lag or noise | converged, lag and noise | certified |");
    let _ = writeln!(md, "|---|---|---|---|---|");
    let bi = bins(study.ideal.iter().map(|s| (s.v2, s.converged)), study.samples.levels, 12);
    let br = bins(study.realistic.iter().map(|s| (s.v2, s.converged)), study.samples.levels, 12);
    let first_fail = sampled_rows(&mut md, &bi, &br, &[(fl, "c*_free"), (sl, "c*_sat")]);
    let _ = writeln!(
        md,
        "\n{}\n",
        match first_fail {
            Some(l) => format!(
                "Every sampled state below V2 = {l:.2e} converges: that is {:.0} times c*_sat. The certified sets are \
                 small against what the closed loop recovers from, because a level set of V2 must exclude the first \
                 state where the torque saturates, and saturation alone does not make the law diverge.",
                l / sl
            ),
            None => "Every sampled state converges.".to_string(),
        }
    );
    let _ = writeln!(md, "## Slices\n");
    let _ = writeln!(
        md,
        "Attitude error about one body axis against the body rate about the same axis (the other components zero), \
         each grid point flown as above without lag or noise; the curves are the certified level sets on the slice.\n"
    );
    let _ = writeln!(md, "![slices](slices.svg)\n");
    let gains_csv = gains_section(&mut md, study)?;
    let lag_json = lag_section(&mut md, study, scenario)?;
    let _ = writeln!(md, "\n## Method\n");
    let _ = writeln!(
        md,
        "Branch and bound over boxes of `(e, z)` (V2 separates in them), in interval arithmetic with outward rounding \
         (src/study/roa/interval.rs: each bound rounded to nearest, then widened by one ulp). A leaf is proved outside \
         the unit ball of e, attainable (`u = M^-1 [f; tau_b]` inside the squared-speed box, with both the natural \
         interval form and the mean-value form around the box centre, and a rigorous bound on the float inverse of \
         the mixer), decreasing (c*_sat only), or at `V2 >= level`. Boxes of lowest V2 bound are split first, at the \
         midpoint of the dimension widest relative to the domain. The domain `|e_i| <= sqrt(c (2 - c))`, `|z_i| <= \
         sqrt(2 c / lambda_min(J))` (Gershgorin) holds the whole level set.\n\n\
         For c*_sat the allocated torque is enclosed through the QP's structure rather than sampled: its optimum is \
         the H-norm projection of the unconstrained optimum `H^-1 B d` (affine in the demand) onto the box, and both \
         the projection and its residual are non-expansive, so the torque error `tau - tau_b` moves from its value at \
         the box centre by at most `sigma_k sqrt((d - d_c)^T B^T H^-1 B (d - d_c))`. The centre's solve is the exact \
         solver's, its error bounded from its KKT residual; the eigenvalue bounds and `H^-1` behind these constants \
         are computed in floating point and inflated by 1e-6 relative, the one part not carried in interval \
         arithmetic.\n\n\
         The certificate files hold the problem (gains, inertia, thrust, squared-speed limits, mixer, and for c*_sat \
         the rotors and the QP weights), the level, the domain and the partition tree (one bit per node in preorder). \
         `quadstep roa --check FILE` rebuilds every box from the tree and proves each leaf again, trusting nothing \
         from the search; an edited level, tree, gain or domain is refused (tests/roa.rs).\n\n\
         For the lag-aware law the boxes are 9-dimensional, `(e, z, z3)`, and a leaf is proved outside (no state \
         with speeds inside the limits), attainable, or at `V3 >= level`. Where the natural interval form fails, the \
         mean-value form is built from interval dual numbers (src/study/roa/dual.rs: the same generic code carries \
         the gradient of every quantity over the box), so the enclosure of each rotor's margin tightens with the \
         square of the box width. The `J^-1` in `w_dot` is enclosed by Cramer's rule. Its saturated level adds the \
         thrust error `d` as a tenth dimension; a leaf may also be proved decreasing, from the enclosures of each \
         rotor's margins (how far the demanded rate lies outside its box) and of the demanded rates, with every \
         speed above the allocator's floor. Both lag-aware searches first run up to four short searches (50,000 \
         boxes each, or the budget if smaller) and size the final domain for the counterexample they find when it \
         lies below half of the first bound; otherwise the final search starts as it would without them.\n\n\
         A thrust range is supported by the library (`RoaProblem::of(scenario, Some([lo, hi]))`, `LagProblem::of`, \
         `quadstep roa --thrust LO:HI`) but not reported here."
    );
    Ok(vec![
        ReportFile::text("README.md", md),
        ReportFile::text("slices.svg", slices_figure(study, scenario.attitude().k5)),
        ReportFile::text("gains.svg", grid_figure(study, scenario)),
        ReportFile::text("gains.csv", gains_csv),
        ReportFile::text(FREE_CERTIFICATE, free_json),
        ReportFile::text(SAT_CERTIFICATE, sat_json),
        ReportFile::text(other_file, other_json),
    ]
    .into_iter()
    .chain(
        study
            .grid
            .lag
            .as_ref()
            .map(|lg| ReportFile::text("gains-lag.svg", lag_grid_figure(lg, study.grid.sat_every, scenario))),
    )
    .chain(study.lag.as_ref().map(|l| {
        let levels = [l.level.certificate.level, l.sat.certificate.level];
        let tau_ms = l.level.certificate.problem.tau_m * 1e3;
        ReportFile::text("slices-lag.svg", lag_slices_figure(&l.slices, levels, scenario.attitude().k5, tau_ms))
    }))
    .chain(
        lag_json
            .into_iter()
            .flat_map(|(j, s)| [ReportFile::text(LAG_CERTIFICATE, j), ReportFile::text(LAG_SAT_CERTIFICATE, s)]),
    )
    .collect())
}

/// One row of `gains.csv`: one cell of the gain grid.
#[derive(serde::Serialize)]
struct GainRow {
    k5: Fixed<4>,
    k6: Fixed<4>,
    c_free: Sci<4>,
    c_free_upper: Sci<4>,
    c_sat: Option<Sci<4>>,
    converged: usize,
    total: usize,
}

/// `x` rounded to 6 decimals (a log grid's end points print as given).
fn round6(x: f64) -> f64 {
    (x * 1e6).round() / 1e6
}

/// The section "Across the gains"; returns gains.csv.
fn gains_section(md: &mut String, study: &RoaStudy) -> Result<String, RenderError> {
    let g = &study.grid;
    let sw = &g.sweep;
    let (n5, n6) = (sw.k5.len(), sw.k6.len());
    let all = |i: usize| sw.cells[i].converged == sw.cells[i].total;
    let by = |f: &dyn Fn(&GridCell) -> f64, only_all: bool| {
        g.cells
            .iter()
            .enumerate()
            .filter(|&(i, c)| (!only_all || all(i)) && f(c).is_finite())
            .max_by(|a, b| f(a.1).total_cmp(&f(b.1)))
            .map(|(i, c)| (i, *c))
    };
    let free = |c: &GridCell| c.free;
    let sat = |c: &GridCell| c.sat.unwrap_or(f64::NAN);
    let at = |x: Option<(usize, GridCell)>, v: &dyn Fn(&GridCell) -> f64| {
        x.map_or("none".to_string(), |(i, c)| {
            format!(
                "{:.3e} at k5 = {:.2}, k6 = {:.2} ({} of {} initial conditions converge there)",
                v(&c),
                c.k5,
                c.k6,
                sw.cells[i].converged,
                sw.cells[i].total
            )
        })
    };
    let mut gaps: Vec<f64> = g.cells.iter().map(|c| c.free / c.free_upper).filter(|r| r.is_finite()).collect();
    gaps.sort_by(f64::total_cmp);
    let q = |p: f64| gaps.get(((gaps.len() as f64 - 1.0) * p).round() as usize).copied().unwrap_or(f64::NAN);
    let sat_cells = g.cells.iter().filter(|c| c.sat.is_some()).count();
    let gain: Vec<f64> =
        g.cells.iter().filter_map(|c| c.sat.map(|s| s / c.free)).filter(|r| r.is_finite()).collect::<Vec<_>>();
    let gain_max = gain.iter().copied().fold(f64::NAN, f64::max);
    let _ = writeln!(md, "## Across the gains\n");
    let _ = writeln!(
        md,
        "c*_free on every cell of the gain-region grid ({n5} x {n6} = {} cells over k5 in [{}, {}], k6 in [{}, {}], \
         box budget {} per cell), c*_sat on every {} point of each axis ({sat_cells} cells, budget {}): {:.0} s on {} \
         threads. Under them, the gain-region sweep of the corrected law without motor lag (the theorem's setting) on \
         the same grid and initial conditions as reports/gain-region ({:.0} s). The coarse budgets give lower bounds \
         (a coarse search never certifies more than a fine one, tests/roa.rs): per cell, c*_free reaches a median of \
         {:.0} % (5th percentile {:.0} %) of the lowest V2 found outside it.\n",
        n5 * n6,
        round6(sw.k5[0]),
        round6(sw.k5[n5 - 1]),
        round6(sw.k6[0]),
        round6(sw.k6[n6 - 1]),
        study.settings.grid.free.max_boxes,
        ordinal(g.sat_every),
        study.settings.grid.sat.max_boxes,
        g.seconds,
        study.threads,
        g.sweep_seconds,
        100.0 * q(0.5),
        100.0 * q(0.05),
    );
    let _ = writeln!(md, "![gains](gains.svg)\n");
    let _ = writeln!(
        md,
        "- The largest c*_free: {}.\n- The largest c*_free where every initial condition converges: {}.\n\
         - The largest c*_sat: {}.\n- The largest c*_sat where every initial condition converges: {}.\n\
         - c*_sat over c*_free on the sub-grid: at most {:.2}.\n",
        at(by(&free, false), &free),
        at(by(&free, true), &free),
        at(by(&sat, false), &sat),
        at(by(&sat, true), &sat),
        gain_max,
    );
    // The slope of log c*_free against log k6 along the smallest k5 (least squares).
    let pts: Vec<(f64, f64)> = (0..n6).map(|i6| (sw.k6[i6].ln(), g.cells[i6 * n5].free.ln())).collect();
    let (mx, my) = pts.iter().fold((0.0, 0.0), |(a, b), p| (a + p.0 / n6 as f64, b + p.1 / n6 as f64));
    let (sxy, sxx) = pts.iter().fold((0.0, 0.0), |(a, b), p| (a + (p.0 - mx) * (p.1 - my), b + (p.0 - mx).powi(2)));
    let _ = writeln!(
        md,
        "Small gains certify large regions because they command small torques: along k5 = {:.2}, c*_free falls as \
         k6^{:.2} (least squares over the column), since the law asks for `-k6 z` and the level set must exclude \
         the first state where that torque saturates. The certified level says where the proof holds, not how fast \
         or how well the law flies (the gain-region and tuning reports judge that). Every cell is in \
         [gains.csv](gains.csv).\n",
        sw.k5[0],
        sxy / sxx,
    );
    let rows = g.cells.iter().zip(&sw.cells).map(|(c, s)| GainRow {
        k5: Fixed(c.k5),
        k6: Fixed(c.k6),
        c_free: Sci(c.free),
        c_free_upper: Sci(c.free_upper),
        c_sat: c.sat.map(Sci),
        converged: s.converged,
        total: s.total,
    });
    Ok(super::table::to_string(rows)?)
}

/// The lag-aware law's section; returns its certificate's JSON.
fn lag_section(
    md: &mut String,
    study: &RoaStudy,
    scenario: &Scenario,
) -> Result<Option<(String, String)>, RenderError> {
    let _ = writeln!(md, "\n## The lag-aware law\n");
    let Some(lag) = &study.lag else {
        let _ =
            writeln!(md, "The scenario has no motor lag (tau_m = 0): the lag-aware law is the corrected law there.\n");
        return Ok(None);
    };
    let json = serde_json::to_string(&lag.level.certificate).map_err(|e| RenderError::Json(e.to_string()))?;
    let sat_json = serde_json::to_string(&lag.sat.certificate).map_err(|e| RenderError::Json(e.to_string()))?;
    let p = &lag.level.certificate.problem;
    let lv = lag.level.certificate.level;
    let _ = writeln!(
        md,
        "**Theorem** (reports/derivation.md, L1-L4). Take the lag-aware law at k5 = {}, k6 = {}, k7 = {}, gamma = {} \
         with rotors of time constant tau_m = {} ms (the law's and the plant's), rotor speeds measured, the nominal \
         model exact, no noise, the law in continuous time, `q_d` constant with `e4 >= 0`, and the thrust held at \
         hover. Write `z3 = tau_r - tau_des`, the rotors' torque minus the corrected law's, and `V3 = V2 + gamma/2 \
         |z3|^2`. If at every state of `{{V3 < c}}` whose rotor speeds lie inside their limits the rotor-speed \
         targets `Omega + tau_m y / (2 Omega)` the law commands (`M y = [0; nu]`) lie inside `[{:.0}, {:.0}]` rpm, \
         then `V3_dot = -k5/2 |eps|^2 - k6 |z2|^2 - gamma k7 |z3|^2` holds there, the set is forward invariant (the \
         speeds cannot leave their limits) and every trajectory that starts in it converges. c*_lag is a certified \
         lower bound of the largest such level (levels up to V3 = 1, as for V2). As for c*_free, the allocator is \
         taken to deliver `y = M^-1 [0; nu]` exactly where it lies in the box (its 1e-9 regulariser moves it by \
         about 1e-9 of itself). The simulator runs the law sampled at {} Hz with the held command's effective time \
         constant `h / (1 - exp(-h / tau_m))`, about `tau_m + h/2`, so its targets reach a few per cent further \
         than the continuous law's: the theorem covers the continuous law, and the sampled rows below marked inside \
         c*_lag are flown by the sampled one.\n",
        p.base.k5,
        p.base.k6,
        p.k7,
        p.gamma,
        p.tau_m * 1e3,
        p.speed_min * crate::units::RAD_S_TO_RPM,
        p.speed_max * crate::units::RAD_S_TO_RPM,
        scenario.sim().control_rate_hz,
    );
    let (deg, rate) = plain_terms(scenario, lv);
    let torque = (2.0 * lv / p.gamma).sqrt();
    let _ = writeln!(
        md,
        "| level | certified (lower bound) | lowest V3 of a state found outside it (upper bound) | largest attitude error from rest (z3 = 0) | largest rate at zero error (z3 = 0) | largest torque error at rest | boxes | leaves: attainable / at level / outside | search (s) | check (s) | certificate |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|---|---|");
    let _ = writeln!(
        md,
        "| c*_lag | {lv:.4e} | {:.4e} | {deg:.2} deg | {rate:.3} rad/s | {torque:.4} N m | {} | {} / {} / {} | {:.1} | {:.1} | [{LAG_CERTIFICATE}]({LAG_CERTIFICATE}) ({} kB) |",
        lag.level.upper,
        lag.level.boxes,
        lag.check.claims.attainable,
        lag.check.claims.at_level,
        lag.check.claims.outside,
        lag.seconds.0,
        lag.seconds.1,
        json.len() / 1000
    );
    let x = lag.level.upper_state;
    let _ = writeln!(
        md,
        "\nThe search {} on {} threads (the boxes of one round are proved in parallel; the result does not depend on \
         the thread count). c*_lag is {:.2} times the corrected law's c*_free at the same gains: the third step asks \
         the rotors for torque *rates* `nu` that include `-k7 z3` and the derivative of the corrected law's torque, \
         and at hover a rotor's speed can change by at most `(Omega_max - Omega) / tau_m`. The state found just \
         outside: e = ({:.4}, {:.4}, {:.4}), w = ({:.3}, {:.3}, {:.3}) rad/s, z3 = ({:.4}, {:.4}, {:.4}) N m.\n",
        if lag.level.budget_hit {
            format!(
                "stopped on its budget of {} boxes (after {} boxes of short searches that sized its domain, \
                 bnb::size_domain)",
                study.settings.lag.max_boxes, lag.level.sizing_boxes
            )
        } else {
            gap(study.settings.lag.rel_gap)
        },
        study.threads,
        lv / study.cell.free.certificate.level,
        x[0],
        x[1],
        x[2],
        x[3],
        x[4],
        x[5],
        x[6],
        x[7],
        x[8]
    );
    let sat = &lag.sat;
    let ls = sat.certificate.level;
    let beta = sat.certificate.problem.beta;
    let _ = writeln!(
        md,
        "**Under saturation.** Where the rate box is active, the delivered `M y*` has a thrust component, so the \
         rotors' thrust `f_r` leaves the commanded `f`: a tenth state `d = f_r - f`, whose channel the law commands \
         at `-d / tau_m`. Take `V4 = V3 + beta/2 d^2` (beta = {beta} 1/N^2). With the delivered rate `M y* = [-d / \
         tau_m; nu] + r`, `V4_dot = -k5/2 |eps|^2 - k6 |z2|^2 - gamma k7 |z3|^2 - beta/tau_m d^2 + gamma z3 . r_tau + \
         beta d r_f`. If at every state of `{{V4 < c}}` with speeds inside the limits but the equilibrium the targets \
         lie inside the limits or `V4_dot < 0` with the rates the allocator delivers (its box QP in the rate box, \
         saturated where it must be), the set is forward invariant and every trajectory that starts in it converges \
         to the equilibrium, thrust included. c*_sat is a certified lower bound of the largest such level (up to V4 = \
         1). The residual is bounded through the QP's structure rather than sampled: the solver's optimum is no \
         worse than the demand's own rates clipped to the box, so `|r|_W^2 <= |M (clip(y) - y)|_W^2 + c rho |clip(y) \
         / S|^2`, and the residual terms are at most `|(beta d, gamma z3)|_(W^-1) |r|_W` (Cauchy-Schwarz). One more \
         assumption than c*_lag: the solver returns its QP's minimiser (over the box as it computes it in floats, a \
         few ulps from the exact one); where the targets are attainable, the allocator is taken to deliver them \
         exactly, as for c*_lag.\n"
    );
    let (deg_s, rate_s) = plain_terms(scenario, ls);
    let _ = writeln!(
        md,
        "| level | certified (lower bound) | lowest V4 of a state where it rises (upper bound) | largest attitude error from rest (z3 = 0, d = 0) | largest rate at zero error | largest torque error at rest | largest thrust error at rest | boxes | leaves: attainable / decreasing / at level / outside | search (s) | check (s) | certificate |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|---|---|---|");
    let _ = writeln!(
        md,
        "| c*_sat | {ls:.4e} | {} | {deg_s:.2} deg | {rate_s:.3} rad/s | {:.4} N m | {:.4} N | {} | {} / {} / {} / {} | {:.1} | {:.1} | [{LAG_SAT_CERTIFICATE}]({LAG_SAT_CERTIFICATE}) ({} kB) |",
        match sat.counterexample {
            Some(_) => format!("{:.4e}", sat.upper),
            None => format!("none found below {:.4e}", sat.upper),
        },
        (2.0 * ls / p.gamma).sqrt(),
        (2.0 * ls / beta).sqrt(),
        sat.boxes,
        lag.sat_check.claims.attainable,
        lag.sat_check.claims.decreasing,
        lag.sat_check.claims.at_level,
        lag.sat_check.claims.outside,
        lag.sat_seconds.0,
        lag.sat_seconds.1,
        sat_json.len() / 1000
    );
    let _ = writeln!(
        md,
        "\nThe saturated search {} in ten dimensions `(e, z, z3, d)`. c*_sat is {:.2} times c*_lag: its boxes have one \
         more dimension at the same budget, and its set holds thrust errors that c*_lag's (at hover thrust) does \
         not. Of {} states drawn inside it (speeds inside the limits, V4 in the top quarter of the level), {} have an \
         active rate box{}. {} On the slice `d = 0`, `V4 = V3`, so the sampled rows below mark both levels.{}\n",
        if sat.budget_hit {
            format!(
                "stopped on its budget of {} boxes (after {} boxes of short searches that sized its domain)",
                study.settings.lag_sat.max_boxes, sat.sizing_boxes
            )
        } else {
            gap(study.settings.lag_sat.rel_gap)
        },
        ls / lv,
        lag.sat_sampled.0,
        lag.sat_sampled.1,
        if lag.sat_sampled.1 == 0 {
            ": at these gains the certified set appears to lie inside the attainable one, and its decreasing leaves \
             are boxes whose attainability the intervals could not prove but whose `V4_dot < 0` they could"
        } else {
            ""
        },
        if sat.counterexample.is_some() {
            format!(
                "The lowest V4 found where V4 rises with the delivered rates, {:.3e}, is {:.2} times the lowest V3 \
                 found outside c*_lag: past the first active rate box V4 soon stops falling, so no certificate of \
                 this V4 reaches much beyond c*_lag's upper bound, whatever the budget.",
                sat.upper,
                sat.upper / lag.level.upper
            )
        } else {
            String::new()
        },
        sat.counterexample.map_or(String::new(), |x| format!(
            " A state where V4 rises with the delivered rates: e = ({:.4}, {:.4}, {:.4}), w = ({:.3}, {:.3}, {:.3}) \
             rad/s, z3 = ({:.4}, {:.4}, {:.4}) N m, d = {:.4} N.",
            x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7], x[8], x[9]
        )),
    );
    let _ = writeln!(
        md,
        "Sampled estimate: {} states drawn at V3 levels log-uniform in [{:e}, {:e}] (directions in `(e, z, z3)`; a state \
         whose rotor speeds would lie outside the limits is dropped), the rotors started at the speeds that give \
         `tau_des + z3` at hover thrust, each flown {} s with the lag-aware law on the full attitude plant with the \
         scenario's motor lag; without noise, and with sensor noise and disturbances:\n",
        lag.samples.samples, lag.samples.levels.0, lag.samples.levels.1, lag.samples.horizon
    );
    let _ = writeln!(md, "| V3 level | states | converged, lag, no noise | converged, lag and noise | certified |");
    let _ = writeln!(md, "|---|---|---|---|---|");
    let bi = bins(lag.ideal.iter().map(|s| (s.v3, s.converged)), lag.samples.levels, 14);
    let br = bins(lag.realistic.iter().map(|s| (s.v3, s.converged)), lag.samples.levels, 14);
    let first_fail = sampled_rows(md, &bi, &br, &[(lv, "c*_lag"), (ls, "c*_sat")]);
    let _ = writeln!(
        md,
        "\n{} {} of the {} states drawn had rotor speeds inside the limits and were flown.",
        match first_fail {
            Some(l) => format!("Every sampled state below V3 = {l:.2e} converges: {:.0} times c*_lag.", l / lv),
            None => "Every sampled state converges, with the lag and with the noise.".to_string(),
        },
        lag.ideal.len(),
        lag.samples.samples
    );
    let _ = writeln!(
        md,
        "\nSlices at `z3 = 0` (the rotors started at the corrected law's torque), each point flown {} s with the \
         lag-aware law and the motor lag, without noise; the curves are the certified level sets on the slice:\n\n\
         ![lag-aware slices](slices-lag.svg)",
        crate::study::roa::campaign::FLIGHT_S
    );
    if let Some(lg) = &study.grid.lag {
        let sw = &lg.sweep;
        let pts: Vec<(usize, f64)> = lg.levels.iter().enumerate().filter_map(|(i, l)| l.map(|l| (i, l))).collect();
        let best = |only_all: bool| {
            pts.iter()
                .filter(|(i, _)| !only_all || sw.cells[*i].converged == sw.cells[*i].total)
                .max_by(|a, b| a.1.total_cmp(&b.1))
                .map_or("none".to_string(), |&(i, l)| {
                    format!(
                        "{l:.3e} at k5 = {:.2}, k6 = {:.2} ({} of {} initial conditions converge there)",
                        sw.cells[i].k5, sw.cells[i].k6, sw.cells[i].converged, sw.cells[i].total
                    )
                })
        };
        let none = pts.iter().filter(|(_, l)| *l <= 0.0).count();
        let _ = writeln!(
            md,
            "\nAcross the gains: c*_lag on every {} point of each axis of the gain-region grid ({} cells, budget {} boxes \
             each, so each level is a lower bound; {none} of them certified no positive level at that budget): {:.0} s \
             on {} threads, over the gain-region sweep of the lag-aware law at tau_m = {} ms on the same grid ({:.0} s). \
             The largest c*_lag: {}. Where every initial condition converges: {}.\n\n![gains-lag](gains-lag.svg)\n",
            ordinal(study.grid.sat_every),
            pts.len(),
            study.settings.grid_lag.max_boxes,
            lg.seconds,
            study.threads,
            sw.tau_m * 1e3,
            lg.sweep_seconds,
            best(false),
            best(true),
        );
    }
    Ok(Some((json, sat_json)))
}

/// The rows of a sampled-estimate table, one per bin with states: the
/// converged share without and with noise, and the certified level (lowest
/// first) the bin lies inside. Returns the lower edge of the first bin where
/// a state without noise did not converge.
fn sampled_rows(
    md: &mut String,
    ideal: &[(f64, f64, usize, usize)],
    realistic: &[(f64, f64, usize, usize)],
    levels: &[(f64, &str)],
) -> Option<f64> {
    let pct =
        |k: usize, n: usize| if n == 0 { "-".to_string() } else { format!("{:.1} %", 100.0 * k as f64 / n as f64) };
    let top = levels.last().map_or(0.0, |l| l.0);
    for (a, b) in ideal.iter().zip(realistic) {
        if a.2 == 0 {
            continue;
        }
        let cert = match levels.iter().find(|l| a.1 <= l.0) {
            Some((_, name)) => format!("inside {name}"),
            None if a.0 < top => "partly".into(),
            None => String::new(),
        };
        let _ =
            writeln!(md, "| [{:.2e}, {:.2e}) | {} | {} | {} | {cert} |", a.0, a.1, a.2, pct(a.3, a.2), pct(b.3, b.2));
    }
    ideal.iter().find(|b| b.2 > 0 && b.3 < b.2).map(|b| b.0)
}

fn gap(rel: f64) -> String {
    format!("closed its gap to {} %", rel * 100.0)
}

fn ordinal(k: usize) -> String {
    match k {
        1 => "".into(),
        2 => "second".into(),
        3 => "third".into(),
        k => format!("{k}th"),
    }
}
