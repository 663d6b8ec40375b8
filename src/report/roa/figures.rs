//! The roa page's figures: slices of the certified and sampled regions, and
//! the certified levels across the gains.

use super::*;
use crate::study::roa::campaign::E1;

/// The rate interval `(lo, hi)` (rad/s) of `{V2 < level}` at attitude error
/// `angle` (deg) about one principal axis of inertia `j`, if any.
pub(super) fn level_rates(level: f64, k5: f64, j: f64, angle: f64) -> Option<(f64, f64)> {
    let s = (0.5 * angle.to_radians()).sin();
    let rest = level - (1.0 - (0.5 * angle.to_radians()).cos());
    if rest <= 0.0 {
        return None;
    }
    let r = (2.0 * rest / j).sqrt();
    Some((-k5 * s - r, -k5 * s + r))
}

pub(super) fn slice_panel(svg: &mut Svg, ax: &Axes, sl: &Slice, levels: &[(f64, &str)], k5: f64) {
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

pub(super) fn slices_figure(study: &RoaStudy, k5: f64) -> String {
    let (pw, ph) = (330.0, 260.0);
    let mut svg = Svg::new(2.0 * pw + 210.0, 2.0 * (ph + 90.0) + 130.0);
    let env = &study.envelope.largest.certificate;
    let levels = [
        (study.cell.free.certificate.level, "#e08000"),
        (study.cell.sat.certificate.level, "#2ca02c"),
        (env.level, "#6a3d9a"),
    ];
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
        // The certified envelope and E1 on this slice: attitude up to the bound, rate within +-its bound.
        let clip = |x: f64, y: f64| (x.clamp(ax.x.0, ax.x.1), y.clamp(ax.y.0, ax.y.1));
        let frame = |a: f64, w: f64| vec![clip(0.0, -w), clip(a, -w), clip(a, w), clip(0.0, w)];
        svg.line(&ax, &frame(env.envelope.attitude_deg, env.envelope.rate), "#000", 1.5, None);
        svg.line(&ax, &frame(E1.attitude_deg, E1.rate), "#000", 1.2, Some("5,3"));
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
    let y2 = y + 44.0;
    svg.legend(80.0, y2, "#6a3d9a", &format!("V2 = {:.3e}, the envelope's certified level", env.level));
    svg.legend_dashed(
        560.0,
        y2,
        "#000",
        Some("5,3"),
        &format!(
            "E1 = {} deg, {} rad/s ({})",
            E1.attitude_deg,
            E1.rate,
            if study.envelope.e1_refused.is_none() { "certified" } else { "not certified" }
        ),
    );
    svg.legend(
        80.0,
        y2 + 20.0,
        "#000",
        &format!("the envelope certified: {:.2} deg, {:.3} rad/s", env.envelope.attitude_deg, env.envelope.rate),
    );
    svg.finish()
}

/// Colours of the decade boundaries of the gain figure, lowest decade first.
pub(super) const DECADE_COLOURS: [&str; 6] = ["#7f0000", "#d62728", "#ff7f0e", "#e7ba52", "#2ca02c", "#9467bd"];

/// The boundaries where `value` crosses `threshold` on a grid of `cols x
/// rows` blocks, block `(c, r)` spanning page x `xs[c]..xs[c + 1]` and page y
/// `ys[r + 1]..ys[r]` (row 0 at the bottom): the edges between a block at or
/// above the threshold and a neighbour below it.
pub(super) fn boundaries(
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
pub(super) fn lag_slices_figure(slices: &[Slice], levels: [f64; 2], k5: f64, tau_ms: f64) -> String {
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
pub(super) fn gain_axes(sw: &Sweep, left: f64) -> Axes {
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
pub(super) fn decades(values: impl Iterator<Item = f64>) -> Vec<i32> {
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
pub(super) fn boundary_panel(
    svg: &mut Svg,
    ax: &Axes,
    sw: &Sweep,
    value: &dyn Fn(usize, usize) -> f64,
    step: usize,
    ds: &[i32],
) {
    let (n5, n6) = (sw.k5.len(), sw.k6.len());
    let total = sw.cells.first().map_or(1, |c| c.total) as f64;
    crate::report::gain_region::heat(svg, ax, sw, &|c| Some(c.converged as f64 / total), 0.0, 1.0);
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
pub(super) fn decade_legend(svg: &mut Svg, x: f64, y: f64, ds: &[i32]) {
    for (k, d) in ds.iter().enumerate() {
        let colour = DECADE_COLOURS[k.min(DECADE_COLOURS.len() - 1)];
        svg.legend(x + (k % 3) as f64 * 150.0, y + (k / 3) as f64 * 16.0, colour, &format!("c* = 1e{d}"));
    }
}

/// The gain-region heatmap of the corrected law at tau_m = 0 (fraction of
/// initial conditions converged) twice, with the decade boundaries of
/// c*_free on the full grid over the left one and of c*_sat on its sub-grid
/// over the right one.
pub(super) fn grid_figure(study: &RoaStudy, scenario: &Scenario) -> String {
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
pub(super) fn lag_grid_figure(lg: &LagGainGrid, every: usize, scenario: &Scenario) -> String {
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
