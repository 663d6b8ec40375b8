//! The roa page's "Across the gains" section: the certified levels on the gain-region grid.

use super::*;

/// The section "Across the gains"; returns gains.csv.
pub(super) fn gains_section(md: &mut Page, study: &RoaStudy) -> Result<String, RenderError> {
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
    md.section("Across the gains");
    md.line(format_args!(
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
        100.0 * q(0.05)
    ));
    md.figure("gains", "gains.svg");
    md.line(format_args!(
        "- The largest c*_free: {}.\n- The largest c*_free where every initial condition converges: {}.\n\
         - The largest c*_sat: {}.\n- The largest c*_sat where every initial condition converges: {}.\n\
         - c*_sat over c*_free on the sub-grid: at most {:.2}.\n",
        at(by(&free, false), &free),
        at(by(&free, true), &free),
        at(by(&sat, false), &sat),
        at(by(&sat, true), &sat),
        gain_max
    ));
    // The slope of log c*_free against log k6 along the smallest k5 (least squares).
    let pts: Vec<(f64, f64)> = (0..n6).map(|i6| (sw.k6[i6].ln(), g.cells[i6 * n5].free.ln())).collect();
    let (mx, my) = pts.iter().fold((0.0, 0.0), |(a, b), p| (a + p.0 / n6 as f64, b + p.1 / n6 as f64));
    let (sxy, sxx) = pts.iter().fold((0.0, 0.0), |(a, b), p| (a + (p.0 - mx) * (p.1 - my), b + (p.0 - mx).powi(2)));
    md.line(format_args!(
        "Small gains certify large regions because they command small torques: along k5 = {:.2}, c*_free falls as \
         k6^{:.2} (least squares over the column), since the law asks for `-k6 z` and the level set must exclude \
         the first state where that torque saturates. The certified level says where the proof holds, not how fast \
         or how well the law flies (the gain-region and tuning reports judge that). Every cell is in \
         [gains.csv](gains.csv).\n",
        sw.k5[0],
        sxy / sxx
    ));
    let rows = g.cells.iter().zip(&sw.cells).map(|(c, s)| GainRow {
        k5: Fixed(c.k5),
        k6: Fixed(c.k6),
        c_free: Sci(c.free),
        c_free_upper: Sci(c.free_upper),
        c_sat: c.sat.map(Sci),
        converged: s.converged,
        total: s.total,
    });
    Ok(crate::report::table::to_string(rows)?)
}
